//! scene -> search -> refine -> `FitResult`: the GPU (or CPU) candidate search, then
//! Levenberg-Marquardt from each of the K best basins in parallel on CPU threads, then the best
//! by delta, with standard errors, correlations, bound flags and the error-against-time trace.

use std::collections::BTreeMap;
use std::sync::Arc;
use std::time::Instant;

use rayon::prelude::*;

use crate::data::{IncidenceRange, Scene};
use crate::gpu::GpuError;
use crate::model::params::{RHO_D, RHO_S};
use crate::model::{
    Channel, Convention, EvalPoint, ModelKind, ModelSpec, PARAM_NAMES, ParamSpace, Params,
    log_error,
};
use crate::refine::{self, FitProblem, LmConfig, LmOutcome, StopReason};
use crate::search::{self, Backend, SearchOptions, SearchProblem};

/// Refinements whose delta lies within this factor of the best count as the same basin.
pub const BASIN_TOLERANCE: f64 = 1.01;
/// A parameter closer to a bound than this fraction of its range is flagged as at the bound.
pub const AT_BOUND_FRACTION: f64 = 1e-6;
/// How many of the best refinement results are polished towards the least delta.
pub const POLISH_STARTS: usize = 2;
/// Refinements whose ends agree to this fraction of delta count as one optimum (one polish).
pub const POLISH_SAME_DELTA: f64 = 1e-7;
/// The stages of the polish: eps of the smoothed absolute deviation, as fractions of the
/// start's delta; each stage is a short Levenberg-Marquardt run.
pub const POLISH_EPS: [f64; 3] = [0.1, 0.01, 0.001];
/// Iterations of each polish round (most converge in far fewer; the cap matters where the
/// optimum lies at the end of a long valley).
pub const POLISH_ITERS: u64 = 300;
/// Levenberg-Marquardt iterations every start gets before the starts are ranked.
pub const PROBE_ITERS: u64 = 10;
/// How many of the probed starts (those that had not converged yet, best delta first, one per
/// level of delta) continue to convergence.
pub const CONTINUE_STARTS: usize = 6;
/// The continuations take the geodesic acceleration (`refine::lm`). Why: narrow lobes leave a
/// curved valley (the lobe width s grows with the shape q along it, the index n moves too)
/// where plain Levenberg-Marquardt crawls and its cost-change test stops it early: on PNT
/// 01006 NIR pp at 60 degrees (lobe narrower than the 1 degree sampling) the continuations
/// stopped at q = 1.7-3.9, 0.1-0.35 % above the valley's floor at q >= 6, on 13 seeds in 30;
/// with it on none, and the 72 fits of the bundled and synthetic timing scenes got 9 % faster
/// (the continuations need fewer iterations) with no delta worse. In the probes (10
/// iterations) and the polish it cost time for no gain; on fits under SMALL_SCENE_POINTS
/// (least-squares continuations) it sent nist_ptfe ss 60 and pp 0.001 from 30 of 30 seeds
/// within 0.1 % to 26 and 28 of 30, so they go without.
pub const CONTINUE_GEODESIC: bool = true;
/// Fits of fewer points than this also polish from the specular-only face of
/// SMALL_SCENE_FACE_STARTS ends, and refine by least squares (REFINE_EPS) without the geodesic
/// acceleration (CONTINUE_GEODESIC).
pub const SMALL_SCENE_POINTS: usize = 64;
/// See SMALL_SCENE_POINTS. Why: the polish is cheap there, and the misses were flat valleys
/// and the specular-only face (`face_polish`). On nist_ptfe's 18 points per angle, seeds 1-30
/// each, within 0.1 % of the best known delta: four plain polish starts (as before) reached
/// ss 0.001 on 15, pp 0.001 on 4 (its optimum, rho_d = 0 and q = 10, lies 0.6 % below the
/// one they found); two plain and two face polishes: 29 and 30, with ss 60, ss 75 and pp 15
/// at 30 as before, at about the same fit time.
pub const SMALL_SCENE_FACE_STARTS: usize = 2;
/// Of the CONTINUE_STARTS continuations, how many are chosen for their distance in parameter
/// space from the others (and from the converged probes) rather than for their delta.
pub const DIVERSE_STARTS: usize = 2;
/// Only probes within this factor of the best probe's delta are candidates for those.
pub const DIVERSE_DELTA_FACTOR: f64 = 3.0;
/// eps of the smoothed absolute deviation that the probes and continuations minimize on
/// scenes of SMALL_SCENE_POINTS or more, as a fraction of the best start's delta (least
/// squares below). Why: least squares and delta rank basins differently; on PNT 36495 VIS pp
/// at 30 degrees the broad weak lobe's probes stood 0.7 % above the diffuse-only basin's in
/// least squares, at one level of delta with another basin's, and none continued, so its polish
/// (to 2.5 % below the diffuse-only answer) never ran on 1 seed in 10 (10 of 10 with this; also
/// stiff_n100 pp 20 from 9 to 10 of 10; bench/compare_scipy.py: 108 -> 110 of 112 fits).
/// On the 18-point NIST PTFE fits it sent pp 75 to +34 % on 1 seed in 10 and pp 0.001 from
/// 10 of 10 to 3 of 10 seeds, hence the size limit.
pub const REFINE_EPS: f64 = 0.1;
/// Probes whose deltas agree to this fraction count as one level. Why: where the lobe
/// contributes little, every narrow-lobe start probes to about the diffuse-only delta; seen on
/// PNT 36495 VIS pp at 30 degrees, where 29 of 32 probes stood at 0.01665 (+-1e-5) and filled
/// every continuation, while the three broad-lobe probes (0.0167) lead to 0.0162.
pub const PROBE_SAME_DELTA: f64 = 1e-3;

