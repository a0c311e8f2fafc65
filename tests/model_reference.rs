//! The f64 reference model against independent references: SCATMECH vectors, Fresnel limits,
//! normalization of D, and finiteness on an extreme grid.

use nalgebra::{Complex, Vector3};
use rrfit::model::brdf::{ModelKind, ModelSpec, ln_f};
use rrfit::model::complex::{C64, c_ln_abs2, c_sqrt};
use rrfit::model::distribution::ln_d;
use rrfit::model::q::{
    eps_minus_one, fresnel, ln_fresnel_channel, ln_q_channel, log_sum_exp, q_all,
};
use rrfit::model::{Channel, Convention, Geometry, Params, PointTerms};

mod common;
use common::{extreme_grid, load_vectors};

/// The simple quadrature below is accurate to ~1e-9; the spec asks for 1e-6.
const NORMALIZATION_TOL: f64 = 1e-6;
/// Two f64 implementations of the Fresnel formulas (textbook vs cancellation-free). The
/// textbook form loses digits in proportion to 1 / |eps - 1| (its own cancellation), so the
/// tolerance grows by that factor for n~ near 1.
const FRESNEL_REL_TOL: f64 = 1e-12;
/// `c_ln_abs2` outside the range where |a|^2 is safe: relative to the exact value (a few ulp of
/// the two logarithms it adds).
const LN_ABS2_TOL: f64 = 1e-15;
/// `c_sqrt` against num-complex's principal square root, relative to |z|^(1/2).
const SQRT_TOL: f64 = 4.0 * f64::EPSILON;
/// The classic model against its factors formed from the directions (rounding through the
/// half vector and acos of the local angle).
const CLASSIC_REL_TOL: f64 = 1e-12;

fn rel_err(got: f64, want: f64) -> f64 {
    if want == 0.0 {
        got.abs()
    } else {
        ((got - want) / want).abs()
    }
}

#[test]
fn scatmech_vectors_agree_to_1e12() {
    let vectors = load_vectors();
    assert_eq!(vectors.len(), 184);
    for v in &vectors {
        let pt = PointTerms::new(Geometry::from_degrees(
            v.theta_i_deg,
            v.theta_s_deg,
            v.phi_s_deg,
        ));
        let em1 = eps_minus_one(v.n - 1.0, v.kappa);
        let q = q_all(em1, &pt);
        // The model's unpolarized factor (thesis Eq. 24: the sum of the four, formed in logs)
        // is twice the Mueller matrix's M00, which SCATMECH forms from its own Jones matrix.
        let unpolarized = ln_q_channel(Channel::Unpolarized, em1, &pt).exp();
        for (name, got, want) in [
            ("ss", q[0], v.Q_ss),
            ("sp", q[1], v.Q_sp),
            ("ps", q[2], v.Q_ps),
            ("pp", q[3], v.Q_pp),
            ("M00", unpolarized / 2.0, v.M00_mueller),
        ] {
            if let Err(msg) = common::check_scatmech(v, name, got, want) {
                panic!("{msg}");
            }
        }
    }
}

#[test]
fn cross_polarized_factors_vanish_in_plane() {
    for v in load_vectors().iter().filter(|v| v.in_plane) {
        let pt = PointTerms::new(Geometry::from_degrees(
            v.theta_i_deg,
            v.theta_s_deg,
            v.phi_s_deg,
        ));
        let q = q_all(eps_minus_one(v.n - 1.0, v.kappa), &pt);
        assert_eq!(q[1], 0.0);
        assert_eq!(q[2], 0.0);
    }
}

/// Textbook Fresnel reflectances with num-complex, written independently of `rrfit::model`.
fn textbook_fresnel(n: f64, kappa: f64, theta: f64) -> (f64, f64) {
    let eps = Complex::new(n, kappa).powi(2);
    let (s, c) = theta.sin_cos();
    let a = (eps - s * s).sqrt();
    let rs = (c - a) / (c + a);
    let rp = (eps * c - a) / (eps * c + a);
    (rs.norm_sqr(), rp.norm_sqr())
}

