//! Measured reflectance data: loading and validating the CSV files (`shared/data/README.md`),
//! choosing a fit scene from them, and summarising what a file holds.
//!
//! Layout (header required, exactly these columns in this order):
//!
//! ```text
//! material,wavelength_um,polarization,theta_i_deg,theta_s_deg,phi_s_deg,brdf
//! ```
//!
//! NIST's Mueller-matrix layout (`lambda,thetai,phi,thetar,phir,f_r11,...`) is accepted too,
//! detected by its header, and turned into five rows of ours per row (`mueller.rs`).
//!
//! Every row is validated; the first problem found is reported with its 1-based file line
//! (the header is line 1) and column name. Nothing here panics on any input bytes.

mod chunks;
pub mod groups;
mod load;
pub mod mueller;
mod scene;
mod summary;

pub use groups::{GroupRule, IncidenceGroup, IncidenceRange, ThetaBins};
pub use load::{
    load_file, load_file_with, load_geometry_file, parse_bytes, parse_bytes_with,
    parse_geometry_bytes,
};
pub use scene::{Point, Scene, SceneSelector};
pub use summary::{
    MAX_SUMMARY_LINES, MAX_SUMMARY_WIDTH, SceneSummary, render_loaded, render_summary,
};

use std::sync::Arc;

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

/// A scatter direction is in the plane of incidence when its azimuth is within this many
/// degrees of 0 or 180 (or theta_s is within it of 0).
pub const IN_PLANE_TOL_DEG: f64 = 1e-6;

/// Whether a direction (degrees, our convention) lies in the plane of incidence.
pub fn is_in_plane(theta_s_deg: f64, phi_s_deg: f64) -> bool {
    let phi = wrap_azimuth(phi_s_deg).abs();
    theta_s_deg.abs() <= IN_PLANE_TOL_DEG
        || phi <= IN_PLANE_TOL_DEG
        || 180.0 - phi <= IN_PLANE_TOL_DEG
}

/// An azimuth in degrees brought into (-180, 180]; values already there are returned as they are.
pub fn wrap_azimuth(deg: f64) -> f64 {
    if deg > -180.0 && deg <= 180.0 {
        return deg;
    }
    let r = deg.rem_euclid(360.0);
    if r > 180.0 { r - 360.0 } else { r }
}

/// How a data file is laid out (both are read by [`load_file`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Layout {
    /// Ours: `material,wavelength_um,polarization,theta_i_deg,theta_s_deg,phi_s_deg,brdf`.
    Rows,
    /// NIST's Mueller-matrix BRDF: one row per geometry, five channels each.
    Mueller,
}

/// Options of [`load_file_with`]; they concern Mueller files only.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct LoadOptions {
    /// The material label of a Mueller file's rows (default: the file's name, see
    /// [`mueller::default_material`]).
    pub material: Option<String>,
    /// Skip (and count) Mueller rows that are not physical instead of rejecting the file.
    pub skip_bad: bool,
}

/// A Mueller row left out by [`LoadOptions::skip_bad`].
#[derive(Clone, Debug, PartialEq)]
pub struct SkippedRow {
    /// 1-based file line.
    pub line: u64,
    /// What is not physical about it.
    pub reason: String,
}

/// A loaded file with how it was laid out and what was skipped.
#[derive(Clone, Debug, PartialEq)]
pub struct Loaded {
    /// The validated rows (each row of a Mueller file already turned into five, one per channel).
    pub dataset: Dataset,
    /// Which layout the header showed.
    pub layout: Layout,
    /// The Mueller rows left out under [`LoadOptions::skip_bad`], in file order; empty otherwise.
    pub skipped: Vec<SkippedRow>,
}

impl Loaded {
    /// One line saying how many rows were skipped (and the first of them), if any were.
    pub fn skipped_note(&self) -> Option<String> {
        let first = self.skipped.first()?;
        let n = self.skipped.len();
        Some(format!(
            "{}: skipped {n} Mueller row{} that {} not physical (first: line {}: {})",
            self.dataset.source,
            if n == 1 { "" } else { "s" },
            if n == 1 { "is" } else { "are" },
            first.line,
            first.reason
        ))
    }
}

