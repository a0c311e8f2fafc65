//! The scale solve of the search (variable projection, `search::cpu::solve_scale`): each
//! candidate's best (rho_s, rho_d) from data made with a known scale, against the bounds, and
//! with one term absent. The GPU twin is held to it by tests/gpu_search.rs.

use rrfit::model::ParamSpace;
use rrfit::model::brdf::ln_f_weight;
use rrfit::search::SearchPlan;
use rrfit::search::cpu::solve_scale;

/// Noise-free data of a known scale: the solve lands on it to this accuracy in ln rho.
const LN_SCALE_TOL: f64 = 1e-3;
/// ... and its delta is this close to zero.
const DELTA_TOL: f64 = 1e-4;

/// A lobe over 121 angles: A = ln D-like (narrow in the middle), B = a flat diffuse base.
fn row(width: f64) -> (Vec<f64>, Vec<f64>) {
    let a = (0..121)
        .map(|k| {
            let t = (k as f64 - 60.0) / 60.0;
            -t * t / (width * width)
        })
        .collect();
    let b = vec![-(std::f64::consts::PI).ln(); 121];
    (a, b)
}

fn data(a: &[f64], b: &[f64], ln_rho_s: f64, ln_rho_d: f64) -> Vec<f64> {
    a.iter()
        .zip(b)
        .map(|(a, b)| ln_f_weight(a + ln_rho_s, b + ln_rho_d).0)
        .collect()
}

#[test]
fn recovers_a_known_scale_from_noise_free_data() {
    let plan = SearchPlan::new(&ParamSpace::default(), 1 << 8, 1);
    for width in [0.05, 0.2, 1.0] {
        for (rho_s, rho_d) in [(0.65, 0.005), (935.7, 0.004), (2.1, 0.4), (0.01, 0.9)] {
            let (a, b) = row(width);
            let y = data(&a, &b, f64::ln(rho_s), f64::ln(rho_d));
            let f = solve_scale(&plan, &a, &b, &y);
            assert!(
                f.delta < DELTA_TOL,
                "width {width} ({rho_s}, {rho_d}): {f:?}"
            );
            assert!(
                (f.rho_s.ln() - rho_s.ln()).abs() < LN_SCALE_TOL,
                "width {width} ({rho_s}, {rho_d}): {f:?}"
            );
            // rho_d is well determined where the lobe leaves room for the diffuse term (with
            // width 1 the lobe covers every angle and the diffuse term is 2 % of f at best).
            if width < 0.5 {
                assert!(
                    (f.rho_d.ln() - rho_d.ln()).abs() < LN_SCALE_TOL,
                    "width {width} ({rho_s}, {rho_d}): {f:?}"
                );
            }
        }
    }
}

#[test]
fn a_scale_beyond_its_bound_ends_at_the_bound() {
    let space = ParamSpace::default()
        .with_bounds("rho_s=0:10")
        .expect("bounds");
    let plan = SearchPlan::new(&space, 1 << 8, 1);
    let (a, b) = row(0.2);
    let y = data(&a, &b, f64::ln(100.0), f64::ln(0.01));
    let f = solve_scale(&plan, &a, &b, &y);
    assert!((f.rho_s - 10.0).abs() < 1e-9, "{f:?}");
    assert!(f.delta > 0.1, "{f:?}");
}

#[test]
fn without_a_diffuse_term_only_rho_s_moves() {
    let space = ParamSpace::default().with_fixed("rho_d=0").expect("fix");
    let plan = SearchPlan::new(&space, 1 << 8, 1);
    let (a, _) = row(0.3);
    let b = vec![f64::NEG_INFINITY; a.len()];
    let y: Vec<f64> = a.iter().map(|a| a + 0.3f64.ln()).collect();
    let f = solve_scale(&plan, &a, &b, &y);
    assert_eq!(f.rho_d, 0.0);
    assert!((f.rho_s.ln() - 0.3f64.ln()).abs() < LN_SCALE_TOL, "{f:?}");
    assert!(f.delta < DELTA_TOL, "{f:?}");
}

#[test]
fn a_model_that_is_zero_somewhere_scores_infinity() {
    let space = ParamSpace::default().with_fixed("rho_d=0").expect("fix");
    let plan = SearchPlan::new(&space, 1 << 8, 1);
    let (mut a, _) = row(0.3);
    a[7] = f64::NEG_INFINITY;
    let b = vec![f64::NEG_INFINITY; a.len()];
    let y = vec![0.0; a.len()];
    assert_eq!(solve_scale(&plan, &a, &b, &y).delta, f64::INFINITY);
}
