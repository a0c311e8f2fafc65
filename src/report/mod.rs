//! Reports of fits: tables in the thesis' layout, the JSON report, cross terms, figures.

pub mod compare;
pub mod cross;
pub mod figures;
pub(crate) mod hemisphere;
pub mod json;
pub mod plot;
pub mod tables;
