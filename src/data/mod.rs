//! Measured reflectance data: loading and validating the CSV files (`shared/data/README.md`),
//! choosing a fit scene from them, and summarising what a file holds.
//!
//! Layout (header required, exactly these columns in this order):
//!
//! ```text
//! material,wavelength_um,polarization,theta_i_deg,theta_s_deg,phi_s_deg,brdf
//! ```
//!
//! Every row is validated; the first problem found is reported with its 1-based file line
//! (the header is line 1) and column name. Nothing here panics on any input bytes.

pub mod groups;
mod load;
mod scene;
mod summary;

pub use groups::{GroupRule, IncidenceGroup, IncidenceRange, ThetaBins};
pub use load::{load_file, load_geometry_file, parse_bytes, parse_geometry_bytes};
pub use scene::{Point, Scene, SceneSelector};
pub use summary::{SceneSummary, render_summary};

use crate::model::Channel;

/// The column names of a data file, in order.
pub const COLUMNS: [&str; 7] = [
    "material",
    "wavelength_um",
    "polarization",
    "theta_i_deg",
    "theta_s_deg",
    "phi_s_deg",
    "brdf",
];

/// The header line a data file must start with.
pub const HEADER: &str =
    "material,wavelength_um,polarization,theta_i_deg,theta_s_deg,phi_s_deg,brdf";

/// Two wavelengths are the same when they agree within this relative tolerance.
pub const WAVELENGTH_REL_TOL: f64 = 1e-9;

/// Two incident angles are the same when they agree within this many degrees.
pub const ANGLE_TOL_DEG: f64 = 1e-6;

/// One validated measurement row.
#[derive(Clone, Debug, PartialEq)]
pub struct Row {
    pub material: String,
    pub wavelength_um: f64,
    pub channel: Channel,
    pub theta_i_deg: f64,
    pub theta_s_deg: f64,
    pub phi_s_deg: f64,
    pub brdf: f64,
    /// 1-based line number in the file (the header is line 1).
    pub line: u64,
}

/// A whole data file, validated.
#[derive(Clone, Debug, PartialEq)]
pub struct Dataset {
    /// The file path as given (or the label passed to [`parse_bytes`]).
    pub source: String,
    pub rows: Vec<Row>,
}

/// One row of a geometry file (`rrfit eval`): only the three angle columns, degrees.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct GeometryRow {
    pub theta_i_deg: f64,
    pub theta_s_deg: f64,
    pub phi_s_deg: f64,
    /// 1-based line number in the file (the header is line 1).
    pub line: u64,
}

impl GeometryRow {
    /// The geometry in radians.
    pub fn geometry(&self) -> crate::model::Geometry {
        crate::model::Geometry::from_degrees(self.theta_i_deg, self.theta_s_deg, self.phi_s_deg)
    }
}

/// Why a file could not be loaded or a scene could not be selected.
#[derive(Debug, thiserror::Error)]
pub enum DataError {
    /// The file could not be read at all.
    #[error("cannot read {path}: {source}")]
    Io {
        path: String,
        source: std::io::Error,
    },
    /// The file's content is invalid at one line (and possibly one column).
    #[error("{file}:{line}: {}{message}", column_prefix(.column))]
    Invalid {
        file: String,
        line: u64,
        column: Option<String>,
        message: String,
    },
    /// The file is fine, but the requested scene is ambiguous or absent.
    #[error("{file}: {message}")]
    Selection { file: String, message: String },
}

impl DataError {
    /// The 1-based file line of an [`DataError::Invalid`] error.
    pub fn line(&self) -> Option<u64> {
        match self {
            DataError::Invalid { line, .. } => Some(*line),
            _ => None,
        }
    }

    /// The column name of an [`DataError::Invalid`] error, where there is one.
    pub fn column(&self) -> Option<&str> {
        match self {
            DataError::Invalid { column, .. } => column.as_deref(),
            _ => None,
        }
    }
}

fn column_prefix(column: &Option<String>) -> String {
    match column {
        Some(c) => format!("column '{c}': "),
        None => String::new(),
    }
}

impl Dataset {
    /// Distinct materials, in order of first appearance.
    pub fn materials(&self) -> Vec<String> {
        let mut out: Vec<String> = Vec::new();
        for r in &self.rows {
            if !out.iter().any(|m| m == &r.material) {
                out.push(r.material.clone());
            }
        }
        out
    }

    /// Distinct wavelengths (within [`WAVELENGTH_REL_TOL`]), ascending.
    pub fn wavelengths(&self) -> Vec<f64> {
        distinct_sorted(self.rows.iter().map(|r| r.wavelength_um), same_wavelength)
    }

    /// Distinct channels, in [`Channel`] order.
    pub fn channels(&self) -> Vec<Channel> {
        let mut out: Vec<Channel> = self.rows.iter().map(|r| r.channel).collect();
        out.sort();
        out.dedup();
        out
    }
}

/// Whether two wavelengths are the same within [`WAVELENGTH_REL_TOL`].
pub fn same_wavelength(a: f64, b: f64) -> bool {
    (a - b).abs() <= WAVELENGTH_REL_TOL * a.abs().max(b.abs())
}

/// Whether two angles (degrees) are the same within [`ANGLE_TOL_DEG`].
pub fn same_angle(a: f64, b: f64) -> bool {
    (a - b).abs() <= ANGLE_TOL_DEG
}

/// Distinct values (first representative of each group kept), ascending. `same` must be a
/// closeness test (true within a distance, false beyond it): then a representative that is
/// `same` as a value exists only if one of the value's two sorted neighbours is, so each value
/// costs a binary search (files of 10^4 distinct angles).
pub(crate) fn distinct_sorted(
    values: impl Iterator<Item = f64>,
    same: impl Fn(f64, f64) -> bool,
) -> Vec<f64> {
    let mut sorted: Vec<f64> = Vec::new();
    for v in values {
        let k = sorted.partition_point(|&o| o < v);
        let below = k.checked_sub(1).is_some_and(|j| same(sorted[j], v));
        let above = sorted.get(k).is_some_and(|&o| same(o, v));
        if !(below || above) {
            sorted.insert(k, v);
        }
    }
    sorted
}

/// Shortest decimal text for a number (`20`, `0.6328`, `1e-6` style is not used).
pub(crate) fn fmt_num(x: f64) -> String {
    format!("{x}")
}

/// `a, b, c` from numbers.
pub(crate) fn join_nums(xs: &[f64]) -> String {
    xs.iter()
        .map(|&x| fmt_num(x))
        .collect::<Vec<_>>()
        .join(", ")
}