#[test]
fn specular_direction_gives_fresnel_reflectances() {
    for &(n, kappa) in &[
        (1.5, 0.0),
        (1.5, 0.1),
        (1.0001, 0.0),
        (2.5, 5.0),
        (10.0, 10.0),
        (99.96, 100.0),
    ] {
        for &ti in &[0.0, 10.0, 30.0, 45.0, 60.0, 75.0, 85.0, 89.0] {
            let pt = PointTerms::new(Geometry::from_degrees(ti, ti, 0.0));
            let em1 = eps_minus_one(n - 1.0, kappa);
            let q = q_all(em1, &pt);
            let tol = FRESNEL_REL_TOL / em1.re.hypot(em1.im).min(1.0);
            let (rs, rp) = textbook_fresnel(n, kappa, f64::to_radians(ti));
            assert!(
                rel_err(q[0], rs) < tol,
                "Q_ss vs R_s n={n} k={kappa} ti={ti}"
            );
            assert!(
                rel_err(q[3], rp) < tol,
                "Q_pp vs R_p n={n} k={kappa} ti={ti}"
            );
            let r = fresnel(em1, pt.cos_td, pt.cos_2td);
            assert!(
                rel_err(r[0], rs) < tol,
                "fresnel R_s n={n} k={kappa} ti={ti}"
            );
            assert!(
                rel_err(r[1], rp) < tol,
                "fresnel R_p n={n} k={kappa} ti={ti}"
            );
        }
    }
}

/// The classic model's Fresnel factor per channel (`ln_fresnel_channel`): R_s for ss, R_p for
/// pp, their mean for unpolarized light, 0 for the cross-polarized channels, against the
/// textbook reflectances at the local angle.
#[test]
fn the_classic_fresnel_factor_of_each_channel_is_the_textbook_reflectance() {
    for &(n, kappa) in &[(1.5, 0.0), (1.5, 0.1), (2.5, 5.0), (99.96, 100.0)] {
        for &td in &[0.0_f64, 20.0, 45.0, 70.0, 89.0] {
            let t = td.to_radians();
            let em1 = eps_minus_one(n - 1.0, kappa);
            let (rs, rp) = textbook_fresnel(n, kappa, t);
            let tol = FRESNEL_REL_TOL / em1.re.hypot(em1.im).min(1.0);
            let at = |c| ln_fresnel_channel(c, em1, t.cos(), (2.0 * t).cos()).exp();
            for (c, want) in [
                (Channel::Ss, rs),
                (Channel::Pp, rp),
                (Channel::Unpolarized, 0.5 * (rs + rp)),
            ] {
                assert!(
                    rel_err(at(c), want) < tol,
                    "{c:?} n={n} k={kappa} td={td}: {} against {want}",
                    at(c)
                );
            }
            assert_eq!(at(Channel::Sp), 0.0);
            assert_eq!(at(Channel::Ps), 0.0);
        }
    }
}

/// `log_sum_exp` against ln(e^a + e^b) formed directly where that is safe, and where one term
/// is below double precision beside the other: ln(1 + e^-40) = e^-40 (not 0, not -e^-40).
#[test]
fn log_sum_exp_is_ln_of_the_sum_down_to_a_negligible_term() {
    for &(a, b) in &[
        (0.0, 0.0),
        (1.0, -2.0),
        (-3.0, 5.0),
        (-700.0, -701.0),
        (10.0, -30.0),
    ] {
        let m = f64::max(a, b);
        let direct = m + ((a - m).exp() + (b - m).exp()).ln();
        let got = log_sum_exp(a, b);
        assert!(
            (got - direct).abs() <= 4.0 * f64::EPSILON * direct.abs().max(1.0),
            "({a}, {b}): {got} against {direct}"
        );
        assert_eq!(
            got.to_bits(),
            log_sum_exp(b, a).to_bits(),
            "({a}, {b}) is symmetric"
        );
    }
    let tiny = (-40.0_f64).exp();
    assert_eq!(log_sum_exp(0.0, -40.0), tiny);
    assert_eq!(log_sum_exp(-40.0, 0.0), tiny);
    assert_eq!(
        log_sum_exp(f64::NEG_INFINITY, f64::NEG_INFINITY),
        f64::NEG_INFINITY
    );
    assert_eq!(log_sum_exp(2.0, f64::NEG_INFINITY), 2.0);
}

