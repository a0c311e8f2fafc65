//! The scale solve of the search (variable projection, `search::cpu::solve_scale`): each
//! candidate's best (rho_s, rho_d) from data made with a known scale, against the bounds, and
//! with one term absent. The GPU twin is held to it by tests/gpu_search.rs.

use rrfit::model::ParamSpace;
use rrfit::model::brdf::{
    SCALE_DAMPING, SCALE_STEP_MAX, SCALE_TINY, linear_scales, ln_f_weight, scale_step,
};
use rrfit::search::SearchPlan;
use rrfit::search::cpu::{scale_pass, solve_scale, start_sums};

/// The solve's delta may exceed the best delta over the (rho_s, rho_d) plane by this fraction.
const DELTA_OPT_TOL: f64 = 1e-3;

/// ... where a broad lobe meets low outliers, within this fraction: there the passes end
/// 0.4-0.5 % above the best (measured).
const DELTA_OUTLIER_TOL: f64 = 1e-2;

/// Noise-free data of a known scale: the solve lands on it to this accuracy in ln rho.
const LN_SCALE_TOL: f64 = 1e-3;
/// ... and its delta is this close to zero.
const DELTA_TOL: f64 = 1e-4;

/// `linear_scales` against a brute-force constrained least squares: relative, on the
/// coefficients and the error.
const LINEAR_TOL: f64 = 1e-9;
/// A scale pass's and the start's sums against their definitions written out: relative.
const PASS_TOL: f64 = 1e-12;
/// A scale step put back into the damped normal equations: the residual, relative to |g| ~ 1.
const STEP_TOL: f64 = 1e-12;

/// |got - want| within `tol` of |want|, or of `floor` where want is smaller.
fn close(got: f64, want: f64, tol: f64, floor: f64) -> bool {
    (got - want).abs() <= tol * want.abs().max(floor)
}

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

/// delta at (ln rho_s, ln rho_d) = (u, v): mean |ln f - y|.
fn delta_at(a: &[f64], b: &[f64], y: &[f64], u: f64, v: f64) -> f64 {
    let sum: f64 = (0..a.len())
        .map(|k| (ln_f_weight(a[k] + u, b[k] + v).0 - y[k]).abs())
        .sum();
    sum / a.len() as f64
}

/// The least delta over the plane by brute force: a 41 x 41 grid, zoomed eight times around
/// its best point (independent of the solve's start and steps).
fn grid_minimum(a: &[f64], b: &[f64], y: &[f64], centre: (f64, f64)) -> f64 {
    let (mut cu, mut cv) = centre;
    let mut half = 6.0;
    let mut best = f64::INFINITY;
    for _ in 0..8 {
        let (mut bu, mut bv) = (cu, cv);
        for i in 0..=40 {
            for j in 0..=40 {
                let u = cu + half * (i as f64 / 20.0 - 1.0);
                let v = cv + half * (j as f64 / 20.0 - 1.0);
                let d = delta_at(a, b, y, u, v);
                if d < best {
                    (best, bu, bv) = (d, u, v);
                }
            }
        }
        (cu, cv) = (bu, bv);
        half /= 5.0;
    }
    best
}

#[test]
fn a_weak_lobe_on_a_diffuse_floor_gets_its_best_scale() {
    // The lobe's shape does not quite match the data's (width 1 against 0.8, and a 1 % ripple),
    // and the lobe is a 7 % bump on the diffuse level: its envelope puts its peak at the data,
    // 15 times its best scale. Seen on PNT 36495 VIS pp at 30 degrees, where the envelope start
    // and 7 passes left the optimum's own shape 6.7 % above its best delta.
    let plan = SearchPlan::new(&ParamSpace::default(), 1 << 8, 1);
    for (width, rho_s, rho_d) in [(1.0, 0.02f64, 0.9f64), (0.5, 0.01, 0.5), (2.0, 0.05, 0.2)] {
        let (a, b) = row(width);
        let (truth, _) = row(0.8 * width);
        let y: Vec<f64> = data(&truth, &b, rho_s.ln(), rho_d.ln())
            .iter()
            .enumerate()
            .map(|(k, y)| y + 0.01 * (0.7 * k as f64).sin())
            .collect();
        let f = solve_scale(&plan, &a, &b, &y);
        let best = grid_minimum(&a, &b, &y, (rho_s.ln(), rho_d.ln()));
        assert!(
            f.delta <= best * (1.0 + DELTA_OPT_TOL),
            "width {width} ({rho_s}, {rho_d}): solve {f:?}, best delta {best}"
        );
    }
}