/// A possible answer of a fit: parameters, their delta, and the run that produced them.
#[derive(Clone, Copy, Debug, PartialEq)]
struct Answer {
    params: Params,
    log_error: f64,
    stop: StopReason,
    iterations: u64,
}

impl Answer {
    fn of(o: &LmOutcome, params: Params, log_error: f64) -> Self {
        Self {
            params,
            log_error,
            stop: o.stop,
            iterations: o.iterations,
        }
    }
}

/// Minimizes delta = mean |r_k| itself from a least-squares result: Levenberg-Marquardt on the
/// smoothed absolute deviation sum (sqrt(r_k^2 + eps^2) - eps) (`refine::soft_l1`), with eps
/// shrinking over the stages of POLISH_EPS (fractions of the start's mean |r_k|), so that each
/// stage starts near its own optimum. Keeps the lowest delta seen. Returns the answer and its
/// trace on the fit's clock.
fn l1_polish(
    fp: &FitProblem,
    start: Answer,
    lm: &LmConfig,
    t0: Instant,
) -> (Answer, Vec<(f64, f64)>) {
    let mut best = start;
    let mut trace = Vec::new();
    let config = LmConfig {
        max_iters: POLISH_ITERS,
        ..*lm
    };
    let mean_abs = start.log_error;
    if !mean_abs.is_finite() {
        return (best, trace);
    }
    for frac in POLISH_EPS {
        let smoothed = FitProblem {
            soft_l1: Some((frac * mean_abs).max(1e-12)),
            ..fp.clone()
        };
        let offset = t0.elapsed().as_secs_f64();
        let o = refine::refine(&smoothed, best.params, &config);
        trace.extend(o.trace.iter().map(|&(t, d)| (offset + t, d)));
        let (p, d) = o.best_iterate;
        if d < best.log_error {
            best = Answer {
                params: p,
                log_error: d,
                stop: o.stop,
                iterations: best.iterations + o.iterations,
            };
        }
    }
    (best, trace)
}

/// The start of the specular-only polish from answer `a`: rho_d at its lower bound (the face
/// of the box where the diffuse term vanishes for the default bound 0) and ln rho_s shifted by
/// the median of the residuals there (with rho_d = 0 the shift that minimizes delta exactly);
/// `None` when rho_d or rho_s is not free, or the model is not finite there.
fn specular_face_start(fp: &FitProblem, a: &Answer) -> Option<Answer> {
    if !(fp.is_free(RHO_D) && fp.is_free(RHO_S)) {
        return None;
    }
    let mut p = a.params;
    p.rho_d = fp.space.lo[RHO_D];
    let mut r: Vec<f64> = fp.residuals(&p).iter().copied().collect();
    if r.is_empty() || !r.iter().all(|v| v.is_finite()) {
        return None;
    }
    r.sort_by(f64::total_cmp);
    let median = r[r.len() / 2];
    p.rho_s = (p.rho_s * (-median).exp()).clamp(fp.space.lo[RHO_S], fp.space.hi[RHO_S]);
    let log_error = fp.delta(&p);
    log_error.is_finite().then_some(Answer {
        params: p,
        log_error,
        ..*a
    })
}

/// `l1_polish` on the specular-only face (rho_d held at its lower bound), then on the whole
/// box from where that ended. Why: on nist_ptfe at normal incidence (ss, 0.001 degrees, 18
/// points) the optimum has rho_d = 2e-4, rho_s = 174, q = 10 and n = 1.005 (the Fresnel
/// factor's rise with angle makes the lobe); from the diffuse-dominated ends (rho_d = 0.5,
/// rho_s = 0.2) the polish stopped 0.2-1.4 % above it on 6 seeds in 10, from this start on
/// none (`rrfit fit ... --fix rho_d=0` found it on 10 of 10).
fn face_polish(
    fp: &FitProblem,
    start: Answer,
    lm: &LmConfig,
    t0: Instant,
) -> (Answer, Vec<(f64, f64)>) {
    let mut face = fp.clone();
    face.space.fixed[RHO_D] = Some(start.params.rho_d);
    let (on_face, mut trace) = l1_polish(&face, start, lm, t0);
    let (best, rest) = l1_polish(fp, on_face, lm, t0);
    trace.extend(rest);
    (best, trace)
}

