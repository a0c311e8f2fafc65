//! rrfit: fits polarimetric microfacet BRDF models with the Rayleigh-Rice polarization factor to
//! measured reflectance data.
//!
//! Data flow: `data` (load, validate, select a scene) -> `model` (the f64 reference) ->
//! `gpu` / `search` (candidate search) -> `refine` (Levenberg-Marquardt) -> `report`.

pub mod cli;
pub mod data;
pub mod fit;
pub mod gpu;
pub mod io;
pub mod model;
pub mod refine;
pub mod report;
pub mod search;
pub mod stability;
pub mod study;
pub mod synth;
#[cfg(feature = "viewer")]
pub mod viewer;
