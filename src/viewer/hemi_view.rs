//! The hemisphere view's data, no UI: for one incidence group and the scene's channel, every
//! direction's data, model and residual, binned into colour layers (one marker list per colour
//! level), so that a frame draws a few dozen marker sets however many rows the scene holds.
//! Rebuilt only when the scene, the group, the parameters or the results change.

use crate::data::{IncidenceGroup, Scene};
use crate::model::{ModelSpec, Params, PointTerms, ln_f};
use crate::report::hemisphere::hemisphere_samples;
use crate::report::plot::{PolarSample, brdf_log_range, diverging, residual_half_range, viridis};

use super::state::{ResidualSource, ViewerState};

/// Colour levels of a panel.
pub const LEVELS: usize = 32;

/// Which main plot the window shows.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum PlotKind {
    /// Data and curves against signed theta_s (in-plane rows).
    Curves,
    /// The hemisphere of scattering directions (radius theta_s, angle phi_s).
    Hemisphere,
}

/// The main plot's choice: the kind (None: the hemisphere for out-of-plane scenes, else the
/// curves) and the incidence group of the hemisphere view (an index into its groups).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct PlotChoice {
    /// The plot picked in the window; None leaves it to the scene.
    pub kind: Option<PlotKind>,
    /// The hemisphere view's incidence group, an index into its groups (clamped when shown).
    pub span: usize,
}

/// Markers of one colour: (x, y) = theta_s (cos phi_s, sin phi_s) in degrees.
#[derive(Clone, Debug, PartialEq)]
pub struct ColourLayer {
    /// The level (0 = the scale's low end, [`LEVELS`] - 1 its high end).
    pub level: usize,
    /// The level's colour: the colour scale at the middle of the level.
    pub rgb: [u8; 3],
    /// The markers' (x, y) plot positions, in degrees.
    pub points: Vec<[f64; 2]>,
}

/// What the hemisphere view shows.
#[derive(Clone, Debug, Default)]
pub struct HemiView {
    /// The scene's incidence groups ([`Scene::groups`], as its fits are grouped).
    pub groups: Vec<IncidenceGroup>,
    /// The group on show (index into `groups`, clamped).
    pub span: usize,
    /// The group's directions in the scene's channel, with data and model (model NaN when the
    /// residual source has no fit for the group).
    pub samples: Vec<PolarSample>,
    /// log10 range of the BRDF colour scale (data and model).
    pub log_range: Option<(f64, f64)>,
    /// Half the span of the residual scale.
    pub residual_half: Option<f64>,
    /// Colour layers of the data, model and residual panels.
    pub layers: [Vec<ColourLayer>; 3],
    /// What the model panel shows, e.g. "current parameters".
    pub model_label: String,
    /// delta of the model on show over the group's points.
    pub delta: f64,
    /// How often the samples were rebuilt (for tests of the caching).
    pub rebuilds: u64,
    key: Option<HemiKey>,
}

#[derive(Clone, Debug, PartialEq)]
struct HemiKey {
    scene_rev: u64,
    results_rev: u64,
    span: usize,
    params: [u64; 6],
    spec: ModelSpec,
    source: ResidualSource,
    results_match: bool,
}

impl HemiView {
    /// Brings the view up to date with the state (a no-op when nothing it shows changed).
    pub fn refresh(&mut self, st: &ViewerState) {
        let key = HemiKey {
            scene_rev: st.scene_rev,
            results_rev: st.results_rev,
            span: st.plot.span,
            params: st.params.to_array().map(f64::to_bits),
            spec: st.settings.spec,
            source: st.residual_source,
            results_match: st.results_match_scene(),
        };
        if self.key.as_ref() == Some(&key) {
            return;
        }
        let scene_changed = self
            .key
            .as_ref()
            .is_none_or(|k| k.scene_rev != key.scene_rev);
        self.key = Some(key);
        self.rebuilds += 1;
        let Some(scene) = &st.scene else {
            *self = HemiView {
                rebuilds: self.rebuilds,
                key: self.key.take(),
                ..Default::default()
            };
            return;
        };
        if scene_changed {
            self.groups = scene.groups();
        }
        self.span = st.plot.span.min(self.groups.len().saturating_sub(1));
        self.rebuild(st, scene);
    }

