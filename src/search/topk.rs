//! The K best candidates, one per basin: near-duplicates in normalized parameter space are
//! dropped so that the refinements start from different places.

use super::GroupBest;
use super::plan::SearchPlan;

/// Two candidates whose unit coordinates (over the sampled parameters) lie closer than this
/// are taken to be in the same basin.
pub const BASIN_RADIUS: f64 = 0.1;

/// Sorts by (delta, index), drops non-finite entries and near-duplicates, keeps `k`.
pub fn select(plan: &SearchPlan, bests: &[GroupBest], k: usize) -> Vec<GroupBest> {
    let mut sorted: Vec<GroupBest> = bests
        .iter()
        .copied()
        .filter(|b| b.delta.is_finite())
        .collect();
    sorted.sort_by(|a, b| a.delta.total_cmp(&b.delta).then(a.index.cmp(&b.index)));
    let mut kept: Vec<(GroupBest, [f64; 6])> = Vec::with_capacity(k);
    for b in sorted {
        if kept.len() >= k {
            break;
        }
        let u = plan.candidate(b.index).unit;
        let near = kept.iter().any(|(_, v)| {
            let d2: f64 = u.iter().zip(v).map(|(a, b)| (a - b) * (a - b)).sum();
            d2 < BASIN_RADIUS * BASIN_RADIUS
        });
        if !near {
            kept.push((b, u));
        }
    }
    kept.into_iter().map(|(b, _)| b).collect()
}
