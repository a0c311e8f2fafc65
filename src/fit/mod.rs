//! scene -> search -> refine -> `FitResult`: the GPU (or CPU) candidate search, then
//! Levenberg-Marquardt from each of the K best basins in parallel on CPU threads, then the best
//! by delta, with standard errors, correlations, bound flags and the error-against-time trace.
//!
//! A fit's stages, each a function with typed input and output: the search ranks candidates
//! (on a thinning of a large scene's points, `Split`), every start gets a short probe (on a
//! coarse subset of a large scene) and the most
//! promising continue to convergence (`probes`), the best ends are polished towards the least
//! delta (`polish`), and the answer is assembled with its uncertainty and trace (`Trace`). Their
//! rules are a [`Strategy`].

mod polish;
mod probes;
mod scene;
mod strategy;
mod trace;

use std::sync::Arc;
use std::time::Instant;

use rayon::prelude::*;

use crate::data::{IncidenceRange, Scene};
use crate::gpu::GpuError;
use crate::model::params::RHO_D;
use crate::model::{
    Channel, EvalPoint, ModelKind, ModelSpec, PARAM_NAMES, ParamSpace, Params, distinct_channels,
    log_error,
};
use crate::refine::{self, FitProblem, LmConfig, LmOutcome, StopReason};
use crate::search::{self, Backend, SearchOptions, SearchOutput, SearchProblem, TopCandidate};

use polish::{Answer, Steps};
use probes::Problems;
pub use scene::{
    FitMode, MIN_POINTS_PER_FREE_PARAM, SceneFits, SkippedFit, angle_label, fit_scene,
    group_weights, min_points, planned_fits, too_few_points,
};
pub use strategy::Strategy;
use trace::Trace;

/// What a fit covers: one incidence group, or every point of the scene (the 'all' fit; in
/// reports its `label` is [`FitScope::ALL_LABEL`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum FitScope {
    /// One incidence group's points.
    Group,
    /// Every point of the scene, all incidence groups together.
    All,
}

impl FitScope {
    /// The label of the 'all' fit in reports and tables.
    pub const ALL_LABEL: &'static str = "all";

    /// The scope of a fit labelled `label` (a group's label, or "all").
    pub fn of_label(label: &str) -> Self {
        if label == Self::ALL_LABEL {
            FitScope::All
        } else {
            FitScope::Group
        }
    }
}

/// A parameter closer to a bound than this fraction of its range is flagged as at the bound.
pub const AT_BOUND_FRACTION: f64 = 1e-6;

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
    /// Candidates the search evaluates (rounded up to a power of two, at most 2^30).
    pub candidates: u64,
    /// K: how many search candidates, spread over basins (`search::topk`), start a refinement.
    pub top_k: usize,
    /// Seed of the search's scrambled Sobol sequence of candidates.
    pub seed: u64,
    /// Settings of the Levenberg-Marquardt refinements; `strategy` limits the iterations of
    /// the probes and sets those of the polish.
    pub lm: LmConfig,
    /// The weighting of 'all' and joint fits (the search ranks unweighted either way).
    pub weights: Weights,
    /// The rules of the stages after the search.
    pub strategy: Strategy,
    /// Run a scene's fits side by side on rayon's pool (a study's throughput: one fit's GPU
    /// search or serial stretch beside another's refinement), on scenes of fewer than
    /// `refine::PARALLEL_POINTS` points; off, they run one at a time and each fit's `time_s`
    /// is its own.
    pub side_by_side: bool,
}

impl FitOptions {
    /// The options of a fit's search (of one channel; see `search_for`).
    pub fn search(&self) -> SearchOptions {
        SearchOptions {
            candidates: self.candidates,
            top_k: self.top_k,
            seed: self.seed,
            all: false,
        }
    }

