//! The interactive fit viewer (`rrfit view`): an eframe window (wgpu renderer, sharing its
//! wgpu device with the candidate search) in which a scene's data, the model curve of the
//! current parameters, fits, residuals, traces and cross terms are explored.
//!
//! State and computing are kept apart from the UI:
//! - `state`: plain structs (selection, parameters and locks, settings, results, error panel)
//!   and the actions on them;
//! - `views`: what the plots and tables show, computed from the state, no UI (`hemi_view`:
//!   the hemisphere view of out-of-plane scenes);
//! - `worker`: the fit pipeline (`fit::fit_scene`) on a thread, with progress and cancel;
//! - `files`: data files (bundled examples built in), parameter sets, reports, PNG export;
//! - `gpu`: eframe's device opened with the search's limits and shared with it;
//! - `app` and `panels`: the eframe app and its egui panels, which only read results.

pub(crate) mod app;
pub(crate) mod files;
pub mod gpu;
pub mod hemi_view;
pub(crate) mod overlay;
pub(crate) mod panels;
pub mod state;
pub(crate) mod views;
pub(crate) mod worker;

pub use app::{ViewerApp, ViewerOptions, run};
pub use state::ViewerState;
