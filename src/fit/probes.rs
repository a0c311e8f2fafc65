//! The refinements from the search's starts: a short probe of every start, then the most
//! promising probes continued to convergence.

use rayon::prelude::*;

use super::Strategy;
use crate::refine::{self, FitProblem, LmConfig, LmOutcome, StopReason};
use crate::search::TopCandidate;

/// The problems the refinements run on.
pub(super) struct Problems {
    /// All the points, least squares: the polish, the reported deltas and the uncertainty.
    pub fp: FitProblem,
    /// What the probes and continuations minimize over all the points (`Strategy::refine_eps`).
    pub refine: FitProblem,
    /// The coarse subset the probes run on, when the search ranked on one.
    pub coarse: Option<FitProblem>,
    /// A small scene (`Strategy::is_small`).
    pub small: bool,
    /// A large scene (`Strategy::is_large`) with a coarse subset: the continuations run on it.
    pub large: bool,
}

impl Problems {
    /// Sets what the probes and continuations minimize: on scenes that are not small, the
    /// smoothed absolute deviation of the polish's first stage (eps = `refine_eps` of the best
    /// start's delta), so that they rank basins by (nearly) the reported metric; least squares
    /// on small ones. `fp` stays least squares (the polish sets its own eps, the uncertainty
    /// needs plain residuals).
    pub fn new(
        fp: FitProblem,
        mut coarse: Option<FitProblem>,
        search_best: f64,
        s: &Strategy,
    ) -> Self {
        let small = s.is_small(fp.points.len());
        let large = s.is_large(fp.points.len()) && coarse.is_some();
        let refine_eps =
            (!small && search_best.is_finite()).then(|| (s.refine_eps * search_best).max(1e-12));
        let refine = FitProblem {
            soft_l1: refine_eps,
            ..fp.clone()
        };
        if let Some(c) = coarse.as_mut() {
            c.soft_l1 = refine_eps;
        }
        Self {
            fp,
            refine,
            coarse,
            small,
            large,
        }
    }
}

/// Every start's probe: `Strategy::probe_iters` iterations (on the coarse subset, re-scored
/// on all points, when there is one).
pub(super) fn probe(
    p: &Problems,
    top: &[TopCandidate],
    lm: &LmConfig,
    s: &Strategy,
) -> Vec<LmOutcome> {
    let probe = LmConfig {
        max_iters: s.probe_iters.min(lm.max_iters),
        ..*lm
    };
    top.par_iter()
        .map(|c| match &p.coarse {
            Some(cfp) => on_all_points(&p.fp, refine::refine(cfp, c.params, &probe)),
            None => refine::refine(&p.refine, c.params, &probe),
        })
        .collect()
}

/// Continues the chosen probes to convergence (in parallel), each in place with its probe's
/// iterations, evaluations and trace before its own; on a large scene on the coarse subset,
/// re-scored on all points.
pub(super) fn continue_probes(
    p: &Problems,
    outcomes: &mut [LmOutcome],
    lm: &LmConfig,
    s: &Strategy,
) {
    let order = pick_continuations(&p.fp, outcomes, unconverged_levels(outcomes, s), s);
    let continued: Vec<(usize, LmOutcome)> = order
        .into_par_iter()
        .map(|i| {
            let o = &outcomes[i];
            let rest = LmConfig {
                max_iters: lm.max_iters.saturating_sub(o.iterations).max(1),
                geodesic: s.continue_geodesic && !p.small,
                ..*lm
            };
            let mut c = match (&p.coarse, p.large) {
                (Some(cfp), true) => {
                    let coarse = LmConfig {
                        ftol: lm.ftol.max(s.coarse_continue_ftol),
                        ..rest
                    };
                    on_all_points(&p.fp, refine::refine(cfp, o.params, &coarse))
                }
                _ => refine::refine(&p.refine, o.params, &rest),
            };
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
}

/// The probes that had not converged, best delta first, one per level of delta: probes that
/// stand at the same delta (to `Strategy::probe_same_delta`) are on one plateau or in one
/// basin, and one of them continues for all.
fn unconverged_levels(outcomes: &[LmOutcome], s: &Strategy) -> Vec<usize> {
    let mut order: Vec<usize> = (0..outcomes.len())
        .filter(|&i| outcomes[i].stop == StopReason::MaxIterations)
        .collect();
    order.sort_by(|&a, &b| {
        outcomes[a]
            .best_iterate
            .1
            .total_cmp(&outcomes[b].best_iterate.1)
    });
    let mut levels: Vec<f64> = Vec::new();
    order.retain(|&i| {
        let d = outcomes[i].best_iterate.1;
        let same = levels
            .iter()
            .any(|l| (d - l).abs() <= s.probe_same_delta * l);
        if !same {
            levels.push(d);
        }
        !same
    });
    order
}

/// The probes that continue, from `order` (the unconverged probes, best delta first, one per
/// level): the first `continue_starts - diverse_starts` by delta, then `diverse_starts` chosen
/// for distance in parameter space among those within `diverse_delta_factor` of the best
/// probe: a valley that drifts towards a bound can hold every one of the best levels while
/// the optimum's basin stands higher after the probe (docs/TUNING.md).
fn pick_continuations(
    fp: &FitProblem,
    outcomes: &[LmOutcome],
    order: Vec<usize>,
    s: &Strategy,
) -> Vec<usize> {
    let by_delta = s.continue_starts.saturating_sub(s.diverse_starts);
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
        .filter(|&i| outcomes[i].best_iterate.1 <= s.diverse_delta_factor * best)
        .map(|i| (i, at(i)))
        .collect();
    while chosen.len() < s.continue_starts && !pool.is_empty() {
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
        if chosen.len() >= s.continue_starts {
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
    (o.log_error, o.cost) = fp.delta_and_cost(&o.params);
    // A run whose end is its best iterate needs no second pass over all the points.
    let d_best = if o.best_iterate.0 == o.params {
        o.log_error
    } else {
        fp.delta(&o.best_iterate.0)
    };
    o.best_iterate = if d_best < o.log_error {
        (o.best_iterate.0, d_best)
    } else {
        (o.params, o.log_error)
    };
    o.trace = vec![(end, o.best_iterate.1)];
    o
}