    /// The options of the search of a fit over `n_channels` channels: a joint fit searches
    /// `Strategy::joint_search_factor` times the candidates.
    pub fn search_for(&self, n_channels: usize) -> SearchOptions {
        let factor = if n_channels > 1 {
            self.strategy.joint_search_factor
        } else {
            1
        };
        // The plan rounds up and caps the count (`SearchPlan::new`).
        SearchOptions {
            candidates: self.candidates.saturating_mul(factor),
            ..self.search()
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
            strategy: Strategy::default(),
            side_by_side: false,
        }
    }
}

/// One correlation between two fitted parameters.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Correlation {
    /// The first parameter's name (`PARAM_NAMES`).
    pub a: String,
    /// The second parameter's name.
    pub b: String,
    /// NaN (null in JSON) where not defined.
    #[serde(deserialize_with = "crate::io::nonfinite::nan_f64")]
    pub r: f64,
}

/// The outcome of one fit (one incidence group, or 'all'). Deserialize reads reports
/// (`report::json::Report`) and a study's resume file (`study::resume`) back: a non-finite
/// number was written as null, and a field that reports of earlier versions lack takes its
/// default (no stderr, 0 counts, converged, infinite deltas, NaN times).
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct FitResult {
    /// The incidence group ("30" for a discrete angle, "10-20" for a bin) or "all".
    pub label: String,
    /// The distinct incident angles of the points.
    pub theta_i_deg: Vec<f64>,
    /// The incidence group's range (None for 'all').
    pub theta_i_range: Option<IncidenceRange>,
    /// The distinct channels of the fit's points, in channel order.
    #[serde(default)]
    pub channels: Vec<Channel>,
    /// How many points the fit covers (all of them, also where the search ranked on a subset).
    #[serde(default)]
    pub n_points: usize,
    /// The answer: the parameters of the lowest delta (the weighted one, when weighted) that
    /// the refinements and the polish reached.
    pub params: Params,
    /// delta as defined: the unweighted mean over the points.
    #[serde(
        default = "crate::io::nonfinite::infinity",
        deserialize_with = "crate::io::nonfinite::f64"
    )]
    pub log_error: f64,
    /// The weighted delta the fit minimized (`--weights groups`), None when unweighted.
    pub weighted_log_error: Option<f64>,
    /// Free parameters at a bound, e.g. "q=lo", "kappa=hi".
    #[serde(default)]
    pub at_bounds: Vec<String>,
    /// Standard error per parameter (null when fixed, at a bound, or not identifiable).
    #[serde(default)]
    pub stderr: std::collections::BTreeMap<String, Option<f64>>,
    /// How `stderr` and `correlations` were formed (`refine::uncertainty`).
    #[serde(default)]
    pub stderr_method: refine::StderrMethod,
    /// The strongest correlations between free parameters, |r| descending.
    #[serde(default)]
    pub correlations: Vec<Correlation>,
    /// Parameters that the data do not determine, in words.
    #[serde(default)]
    pub warnings: Vec<String>,
    /// Condition number of the column-equilibrated J^T W J at the answer (inf when singular, 1
    /// with nothing estimated).
    #[serde(
        default = "crate::io::nonfinite::infinity",
        deserialize_with = "crate::io::nonfinite::f64"
    )]
    pub condition_jtj: f64,
    /// How many of the K refinements ended within 1 % of the best delta.
    #[serde(default)]
    pub basin_count: usize,
    /// How many refinements ran: one per start, the search's top candidates.
    #[serde(default)]
    pub refinements: usize,
    /// How many candidates the search evaluated (the count asked for, rounded up to a power of 2).
    #[serde(default)]
    pub candidates: u64,
    /// The K asked for: how many of the search's candidates were to start a refinement.
    #[serde(default)]
    pub top_k: usize,
    /// Why the refinement (or polish stage) that gave the answer stopped.
    #[serde(default)]
    pub stop_reason: StopReason,
    /// Levenberg-Marquardt iterations of the refinement that gave the answer, its polish included.
    #[serde(default)]
    pub iterations: u64,
    /// The best delta of the search alone, before refinement.
    #[serde(
        default = "crate::io::nonfinite::infinity",
        deserialize_with = "crate::io::nonfinite::f64"
    )]
    pub search_log_error: f64,
    /// Wall-clock seconds of the fit, search to result (the scene's `setup_s` not included).
    #[serde(default = "crate::io::nonfinite::nan")]
    pub time_s: f64,
    /// Where time_s went.
    #[serde(default)]
    pub phase_s: PhaseTimes,
    /// The best delta so far against the time since the fit started, through the search and
    /// each Levenberg-Marquardt iteration (`[t_s, delta]` pairs in JSON).
    #[serde(default, deserialize_with = "trace_points")]
    pub trace: Vec<TracePoint>,
    /// delta of these parameters on each incidence group alone, keyed by the group's angle
    /// (`IncidenceGroup::angle_deg`: its angle, or a bin's centre): the thesis' "30 (All)" rows.
    #[serde(default, deserialize_with = "crate::io::nonfinite::pairs")]
    pub log_error_by_angle: Vec<(f64, f64)>,
}