/// The probes that continue, from `order` (the unconverged probes, best delta first, one per
/// level): the first CONTINUE_STARTS - DIVERSE_STARTS by delta, then DIVERSE_STARTS chosen for
/// distance in parameter space among those within DIVERSE_DELTA_FACTOR of the best probe.
/// Why: a valley that drifts towards a bound (n = 1 on STD 00696 MWIR ss at 60 degrees) can
/// hold every one of the best levels, while the basin of the optimum stands 20 % higher after
/// the probe, at other s and q.
fn pick_continuations(fp: &FitProblem, outcomes: &[LmOutcome], order: Vec<usize>) -> Vec<usize> {
    let by_delta = CONTINUE_STARTS.saturating_sub(DIVERSE_STARTS);
    let mut chosen: Vec<usize> = order.iter().copied().take(by_delta).collect();
    let best = outcomes
        .iter()
        .map(|o| o.best_iterate.1)
        .fold(f64::INFINITY, f64::min);
    let (lo, hi) = fp.internal_bounds();
    let at = |i: usize| fp.to_internal(&outcomes[i].best_iterate.0);
    // Chebyshev distance in the solver's coordinates, each over its range.
    let dist = |a: &nalgebra::DVector<f64>, b: &nalgebra::DVector<f64>| {
        (0..a.len())
            .map(|k| {
                let w = hi[k] - lo[k];
                if w > 0.0 && w.is_finite() {
                    (a[k] - b[k]).abs() / w
                } else {
                    0.0
                }
            })
            .fold(0.0, f64::max)
    };
    // The converged probes are basins already reached: new starts keep away from them too.
    let mut seen: Vec<nalgebra::DVector<f64>> = (0..outcomes.len())
        .filter(|&i| chosen.contains(&i) || outcomes[i].stop != StopReason::MaxIterations)
        .filter(|&i| outcomes[i].best_iterate.1.is_finite())
        .map(at)
        .collect();
    let mut pool: Vec<(usize, nalgebra::DVector<f64>)> = order
        .iter()
        .copied()
        .skip(by_delta)
        .filter(|&i| outcomes[i].best_iterate.1 <= DIVERSE_DELTA_FACTOR * best)
        .map(|i| (i, at(i)))
        .collect();
    while chosen.len() < CONTINUE_STARTS && !pool.is_empty() {
        let far = |u: &nalgebra::DVector<f64>| {
            seen.iter()
                .map(|v| dist(u, v))
                .fold(f64::INFINITY, f64::min)
        };
        let k = (0..pool.len())
            .max_by(|&a, &b| far(&pool[a].1).total_cmp(&far(&pool[b].1)))
            .expect("pool is not empty");
        let (i, u) = pool.swap_remove(k);
        chosen.push(i);
        seen.push(u);
    }
    // Fewer diverse candidates than slots: the rest by delta, as before.
    for &i in &order {
        if chosen.len() >= CONTINUE_STARTS {
            break;
        }
        if !chosen.contains(&i) {
            chosen.push(i);
        }
    }
    chosen
}

/// A probe run on the coarse subset, re-scored on all the points: its end point and the better
/// (over all points) of its end and its best iterate, its trace reduced to its end.
fn on_all_points(fp: &FitProblem, mut o: LmOutcome) -> LmOutcome {
    let end = o.trace.last().map_or(0.0, |p| p.0);
    o.log_error = fp.delta(&o.params);
    o.cost = fp.cost(&o.params);
    let d_best = fp.delta(&o.best_iterate.0);
    o.best_iterate = if d_best < o.log_error {
        (o.best_iterate.0, d_best)
    } else {
        (o.params, o.log_error)
    };
    o.trace = vec![(end, o.best_iterate.1)];
    o
}

/// How the points of a fit share its objective.
#[derive(clap::ValueEnum, Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Weights {
    /// Every point alike: delta as defined (thesis Eq. 29)
    #[default]
    Points,
    /// Every incidence group (and channel) the same total weight, however finely sampled
    Groups,
}

/// How a fit searches and refines.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FitOptions {
    pub candidates: u64,
    pub top_k: usize,
    pub seed: u64,
    pub lm: LmConfig,
    /// The weighting of 'all' and joint fits (the search ranks unweighted either way).
    pub weights: Weights,
}

impl FitOptions {
    /// The options of a fit's search.
    pub fn search(&self) -> SearchOptions {
        SearchOptions {
            candidates: self.candidates,
            top_k: self.top_k,
            seed: self.seed,
            all: false,
        }
    }
}

impl Default for FitOptions {
    fn default() -> Self {
        Self {
            candidates: 1 << 11,
            top_k: 32,
            seed: 1,
            lm: LmConfig::default(),
            weights: Weights::Points,
        }
    }
}

/// One correlation between two fitted parameters.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Correlation {
    pub a: String,
    pub b: String,
    #[serde(deserialize_with = "crate::io::nonfinite::f64")]
    pub r: f64,
}

