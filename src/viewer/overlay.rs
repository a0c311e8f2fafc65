//! A second model's fits over the first's: the user picks a model, the worker fits the scene
//! with it (the settings, bounds and locks of the Fit button, another model), and its curves
//! are drawn over the same data, dotted, beside the first model's. No UI here; the fit panel
//! picks and starts it, `draw` puts the curves into the main plot.

use egui_plot::{Line, LineStyle, PlotPoints};

use crate::data::{Scene, same_angle, same_wavelength};
use crate::fit::{FitResult, SceneFits};
use crate::model::ModelKind;
use crate::report::figures::model_curve;
use crate::report::plot::Series;

use super::panels::angle_color;
use super::state::{FitRun, Show};

/// Which results a run of the worker fills.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum FitTarget {
    /// The results on show (the Fit button).
    #[default]
    Results,
    /// The second model's overlay.
    Overlay,
}

/// The second model's curves at one incident angle.
#[derive(Clone, Debug, PartialEq)]
pub struct OverlayCurves {
    pub theta_i_deg: f64,
    /// The fit holding this angle (not 'all'), where the overlay run has one.
    pub per_angle: Option<Series>,
    /// The overlay's 'all' fit at this angle.
    pub all: Option<Series>,
}

/// The second model: the pick, its fits once made, and their curves on the selected scene.
#[derive(Clone, Debug, Default)]
pub struct Overlay {
    /// The model picked (None: no overlay).
    pub model: Option<ModelKind>,
    /// Its fits (the spec's kind is `model`).
    pub run: Option<FitRun>,
    /// Per incident angle of the selected scene, ascending; empty when the run does not match
    /// the scene.
    pub curves: Vec<OverlayCurves>,
    /// Bumped whenever `run` changes.
    pub rev: u64,
    key: Option<(u64, u64)>,
}

/// Whether fits were made on this scene's material, wavelength, channels and truncation.
pub fn fits_match_scene(fits: &SceneFits, scene: &Scene) -> bool {
    fits.material == scene.material
        && same_wavelength(fits.wavelength_um, scene.wavelength_um)
        && fits.channels == scene.channels
        && fits.truncate_backscatter == scene.truncate_backscatter
}

/// The fit (not 'all') whose incident angles hold `theta_i_deg`.
fn fit_at(fits: &SceneFits, theta_i_deg: f64) -> Option<&FitResult> {
    fits.fits
        .iter()
        .find(|f| !f.is_all() && f.theta_i_deg.iter().any(|&t| same_angle(t, theta_i_deg)))
}

impl Overlay {
    /// Picks the second model; the fits of another model are dropped.
    pub fn pick(&mut self, model: Option<ModelKind>) {
        if self.model != model {
            self.model = model;
            if self.run.as_ref().map(|r| r.spec.kind) != model {
                self.set_run(None);
            }
        }
    }

    /// Takes (or drops) the second model's fits.
    pub fn set_run(&mut self, run: Option<FitRun>) {
        if let Some(r) = &run {
            self.model = Some(r.spec.kind);
        }
        self.run = run;
        self.rev += 1;
    }

    /// The run, where it was made on `scene`.
    pub fn run_on(&self, scene: Option<&Scene>) -> Option<&FitRun> {
        let scene = scene?;
        self.run
            .as_ref()
            .filter(|r| fits_match_scene(&r.fits, scene))
    }

    /// Recomputes the curves where the scene or the run changed.
    pub fn refresh(&mut self, scene: Option<&Scene>, scene_rev: u64) {
        let key = (scene_rev, self.rev);
        if self.key == Some(key) {
            return;
        }
        self.key = Some(key);
        self.curves = match (scene, self.run_on(scene)) {
            (Some(s), Some(r)) => curves(s, r),
            _ => Vec::new(),
        };
    }
}

/// The run's curves at each incident angle of the scene, in the run's model.
fn curves(scene: &Scene, run: &FitRun) -> Vec<OverlayCurves> {
    let Some(&channel) = scene.channels.first() else {
        return Vec::new();
    };
    let m = run.spec.kind;
    let all = run.all();
    scene
        .theta_i_deg
        .iter()
        .map(|&ti| {
            let label = crate::fit::angle_label(ti);
            OverlayCurves {
                theta_i_deg: ti,
                per_angle: fit_at(&run.fits, ti).map(|f| {
                    let l = format!("{m} fit {label}°");
                    model_curve(run.spec, &f.params, channel, ti, l)
                }),
                all: all.map(|f| {
                    let l = format!("{m} 'all' fit {label}°");
                    model_curve(run.spec, &f.params, channel, ti, l)
                }),
            }
        })
        .collect()
}

/// (theta_s, log10 y) of the points that can be drawn on a log axis.
fn log_points(s: &Series) -> PlotPoints<'static> {
    s.points
        .iter()
        .filter(|&&(x, y)| x.is_finite() && y > 0.0 && y.is_finite())
        .map(|&(x, y)| [x, y.log10()])
        .collect()
}

/// Draws the overlay's curves into a BRDF plot: dotted, in each angle's colour (the angles in
/// the scene's order, as the first model's curves), where `show` shows the first model's.
pub fn draw(plot_ui: &mut egui_plot::PlotUi<'_>, overlay: &Overlay, show: Show, dark: bool) {
    for (i, c) in overlay.curves.iter().enumerate() {
        let colour = angle_color(i, dark);
        let wanted = [(show.per_angle, &c.per_angle), (show.all, &c.all)];
        for s in wanted
            .iter()
            .filter(|(on, _)| *on)
            .filter_map(|(_, s)| s.as_ref())
        {
            plot_ui.line(
                Line::new(s.label.clone(), log_points(s))
                    .color(colour)
                    .width(1.5)
                    .style(LineStyle::dotted_dense()),
            );
        }
    }
}