/// One point of a fit's error-against-time trace: what the user would have had, had the fit
/// stopped then. Written as the pair `[t_s, delta]`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TracePoint {
    /// Seconds since the fit started.
    pub t_s: f64,
    /// The best delta so far.
    pub delta: f64,
}

impl serde::Serialize for TracePoint {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        serde::Serialize::serialize(&(self.t_s, self.delta), s)
    }
}

/// A trace read back (a non-finite number was written as null).
fn trace_points<'de, D: serde::Deserializer<'de>>(d: D) -> Result<Vec<TracePoint>, D::Error> {
    let pairs = crate::io::nonfinite::pairs(d)?;
    Ok(pairs
        .into_iter()
        .map(|(t_s, delta)| TracePoint { t_s, delta })
        .collect())
}

impl FitResult {
    /// Whether this is a group's fit or the 'all' fit.
    pub fn scope(&self) -> FitScope {
        FitScope::of_label(&self.label)
    }

    /// The 'all' fit.
    pub fn is_all(&self) -> bool {
        self.scope() == FitScope::All
    }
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
    /// The search's GPU work failed.
    #[error(transparent)]
    Gpu(#[from] GpuError),
    /// No refinement reached a finite delta: no start gives a finite, positive model at all points.
    #[error(
        "fit {label}: no candidate gives a finite, positive model at all {n_points} points (check the bounds and fixed parameters)"
    )]
    NoFiniteStart {
        /// The fit's label (a group's, or "all").
        label: String,
        /// How many points the fit covers.
        n_points: usize,
    },
    /// Every row of a cross-polarized fit lies in the plane of incidence, where the model's
    /// cross-polarized factor vanishes and the data say nothing of the specular parameters.
    #[error(
        "fit {channel}: every {channel} row lies in the plane of incidence (phi_s = 0 or 180 deg), where the {model} model's cross-polarized factor is 0 (Q_sp = Q_ps = 0; Priest-Germer T_sp = T_ps = 0): the model is rho_d / pi alone and says nothing of rho_s, s, q, n or kappa; fit {channel} on out-of-plane rows (phi_s other than 0 and 180), or fit ss, pp or unpolarized (alone, or with {channel} in a joint fit --channels)"
    )]
    CrossInPlane {
        /// The scene's (first) channel: sp or ps.
        channel: Channel,
        /// The model, one whose cross-polarized factor vanishes in the plane (rr, Priest-Germer).
        model: ModelKind,
    },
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
    let s = &opts.strategy;
    let channels = distinct_channels(&points);
    let per_channel = s.search_points_per_channel(channels.len());
    let (search_points, split) = Split::of(points, weights, per_channel);
    let problem = SearchProblem::new(spec, search_points, space.clone());
    let found = search::run(backend, &problem, &opts.search_for(channels.len()))?;
    let thinned = split.search_thinned();
    let (fp, coarse) = split.problems(spec, space, problem.points);
    let starts = Starts::of(&found, &fp, thinned);
    let problems = Problems::new(fp, coarse, starts.best, s);
    let search_s = t0.elapsed().as_secs_f64();
    let mut trace = Trace::of_search(&found.trace, thinned, search_s, starts.best);
    let lm_start = t0.elapsed().as_secs_f64();
    let mut outcomes = probes::probe(&problems, &starts.top, &opts.lm, s);
    let probes_end = t0.elapsed().as_secs_f64();
    probes::continue_probes(&problems, &mut outcomes, &opts.lm, s);
    let continuations_end = t0.elapsed().as_secs_f64();
    let fp = &problems.fp;
    let mut pool = answer_pool(&outcomes).ok_or_else(|| FitError::NoFiniteStart {
        label: label.to_string(),
        n_points: fp.points.len(),
    })?;
    let mut steps: Steps = outcomes
        .iter()
        .flat_map(|o| o.trace.iter().map(|&(t, d)| (lm_start + t, d)))
        .collect();
    let starts_of_polish = polish::polish_starts(&outcomes, s);
    let polished = polish::polish(fp, starts_of_polish, problems.small, &opts.lm, s, t0);
    let polish_end = t0.elapsed().as_secs_f64();
    for (a, t) in polished {
        steps.extend(t);
        pool.push(a);
    }
    let best = pool
        .iter()
        .min_by(|a, b| a.log_error.total_cmp(&b.log_error))
        .cloned()
        .expect("pool is not empty");
    trace.add_running_min(steps, search_s, starts.best, best.log_error);
    let ends = Ends {
        label,
        theta_i_deg,
        channels,
        outcomes: &outcomes,
        best,
        search_best: starts.best,
        candidates: found.plan.candidates(),
        phases: [lm_start, probes_end, continuations_end, polish_end],
    };
    Ok(ends.assemble(fp, space, opts, trace, t0))
}

