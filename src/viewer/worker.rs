//! The Fit button's work: the full pipeline (`fit::fit_scene`: search, refinement, diagnostics)
//! on a worker thread, one fit at a time, so that the window stays live. Progress is shared
//! through a mutex; cancel is an atomic flag checked between fits (a fit that has started runs
//! to its end). A panic in the pipeline is caught and reported as an error.

use std::panic::{AssertUnwindSafe, catch_unwind};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc::{Receiver, TryRecvError, channel};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::Instant;

use crate::data::Scene;
use crate::fit::{FitError, FitMode, FitOptions, FitResult, SceneFits, fit_scene};
use crate::gpu::context::is_software;
use crate::gpu::{AdapterPolicy, GpuError};
use crate::model::{ModelSpec, ParamSpace};
use crate::search::Backend;
use crate::search::GpuSearcher;

use crate::cli::BackendChoice;

/// Everything a run needs, owned, so it can move to the worker.
pub struct FitRequest {
    pub scene: Scene,
    pub spec: ModelSpec,
    pub space: ParamSpace,
    pub mode: FitMode,
    pub options: FitOptions,
    pub backend: BackendChoice,
    /// A searcher already open (the window's device, or one opened by an earlier run).
    pub gpu: Option<Arc<GpuSearcher>>,
}

/// How far a run has come.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct FitProgress {
    pub done: usize,
    pub total: usize,
    /// The fit under way ("20", "all"), empty before the first.
    pub current: String,
    /// What the search runs on, once known.
    pub backend: String,
    /// (label, delta) of the fits done so far.
    pub finished: Vec<(String, f64)>,
}

/// How a run ended.
pub enum FitOutcome {
    /// Every fit was made (`cancelled` false), or the run was cancelled after the fits in
    /// `fits` (`cancelled` true).
    Done {
        fits: SceneFits,
        cancelled: bool,
        backend: String,
        seconds: f64,
    },
    Failed {
        message: String,
    },
}

/// What the worker hands back: the outcome, and a GPU searcher it opened (to keep for later
/// runs).
pub struct FitReturn {
    pub outcome: FitOutcome,
    pub opened_gpu: Option<Arc<GpuSearcher>>,
}

/// A run on its worker thread.
pub struct FitJob {
    cancel: Arc<AtomicBool>,
    progress: Arc<Mutex<FitProgress>>,
    rx: Receiver<FitReturn>,
    handle: Option<JoinHandle<()>>,
    started: Instant,
}

impl FitJob {
    /// Starts the run; `wake` is called after each fit and at the end (the app asks for a
    /// repaint there).
    pub fn start(req: FitRequest, wake: impl Fn() + Send + 'static) -> Self {
        let cancel = Arc::new(AtomicBool::new(false));
        let progress = Arc::new(Mutex::new(FitProgress {
            total: fit_count(req.mode, req.scene.groups().len()),
            ..Default::default()
        }));
        let (tx, rx) = channel();
        let (c, p) = (cancel.clone(), progress.clone());
        let handle = std::thread::Builder::new()
            .name("rrfit-fit".into())
            .spawn(move || {
                let result = catch_unwind(AssertUnwindSafe(|| run(req, &c, &p, &wake)));
                let ret = result.unwrap_or_else(|panic| FitReturn {
                    outcome: FitOutcome::Failed {
                        message: format!(
                            "the fit stopped on an internal error: {}",
                            panic_text(panic.as_ref())
                        ),
                    },
                    opened_gpu: None,
                });
                let _ = tx.send(ret);
                wake();
            });
        let handle = match handle {
            Ok(h) => Some(h),
            Err(e) => {
                // No thread: report it through the channel like any other failure.
                let (tx, rx2) = channel();
                let _ = tx.send(FitReturn {
                    outcome: FitOutcome::Failed {
                        message: format!("cannot start the fit thread: {e}"),
                    },
                    opened_gpu: None,
                });
                return Self {
                    cancel,
                    progress,
                    rx: rx2,
                    handle: None,
                    started: Instant::now(),
                };
            }
        };
        Self {
            cancel,
            progress,
            rx,
            handle,
            started: Instant::now(),
        }
    }

    /// Asks the run to stop after the fit under way.
    pub fn cancel(&self) {
        self.cancel.store(true, Ordering::Relaxed);
    }

    pub fn is_cancelling(&self) -> bool {
        self.cancel.load(Ordering::Relaxed)
    }

    pub fn progress(&self) -> FitProgress {
        self.progress.lock().map(|p| p.clone()).unwrap_or_default()
    }

    /// Seconds since the start.
    pub fn elapsed(&self) -> f64 {
        self.started.elapsed().as_secs_f64()
    }

    /// The outcome, once the run has ended (the thread is joined then).
    pub fn poll(&mut self) -> Option<FitReturn> {
        match self.rx.try_recv() {
            Ok(ret) => {
                if let Some(h) = self.handle.take() {
                    let _ = h.join();
                }
                Some(ret)
            }
            Err(TryRecvError::Empty) => None,
            Err(TryRecvError::Disconnected) => Some(FitReturn {
                outcome: FitOutcome::Failed {
                    message: "the fit thread ended without a result".into(),
                },
                opened_gpu: None,
            }),
        }
    }
}