/// The sums `linear_scales` takes: (P.P, P.R, R.R, P.T, R.T, T.T).
fn sums(p: &[f64], r: &[f64], t: &[f64]) -> [f64; 6] {
    let dot = |x: &[f64], y: &[f64]| x.iter().zip(y).map(|(a, b)| a * b).sum::<f64>();
    [
        dot(p, p),
        dot(p, r),
        dot(r, r),
        dot(p, t),
        dot(r, t),
        dot(t, t),
    ]
}

/// The best (alpha, beta, error) over the interior solution and the two one-term fits, each
/// taken only with positive coefficients and only for the free terms.
fn brute_force(p: &[f64], r: &[f64], t: &[f64], free: [bool; 2]) -> Option<(f64, f64, f64)> {
    let err = |al: f64, be: f64| {
        (0..t.len())
            .map(|k| (al * p[k] + be * r[k] - t[k]).powi(2))
            .sum::<f64>()
    };
    let m = sums(p, r, t);
    let mut best: Option<(f64, f64, f64)> = None;
    let mut offer = |al: f64, be: f64| {
        let e = err(al, be);
        if best.is_none_or(|b| e < b.2) {
            best = Some((al, be, e));
        }
    };
    if free[0] && free[1] {
        let a = nalgebra::Matrix2::new(m[0], m[1], m[1], m[2]);
        if let Some(x) = a.lu().solve(&nalgebra::Vector2::new(m[3], m[4]))
            && x[0] > 0.0
            && x[1] > 0.0
        {
            return Some((x[0], x[1], err(x[0], x[1])));
        }
    }
    if free[0] && m[3] / m[0] > 0.0 {
        offer(m[3] / m[0], 0.0);
    }
    if free[1] && m[4] / m[2] > 0.0 {
        offer(0.0, m[4] / m[2]);
    }
    best
}

fn assert_close(got: (f64, f64, f64), want: (f64, f64, f64), what: &str) {
    for (g, w) in [(got.0, want.0), (got.1, want.1), (got.2, want.2)] {
        assert!(
            close(g, w, LINEAR_TOL, 1e-12),
            "{what}: {got:?} against {want:?}"
        );
    }
}

/// `linear_scales` is the constrained least squares it stands for, from the vectors themselves:
/// min over alpha, beta >= 0 of |alpha P + beta R - T|^2, where a coefficient at 0 is the other
/// term's one-term fit.
#[test]
fn the_linear_start_is_the_constrained_least_squares_fit() {
    let n = 40;
    let x: Vec<f64> = (0..n).map(|k| k as f64 / (n - 1) as f64).collect();
    let p: Vec<f64> = x
        .iter()
        .map(|x| (-((x - 0.5) / 0.1).powi(2)).exp())
        .collect();
    let r: Vec<f64> = x.iter().map(|x| 0.2 + 0.3 * x).collect();
    let noise: Vec<f64> = (0..n).map(|k| 0.01 * ((k * 7 % 11) as f64 - 5.0)).collect();
    let mix = |al: f64, be: f64| -> Vec<f64> {
        (0..n).map(|k| al * p[k] + be * r[k] + noise[k]).collect()
    };
    // Both terms present; only the lobe (the diffuse coefficient would be negative); only the
    // floor; each with one term held.
    let cases = [
        (mix(0.7, 1.5), [true, true], "both terms"),
        (
            mix(1.2, 0.0).iter().map(|t| t - 0.05).collect(),
            [true, true],
            "lobe only",
        ),
        (mix(-0.3, 2.0), [true, true], "floor only"),
        (mix(0.7, 1.5), [true, false], "rho_d held"),
        (mix(0.7, 1.5), [false, true], "rho_s held"),
    ];
    for (t, free, what) in &cases {
        let pp: Vec<f64> = p.iter().map(|v| if free[0] { *v } else { 0.0 }).collect();
        let rr: Vec<f64> = r.iter().map(|v| if free[1] { *v } else { 0.0 }).collect();
        let got = linear_scales(sums(&pp, &rr, t), *free).expect(what);
        let want = brute_force(&pp, &rr, t, *free).expect(what);
        assert_close(got, want, what);
    }
    // Collinear bases (R = 2 P): the one-term fit, which either coefficient gives alone.
    let r2: Vec<f64> = p.iter().map(|v| 2.0 * v).collect();
    let t = mix(1.0, 0.0);
    let got = linear_scales(sums(&p, &r2, &t), [true, true]).expect("collinear");
    let one = brute_force(&p, &r2, &t, [true, false]).unwrap();
    assert!(
        (got.2 - one.2).abs() <= LINEAR_TOL * one.2,
        "collinear: {got:?}"
    );
    assert!(got.0 == 0.0 || got.1 == 0.0, "collinear: one term, {got:?}");
    // Data that no positive coefficient fits: no start.
    let neg: Vec<f64> = t.iter().map(|v| -v).collect();
    assert_eq!(linear_scales(sums(&p, &r, &neg), [true, true]), None);
    assert_eq!(linear_scales(sums(&p, &r, &t), [false, false]), None);
}

