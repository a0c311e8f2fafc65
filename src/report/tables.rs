//! Parameter and cross-term tables in the thesis' layout (Tables 3-5), for the terminal and
//! for markdown.

use crate::fit::{FitResult, MIN_POINTS_PER_FREE_PARAM, SceneFits, angle_label};
use crate::model::PARAM_NAMES;
use crate::refine::StderrMethod;

/// A table as rows of cells; rendered aligned for the terminal or as markdown.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Table {
    /// The column headings.
    pub header: Vec<String>,
    /// The rows, one cell per column.
    pub rows: Vec<Vec<String>>,
    /// One-line notes printed below the table.
    pub notes: Vec<String>,
}

impl Table {
    /// The table as aligned plain text (first column left, the others right), notes indented below.
    pub fn terminal(&self) -> String {
        let cols = self.header.len();
        let mut width = vec![0usize; cols];
        for row in std::iter::once(&self.header).chain(&self.rows) {
            for (w, c) in width.iter_mut().zip(row) {
                *w = (*w).max(c.chars().count());
            }
        }
        let line = |row: &Vec<String>| {
            let cells: Vec<String> = row
                .iter()
                .zip(&width)
                .enumerate()
                .map(|(i, (c, w))| {
                    if i == 0 {
                        format!("{c:<w$}")
                    } else {
                        format!("{c:>w$}")
                    }
                })
                .collect();
            cells.join("  ").trim_end().to_string() + "\n"
        };
        let mut s = line(&self.header);
        for r in &self.rows {
            s.push_str(&line(r));
        }
        for n in &self.notes {
            s.push_str(&format!("  {n}\n"));
        }
        s
    }

    /// The table in markdown, the notes as a bullet list below it.
    pub fn markdown(&self) -> String {
        let mut s = format!("| {} |\n", self.header.join(" | "));
        s.push_str(&format!("|{}\n", " --- |".repeat(self.header.len())));
        for r in &self.rows {
            s.push_str(&format!("| {} |\n", r.join(" | ")));
        }
        if !self.notes.is_empty() {
            s.push('\n');
            for n in &self.notes {
                s.push_str(&format!("- {n}\n"));
            }
        }
        s
    }
}

/// A parameter value with three decimals (the thesis' precision), or in scientific notation
/// when that would print 0.000 for a non-zero value; '*' marks a parameter at a bound.
pub fn param_cell(v: f64, at_bound: bool) -> String {
    let s = if v != 0.0 && v.abs() < 5e-4 {
        format!("{v:.1e}")
    } else {
        format!("{v:.3}")
    };
    if at_bound { format!("{s}*") } else { s }
}

fn param_cells(f: &FitResult) -> Vec<String> {
    PARAM_NAMES
        .iter()
        .zip(f.params.to_array())
        .map(|(name, v)| {
            let flagged = f
                .at_bounds
                .iter()
                .any(|b| b.split('=').next() == Some(name));
            param_cell(v, flagged)
        })
        .collect()
}

/// The key of a fit's incidence group in `log_error_by_angle` (`IncidenceGroup::angle_deg`).
fn group_angle(f: &FitResult) -> Option<f64> {
    f.log_error_by_angle
        .first()
        .map(|p| p.0)
        .or(f.theta_i_deg.first().copied())
}

/// The notes every table of a scene's fits carries: how the incidences were grouped, and the
/// fits that were not run with the reason.
pub fn scene_notes(sf: &SceneFits) -> Vec<String> {
    let mut notes = sf.notes.clone();
    if let Some(first) = sf.skipped.first() {
        notes.push(format!(
            "not fitted (too few points: fewer than {MIN_POINTS_PER_FREE_PARAM} per free \
             parameter, {} here): {}",
            first.min_points,
            sf.skipped
                .iter()
                .map(|s| format!("{} ({} points)", s.label, s.n_points))
                .collect::<Vec<_>>()
                .join(", ")
        ));
    }
    notes
}

