//! What the plots and tables show, computed from the state with no UI: per incident angle the
//! data, the model curve of the current parameters, the fitted curves, the residuals and the
//! log error; the cross-term view; the traces of the last fit; the hemisphere view of
//! out-of-plane scenes (`hemi_view`). Each part is recomputed only when what it depends on
//! changed, so moving a control costs one model evaluation per data point and curve point.
//! The curves show the in-plane rows; an angle without any gets no curves.

use crate::data::{Point, Scene};
use crate::model::brdf::abs_log_error;
use crate::model::{Channel, EvalPoint, ModelSpec, Params, PointTerms, ln_f, log_error};
use crate::report::cross::cross_table;
use crate::report::figures::model_curve;
use crate::report::hemisphere::{has_out_of_plane, in_plane_theta_s};
use crate::report::plot::Series;
use crate::report::tables::Table;

use super::hemi_view::{HemiView, PlotChoice, PlotKind};
use super::state::{ResidualSource, ViewerState};

/// One incident angle of a scene.
#[derive(Clone, Debug)]
pub struct AngleView {
    pub theta_i_deg: f64,
    /// "20", "0.001": the angle as the tables print it.
    pub label: String,
    /// The in-plane measurements: (signed theta_s, BRDF).
    pub data: Series,
    /// The model of the current parameters: (theta_s, f).
    pub current: Series,
    /// The angle's own fit, where the results on show have one.
    pub per_angle: Option<Series>,
    /// The 'all' fit at this angle, where the results on show have one.
    pub all: Option<Series>,
    /// (theta_s, ln x - ln f) for the chosen residual source; empty where it has no fit.
    pub residuals: Vec<[f64; 2]>,
    /// delta of the current parameters at this angle (every row, in plane or not).
    pub delta: f64,
    points: Vec<EvalPoint>,
    /// The evaluation points of `data`, in its order.
    in_plane: Vec<EvalPoint>,
}

/// The current parameters applied to another channel of the same material and wavelength.
#[derive(Clone, Debug)]
pub struct CrossView {
    pub channel: Channel,
    /// Data and model curve per incident angle, with delta (no fits or residuals).
    pub angles: Vec<AngleView>,
    /// delta over every point of the channel at the chosen angles.
    pub delta: f64,
    pub n_points: usize,
}

type ParamBits = [u64; 6];

fn bits(p: &Params) -> ParamBits {
    p.to_array().map(f64::to_bits)
}

#[derive(Clone, Debug, PartialEq)]
struct CurveKey {
    scene_rev: u64,
    results_rev: u64,
    params: ParamBits,
    spec: ModelSpec,
    residuals: ResidualSource,
    results_match: bool,
}

#[derive(Clone, Debug, PartialEq)]
struct CrossKey {
    scene_rev: u64,
    channel: Option<Channel>,
    params: ParamBits,
    spec: ModelSpec,
}

/// Everything the plots and tables show.
#[derive(Clone, Debug, Default)]
pub struct Views {
    geometry_rev: Option<u64>,
    curve_key: Option<CurveKey>,
    cross_scene_key: Option<(u64, Option<Channel>)>,
    cross_key: Option<CrossKey>,
    table_key: Option<(u64, u64)>,
    cross_scene: Option<Scene>,
    /// Per incident angle of the scene, ascending.
    pub angles: Vec<AngleView>,
    /// delta of the current parameters over the whole scene (inf without a scene).
    pub delta: f64,
    pub n_points: usize,
    /// log10 BRDF range of the data, for the plot's initial bounds.
    pub log_range: Option<(f64, f64)>,
    pub cross: Option<CrossView>,
    /// Why there is no cross view.
    pub cross_error: Option<String>,
    /// The thesis' cross-term table of the results on show (as `rrfit cross` prints it).
    pub cross_table: Option<Table>,
    /// (label, [(seconds, delta)]) of each fit on show.
    pub traces: Vec<(String, Vec<[f64; 2]>)>,
    /// Whether the scene holds rows out of the plane of incidence.
    pub out_of_plane: bool,
    /// The hemisphere view (kept up to date while it is on show).
    pub hemi: HemiView,
}

impl Views {
    /// Brings every part up to date with the state.
    pub fn refresh(&mut self, st: &ViewerState) {
        self.refresh_geometry(st);
        self.refresh_curves(st);
        self.refresh_cross(st);
        self.refresh_table(st);
        if self.plot_kind(st.plot) == PlotKind::Hemisphere {
            self.hemi.refresh(st);
        }
    }

    /// The main plot on show: the choice where the scene offers it, else the hemisphere for an
    /// out-of-plane scene and the curves for an in-plane one.
    pub fn plot_kind(&self, choice: PlotChoice) -> PlotKind {
        match (self.out_of_plane, choice.kind) {
            (false, _) => PlotKind::Curves,
            (true, Some(k)) => k,
            (true, None) => PlotKind::Hemisphere,
        }
    }