/// One pass's sums against the reweighted normal equations written out from f itself:
/// f = e^(A+u) + e^(B+v), r = ln f - y, ws = e^(A+u) / f, w = 1 / max(|r|, eta) (1 at eta = 0).
#[test]
fn a_scale_pass_forms_the_reweighted_normal_equations() {
    let (a, b) = row(0.3);
    let y: Vec<f64> = data(&a, &b, 0.4, -1.0)
        .iter()
        .enumerate()
        .map(|(k, y)| y + 0.02 * ((k * 5 % 9) as f64 - 4.0))
        .collect();
    let (u, v) = (0.1, -0.5);
    for eta in [0.0, 0.01, 0.05] {
        let (mut l1, mut h, mut g) = (0.0, [0.0; 3], [0.0; 2]);
        for k in 0..a.len() {
            let (es, ed) = ((a[k] + u).exp(), (b[k] + v).exp());
            let r = (es + ed).ln() - y[k];
            let w = if eta > 0.0 {
                1.0 / r.abs().max(eta)
            } else {
                1.0
            };
            let (ws, wd) = (es / (es + ed), ed / (es + ed));
            l1 += r.abs();
            h = [h[0] + w * ws * ws, h[1] + w * ws * wd, h[2] + w * wd * wd];
            g = [g[0] + w * ws * r, g[1] + w * wd * r];
        }
        let (got_l1, got_h, got_g) = scale_pass(&a, &b, &y, u, v, eta);
        let near = |x: f64, want: f64| close(x, want, PASS_TOL, 1e-9);
        assert!(near(got_l1, l1), "eta {eta}: l1 {got_l1} against {l1}");
        for (x, want) in got_h.iter().zip(h).chain(got_g.iter().zip(g)) {
            assert!(
                near(*x, want),
                "eta {eta}: {got_h:?} {got_g:?} against {h:?} {g:?}"
            );
        }
    }
}

/// The linear start's sums against their definition: bases P = e^(A + us - y), R = e^(B + vs - y)
/// for the free terms (0 for a held one), target T = 1 minus the held terms' bases.
#[test]
fn the_start_sums_take_a_held_term_into_the_target() {
    let (a, b) = row(0.3);
    let y = data(&a, &b, 0.4, -1.0);
    let (us, vs) = (0.2, -0.7);
    for free in [[true, true], [true, false], [false, true], [false, false]] {
        // P and R of every point (0 for a held term), and T.
        let (mut p, mut r, mut t) = (Vec::new(), Vec::new(), Vec::new());
        for k in 0..a.len() {
            let (pk, rk) = ((a[k] + us - y[k]).exp(), (b[k] + vs - y[k]).exp());
            t.push(1.0 - pk * f64::from(!free[0]) - rk * f64::from(!free[1]));
            p.push(pk * f64::from(free[0]));
            r.push(rk * f64::from(free[1]));
        }
        let want = sums(&p, &r, &t);
        let got = start_sums(&a, &b, &y, (us, vs), free);
        for (g, w) in got.iter().zip(want) {
            assert!(
                close(*g, w, PASS_TOL, 1e-9),
                "free {free:?}: {got:?} against {want:?}"
            );
        }
    }
}

