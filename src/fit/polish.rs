//! The polish: from the best refinement ends, minimize delta itself (a smoothed absolute
//! deviation, its eps shrinking over stages where the start is not near its optimum yet), on
//! small scenes also from the specular-only face.

use std::time::Instant;

use rayon::prelude::*;

use super::Strategy;
use crate::model::Params;
use crate::model::params::{RHO_D, RHO_S};
use crate::refine::{self, FitProblem, LmConfig, LmOutcome, StopReason};

/// (seconds since the fit started, delta) at each step of a stage.
pub(super) type Steps = Vec<(f64, f64)>;

/// A possible answer of a fit: parameters, their delta, and the run that produced them.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(super) struct Answer {
    pub params: Params,
    pub log_error: f64,
    pub stop: StopReason,
    pub iterations: u64,
}

impl Answer {
    pub fn of(o: &LmOutcome, params: Params, log_error: f64) -> Self {
        Self {
            params,
            log_error,
            stop: o.stop,
            iterations: o.iterations,
        }
    }

    /// The better end of a refinement (its best iterate: never worse than its end point).
    fn best_of(o: &LmOutcome) -> Self {
        Self::of(o, o.best_iterate.0, o.best_iterate.1)
    }
}

/// Where the polish starts: the better end of the best few refinements, not two ends of
/// one optimum (`Strategy::polish_same_delta`).
pub(super) fn polish_starts(outcomes: &[LmOutcome], s: &Strategy) -> Vec<Answer> {
    let mut ends: Vec<Answer> = outcomes
        .iter()
        .map(Answer::best_of)
        .filter(|a| a.log_error.is_finite())
        .collect();
    ends.sort_by(|a, b| a.log_error.total_cmp(&b.log_error));
    let mut starts: Vec<Answer> = Vec::new();
    for a in ends {
        if starts.len() == s.polish_starts {
            break;
        }
        if !starts
            .iter()
            .any(|b| (a.log_error - b.log_error).abs() <= s.polish_same_delta * b.log_error)
        {
            starts.push(a);
        }
    }
    starts
}

/// Polishes from each start in parallel; on small scenes the specular-only face polishes of
/// the first few come first, so that rayon starts them at once (each runs two polishes).
pub(super) fn polish(
    fp: &FitProblem,
    starts: Vec<Answer>,
    small: bool,
    lm: &LmConfig,
    s: &Strategy,
    t0: Instant,
) -> Vec<(Answer, Steps)> {
    let face: Vec<Answer> = if small {
        starts
            .iter()
            .take(s.small_scene_face_starts)
            .filter_map(|a| specular_face_start(fp, a))
            .collect()
    } else {
        Vec::new()
    };
    let jobs: Vec<(Answer, bool)> = face
        .into_iter()
        .map(|a| (a, true))
        .chain(starts.into_iter().map(|a| (a, false)))
        .collect();
    let stages = Stages::of(fp, s);
    // A small scene's ends are least-squares optima (`Strategy::small_scene_points`), so their
    // polish needs every stage too.
    let ends_plan = if small {
        Stages::every(s)
    } else {
        stages.for_end(s)
    };
    if stages.thinned.is_some() {
        // A large scene is never small: no face polishes.
        let starts = jobs.into_iter().map(|(a, _)| a).collect();
        return thinned_polish(&stages, starts, &ends_plan, lm, s, t0);
    }
    jobs.into_par_iter()
        .map(|(a, on_face)| {
            if on_face {
                face_polish(&stages, a, lm, s, t0)
            } else {
                l1_polish(&stages, a, &ends_plan, lm, s, t0)
            }
        })
        .collect()
}

/// The points the polish's stages run on: all of them, or on a large scene an even thinning
/// first (`Strategy::polish_subset_points`).
struct Stages<'a> {
    all: &'a FitProblem,
    thinned: Option<FitProblem>,
}

/// One stage of a polish: eps as a fraction of the delta the polish started from, and whether
/// it runs on the thinning.
#[derive(Clone, Copy, Debug)]
struct Stage {
    eps: f64,
    on_thinning: bool,
}

impl<'a> Stages<'a> {
    fn of(fp: &'a FitProblem, s: &Strategy) -> Self {
        Self {
            all: fp,
            thinned: thinned(fp, s.polish_subset_points),
        }
    }

    /// The stages of a polish from a refinement's end: the last eps of `Strategy::polish_eps`,
    /// on a large scene first on the thinning, then on all the points.
    fn for_end(&self, s: &Strategy) -> Vec<Stage> {
        let eps = s.polish_eps[s.polish_eps.len() - 1];
        let thinning = self.thinned.as_ref().map(|_| Stage {
            eps,
            on_thinning: true,
        });
        let all = Stage {
            eps,
            on_thinning: false,
        };
        thinning.into_iter().chain([all]).collect()
    }

    /// Every stage of `Strategy::polish_eps` on all the points (the polishes of small scenes,
    /// whose starts are not optima of a smoothed deviation).
    fn every(s: &Strategy) -> Vec<Stage> {
        s.polish_eps
            .iter()
            .map(|&eps| Stage {
                eps,
                on_thinning: false,
            })
            .collect()
    }

    /// The same stages with rho_d held at `rho_d` (the specular-only face).
    fn on_face(&self, rho_d: f64) -> (FitProblem, Option<FitProblem>) {
        let hold = |p: &FitProblem| {
            let mut p = p.clone();
            p.space.fixed[RHO_D] = Some(rho_d);
            p
        };
        (hold(self.all), self.thinned.as_ref().map(hold))
    }
}