/// The outcome of one fit (one incidence group, or 'all'). Deserialize reads a study's resume
/// file back (`study::resume`), where a non-finite number was written as null.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct FitResult {
    /// The incidence group ("30" for a discrete angle, "10-20" for a bin) or "all".
    pub label: String,
    /// The distinct incident angles of the points.
    pub theta_i_deg: Vec<f64>,
    /// The incidence group's range (None for 'all').
    pub theta_i_range: Option<IncidenceRange>,
    pub channels: Vec<Channel>,
    pub n_points: usize,
    pub params: Params,
    /// delta as defined: the unweighted mean over the points.
    #[serde(deserialize_with = "crate::io::nonfinite::f64")]
    pub log_error: f64,
    /// The weighted delta the fit minimized (`--weights groups`), None when unweighted.
    pub weighted_log_error: Option<f64>,
    /// Free parameters at a bound, e.g. "q=lo", "kappa=hi".
    pub at_bounds: Vec<String>,
    /// Standard error per parameter (null when fixed, at a bound, or not identifiable).
    pub stderr: std::collections::BTreeMap<String, Option<f64>>,
    /// How `stderr` and `correlations` were formed (`refine::uncertainty`).
    pub stderr_method: refine::StderrMethod,
    /// The strongest correlations between free parameters, |r| descending.
    pub correlations: Vec<Correlation>,
    /// Parameters that the data do not determine, in words.
    pub warnings: Vec<String>,
    #[serde(deserialize_with = "crate::io::nonfinite::f64")]
    pub condition_jtj: f64,
    /// How many of the K refinements ended within 1 % of the best delta.
    pub basin_count: usize,
    pub refinements: usize,
    pub candidates: u64,
    pub top_k: usize,
    pub stop_reason: StopReason,
    pub iterations: u64,
    /// The best delta of the search alone, before refinement.
    #[serde(deserialize_with = "crate::io::nonfinite::f64")]
    pub search_log_error: f64,
    pub time_s: f64,
    /// Where time_s went.
    pub phase_s: PhaseTimes,
    /// (seconds since the fit started, best delta so far) through the search and each
    /// Levenberg-Marquardt iteration.
    #[serde(deserialize_with = "crate::io::nonfinite::pairs")]
    pub trace: Vec<(f64, f64)>,
    /// delta of these parameters on each incidence group alone, keyed by the group's angle
    /// (`IncidenceGroup::angle_deg`: its angle, or a bin's centre): the thesis' "30 (All)" rows.
    #[serde(deserialize_with = "crate::io::nonfinite::pairs")]
    pub log_error_by_angle: Vec<(f64, f64)>,
}

/// Where a fit's time went, seconds; they add up to its time_s.
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct PhaseTimes {
    /// The candidate search, and the start deltas over all points.
    pub search: f64,
    /// The short Levenberg-Marquardt probe of every start.
    pub probes: f64,
    /// The continuations of the most promising probes to convergence.
    pub continuations: f64,
    /// The least-absolute-deviation polish of the best few.
    pub polish: f64,
    /// Standard errors, correlations and the rest of the report.
    pub uncertainty: f64,
}

/// Why a fit could not be made.
#[derive(Debug, thiserror::Error)]
pub enum FitError {
    #[error(transparent)]
    Gpu(#[from] GpuError),
    #[error(
        "fit {label}: no candidate gives a finite, positive model at all {n_points} points (check the bounds and fixed parameters)"
    )]
    NoFiniteStart { label: String, n_points: usize },
    #[error(
        "fit {channel}: every {channel} row lies in the plane of incidence (phi_s = 0 or 180 deg), where the {model} model's cross-polarized factor is 0 (Q_sp = Q_ps = 0; Priest-Germer T_sp = T_ps = 0): the model is rho_d / pi alone and says nothing of rho_s, s, q, n or kappa; fit {channel} on out-of-plane rows (phi_s other than 0 and 180), or fit ss, pp or unpolarized (alone, or with {channel} in a joint fit --channels)"
    )]
    CrossInPlane { channel: Channel, model: ModelKind },
}

/// The in-plane cross-polarized check: a scene of sp and/or ps only, every row in the plane of
/// incidence, with a model whose cross-polarized factor vanishes there (rr, Priest-Germer) and a
/// diffuse term that can be positive (with rho_d = 0 the
/// model is not finite there at all, and the search says so).
fn check_cross_in_plane(
    scene: &Scene,
    spec: ModelSpec,
    space: &ParamSpace,
) -> Result<(), FitError> {
    let cross_only = scene
        .channels
        .iter()
        .all(|c| matches!(c, Channel::Sp | Channel::Ps));
    let diffuse_free = space.fixed[RHO_D].is_none_or(|v| v > 0.0) && space.hi[RHO_D] > 0.0;
    let vanishes = matches!(spec.kind, ModelKind::Rr | ModelKind::PriestGermer);
    if vanishes && cross_only && diffuse_free && !scene.has_out_of_plane() {
        return Err(FitError::CrossInPlane {
            channel: scene.channels[0],
            model: spec.kind,
        });
    }
    Ok(())
}