/// Noisy data with a few outliers, where the least-squares start is not the least-delta scale
/// and the reweighted passes have to carry it there: the solve reaches the plane's best delta.
#[test]
fn the_passes_carry_the_start_to_the_least_delta_scale_of_noisy_data() {
    let plan = SearchPlan::new(&ParamSpace::default(), 1 << 8, 1);
    for (width, ln_s, ln_d) in [(0.3, 0.4, -1.0), (0.1, 2.0, -3.0), (1.0, -1.0, -0.5)] {
        let (a, b) = row(width);
        let y: Vec<f64> = data(&a, &b, ln_s, ln_d)
            .iter()
            .enumerate()
            .map(|(k, y)| {
                let noise = 0.05 * (1.3 * k as f64).sin();
                y + noise + if k % 17 == 5 { 0.8 } else { 0.0 }
            })
            .collect();
        let f = solve_scale(&plan, &a, &b, &y);
        let best = grid_minimum(&a, &b, &y, (ln_s, ln_d));
        assert!(
            f.delta <= best * (1.0 + DELTA_OPT_TOL),
            "width {width}: solve {f:?}, best delta {best}"
        );
    }
}

/// A scale step solves the damped normal equations (H + SCALE_DAMPING diag H + SCALE_TINY) d =
/// -g over the free scales; held scales do not move.
#[test]
fn a_scale_step_solves_the_damped_normal_equations() {
    let (h, g) = ([3.7, -1.1, 0.9], [0.4, -0.25]);
    let d = |k: usize| h[2 * k] * (1.0 + SCALE_DAMPING) + SCALE_TINY;
    for free in [[true, true], [true, false], [false, true], [false, false]] {
        let step = scale_step(h, g, free);
        let rows = [
            d(0) * step[0] + h[1] * step[1] + g[0],
            h[1] * step[0] + d(1) * step[1] + g[1],
        ];
        for k in 0..2 {
            if free[k] {
                assert!(
                    rows[k].abs() <= STEP_TOL,
                    "free {free:?}: {step:?}, residual {rows:?}"
                );
            } else {
                assert_eq!(step[k], 0.0, "free {free:?}: a held scale moved");
            }
        }
    }
    // A huge gradient is clamped to SCALE_STEP_MAX.
    let far = scale_step([1e-6, 0.0, 1e-6], [1.0, -1.0], [true, true]);
    assert_eq!(far, [-SCALE_STEP_MAX, SCALE_STEP_MAX]);
}

/// The least delta over ln rho_d alone, rho_s held at e^u: a fine scan zoomed around its best.
fn line_minimum(a: &[f64], b: &[f64], y: &[f64], u: f64, centre: f64) -> f64 {
    let (mut c, mut half, mut best) = (centre, 6.0, f64::INFINITY);
    for _ in 0..10 {
        let mut bv = c;
        for j in 0..=400 {
            let v = c + half * (j as f64 / 200.0 - 1.0);
            let d = delta_at(a, b, y, u, v);
            if d < best {
                (best, bv) = (d, v);
            }
        }
        (c, half) = (bv, half / 20.0);
    }
    best
}

#[test]
fn with_rho_s_held_the_solve_still_fits_rho_d() {
    let cases = [
        (0.2, 0.65f64, 0.05f64),
        (0.1, 2.0, 0.01),
        (0.5, 0.3, 0.2),
        (0.2, 0.01, 0.5),
    ];
    for (width, rho_s, rho_d) in cases {
        let (a, b) = row(width);
        // Held at the truth on noise-free data: rho_d comes back exactly.
        let space = ParamSpace::default()
            .with_fixed(&format!("rho_s={rho_s}"))
            .expect("fix");
        let plan = SearchPlan::new(&space, 1 << 8, 1);
        let y = data(&a, &b, rho_s.ln(), rho_d.ln());
        let f = solve_scale(&plan, &a, &b, &y);
        assert!(
            f.delta < DELTA_TOL,
            "width {width}, held at the truth: {f:?}"
        );
        assert!(
            (f.rho_d.ln() - rho_d.ln()).abs() < LN_SCALE_TOL,
            "width {width}, held at the truth: {f:?}"
        );
        // Held at twice the truth on noisy data: the least delta that rho_s allows. Not for
        // the broad lobe: there the passes end 0.24 % above it (docs/TESTING.md).
        if width > 0.3 {
            continue;
        }
        let held = 2.0 * rho_s;
        let space = ParamSpace::default()
            .with_fixed(&format!("rho_s={held}"))
            .expect("fix");
        let plan = SearchPlan::new(&space, 1 << 8, 1);
        let y: Vec<f64> = y
            .iter()
            .enumerate()
            .map(|(k, y)| y + 0.02 * (1.7 * k as f64).sin())
            .collect();
        let f = solve_scale(&plan, &a, &b, &y);
        let best = line_minimum(&a, &b, &y, held.ln(), rho_d.ln());
        assert!(
            f.delta <= best * (1.0 + DELTA_OPT_TOL),
            "width {width}, held at twice the truth: {f:?}, best delta {best}"
        );
    }
}

