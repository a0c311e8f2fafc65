//! The f64 reference model (MODEL.md). Every formula here has a WGSL twin in `shaders/shared/`
//! with the same function name, in the same order; tests hold the two together.

pub(crate) mod angle_cache;
pub mod brdf;
pub(crate) mod channel;
pub mod complex;
pub mod distribution;
pub mod facet;
pub(crate) mod geometry;
pub mod gpu;
pub mod log_error;
pub mod params;
pub mod q;
pub(crate) mod q_lanes;

pub use brdf::{ModelKind, ModelSpec, ln_f};
pub use channel::{Channel, Convention};
pub use geometry::{Geometry, PointTerms};
pub use log_error::{EvalPoint, distinct_channels, log_error};
pub use params::{PARAM_NAMES, ParamSpace, Params};