    fn refresh_geometry(&mut self, st: &ViewerState) {
        if self.geometry_rev == Some(st.scene_rev) {
            return;
        }
        self.geometry_rev = Some(st.scene_rev);
        self.curve_key = None;
        self.angles = st.scene.as_ref().map(angle_views).unwrap_or_default();
        self.out_of_plane = st
            .scene
            .as_ref()
            .is_some_and(|s| has_out_of_plane(&s.points));
        self.n_points = self.angles.iter().map(|a| a.points.len()).sum();
        self.log_range = log_range(&self.angles);
    }

    fn refresh_curves(&mut self, st: &ViewerState) {
        let key = CurveKey {
            scene_rev: st.scene_rev,
            results_rev: st.results_rev,
            params: bits(&st.params),
            spec: st.settings.spec,
            residuals: st.residual_source,
            results_match: st.results_match_scene(),
        };
        if self.curve_key.as_ref() == Some(&key) {
            return;
        }
        let results_changed = self.curve_key.as_ref().is_none_or(|k| {
            k.results_rev != key.results_rev
                || k.scene_rev != key.scene_rev
                || k.results_match != key.results_match
        });
        let Some(channel) = st.scene.as_ref().and_then(|s| s.channels.first().copied()) else {
            self.delta = f64::INFINITY;
            self.curve_key = Some(key);
            return;
        };
        let spec = st.settings.spec;
        let p = st.params;
        let run = st.results.as_ref().filter(|_| key.results_match);
        for a in &mut self.angles {
            a.delta = log_error(spec, &p, &a.points);
            if a.data.points.is_empty() {
                continue;
            }
            a.current = model_curve(
                spec,
                &p,
                channel,
                a.theta_i_deg,
                format!("model {}°", a.label),
            );
            if results_changed {
                a.per_angle = run.and_then(|r| {
                    r.per_angle(a.theta_i_deg).map(|f| {
                        let label = format!("fit {}°", a.label);
                        model_curve(r.spec, &f.params, channel, a.theta_i_deg, label)
                    })
                });
                a.all = run.and_then(|r| {
                    r.all().map(|f| {
                        let label = format!("'all' fit {}°", a.label);
                        model_curve(r.spec, &f.params, channel, a.theta_i_deg, label)
                    })
                });
            }
            let source: Option<(ModelSpec, Params)> = match key.residuals {
                ResidualSource::Current => Some((spec, p)),
                ResidualSource::PerAngle => {
                    run.and_then(|r| r.per_angle(a.theta_i_deg).map(|f| (r.spec, f.params)))
                }
                ResidualSource::All => run.and_then(|r| r.all().map(|f| (r.spec, f.params))),
            };
            a.residuals = match source {
                Some((spec, params)) => a
                    .in_plane
                    .iter()
                    .zip(&a.data.points)
                    .map(|(pt, &(ts, _))| {
                        [ts, pt.ln_x - ln_f(spec, &params, pt.channel, &pt.terms)]
                    })
                    .collect(),
                None => Vec::new(),
            };
        }
        self.delta = scene_delta(spec, &p, &self.angles);
        if results_changed {
            self.traces = st
                .results
                .as_ref()
                .map(|r| {
                    r.fits
                        .fits
                        .iter()
                        .map(|f| {
                            let pts = f.trace.iter().map(|p| [p.t_s, p.delta]).collect();
                            (format!("fit {}", f.label), pts)
                        })
                        .collect()
                })
                .unwrap_or_default();
        }
        self.curve_key = Some(key);
    }

    fn refresh_cross(&mut self, st: &ViewerState) {
        let scene_key = (st.scene_rev, st.cross_channel);
        if self.cross_scene_key != Some(scene_key) {
            self.cross_scene_key = Some(scene_key);
            self.cross_key = None;
            self.cross_error = None;
            self.cross_scene = None;
            match cross_scene(st) {
                Ok(s) => self.cross_scene = s,
                Err(e) => self.cross_error = Some(e),
            }
            self.cross = self.cross_scene.as_ref().map(|s| CrossView {
                channel: s.channels.first().copied().unwrap_or(Channel::Ss),
                angles: angle_views(s),
                delta: f64::INFINITY,
                n_points: s.points.len(),
            });
        }
        let key = CrossKey {
            scene_rev: st.scene_rev,
            channel: st.cross_channel,
            params: bits(&st.params),
            spec: st.settings.spec,
        };
        if self.cross_key.as_ref() == Some(&key) {
            return;
        }
        let spec = st.settings.spec;
        let p = st.params;
        if let Some(cross) = &mut self.cross {
            for a in &mut cross.angles {
                a.delta = log_error(spec, &p, &a.points);
                if a.data.points.is_empty() {
                    continue;
                }
                let label = format!("model {}°", a.label);
                a.current = model_curve(spec, &p, cross.channel, a.theta_i_deg, label);
            }
            cross.delta = scene_delta(spec, &p, &cross.angles);
        }
        self.cross_key = Some(key);
    }

