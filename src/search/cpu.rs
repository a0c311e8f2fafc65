//! The CPU twin of `shaders/search.wgsl`, in f64 with rayon: the same tables, the same
//! candidates, the same scale solve (its sums over the points taken four at a time, `lanes`),
//! the same per-workgroup reduction.

use rayon::prelude::*;
use wide::f64x4;

use crate::model::brdf::{linear_scales, ln_index_term, scale_step};
use crate::model::distribution::{ln_d_consts, ln_d_point};
use crate::model::params::{KAPPA, N, Q, RHO_D, RHO_S, S};
use crate::model::q::eps_minus_one;

use super::lanes;
use super::plan::SearchPlan;
use super::sequence::{GROUP_INDEX, GROUP_SHAPE};
use super::{Scored, SearchProblem, WORKGROUP};

/// T_index[j, p]: the index-dependent term for index sample j at point p. WGSL: `index_table`.
pub fn index_table(problem: &SearchProblem, plan: &SearchPlan) -> Vec<f64> {
    let n_index = plan.group_size(GROUP_INDEX) as usize;
    let np = problem.points.len();
    let mut table = vec![0.0; n_index * np];
    table
        .par_chunks_mut(np.max(1))
        .enumerate()
        .for_each(|(j, row)| {
            let u = plan.group_units(GROUP_INDEX, j as u32);
            let em1 = eps_minus_one(plan.maps[N].value(u[0]), plan.maps[KAPPA].value(u[1]));
            for (t, pt) in row.iter_mut().zip(&problem.points) {
                let channel = problem.channel.unwrap_or(pt.channel);
                *t = ln_index_term(problem.spec, channel, em1, &pt.terms);
            }
        });
    table
}

/// T_shape[m, p]: ln D for shape sample m at point p (row-major here; the GPU stores it
/// point-major). WGSL: `shape_table`.
pub fn shape_table(problem: &SearchProblem, plan: &SearchPlan) -> Vec<f64> {
    let n_shape = plan.group_size(GROUP_SHAPE) as usize;
    let np = problem.points.len();
    let mut table = vec![0.0; n_shape * np];
    table
        .par_chunks_mut(np.max(1))
        .enumerate()
        .for_each(|(m, row)| {
            let u = plan.group_units(GROUP_SHAPE, m as u32);
            let (s, q) = (plan.maps[S].value(u[0]), plan.maps[Q].value(u[1]));
            let c = ln_d_consts(s, q);
            for (t, pt) in row.iter_mut().zip(&problem.points) {
                *t = ln_d_point(c, q, pt.terms.tan2_th, pt.terms.ln_1p_tan2);
            }
        });
    table
}

/// Passes of damped Gauss-Newton after the first pass of the scale solve.
pub const SCALE_PASSES: u32 = 5;
/// Floor of the reweighting 1 / max(|r_k|, floor) in the scale solve, as a fraction of the
/// mean |r_k| of the last accepted pass (of the rms relative error of the start, in the first
/// pass).
pub const SCALE_IRLS_FLOOR: f64 = 0.1;

/// The best scale of one candidate (one (index, shape) row).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ScaleFit {
    /// delta at the solved scale (+inf when the model is not finite and positive somewhere).
    pub delta: f64,
    /// The solved diffuse scale rho_d, within its search range (its value when fixed).
    pub rho_d: f64,
    /// The solved specular scale rho_s, within its search range (its value when fixed).
    pub rho_s: f64,
}

/// One pass of the scale solve over a row at (u, v) = (ln rho_s, ln rho_d): the sum of
/// |r_k| and the normal equations of `scale_step`, reweighted by 1 / max(|r_k|, eta) when
/// eta > 0. `a`: ln D + ln_index_term, `b`: ln(c_d / pi) (or -inf: no diffuse term), `y`:
/// ln x. WGSL: `scale_pass`.
pub fn scale_pass(
    a: &[f64],
    b: &[f64],
    y: &[f64],
    u: f64,
    v: f64,
    eta: f64,
) -> (f64, [f64; 3], [f64; 2]) {
    let (u, v, floor) = (f64x4::splat(u), f64x4::splat(v), f64x4::splat(eta));
    let one = f64x4::ONE;
    let [l1, h0, h1, h2, g0, g1] = lanes::sum_points(a.len(), |p| {
        let (ln_f, ws) = lanes::ln_f_weight(lanes::load(a, p) + u, lanes::load(b, p) + v);
        let r = ln_f - lanes::load(y, p);
        let w = if eta > 0.0 {
            one / r.abs().max(floor)
        } else {
            one
        };
        let wd = one - ws;
        let (wws, wwd) = (w * ws, w * wd);
        [r.abs(), wws * ws, wws * wd, wwd * wd, wws * r, wwd * r]
    });
    (l1, [h0, h1, h2], [g0, g1])
}

