//! The Priest-Germer facet model (`--model priest-germer`) against independent references:
//! NIST SCATMECH's Facet_BRDF_Model (tests/data/facet_vectors.json), the Fresnel reflectances
//! in plane, reciprocity out of plane, and noise-free recovery of its parameters by a fit.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rrfit::fit::{FitOptions, fit_points};
use rrfit::model::distribution::ln_d;
use rrfit::model::facet::ln_t2_channel;
use rrfit::model::q::{eps_minus_one, fresnel};
use rrfit::model::{
    Channel, Convention, EvalPoint, Geometry, ModelKind, ModelSpec, PARAM_NAMES, ParamSpace,
    Params, PointTerms, ln_f,
};
use rrfit::search::Backend;
use serde::Deserialize;

/// The tolerance for the SCATMECH vectors (MODEL.md measured 3e-11 with numpy).
const VECTOR_REL_TOL: f64 = 1e-9;
/// Values below this are compared absolutely (relative to it).
const VECTOR_ABS_FLOOR: f64 = 1e-12;
/// Two f64 forms of the same reflectance (the facet model's amplitudes with cos 2 td, and
/// `model::q::ln_fresnel`): rounding only, away from a zero of R_p.
const SAME_FORMULA_REL_TOL: f64 = 1e-11;
/// A noise-free fit reaches the rounding floor of delta.
const RECOVERY_DELTA: f64 = 1e-6;
/// ... and the parameters within this, relative (n, kappa, s and q enter the model through
/// smooth functions; 1e-4 is far above what delta < 1e-6 leaves them free to move).
const RECOVERY_REL_TOL: f64 = 1e-4;

fn pg(convention: Convention) -> ModelSpec {
    ModelSpec {
        kind: ModelKind::PriestGermer,
        convention,
    }
}

#[derive(Deserialize)]
struct FacetVectors {
    vectors: Vec<FacetVector>,
}

#[derive(Deserialize)]
#[allow(non_snake_case)]
struct FacetVector {
    n: f64,
    kappa: f64,
    s: f64,
    q: f64,
    theta_i_deg: f64,
    theta_s_deg: f64,
    phi_s_deg: f64,
    D: f64,
    f_ss: f64,
    f_sp: f64,
    f_ps: f64,
    f_pp: f64,
    f_unpolarized: f64,
    T2_ss: f64,
    T2_sp: f64,
    T2_ps: f64,
    T2_pp: f64,
    T2_unpolarized: f64,
}

fn load_facet_vectors() -> Vec<FacetVector> {
    let text = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/tests/data/facet_vectors.json"
    ))
    .expect("tests/data/facet_vectors.json");
    serde_json::from_str::<FacetVectors>(&text)
        .expect("facet_vectors.json parses")
        .vectors
}

fn rel_err(got: f64, want: f64) -> f64 {
    (got - want).abs() / want.abs().max(VECTOR_ABS_FLOOR)
}

fn t2(channel: Channel, p: &Params, pt: &PointTerms) -> f64 {
    let em1 = eps_minus_one(p.n - 1.0, p.kappa);
    ln_t2_channel(
        channel,
        em1,
        pt.facet_coefficients(channel),
        pt.cos_td,
        pt.cos_2td,
    )
    .exp()
}

#[test]
fn scatmech_facet_vectors_agree_to_1e9() {
    let vectors = load_facet_vectors();
    assert_eq!(vectors.len(), 240);
    let mut worst = 0.0f64;
    let mut cross_out_of_plane = 0;
    for v in &vectors {
        let pt = PointTerms::new(Geometry::from_degrees(
            v.theta_i_deg,
            v.theta_s_deg,
            v.phi_s_deg,
        ));
        let p = Params {
            rho_d: 0.0,
            rho_s: 1.0,
            s: v.s,
            q: v.q,
            n: v.n,
            kappa: v.kappa,
        };
        let at = format!(
            "n~ {}+{}i s {} at ({}, {}, {})",
            v.n, v.kappa, v.s, v.theta_i_deg, v.theta_s_deg, v.phi_s_deg
        );
        let d = ln_d(p.s, p.q, pt.tan2_th).exp();
        worst = worst.max(rel_err(d, v.D));
        assert!(rel_err(d, v.D) <= VECTOR_REL_TOL, "D {at}: {d} vs {}", v.D);
        for (ch, f_want, t2_want) in [
            (Channel::Ss, v.f_ss, v.T2_ss),
            (Channel::Sp, v.f_sp, v.T2_sp),
            (Channel::Ps, v.f_ps, v.T2_ps),
            (Channel::Pp, v.f_pp, v.T2_pp),
            (Channel::Unpolarized, v.f_unpolarized, v.T2_unpolarized),
        ] {
            // rho_d = 0: the convention does not matter (c_s = 1 in both).
            for conv in [Convention::Thesis, Convention::Mueller] {
                let f = ln_f(pg(conv), &p, ch, &pt).exp();
                worst = worst.max(rel_err(f, f_want));
                assert!(
                    rel_err(f, f_want) <= VECTOR_REL_TOL,
                    "f_{ch} {conv} {at}: {f} vs {f_want}"
                );
            }
            let t = t2(ch, &p, &pt);
            worst = worst.max(rel_err(t, t2_want));
            assert!(
                rel_err(t, t2_want) <= VECTOR_REL_TOL,
                "|T_{ch}|^2 {at}: {t} vs {t2_want}"
            );
            if matches!(ch, Channel::Sp | Channel::Ps) && t2_want > 1e-6 {
                cross_out_of_plane += 1;
            }
        }
    }
    // The vectors test the rotations: out of plane sp and ps carry signal.
    assert!(cross_out_of_plane > 50, "{cross_out_of_plane}");
    eprintln!("largest relative error against SCATMECH: {worst:e}");
}