/// One validated measurement row.
#[derive(Clone, Debug, PartialEq)]
pub struct Row {
    /// Free-text material label, never empty; a file may hold several materials (rows of one
    /// material share one label).
    pub material: Arc<str>,
    /// Wavelength in micrometres, > 0.
    pub wavelength_um: f64,
    /// The polarization channel (`polarization` column): incident state, then detected state.
    pub channel: Channel,
    /// Incident polar angle in degrees, 0 <= theta_i < 90.
    pub theta_i_deg: f64,
    /// Scatter polar angle in degrees, |theta_s| < 90; signed in-plane (> 0 on the specular side).
    pub theta_s_deg: f64,
    /// Scatter azimuth in degrees from the forward in-plane direction; 0 for in-plane rows.
    pub phi_s_deg: f64,
    /// Measured BRDF in sr^-1, > 0.
    pub brdf: f64,
    /// 1-based line number in the file (the header is line 1).
    pub line: u64,
}

/// A whole data file, validated.
#[derive(Clone, Debug, PartialEq)]
pub struct Dataset {
    /// The file path as given (or the label passed to [`parse_bytes`]).
    pub source: String,
    /// The measurement rows (each row of a Mueller file gives five, one per channel).
    pub rows: Vec<Row>,
}

/// One row of a geometry file (`rrfit eval`): only the three angle columns, degrees.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct GeometryRow {
    /// Incident polar angle in degrees, 0 <= theta_i < 90.
    pub theta_i_deg: f64,
    /// Scatter polar angle in degrees, |theta_s| < 90; signed in-plane (> 0 on the specular side).
    pub theta_s_deg: f64,
    /// Scatter azimuth in degrees from the forward in-plane direction; 0 for in-plane rows.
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
        /// The path as given.
        path: String,
        /// The operating system's error.
        source: std::io::Error,
    },
    /// The file's content is invalid at one line (and possibly one column).
    #[error("{file}:{line}: {}{message}", column_prefix(.column))]
    Invalid {
        /// The file path as given (or the label passed to [`parse_bytes`]).
        file: String,
        /// 1-based file line (the header is line 1).
        line: u64,
        /// The column's name; None when the problem is the whole line (such as its column count).
        column: Option<String>,
        /// What is wrong and what was expected.
        message: String,
    },
    /// The file is fine, but the requested scene is ambiguous or absent.
    #[error("{file}: {message}")]
    Selection {
        /// The file path as given (or the label passed to [`parse_bytes`]).
        file: String,
        /// Why no single scene matches, with the choices the file offers.
        message: String,
    },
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
            if !out.iter().any(|m| *m == *r.material) {
                out.push(r.material.to_string());
            }
        }
        out
    }

    /// Distinct wavelengths (within [`WAVELENGTH_REL_TOL`]), ascending.
    pub fn wavelengths(&self) -> Vec<f64> {
        distinct_sorted(self.rows.iter().map(|r| r.wavelength_um), same_wavelength)
    }

    /// The rows as a file in our layout (numbers in their shortest exact form, so that
    /// loading the text gives the same values).
    pub fn to_csv(&self) -> String {
        let mut out = String::with_capacity(64 * (self.rows.len() + 1));
        out.push_str(HEADER);
        out.push('\n');
        for r in &self.rows {
            let material = if r.material.contains([',', '"', '\n', '\r']) {
                format!("\"{}\"", r.material.replace('"', "\"\""))
            } else {
                r.material.to_string()
            };
            out.push_str(&format!(
                "{material},{},{},{},{},{},{}\n",
                r.wavelength_um, r.channel, r.theta_i_deg, r.theta_s_deg, r.phi_s_deg, r.brdf
            ));
        }
        out
    }

    /// Distinct channels, in [`Channel`] order.
    pub fn channels(&self) -> Vec<Channel> {
        let mut out: Vec<Channel> = self.rows.iter().map(|r| r.channel).collect();
        out.sort();
        out.dedup();
        out
    }
}

/// "1 material", "4 materials".
pub(crate) fn plural(n: usize, one: &str, many: &str) -> String {
    format!("{n} {}", if n == 1 { one } else { many })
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
