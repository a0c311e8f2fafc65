//! How a search lays out its candidates (search::plan): the bits of the count go where the
//! kernel and the landscape need them.

use rrfit::model::ParamSpace;
use rrfit::model::params::{KAPPA, N, Q, RHO_D, RHO_S, S};
use rrfit::search::plan::{ParamMap, SCALE_FIRST_BITS, SearchPlan};

#[test]
fn the_scale_group_gets_its_64_samples_first_then_the_shape_and_index_parameters() {
    for bits in [6u32, 14, 16, 18, 24] {
        let plan = SearchPlan::new(&ParamSpace::default(), 1 << bits, 1);
        assert_eq!(plan.candidates(), 1 << bits);
        assert_eq!(plan.group_bits.iter().sum::<u32>(), bits);
        assert_eq!(plan.group_bits[0], SCALE_FIRST_BITS, "2^{bits}");
        assert!(plan.param_bits[RHO_S] > 0 && plan.param_bits[RHO_D] > 0);
        if bits >= 10 {
            for p in [S, N, Q, KAPPA] {
                assert!(
                    plan.param_bits[p] > 0,
                    "2^{bits}: parameter {p} has no samples"
                );
            }
        }
        // Sampled parameters are never constants.
        for p in 0..6 {
            if plan.param_bits[p] > 0 {
                assert!(!matches!(plan.maps[p], ParamMap::Fixed(_)), "2^{bits}: {p}");
            }
        }
    }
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
    let only_scale = ParamSpace::default()
        .with_fixed("s=0.2,q=2,n=1.5,kappa=0")
        .expect("fix");
    let plan = SearchPlan::new(&only_scale, 1 << 12, 1);
    assert_eq!(plan.group_bits, [12, 0, 0]);
    let c = plan.candidate(77);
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
