//! Interrupted and resumed studies. A study's fits come in *units*, one `fit_scene` call each
//! (a material at a wavelength, one channel or a joint fit, one model). After each unit the
//! fits so far are saved in `resume.json` in the output folder; a study stopped by SIGINT
//! starts no new unit, reports what it has (marked incomplete) and `--resume DIR` takes the
//! saved units instead of fitting them again. Fits are deterministic for a seed and backend,
//! so a resumed study reports the same fits as one that ran straight through.

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};

use serde::{Deserialize, Serialize};

use crate::data::Scene;
use crate::fit::{FitError, FitMode, SceneFits, fit_scene, planned_fits};
use crate::gpu::GpuError;
use crate::io::{WriteError, write_atomic};
use crate::model::{Channel, ModelKind, ModelSpec};
use crate::search::Backend;

use super::{Failure, Progress, StudyOptions};

/// The resume file in a study's output folder.
pub const STATE_FILE: &str = "resume.json";
/// The layout of the resume file; a file of another version is not resumed from.
const STATE_VERSION: u32 = 1;
/// Test only: destroy the GPU device after this many fits, to exercise the CPU fallback.
pub const LOSE_DEVICE_ENV: &str = "RRFIT_TEST_LOSE_DEVICE_AFTER";

/// Why a study cannot be resumed.
#[derive(Debug, thiserror::Error)]
pub enum ResumeError {
    /// The folder holds no resume file.
    #[error("--resume {dir}: no {STATE_FILE} there (it is written by `rrfit study --out DIR`)")]
    Missing {
        /// The folder given to `--resume`.
        dir: String,
    },
    /// The resume file cannot be read, is not valid JSON of its layout, or is of another version.
    #[error("--resume {path}: not a resume file of this rrfit ({message})")]
    Unreadable {
        /// The resume file's path.
        path: String,
        /// What is wrong with it (the I/O or JSON error, or its layout version).
        message: String,
    },
    /// The saved fits are of another study (its fingerprint differs).
    #[error(
        "--resume {dir}: the saved fits are of other files or options; give the same files and \
         options as the interrupted study (or start afresh without --resume)"
    )]
    Mismatch {
        /// The folder given to `--resume`.
        dir: String,
    },
}

/// One unit of a study's fits.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct UnitKey {
    /// The data file (its data set's source).
    pub data_file: String,
    /// The scene's material label.
    pub material: String,
    /// The scene's wavelength in micrometres.
    pub wavelength_um: f64,
    /// The channels of the unit's scene: one, or several for the joint fit.
    pub channels: Vec<Channel>,
    /// The model fitted.
    pub model: ModelKind,
}

/// A unit whose fits are done, and where its searches ran.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct FinishedUnit {
    /// The unit's file, scene, channels and model.
    pub key: UnitKey,
    /// Where its searches ran: the GPU adapter's name, or "CPU".
    pub search_on: String,
    /// Its per-group and 'all' fits.
    pub fits: SceneFits,
}

/// The finished units of a study, with the fingerprint of its files and options.
#[derive(Clone, Debug, Default, Serialize, Deserialize)]
pub struct Checkpoint {
    /// The resume file's layout version; a file of another version is not resumed from.
    pub version: u32,
    /// The study's [`fingerprint()`]: a resumed study must have the same.
    pub fingerprint: String,
    /// The finished units, in the order they finished.
    pub units: Vec<FinishedUnit>,
}

impl Checkpoint {
    /// An empty checkpoint of the current layout for a study of `fingerprint`.
    pub fn new(fingerprint: String) -> Self {
        Self {
            version: STATE_VERSION,
            fingerprint,
            units: Vec::new(),
        }
    }

    /// The finished unit of `key`, if it was saved.
    pub fn find(&self, key: &UnitKey) -> Option<&FinishedUnit> {
        self.units.iter().find(|u| &u.key == key)
    }

    /// Reads `dir/resume.json` and checks that it belongs to a study of `fingerprint`.
    pub fn load(dir: &Path, fingerprint: &str) -> Result<Self, ResumeError> {
        let path = dir.join(STATE_FILE);
        let unreadable = |message: String| ResumeError::Unreadable {
            path: path.display().to_string(),
            message,
        };
        let text = std::fs::read_to_string(&path).map_err(|e| match e.kind() {
            std::io::ErrorKind::NotFound => ResumeError::Missing {
                dir: dir.display().to_string(),
            },
            _ => unreadable(e.to_string()),
        })?;
        let cp: Checkpoint = serde_json::from_str(&text).map_err(|e| unreadable(e.to_string()))?;
        if cp.version != STATE_VERSION {
            return Err(unreadable(format!("layout version {}", cp.version)));
        }
        if cp.fingerprint != fingerprint {
            return Err(ResumeError::Mismatch {
                dir: dir.display().to_string(),
            });
        }
        Ok(cp)
    }

