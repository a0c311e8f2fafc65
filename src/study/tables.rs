//! The study's tables: a scene's cross terms (thesis Tables 5-44) and the comparisons across
//! scenes (Tables 45-48), each comparison with a one-line summary of the kind the thesis writes
//! ("pp-ss has lower error than ss-pp for 12 of 14 materials").

use crate::fit::{FitResult, SceneFits};
use crate::model::{Channel, PARAM_NAMES};
use crate::report::cross::targets;
use crate::report::tables::{Table, group_row_label as row_label, param_cell};

use super::{CrossTerms, SceneStudy, Study, cross_label, short};

/// The thesis compares the cross terms of all materials at this incident angle (Tables 47-48);
/// a scene without it uses its incident angle closest to it.
pub const COMPARISON_ANGLE_DEG: f64 = 60.0;

/// A comparison across scenes: a title, its one-line summary, the table.
#[derive(Clone, Debug, PartialEq)]
pub struct Comparison {
    /// The heading ("'All' parameters of the ss fits across materials").
    pub title: String,
    /// One line on what the table shows, in the thesis' manner.
    pub summary: String,
    /// One row per scene that has the compared fits, with the table's notes.
    pub table: Table,
}

fn cell(v: Option<f64>) -> String {
    v.map_or("-".to_string(), |d| format!("{d:.4}"))
}

/// A markdown-safe material name.
fn material_cell(m: &str) -> String {
    m.replace('|', "\\|")
}

/// The cross-term table of a scene in the thesis' layout (Table 5): a row per incident angle,
/// its "(All)" row, then 'all'; the same cells as `report::cross::cross_table`.
pub fn cross_terms_table(c: &CrossTerms) -> Table {
    let mut header = vec!["theta".to_string()];
    header.extend(c.columns.iter().map(|col| col.label()));
    let mut rows = Vec::new();
    for i in 0..c.groups.len() {
        let mut row = vec![row_label(c.group_label(i), false)];
        row.extend(c.columns.iter().map(|col| cell(col.per_angle[i])));
        rows.push(row);
        let mut row = vec![row_label(c.group_label(i), true)];
        row.extend(c.columns.iter().map(|col| cell(col.all_at_angle[i])));
        rows.push(row);
    }
    let mut row = vec!["all".to_string()];
    row.extend(c.columns.iter().map(|col| cell(col.all)));
    rows.push(row);
    let notes = vec![format!(
        "X-Y: parameters fitted on X applied to Y data (log error delta); convention {}; \
         angles {}",
        c.convention,
        c.groups
            .iter()
            .map(|(l, _)| l.as_str())
            .collect::<Vec<_>>()
            .join(", ")
    )];
    Table {
        header,
        rows,
        notes,
    }
}

/// "3 of 7"
fn of(k: usize, n: usize) -> String {
    format!("{k} of {n}")
}

fn plural_materials(n: usize) -> &'static str {
    if n == 1 { "material" } else { "materials" }
}

fn all_fit(sf: &SceneFits) -> Option<&FitResult> {
    sf.all_fit()
}

fn params_row(s: &SceneStudy, label: &str, f: &FitResult) -> Vec<String> {
    let mut row = vec![
        material_cell(&s.material),
        format!("{}", s.wavelength_um),
        label.to_string(),
    ];
    for (name, v) in PARAM_NAMES.iter().zip(f.params.to_array()) {
        let flagged = f
            .at_bounds
            .iter()
            .any(|b| b.split('=').next() == Some(name));
        row.push(param_cell(v, flagged));
    }
    row.push(format!("{:.4}", f.log_error));
    row
}

fn params_header(extra: &[String]) -> Vec<String> {
    let mut h = vec![
        "Material".to_string(),
        "λ (um)".to_string(),
        "θ (deg)".to_string(),
    ];
    h.extend(PARAM_NAMES.iter().map(|s| s.to_string()));
    h.push("Log. Error".into());
    h.extend(extra.iter().cloned());
    h
}

/// "q 8, n 11, kappa 3": how many fits have each parameter at a bound.
fn bound_counts(fits: &[&FitResult]) -> String {
    PARAM_NAMES
        .iter()
        .filter_map(|name| {
            let k = fits
                .iter()
                .filter(|f| {
                    f.at_bounds
                        .iter()
                        .any(|b| b.split('=').next() == Some(name))
                })
                .count();
            (k > 0).then(|| format!("{name} {k}"))
        })
        .collect::<Vec<_>>()
        .join(", ")
}

