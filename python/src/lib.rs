//! The native half of the `rrfit` Python package (PyO3): data and scenes, fits, model
//! evaluation and the CLI's commands, with rrfit's errors raised as the package's exceptions
//! (`rrfit._errors`). The Python half (`python/rrfit/`) adds numpy broadcasting, pandas
//! conversion and result objects.

mod commands;
mod data;
mod errors;
mod evaluate;
mod fit;

use pyo3::prelude::*;

#[pymodule]
fn _rrfit(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    m.add_class::<data::PyData>()?;
    m.add_class::<data::PyScene>()?;
    m.add_function(wrap_pyfunction!(data::load, m)?)?;
    m.add_function(wrap_pyfunction!(fit::fit_scene, m)?)?;
    m.add_function(wrap_pyfunction!(fit::planned_fits, m)?)?;
    m.add_function(wrap_pyfunction!(fit::open_backend, m)?)?;
    m.add_function(wrap_pyfunction!(evaluate::evaluate, m)?)?;
    m.add_function(wrap_pyfunction!(commands::run_cli, m)?)?;
    m.add_function(wrap_pyfunction!(commands::cross_table, m)?)?;
    Ok(())
}
