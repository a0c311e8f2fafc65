//! rrfit: fits polarimetric microfacet BRDF models with the Rayleigh-Rice polarization factor to
//! measured reflectance data.
//!
//! Data flow: `data` (load, validate, select a scene) -> `model` (the f64 reference) ->
//! `gpu` / `search` (candidate search) -> `refine` (Levenberg-Marquardt) -> `report`.
//!
//! The entry point for a caller is [`Fit`] (see [`api`]): load a file with [`load`], select a
//! scene with [`SceneSelector`], fit it; `examples/` holds programs that do this.

#![warn(missing_docs)]

pub mod api;
pub mod cli;
pub mod data;
pub mod fit;
pub mod gpu;
pub(crate) mod io;
pub mod model;
pub mod refine;
pub mod report;
pub mod search;
pub mod stability;
pub mod study;
pub mod synth;
#[cfg(feature = "viewer")]
pub mod viewer;

pub use api::{ApiError, Fit, load, load_with};
pub use cli::{BackendChoice, OpenedBackend};
pub use data::{Dataset, LoadOptions, Scene, SceneSelector};
pub use fit::{FitMode, FitResult, FitScope, SceneFits, Strategy, TracePoint, Weights};
pub use model::{Channel, Convention, ModelKind, ModelSpec, ParamSpace, Params};
