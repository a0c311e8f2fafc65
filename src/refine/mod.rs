//! Refinement: Levenberg-Marquardt from a start (the best candidates of the search) to a local
//! least-squares optimum of r_k = ln f_k - ln x_k, and the uncertainty of the result.
//!
//! - `jacobian`: analytic d ln f / d (rho_d, rho_s, s, q, n, kappa) for both models.
//! - `problem`: `FitProblem`, the residuals and Jacobian in the solver's internal coordinates
//!   (offset logs, box bounds kept by projection with an active set).
//! - `lm`: the solver, an argmin `Solver`.
//! - `uncertainty`: standard errors and correlations of the reported (least-absolute-deviation)
//!   estimate: the LAD sandwich with the Siddiqui sparsity.
//!
//! `refine` runs argmin's `Executor` with `lm::LevenbergMarquardt` and reports the stop reason,
//! counts and a trace of the log error delta (thesis Eq. 29) against time; the figure of merit
//! reported is always delta, the solver minimizes 0.5 sum r^2.

pub(crate) mod jacobian;
pub(crate) mod lm;
pub(crate) mod problem;
pub(crate) mod uncertainty;

use std::sync::{Arc, Mutex};
use std::time::Instant;

use argmin::core::observers::{Observe, ObserverMode};
use argmin::core::{Error, Executor, KV, State, TerminationReason};
use nalgebra::DVector;

pub use jacobian::{DerivativesAt, LnFDerivatives, ln_f_derivatives, ln_f_gradient};
pub use lm::{ConvergedBy, LevenbergMarquardt, LmState, LmTermination, StallReason};
pub use problem::{Coord, FitProblem, LOG_OFFSET, PARALLEL_POINTS, soft_l1};
pub use uncertainty::{
    CORRELATION_FLAG, PINV_RCOND, StderrMethod, Uncertainty, hall_sheather, sparsity, uncertainty,
};

use crate::model::Params;

/// Settings of one refinement.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct LmConfig {
    /// Iteration limit (an iteration is one accepted step).
    pub max_iters: u64,
    /// Converged when an accepted step lowers the cost by <= ftol relative, as predicted.
    pub ftol: f64,
    /// Converged when a step is <= xtol (|u| + xtol) in the internal coordinates.
    pub xtol: f64,
    /// Converged when max_j |g_j| / (|J_j| |r|) <= gtol over the coordinates free to move.
    pub gtol: f64,
    /// Add the geodesic acceleration to each step (`lm`).
    #[serde(default)]
    pub geodesic: bool,
}

impl Default for LmConfig {
    /// 200 iterations; 1e-8 for each tolerance: well below what a fit resolves (delta is
    /// reported to 1e-4 and judged to 1e-3). 1e-10 cost 5-10 % more time per fit for changes
    /// of delta below 1e-4 relative on 58 of 60 bundled and synthetic fits (3e-4 at most).
    fn default() -> Self {
        Self {
            max_iters: 200,
            ftol: 1e-8,
            xtol: 1e-8,
            gtol: 1e-8,
            geodesic: false,
        }
    }
}

/// Why a refinement stopped.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum StopReason {
    /// A convergence test passed (cost change, step or gradient below tolerance, or zero cost).
    /// The default: what a report without the field means.
    #[default]
    Converged,
    /// `LmConfig::max_iters` accepted steps without convergence.
    MaxIterations,
    /// No progress: damping exploded, or the model was not finite at the start.
    Stalled,
}

/// The result of `refine`.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct LmOutcome {
    /// The refined parameters: argmin's best (lowest-cost) point, or the clamped start when the
    /// solver never ran.
    pub params: Params,
    /// delta = mean |ln x - ln f| (`rrfit::model::log_error`) at `params`; the weighted delta
    /// for a weighted problem (`FitProblem::delta`).
    pub log_error: f64,
    /// 0.5 sum r^2 at `params`.
    pub cost: f64,
    /// Solver iterations (accepted steps, plus a final one that ended without a step).
    pub iterations: u64,
    /// Residual evaluations (passes of the model over the points; Jacobians not counted).
    pub evaluations: u64,
    /// Why the refinement stopped.
    pub stop: StopReason,
    /// (seconds since `refine` started, delta) at the start and after every accepted step.
    pub trace: Vec<(f64, f64)>,
    /// The point of the path with the lowest delta, and that delta: least squares and the
    /// reported log error (a mean absolute deviation) need not agree on the best point.
    pub best_iterate: (Params, f64),
}

/// (seconds since the start, internal coordinates, delta there), shared with the executor's
/// observer.
type TracePoints = Arc<Mutex<Vec<(f64, DVector<f64>, f64)>>>;

/// Records the internal point and its delta after init and after every accepted step, with
/// its time. delta comes from the residuals the solver already holds
/// (`problem::weighted_delta_of_residuals`), so the trace costs no model evaluations.
struct TraceObserver {
    start: Instant,
    soft_l1: Option<f64>,
    weights: Option<Arc<[f64]>>,
    points: TracePoints,
}