    fn rebuild(&mut self, st: &ViewerState, scene: &Scene) {
        let (Some(group), Some(&channel)) = (self.groups.get(self.span), scene.channels.first())
        else {
            self.samples.clear();
            self.layers = Default::default();
            return;
        };
        let (label, model) = model_on_show(st, &group.label);
        self.model_label = label;
        self.samples = match model {
            Some((spec, p)) => hemisphere_samples(scene, group, channel, |pt| {
                ln_f(spec, &p, channel, &PointTerms::new(pt.geometry())).exp()
            }),
            None => hemisphere_samples(scene, group, channel, |_| f64::NAN),
        };
        self.log_range = brdf_log_range(&self.samples);
        self.residual_half = residual_half_range(&self.samples);
        let residuals: Vec<f64> = self.samples.iter().map(PolarSample::residual).collect();
        let n = residuals.iter().filter(|r| r.is_finite()).count();
        self.delta = if n == 0 {
            f64::INFINITY
        } else {
            residuals
                .iter()
                .filter(|r| r.is_finite())
                .map(|r| r.abs())
                .sum::<f64>()
                / n as f64
        };
        let log_t = |v: f64| match self.log_range {
            Some((lo, hi)) if v > 0.0 && v.is_finite() => Some((v.log10() - lo) / (hi - lo)),
            _ => None,
        };
        let half = self.residual_half;
        let data = layers(&self.samples, |s| log_t(s.data), viridis_rgb);
        let model = layers(&self.samples, |s| log_t(s.model), viridis_rgb);
        let resid = layers(
            &self.samples,
            |s| {
                let r = s.residual();
                half.filter(|_| r.is_finite()).map(|h| 0.5 + r / (2.0 * h))
            },
            diverging_rgb,
        );
        self.layers = [data, model, resid];
    }
}

fn viridis_rgb(t: f64) -> [u8; 3] {
    let c = viridis(t);
    [c.0, c.1, c.2]
}

fn diverging_rgb(t: f64) -> [u8; 3] {
    let c = diverging(t);
    [c.0, c.1, c.2]
}

/// The colour level of t in [0, 1] (clamped) and the colour scale's value at its middle.
pub fn level_of(t: f64) -> usize {
    ((t.clamp(0.0, 1.0) * LEVELS as f64) as usize).min(LEVELS - 1)
}

/// The position on the colour scale, in [0, 1], of the middle of level `k`.
pub fn level_centre(k: usize) -> f64 {
    (k as f64 + 0.5) / LEVELS as f64
}

/// The samples' positions in colour layers by `t` (None: not drawn), non-empty layers only.
fn layers(
    samples: &[PolarSample],
    t: impl Fn(&PolarSample) -> Option<f64>,
    colour: fn(f64) -> [u8; 3],
) -> Vec<ColourLayer> {
    let mut out: Vec<ColourLayer> = (0..LEVELS)
        .map(|k| ColourLayer {
            level: k,
            rgb: colour(level_centre(k)),
            points: Vec::new(),
        })
        .collect();
    for s in samples {
        if let Some(t) = t(s).filter(|t| t.is_finite()) {
            out[level_of(t)]
                .points
                .push(polar_xy(s.theta_s_deg, s.phi_s_deg));
        }
    }
    out.retain(|l| !l.points.is_empty());
    out
}

/// The plot position of a direction: theta_s (cos phi_s, sin phi_s), degrees.
pub fn polar_xy(theta_s_deg: f64, phi_s_deg: f64) -> [f64; 2] {
    let (s, c) = phi_s_deg.to_radians().sin_cos();
    [theta_s_deg * c, theta_s_deg * s]
}

/// The model panel's caption and model: the residual source's (current parameters, the fit of
/// the group labelled `label` or the 'all' fit of the results on show).
fn model_on_show(st: &ViewerState, label: &str) -> (String, Option<(ModelSpec, Params)>) {
    let run = st.results.as_ref().filter(|_| st.results_match_scene());
    match st.residual_source {
        ResidualSource::Current => (
            "current parameters".into(),
            Some((st.settings.spec, st.params)),
        ),
        ResidualSource::PerAngle => {
            let fit = run.and_then(|r| {
                r.fits
                    .fits
                    .iter()
                    .find(|f| f.label == label)
                    .map(|f| (r.spec, f.params))
            });
            (format!("fit {label}"), fit)
        }
        ResidualSource::All => (
            "'all' fit".into(),
            run.and_then(|r| r.all().map(|f| (r.spec, f.params))),
        ),
    }
}
