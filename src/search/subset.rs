//! The coarse subset of a scene's points on which the Levenberg-Marquardt probes rank starts:
//! every point near the specular direction (where a narrow lobe lives, so a lobe narrower than
//! the sampling is never dropped) and every `COARSE_STRIDE`-th of the others (where the model
//! varies slowly with the angles). On a large scene both parts are thinned further, evenly, so
//! that the subset holds at most `COARSE_MAX_POINTS`: the probes' cost stays bounded however
//! many points the scene has. The search ranks its candidates on the same kind of thinning of
//! the coarse subset, to a bound per channel (`fit::Strategy::search_points`): it scores every
//! candidate, the probes only the top K. Continuations, the polish and every reported delta
//! use all the points.

use crate::model::{EvalPoint, distinct_channels};

/// Scenes with fewer points than this are searched on all of them.
pub const COARSE_MIN_POINTS: usize = 96;
/// Of the points away from the specular direction, every this-many-th is kept.
pub const COARSE_STRIDE: usize = 3;
/// Points whose half vector is tilted less than this from the surface normal are all kept:
/// tan^2 of 5 degrees (|theta_s - theta_i| < 10 degrees in the plane of incidence).
pub const COARSE_LOBE_TAN2: f64 = 0.007_654_266;
/// The most points of a subset; half of them are for the specular neighbourhood where it has
/// that many.
pub const COARSE_MAX_POINTS: usize = 8192;

/// The indices of the coarse subset, in the points' order; `None` when every point is kept
/// (too few points for a subset to save anything).
pub fn coarse_subset(points: &[EvalPoint]) -> Option<Vec<usize>> {
    if points.len() < COARSE_MIN_POINTS {
        return None;
    }
    let (lobe, away): (Vec<usize>, Vec<usize>) =
        (0..points.len()).partition(|&k| in_lobe(&points[k]));
    let away: Vec<usize> = away.into_iter().step_by(COARSE_STRIDE).collect();
    let keep = bounded(lobe, away, COARSE_MAX_POINTS);
    (keep.len() < points.len()).then_some(keep)
}

/// The indices of the points the search ranks its candidates on, in the points' order: of each
/// channel's points in the coarse subset `points`, at most `per_channel`, thinned evenly (half
/// for the specular neighbourhood where it has that many); `None` when no channel has more
/// points than that.
pub fn search_subset(points: &[EvalPoint], per_channel: usize) -> Option<Vec<usize>> {
    let mut keep: Vec<usize> = distinct_channels(points)
        .into_iter()
        .flat_map(|c| {
            let (lobe, away): (Vec<usize>, Vec<usize>) = (0..points.len())
                .filter(|&k| points[k].channel == c)
                .partition(|&k| in_lobe(&points[k]));
            bounded(lobe, away, per_channel)
        })
        .collect();
    keep.sort_unstable();
    (keep.len() < points.len()).then_some(keep)
}

/// Whether a point lies in the specular neighbourhood (`COARSE_LOBE_TAN2`).
fn in_lobe(p: &EvalPoint) -> bool {
    p.terms.tan2_th <= COARSE_LOBE_TAN2
}

/// Both index lists whole when they hold at most `max` together, otherwise each thinned
/// evenly, the lobe to at most half of `max`; ascending.
fn bounded(lobe: Vec<usize>, away: Vec<usize>, max: usize) -> Vec<usize> {
    if lobe.len() + away.len() <= max {
        return merge(lobe, away);
    }
    let lobe_budget = lobe.len().min(max / 2);
    let away_budget = max - lobe_budget;
    merge(thin(lobe, lobe_budget), thin(away, away_budget))
}

/// At most `budget` of `ix`, evenly spaced (every ceil(len / budget)-th).
fn thin(ix: Vec<usize>, budget: usize) -> Vec<usize> {
    let stride = ix.len().div_ceil(budget.max(1)).max(1);
    ix.into_iter().step_by(stride).collect()
}