impl TraceObserver {
    fn record(&self, state: &LmState) {
        if let (Some(u), Ok(mut points)) = (state.get_param(), self.points.lock()) {
            let d = state.get_residuals().map_or(f64::INFINITY, |r| {
                problem::weighted_delta_of_residuals(self.soft_l1, self.weights.as_deref(), r)
            });
            points.push((self.start.elapsed().as_secs_f64(), u.clone(), d));
        }
    }
}

impl Observe<LmState> for TraceObserver {
    fn observe_init(&mut self, _name: &str, state: &LmState, _kv: &KV) -> Result<(), Error> {
        self.record(state);
        Ok(())
    }

    fn observe_iter(&mut self, state: &LmState, kv: &KV) -> Result<(), Error> {
        if lm::was_accepted(kv) {
            self.record(state);
        }
        Ok(())
    }
}

/// A tolerance from the config as the solver accepts it: NaN or negative means "off" (0).
fn tolerance(t: f64) -> f64 {
    if t.is_finite() && t > 0.0 { t } else { 0.0 }
}

/// Refines `start` (clamped into the problem's space, fixed values applied, see
/// `FitProblem::clamp`) by Levenberg-Marquardt. Never panics and never returns NaN parameters:
/// a start where the model is not finite, or a problem without points, ends at once with
/// `StopReason::Stalled`. Tolerances that are NaN or negative in `config` count as 0 (off).
pub fn refine(problem: &FitProblem, start: Params, config: &LmConfig) -> LmOutcome {
    let t0 = Instant::now();
    let start = problem.clamp(&start);
    let u0 = problem.to_internal(&start);
    let finish = |params: Params,
                  iterations,
                  evaluations,
                  stop,
                  mut trace: Vec<(f64, DVector<f64>, f64)>| {
        let (final_delta, cost) = problem.delta_and_cost(&params);
        // The trace's deltas come from the solver's residuals; its entry at the returned
        // point (the last) carries the exact delta.
        if let Some(last) = trace
            .last_mut()
            .filter(|l| problem.to_params(&l.1) == params)
        {
            last.2 = final_delta;
        }
        // The best point of the path by the trace's deltas; its delta is then formed exactly
        // (`log_error`), so that the reported figure never carries the trace's rounding.
        let mut best_iterate = (params, final_delta);
        if let Some((_, u, _)) = trace
            .iter()
            .filter(|(_, _, d)| *d < final_delta)
            .min_by(|a, b| a.2.total_cmp(&b.2))
        {
            let p = problem.to_params(u);
            let d = problem.delta(&p);
            if d < final_delta {
                best_iterate = (p, d);
            }
        }
        LmOutcome {
            params,
            best_iterate,
            log_error: final_delta,
            cost,
            iterations,
            evaluations,
            stop,
            trace: trace.into_iter().map(|(t, _, d)| (t, d)).collect(),
        }
    };

    // The one-entry trace of a refinement that never started.
    let at_start = || vec![(0.0, u0.clone(), problem.delta(&start))];
    if problem.points.is_empty() {
        // Nothing to fit (delta of no points is +inf): report no progress, not convergence.
        return finish(start, 0, 0, StopReason::Stalled, at_start());
    }
    let (lo, hi) = problem.internal_bounds();
    let solver = LevenbergMarquardt::new()
        .with_ftol(tolerance(config.ftol))
        .and_then(|s| s.with_xtol(tolerance(config.xtol)))
        .and_then(|s| s.with_gtol(tolerance(config.gtol)))
        .and_then(|s| s.with_bounds(lo, hi))
        .map(|s| s.with_geodesic_acceleration(config.geodesic));
    let Ok(solver) = solver else {
        // Unreachable with the tolerances sanitized and bounds from a ParamSpace; report it as
        // no progress rather than panic.
        return finish(start, 0, 0, StopReason::Stalled, at_start());
    };
    let trace: TracePoints = Arc::new(Mutex::new(Vec::new()));
    let observer = TraceObserver {
        start: t0,
        soft_l1: problem.soft_l1,
        weights: problem.weights.clone(),
        points: Arc::clone(&trace),
    };
    let result = Executor::new(problem::Remembering::new(problem), solver)
        .configure(|state| state.param(u0.clone()).max_iters(config.max_iters))
        .add_observer(observer, ObserverMode::Always)
        .ctrlc(false)
        .run();
    let trace = trace.lock().map(|t| t.clone()).unwrap_or_default();
    let Ok(result) = result else {
        return finish(start, 0, 0, StopReason::Stalled, at_start());
    };
    let u = result.state.get_best_param().cloned().unwrap_or(u0);
    let stop = match result.solver.termination() {
        Some(LmTermination::Converged(_)) => StopReason::Converged,
        Some(LmTermination::Stalled(_)) => StopReason::Stalled,
        // The solver records every stop of its own, so without one the executor stopped it.
        None => match result.state.get_termination_reason() {
            Some(TerminationReason::MaxItersReached) => StopReason::MaxIterations,
            _ => StopReason::Stalled,
        },
    };
    let evaluations = result
        .problem
        .counts
        .get("operator_count")
        .copied()
        .unwrap_or(0);
    finish(
        problem.to_params(&u),
        result.state.get_iter(),
        evaluations,
        stop,
        trace,
    )
}
