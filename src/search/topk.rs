//! The K starts for refinement, from the scored candidates: first the best candidate of each
//! of WIDTH_BINS ranges of the lobe width s, then of each shape sample (s, q), best shapes
//! first, up to half of K; then the best of each index sample
//! (n - 1, kappa) not yet chosen, up to three quarters; then the best candidates overall
//! without near-duplicates in normalized parameter space.
//!
//! Why shapes first: with the scale solved per candidate, the width and shape of the lobe decide
//! the basin more than anything else, and a plain "K best" list (or strata over all four
//! parameters) fills with one or two shapes paired with every index sample: seen on PNT 66 MWIR
//! ss at 60 degrees, where the 32 best of 4096 candidates had 4 shapes and all 32 refinements
//! ended at n = 1 with twice the optimum's delta. Along the valleys of this landscape (rho_s
//! trading off against n - 1 near n = 1, a broad weak lobe against a narrow one) one start per
//! shape and per index keeps every regime in play; Levenberg-Marquardt sorts them out.

use super::Scored;
use super::plan::SearchPlan;
use crate::model::params::S;

/// Two candidates whose unit coordinates (over the sampled parameters) lie closer than this
/// are taken to be in the same basin.
pub const BASIN_RADIUS: f64 = 0.1;
/// Bins of the lobe width s (in its unit coordinate, log-uniform) that each get a start first.
/// Why: where the lobe contributes little (a diffuse scene), every narrow lobe that falls
/// between the sampled angles scores about the diffuse-only delta, and those rows fill the
/// best shapes; the broad lobe that fits sits below them at coarse sampling. Seen on PNT 36495
/// VIS pp at 30 degrees: the 32 best of 4096 candidates all had s < 0.04 and delta 0.01665
/// (about diffuse only), every refinement stayed there, and the lobe at s = 0.75 gives 0.0162.
pub const WIDTH_BINS: usize = 8;

/// A scored candidate with its unit coordinates.
type Candidate = (Scored, [f64; 6]);

/// Adds to `kept`, best first, each candidate whose `key` no kept candidate has, until `kept`
/// holds `quota`.
fn pick_distinct(
    sorted: &[Candidate],
    chosen: &mut [bool],
    kept: &mut Vec<usize>,
    quota: usize,
    key: impl Fn(&Candidate) -> u32,
) {
    let mut seen: Vec<u32> = kept.iter().map(|&i| key(&sorted[i])).collect();
    for (i, c) in sorted.iter().enumerate() {
        if kept.len() >= quota {
            break;
        }
        let k = key(c);
        if !chosen[i] && !seen.contains(&k) {
            seen.push(k);
            chosen[i] = true;
            kept.push(i);
        }
    }
}

/// Sorts by (delta, index), drops non-finite entries, and picks `k` starts: one per width bin,
/// one per shape sample (up to half of k), one per index sample (up to three quarters), then by delta
/// without near-duplicates.
pub fn select(plan: &SearchPlan, scored: &[Scored], k: usize) -> Vec<Scored> {
    let mut sorted: Vec<Candidate> = scored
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
    // The best of each width bin, then of each shape sample, then of each index sample
    // (`split`: [scale, shape, index]).
    if plan.param_bits[S] > 0 {
        let width_bin =
            |c: &Candidate| ((c.1[S] * WIDTH_BINS as f64) as usize).min(WIDTH_BINS - 1) as u32;
        pick_distinct(
            &sorted,
            &mut chosen,
            &mut kept,
            WIDTH_BINS.min(k),
            width_bin,
        );
    }
    for (group, quota) in [(1usize, k.div_ceil(2)), (2, (3 * k).div_ceil(4))] {
        let sample = |c: &Candidate| plan.split(c.0.index)[group];
        pick_distinct(&sorted, &mut chosen, &mut kept, quota.min(k), sample);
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