/// ln |a|^2 of a complex number of any magnitude: exact in closed form where |a|^2 itself would
/// underflow or overflow (the scaled branch), and in the safe range ln of |a|^2 formed directly,
/// bit for bit (the f64 reference's bits are what restructurings are checked against).
#[test]
fn ln_abs2_holds_at_every_magnitude() {
    // (re, im) = 3e^k, 4e^k: |a|^2 = 25 e^2k exactly, so ln |a|^2 = ln 25 + 2 k ln 10.
    for k in [-300, -200, -160, 160, 200, 300] {
        let scale = 10f64.powi(k);
        let want = 25f64.ln() + 2.0 * f64::from(k) * 10f64.ln();
        for (re, im) in [(3.0, 4.0), (-4.0, 3.0), (3.0, -4.0)] {
            let got = c_ln_abs2(C64::new(re * scale, im * scale));
            assert!(
                (got - want).abs() <= LN_ABS2_TOL * want.abs(),
                "|({re}, {im}) 1e{k}|^2: ln {got} against {want}"
            );
        }
        let pure = c_ln_abs2(C64::new(0.0, -scale));
        assert!((pure - 2.0 * f64::from(k) * 10f64.ln()).abs() <= LN_ABS2_TOL * pure.abs());
    }
    assert_eq!(c_ln_abs2(C64::new(0.0, 0.0)), f64::NEG_INFINITY);
    // Magnitudes near 1, where the scaled form rounds differently from the direct one.
    for (re, im) in [
        (0.3_f64, -1.7_f64),
        (0.7, 0.9),
        (0.2, -0.95),
        (1.1, 0.2),
        (1e-140, 2e-141),
        (-5e140, 1e139),
        (0.0, 1e-12),
    ] {
        let direct = (re * re + im * im).ln();
        assert_eq!(
            c_ln_abs2(C64::new(re, im)).to_bits(),
            f64::to_bits(direct),
            "({re}, {im}) is formed directly"
        );
    }
}

/// `c_sqrt` is the principal square root in every quadrant and on the negative real axis (+i
/// there), against num-complex's.
#[test]
fn c_sqrt_is_the_principal_square_root() {
    for re in [-3.0, -1e-3, 0.0, 2.0] {
        for im in [-2.0, -1e-8, 0.0, 5.0] {
            if re == 0.0 && im == 0.0 {
                continue;
            }
            let got = c_sqrt(C64::new(re, im));
            let want = Complex::new(re, im).sqrt();
            let scale = Complex::new(re, im).norm().sqrt();
            assert!(
                (got.re - want.re).abs() <= SQRT_TOL * scale
                    && (got.im - want.im).abs() <= SQRT_TOL * scale,
                "sqrt({re} + {im}i) = {got:?}, principal {want}"
            );
        }
    }
    let on_axis = c_sqrt(C64::new(-4.0, 0.0));
    assert_eq!((on_axis.re, on_axis.im), (0.0, 2.0));
}

#[test]
fn half_angle_in_plane_is_half_the_difference() {
    for &(ti, ts) in &[
        (20.0, -85.0),
        (60.0, 60.0),
        (75.0, 10.0),
        (0.0, -30.0),
        (89.9, -89.9),
    ] {
        let pt = PointTerms::new(Geometry::from_degrees(ti, ts, 0.0));
        let th = f64::to_radians((ts - ti) / 2.0);
        let td = f64::to_radians((ts + ti) / 2.0);
        assert!(rel_err(pt.tan2_th, th.tan().powi(2)) < 1e-10 || th.tan().abs() < 1e-12);
        assert!(rel_err(pt.cos_td, td.cos()) < 1e-12);
    }
}