    /// Writes `dir/resume.json` atomically.
    pub fn save(&self, dir: &Path) -> Result<(), WriteError> {
        let path = dir.join(STATE_FILE);
        let text = serde_json::to_string(self).map_err(|e| WriteError {
            path: path.display().to_string(),
            message: e.to_string(),
        })?;
        write_atomic(&path, text.as_bytes())
    }
}

/// 64-bit FNV-1a: a stable hash of the data files' bytes (std's hasher may change between
/// Rust releases).
fn fnv1a(bytes: &[u8]) -> u64 {
    bytes.iter().fold(0xcbf2_9ce4_8422_2325, |h, &b| {
        (h ^ u64::from(b)).wrapping_mul(0x0100_0000_01b3)
    })
}

/// What a resumed study must share with the one it goes on from: the files (by path and
/// content), how they were loaded (a Mueller file's material label, `--skip-bad`), the options
/// and the models compared.
pub fn fingerprint(
    files: &[PathBuf],
    load: &crate::data::LoadOptions,
    opts: &StudyOptions,
    models: &[ModelKind],
) -> String {
    let mut text = format!("{opts:?} {models:?} {load:?}");
    for f in files {
        let hash = std::fs::read(f).map_or(0, |b| fnv1a(&b));
        text.push_str(&format!(" {}:{hash:016x}", f.display()));
    }
    format!("{:016x}", fnv1a(text.as_bytes()))
}

/// A unit that an interrupted study did not fit.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Missing {
    /// The data file (its data set's source).
    pub data_file: String,
    /// The scene's material label.
    pub material: String,
    /// The scene's wavelength in micrometres.
    pub wavelength_um: f64,
    /// "ss", "ss+pp" (the joint fit), "ss (classic)" (`--models`).
    pub what: String,
    /// The fits the unit would have made.
    pub fits: usize,
}

/// How a study may be stopped, resumed and kept going when the GPU is lost.
pub struct Control<'a> {
    /// Set (by SIGINT) to start no new unit: the study returns what it has, incomplete.
    pub stop: Option<&'a AtomicBool>,
    /// The finished units so far: those of a resumed study at the start, then each new one.
    pub checkpoint: Checkpoint,
    /// Called after each new unit, e.g. to save the checkpoint.
    pub on_unit: &'a mut dyn FnMut(&Checkpoint),
    /// Warnings for the user (the GPU lost, the rest on the CPU).
    pub on_warning: &'a mut dyn FnMut(&str),
    /// Test only ([`LOSE_DEVICE_ENV`]): destroy the GPU device after this many fits.
    pub lose_device_after: Option<usize>,
    /// Set when the GPU device was lost (its error): the rest runs on the CPU twin.
    pub lost: Option<String>,
    /// Fits made so far (not those taken from the checkpoint).
    pub fits_done: usize,
    /// Fits taken from the checkpoint so far.
    pub fits_resumed: usize,
    /// The units not started because the study was stopped.
    pub missing: Vec<Missing>,
}

impl<'a> Control<'a> {
    /// No stop, nothing to resume from, no callbacks.
    pub fn new(
        on_unit: &'a mut dyn FnMut(&Checkpoint),
        on_warning: &'a mut dyn FnMut(&str),
    ) -> Self {
        Self {
            stop: None,
            checkpoint: Checkpoint::default(),
            on_unit,
            on_warning,
            lose_device_after: None,
            lost: None,
            fits_done: 0,
            fits_resumed: 0,
            missing: Vec::new(),
        }
    }

    /// Whether a stop was asked for (the `stop` flag is set): no new unit starts.
    pub fn stopped(&self) -> bool {
        self.stop.is_some_and(|s| s.load(Ordering::SeqCst))
    }
}

/// The test-only device loss of [`LOSE_DEVICE_ENV`], when set to a count.
pub fn lose_device_after_from_env() -> Option<usize> {
    std::env::var(LOSE_DEVICE_ENV).ok()?.trim().parse().ok()
}

/// What one unit is: its key, scene, model, the label of its progress messages and its
/// failure record's "what".
pub(crate) struct Unit<'s> {
    pub key: UnitKey,
    pub scene: &'s Scene,
    pub spec: ModelSpec,
    pub label: String,
    pub what: String,
}

