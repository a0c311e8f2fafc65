//! NIST's Mueller-matrix BRDF layout (`shared/data/README.md`, `raw/PTFE.data.csv`):
//!
//! ```text
//! lambda,thetai,phi,thetar,phir,f_r11,f_r12/f_r11,...,f_r44/f_r11
//! ```
//!
//! One row is a whole Mueller BRDF at one geometry: f_r11 in sr^-1 and the 15 other elements
//! normalized by it (m_ij). Each row becomes five rows of our layout (ss, sp, ps, pp,
//! unpolarized) with Stokes S1 = I_s - I_p, and its geometry is rotated into our convention
//! (azimuths from the forward in-plane direction, in-plane rows signed).

use std::sync::Arc;

use super::load::{Duplicates, Rec, Records, field_str, parse_number};
use super::{
    DataError, Dataset, GeometryRow, IN_PLANE_TOL_DEG, Layout, LoadOptions, Loaded, Row,
    SkippedRow, wrap_azimuth,
};
use crate::model::Channel;

/// The column names of a Mueller file, in order.
pub const MUELLER_COLUMNS: [&str; 21] = [
    "lambda",
    "thetai",
    "phi",
    "thetar",
    "phir",
    "f_r11",
    "f_r12/f_r11",
    "f_r13/f_r11",
    "f_r14/f_r11",
    "f_r21/f_r11",
    "f_r22/f_r11",
    "f_r23/f_r11",
    "f_r24/f_r11",
    "f_r31/f_r11",
    "f_r32/f_r11",
    "f_r33/f_r11",
    "f_r34/f_r11",
    "f_r41/f_r11",
    "f_r42/f_r11",
    "f_r43/f_r11",
    "f_r44/f_r11",
];

/// A normalized Mueller element m_ij of a physical matrix lies in [-1, 1]; measured ones may
/// exceed that by this much (noise) before the row counts as not physical.
pub const MUELLER_ELEMENT_TOL: f64 = 0.05;

/// One row of a Mueller file, as stored (degrees, micrometres).
#[derive(Clone, Debug, PartialEq)]
pub struct MuellerRow {
    /// `lambda`: wavelength in micrometres, > 0.
    pub wavelength_um: f64,
    /// `thetai`: incident polar angle, |thetai| < 90; negative means the source at `phi + 180`.
    pub thetai_deg: f64,
    /// `phi`: the source's azimuth in NIST's frame when thetai > 0 (0 in NIST's files).
    pub phi_deg: f64,
    /// `thetar`: scatter polar angle, |thetar| < 90; negative means the azimuth `phir + 180`.
    pub thetar_deg: f64,
    /// `phir`: scatter azimuth in NIST's frame (the specular direction at 0 in NIST's files).
    pub phir_deg: f64,
    /// The Mueller BRDF element f_r11 in sr^-1.
    pub f11: f64,
    /// The normalized elements m_ij = f_rij / f_r11 in file order: m12, m13, ..., m44.
    pub m: [f64; 15],
    /// 1-based line number in the file (the header is line 1).
    pub line: u64,
}

/// Why a Mueller row is not physical.
#[derive(Clone, Debug, PartialEq)]
pub enum Unphysical {
    /// |m_ij| > 1 + [`MUELLER_ELEMENT_TOL`]; `i`, `j` are 1-based.
    Element {
        /// Row of the element, 1..=4.
        i: usize,
        /// Column of the element, 1..=4.
        j: usize,
        /// The normalized element m_ij as read.
        value: f64,
    },
    /// A channel computed from the matrix is not positive.
    Channel {
        /// The channel that is not positive (the first found; f_r11 is checked first).
        channel: Channel,
        /// Its value in sr^-1.
        value: f64,
    },
}

impl Unphysical {
    /// The file column at fault, where there is one.
    pub fn column(&self) -> Option<String> {
        match self {
            Unphysical::Element { i, j, .. } => Some(format!("f_r{i}{j}/f_r11")),
            Unphysical::Channel { channel, .. } if *channel == Channel::Unpolarized => {
                Some("f_r11".to_string())
            }
            Unphysical::Channel { .. } => None,
        }
    }
}

impl std::fmt::Display for Unphysical {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Unphysical::Element { i, j, value } => write!(
                f,
                "m{i}{j} = {value} is not physical: a normalized Mueller element lies in \
                 [-1, 1] (accepted up to |m{i}{j}| <= {})",
                1.0 + MUELLER_ELEMENT_TOL
            ),
            Unphysical::Channel { channel, value } => write!(
                f,
                "the {channel} channel {} = {value} is not positive: a physical Mueller BRDF \
                 gives every channel > 0 ({})",
                channel_formula(*channel),
                channel_condition(*channel)
            ),
        }
    }
}

fn channel_formula(c: Channel) -> &'static str {
    match c {
        Channel::Ss => "f11(1+m12+m21+m22)/2",
        Channel::Sp => "f11(1+m12-m21-m22)/2",
        Channel::Ps => "f11(1-m12+m21-m22)/2",
        Channel::Pp => "f11(1-m12-m21+m22)/2",
        Channel::Unpolarized => "f_r11",
    }
}