/// Integral of D cos th over the hemisphere of h, with t = tan th:
/// dw = sin th dth dphi, cos th sin th dth = t / (1 + t^2)^2 dt, and ln D is evaluated by the
/// model from tan^2 th. Substituting t = a e^u (a = s sqrt2) spreads the peak evenly.
fn hemisphere_integral(s: f64, q: f64) -> f64 {
    let a = s * std::f64::consts::SQRT_2;
    let (u0, u1, steps) = (-40.0_f64, 60.0_f64, 200_000usize);
    let h = (u1 - u0) / steps as f64;
    let mut sum = 0.0;
    for k in 0..=steps {
        let u = u0 + k as f64 * h;
        let t = a * u.exp();
        let jac = t; // dt/du
        let g = ln_d(s, q, t * t).exp() * t / (1.0 + t * t).powi(2) * jac;
        let w = if k == 0 || k == steps {
            1.0
        } else if k % 2 == 1 {
            4.0
        } else {
            2.0
        };
        sum += w * g;
    }
    2.0 * std::f64::consts::PI * sum * h / 3.0
}

#[test]
fn hyper_cauchy_is_normalized() {
    for &s in &[0.001, 0.1, 1.0, 5.0] {
        for &q in &[1.5, 2.0, 10.0] {
            let integral = hemisphere_integral(s, q);
            // The tail beyond u1 is (a / t_max)^(2q-2) = e^-60 at q = 1.5: negligible.
            assert!(
                (integral - 1.0).abs() < NORMALIZATION_TOL,
                "s={s} q={q}: integral {integral}"
            );
        }
    }
}

#[test]
fn ln_d_matches_product_form_where_that_is_safe() {
    for &(s, q, th) in &[
        (0.2, 2.0, 0.3),
        (1.0, 1.5, 1.2),
        (0.05, 4.0, 0.01),
        (5.0, 10.0, 1.5),
    ] {
        let a: f64 = s * std::f64::consts::SQRT_2;
        let t2 = f64::tan(th).powi(2);
        let d = (q - 1.0) * a.powf(2.0 * q - 2.0)
            / (std::f64::consts::PI * th.cos().powi(4) * (a * a + t2).powf(q));
        assert!(
            rel_err(ln_d(s, q, t2).exp(), d) < 1e-12,
            "s={s} q={q} th={th}"
        );
    }
}

#[test]
fn ln_f_is_finite_on_the_extreme_grid() {
    let (params, geoms) = extreme_grid();
    let terms: Vec<PointTerms> = geoms.iter().map(|g| PointTerms::new(*g)).collect();
    let mut checked = 0;
    for kind in ModelKind::ALL {
        for convention in [Convention::Thesis, Convention::Mueller] {
            let spec = ModelSpec { kind, convention };
            for p in &params {
                for pt in &terms {
                    for ch in Channel::ALL {
                        let v = ln_f(spec, p, ch, pt);
                        assert!(!v.is_nan(), "NaN: {p} {ch} {pt:?}");
                        // With a diffuse term ln f is always finite. Without one it is -inf
                        // only where the specular term is exactly zero: n~ = 1, an exact
                        // in-plane zero of a cross-polarized Q, or a classic-model F of 0.
                        if p.rho_d > 0.0 {
                            assert!(v.is_finite(), "{spec:?} {p} {ch} {pt:?}: {v}");
                        } else if v == f64::NEG_INFINITY {
                            let zero_index = p.n == 1.0 && p.kappa == 0.0;
                            let cross = matches!(ch, Channel::Sp | Channel::Ps);
                            assert!(zero_index || cross, "{spec:?} {p} {ch} {pt:?}");
                        } else {
                            assert!(v.is_finite(), "{spec:?} {p} {ch} {pt:?}: {v}");
                        }
                        checked += 1;
                    }
                }
            }
        }
    }
    assert!(checked > 100_000);
}

/// rho_d, rho_s, s, q, n, kappa of a moderate lobe over a moderate diffuse level.
fn moderate_params() -> Params {
    Params::from_array([0.2, 3.0, 0.3, 2.5, 1.6, 0.05])
}