/// Fits one set of points.
pub fn fit_points(
    backend: &Backend<'_>,
    label: &str,
    theta_i_deg: Vec<f64>,
    spec: ModelSpec,
    points: Vec<EvalPoint>,
    space: &ParamSpace,
    opts: &FitOptions,
) -> Result<FitResult, FitError> {
    fit_points_weighted(backend, label, theta_i_deg, spec, points, None, space, opts)
}

/// `fit_points` with point weights (mean 1, one per point; `group_weights`): the search ranks
/// its candidates on the unweighted delta, the refinements, the polish and the choice of the
/// answer use the weighted one; the result reports both.
#[allow(clippy::too_many_arguments)]
pub fn fit_points_weighted(
    backend: &Backend<'_>,
    label: &str,
    theta_i_deg: Vec<f64>,
    spec: ModelSpec,
    points: Vec<EvalPoint>,
    weights: Option<Vec<f64>>,
    space: &ParamSpace,
    opts: &FitOptions,
) -> Result<FitResult, FitError> {
    let t0 = Instant::now();
    let mut channels: Vec<Channel> = points.iter().map(|p| p.channel).collect();
    channels.sort();
    channels.dedup();
    // The search and the probes rank on the coarse subset; everything after, and every delta
    // reported, uses all the points.
    let coarse = search::subset::coarse_subset(&points);
    let coarse_weights: Option<Arc<[f64]>> = match (&coarse, &weights) {
        (Some(ix), Some(w)) => Some(ix.iter().map(|&i| w[i]).collect()),
        _ => weights.as_deref().map(Arc::from),
    };
    let weights: Option<Arc<[f64]>> = weights.map(Arc::from);
    let (search_points, all_points) = match coarse {
        Some(ix) => (ix.iter().map(|&i| points[i]).collect(), Some(points)),
        None => (points, None),
    };
    let problem = SearchProblem::new(spec, search_points, space.clone());
    let found = search::run(backend, &problem, &opts.search())?;
    // The problem of all points, and the coarse one the probes run on (None: the same).
    let (mut fp, mut coarse_fp) = match all_points {
        Some(all) => (
            FitProblem::new(spec, all, space.clone()),
            Some(FitProblem::new(spec, problem.points, space.clone())),
        ),
        None => (FitProblem::new(spec, problem.points, space.clone()), None),
    };
    fp.weights = weights.clone();
    if let Some(c) = coarse_fp.as_mut() {
        c.weights = coarse_weights;
    }
    let mut top = found.top.clone();
    if coarse_fp.is_some() || weights.is_some() {
        for c in &mut top {
            c.log_error = fp.delta(&c.params);
        }
    }
    let search_best = top
        .iter()
        .map(|c| c.log_error)
        .fold(f64::INFINITY, f64::min);
    // What the probes and continuations minimize (`refine_fp`, and the coarse problem): on
    // scenes of SMALL_SCENE_POINTS or more, the smoothed absolute deviation of the polish's
    // first stage (eps = REFINE_EPS of the best start's delta), so that they rank basins by
    // (nearly) the reported metric; least squares on smaller ones. `fp` itself stays least
    // squares (the polish sets its own eps, the uncertainty needs plain residuals).
    let small = fp.points.len() < SMALL_SCENE_POINTS;
    let refine_eps =
        (!small && search_best.is_finite()).then(|| (REFINE_EPS * search_best).max(1e-12));
    let refine_fp = FitProblem {
        soft_l1: refine_eps,
        ..fp.clone()
    };
    if let Some(c) = coarse_fp.as_mut() {
        c.soft_l1 = refine_eps;
    }
    let search_s = t0.elapsed().as_secs_f64();
    let mut trace: Vec<(f64, f64)> = if coarse_fp.is_some() {
        vec![(search_s, search_best)]
    } else {
        found.trace.clone()
    };
    let lm_start = t0.elapsed().as_secs_f64();
    // Every start gets a short probe; the most promising continue to convergence.
    let probe = LmConfig {
        max_iters: PROBE_ITERS.min(opts.lm.max_iters),
        ..opts.lm
    };
    let mut outcomes: Vec<LmOutcome> = top
        .par_iter()
        .map(|c| match &coarse_fp {
            Some(cfp) => on_all_points(&fp, refine::refine(cfp, c.params, &probe)),
            None => refine::refine(&refine_fp, c.params, &probe),
        })
        .collect();
    let probes_end = t0.elapsed().as_secs_f64();
    let mut order: Vec<usize> = (0..outcomes.len())
        .filter(|&i| outcomes[i].stop == StopReason::MaxIterations)
        .collect();
    order.sort_by(|&a, &b| {
        outcomes[a]
            .best_iterate
            .1
            .total_cmp(&outcomes[b].best_iterate.1)
    });
    // One probe per level of delta: probes that stand at the same delta (to PROBE_SAME_DELTA)
    // are on one plateau or in one basin, and one of them continues for all.
    let mut levels: Vec<f64> = Vec::new();
    order.retain(|&i| {
        let d = outcomes[i].best_iterate.1;
        let same = levels.iter().any(|l| (d - l).abs() <= PROBE_SAME_DELTA * l);
        if !same {
            levels.push(d);
        }
        !same
    });
    let order = pick_continuations(&fp, &outcomes, order);
    let continued: Vec<(usize, LmOutcome)> = order
        .into_par_iter()
        .map(|i| {
            let o = &outcomes[i];
            let rest = LmConfig {
                max_iters: opts.lm.max_iters.saturating_sub(o.iterations).max(1),
                geodesic: CONTINUE_GEODESIC && !small,
                ..opts.lm
            };
            let mut c = refine::refine(&refine_fp, o.params, &rest);
            c.iterations += o.iterations;
            c.evaluations += o.evaluations;
            let offset = o.trace.last().map_or(0.0, |p| p.0);
            let mut trace = o.trace.clone();
            trace.extend(c.trace.iter().map(|&(t, d)| (offset + t, d)));
            c.trace = trace;
            if o.best_iterate.1 < c.best_iterate.1 {
                c.best_iterate = o.best_iterate;
            }
            (i, c)
        })
        .collect();
    for (i, c) in continued {
        outcomes[i] = c;
    }
    let continuations_end = t0.elapsed().as_secs_f64();
    // Every point a refinement passed through is a possible answer: least squares (what LM
    // minimizes) and delta (the mean absolute log error the thesis reports) need not agree on
    // the best one, so the answer is the lowest delta seen.
    let mut pool: Vec<Answer> = outcomes
        .iter()
        .flat_map(|o| {
            [
                Answer::of(o, o.params, o.log_error),
                Answer::of(o, o.best_iterate.0, o.best_iterate.1),
            ]
        })
        .filter(|a| a.log_error.is_finite())
        .collect();
    pool.sort_by(|a, b| a.log_error.total_cmp(&b.log_error));
    pool.dedup_by(|a, b| (a.log_error - b.log_error).abs() <= 1e-12 * b.log_error);
    if pool.is_empty() {
        return Err(FitError::NoFiniteStart {
            label: label.to_string(),
            n_points: fp.points.len(),
        });
    }
    let mut traces: Vec<(f64, f64)> = outcomes
        .iter()
        .flat_map(|o| o.trace.iter().map(|&(t, d)| (lm_start + t, d)))
        .collect();
    // Then minimize delta itself from the best few refinements (a smoothed absolute
    // deviation): the better end of each, not two points of one path, and not one optimum
    // that two refinements reached.
    // (best_iterate is the better end: never worse than the end point.)
    let mut ends: Vec<Answer> = outcomes
        .iter()
        .map(|o| Answer::of(o, o.best_iterate.0, o.best_iterate.1))
        .filter(|a| a.log_error.is_finite())
        .collect();
    ends.sort_by(|a, b| a.log_error.total_cmp(&b.log_error));
    let mut starts: Vec<Answer> = Vec::new();
    for a in ends {
        if starts.len() == POLISH_STARTS {
            break;
        }
        if !starts
            .iter()
            .any(|b| (a.log_error - b.log_error).abs() <= POLISH_SAME_DELTA * b.log_error)
        {
            starts.push(a);
        }
    }
    // Small scenes also polish from the specular-only face of the best ends (their own jobs,
    // first, so that rayon starts them at once: each runs two polishes).
    let face: Vec<Answer> = if small {
        starts
            .iter()
            .take(SMALL_SCENE_FACE_STARTS)
            .filter_map(|a| specular_face_start(&fp, a))
            .collect()
    } else {
        Vec::new()
    };
    let jobs: Vec<(Answer, bool)> = face
        .into_iter()
        .map(|a| (a, true))
        .chain(starts.into_iter().map(|a| (a, false)))
        .collect();
    let polished: Vec<(Answer, Vec<(f64, f64)>)> = jobs
        .into_par_iter()
        .map(|(a, on_face)| {
            if on_face {
                face_polish(&fp, a, &opts.lm, t0)
            } else {
                l1_polish(&fp, a, &opts.lm, t0)
            }
        })
        .collect();
    let polish_end = t0.elapsed().as_secs_f64();
    for (a, t) in polished {
        traces.extend(t);
        pool.push(a);
    }
    let best = pool
        .iter()
        .min_by(|a, b| a.log_error.total_cmp(&b.log_error))
        .cloned()
        .expect("pool is not empty");
    // Error against run time: every refinement's trace on the fit's clock, then the running
    // minimum (what the user would have had, had the fit stopped then).
    traces.sort_by(|a, b| a.0.total_cmp(&b.0));
    for e in trace.iter_mut() {
        e.1 = e.1.max(best.log_error);
    }
    let mut running = trace
        .last()
        .map_or(f64::INFINITY, |p| p.1)
        .min(search_best.max(best.log_error));
    if trace.is_empty() {
        trace.push((search_s, running));
    }
    // Trace entries are deltas to rounding (the search's in f32, the polish's from its
    // transformed residuals); none counts below the answer, whose delta is formed exactly.
    for (t, d) in traces {
        let d = d.max(best.log_error);
        if d < running {
            running = d;
            trace.push((t, d));
        }
    }
    // Basins: refinements whose best point lies within 1 % of the best refinement's (before the
    // polish, which starts from the best few only).
    let refined_best = outcomes
        .iter()
        .map(|o| o.best_iterate.1)
        .fold(f64::INFINITY, f64::min);
    let basin_count = outcomes
        .iter()
        .filter(|o| o.best_iterate.1 <= refined_best * BASIN_TOLERANCE)
        .count();
    let u = refine::uncertainty(&fp, &best.params);
    let at_bounds = at_bounds(space, &best.params);
    let stderr = PARAM_NAMES
        .iter()
        .zip(u.stderr)
        .map(|(n, s)| (n.to_string(), s))
        .collect();
    let correlations = u
        .correlations
        .iter()
        .take(3)
        .map(|&(a, b, r)| Correlation {
            a: PARAM_NAMES[a].to_string(),
            b: PARAM_NAMES[b].to_string(),
            r,
        })
        .collect();
    let time_s = t0.elapsed().as_secs_f64();
    // The trace ends at the reported delta (the search's entries are f32 figures, the rest f64).
    trace.push((time_s, best.log_error));
    // delta as defined, and the weighted one that was minimized.
    let (delta, weighted_log_error) = match &weights {
        Some(_) => (
            log_error(spec, &best.params, &fp.points),
            Some(best.log_error),
        ),
        None => (best.log_error, None),
    };
    Ok(FitResult {
        label: label.to_string(),
        theta_i_deg,
        theta_i_range: None,
        channels,
        n_points: fp.points.len(),
        params: best.params,
        log_error: delta,
        weighted_log_error,
        at_bounds,
        stderr,
        stderr_method: u.method,
        correlations,
        warnings: u.unidentifiable,
        condition_jtj: u.condition_jtj,
        basin_count,
        refinements: outcomes.len(),
        candidates: found.plan.candidates(),
        top_k: opts.top_k,
        stop_reason: best.stop,
        iterations: best.iterations,
        search_log_error: search_best,
        time_s,
        phase_s: PhaseTimes {
            search: lm_start,
            probes: probes_end - lm_start,
            continuations: continuations_end - probes_end,
            polish: polish_end - continuations_end,
            uncertainty: time_s - polish_end,
        },
        trace,
        log_error_by_angle: Vec::new(),
    })
}

