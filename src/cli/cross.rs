//! `rrfit cross`: cross terms from fit reports (thesis Table 5 layout).

use std::path::PathBuf;

use clap::Args;

use super::InputError;
use super::args::load_data;
use crate::model::{Convention, ModelKind, ModelSpec};
use crate::report::cross::SourceFits;
use crate::report::cross::cross_table_grouped;
use crate::report::json::{Report, ReportScene};
use crate::report::tables::Table;

#[derive(Args, Debug)]
pub struct CrossArgs {
    /// One or more JSON reports of `rrfit fit` (e.g. one of ss, one of pp), then the data file
    #[arg(required = true, num_args = 2.., value_name = "REPORT.json... FILE")]
    pub paths: Vec<PathBuf>,
    /// Channel scale convention (default: the reports')
    #[arg(long)]
    pub convention: Option<Convention>,
    /// Skip (and count) rows of a Mueller file whose matrix is not physical, instead of failing
    #[arg(long)]
    pub skip_bad: bool,
}

pub fn run(a: CrossArgs) -> anyhow::Result<()> {
    let Some((file, paths)) = a.paths.split_last() else {
        return Err(InputError("give the reports, then the data file".into()).into());
    };
    let mut reports = Vec::new();
    for r in paths {
        let bytes = std::fs::read(r)
            .map_err(|e| InputError(format!("cannot read report {}: {e}", r.display())))?;
        reports.push(NamedReport::new(&r.display().to_string(), &bytes)?);
    }
    let sources = CrossSources::from_reports(&reports)?;
    // A Mueller file has no material column: its rows are the reports' material.
    let ds = load_data(file, Some(sources.scene.material.clone()), a.skip_bad)?.dataset;
    let table = sources.cross_table(&ds, a.convention)?;
    println!(
        "{} {} um: cross terms",
        sources.scene.material, sources.scene.wavelength_um
    );
    print!("{}", table.terminal());
    Ok(())
}

/// A fit report's text with the name it is known by (its path) for messages.
pub struct NamedReport {
    /// The report's path as given, used in error messages.
    pub name: String,
    /// The report's JSON text.
    pub text: String,
}

impl NamedReport {
    /// The report's bytes, checked to be UTF-8.
    pub fn new(name: &str, bytes: &[u8]) -> Result<Self, InputError> {
        let text = String::from_utf8(bytes.to_vec()).map_err(|e| {
            let good = &e.as_bytes()[..e.utf8_error().valid_up_to()];
            let line = good.iter().filter(|&&b| b == b'\n').count() + 1;
            InputError(format!(
                "{name}: line {line}: bytes that are not UTF-8 (a report is UTF-8 JSON)"
            ))
        })?;
        Ok(Self {
            name: name.to_string(),
            text,
        })
    }
}

/// The fits of one or more reports, read for `rrfit cross`: the first report's scene and
/// model, and each report's source channel with its fits.
pub struct CrossSources {
    /// The first report's scene: material, wavelength, convention and grouping of the data.
    pub scene: ReportScene,
    /// The model the reports' scenes name (rr when none names one).
    pub model: ModelKind,
    /// One source channel and its fits per report, in the order given.
    pub sources: Vec<SourceFits>,
}

impl CrossSources {
    /// Parses the reports; fails on one that is not a fit report or is a joint fit.
    pub fn from_reports(reports: &[NamedReport]) -> Result<Self, InputError> {
        let mut sources = Vec::new();
        let mut scene = None;
        let mut model = ModelKind::Rr;
        for r in reports {
            let rep: Report = serde_json::from_str(&r.text).map_err(|e| {
                InputError(format!(
                    "{}: line {}: not an rrfit fit report ({e})",
                    r.name,
                    e.line()
                ))
            })?;
            let value: serde_json::Value = serde_json::from_str(&r.text).unwrap_or_default();
            if let Some(m) = value["scene"]["model"]
                .as_str()
                .and_then(|m| m.parse().ok())
            {
                model = m;
            }
            let src = rep.source().ok_or_else(|| {
                InputError(format!(
                    "{}: a joint fit over several channels has no single source channel",
                    r.name
                ))
            })?;
            sources.push(src);
            scene.get_or_insert(rep.scene);
        }
        let scene = scene.ok_or_else(|| InputError("no report given".into()))?;
        Ok(Self {
            scene,
            model,
            sources,
        })
    }

    /// The cross-term table over the data `ds`, in `convention` (default: the reports').
    pub fn cross_table(
        &self,
        ds: &crate::data::Dataset,
        convention: Option<Convention>,
    ) -> Result<Table, crate::data::DataError> {
        let spec = ModelSpec {
            kind: self.model,
            convention: convention.unwrap_or(self.scene.convention),
        };
        cross_table_grouped(
            ds,
            &self.scene.material,
            self.scene.wavelength_um,
            self.scene.truncate_backscatter,
            &self.scene.grouping,
            spec,
            &self.sources,
        )
    }
}