/// What a fit keeps of its points beside those the search ranks on: a large scene's coarse
/// subset for the probes, and the thinning of it the search ranks on (`search::subset`);
/// everything after the probes, and every delta reported, uses all the points.
struct Split {
    /// All the points, where the probes run on a subset.
    all_points: Option<Vec<EvalPoint>>,
    /// The probes' points, where the search ranks on a thinning of them.
    probe_points: Option<Vec<EvalPoint>>,
    weights: Option<Arc<[f64]>>,
    /// The weights of the probes' points.
    probe_weights: Option<Arc<[f64]>>,
}

impl Split {
    /// The search's points (at most `per_channel` of each channel of the coarse subset), and
    /// the rest.
    fn of(
        points: Vec<EvalPoint>,
        weights: Option<Vec<f64>>,
        per_channel: usize,
    ) -> (Vec<EvalPoint>, Self) {
        let coarse = search::subset::coarse_subset(&points);
        let probe_weights: Option<Arc<[f64]>> = match (&coarse, &weights) {
            (Some(ix), Some(w)) => Some(ix.iter().map(|&i| w[i]).collect()),
            _ => weights.as_deref().map(Arc::from),
        };
        let weights: Option<Arc<[f64]>> = weights.map(Arc::from);
        let (probe_points, all_points) = match coarse {
            Some(ix) => (ix.iter().map(|&i| points[i]).collect(), Some(points)),
            None => (points, None),
        };
        let (search_points, probe_points) =
            match search::subset::search_subset(&probe_points, per_channel) {
                Some(ix) => (
                    ix.iter().map(|&i| probe_points[i]).collect(),
                    Some(probe_points),
                ),
                None => (probe_points, None),
            };
        let split = Self {
            all_points,
            probe_points,
            weights,
            probe_weights,
        };
        (search_points, split)
    }

    /// True when the search ranked on fewer points than the fit has.
    fn search_thinned(&self) -> bool {
        self.all_points.is_some() || self.probe_points.is_some()
    }