/// The parameter table of a scene: per-group rows, each followed by its "(All)" row (the
/// 'all' parameters and their delta on that group), as in the thesis' Tables 3-4; then 'all'.
pub fn parameter_table(sf: &SceneFits) -> Table {
    let mut header = vec!["theta (deg)".to_string()];
    header.extend(PARAM_NAMES.iter().map(|s| s.to_string()));
    header.push("Log. Error".into());
    // A weighted fit (--weights groups) also shows the weighted delta it minimized.
    let weighted = sf.fits.iter().any(|f| f.weighted_log_error.is_some());
    if weighted {
        header.push("Weighted".into());
    }
    let weighted_cell = |f: &FitResult| {
        f.weighted_log_error
            .map_or("-".into(), |w| format!("{w:.4}"))
    };
    let all = sf.all_fit();
    let mut rows = Vec::new();
    let mut flagged = Vec::new();
    for f in sf.group_fits() {
        let mut row = vec![f.label.clone()];
        row.extend(param_cells(f));
        row.push(format!("{:.4}", f.log_error));
        if weighted {
            row.push(weighted_cell(f));
        }
        rows.push(row);
        if let Some(a) = all
            && let Some(&(_, d)) = a
                .log_error_by_angle
                .iter()
                .find(|(t, _)| group_angle(f).is_some_and(|x| (x - t).abs() < 1e-9))
        {
            let mut row = vec![format!("{} (All)", f.label)];
            row.extend(param_cells(a));
            row.push(format!("{d:.4}"));
            if weighted {
                row.push("-".into());
            }
            rows.push(row);
        }
        for b in &f.at_bounds {
            flagged.push(format!("{}: {b}", f.label));
        }
    }
    if let Some(a) = all {
        let mut row = vec!["all".to_string()];
        row.extend(param_cells(a));
        row.push(format!("{:.4}", a.log_error));
        if weighted {
            row.push(weighted_cell(a));
        }
        rows.push(row);
        for b in &a.at_bounds {
            flagged.push(format!("all: {b}"));
        }
    }
    let mut notes = Vec::new();
    if !flagged.is_empty() {
        notes.push(format!(
            "* at a bound (not a reliable value): {}",
            flagged.join(", ")
        ));
    }
    if weighted {
        notes.push(
            "Log. Error: delta, the unweighted mean over the points; Weighted: the delta with \
             every incidence group (and channel) weighted alike, which the fit minimized"
                .into(),
        );
    }
    notes.extend(scene_notes(sf));
    Table {
        header,
        rows,
        notes,
    }
}

/// Standard errors, identifiability, basin statistics and stop reasons of each fit.
pub fn diagnostics_table(sf: &SceneFits) -> Table {
    let mut header = vec!["fit".to_string()];
    header.extend(PARAM_NAMES.iter().map(|s| format!("se({s})")));
    header.extend(
        ["basin", "stop", "iter", "cond(JtJ)", "time (s)"]
            .iter()
            .map(|s| s.to_string()),
    );
    let mut rows = Vec::new();
    let mut notes = Vec::new();
    for f in &sf.fits {
        let mut row = vec![f.label.clone()];
        for name in PARAM_NAMES {
            row.push(match f.stderr.get(name).copied().flatten() {
                Some(v) => format!("{v:.2e}"),
                None => "-".to_string(),
            });
        }
        row.push(format!("{}/{}", f.basin_count, f.refinements));
        row.push(format!("{:?}", f.stop_reason).to_lowercase());
        row.push(f.iterations.to_string());
        row.push(format!("{:.1e}", f.condition_jtj));
        row.push(format!("{:.3}", f.time_s));
        rows.push(row);
        if let Some(c) = f.correlations.first()
            && c.r.abs() > 0.9
        {
            notes.push(format!(
                "{}: strongest correlation {}~{} r = {:.3}",
                f.label, c.a, c.b, c.r
            ));
        }
        for w in &f.warnings {
            notes.push(format!("{}: warning: {w}", f.label));
        }
    }
    // Reports written before the LAD sandwich carry least-squares standard errors.
    let se = if sf
        .fits
        .iter()
        .all(|f| f.stderr_method == StderrMethod::LadSandwich)
    {
        "of the least-absolute-deviation estimate, the LAD sandwich at the optimum (docs/MODELS.md)"
    } else {
        "from J at the optimum as for least squares"
    };
    notes.push(format!(
        "se: standard error {se} ('-': fixed, at a bound, or not determined); \
         basin: refinements ending within 1 % of the best delta"
    ));
    Table {
        header,
        rows,
        notes,
    }
}

/// The row label of an incident angle in cross-term tables.
pub fn cross_label(theta_i_deg: f64, all: bool) -> String {
    group_row_label(&angle_label(theta_i_deg), all)
}

/// The row label of an incidence group in cross-term tables ("30", "30 (All)", "10-20").
pub fn group_row_label(group: &str, all: bool) -> String {
    if all {
        format!("{group} (All)")
    } else {
        group.to_string()
    }
}