/// In plane T is diagonal: sp = ps = 0 exactly, ss and pp are the Fresnel reflectances at the
/// local incidence angle td = (ti + ts)/2 (signed ts) of the existing Fresnel code.
#[test]
fn in_plane_facet_model_is_fresnel_at_the_local_angle() {
    let indices = [
        (1.5, 0.0),
        (1.0001, 0.0),
        (1.3, 0.02),
        (2.5, 0.3),
        (100.0, 100.0),
    ];
    let mut checked = 0;
    for (n, kappa) in indices {
        let p = Params {
            rho_d: 0.0,
            rho_s: 1.0,
            s: 0.2,
            q: 2.0,
            n,
            kappa,
        };
        let em1 = eps_minus_one(n - 1.0, kappa);
        for ti in [0.0, 10.0, 30.0, 45.0, 60.0, 80.0, 89.0] {
            let mut ts = -88.0;
            while ts <= 88.0 {
                let pt = PointTerms::new(Geometry::from_degrees(ti, ts, 0.0));
                let at = format!("n~ {n}+{kappa}i at ({ti}, {ts})");
                assert_eq!(t2(Channel::Sp, &p, &pt), 0.0, "sp {at}");
                assert_eq!(t2(Channel::Ps, &p, &pt), 0.0, "ps {at}");
                assert_eq!(
                    ln_f(pg(Convention::Thesis), &p, Channel::Sp, &pt),
                    f64::NEG_INFINITY
                );
                let beta = (0.5 * (ti + ts)).to_radians();
                let r = fresnel(em1, beta.cos());
                let (ss, pp) = (t2(Channel::Ss, &p, &pt), t2(Channel::Pp, &p, &pt));
                assert!(
                    rel_err(ss, r[0]) <= SAME_FORMULA_REL_TOL,
                    "ss {at}: {ss} vs {}",
                    r[0]
                );
                assert!(
                    rel_err(pp, r[1]) <= SAME_FORMULA_REL_TOL,
                    "pp {at}: {pp} vs {}",
                    r[1]
                );
                checked += 1;
                ts += 8.0;
            }
        }
    }
    assert!(checked > 700, "{checked}");
}

/// Random out-of-plane geometries (ti, ts in (0, 85) deg, phi_s anywhere).
fn out_of_plane(count: usize, seed: u64) -> Vec<Geometry> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    (0..count)
        .map(|_| {
            Geometry::from_degrees(
                rng.random_range(0.5..85.0),
                rng.random_range(0.5..85.0),
                rng.random_range(1.0..359.0),
            )
        })
        .collect()
}

fn test_params() -> Vec<Params> {
    let p = |n, kappa, s| Params {
        rho_d: 0.0,
        rho_s: 1.0,
        s,
        q: 2.5,
        n,
        kappa,
    };
    vec![
        p(1.5, 0.0, 0.3),
        p(1.0001, 1e-4, 0.5),
        p(2.0, 0.5, 0.1),
        p(99.0, 100.0, 1.0),
    ]
}