/// The start of the scale solve over a row: the sums of `linear_scales` with each free
/// term's basis taken at its envelope (P_k = e^(A_k + u_env - y_k) <= 1, likewise R_k), a
/// fixed term at its value. WGSL: `start_sums`.
pub fn start_sums(
    a: &[f64],
    b: &[f64],
    y: &[f64],
    (us, vs): (f64, f64),
    free: [bool; 2],
) -> [f64; 6] {
    let (us, vs) = (f64x4::splat(us), f64x4::splat(vs));
    let zero = f64x4::ZERO;
    // A held term's basis goes into the target, a free one's into the fit.
    let held = |free: bool, basis: f64x4| if free { zero } else { basis };
    let fitted = |free: bool, basis: f64x4| if free { basis } else { zero };
    lanes::sum_points(a.len(), |p| {
        let y = lanes::load(y, p);
        let ps = lanes::exp(lanes::load(a, p) + us - y);
        let pd = lanes::exp(lanes::load(b, p) + vs - y);
        let t = f64x4::ONE - held(free[0], ps) - held(free[1], pd);
        let (ps, pd) = (fitted(free[0], ps), fitted(free[1], pd));
        [ps * ps, ps * pd, pd * pd, ps * t, pd * t, t * t]
    })
}

/// The scale (rho_s, rho_d) of one row that minimizes delta, within the bounds: f is linear in
/// the scales, so each row's best is a small 2-D problem (variable projection). Start: the
/// scales of least relative squared error (`linear_scales`, a 2 x 2 linear problem over the
/// terms' bases at their lower envelopes of the data, ln rho_s = min_k (ln x_k - A_k),
/// likewise rho_d; the envelopes themselves when that has no finite answer), then damped
/// Gauss-Newton passes in (ln rho_s, ln rho_d), reweighted towards least absolute deviation
/// from the first (its floor from the start's rms relative error), each one accepted when it
/// lowers delta and halved otherwise. Returns the lowest delta seen. WGSL: `solve_scale`.
///
/// Why the linear start: from the envelopes, a weak lobe on a diffuse floor (the lobe's
/// envelope puts its peak at the data, 50 times the optimum) needs more than 10 passes; after
/// 7 the scale of PNT 36495 VIS pp at 30 degrees' own optimum shape scored 0.0173 against
/// its optimum 0.0162, below the diffuse-only candidates' 0.0167, and no start of the fit's
/// refinement came from that basin. Over 300 random candidates of that scene, 24 % ended
/// more than 1 % above their scale optimum with the envelope start and 7 passes, none with
/// this start and 6 (median 1.3e-4).
pub fn solve_scale(plan: &SearchPlan, a: &[f64], b: &[f64], y: &[f64]) -> ScaleFit {
    let (ulo, uhi) = plan.maps[RHO_S].ln_range();
    let (vlo, vhi) = plan.maps[RHO_D].ln_range();
    let free = [uhi > ulo, vhi > vlo];
    let mut u_env = f64::INFINITY;
    let mut v_env = f64::INFINITY;
    for p in 0..a.len() {
        u_env = u_env.min(y[p] - a[p]);
        v_env = v_env.min(y[p] - b[p]);
    }
    let n = a.len() as f64;
    // A term that is zero at every point (Q_sp in the plane of incidence) has no finite
    // envelope: its basis is 0 at any reference.
    let reference = (
        if free[0] && u_env <= f64::MAX {
            u_env
        } else {
            ulo
        },
        if free[1] && v_env <= f64::MAX {
            v_env
        } else {
            vlo
        },
    );
    let passes = if free[0] || free[1] { SCALE_PASSES } else { 0 };
    let start = if passes > 0 {
        linear_scales(start_sums(a, b, y, reference, free), free)
    } else {
        None
    };
    let (mut u, mut v, mut eta) = match start {
        Some((al, be, ssr)) => (
            if al > 0.0 {
                (reference.0 + al.ln()).clamp(ulo, uhi)
            } else {
                ulo
            },
            if be > 0.0 {
                (reference.1 + be.ln()).clamp(vlo, vhi)
            } else {
                vlo
            },
            SCALE_IRLS_FLOOR * (ssr.max(0.0) / n).sqrt(),
        ),
        None => (u_env.clamp(ulo, uhi), v_env.clamp(vlo, vhi), 0.0),
    };
    let mut best = (f64::INFINITY, u, v);
    let mut step = [0.0; 2];
    for _ in 0..=passes {
        let (l1, h, g) = scale_pass(a, b, y, u, v, eta);
        if l1 < best.0 {
            best = (l1, u, v);
            step = scale_step(h, g, free);
            eta = SCALE_IRLS_FLOOR * l1 / n;
        } else {
            step = [0.5 * step[0], 0.5 * step[1]];
        }
        u = (best.1 + step[0]).clamp(ulo, uhi);
        v = (best.2 + step[1]).clamp(vlo, vhi);
    }
    ScaleFit {
        delta: if best.0.is_finite() {
            best.0 / n
        } else {
            f64::INFINITY
        },
        rho_d: best.2.exp(),
        rho_s: best.1.exp(),
    }
}