/// Two ascending index lists as one, ascending.
fn merge(a: Vec<usize>, b: Vec<usize>) -> Vec<usize> {
    let mut out = Vec::with_capacity(a.len() + b.len());
    let (mut i, mut j) = (0, 0);
    while i < a.len() && j < b.len() {
        if a[i] < b[j] {
            out.push(a[i]);
            i += 1;
        } else {
            out.push(b[j]);
            j += 1;
        }
    }
    out.extend_from_slice(&a[i..]);
    out.extend_from_slice(&b[j..]);
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::{Channel, Geometry, PointTerms};

    /// In-plane points of one incidence, theta_s from -89 to 89 degrees in `n` steps.
    fn scene(theta_i: f64, n: usize) -> Vec<EvalPoint> {
        (0..n)
            .map(|k| {
                let ts = -89.0 + 178.0 * k as f64 / (n - 1) as f64;
                EvalPoint {
                    terms: PointTerms::new(Geometry::from_degrees(theta_i, ts, 0.0)),
                    channel: Channel::Pp,
                    ln_x: 0.0,
                }
            })
            .collect()
    }

    #[test]
    fn a_small_scene_keeps_its_whole_lobe_and_every_third_other_point() {
        let pts = scene(30.0, 600);
        let keep = coarse_subset(&pts).expect("a subset");
        let lobe = pts.iter().filter(|p| in_lobe(p)).count();
        let away = pts.len() - lobe;
        assert_eq!(keep.iter().filter(|&&k| in_lobe(&pts[k])).count(), lobe);
        assert_eq!(keep.len(), lobe + away.div_ceil(COARSE_STRIDE));
        assert!(keep.windows(2).all(|w| w[0] < w[1]));
    }

    #[test]
    fn the_search_ranks_on_a_thinning_bounded_per_channel() {
        let bound = crate::fit::Strategy::default().search_points;
        let one: Vec<EvalPoint> = [20.0, 60.0].iter().flat_map(|&t| scene(t, 900)).collect();
        let coarse: Vec<EvalPoint> = coarse_subset(&one)
            .expect("a subset")
            .iter()
            .map(|&k| one[k])
            .collect();
        assert!(coarse.len() > bound, "{}", coarse.len());
        let keep = search_subset(&coarse, bound).expect("a thinning");
        assert!(keep.len() <= bound, "{}", keep.len());
        assert!(keep.windows(2).all(|w| w[0] < w[1]));
        // The lobe keeps at least half of its budget, half of the bound.
        let lobe = keep.iter().filter(|&&k| in_lobe(&coarse[k])).count();
        let half = bound / 2;
        assert!(coarse.iter().filter(|p| in_lobe(p)).count() > half);
        assert!(lobe > half / 2 && lobe <= half, "{lobe}");
        // The same points in two channels: twice the bound, the same thinning in each.
        let two: Vec<EvalPoint> = coarse
            .iter()
            .flat_map(|p| {
                [
                    *p,
                    EvalPoint {
                        channel: Channel::Ss,
                        ..*p
                    },
                ]
            })
            .collect();
        let keep2 = search_subset(&two, bound).expect("a thinning");
        assert!(keep2.len() <= 2 * bound, "{}", keep2.len());
        assert!(keep2.len() > bound, "{}", keep2.len());
        let ss = keep2
            .iter()
            .filter(|&&k| two[k].channel == Channel::Ss)
            .count();
        assert!(
            ss.abs_diff(keep2.len() - ss) <= 1,
            "{ss} of {}",
            keep2.len()
        );
        // No thinning at or under the bound.
        assert_eq!(search_subset(&coarse[..bound], bound), None);
    }

    #[test]
    fn a_large_scene_is_bounded_with_half_for_the_lobe() {
        let pts: Vec<EvalPoint> = [10.0, 30.0, 50.0, 70.0]
            .iter()
            .flat_map(|&t| scene(t, 40_000))
            .collect();
        let keep = coarse_subset(&pts).expect("a subset");
        assert!(keep.len() <= COARSE_MAX_POINTS, "{}", keep.len());
        assert!(keep.len() > COARSE_MAX_POINTS * 9 / 10, "{}", keep.len());
        let lobe = keep.iter().filter(|&&k| in_lobe(&pts[k])).count();
        assert!(
            lobe > COARSE_MAX_POINTS * 2 / 5 && lobe <= COARSE_MAX_POINTS / 2,
            "{lobe}"
        );
        assert!(keep.windows(2).all(|w| w[0] < w[1]));
        // Every incidence keeps its share of the lobe.
        for g in 0..4 {
            let n = keep
                .iter()
                .filter(|&&k| k / 40_000 == g && in_lobe(&pts[k]))
                .count();
            assert!(n > lobe / 5, "group {g}: {n} of {lobe}");
        }
    }
}