    fn refresh_table(&mut self, st: &ViewerState) {
        let key = (st.results_rev, st.scene_rev);
        if self.table_key == Some(key) {
            return;
        }
        self.table_key = Some(key);
        self.cross_table = None;
        let (Some(run), Some(data)) = (&st.results, &st.data) else {
            return;
        };
        // A joint fit has no single source channel.
        let Some(source) = crate::study::source_fits(&run.fits) else {
            return;
        };
        // The table needs the fitted material and wavelength in the loaded file.
        self.cross_table = cross_table(
            &data.dataset,
            &run.fits.material,
            run.fits.wavelength_um,
            run.fits.truncate_backscatter,
            run.spec,
            &[source],
        )
        .ok();
    }
}

fn eval_point(p: &Point) -> EvalPoint {
    EvalPoint {
        terms: PointTerms::new(p.geometry()),
        channel: p.channel,
        ln_x: p.brdf.ln(),
    }
}

/// Per incidence group: data (its in-plane rows) and evaluation points (all), curves still
/// empty (a bin's curves are drawn at its centre).
fn angle_views(scene: &Scene) -> Vec<AngleView> {
    scene
        .groups()
        .iter()
        .map(|g| {
            let ti = g.angle_deg();
            let pts: Vec<&Point> = g.points.iter().map(|&k| &scene.points[k]).collect();
            let label = g.label.clone();
            let empty = |l: String| Series {
                label: l,
                theta_i_deg: ti,
                points: Vec::new(),
            };
            let in_plane: Vec<(f64, &Point)> = pts
                .iter()
                .filter_map(|p| in_plane_theta_s(p.theta_s_deg, p.phi_s_deg).map(|ts| (ts, *p)))
                .collect();
            AngleView {
                theta_i_deg: ti,
                data: Series {
                    label: format!("data {label}°"),
                    theta_i_deg: ti,
                    points: in_plane.iter().map(|(ts, p)| (*ts, p.brdf)).collect(),
                },
                current: empty(format!("model {label}°")),
                per_angle: None,
                all: None,
                residuals: Vec::new(),
                delta: f64::INFINITY,
                points: pts.iter().map(|p| eval_point(p)).collect(),
                in_plane: in_plane.iter().map(|(_, p)| eval_point(p)).collect(),
                label,
            }
        })
        .collect()
}

/// delta over every point of every angle (the mean of |ln x - ln f|, as `log_error`).
fn scene_delta(spec: ModelSpec, p: &Params, angles: &[AngleView]) -> f64 {
    let n: usize = angles.iter().map(|a| a.points.len()).sum();
    if n == 0 {
        return f64::INFINITY;
    }
    let mut sum = 0.0;
    for pt in angles.iter().flat_map(|a| &a.points) {
        sum += abs_log_error(ln_f(spec, p, pt.channel, &pt.terms), pt.ln_x);
    }
    sum / n as f64
}

/// The log10 range of the data, or None without data.
fn log_range(angles: &[AngleView]) -> Option<(f64, f64)> {
    let ys = angles
        .iter()
        .flat_map(|a| a.data.points.iter())
        .map(|&(_, y)| y.log10())
        .filter(|y| y.is_finite());
    let (lo, hi) = ys.fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), y| {
        (lo.min(y), hi.max(y))
    });
    (lo <= hi).then_some((lo, hi))
}

/// The cross-term channel's points at the chosen incident angles (those it has).
fn cross_scene(st: &ViewerState) -> Result<Option<Scene>, String> {
    let (Some(data), Some(channel)) = (&st.data, st.cross_channel) else {
        return Ok(None);
    };
    if st.scene.is_none() {
        return Ok(None);
    }
    let mut sel = st.selector();
    sel.channels = vec![channel];
    sel.theta_i_deg = None;
    let full = data.dataset.select(&sel).map_err(|e| e.to_string())?;
    let groups = full.groups();
    let angles: Vec<f64> = st
        .selection
        .theta_i_deg
        .iter()
        .copied()
        .filter(|&t| groups.iter().any(|g| g.range.contains(t)))
        .collect();
    if angles.is_empty() {
        return Err(format!(
            "channel {channel} has none of the chosen incident angles"
        ));
    }
    sel.theta_i_deg = Some(angles);
    data.dataset
        .select(&sel)
        .map(Some)
        .map_err(|e| e.to_string())
}