fn median(mut v: Vec<f64>) -> Option<f64> {
    v.retain(|x| x.is_finite());
    if v.is_empty() {
        return None;
    }
    v.sort_by(f64::total_cmp);
    let n = v.len();
    Some(if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    })
}

/// The summary of a set of 'all' fits: bounds hit and the spread of the error.
fn fits_summary(what: &str, fits: &[&FitResult]) -> String {
    let n = fits.len();
    let hit = fits.iter().filter(|f| !f.at_bounds.is_empty()).count();
    let mut s = format!(
        "{what}: {} {} with a parameter at a bound",
        of(hit, n),
        if n == 1 {
            "material ends"
        } else {
            "materials end"
        }
    );
    if hit > 0 {
        s.push_str(&format!(" ({})", bound_counts(fits)));
    }
    let deltas: Vec<f64> = fits.iter().map(|f| f.log_error).collect();
    let lo = deltas.iter().copied().fold(f64::INFINITY, f64::min);
    let hi = deltas.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    match median(deltas) {
        Some(m) if hi > lo => {
            s.push_str(&format!("; log error {lo:.4} to {hi:.4} (median {m:.4})"))
        }
        Some(m) => s.push_str(&format!("; log error {m:.4}")),
        None => {}
    }
    s
}

/// The 'all' parameters of one channel across scenes (thesis Tables 45-46).
pub fn parameter_comparison(study: &Study, channel: Channel) -> Option<Comparison> {
    let mut rows = Vec::new();
    let mut fits = Vec::new();
    for s in &study.scenes {
        if let Some(f) = s.channel_fits(channel).and_then(all_fit) {
            rows.push(params_row(s, "All", f));
            fits.push(f);
        }
    }
    if rows.is_empty() {
        return None;
    }
    let mut summary = fits_summary(&format!("{channel} 'all' fits"), &fits);
    // Against the other fitted channels, as the thesis sets Table 46 against Table 45.
    for other in study
        .fitted_channels()
        .into_iter()
        .filter(|&c| c != channel)
    {
        let pairs: Vec<(f64, f64)> = study
            .scenes
            .iter()
            .filter_map(|s| {
                let a = s.channel_fits(channel).and_then(all_fit)?;
                let b = s.channel_fits(other).and_then(all_fit)?;
                Some((a.log_error, b.log_error))
            })
            .collect();
        if !pairs.is_empty() {
            let k = pairs.iter().filter(|(a, b)| a < b).count();
            summary.push_str(&format!(
                "; lower error than {other} for {} {}",
                of(k, pairs.len()),
                plural_materials(pairs.len())
            ));
        }
    }
    Some(Comparison {
        title: format!("'All' parameters of the {channel} fits across materials"),
        summary,
        table: Table {
            header: params_header(&[]),
            rows,
            notes: vec![
                "* at a bound (not a reliable value); Log. Error: delta of the 'all' fit over \
                 every incident angle"
                    .into(),
            ],
        },
    })
}

