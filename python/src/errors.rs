//! rrfit's errors as the Python package's exceptions (defined in `rrfit/_errors.py`, so that
//! they carry attributes and can be caught by their documented names).

use pyo3::prelude::*;
use rrfit::data::DataError;

/// An instance of the exception class `name` of `rrfit._errors`, made with `args`.
fn raise<'py, A>(py: Python<'py>, name: &str, args: A) -> PyErr
where
    A: pyo3::call::PyCallArgs<'py>,
{
    let made = py
        .import("rrfit._errors")
        .and_then(|m| m.getattr(name))
        .and_then(|class| class.call1(args));
    match made {
        Ok(e) => PyErr::from_value(e),
        Err(e) => e,
    }
}

/// `rrfit.DataError` with the file, line and column of a data error.
pub fn data_error(py: Python<'_>, e: &DataError) -> PyErr {
    let (file, message) = match e {
        DataError::Io { path, .. } => (path.clone(), e.to_string()),
        DataError::Invalid { file, message, .. } => (file.clone(), message.clone()),
        DataError::Selection { file, message } => (file.clone(), message.clone()),
    };
    raise(
        py,
        "DataError",
        (
            e.to_string(),
            file,
            message,
            e.line(),
            e.column().map(str::to_string),
        ),
    )
}

/// `rrfit.InputError` (a `ValueError`): an option or argument that is not valid.
pub fn input_error(py: Python<'_>, message: impl Into<String>) -> PyErr {
    raise(py, "InputError", (message.into(),))
}

/// `rrfit.GpuError`: the GPU asked for could not be opened or was lost.
pub fn gpu_error(py: Python<'_>, message: impl Into<String>) -> PyErr {
    raise(py, "GpuError", (message.into(),))
}

/// An error of a command or a fit, raised as the class its cause calls for: a data error as
/// `DataError`, bad input (the CLI's exit code 2) as `InputError`, an interrupt as
/// `KeyboardInterrupt`, the GPU as `GpuError`, anything else as `RrfitError`.
pub fn command_error(py: Python<'_>, e: &anyhow::Error) -> PyErr {
    if let Some(d) = e.chain().find_map(|c| c.downcast_ref::<DataError>()) {
        return data_error(py, d);
    }
    let message = rrfit::cli::format_chain(e);
    match rrfit::cli::exit_code(e) {
        2 => input_error(py, message),
        130 => pyo3::exceptions::PyKeyboardInterrupt::new_err(message),
        _ if e.chain().any(|c| c.is::<rrfit::gpu::GpuError>()) => gpu_error(py, message),
        _ => raise(py, "RrfitError", (message,)),
    }
}

/// A value parsed with `FromStr`, or `InputError` naming the argument.
pub fn parse<T>(py: Python<'_>, name: &str, text: &str) -> PyResult<T>
where
    T: std::str::FromStr,
    T::Err: std::fmt::Display,
{
    text.parse()
        .map_err(|e| input_error(py, format!("{name}={text:?}: {e}")))
}

/// A clap value enum (the CLI's `--mode`, `--weights`, `--backend`) from its name.
pub fn value_enum<T: clap::ValueEnum>(py: Python<'_>, name: &str, text: &str) -> PyResult<T> {
    T::from_str(text, false).map_err(|_| {
        let names: Vec<String> = T::value_variants()
            .iter()
            .filter_map(|v| v.to_possible_value().map(|p| format!("{:?}", p.get_name())))
            .collect();
        input_error(
            py,
            format!("{name}={text:?} is not one of {}", names.join(", ")),
        )
    })
}
