//! `fit_scene`: the fits `rrfit fit` makes of a scene, returned as its JSON report.

use std::sync::{Arc, Mutex};

use pyo3::prelude::*;
use rrfit::cli::{BackendChoice, ModelArgs, OpenedBackend, SearchSettings};
use rrfit::fit::{FitMode, FitOptions, FitResult, Weights};
use rrfit::model::{ModelSpec, ParamSpace};

use crate::data::PyScene;
use crate::errors::{command_error, input_error, parse, value_enum};

/// What a fit is asked for, as the CLI's options give it.
struct FitSetup {
    spec: ModelSpec,
    space: ParamSpace,
    mode: FitMode,
    options: FitOptions,
    backend: BackendChoice,
}

/// The model, bounds and fixed parameters (`--model`, `--convention`, `--bounds`, `--fix`).
fn model_args(
    py: Python<'_>,
    model: &str,
    convention: &str,
    bounds: Option<String>,
    fix: Option<String>,
) -> PyResult<ModelArgs> {
    Ok(ModelArgs {
        model: parse(py, "model", model)?,
        convention: parse(py, "convention", convention)?,
        bounds,
        fix,
    })
}

/// The space of a fit, or `InputError` with the parameter error.
fn space_of(py: Python<'_>, m: &ModelArgs) -> PyResult<ParamSpace> {
    m.space().map_err(|e| input_error(py, e.to_string()))
}

/// How many fits `fit_scene` makes of this scene with these bounds and this mode (for a
/// progress bar's total).
#[pyfunction]
#[pyo3(signature = (scene, *, mode="both", bounds=None, fix=None))]
pub fn planned_fits(
    py: Python<'_>,
    scene: &PyScene,
    mode: &str,
    bounds: Option<String>,
    fix: Option<String>,
) -> PyResult<usize> {
    let space = space_of(py, &model_args(py, "rr", "thesis", bounds, fix)?)?;
    let mode = value_enum(py, "mode", mode)?;
    Ok(rrfit::fit::planned_fits(&scene.scene, &space, mode))
}

/// Fits a scene as `rrfit fit` does with the same options and returns the report JSON that
/// `rrfit fit --json` writes. The GIL is released while it runs; `on_fit(label, log_error)`
/// is called after each fit (its exceptions, and Ctrl-C, are raised when the fits end).
#[pyfunction]
#[pyo3(signature = (scene, *, model="rr", convention="thesis", bounds=None, fix=None,
    mode="both", candidates=None, top_k=None, seed=1, weights="points", backend="auto",
    on_fit=None))]
#[allow(clippy::too_many_arguments)]
pub fn fit_scene(
    py: Python<'_>,
    scene: &PyScene,
    model: &str,
    convention: &str,
    bounds: Option<String>,
    fix: Option<String>,
    mode: &str,
    candidates: Option<u64>,
    top_k: Option<usize>,
    seed: u64,
    weights: &str,
    backend: &str,
    on_fit: Option<Py<PyAny>>,
) -> PyResult<String> {
    let m = model_args(py, model, convention, bounds, fix)?;
    let defaults = FitOptions::default();
    let search = SearchSettings {
        candidates: candidates.unwrap_or(defaults.candidates),
        top_k: top_k.unwrap_or(defaults.top_k),
        seed,
        backend: value_enum(py, "backend", backend)?,
    };
    let setup = FitSetup {
        spec: m.spec(),
        space: space_of(py, &m)?,
        mode: value_enum(py, "mode", mode)?,
        options: FitOptions {
            weights: value_enum::<Weights>(py, "weights", weights)?,
            ..search
                .fit_options()
                .map_err(|e| input_error(py, e.to_string()))?
        },
        backend: search.backend,
    };
    let scene = scene.scene.clone();
    let mut callback = Callback::new(on_fit);
    let report = py.detach(|| run(&scene, &setup, &mut |f| callback.call(f)));
    callback.raise()?;
    report.map_err(|e| command_error(py, &e))
}

/// The backends opened in this process, by choice: the first fit on each pays for finding
/// the adapter (tens of milliseconds even for a software one) and building the pipelines.
static OPENED: Mutex<Vec<(BackendChoice, Arc<OpenedBackend>)>> = Mutex::new(Vec::new());

/// The backend for `choice`, opened once per process.
fn opened(choice: BackendChoice) -> Result<Arc<OpenedBackend>, rrfit::gpu::GpuError> {
    let mut opened = OPENED.lock().unwrap_or_else(|e| e.into_inner());
    if let Some((_, b)) = opened.iter().find(|(c, _)| *c == choice) {
        return Ok(b.clone());
    }
    let b = Arc::new(choice.open()?);
    opened.push((choice, b.clone()));
    Ok(b)
}

/// Forgets the opened backend of `choice` (after a GPU error: the next fit opens it anew).
fn forget(choice: BackendChoice) {
    let mut opened = OPENED.lock().unwrap_or_else(|e| e.into_inner());
    opened.retain(|(c, _)| *c != choice);
}

/// Opens (once per process) the backend `rrfit.fit` runs on for `backend` and says which it
/// is: {"search": "gpu"|"cpu", "device": ..., "why": ...}, as the report's `backend`.
#[pyfunction]
#[pyo3(signature = (backend="auto"))]
pub fn open_backend(py: Python<'_>, backend: &str) -> PyResult<String> {
    let choice: BackendChoice = value_enum(py, "backend", backend)?;
    let b = py
        .detach(|| opened(choice))
        .map_err(|e| command_error(py, &e.into()))?;
    Ok(b.json().to_string())
}

/// Fits and writes the report as `rrfit fit` does, on the process's opened backend.
fn run(
    scene: &rrfit::Scene,
    setup: &FitSetup,
    on_fit: &mut dyn FnMut(&FitResult),
) -> anyhow::Result<String> {
    let opened = opened(setup.backend)?;
    let fitted = fit_on(&opened, scene, setup, on_fit);
    if fitted
        .as_ref()
        .is_err_and(|e| e.chain().any(|c| c.is::<rrfit::gpu::GpuError>()))
    {
        forget(setup.backend);
    }
    fitted
}

fn fit_on(
    opened: &OpenedBackend,
    scene: &rrfit::Scene,
    setup: &FitSetup,
    on_fit: &mut dyn FnMut(&FitResult),
) -> anyhow::Result<String> {
    let sf = rrfit::fit::fit_scene(
        &opened.backend(),
        scene,
        setup.spec,
        &setup.space,
        setup.mode,
        &setup.options,
        on_fit,
    )?;
    let mut doc = rrfit::report::json::report_json(&scene.source, setup.spec, &scene.grouping, &sf);
    doc["backend"] = opened.json();
    Ok(serde_json::to_string(&doc)?)
}

/// The Python progress callback, called with the GIL held; its first error is kept.
struct Callback {
    function: Option<Py<PyAny>>,
    error: Option<PyErr>,
}

impl Callback {
    fn new(function: Option<Py<PyAny>>) -> Self {
        Self {
            function,
            error: None,
        }
    }

    fn call(&mut self, f: &FitResult) {
        if self.error.is_some() {
            return;
        }
        Python::attach(|py| {
            let called = match &self.function {
                Some(cb) => cb.call1(py, (f.label.as_str(), f.log_error)).map(drop),
                None => Ok(()),
            };
            self.error = called.and_then(|()| py.check_signals()).err();
        });
    }

    fn raise(self) -> PyResult<()> {
        self.error.map_or(Ok(()), Err)
    }
}