/// Helmholtz reciprocity: f_ab(i -> s) = f_ba(s -> i). Swapping the directions puts the new
/// incident direction at azimuth phi_s; turning both about z by 180 deg - phi_s (which leaves
/// every s/p basis as it is) brings it to azimuth 180 deg as our convention has it, and the old
/// incident direction to azimuth -phi_s: f_ab(ti, ts, ps) = f_ba(ts, ti, -ps).
#[test]
fn facet_model_is_reciprocal_out_of_plane() {
    let mut asymmetric = 0;
    for p in test_params() {
        for g in out_of_plane(200, 11) {
            let fwd = PointTerms::new(g);
            let back = PointTerms::new(Geometry::new(g.theta_s, g.theta_i, -g.phi_s));
            for (a, b) in [
                (Channel::Ss, Channel::Ss),
                (Channel::Sp, Channel::Ps),
                (Channel::Ps, Channel::Sp),
                (Channel::Pp, Channel::Pp),
                (Channel::Unpolarized, Channel::Unpolarized),
            ] {
                let spec = pg(Convention::Thesis);
                let (x, y) = (ln_f(spec, &p, a, &fwd), ln_f(spec, &p, b, &back));
                assert!((x - y).abs() <= 1e-10, "{p} {g:?} {a}/{b}: {x} vs {y}");
            }
            let (sp, ps) = (t2(Channel::Sp, &p, &fwd), t2(Channel::Ps, &p, &fwd));
            if (sp / ps - 1.0).abs() > 1e-3 {
                asymmetric += 1;
            }
        }
    }
    // sp and ps differ at one geometry, so the channel swap above matters.
    assert!(asymmetric > 100, "{asymmetric}");
}

/// Unpolarized is (ss + sp + ps + pp)/2 (the model writes it as (R_s + R_p)/2).
#[test]
fn unpolarized_is_half_the_sum_of_the_four_channels() {
    for p in test_params() {
        for g in out_of_plane(200, 5) {
            let pt = PointTerms::new(g);
            let sum: f64 = [Channel::Ss, Channel::Sp, Channel::Ps, Channel::Pp]
                .iter()
                .map(|&c| t2(c, &p, &pt))
                .sum();
            let unp = t2(Channel::Unpolarized, &p, &pt);
            assert!(
                rel_err(unp, 0.5 * sum) <= 1e-12,
                "{p} {g:?}: {unp} vs {}",
                0.5 * sum
            );
        }
    }
}

/// Out-of-plane geometries of a small goniometer run: three incident angles, scatter angles
/// 5 to 80 deg at five azimuths.
fn recovery_points(spec: ModelSpec, truth: &Params, channel: Channel) -> Vec<EvalPoint> {
    let mut out = Vec::new();
    for ti in [20.0, 45.0, 65.0] {
        for ps in [20.0, 60.0, 100.0, 140.0, 170.0] {
            let mut ts = 5.0;
            while ts <= 80.0 {
                let terms = PointTerms::new(Geometry::from_degrees(ti, ts, ps));
                out.push(EvalPoint {
                    terms,
                    channel,
                    ln_x: ln_f(spec, truth, channel, &terms),
                });
                ts += 7.5;
            }
        }
    }
    out
}

fn recover(channel: Channel) {
    let spec = pg(Convention::Thesis);
    let truth = Params {
        rho_d: 0.02,
        rho_s: 1.5,
        s: 0.25,
        q: 2.2,
        n: 1.6,
        kappa: 0.05,
    };
    let points = recovery_points(spec, &truth, channel);
    assert!(points.iter().all(|p| p.ln_x.is_finite()));
    let fit = fit_points(
        &Backend::Cpu,
        "all",
        vec![20.0, 45.0, 65.0],
        spec,
        points,
        &ParamSpace::default(),
        &FitOptions::default(),
    )
    .expect("fit");
    eprintln!("{channel}: delta {:.3e}, {}", fit.log_error, fit.params);
    assert!(
        fit.log_error < RECOVERY_DELTA,
        "{channel}: delta {}",
        fit.log_error
    );
    let (got, want) = (fit.params.to_array(), truth.to_array());
    for i in 0..6 {
        assert!(
            (got[i] - want[i]).abs() <= RECOVERY_REL_TOL * want[i],
            "{channel}: {} {} vs {}",
            PARAM_NAMES[i],
            got[i],
            want[i]
        );
    }
}

#[test]
fn recovers_known_parameters_out_of_plane_ss() {
    recover(Channel::Ss);
}

#[test]
fn recovers_known_parameters_out_of_plane_sp() {
    recover(Channel::Sp);
}

#[test]
fn recovers_known_parameters_out_of_plane_ps() {
    recover(Channel::Ps);
}

#[test]
fn recovers_known_parameters_out_of_plane_pp() {
    recover(Channel::Pp);
}
