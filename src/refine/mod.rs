//! Refinement: Levenberg-Marquardt from a start (the best candidates of the search) to a local
//! least-squares optimum of r_k = ln f_k - ln x_k, and the uncertainty of the result.
//!
//! - `jacobian`: analytic d ln f / d (rho_d, rho_s, s, q, n, kappa) for both models.
//! - `problem`: `FitProblem`, the residuals and Jacobian in the solver's internal coordinates
//!   (offset logs, box bounds kept by projection with an active set).
//! - `lm`: the solver, an argmin `Solver`.
//!
//! `refine` runs argmin's `Executor` with `lm::LevenbergMarquardt` and reports the stop reason,
//! counts and a trace of the log error delta (thesis Eq. 29) against time; the figure of merit
//! reported is always delta, the solver minimizes 0.5 sum r^2.

pub mod jacobian;
pub mod lm;
pub mod problem;

use std::sync::{Arc, Mutex};
use std::time::Instant;

use argmin::core::observers::{Observe, ObserverMode};
use argmin::core::{Error, Executor, KV, State, TerminationReason};
use nalgebra::{DMatrix, DVector};

pub use jacobian::{DerivativesAt, LnFDerivatives, ln_f_derivatives, ln_f_gradient};
pub use lm::{ConvergedBy, LevenbergMarquardt, LmState, LmTermination, StallReason};
pub use problem::{Coord, FitProblem, LOG_OFFSET, soft_l1};

use crate::model::{PARAM_NAMES, Params};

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
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum StopReason {
    /// A convergence test passed (cost change, step or gradient below tolerance, or zero cost).
    Converged,
    /// `LmConfig::max_iters` accepted steps without convergence.
    MaxIterations,
    /// No progress: damping exploded, or the model was not finite at the start.
    Stalled,
}