fn fit_count(mode: FitMode, angles: usize) -> usize {
    match mode {
        FitMode::PerAngle => angles,
        FitMode::All => 1,
        FitMode::Both => angles + 1,
    }
}

fn panic_text(p: &(dyn std::any::Any + Send)) -> String {
    p.downcast_ref::<&str>()
        .map(|s| s.to_string())
        .or_else(|| p.downcast_ref::<String>().cloned())
        .unwrap_or_else(|| "unknown panic".into())
}

/// Picks the searcher: the one given, else one opened here. As in the CLI, auto falls back to
/// the CPU when no adapter is found and passes over software renderers (the CPU twin is faster).
fn open_backend(
    pref: BackendChoice,
    given: Option<Arc<GpuSearcher>>,
) -> Result<(Option<Arc<GpuSearcher>>, bool, String), GpuError> {
    let auto = pref == BackendChoice::Auto;
    let software = |name: &str| format!("CPU (auto: {name} is a software renderer)");
    if pref == BackendChoice::Cpu {
        return Ok((None, false, "CPU".into()));
    }
    if let Some(g) = given {
        let name = g.context().adapter_name();
        if auto && is_software(&g.context().adapter_info) {
            return Ok((None, false, software(&name)));
        }
        return Ok((Some(g), false, name));
    }
    let policy = if auto {
        AdapterPolicy::Hardware
    } else {
        AdapterPolicy::Any
    };
    match GpuSearcher::open(policy) {
        Ok(g) => {
            let name = g.context().adapter_name();
            Ok((Some(Arc::new(g)), true, name))
        }
        Err(GpuError::NoAdapter(m)) if auto => {
            Ok((None, false, format!("CPU (no GPU adapter{m})")))
        }
        Err(GpuError::SoftwareAdapter(name)) if auto => Ok((None, false, software(&name))),
        Err(e) => Err(e),
    }
}

fn run(
    req: FitRequest,
    cancel: &AtomicBool,
    progress: &Mutex<FitProgress>,
    wake: &(dyn Fn() + Send),
) -> FitReturn {
    let t0 = Instant::now();
    let (gpu, opened, backend_name) = match open_backend(req.backend, req.gpu.clone()) {
        Ok(b) => b,
        Err(e) => {
            return FitReturn {
                outcome: FitOutcome::Failed {
                    message: e.to_string(),
                },
                opened_gpu: None,
            };
        }
    };
    if let Ok(mut p) = progress.lock() {
        p.backend = backend_name.clone();
    }
    let opened_gpu = if opened { gpu.clone() } else { None };
    let backend = match &gpu {
        Some(g) => Backend::Gpu(g),
        None => Backend::Cpu,
    };
    let scene = &req.scene;
    // One fit_scene call per fit, so that cancel can act between fits.
    let mut parts: Vec<(Scene, FitMode)> = Vec::new();
    if matches!(req.mode, FitMode::PerAngle | FitMode::Both) {
        parts.extend(
            scene
                .groups()
                .iter()
                .map(|g| (scene.group_scene(g), FitMode::PerAngle)),
        );
    }
    if matches!(req.mode, FitMode::All | FitMode::Both) {
        parts.push((scene.clone(), FitMode::All));
    }
    let mut fits: Vec<FitResult> = Vec::new();
    let mut skipped = Vec::new();
    let mut setup_s = 0.0;
    let mut cancelled = false;
    for (sub, mode) in &parts {
        if cancel.load(Ordering::Relaxed) {
            cancelled = true;
            break;
        }
        if let Ok(mut p) = progress.lock() {
            p.current = match mode {
                FitMode::All => "all".into(),
                _ => sub
                    .groups()
                    .first()
                    .map(|g| g.label.clone())
                    .unwrap_or_default(),
            };
        }
        let r = fit_scene(
            &backend,
            sub,
            req.spec,
            &req.space,
            *mode,
            &req.options,
            &mut |_| {},
        );
        match r {
            Ok(sf) => {
                if let Ok(mut p) = progress.lock() {
                    p.done += 1;
                    p.finished
                        .extend(sf.fits.iter().map(|f| (f.label.clone(), f.log_error)));
                }
                setup_s += sf.setup_s;
                fits.extend(sf.fits);
                skipped.extend(sf.skipped);
                wake();
            }
            Err(e) => {
                return FitReturn {
                    outcome: FitOutcome::Failed {
                        message: fit_error_text(&e, &fits),
                    },
                    opened_gpu,
                };
            }
        }
    }
    FitReturn {
        outcome: FitOutcome::Done {
            fits: SceneFits {
                material: scene.material.clone(),
                wavelength_um: scene.wavelength_um,
                channels: scene.channels.clone(),
                convention: req.spec.convention,
                truncate_backscatter: scene.truncate_backscatter,
                setup_s,
                fits,
                skipped,
                notes: scene.grouping_note.iter().cloned().collect(),
            },
            cancelled,
            backend: backend_name,
            seconds: t0.elapsed().as_secs_f64(),
        },
        opened_gpu,
    }
}

fn fit_error_text(e: &FitError, done: &[FitResult]) -> String {
    if done.is_empty() {
        e.to_string()
    } else {
        format!("{e} (after {} fits)", done.len())
    }
}
