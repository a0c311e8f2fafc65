//! The CPU twin of `shaders/search.wgsl`, in f64 with rayon: the same tables, the same
//! candidates, the same per-workgroup reduction.

use rayon::prelude::*;

use crate::model::brdf::{ln_f_combine, ln_f_split, ln_index_term};
use crate::model::distribution::{ln_d_consts, ln_d_point};
use crate::model::params::{KAPPA, N, Q, RHO_D, RHO_S, S};
use crate::model::q::eps_minus_one;

use super::plan::SearchPlan;
use super::sequence::{GROUP_INDEX, GROUP_SCALE, GROUP_SHAPE};
use super::{GroupBest, SearchProblem, WORKGROUP};

/// T_index[j, p]: the index-dependent term for index sample j at point p (`index_table`).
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

/// T_shape[m, p]: ln D for shape sample m at point p (`shape_table`).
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

/// The split of ln f (`ln_f_split`) at every point of one (index, shape) row: what a
/// workgroup of the GPU shares.
pub fn row_split(
    problem: &SearchProblem,
    plan: &SearchPlan,
    t_index: &[f64],
    t_shape: &[f64],
    c: u64,
) -> Vec<(f64, f64, bool)> {
    let [_, m, j] = plan.split(c);
    let n = problem.points.len();
    let row_i = &t_index[j as usize * n..(j as usize + 1) * n];
    let row_s = &t_shape[m as usize * n..(m as usize + 1) * n];
    let has_diffuse = problem.has_diffuse();
    problem
        .points
        .iter()
        .enumerate()
        .map(|(p, pt)| {
            let b = if has_diffuse {
                problem.ln_diffuse_base(pt)
            } else {
                f64::NEG_INFINITY
            };
            ln_f_split(row_s[p] + row_i[p], b)
        })
        .collect()
}

/// delta of candidate c given its row's split (`row_delta` in search.wgsl).
pub fn row_delta(
    problem: &SearchProblem,
    plan: &SearchPlan,
    split: &[(f64, f64, bool)],
    c: u64,
) -> f64 {
    let [l, _, _] = plan.split(c);
    let u = plan.group_units(GROUP_SCALE, l);
    let rho_d = plan.maps[RHO_D].value(u[0]);
    let rho_s = plan.maps[RHO_S].value(u[1]);
    let mut sum = 0.0;
    for (sp, pt) in split.iter().zip(&problem.points) {
        sum += (ln_f_combine(*sp, rho_s, rho_d) - pt.ln_x).abs();
    }
    if sum.is_finite() {
        sum / problem.points.len() as f64
    } else {
        f64::INFINITY
    }
}

/// Every candidate's delta (when `all` is asked for) and the best of each workgroup of 64.
pub fn run(
    problem: &SearchProblem,
    plan: &SearchPlan,
    all: bool,
) -> (Vec<GroupBest>, Option<Vec<f64>>) {
    let t_index = index_table(problem, plan);
    let t_shape = shape_table(problem, plan);
    let count = plan.candidates();
    let groups = count.div_ceil(WORKGROUP);
    let row_mask = !((1u64 << plan.group_bits[0]) - 1);
    let per_group: Vec<(GroupBest, Option<Vec<f64>>)> = (0..groups)
        .into_par_iter()
        .map(|g| {
            let first = g * WORKGROUP;
            let last = (first + WORKGROUP).min(count);
            let mut best = GroupBest {
                delta: f64::INFINITY,
                index: first,
            };
            let mut deltas = all.then(|| Vec::with_capacity(WORKGROUP as usize));
            let mut row = None;
            let mut split = Vec::new();
            for c in first..last {
                // Candidates of one (index, shape) row share the split, as on the GPU.
                if row != Some(c & row_mask) {
                    row = Some(c & row_mask);
                    split = row_split(problem, plan, &t_index, &t_shape, c);
                }
                let d = row_delta(problem, plan, &split, c);
                if d < best.delta {
                    best = GroupBest { delta: d, index: c };
                }
                if let Some(v) = deltas.as_mut() {
                    v.push(d);
                }
            }
            (best, deltas)
        })
        .collect();
    let mut bests = Vec::with_capacity(per_group.len());
    let mut deltas = all.then(|| Vec::with_capacity(count as usize));
    for (b, d) in per_group {
        bests.push(b);
        if let (Some(all), Some(d)) = (deltas.as_mut(), d) {
            all.extend(d);
        }
    }
    (bests, deltas)
}
