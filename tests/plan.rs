//! How a search lays out its candidates (search::plan): the bits of the count go where the
//! kernel and the landscape need them.

use rrfit::model::ParamSpace;
use rrfit::model::params::{KAPPA, N, Q, RHO_D, RHO_S, S};
use rrfit::search::plan::{ParamMap, SearchPlan};

#[test]
fn every_bit_goes_to_the_shape_and_index_parameters_and_the_scales_are_solved() {
    for bits in [4u32, 12, 14, 16, 18, 24] {
        let plan = SearchPlan::new(&ParamSpace::default(), 1 << bits, 1);
        assert_eq!(plan.candidates(), 1 << bits);
        assert_eq!(plan.group_bits.iter().sum::<u32>(), bits);
        assert_eq!(plan.group_bits[0], 0, "2^{bits}");
        for p in [RHO_D, RHO_S] {
            assert_eq!(plan.param_bits[p], 0);
            assert!(
                matches!(plan.maps[p], ParamMap::Solved { .. }),
                "2^{bits}: {p}"
            );
        }
        for p in [S, N, Q, KAPPA] {
            assert!(
                plan.param_bits[p] >= bits / 4,
                "2^{bits}: parameter {p} has {} bits",
                plan.param_bits[p]
            );
        }
        // Sampled parameters are never constants.
        for p in 0..6 {
            if plan.param_bits[p] > 0 {
                assert!(!matches!(plan.maps[p], ParamMap::Fixed(_)), "2^{bits}: {p}");
            }
        }
    }
    // The solved range of rho_s: Table 2's upper bound, the log floor below.
    let plan = SearchPlan::new(&ParamSpace::default(), 1 << 12, 1);
    let (lo, hi) = plan.maps[RHO_S].ln_range();
    assert!((hi - 1000f64.ln()).abs() < 1e-12 && (lo - 1e-4f64.ln()).abs() < 1e-12);
}

#[test]
fn fixed_parameters_are_constants_and_their_bits_go_elsewhere() {
    let space = ParamSpace::default()
        .with_fixed("rho_d=0.01,rho_s=2")
        .expect("fix");
    let plan = SearchPlan::new(&space, 1 << 12, 1);
    assert_eq!(plan.group_bits[0], 0);
    assert_eq!(plan.group_bits[1] + plan.group_bits[2], 12);
    assert_eq!(plan.maps[RHO_D], ParamMap::Fixed(0.01));
    assert_eq!(plan.maps[RHO_S].ln_range(), (2f64.ln(), 2f64.ln()));
    // Only the scales free: nothing to sample, one candidate whose scale is solved.
    let only_scale = ParamSpace::default()
        .with_fixed("s=0.2,q=2,n=1.5,kappa=0")
        .expect("fix");
    let plan = SearchPlan::new(&only_scale, 1 << 12, 1);
    assert_eq!(plan.group_bits, [0, 0, 0]);
    assert_eq!(plan.candidates(), 1);
    let c = plan.candidate(0);
    assert_eq!((c.params.s, c.params.q, c.params.kappa), (0.2, 2.0, 0.0));
    assert!((c.params.n - 1.5).abs() < 1e-15);
}

#[test]
fn candidates_lie_within_the_bounds() {
    let space = ParamSpace::default()
        .with_bounds("n=1.2:3,s=0.01:1")
        .expect("bounds");
    let plan = SearchPlan::new(&space, 1 << 16, 9);
    for c in (0..plan.candidates()).step_by(97) {
        let p = plan.candidate(c).params.to_array();
        for i in 0..6 {
            assert!(
                p[i] >= space.lo[i] && p[i] <= space.hi[i],
                "candidate {c}: {p:?}"
            );
        }
    }
}

/// The K starts spread over lobe widths and shapes even when one shape wins for every index
/// sample (the per-group bests would all share it).
#[test]
fn starts_spread_over_widths_and_shapes() {
    use rrfit::search::{Scored, topk};
    let plan = SearchPlan::new(&ParamSpace::default(), 1 << 12, 1);
    let n_shape = plan.group_size(1);
    // Shape sample 0 is best with every index sample; other shapes are worse by their number.
    let scored: Vec<Scored> = (0..plan.candidates())
        .map(|c| {
            let [_, m, j] = plan.split(c);
            let delta = if m == 0 {
                0.01 + 1e-6 * j as f64
            } else {
                0.02 + 1e-4 * m as f64 + 1e-7 * j as f64
            };
            Scored {
                delta,
                index: c,
                rho_d: 0.01,
                rho_s: 1.0,
            }
        })
        .collect();
    let top = topk::select(&plan, &scored, 32);
    assert_eq!(top.len(), 32);
    assert_eq!(top[0].index, 0, "the overall best leads");
    let mut shapes: Vec<u32> = top.iter().map(|b| plan.split(b.index)[1]).collect();
    shapes.sort();
    shapes.dedup();
    assert!(shapes.len() >= 16, "{} shapes of {n_shape}", shapes.len());
    // Every width bin that holds a shape sample has a start.
    let bin = |c: u64| {
        let u = plan.candidate(c).unit[S];
        ((u * topk::WIDTH_BINS as f64) as usize).min(topk::WIDTH_BINS - 1)
    };
    let mut present: Vec<usize> = scored.iter().map(|b| bin(b.index)).collect();
    present.sort();
    present.dedup();
    let mut covered: Vec<usize> = top.iter().map(|b| bin(b.index)).collect();
    covered.sort();
    covered.dedup();
    assert_eq!(covered, present);
    // And no start is chosen twice.
    let mut idx: Vec<u64> = top.iter().map(|b| b.index).collect();
    idx.sort();
    idx.dedup();
    assert_eq!(idx.len(), 32);
}
