//! The library's entry point: load a file, select a scene, fit it.
//!
//! ```no_run
//! use rrfit::{Channel, Fit, SceneSelector};
//!
//! let data = rrfit::load("examples/data/glossy_paint_rr_abc.csv")?;
//! let scene = data.select(&SceneSelector {
//!     channels: vec![Channel::Pp],
//!     ..Default::default()
//! })?;
//! let fits = Fit::new(&scene).seed(7).run()?;
//! for f in &fits.fits {
//!     println!("{}: delta {:.4}, n = {:.3}", f.label, f.log_error, f.params.n);
//! }
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```
//!
//! A [`Fit`] runs exactly what `rrfit fit` runs for the same scene and options: the same
//! defaults, the same search and refinement, the same results.

use std::path::Path;

use crate::cli::BackendChoice;
use crate::data::{DataError, Dataset, LoadOptions, Scene};
use crate::fit::{FitError, FitMode, FitOptions, FitResult, SceneFits, Weights, fit_scene};
use crate::gpu::GpuError;
use crate::model::{Convention, ModelKind, ModelSpec, ParamSpace};
use crate::search::Backend;

/// Loads a data file in either layout (ours or NIST's Mueller layout, detected by its
/// header), validating every row.
pub fn load(path: impl AsRef<Path>) -> Result<Dataset, DataError> {
    load_with(path, &LoadOptions::default())
}

/// [`load`] with the options for Mueller files (their material label, skipping rows that are
/// not physical).
pub fn load_with(path: impl AsRef<Path>, opts: &LoadOptions) -> Result<Dataset, DataError> {
    crate::data::load_file_with(path.as_ref(), opts).map(|l| l.dataset)
}

/// Why a [`Fit`] did not run.
#[derive(Debug, thiserror::Error)]
pub enum ApiError {
    /// The GPU asked for could not be opened.
    #[error(transparent)]
    Gpu(#[from] GpuError),
    /// The fit itself failed (bad options for this scene, no finite start).
    #[error(transparent)]
    Fit(#[from] FitError),
}

/// The fits of one scene, set up with the CLI's defaults and run by [`Fit::run`].
#[derive(Clone, Debug)]
pub struct Fit<'s> {
    scene: &'s Scene,
    spec: ModelSpec,
    space: ParamSpace,
    mode: FitMode,
    options: FitOptions,
    backend: BackendChoice,
}

impl<'s> Fit<'s> {
    /// The fits `rrfit fit` makes of `scene` with no options: the rr model in the thesis
    /// convention, the thesis bounds, per-group and 'all' fits, seed 1, `--backend auto`.
    pub fn new(scene: &'s Scene) -> Self {
        Self {
            scene,
            spec: ModelSpec::default(),
            space: ParamSpace::default(),
            mode: FitMode::default(),
            options: FitOptions::default(),
            backend: BackendChoice::default(),
        }
    }

    /// The model (`--model`).
    pub fn model(mut self, kind: ModelKind) -> Self {
        self.spec.kind = kind;
        self
    }

    /// The channel scale convention (`--convention`).
    pub fn convention(mut self, convention: Convention) -> Self {
        self.spec.convention = convention;
        self
    }

    /// Bounds and fixed parameters (`--bounds`, `--fix`).
    pub fn space(mut self, space: ParamSpace) -> Self {
        self.space = space;
        self
    }

    /// Per-group fits, the 'all' fit, or both (`--mode`).
    pub fn mode(mut self, mode: FitMode) -> Self {
        self.mode = mode;
        self
    }

    /// The seed of the search's Sobol sequence (`--seed`).
    pub fn seed(mut self, seed: u64) -> Self {
        self.options.seed = seed;
        self
    }

    /// Candidates of each search (`--candidates`).
    pub fn candidates(mut self, candidates: u64) -> Self {
        self.options.candidates = candidates;
        self
    }

    /// Refinement starts of each fit (`--top-k`).
    pub fn top_k(mut self, top_k: usize) -> Self {
        self.options.top_k = top_k;
        self
    }

    /// The weighting of 'all' and joint fits (`--weights`).
    pub fn weights(mut self, weights: Weights) -> Self {
        self.options.weights = weights;
        self
    }

    /// Where the search runs (`--backend`).
    pub fn backend(mut self, backend: BackendChoice) -> Self {
        self.backend = backend;
        self
    }

    /// Opens the backend and runs the fits.
    pub fn run(&self) -> Result<SceneFits, ApiError> {
        self.run_with_progress(&mut |_| {})
    }

    /// [`Fit::run`], calling `progress` after each fit.
    pub fn run_with_progress(
        &self,
        progress: &mut dyn FnMut(&FitResult),
    ) -> Result<SceneFits, ApiError> {
        let opened = self.backend.open()?;
        Ok(self.run_on(&opened.backend(), progress)?)
    }

    /// Runs the fits on a backend the caller opened (one GPU context for many scenes).
    pub fn run_on(
        &self,
        backend: &Backend<'_>,
        progress: &mut dyn FnMut(&FitResult),
    ) -> Result<SceneFits, FitError> {
        fit_scene(
            backend,
            self.scene,
            self.spec,
            &self.space,
            self.mode,
            &self.options,
            progress,
        )
    }
}