/// Free parameters that ended at a bound.
pub fn at_bounds(space: &ParamSpace, p: &Params) -> Vec<String> {
    let v = p.to_array();
    let mut out = Vec::new();
    for i in space.free() {
        let tol = AT_BOUND_FRACTION * (space.hi[i] - space.lo[i]);
        if v[i] <= space.lo[i] + tol {
            out.push(format!("{}=lo", PARAM_NAMES[i]));
        } else if v[i] >= space.hi[i] - tol {
            out.push(format!("{}=hi", PARAM_NAMES[i]));
        }
    }
    out
}

/// Which fits to run on a scene.
#[derive(clap::ValueEnum, Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum FitMode {
    /// One fit per incident angle
    PerAngle,
    /// One parameter set for every incident angle
    All,
    /// Both (the thesis' protocol)
    #[default]
    Both,
}

/// The fits of one scene.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct SceneFits {
    pub material: String,
    pub wavelength_um: f64,
    pub channels: Vec<Channel>,
    pub convention: Convention,
    pub truncate_backscatter: bool,
    /// Seconds of set-up before the first fit (GPU pipeline builds), not in any fit's time_s.
    pub setup_s: f64,
    pub fits: Vec<FitResult>,
    /// Fits not run: groups (or the whole scene) with too few points.
    pub skipped: Vec<SkippedFit>,
    /// How the scene's incidences were grouped, where that needs saying (one line each).
    pub notes: Vec<String>,
}