    /// The problem of all points and the coarse one the probes run on (None: the same), from
    /// the search's points (handed back by the search problem).
    fn problems(
        self,
        spec: ModelSpec,
        space: &ParamSpace,
        search_points: Vec<EvalPoint>,
    ) -> (FitProblem, Option<FitProblem>) {
        let probe_points = self.probe_points.unwrap_or(search_points);
        let (mut fp, mut coarse) = match self.all_points {
            Some(all) => (
                FitProblem::new(spec, all, space.clone()),
                Some(FitProblem::new(spec, probe_points, space.clone())),
            ),
            None => (FitProblem::new(spec, probe_points, space.clone()), None),
        };
        fp.weights = self.weights;
        if let Some(c) = coarse.as_mut() {
            c.weights = self.probe_weights;
        }
        (fp, coarse)
    }
}

/// The search's top candidates as refinement starts, with their deltas over all the points
/// (and weighted) where the search ranked otherwise.
struct Starts {
    top: Vec<TopCandidate>,
    /// The best start's delta.
    best: f64,
}

impl Starts {
    fn of(found: &SearchOutput, fp: &FitProblem, thinned: bool) -> Self {
        let mut top = found.top.clone();
        let rescored = thinned || fp.weights.is_some();
        if rescored {
            top.par_iter_mut()
                .for_each(|c| c.log_error = fp.delta(&c.params));
        }
        let best = top
            .iter()
            .map(|c| c.log_error)
            .fold(f64::INFINITY, f64::min);
        Self { top, best }
    }
}

/// Every point a refinement passed through is a possible answer: least squares (what LM
/// minimizes) and delta (the mean absolute log error the thesis reports) need not agree on the
/// best one, so the answer is the lowest delta seen. None when no delta is finite.
fn answer_pool(outcomes: &[LmOutcome]) -> Option<Vec<Answer>> {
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
    (!pool.is_empty()).then_some(pool)
}

/// What a fit ended with, to be assembled into its result.
struct Ends<'a> {
    label: &'a str,
    theta_i_deg: Vec<f64>,
    channels: Vec<Channel>,
    outcomes: &'a [LmOutcome],
    best: Answer,
    search_best: f64,
    candidates: u64,
    /// Seconds since the fit started at the end of the search and of the probes,
    /// continuations and polish.
    phases: [f64; 4],
}

impl Ends<'_> {
    /// Basins: refinements whose best point lies within `basin_tolerance` of the best
    /// refinement's (before the polish, which starts from the best few only).
    fn basin_count(&self, s: &Strategy) -> usize {
        let refined_best = self
            .outcomes
            .iter()
            .map(|o| o.best_iterate.1)
            .fold(f64::INFINITY, f64::min);
        self.outcomes
            .iter()
            .filter(|o| o.best_iterate.1 <= refined_best * s.basin_tolerance)
            .count()
    }

    /// The result: the answer with its uncertainty, bound flags, basins, times and trace.
    fn assemble(
        self,
        fp: &FitProblem,
        space: &ParamSpace,
        opts: &FitOptions,
        trace: Trace,
        t0: Instant,
    ) -> FitResult {
        let best = self.best;
        let basin_count = self.basin_count(&opts.strategy);
        let u = refine::uncertainty(fp, &best.params);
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
        // delta as defined, and the weighted one that was minimized.
        let (delta, weighted_log_error) = match &fp.weights {
            Some(_) => (
                log_error(fp.spec, &best.params, &fp.points),
                Some(best.log_error),
            ),
            None => (best.log_error, None),
        };
        let [lm_start, probes_end, continuations_end, polish_end] = self.phases;
        FitResult {
            label: self.label.to_string(),
            theta_i_deg: self.theta_i_deg,
            theta_i_range: None,
            channels: self.channels,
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
            refinements: self.outcomes.len(),
            candidates: self.candidates,
            top_k: opts.top_k,
            stop_reason: best.stop,
            iterations: best.iterations,
            search_log_error: self.search_best,
            time_s,
            phase_s: PhaseTimes {
                search: lm_start,
                probes: probes_end - lm_start,
                continuations: continuations_end - probes_end,
                polish: polish_end - continuations_end,
                uncertainty: time_s - polish_end,
            },
            trace: trace.finish(time_s, best.log_error),
            log_error_by_angle: Vec::new(),
        }
    }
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
