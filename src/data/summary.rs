//! What a data file holds: one entry per (material, wavelength, channel), and the text of
//! `rrfit scenes FILE`.

use std::fmt::Write as _;

use super::{Dataset, distinct_sorted, fmt_num, same_angle, same_wavelength};
use crate::model::Channel;

/// The rows of one material, wavelength and channel.
#[derive(Clone, Debug, PartialEq)]
pub struct SceneSummary {
    pub material: String,
    pub wavelength_um: f64,
    pub channel: Channel,
    /// Incident angles (ascending) with the number of points at each.
    pub theta_i_deg: Vec<(f64, usize)>,
}

impl SceneSummary {
    /// Total points over all incident angles.
    pub fn points(&self) -> usize {
        self.theta_i_deg.iter().map(|&(_, n)| n).sum()
    }
}

impl Dataset {
    /// One entry per (material, wavelength, channel): materials in order of first appearance,
    /// wavelengths ascending, channels in [`Channel`] order.
    pub fn summary(&self) -> Vec<SceneSummary> {
        let mut out = Vec::new();
        for material in self.materials() {
            let rows: Vec<_> = self
                .rows
                .iter()
                .filter(|r| r.material == material)
                .collect();
            let wavelengths =
                distinct_sorted(rows.iter().map(|r| r.wavelength_um), same_wavelength);
            for wl in wavelengths {
                for channel in Channel::ALL {
                    let sub: Vec<_> = rows
                        .iter()
                        .filter(|r| r.channel == channel && same_wavelength(r.wavelength_um, wl))
                        .collect();
                    if sub.is_empty() {
                        continue;
                    }
                    let angles = distinct_sorted(sub.iter().map(|r| r.theta_i_deg), same_angle);
                    let theta_i_deg = angles
                        .into_iter()
                        .map(|t| {
                            let n = sub.iter().filter(|r| same_angle(r.theta_i_deg, t)).count();
                            (t, n)
                        })
                        .collect();
                    out.push(SceneSummary {
                        material: material.clone(),
                        wavelength_um: wl,
                        channel,
                        theta_i_deg,
                    });
                }
            }
        }
        out
    }
}

/// Human-readable text for `rrfit scenes FILE`: totals, then per material and wavelength a
/// table of point counts (rows: channels; columns: incident angles).
///
/// ```text
/// nist.csv: 2160 rows, 1 material, 4 wavelengths, 5 polarizations
///
/// NIST PTFE, 0.351 um: 540 rows
///   theta_i_deg  0.001  15  30  45  60  75  total
///   ss              18  18  18  18  18  18    108
/// ```
pub fn render_summary(ds: &Dataset) -> String {
    let summary = ds.summary();
    let materials = ds.materials();
    let n_wl = ds.wavelengths().len();
    let n_ch = ds.channels().len();
    let plural =
        |n: usize, one: &str, many: &str| format!("{n} {}", if n == 1 { one } else { many });
    let mut s = String::new();
    let _ = writeln!(
        s,
        "{}: {}, {}, {}, {}",
        ds.source,
        plural(ds.rows.len(), "row", "rows"),
        plural(materials.len(), "material", "materials"),
        plural(n_wl, "wavelength", "wavelengths"),
        plural(n_ch, "polarization", "polarizations"),
    );

    // Group consecutive entries of one (material, wavelength).
    let mut i = 0;
    while let Some(first) = summary.get(i) {
        let mut j = i;
        while summary
            .get(j)
            .is_some_and(|e| e.material == first.material && e.wavelength_um == first.wavelength_um)
        {
            j += 1;
        }
        let block = summary.get(i..j).unwrap_or_default();
        i = j;

        let total: usize = block.iter().map(SceneSummary::points).sum();
        let _ = writeln!(
            s,
            "\n{}, {} um: {}",
            first.material,
            fmt_num(first.wavelength_um),
            plural(total, "row", "rows")
        );
        let angles = distinct_sorted(
            block
                .iter()
                .flat_map(|e| e.theta_i_deg.iter().map(|&(t, _)| t)),
            same_angle,
        );
        // Cells: header row then one row per channel.
        let mut table: Vec<Vec<String>> = Vec::new();
        let mut head = vec!["theta_i_deg".to_string()];
        head.extend(angles.iter().map(|&t| fmt_num(t)));
        head.push("total".to_string());
        table.push(head);
        for e in block {
            let mut row = vec![e.channel.name().to_string()];
            for &t in &angles {
                let cell = e
                    .theta_i_deg
                    .iter()
                    .find(|&&(a, _)| same_angle(a, t))
                    .map_or("-".to_string(), |&(_, n)| n.to_string());
                row.push(cell);
            }
            row.push(e.points().to_string());
            table.push(row);
        }
        let ncols = angles.len() + 2;
        let widths: Vec<usize> = (0..ncols)
            .map(|c| {
                table
                    .iter()
                    .filter_map(|r| r.get(c).map(String::len))
                    .max()
                    .unwrap_or(0)
            })
            .collect();
        for row in &table {
            let mut line = String::from(" ");
            for (c, cell) in row.iter().enumerate() {
                let w = widths.get(c).copied().unwrap_or(0);
                if c == 0 {
                    let _ = write!(line, " {cell:<w$}");
                } else {
                    let _ = write!(line, "  {cell:>w$}");
                }
            }
            let _ = writeln!(s, "{}", line.trim_end());
        }
    }
    s
}