/// No fit runs on fewer points than this many per free parameter.
pub const MIN_POINTS_PER_FREE_PARAM: usize = 4;

/// A fit that was not run, and why.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct SkippedFit {
    /// The group's label, or "all".
    pub label: String,
    pub n_points: usize,
    /// The fewest points a fit of this space runs on.
    pub min_points: usize,
    pub reason: String,
}

/// The fewest points a fit in `space` runs on: MIN_POINTS_PER_FREE_PARAM per free parameter.
pub fn min_points(space: &ParamSpace) -> usize {
    MIN_POINTS_PER_FREE_PARAM * space.free().len()
}

/// The skip record of a fit of `n_points` in `space`, or None when it may run.
pub fn too_few_points(label: &str, n_points: usize, space: &ParamSpace) -> Option<SkippedFit> {
    let min = min_points(space);
    (n_points < min).then(|| SkippedFit {
        label: label.to_string(),
        n_points,
        min_points: min,
        reason: format!(
            "{n_points} points, fewer than {MIN_POINTS_PER_FREE_PARAM} per free parameter \
             ({min} for {} free)",
            space.free().len()
        ),
    })
}

/// Formats an incident angle as the thesis' tables do ("30", "0.001", "22.5").
pub fn angle_label(theta_i_deg: f64) -> String {
    crate::data::groups::angle_label(theta_i_deg)
}

