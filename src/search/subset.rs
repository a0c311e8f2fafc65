//! The coarse subset of a scene's points on which the search ranks candidates and the
//! Levenberg-Marquardt probes rank starts: every point near the specular direction (where a
//! narrow lobe lives, so a lobe narrower than the sampling is never dropped) and every
//! `COARSE_STRIDE`-th of the others (where the model varies slowly with the angles).
//! Continuations, the polish and every reported delta use all the points.

use crate::model::EvalPoint;

/// Scenes with fewer points than this are searched on all of them.
pub const COARSE_MIN_POINTS: usize = 96;
/// Of the points away from the specular direction, every this-many-th is kept.
pub const COARSE_STRIDE: usize = 3;
/// Points whose half vector is tilted less than this from the surface normal are all kept:
/// tan^2 of 5 degrees (|theta_s - theta_i| < 10 degrees in the plane of incidence).
pub const COARSE_LOBE_TAN2: f64 = 0.007_654_266;

/// The indices of the coarse subset, in the points' order; `None` when every point is kept
/// (too few points for a subset to save anything).
pub fn coarse_subset(points: &[EvalPoint]) -> Option<Vec<usize>> {
    if points.len() < COARSE_MIN_POINTS {
        return None;
    }
    let mut keep = Vec::with_capacity(points.len() / COARSE_STRIDE + 32);
    let mut away = 0usize;
    for (k, p) in points.iter().enumerate() {
        if p.terms.tan2_th <= COARSE_LOBE_TAN2 {
            keep.push(k);
        } else {
            if away.is_multiple_of(COARSE_STRIDE) {
                keep.push(k);
            }
            away += 1;
        }
    }
    (keep.len() < points.len()).then_some(keep)
}