/// The joint fits' 'all' parameters across scenes, with their error on each channel alone.
pub fn joint_comparison(study: &Study) -> Option<Comparison> {
    let chs: Vec<Channel> = study.options.channels.clone();
    let extra: Vec<String> = chs
        .iter()
        .map(|c| format!("Log. Error {}", short(*c)))
        .collect();
    let mut rows = Vec::new();
    let mut fits = Vec::new();
    let mut ratios = Vec::new();
    for s in &study.scenes {
        let Some(j) = &s.joint else { continue };
        let Some(f) = all_fit(&j.fits) else { continue };
        let mut row = params_row(s, "All", f);
        for c in &chs {
            row.push(cell(
                j.all_by_channel
                    .iter()
                    .find(|(x, _)| x == c)
                    .map(|(_, d)| *d),
            ));
        }
        rows.push(row);
        fits.push(f);
        let singles: Vec<f64> = j
            .fits
            .channels
            .iter()
            .filter_map(|&c| s.channel_fits(c).and_then(all_fit).map(|f| f.log_error))
            .collect();
        if singles.len() == j.fits.channels.len() && !singles.is_empty() {
            let mean = singles.iter().sum::<f64>() / singles.len() as f64;
            if mean > 0.0 {
                ratios.push(f.log_error / mean);
            }
        }
    }
    if rows.is_empty() {
        return None;
    }
    let names = chs.iter().map(|c| c.name()).collect::<Vec<_>>().join("+");
    let mut summary = fits_summary(&format!("joint {names} 'all' fits"), &fits);
    if let Some(m) = median(ratios) {
        summary.push_str(&format!(
            "; the joint error is {m:.2} times the mean of the single-channel 'all' errors \
             (median over materials)"
        ));
    }
    Some(Comparison {
        title: format!("Joint {names} fits ('all', Mueller-consistent) across materials"),
        summary,
        table: Table {
            header: params_header(&extra),
            rows,
            notes: vec![
                "one parameter set for every channel and incident angle; Log. Error: over all \
                 channels, then the same parameters on each channel alone; * at a bound"
                    .into(),
            ],
        },
    })
}

/// Which cross term of a scene a comparison shows.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum CrossCase {
    /// Per-angle parameters at the angle closest to 60 degrees (thesis Table 47).
    PerAngleNear60,
    /// The 'all' parameters at that angle (the thesis' "60 (All)", Table 48).
    AllNear60,
    /// The 'all' parameters over every incident angle.
    AllAngles,
}

/// The cross-term columns of the study in the thesis' order, those some scene has.
fn study_columns(study: &Study) -> Vec<(Channel, Channel)> {
    let mut out = Vec::new();
    for s in study.fitted_channels() {
        for t in targets(s) {
            let any = study
                .scenes
                .iter()
                .any(|sc| sc.cross.column(s, t).is_some());
            if any && !out.contains(&(s, t)) {
                out.push((s, t));
            }
        }
    }
    out
}

/// A scene's value of one cross term in a comparison, with the row's angle label.
fn case_value(s: &SceneStudy, case: CrossCase, col: (Channel, Channel)) -> (String, Option<f64>) {
    let c = &s.cross;
    let near = c.angle_near(COMPARISON_ANGLE_DEG);
    let label = match (case, near) {
        (CrossCase::AllAngles, _) => "all".to_string(),
        (_, None) => "-".to_string(),
        (CrossCase::PerAngleNear60, Some(i)) => row_label(c.group_label(i), false),
        (CrossCase::AllNear60, Some(i)) => row_label(c.group_label(i), true),
    };
    let v = c.column(col.0, col.1).and_then(|x| match (case, near) {
        (CrossCase::AllAngles, _) => x.all,
        (_, None) => None,
        (CrossCase::PerAngleNear60, Some(i)) => x.per_angle[i],
        (CrossCase::AllNear60, Some(i)) => x.all_at_angle[i],
    });
    (label, v)
}

/// "pp-ss has lower error than ss-pp for 12 of 14 materials": for two cross terms a and b, the
/// one lower for more scenes is named first (a on a tie).
fn lower_sentence(
    study: &Study,
    case: CrossCase,
    a: (Channel, Channel),
    b: (Channel, Channel),
) -> Option<String> {
    let mut n = 0;
    let (mut ka, mut kb) = (0, 0);
    for s in &study.scenes {
        let (_, va) = case_value(s, case, a);
        let (_, vb) = case_value(s, case, b);
        if let (Some(va), Some(vb)) = (va, vb) {
            n += 1;
            if va < vb {
                ka += 1;
            } else if vb < va {
                kb += 1;
            }
        }
    }
    if n == 0 {
        return None;
    }
    let (first, second, k) = if kb > ka { (b, a, kb) } else { (a, b, ka) };
    Some(format!(
        "{} has lower error than {} for {} {}",
        cross_label(first.0, first.1),
        cross_label(second.0, second.1),
        of(k, n),
        plural_materials(n)
    ))
}

