//! The CLI's commands run in this process (`synth`, `study`: the same code and files as the
//! command line), and the cross-term table of fit reports.

use pyo3::prelude::*;
use rrfit::cli::{CrossSources, NamedReport};
use rrfit::model::Convention;

use crate::data::PyData;
use crate::errors::{command_error, data_error, input_error, parse};

/// Runs `rrfit ARGS...` in this process, with the GIL released; its errors are raised as the
/// package's exceptions (a usage error as `InputError`).
#[pyfunction]
pub fn run_cli(py: Python<'_>, args: Vec<String>) -> PyResult<()> {
    let argv = std::iter::once("rrfit".to_string()).chain(args);
    let cli = <rrfit::cli::Cli as clap::Parser>::try_parse_from(argv)
        .map_err(|e| input_error(py, e.render().to_string().trim_end().to_string()))?;
    py.detach(|| rrfit::cli::run(cli))
        .map_err(|e| command_error(py, &e))
}

/// A cross-term table for Python: (title, header, rows of cells, notes).
type CrossCells = (String, Vec<String>, Vec<Vec<String>>, Vec<String>);

/// The cross terms of fit reports (`(name, JSON text)` pairs) over a data set, as
/// `rrfit cross` prints them: (title, header, rows, notes).
#[pyfunction]
#[pyo3(signature = (reports, data, *, convention=None))]
pub fn cross_table(
    py: Python<'_>,
    reports: Vec<(String, String)>,
    data: &PyData,
    convention: Option<&str>,
) -> PyResult<CrossCells> {
    let convention: Option<Convention> =
        convention.map(|c| parse(py, "convention", c)).transpose()?;
    let reports: Vec<NamedReport> = reports
        .into_iter()
        .map(|(name, text)| NamedReport { name, text })
        .collect();
    let sources = CrossSources::from_reports(&reports).map_err(|e| input_error(py, e.0))?;
    let table = py
        .detach(|| sources.cross_table(&data.dataset, convention))
        .map_err(|e| data_error(py, &e))?;
    let title = format!(
        "{} {} um: cross terms",
        sources.scene.material, sources.scene.wavelength_um
    );
    Ok((title, table.header, table.rows, table.notes))
}
