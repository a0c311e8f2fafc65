//! The figures of a scene's fits: in-plane data against the per-angle (solid) and 'all'
//! (dashed) model curves, residuals, error against run time, and for out-of-plane data the
//! hemisphere of each incidence group (data, model, residual).

use std::path::{Path, PathBuf};

use crate::data::{IncidenceGroup, Point, Scene};
use crate::fit::{FitResult, SceneFits, angle_label};
use crate::model::{Channel, Geometry, ModelSpec, Params, PointTerms, ln_f};

use super::hemisphere::{has_out_of_plane, hemisphere_samples, in_plane_theta_s};
use super::plot::{
    HemisphereFigure, PlotError, Series, fit_plot, hemisphere_plot, residual_plot, trace_plot,
};

/// Signed theta_s of the model curves: -89.5 to 89.5 degrees in 0.5 degree steps.
fn curve_angles() -> impl Iterator<Item = f64> {
    (0..=358).map(|k| -89.5 + 0.5 * k as f64)
}

/// The model curve of `p` at incident angle ti, in channel c.
pub fn model_curve(spec: ModelSpec, p: &Params, c: Channel, ti: f64, label: String) -> Series {
    Series {
        label,
        theta_i_deg: ti,
        points: curve_angles()
            .map(|ts| {
                let t = PointTerms::new(Geometry::from_degrees(ti, ts, 0.0));
                (ts, ln_f(spec, p, c, &t).exp())
            })
            .collect(),
    }
}

/// A file-name stem for a scene: material, wavelength, channels.
pub fn scene_stem(sf: &SceneFits) -> String {
    let ch: Vec<&str> = sf.channels.iter().map(|c| c.name()).collect();
    let raw = format!("{}_{}um_{}", sf.material, sf.wavelength_um, ch.join("+"));
    raw.chars()
        .map(|c| {
            if c.is_alphanumeric() || "._+-".contains(c) {
                c
            } else {
                '_'
            }
        })
        .collect()
}

/// Writes `<stem>_<channel>_fit.png`, `_residuals.png` per channel (of the in-plane rows; left
/// out for a channel with out-of-plane rows only), `<stem>_<channel>_hemisphere_<group>.png`
/// per incidence group of a channel with out-of-plane rows, and `<stem>_trace.png`; returns the
/// paths written.
pub fn scene_figures(
    dir: &Path,
    scene: &Scene,
    sf: &SceneFits,
    spec: ModelSpec,
) -> Result<Vec<PathBuf>, PlotError> {
    let stem = scene_stem(sf);
    let all = sf.all_fit();
    let mut written = Vec::new();
    for &c in &scene.channels {
        let out_of_plane = has_out_of_plane(scene.points.iter().filter(|p| p.channel == c));
        if out_of_plane {
            written.extend(hemisphere_figures(dir, &stem, scene, sf, spec, c)?);
        }
        let in_plane = |p: &&Point| in_plane_theta_s(p.theta_s_deg, p.phi_s_deg).is_some();
        if out_of_plane
            && !scene
                .points
                .iter()
                .filter(|p| p.channel == c)
                .any(|p| in_plane(&p))
        {
            continue;
        }
        let mut data = Vec::new();
        let mut solid = Vec::new();
        let mut dashed = Vec::new();
        let mut residuals = Vec::new();
        for &ti in &scene.theta_i_deg {
            let sub = scene.at_incidence(ti);
            let pts: Vec<_> = sub
                .points
                .iter()
                .filter(|p| p.channel == c)
                .filter(in_plane)
                .collect();
            let a = angle_label(ti);
            data.push(Series {
                label: format!("data theta_i = {a}°"),
                theta_i_deg: ti,
                points: pts.iter().map(|p| (signed(p), p.brdf)).collect(),
            });
            let per_angle = sf.fits.iter().find(|f| {
                !f.is_all() && f.theta_i_deg.first().is_some_and(|t| (t - ti).abs() < 1e-9)
            });
            if let Some(f) = per_angle {
                solid.push(model_curve(spec, &f.params, c, ti, format!("fit {a}°")));
            }
            if let Some(f) = all {
                dashed.push(model_curve(
                    spec,
                    &f.params,
                    c,
                    ti,
                    format!("'all' fit {a}°"),
                ));
            }
            if let Some(f) = per_angle.or(all) {
                residuals.push(Series {
                    label: format!(
                        "{a}° ({} fit)",
                        if per_angle.is_some() {
                            "per-angle"
                        } else {
                            "'all'"
                        }
                    ),
                    theta_i_deg: ti,
                    points: pts
                        .iter()
                        .map(|p| {
                            let t = PointTerms::new(p.geometry());
                            (signed(p), p.brdf.ln() - ln_f(spec, &f.params, c, &t))
                        })
                        .collect(),
                });
            }
        }
        let mut title = format!("{} {} um {c}", sf.material, sf.wavelength_um);
        if out_of_plane {
            title.push_str(" (in-plane rows)");
        }
        let path = dir.join(format!("{stem}_{}_fit.png", c.name()));
        fit_plot(&path, &title, &data, &solid, &dashed)?;
        written.push(path);
        let path = dir.join(format!("{stem}_{}_residuals.png", c.name()));
        residual_plot(&path, &format!("{title}: residuals"), &residuals)?;
        written.push(path);
    }
    let traces: Vec<(String, Vec<(f64, f64)>)> = sf
        .fits
        .iter()
        .map(|f| {
            let pts = f.trace.iter().map(|p| (p.t_s, p.delta)).collect();
            (format!("fit {}", f.label), pts)
        })
        .collect();
    let path = dir.join(format!("{stem}_trace.png"));
    trace_plot(
        &path,
        &format!(
            "{} {} um: error against run time",
            sf.material, sf.wavelength_um
        ),
        &traces,
    )?;
    written.push(path);
    Ok(written)
}