/// The comparison sentences of a cross case: for each pair of fitted channels X before Y, Y-X
/// against X-Y, then Y-T against X-T for each other target T (unpolarized).
fn cross_summary(study: &Study, case: CrossCase, columns: &[(Channel, Channel)]) -> String {
    let chs = &study.fitted_channels();
    let mut parts = Vec::new();
    for (i, &x) in chs.iter().enumerate() {
        for &y in chs.iter().skip(i + 1) {
            if let Some(s) = lower_sentence(study, case, (y, x), (x, y)) {
                parts.push(s);
            }
            let others: Vec<Channel> = columns
                .iter()
                .map(|c| c.1)
                .filter(|t| !chs.contains(t))
                .fold(Vec::new(), |mut acc, t| {
                    if !acc.contains(&t) {
                        acc.push(t);
                    }
                    acc
                });
            for t in others {
                if let Some(s) = lower_sentence(study, case, (y, t), (x, t)) {
                    parts.push(s);
                }
            }
        }
    }
    if parts.is_empty() {
        // One fitted channel: how often its own data is fitted best.
        for &x in chs {
            let mut n = 0;
            let mut k = 0;
            for s in &study.scenes {
                let vals: Vec<(Channel, f64)> = columns
                    .iter()
                    .filter(|c| c.0 == x)
                    .filter_map(|&c| case_value(s, case, c).1.map(|v| (c.1, v)))
                    .collect();
                let Some(best) = vals.iter().min_by(|a, b| a.1.total_cmp(&b.1)) else {
                    continue;
                };
                n += 1;
                if best.0 == x {
                    k += 1;
                }
            }
            if n > 0 {
                parts.push(format!(
                    "{} has the lowest error of the {} columns for {} {}",
                    cross_label(x, x),
                    short(x),
                    of(k, n),
                    plural_materials(n)
                ));
            }
        }
    }
    parts.join("; ")
}

/// The cross terms of every scene in one case (thesis Tables 47-48).
pub fn cross_comparison(study: &Study, case: CrossCase) -> Option<Comparison> {
    let columns = study_columns(study);
    if columns.is_empty() {
        return None;
    }
    let mut header = vec![
        "Material".to_string(),
        "λ (um)".to_string(),
        "θ_i (deg)".to_string(),
    ];
    header.extend(columns.iter().map(|&(s, t)| cross_label(s, t)));
    let mut rows = Vec::new();
    for s in &study.scenes {
        if s.cross.columns.is_empty() {
            continue;
        }
        let mut row = vec![
            material_cell(&s.material),
            format!("{}", s.wavelength_um),
            case_value(s, case, columns[0]).0,
        ];
        row.extend(columns.iter().map(|&c| cell(case_value(s, case, c).1)));
        rows.push(row);
    }
    if rows.is_empty() {
        return None;
    }
    let (title, note) = match case {
        CrossCase::PerAngleNear60 => (
            "Cross terms at the incident angle closest to 60° (per-angle parameters)",
            "per-angle fits of X at that angle applied to Y data at that angle (thesis Table 47)",
        ),
        CrossCase::AllNear60 => (
            "Cross terms of the 'all' parameters at the incident angle closest to 60°",
            "'all' fits of X applied to Y data at that angle (thesis Table 48, \"60 (All)\")",
        ),
        CrossCase::AllAngles => (
            "Cross terms of the 'all' parameters over every incident angle",
            "'all' fits of X applied to all Y data of the material",
        ),
    };
    Some(Comparison {
        title: title.to_string(),
        summary: cross_summary(study, case, &columns),
        table: Table {
            header,
            rows,
            notes: vec![format!(
                "X-Y: {note}; log error delta, convention {}",
                study.options.spec.convention
            )],
        },
    })
}

/// Every comparison of the study, in report order: the 'all' parameters per channel (Tables
/// 45-46), the cross terms (Tables 47-48 and over all angles), the joint fits, the models.
pub fn comparisons(study: &Study) -> Vec<Comparison> {
    let channels = study.fitted_channels();
    let mut out: Vec<Comparison> = channels
        .iter()
        .filter_map(|&c| parameter_comparison(study, c))
        .collect();
    for case in [
        CrossCase::PerAngleNear60,
        CrossCase::AllNear60,
        CrossCase::AllAngles,
    ] {
        out.extend(cross_comparison(study, case));
    }
    out.extend(joint_comparison(study));
    // With `--models`: the models per channel across materials.
    out.extend(
        channels
            .iter()
            .filter_map(|&c| super::compare::model_comparison(study, c)),
    );
    out
}
