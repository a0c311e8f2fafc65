//! The figures of a scene's fits: data against the per-angle (solid) and 'all' (dashed)
//! model curves, residuals, and error against run time.

use std::path::{Path, PathBuf};

use crate::data::Scene;
use crate::fit::{SceneFits, angle_label};
use crate::model::{Channel, Geometry, ModelSpec, Params, PointTerms, ln_f};

use super::plot::{PlotError, Series, fit_plot, residual_plot, trace_plot};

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

/// Writes `<stem>_<channel>_fit.png`, `_residuals.png` per channel and `<stem>_trace.png`;
/// returns the paths written.
pub fn scene_figures(
    dir: &Path,
    scene: &Scene,
    sf: &SceneFits,
    spec: ModelSpec,
) -> Result<Vec<PathBuf>, PlotError> {
    let stem = scene_stem(sf);
    let all = sf.fits.iter().find(|f| f.label == "all");
    let mut written = Vec::new();
    for &c in &scene.channels {
        let mut data = Vec::new();
        let mut solid = Vec::new();
        let mut dashed = Vec::new();
        let mut residuals = Vec::new();
        for &ti in &scene.theta_i_deg {
            let sub = scene.at_incidence(ti);
            let pts: Vec<_> = sub.points.iter().filter(|p| p.channel == c).collect();
            let a = angle_label(ti);
            data.push(Series {
                label: format!("data theta_i = {a}°"),
                theta_i_deg: ti,
                points: pts.iter().map(|p| (p.theta_s_deg, p.brdf)).collect(),
            });
            let per_angle = sf.fits.iter().find(|f| {
                f.label != "all" && f.theta_i_deg.first().is_some_and(|t| (t - ti).abs() < 1e-9)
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
                            (p.theta_s_deg, p.brdf.ln() - ln_f(spec, &f.params, c, &t))
                        })
                        .collect(),
                });
            }
        }
        let title = format!("{} {} um {c}", sf.material, sf.wavelength_um);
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
        .map(|f| (format!("fit {}", f.label), f.trace.clone()))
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