impl Control<'_> {
    /// Runs one unit's fits, or takes them from the checkpoint; None when it failed (recorded
    /// in `failures`) or was not started (stopped: recorded in `missing`). When the GPU is lost
    /// the unit is fitted again on the CPU twin and so is every later one.
    pub(crate) fn run_unit(
        &mut self,
        gpu: &Backend<'_>,
        unit: &Unit<'_>,
        opts: &StudyOptions,
        failures: &mut Vec<Failure>,
        progress: &mut dyn FnMut(Progress<'_>),
    ) -> Option<FinishedUnit> {
        if let Some(done) = self.checkpoint.find(&unit.key) {
            self.fits_resumed += done.fits.fits.len();
            for f in &done.fits.fits {
                progress(Progress::Fit {
                    scene: &unit.label,
                    fit: f,
                });
            }
            return Some(done.clone());
        }
        let planned = planned_fits(unit.scene, &opts.space, FitMode::Both);
        if self.stopped() {
            self.missing.push(Missing {
                data_file: unit.key.data_file.clone(),
                material: unit.key.material.clone(),
                wavelength_um: unit.key.wavelength_um,
                what: unit.what.clone(),
                fits: planned,
            });
            return None;
        }
        let (result, on) = match self.fit_on(gpu, unit, opts, progress) {
            (Err(FitError::Gpu(e)), Backend::Gpu(_)) if self.device_lost(gpu, &e) => {
                // wgpu's messages span lines: one line for the warning and the report.
                let e = e
                    .to_string()
                    .split_whitespace()
                    .collect::<Vec<_>>()
                    .join(" ");
                (self.on_warning)(&format!(
                    "the GPU device was lost ({e}); {} and the rest of the study's fits run on \
                     the CPU twin",
                    unit.label
                ));
                self.lost = Some(e);
                self.fit_on(gpu, unit, opts, progress)
            }
            other => other,
        };
        match result {
            Ok(fits) => {
                let done = FinishedUnit {
                    key: unit.key.clone(),
                    search_on: searched_on(&on),
                    fits,
                };
                self.checkpoint.units.push(done.clone());
                (self.on_unit)(&self.checkpoint);
                Some(done)
            }
            Err(e) => {
                progress(Progress::Skipped {
                    scene: &unit.label,
                    fits: planned,
                });
                failures.push(Failure {
                    data_file: unit.key.data_file.clone(),
                    material: Some(unit.key.material.clone()),
                    wavelength_um: Some(unit.key.wavelength_um),
                    what: Some(unit.what.clone()),
                    message: e.to_string(),
                    input: matches!(
                        e,
                        FitError::NoFiniteStart { .. } | FitError::CrossInPlane { .. }
                    ),
                });
                None
            }
        }
    }

    /// The unit's fits on the GPU, or on the CPU twin once the GPU was lost; the backend used.
    fn fit_on<'b>(
        &mut self,
        gpu: &Backend<'b>,
        unit: &Unit<'_>,
        opts: &StudyOptions,
        progress: &mut dyn FnMut(Progress<'_>),
    ) -> (Result<SceneFits, FitError>, Backend<'b>) {
        let backend = match gpu {
            Backend::Gpu(g) if self.lost.is_none() => Backend::Gpu(g),
            _ => Backend::Cpu,
        };
        let lose_after = self.lose_device_after;
        let fits_done = &mut self.fits_done;
        let result = fit_scene(
            &backend,
            unit.scene,
            unit.spec,
            &opts.space,
            FitMode::Both,
            &opts.fit,
            &mut |f| {
                *fits_done += 1;
                progress(Progress::Fit {
                    scene: &unit.label,
                    fit: f,
                });
                if let (Backend::Gpu(g), Some(n)) = (&backend, lose_after)
                    && *fits_done == n
                {
                    g.context().device.destroy();
                }
            },
        );
        (result, backend)
    }

    /// Whether a GPU error means the device is gone (rather than a bad dispatch): the error
    /// says so, or a poll (which runs the device's lost callback) does.
    fn device_lost(&self, gpu: &Backend<'_>, e: &GpuError) -> bool {
        let lost = |g: &crate::search::GpuSearcher| {
            matches!(g.context().wait("a study"), Err(GpuError::DeviceLost(_)))
        };
        matches!(e, GpuError::DeviceLost(_)) || matches!(gpu, Backend::Gpu(g) if lost(g))
    }
}

/// Where a backend searches: the GPU adapter's name, or "CPU".
pub fn searched_on(backend: &Backend<'_>) -> String {
    match backend {
        Backend::Gpu(g) => g.context().adapter_name(),
        Backend::Cpu => "CPU".to_string(),
    }
}