#[test]
fn conventions_scale_channels_as_model_md_says() {
    let p = moderate_params();
    let pt = PointTerms::new(Geometry::from_degrees(40.0, 20.0, 0.0));
    let q = q_all(eps_minus_one(p.n - 1.0, p.kappa), &pt);
    let d = ln_d(p.s, p.q, pt.tan2_th).exp();
    let geo = 1.0 / (pt.cos_ti + pt.cos_ts).powi(2);
    let pi = std::f64::consts::PI;
    let f = |conv, ch| {
        ln_f(
            ModelSpec {
                kind: ModelKind::Rr,
                convention: conv,
            },
            &p,
            ch,
            &pt,
        )
        .exp()
    };
    let thesis_ss = p.rho_s * d * q[0] / 2.0 * geo + p.rho_d / pi;
    let mueller_ss = p.rho_s * d * q[0] * geo + p.rho_d / (2.0 * pi);
    let unp = p.rho_s * d * (q[0] + q[1] + q[2] + q[3]) / 2.0 * geo + p.rho_d / pi;
    assert!(rel_err(f(Convention::Thesis, Channel::Ss), thesis_ss) < 1e-13);
    assert!(rel_err(f(Convention::Mueller, Channel::Ss), mueller_ss) < 1e-13);
    assert!(rel_err(f(Convention::Thesis, Channel::Unpolarized), unp) < 1e-13);
    assert!(rel_err(f(Convention::Mueller, Channel::Unpolarized), unp) < 1e-13);
    // Mueller consistency: unpolarized = (ss + sp + ps + pp) / 2 of the polarized channels.
    let sum: f64 = [Channel::Ss, Channel::Sp, Channel::Ps, Channel::Pp]
        .iter()
        .map(|&c| f(Convention::Mueller, c))
        .sum();
    assert!(rel_err(sum / 2.0, unp) < 1e-13);
}

/// The classic model (thesis Eqs. 13-15, docs/MODELS.md) formed here from the directions:
/// f = rho_s G D(th) F_ab(td) / (4 cos ti cos ts) + c_d rho_d / pi, Blinn's G, the textbook
/// reflectances at the local angle, in and out of the plane, both conventions.
#[test]
fn the_classic_model_is_the_product_of_its_factors() {
    let p = moderate_params();
    let pi = std::f64::consts::PI;
    for &(ti, ts, phi) in &[
        (40.0_f64, 20.0_f64, 0.0_f64),
        (60.0, 75.0, 0.0),
        (30.0, 50.0, 140.0),
        (70.0, 80.0, 30.0),
        (10.0, 85.0, 90.0),
    ] {
        let (ti_r, ts_r, phi_r) = (ti.to_radians(), ts.to_radians(), phi.to_radians());
        let wi = Vector3::new(-ti_r.sin(), 0.0, ti_r.cos());
        let ws = Vector3::new(
            ts_r.sin() * phi_r.cos(),
            ts_r.sin() * phi_r.sin(),
            ts_r.cos(),
        );
        let h = (wi + ws).normalize();
        let (cos_td, cos_th) = (wi.dot(&h), h.z);
        let g = 1f64
            .min(2.0 * cos_th * ts_r.cos() / cos_td)
            .min(2.0 * cos_th * ti_r.cos() / cos_td);
        let tan2_th = (1.0 - cos_th * cos_th) / (cos_th * cos_th);
        let d = ln_d(p.s, p.q, tan2_th).exp();
        let (rs, rp) = textbook_fresnel(p.n, p.kappa, cos_td.acos());
        let sigma = 1.0 / (4.0 * ti_r.cos() * ts_r.cos());
        let pt = PointTerms::new(Geometry::from_degrees(ti, ts, phi));
        for conv in [Convention::Thesis, Convention::Mueller] {
            for (ch, fresnel) in [
                (Channel::Ss, rs),
                (Channel::Pp, rp),
                (Channel::Unpolarized, 0.5 * (rs + rp)),
                (Channel::Sp, 0.0),
                (Channel::Ps, 0.0),
            ] {
                let c_d = if conv == Convention::Mueller && ch.is_polarized() {
                    0.5
                } else {
                    1.0
                };
                let want = p.rho_s * g * d * fresnel * sigma + c_d * p.rho_d / pi;
                let spec = ModelSpec {
                    kind: ModelKind::Classic,
                    convention: conv,
                };
                let got = ln_f(spec, &p, ch, &pt).exp();
                assert!(
                    rel_err(got, want) < CLASSIC_REL_TOL,
                    "{ch:?} {conv:?} at ({ti}, {ts}, {phi}): {got} against {want}"
                );
            }
        }
    }
}