fn channel_condition(c: Channel) -> &'static str {
    match c {
        Channel::Ss => "1 + m12 + m21 + m22 > 0",
        Channel::Sp => "1 + m12 > m21 + m22",
        Channel::Ps => "1 + m21 > m12 + m22",
        Channel::Pp => "1 + m22 > m12 + m21",
        Channel::Unpolarized => "f_r11 > 0",
    }
}

/// The four polarized channels from f11 and the normalized m12, m21, m22 (Stokes S1 = I_s -
/// I_p): ss, sp, ps, pp in this order.
pub fn polarized_channels(f11: f64, m12: f64, m21: f64, m22: f64) -> [f64; 4] {
    [
        f11 * (1.0 + m12 + m21 + m22) / 2.0,
        f11 * (1.0 + m12 - m21 - m22) / 2.0,
        f11 * (1.0 - m12 + m21 - m22) / 2.0,
        f11 * (1.0 - m12 - m21 + m22) / 2.0,
    ]
}

impl MuellerRow {
    /// The normalized element m_ij (1-based; m11 = 1).
    pub fn element(&self, i: usize, j: usize) -> f64 {
        if !(1..=4).contains(&i) || !(1..=4).contains(&j) {
            return f64::NAN;
        }
        match 4 * (i - 1) + (j - 1) {
            0 => 1.0,
            flat => self.m.get(flat - 1).copied().unwrap_or(f64::NAN),
        }
    }

    /// The five channels in [`Channel::ALL`] order.
    pub fn channels(&self) -> [(Channel, f64); 5] {
        let [ss, sp, ps, pp] = polarized_channels(
            self.f11,
            self.element(1, 2),
            self.element(2, 1),
            self.element(2, 2),
        );
        [
            (Channel::Ss, ss),
            (Channel::Sp, sp),
            (Channel::Ps, ps),
            (Channel::Pp, pp),
            (Channel::Unpolarized, self.f11),
        ]
    }

    /// The first reason the matrix is not physical: elements in file order, then channels.
    pub fn check_physical(&self) -> Result<(), Unphysical> {
        for (k, &value) in self.m.iter().enumerate() {
            if value.abs() > 1.0 + MUELLER_ELEMENT_TOL {
                let flat = k + 1;
                return Err(Unphysical::Element {
                    i: flat / 4 + 1,
                    j: flat % 4 + 1,
                    value,
                });
            }
        }
        if self.f11 <= 0.0 {
            return Err(Unphysical::Channel {
                channel: Channel::Unpolarized,
                value: self.f11,
            });
        }
        match self.channels().into_iter().find(|&(_, v)| v <= 0.0) {
            Some((channel, value)) => Err(Unphysical::Channel { channel, value }),
            None => Ok(()),
        }
    }

    /// The geometry in our convention: theta_i = |thetai|, phi_s the azimuth from the forward
    /// in-plane direction, in-plane rows (within [`IN_PLANE_TOL_DEG`]) signed with phi_s = 0.
    ///
    /// A negative polar angle stands for the opposite azimuth, so the source sits at azimuth
    /// `phi + 180` when thetai <= 0 (NIST's files: thetai < 0, phi = 0) and at `phi` otherwise.
    pub fn geometry(&self) -> GeometryRow {
        let source_az = if self.thetai_deg <= 0.0 {
            self.phi_deg + 180.0
        } else {
            self.phi_deg
        };
        let forward = wrap_azimuth(source_az + 180.0);
        let (thetar, phir) = if self.thetar_deg < 0.0 {
            (-self.thetar_deg, self.phir_deg + 180.0)
        } else {
            (self.thetar_deg, self.phir_deg)
        };
        let phi_s = wrap_azimuth(phir - forward);
        let (theta_s_deg, phi_s_deg) = if phi_s.abs() <= IN_PLANE_TOL_DEG {
            (thetar, 0.0)
        } else if 180.0 - phi_s.abs() <= IN_PLANE_TOL_DEG {
            (-thetar, 0.0)
        } else {
            (thetar, phi_s)
        };
        GeometryRow {
            theta_i_deg: self.thetai_deg.abs(),
            theta_s_deg,
            phi_s_deg,
            line: self.line,
        }
    }
}

/// Whether a header (trimmed names) is the Mueller layout's.
pub(super) fn is_mueller_header(names: &[String]) -> bool {
    names.len() == MUELLER_COLUMNS.len() && names.iter().zip(MUELLER_COLUMNS).all(|(n, c)| n == c)
}

/// The header line of a Mueller file.
pub fn mueller_header() -> String {
    MUELLER_COLUMNS.join(",")
}