/// The signed theta_s of an in-plane point.
fn signed(p: &Point) -> f64 {
    in_plane_theta_s(p.theta_s_deg, p.phi_s_deg).unwrap_or(p.theta_s_deg)
}

/// The fit a hemisphere figure of an incidence group shows: the group's own fit (labelled as
/// the group), else the 'all' fit.
pub fn group_fit<'a>(sf: &'a SceneFits, group: &IncidenceGroup) -> Option<&'a FitResult> {
    sf.fits
        .iter()
        .find(|f| f.label == group.label)
        .or_else(|| sf.all_fit())
}

/// `<stem>_<channel>_hemisphere_<group>.png` for each incidence group (the scene's, as its
/// fits are grouped) that holds rows of channel `c`.
fn hemisphere_figures(
    dir: &Path,
    stem: &str,
    scene: &Scene,
    sf: &SceneFits,
    spec: ModelSpec,
    c: Channel,
) -> Result<Vec<PathBuf>, PlotError> {
    let mut written = Vec::new();
    for group in scene.groups() {
        if !group.points.iter().any(|&k| scene.points[k].channel == c) {
            continue;
        }
        let Some(fit) = group_fit(sf, &group) else {
            continue;
        };
        let model = |p: &Point| ln_f(spec, &fit.params, c, &PointTerms::new(p.geometry())).exp();
        let samples = hemisphere_samples(scene, &group, c, model);
        let which = if fit.is_all() { "'all' fit" } else { "own fit" };
        let delta = samples.iter().map(|s| s.residual().abs()).sum::<f64>() / samples.len() as f64;
        let title = format!(
            "{} {} um {c}, theta_i {}°: {which}, delta = {delta:.4}",
            sf.material, sf.wavelength_um, group.label
        );
        let model_label = format!("model ({which})");
        let path = dir.join(format!(
            "{stem}_{}_hemisphere_{}.png",
            c.name(),
            group.label
        ));
        hemisphere_plot(
            &path,
            &HemisphereFigure {
                title: &title,
                model_label: &model_label,
                samples: &samples,
                theta_i_deg: (group.range.lo_deg, group.range.hi_deg.min(90.0)),
            },
        )?;
        written.push(path);
    }
    Ok(written)
}