/// Every k-th point (and weight) of `fp`, k the least that keeps at most `max` points; None
/// when `fp` has no more than `max`.
fn thinned(fp: &FitProblem, max: usize) -> Option<FitProblem> {
    let n = fp.points.len();
    if n <= max {
        return None;
    }
    let stride = n.div_ceil(max.max(1));
    Some(FitProblem {
        spec: fp.spec,
        points: fp.points.iter().step_by(stride).copied().collect(),
        space: fp.space.clone(),
        soft_l1: fp.soft_l1,
        weights: fp
            .weights
            .as_ref()
            .map(|w| w.iter().step_by(stride).copied().collect()),
    })
}

/// Minimizes delta = mean |r_k| itself: Levenberg-Marquardt on the smoothed absolute
/// deviation sum (sqrt(r_k^2 + eps^2) - eps) (`refine::soft_l1`) over the `plan`'s stages, eps
/// a fraction of the start's mean |r_k|, shrinking where there are several, so that each
/// stage starts near its own optimum. Keeps the lowest delta seen.
fn l1_polish(
    stages: &Stages<'_>,
    start: Answer,
    plan: &[Stage],
    lm: &LmConfig,
    s: &Strategy,
    t0: Instant,
) -> (Answer, Steps) {
    l1_stages(stages, start, start.log_error, plan, lm, s, t0)
}

/// The polish stages `plan` from `start`, eps scaled by `mean_abs` (the delta the polish
/// started from); a stage on a thinning is scored by its best iterate on all the points.
fn l1_stages(
    stages: &Stages<'_>,
    start: Answer,
    mean_abs: f64,
    plan: &[Stage],
    lm: &LmConfig,
    s: &Strategy,
    t0: Instant,
) -> (Answer, Steps) {
    let mut best = start;
    let mut trace = Vec::new();
    let config = LmConfig {
        max_iters: s.polish_iters,
        ..*lm
    };
    if !mean_abs.is_finite() {
        return (best, trace);
    }
    for stage in plan {
        let thinning = stages.thinned.as_ref().filter(|_| stage.on_thinning);
        let smoothed = FitProblem {
            soft_l1: Some((stage.eps * mean_abs).max(1e-12)),
            ..thinning.unwrap_or(stages.all).clone()
        };
        let offset = t0.elapsed().as_secs_f64();
        let o = refine::refine(&smoothed, best.params, &config);
        let (p, d) = match thinning {
            None => {
                trace.extend(o.trace.iter().map(|&(t, d)| (offset + t, d)));
                o.best_iterate
            }
            Some(_) => {
                let p = o.best_iterate.0;
                let d = stages.all.delta(&p);
                trace.push((t0.elapsed().as_secs_f64(), d));
                (p, d)
            }
        };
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

/// A polish stopped before its last stage: where it stands, the delta it started from (which
/// scales every stage's eps), and its steps so far.
struct Midway {
    answer: Answer,
    mean_abs: f64,
    steps: Steps,
}

/// A large scene's polish (`plan`: its stage on the thinning, then on all the points): every
/// start's stage on the thinning in parallel, then the stage on all the points once per optimum
/// they reached (ends within `polish_same_delta` are one), so that a single run on all the
/// points has every thread (`refine::PARALLEL_POINTS`).
fn thinned_polish(
    stages: &Stages<'_>,
    starts: Vec<Answer>,
    plan: &[Stage],
    lm: &LmConfig,
    s: &Strategy,
    t0: Instant,
) -> Vec<(Answer, Steps)> {
    let (midway, last) = plan.split_at(plan.len() - 1);
    let midways: Vec<Midway> = starts
        .into_par_iter()
        .map(|a| {
            let (answer, steps) = l1_stages(stages, a, a.log_error, midway, lm, s, t0);
            Midway {
                answer,
                mean_abs: a.log_error,
                steps,
            }
        })
        .collect();
    let mut distinct: Vec<Midway> = Vec::new();
    for m in midways {
        let (d, tol) = (m.answer.log_error, s.polish_same_delta);
        let same = |o: &Midway| (d - o.answer.log_error).abs() <= tol * o.answer.log_error;
        if !distinct.iter().any(same) {
            distinct.push(m);
        }
    }
    distinct
        .into_par_iter()
        .map(|mut m| {
            let (end, rest) = l1_stages(stages, m.answer, m.mean_abs, last, lm, s, t0);
            m.steps.extend(rest);
            (end, m.steps)
        })
        .collect()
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
/// box from where that ended: an optimum with a vanishing diffuse term is reached from there,
/// not from diffuse-dominated ends (docs/TUNING.md).
fn face_polish(
    stages: &Stages<'_>,
    start: Answer,
    lm: &LmConfig,
    s: &Strategy,
    t0: Instant,
) -> (Answer, Steps) {
    let (face_all, face_thinned) = stages.on_face(start.params.rho_d);
    let face = Stages {
        all: &face_all,
        thinned: face_thinned,
    };
    let plan = Stages::every(s);
    let (on_face, mut trace) = l1_polish(&face, start, &plan, lm, s, t0);
    let (best, rest) = l1_polish(stages, on_face, &plan, lm, s, t0);
    trace.extend(rest);
    (best, trace)
}
