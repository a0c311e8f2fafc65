//! The coarse subset of a scene's points (search::subset) on which the search and the probes
//! rank: it keeps the specular neighbourhood whole, thins the rest evenly, and leaves small
//! scenes alone.

mod common;

use rrfit::model::ModelSpec;
use rrfit::search::subset::{COARSE_LOBE_TAN2, COARSE_MIN_POINTS, COARSE_STRIDE, coarse_subset};

#[test]
fn the_subset_keeps_the_lobe_whole_and_every_stride_th_other_point() {
    let mut thinned = 0;
    for scene in common::all_scenes() {
        let points = scene.eval_points();
        let Some(keep) = coarse_subset(&points) else {
            assert!(points.len() < COARSE_MIN_POINTS, "{} points", points.len());
            continue;
        };
        thinned += 1;
        assert!(points.len() >= COARSE_MIN_POINTS);
        assert!(keep.windows(2).all(|w| w[0] < w[1]), "in order, no repeats");
        let near: Vec<usize> = (0..points.len())
            .filter(|&k| points[k].terms.tan2_th <= COARSE_LOBE_TAN2)
            .collect();
        assert!(
            !near.is_empty(),
            "every bundled scene samples its specular direction"
        );
        for k in &near {
            assert!(keep.contains(k), "lobe point {k} dropped");
        }
        let away = points.len() - near.len();
        let kept_away = keep.len() - near.len();
        assert_eq!(kept_away, away.div_ceil(COARSE_STRIDE));
        // Evenly thinned: no gap between kept points away from the lobe is longer than the
        // stride plus the lobe points between them.
        let mut last = None;
        for &k in &keep {
            if let Some(l) = last {
                let lobe_between = near.iter().filter(|&&n| n > l && n < k).count();
                assert!(k - l <= COARSE_STRIDE + lobe_between, "gap {l}..{k}");
            }
            last = Some(k);
        }
        assert!(
            keep.len() * 2 < points.len(),
            "{} of {}",
            keep.len(),
            points.len()
        );
    }
    assert!(thinned > 0, "some bundled scene is large enough to thin");
}

#[test]
fn small_scenes_are_searched_on_every_point() {
    let scene = common::all_scenes()
        .into_iter()
        .find(|s| s.eval_points().len() >= COARSE_MIN_POINTS)
        .expect("a large scene");
    let points = scene.eval_points();
    assert!(coarse_subset(&points[..COARSE_MIN_POINTS - 1]).is_none());
    assert!(coarse_subset(&[]).is_none());
    // The delta over the subset of a fixed parameter set stays near the full delta: the
    // subset is a fair sample for ranking (here within 50 %, the lobe being over-weighted).
    let keep = coarse_subset(&points).expect("thinned");
    let sub: Vec<_> = keep.iter().map(|&k| points[k]).collect();
    let p = rrfit::model::Params {
        rho_d: 0.02,
        rho_s: 0.5,
        s: 0.2,
        q: 2.0,
        n: 1.5,
        kappa: 0.01,
    };
    let spec = ModelSpec::default();
    let full = rrfit::model::log_error(spec, &p, &points);
    let part = rrfit::model::log_error(spec, &p, &sub);
    assert!(full.is_finite() && part.is_finite());
    assert!((part / full - 1.0).abs() < 0.5, "full {full} subset {part}");
}