/// Point weights (in point order, mean 1) that give every cell of the scene, an incidence
/// group in one channel, the same total weight: w_k = N / (cells x points of k's cell).
/// Points in no group (outside every bin) form one more cell per channel. None when the scene
/// has a single cell (every weight would be 1).
pub fn group_weights(scene: &Scene) -> Option<Vec<f64>> {
    let mut cell_of = vec![usize::MAX; scene.points.len()];
    for (gi, g) in scene.groups().iter().enumerate() {
        for &k in &g.points {
            cell_of[k] = gi;
        }
    }
    let keys: Vec<(usize, u32)> = scene
        .points
        .iter()
        .zip(&cell_of)
        .map(|(p, &g)| (g, p.channel.code()))
        .collect();
    let mut counts: BTreeMap<(usize, u32), usize> = BTreeMap::new();
    for k in &keys {
        *counts.entry(*k).or_default() += 1;
    }
    if counts.len() < 2 {
        return None;
    }
    let n = scene.points.len() as f64;
    let cells = counts.len() as f64;
    Some(
        keys.iter()
            .map(|k| n / (cells * counts[k] as f64))
            .collect(),
    )
}

/// The weights of a fit of `scene` under `weights`.
fn fit_weights(scene: &Scene, weights: Weights) -> Option<Vec<f64>> {
    match weights {
        Weights::Points => None,
        Weights::Groups => group_weights(scene),
    }
}

/// How many fits `fit_scene` runs on a scene in a mode (groups with too few points left out).
pub fn planned_fits(scene: &Scene, space: &ParamSpace, mode: FitMode) -> usize {
    let groups = scene
        .groups()
        .iter()
        .filter(|g| too_few_points(&g.label, g.points.len(), space).is_none())
        .count();
    let all = usize::from(too_few_points("all", scene.points.len(), space).is_none());
    match mode {
        FitMode::PerAngle => groups,
        FitMode::All => all,
        FitMode::Both => groups + all,
    }
}

/// Runs the per-group and/or 'all' fits of a scene (`Scene::groups`); a group (or the scene)
/// with fewer than `min_points` points is not fitted but listed in `SceneFits::skipped`.
/// `progress` is called after each fit.
pub fn fit_scene(
    backend: &Backend<'_>,
    scene: &Scene,
    spec: ModelSpec,
    space: &ParamSpace,
    mode: FitMode,
    opts: &FitOptions,
    progress: &mut dyn FnMut(&FitResult),
) -> Result<SceneFits, FitError> {
    check_cross_in_plane(scene, spec, space)?;
    // Every fit of the scene searches with the same model, channels and space: their GPU
    // pipelines are built once, before the first fit's clock starts.
    let setup_s = search::prepare(
        backend,
        &SearchProblem::new(spec, scene.eval_points(), space.clone()),
        &opts.search(),
    )?;
    let mut fits = Vec::new();
    let mut skipped = Vec::new();
    let groups = scene.groups();
    if matches!(mode, FitMode::PerAngle | FitMode::Both) {
        for g in &groups {
            if let Some(s) = too_few_points(&g.label, g.points.len(), space) {
                skipped.push(s);
                continue;
            }
            let sub = scene.group_scene(g);
            let mut r = fit_points_weighted(
                backend,
                &g.label,
                g.theta_i_deg.clone(),
                spec,
                sub.eval_points(),
                fit_weights(&sub, opts.weights),
                space,
                opts,
            )?;
            r.theta_i_range = Some(g.range);
            r.log_error_by_angle = vec![(g.angle_deg(), r.log_error)];
            progress(&r);
            fits.push(r);
        }
    }
    if matches!(mode, FitMode::All | FitMode::Both) {
        if let Some(s) = too_few_points("all", scene.points.len(), space) {
            skipped.push(s);
        } else {
            let mut r = fit_points_weighted(
                backend,
                "all",
                scene.theta_i_deg.clone(),
                spec,
                scene.eval_points(),
                fit_weights(scene, opts.weights),
                space,
                opts,
            )?;
            r.log_error_by_angle = groups
                .iter()
                .map(|g| {
                    (
                        g.angle_deg(),
                        log_error(spec, &r.params, &scene.group_scene(g).eval_points()),
                    )
                })
                .collect();
            progress(&r);
            fits.push(r);
        }
    }
    Ok(SceneFits {
        material: scene.material.clone(),
        wavelength_um: scene.wavelength_um,
        channels: scene.channels.clone(),
        convention: spec.convention,
        truncate_backscatter: scene.truncate_backscatter,
        setup_s,
        fits,
        skipped,
        notes: scene.grouping_note.iter().cloned().collect(),
    })
}