/// The result of `refine`.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct LmOutcome {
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
/// (`problem::delta_of_residuals`), so the trace costs no model evaluations.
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
    let finish =
        |params: Params, iterations, evaluations, stop, trace: Vec<(f64, DVector<f64>, f64)>| {
            let final_delta = problem.delta(&params);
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
                cost: problem.cost(&params),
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
    let result = Executor::new(problem, solver)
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
        None => match result.state.get_termination_reason() {
            Some(TerminationReason::MaxItersReached) => StopReason::MaxIterations,
            Some(TerminationReason::SolverConverged) => StopReason::Converged,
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

/// Relative singular value below which J^T J counts as singular in a direction (the SVD of the
/// column-scaled J resolves singular values to ~1e-16 of the largest, so 1e-10 leaves them
/// accurate to 1e-6 relative; 1e-10 on J is a condition number of 1e20 for J^T J).
pub const PINV_RCOND: f64 = 1e-10;
/// |r| above which two parameters are reported as determined only in combination.
pub const CORRELATION_FLAG: f64 = 0.99;
/// Share of a singular direction above which a parameter is named in it.
const NULL_COMPONENT: f64 = 0.1;

/// Uncertainty of a fit at its optimum, from the Jacobian of the physical parameters.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct Uncertainty {
    /// Standard errors, `PARAM_NAMES` order: `None` for fixed parameters, parameters at a
    /// bound (treated as fixed) and when there are no more points than free parameters;
    /// `Some(inf)` for a parameter along a direction the data do not constrain at all.
    pub stderr: [Option<f64>; 6],
    /// Correlations (i, j, r) of the estimated parameters, i < j, sorted by |r| descending.
    pub correlations: Vec<(usize, usize, f64)>,
    /// Condition number of the column-equilibrated J^T J (unit-free: that of the correlation
    /// matrix of the estimates; inf when singular to `PINV_RCOND`, 1 with nothing estimated).
    pub condition_jtj: f64,
    /// Plain-language warnings: strongly correlated pairs, unconstrained directions,
    /// parameters at a bound.
    pub unidentifiable: Vec<String>,
}

/// cov = s^2 (J^T J)^+ with s^2 = 2 cost / (N - p) over the free parameters that are not at a
/// bound (those are treated as fixed, as the thesis treats them as unreliable). The
/// pseudo-inverse is taken on the column-scaled J, cut at `PINV_RCOND`.
pub fn uncertainty(problem: &FitProblem, params: &Params) -> Uncertainty {
    let p = problem.clamp(params);
    let a = p.to_array();
    let mut messages = Vec::new();
    let mut estimated = Vec::new();
    for i in problem.free() {
        if problem.at_bound(i, a[i]) {
            let which = if (a[i] - problem.space.lo[i]).abs() <= (problem.space.hi[i] - a[i]).abs()
            {
                "lower"
            } else {
                "upper"
            };
            messages.push(format!(
                "{} = {} is at its {which} bound: treated as fixed, its uncertainty is not estimated",
                PARAM_NAMES[i], a[i]
            ));
        } else {
            estimated.push(i);
        }
    }
    let mut stderr = [None; 6];
    let m = estimated.len();
    if m == 0 {
        return Uncertainty {
            stderr,
            correlations: Vec::new(),
            condition_jtj: 1.0,
            unidentifiable: messages,
        };
    }
    let jp = problem.jacobian_physical(&p);
    let n_pts = problem.points.len();
    // At least m rows (zero rows leave J^T J unchanged) so the SVD has all m directions.
    let mut js = DMatrix::zeros(n_pts.max(m), m);
    let mut col_norm = vec![0.0; m];
    for (c, &i) in estimated.iter().enumerate() {
        let col = jp.column(i);
        col_norm[c] = col.norm();
        for (k, v) in col.iter().enumerate() {
            if col_norm[c] > 0.0 {
                js[(k, c)] = v / col_norm[c];
            }
        }
    }
    let (sigma, v) = match js.clone().try_svd(false, true, f64::EPSILON, 10_000) {
        Some(svd) => (
            svd.singular_values,
            svd.v_t
                .map(|vt| vt.transpose())
                .unwrap_or_else(|| DMatrix::identity(m, m)),
        ),
        None => (DVector::zeros(m), DMatrix::identity(m, m)),
    };
    let s_max = sigma.iter().cloned().fold(0.0, f64::max);
    let s_min = sigma.iter().cloned().fold(f64::INFINITY, f64::min);
    let cut = s_max * PINV_RCOND;
    // Singular (as the pseudo-inverse treats it): inf, not the rounding noise of s_min.
    let condition_jtj = if s_min > cut {
        (s_max / s_min).powi(2)
    } else {
        f64::INFINITY
    };
    let mut cov_s = DMatrix::zeros(m, m);
    let mut unconstrained = vec![false; m];
    for k in 0..m {
        let s = sigma[k];
        let vk = v.column(k);
        if s > cut && s > 0.0 {
            cov_s += vk * vk.transpose() / (s * s);
        } else {
            let names: Vec<String> = (0..m)
                .filter(|&c| vk[c].abs() >= NULL_COMPONENT)
                .map(|c| {
                    unconstrained[c] = true;
                    format!("{} ({:+.2})", PARAM_NAMES[estimated[c]], vk[c])
                })
                .collect();
            messages.push(format!(
                "the data do not constrain the combination {}: J^T J is singular in that direction",
                names.join(", ")
            ));
        }
    }
    let dof = n_pts as f64 - m as f64;
    let cost = problem.cost(&p);
    let s2 = if dof > 0.0 && cost.is_finite() {
        2.0 * cost / dof
    } else {
        f64::NAN
    };
    if dof <= 0.0 {
        messages.push(format!(
            "{n_pts} points for {m} estimated parameters: no standard errors"
        ));
    } else if !cost.is_finite() {
        messages.push("the model is not finite at every point: no standard errors".to_string());
    }
    for (c, &i) in estimated.iter().enumerate() {
        if !s2.is_finite() {
            continue;
        }
        stderr[i] = Some(if unconstrained[c] || col_norm[c] == 0.0 {
            f64::INFINITY
        } else {
            (s2 * cov_s[(c, c)]).sqrt() / col_norm[c]
        });
    }
    // Correlations do not depend on s^2 or on the column scaling.
    let mut correlations = Vec::new();
    for a_c in 0..m {
        for b_c in a_c + 1..m {
            let (va, vb) = (cov_s[(a_c, a_c)], cov_s[(b_c, b_c)]);
            if va > 0.0 && vb > 0.0 {
                let r = (cov_s[(a_c, b_c)] / (va * vb).sqrt()).clamp(-1.0, 1.0);
                correlations.push((estimated[a_c], estimated[b_c], r));
            }
        }
    }
    correlations.sort_by(|x, y| y.2.abs().total_cmp(&x.2.abs()));
    for &(i, j, r) in &correlations {
        if r.abs() > CORRELATION_FLAG {
            messages.push(format!(
                "{} and {} are strongly correlated (r = {r:.3}): only their combination is constrained",
                PARAM_NAMES[i], PARAM_NAMES[j]
            ));
        }
    }
    Uncertainty {
        stderr,
        correlations,
        condition_jtj,
        unidentifiable: messages,
    }
}