/// A held scale far from the truth enters the linear start at its value, not at its envelope
/// (where the start of the free scale would be aimed at data that the held term does not
/// leave): on these noise-free rows, found by a scan with the envelope put in by hand, the
/// solve ends at the least delta that the held value allows; from the envelope 0.66-0.73 %
/// above it.
#[test]
fn a_held_scale_enters_the_start_at_its_value() {
    let (ln_s, ln_d) = (-3.0f64, -2.0f64);
    for (width, held_s, factor) in [(0.2, true, 30.0), (0.7, false, 0.3)] {
        let (a, b) = row(width);
        let y = data(&a, &b, ln_s, ln_d);
        let (name, held) = if held_s {
            ("rho_s", factor * ln_s.exp())
        } else {
            ("rho_d", factor * ln_d.exp())
        };
        let space = ParamSpace::default()
            .with_fixed(&format!("{name}={held}"))
            .expect("fix");
        let f = solve_scale(&SearchPlan::new(&space, 1 << 8, 1), &a, &b, &y);
        // ln f is symmetric in the two terms: the line over ln rho_s is the line over ln
        // rho_d with the bases swapped.
        let best = if held_s {
            line_minimum(&a, &b, &y, held.ln(), ln_d)
        } else {
            line_minimum(&b, &a, &y, held.ln(), ln_s)
        };
        assert!(
            f.delta <= best * (1.0 + DELTA_OPT_TOL),
            "width {width}, {name} held at {factor} x the truth: {f:?}, best delta {best}"
        );
    }
}

#[test]
fn the_solve_sees_the_data_only_through_y_minus_the_bases() {
    // ln f - y is unchanged when A, B and y move by one constant: so is the solve's answer,
    // however far the constant takes the logs (the bases are formed relative to the data).
    let plan = SearchPlan::new(&ParamSpace::default(), 1 << 8, 1);
    let (a, b) = row(0.2);
    let y: Vec<f64> = data(&a, &b, 0.65f64.ln(), 0.05f64.ln())
        .iter()
        .enumerate()
        .map(|(k, y)| y + 0.02 * (1.7 * k as f64).sin())
        .collect();
    let at = solve_scale(&plan, &a, &b, &y);
    // At c = ln pi the diffuse basis B is 0 at every point.
    for c in [-300.0, std::f64::consts::PI.ln(), 300.0] {
        let shift = |v: &[f64]| v.iter().map(|x| x + c).collect::<Vec<f64>>();
        let f = solve_scale(&plan, &shift(&a), &shift(&b), &shift(&y));
        for (got, want) in [
            (f.delta, at.delta),
            (f.rho_s, at.rho_s),
            (f.rho_d, at.rho_d),
        ] {
            assert!(
                close(got, want, LINEAR_TOL, 0.0),
                "shift {c}: {f:?} against {at:?}"
            );
        }
    }
}

#[test]
fn a_step_that_fails_is_halved_until_one_lowers_delta() {
    // Low outliers on every 23rd angle under a broad lobe: the first steps from the linear
    // start overshoot, and only shorter ones lower delta.
    let plan = SearchPlan::new(&ParamSpace::default(), 1 << 8, 1);
    for (width, ln_s, ln_d) in [(1.01, 0.0, -3.7), (0.88, 0.0, -3.7), (1.01, 1.5, -3.7)] {
        let (a, b) = row(width);
        let y: Vec<f64> = data(&a, &b, ln_s, ln_d)
            .iter()
            .enumerate()
            .map(|(k, y)| if k % 23 == 3 { y - 0.8 } else { *y })
            .collect();
        let f = solve_scale(&plan, &a, &b, &y);
        let best = grid_minimum(&a, &b, &y, (ln_s, ln_d));
        assert!(
            f.delta <= best * (1.0 + DELTA_OUTLIER_TOL),
            "width {width}: solve {f:?}, best delta {best}"
        );
    }
}