/// What the scale solve needs per point besides the tables: B = ln(c_d / pi) (-inf without a
/// diffuse term) and y = ln x. The same for every candidate.
fn point_terms(problem: &SearchProblem) -> (Vec<f64>, Vec<f64>) {
    let has_diffuse = problem.has_diffuse();
    problem
        .points
        .iter()
        .map(|pt| {
            let b = if has_diffuse {
                problem.ln_diffuse_base(pt)
            } else {
                f64::NEG_INFINITY
            };
            (b, pt.ln_x)
        })
        .unzip()
}

/// Every candidate's result (when `all` is asked for) and the best of each workgroup of 64.
/// WGSL: `search`.
pub fn run(
    problem: &SearchProblem,
    plan: &SearchPlan,
    all: bool,
) -> (Vec<Scored>, Option<Vec<Scored>>) {
    let t_index = index_table(problem, plan);
    let t_shape = shape_table(problem, plan);
    let (b, y) = point_terms(problem);
    let n = problem.points.len();
    let count = plan.candidates();
    let groups = count.div_ceil(WORKGROUP);
    let per_group: Vec<(Scored, Option<Vec<Scored>>)> = (0..groups)
        .into_par_iter()
        .map(|g| {
            let first = g * WORKGROUP;
            let last = (first + WORKGROUP).min(count);
            let mut best = Scored {
                delta: f64::INFINITY,
                index: first,
                rho_d: 0.0,
                rho_s: 0.0,
            };
            let mut scored = all.then(|| Vec::with_capacity(WORKGROUP as usize));
            let mut a = vec![0.0; n];
            for c in first..last {
                // A = ln D + ln_index_term of the candidate's (index, shape) row.
                let [_, m, j] = plan.split(c);
                let row_i = &t_index[j as usize * n..(j as usize + 1) * n];
                let row_s = &t_shape[m as usize * n..(m as usize + 1) * n];
                for (a, (s, i)) in a.iter_mut().zip(row_s.iter().zip(row_i)) {
                    *a = s + i;
                }
                let f = solve_scale(plan, &a, &b, &y);
                let s = Scored {
                    delta: f.delta,
                    index: c,
                    rho_d: f.rho_d,
                    rho_s: f.rho_s,
                };
                // Ties go to the lower index, as on the GPU.
                if s.delta < best.delta {
                    best = s;
                }
                if let Some(v) = scored.as_mut() {
                    v.push(s);
                }
            }
            (best, scored)
        })
        .collect();
    let mut bests = Vec::with_capacity(per_group.len());
    let mut scored = all.then(|| Vec::with_capacity(count as usize));
    for (b, d) in per_group {
        bests.push(b);
        if let (Some(all), Some(d)) = (scored.as_mut(), d) {
            all.extend(d);
        }
    }
    (bests, scored)
}
