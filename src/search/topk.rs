//! The K starts for refinement, from the best candidate of each workgroup: two thirds of them
//! the best of each stratum of the parameters that decide which basin a fit lands in (n - 1,
//! kappa, s and q, three bins each in unit coordinates), the rest the best candidates overall with
//! near-duplicates in normalized parameter space dropped.
//!
//! Why strata: along the valleys of this landscape (rho_s trading off against n - 1 near
//! n = 1, a broad weak lobe against a narrow one) a dense search finds many distinct
//! candidates that all beat the best candidate of the true basin, and a plain "K best,
//! de-duplicated" list can be filled by one wrong valley (seen on a noise-free pp scene at
//! 60 degrees, next to Brewster's angle, with 2^22 candidates). One start per stratum keeps
//! every index and width regime in play; Levenberg-Marquardt sorts them out cheaply.

use super::Scored;
use super::plan::SearchPlan;
use crate::model::params::{KAPPA, N, Q, S};

/// Two candidates whose unit coordinates (over the sampled parameters) lie closer than this
/// are taken to be in the same basin.
pub const BASIN_RADIUS: f64 = 0.1;
/// Bins per stratified parameter.
pub const STRATUM_BINS: usize = 3;
/// The parameters whose strata get a start each.
pub const STRATIFIED: [usize; 4] = [N, KAPPA, S, Q];

fn stratum(plan: &SearchPlan, unit: &[f64; 6]) -> usize {
    let mut cell = 0;
    for p in STRATIFIED {
        let bin = if plan.param_bits[p] > 0 {
            ((unit[p] * STRATUM_BINS as f64) as usize).min(STRATUM_BINS - 1)
        } else {
            0
        };
        cell = cell * STRATUM_BINS + bin;
    }
    cell
}

/// Sorts by (delta, index), drops non-finite entries, and picks `k` starts: up to two thirds
/// of them one per stratum (best strata first), the rest by delta without near-duplicates.
pub fn select(plan: &SearchPlan, bests: &[Scored], k: usize) -> Vec<Scored> {
    let mut sorted: Vec<(Scored, [f64; 6])> = bests
        .iter()
        .copied()
        .filter(|b| b.delta.is_finite())
        .map(|b| (b, plan.candidate(b.index).unit))
        .collect();
    sorted.sort_by(|a, b| {
        a.0.delta
            .total_cmp(&b.0.delta)
            .then(a.0.index.cmp(&b.0.index))
    });
    let mut chosen = vec![false; sorted.len()];
    let mut kept: Vec<usize> = Vec::with_capacity(k);
    // The overall best always leads.
    if !sorted.is_empty() && k > 0 {
        chosen[0] = true;
        kept.push(0);
    }
    // One start per stratum, in order of the strata's best deltas.
    let strata_quota = (2 * k).div_ceil(3);
    let mut seen_cells = Vec::new();
    if let Some(&first) = kept.first() {
        seen_cells.push(stratum(plan, &sorted[first].1));
    }
    for (i, (_, u)) in sorted.iter().enumerate() {
        if kept.len() >= strata_quota {
            break;
        }
        let cell = stratum(plan, u);
        if !seen_cells.contains(&cell) {
            seen_cells.push(cell);
            chosen[i] = true;
            kept.push(i);
        }
    }
    // The rest: best first, one per basin.
    for i in 0..sorted.len() {
        if kept.len() >= k {
            break;
        }
        if chosen[i] {
            continue;
        }
        let u = &sorted[i].1;
        let near = kept.iter().any(|&j| {
            let v = &sorted[j].1;
            let d2: f64 = u.iter().zip(v).map(|(a, b)| (a - b) * (a - b)).sum();
            d2 < BASIN_RADIUS * BASIN_RADIUS
        });
        if !near {
            chosen[i] = true;
            kept.push(i);
        }
    }
    let mut out: Vec<Scored> = kept.into_iter().map(|i| sorted[i].0).collect();
    out.sort_by(|a, b| a.delta.total_cmp(&b.delta).then(a.index.cmp(&b.index)));
    out
}