/// The material of a Mueller file's rows: the option, else the file name without `.csv` and
/// without NIST's `.data` suffix (`PTFE.data.csv` -> `PTFE`).
pub fn default_material(source: &str) -> String {
    let name = std::path::Path::new(source)
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    let mut stem = name.as_str();
    for suffix in [".csv", ".CSV", ".data"] {
        stem = stem.strip_suffix(suffix).unwrap_or(stem);
    }
    if stem.trim().is_empty() {
        "mueller".to_string()
    } else {
        stem.to_string()
    }
}

/// Reads and checks one Mueller record (numbers and angle ranges; not yet physics).
fn parse_record(rec: &Rec, source: &str) -> Result<MuellerRow, DataError> {
    let invalid = |column: Option<&str>, message: String| DataError::Invalid {
        file: source.to_string(),
        line: rec.line,
        column: column.map(str::to_string),
        message,
    };
    if rec.fields.len() != MUELLER_COLUMNS.len() {
        let n = rec.fields.len();
        return Err(invalid(
            None,
            format!(
                "found {n} column{}, expected {} as in NIST's Mueller header ({})",
                if n == 1 { "" } else { "s" },
                MUELLER_COLUMNS.len(),
                mueller_header()
            ),
        ));
    }
    let mut v = [0.0f64; 21];
    for (slot, (col, name)) in v.iter_mut().zip(MUELLER_COLUMNS.iter().enumerate()) {
        let text = field_str(rec, col, name, source)?;
        *slot = parse_number(text, name, rec.line, source)?;
    }
    let [
        wavelength_um,
        thetai_deg,
        phi_deg,
        thetar_deg,
        phir_deg,
        f11,
        m @ ..,
    ] = v;
    if wavelength_um <= 0.0 {
        return Err(invalid(
            Some("lambda"),
            format!(
                "lambda = {wavelength_um} is not positive; expected a wavelength > 0 in micrometres"
            ),
        ));
    }
    for (name, value) in [("thetai", thetai_deg), ("thetar", thetar_deg)] {
        if value.abs() >= 90.0 {
            return Err(invalid(
                Some(name),
                format!(
                    "{name} = {value} is outside (-90, 90); expected a polar angle in degrees \
                     with |{name}| < 90"
                ),
            ));
        }
    }
    Ok(MuellerRow {
        wavelength_um,
        thetai_deg,
        phi_deg,
        thetar_deg,
        phir_deg,
        f11,
        m,
        line: rec.line,
    })
}

/// The data rows of a Mueller file whose header has been read and recognised.
pub(super) fn parse_rows(
    reader: &mut Records<'_>,
    header_line: u64,
    source: &str,
    opts: &LoadOptions,
) -> Result<Loaded, DataError> {
    reader.names = MUELLER_COLUMNS.iter().map(|c| c.to_string()).collect();
    let material: Arc<str> = opts
        .material
        .clone()
        .unwrap_or_else(|| default_material(source))
        .into();
    let mut rows: Vec<Row> = Vec::new();
    let mut skipped: Vec<SkippedRow> = Vec::new();
    let mut duplicates = Duplicates::default();
    let mut seen_any = false;
    while let Some(rec) = reader.next_record()? {
        seen_any = true;
        let m = parse_record(&rec, source)?;
        if let Err(why) = m.check_physical() {
            if opts.skip_bad {
                skipped.push(SkippedRow {
                    line: m.line,
                    reason: why.to_string(),
                });
                continue;
            }
            return Err(DataError::Invalid {
                file: source.to_string(),
                line: m.line,
                column: why.column(),
                message: format!(
                    "{why}; fix or remove the row, or pass --skip-bad to skip such rows"
                ),
            });
        }
        let g = m.geometry();
        for (channel, brdf) in m.channels() {
            let row = Row {
                material: material.clone(),
                wavelength_um: m.wavelength_um,
                channel,
                theta_i_deg: g.theta_i_deg,
                theta_s_deg: g.theta_s_deg,
                phi_s_deg: g.phi_s_deg,
                brdf,
                line: m.line,
            };
            duplicates.check(&rows, &row, source)?;
            rows.push(row);
        }
    }
    if rows.is_empty() {
        let message = if seen_any {
            format!(
                "all {} rows were skipped as not physical (--skip-bad); no data left",
                skipped.len()
            )
        } else {
            "the file has a header but no data rows; add at least one measurement row after \
             the header"
                .to_string()
        };
        return Err(DataError::Invalid {
            file: source.to_string(),
            line: header_line.saturating_add(1),
            column: None,
            message,
        });
    }
    Ok(Loaded {
        dataset: Dataset {
            source: source.to_string(),
            rows,
        },
        layout: Layout::Mueller,
        skipped,
    })
}

/// The geometries of a Mueller file (`rrfit eval`): one per row, in our convention.
pub(super) fn parse_geometry(
    reader: &mut Records<'_>,
    source: &str,
) -> Result<Vec<GeometryRow>, DataError> {
    reader.names = MUELLER_COLUMNS.iter().map(|c| c.to_string()).collect();
    let mut out = Vec::new();
    while let Some(rec) = reader.next_record()? {
        out.push(parse_record(&rec, source)?.geometry());
    }
    Ok(out)
}
