//! The refinement module: the analytic Jacobian against finite differences of
//! `rrfit::model::ln_f`, Levenberg-Marquardt on noise-free synthetic scenes (recovery, stiff
//! corners of the parameter space, fixed parameters, bounds) and the uncertainty report.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rrfit::model::brdf::ModelAt;
use rrfit::model::params::{KAPPA, N, Q, RHO_D, RHO_S, S};
use rrfit::model::{
    Channel, Convention, EvalPoint, Geometry, ModelKind, ModelSpec, PARAM_NAMES, ParamSpace,
    Params, PointTerms, ln_f, log_error,
};
use rrfit::refine::{
    Coord, DerivativesAt, FitProblem, LmConfig, LmOutcome, PARALLEL_POINTS, StopReason,
    ln_f_derivatives, ln_f_gradient, refine, soft_l1, uncertainty,
};

// ---------------------------------------------------------------------------------------------
// Jacobian vs finite differences

/// First step of the finite differences, relative to each parameter's natural scale; Ridders'
/// extrapolation then halves it as far as the estimates keep improving.
const FD_STEP: f64 = 1e-2;
/// Relative tolerance between the analytic derivative and the extrapolated difference. Ridders'
/// tableau reaches ~1e-10 relative on smooth functions (the worst case below is measured at
/// 1e-9); 1e-6 leaves a margin of 1e3 for points where ln f curves much faster than the
/// parameter's scale (narrow lobes, reflectance zeros, grazing angles), while a wrong factor or
/// sign is off by O(1) (checked by mutating a factor of Q_sp: 1e6 times the tolerance).
const JAC_RTOL: f64 = 1e-6;
/// Absolute tolerance on d ln f / d ln(scale) (ln f units): the rounding floor of a difference
/// quotient, eps |ln f| / h_min ~ 1e-16 * 30 / 1e-6, with a margin of 3.
const JAC_ATOL: f64 = 1e-8;

/// The scale on which ln f varies with each parameter: the distance to where the model
/// changes character (rho, s -> 0; q -> 1; n -> 1; kappa floored where it is 0).
fn natural_scale(p: &Params) -> [f64; 6] {
    [
        p.rho_d,
        p.rho_s,
        p.s,
        p.q - 1.0,
        (p.n - 1.0).max(1e-6),
        p.kappa.max(1e-4),
    ]
}

fn fd_gradient(spec: ModelSpec, p: &Params, ch: Channel, pt: &PointTerms) -> [f64; 6] {
    let scale = natural_scale(p);
    let mut out = [0.0; 6];
    for i in 0..6 {
        let central = |h: f64| {
            let mut a = p.to_array();
            a[i] += h;
            let up = ln_f(spec, &Params::from_array(a), ch, pt);
            a[i] -= 2.0 * h;
            let down = ln_f(spec, &Params::from_array(a), ch, pt);
            (up - down) / (2.0 * h)
        };
        out[i] = ridders(central, FD_STEP * scale[i], 2);
    }
    out
}

/// Ridders' extrapolation of a difference quotient d(h) -> d(0) (Numerical Recipes' dfridr):
/// h shrinks by 2 per level, the tableau eliminates the error terms h^k, h^2k, ... (k = 2 for
/// a central difference, 1 for a one-sided one) and the entry with the smallest estimated error
/// is returned. Robust where the function varies on a scale far below the first step (a
/// reflectance near its zero, a narrow lobe).
fn ridders(d: impl Fn(f64) -> f64, h0: f64, k: i32) -> f64 {
    const LEVELS: usize = 14;
    let mut table = [[0.0f64; LEVELS]; LEVELS];
    let (mut best, mut best_err) = (f64::NAN, f64::INFINITY);
    let mut h = h0;
    for i in 0..LEVELS {
        table[i][0] = d(h);
        let mut fac = 1.0;
        for j in 1..=i {
            fac *= 2f64.powi(k);
            table[i][j] = (fac * table[i][j - 1] - table[i - 1][j - 1]) / (fac - 1.0);
            let err = (table[i][j] - table[i][j - 1])
                .abs()
                .max((table[i][j] - table[i - 1][j - 1]).abs());
            if err <= best_err {
                best_err = err;
                best = table[i][j];
            }
        }
        if i > 0 && (table[i][i] - table[i - 1][i - 1]).abs() >= 2.0 * best_err {
            break;
        }
        h *= 0.5;
    }
    best
}

/// In-plane rows over the whole hemisphere up to 89.5 degrees, the specular direction and its
/// neighbours (narrow lobes peak there), and random out-of-plane geometries.
fn test_geometries() -> Vec<Geometry> {
    let mut g = Vec::new();
    for ti in [0.0, 20.0, 45.0, 70.0, 85.0, 89.5] {
        let mut ts = -89.5;
        while ts <= 89.5 {
            g.push(Geometry::from_degrees(ti, ts, 0.0));
            ts += 6.5;
        }
        for d in [-0.05, 0.0, 0.05] {
            g.push(Geometry::from_degrees(ti, (ti + d).min(89.9), 0.0));
        }
    }
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    for _ in 0..60 {
        g.push(Geometry::from_degrees(
            rng.random_range(0.0..89.5),
            rng.random_range(0.0..89.5),
            rng.random_range(0.0..360.0),
        ));
    }
    g
}

fn p(a: [f64; 6]) -> Params {
    Params::from_array(a)
}

/// Realistic sets (thesis Table 46) and the stiff corners: n~ near 1, kappa = 0, a conductor at
/// the upper bounds, s = 0.001 with q = 1.5, q = 10, rho_s near 1000, rho_d tiny or large.
fn test_params() -> Vec<Params> {
    vec![
        p([0.03, 2.0, 0.2, 2.0, 1.6, 0.05]),
        p([0.03, 2.0, 0.2, 2.0, 1.0001, 0.0]),
        p([0.03, 2.0, 0.2, 2.0, 1.001, 0.01]),
        p([0.03, 2.0, 0.2, 2.0, 1.5, 0.0]),
        p([0.01, 5.0, 0.3, 3.0, 99.96, 100.0]),
        p([0.005, 0.651, 0.001, 1.5, 1.444, 0.021]),
        p([0.437, 1.182, 0.004, 9.047, 1.489, 0.032]),
        p([0.02, 3.0, 0.05, 10.0, 2.5, 0.3]),
        p([0.108, 935.7, 0.421, 3.302, 1.679, 1e-4]),
        p([1e-7, 1.0, 0.8, 1.6, 1.2, 5.0]),
        p([0.9, 0.01, 1.179, 1.5, 1.0005, 0.069]),
    ]
}

fn specs() -> Vec<ModelSpec> {
    let mut v = Vec::new();
    for kind in ModelKind::ALL {
        for convention in [Convention::Thesis, Convention::Mueller] {
            v.push(ModelSpec { kind, convention });
        }
    }
    v
}

/// The evaluators of one parameter set over many points (`ModelAt`, `DerivativesAt`, which
/// form each incident angle's parts once and reuse them) give the per-point functions' values
/// bit for bit, in any order of points: here the angles and the channels interleave, so the
/// cached incidence changes at almost every point and stays at others.
#[test]
fn evaluators_over_many_points_match_the_per_point_functions_bit_for_bit() {
    let geoms: Vec<PointTerms> = test_geometries().into_iter().map(PointTerms::new).collect();
    let mut compared = 0usize;
    for spec in specs() {
        for params in test_params() {
            let mut model = ModelAt::new(spec, &params);
            let mut derivs = DerivativesAt::new(spec, &params);
            for (k, pt) in geoms.iter().enumerate() {
                for ch in [Channel::ALL[k % 5], Channel::ALL[(k + 2) % 5]] {
                    let lf = ln_f(spec, &params, ch, pt);
                    assert_eq!(
                        model.ln_f(ch, pt).to_bits(),
                        lf.to_bits(),
                        "{spec:?} {params} {ch:?}"
                    );
                    let a = derivs.at(ch, pt);
                    let b = ln_f_derivatives(spec, &params, ch, pt);
                    assert_eq!(a.ln_f.to_bits(), b.ln_f.to_bits());
                    assert_eq!(a.grad.map(f64::to_bits), b.grad.map(f64::to_bits));
                    assert_eq!(a.d_kappa2.to_bits(), b.d_kappa2.to_bits());
                    compared += 1;
                }
            }
        }
    }
    assert!(compared > 1000, "{compared}");
}

#[test]
fn jacobian_matches_finite_differences() {
    let geoms: Vec<PointTerms> = test_geometries().into_iter().map(PointTerms::new).collect();
    let mut checked = 0usize;
    let mut worst = (0.0f64, String::new());
    for spec in specs() {
        for params in test_params() {
            let scale = natural_scale(&params);
            for ch in Channel::ALL {
                for pt in &geoms {
                    let (lf, g) = ln_f_gradient(spec, &params, ch, pt);
                    assert_eq!(lf.to_bits(), ln_f(spec, &params, ch, pt).to_bits());
                    if !lf.is_finite() {
                        continue;
                    }
                    let fd = fd_gradient(spec, &params, ch, pt);
                    for i in 0..6 {
                        let at = || format!("{spec:?} {params} {ch} {pt:?} d/d{}", PARAM_NAMES[i]);
                        assert!(g[i].is_finite(), "{}: analytic {}", at(), g[i]);
                        assert!(fd[i].is_finite(), "{}: difference {}", at(), fd[i]);
                        // Compared as d ln f / d ln(scale), in ln f units.
                        let (a, b) = (g[i] * scale[i], fd[i] * scale[i]);
                        let allowed = JAC_RTOL * a.abs().max(b.abs()) + JAC_ATOL;
                        let ratio = (a - b).abs() / allowed;
                        // A NaN ratio is the worst there is (a comparison with it is false).
                        if ratio.is_nan() || ratio > worst.0 {
                            worst = (
                                ratio,
                                format!(
                                    "{spec:?} {params} {ch} {pt:?} d/d{}: analytic {a:e} fd {b:e}",
                                    PARAM_NAMES[i]
                                ),
                            );
                        }
                        checked += 1;
                    }
                }
            }
        }
    }
    eprintln!(
        "jacobian: {checked} derivatives, worst {:.3e} of tolerance: {}",
        worst.0, worst.1
    );
    assert!(
        worst.0 <= 1.0,
        "worst {:.3} of tolerance: {}",
        worst.0,
        worst.1
    );
    assert!(checked > 50_000, "{checked}");
}

/// d ln f / d kappa^2 (the solver's coordinate for kappa) against finite differences in
/// w = kappa^2, one-sided at w = 0, from kappa = 0 through tiny kappa to the upper bound.
#[test]
fn kappa_squared_derivative_matches_finite_differences() {
    let geoms: Vec<PointTerms> = test_geometries()
        .into_iter()
        .step_by(3)
        .map(PointTerms::new)
        .collect();
    let mut worst = (0.0f64, String::new());
    for spec in specs() {
        for n in [1.0005f64, 1.6, 3.0, 99.96] {
            let em1 = n * n - 1.0;
            // The scale of w on which the model changes: (|eps - 1| / 2n)^2.
            let w_scale = (em1 / (2.0 * n)).powi(2);
            for kappa in [0.0, 1e-12, 1e-9, 1e-6, 1e-3, 0.05, 5.0, 100.0] {
                let params = p([0.03, 2.0, 0.2, 2.0, n, kappa]);
                for ch in Channel::ALL {
                    for pt in &geoms {
                        let d = ln_f_derivatives(spec, &params, ch, pt);
                        if !d.ln_f.is_finite() {
                            continue;
                        }
                        assert!(d.d_kappa2.is_finite());
                        // The identity with the kappa derivative, away from 0.
                        if kappa > 0.0 {
                            let via_kappa = d.grad[KAPPA] / (2.0 * kappa);
                            assert!(
                                (via_kappa - d.d_kappa2).abs()
                                    <= 1e-6 * d.d_kappa2.abs() + 1e-300 / kappa,
                                "{via_kappa} {}",
                                d.d_kappa2
                            );
                        }
                        let at = |w: f64| {
                            let q = p([0.03, 2.0, 0.2, 2.0, n, w.max(0.0).sqrt()]);
                            ln_f(spec, &q, ch, pt)
                        };
                        let w = kappa * kappa;
                        let scale = w_scale.max(w);
                        let fd = if w > 2e-2 * scale {
                            let c = |h: f64| (at(w + h) - at(w - h)) / (2.0 * h);
                            ridders(c, 1e-2 * scale.min(w), 2)
                        } else {
                            // One-sided from w (near 0 the model is smooth only for w >= 0).
                            let f0 = at(w);
                            ridders(|h: f64| (at(w + h) - f0) / h, 1e-2 * scale, 1)
                        };
                        assert!(
                            fd.is_finite(),
                            "{spec:?} n={n} kappa={kappa} {ch} {pt:?}: difference {fd}"
                        );
                        let (a, b) = (d.d_kappa2 * scale, fd * scale);
                        let ratio = (a - b).abs() / (JAC_RTOL * a.abs().max(b.abs()) + JAC_ATOL);
                        if ratio.is_nan() || ratio > worst.0 {
                            worst = (
                                ratio,
                                format!(
                                    "{spec:?} n={n} kappa={kappa} {ch} {pt:?}: analytic {a:e} fd {b:e}"
                                ),
                            );
                        }
                    }
                }
            }
        }
    }
    eprintln!("kappa^2: worst {:.3e} of tolerance: {}", worst.0, worst.1);
    assert!(
        worst.0 <= 1.0,
        "worst {:.3} of tolerance: {}",
        worst.0,
        worst.1
    );
}

#[test]
fn jacobian_at_zeros_is_finite_and_one_sided() {
    let spec = ModelSpec::default();
    let pt = PointTerms::new(Geometry::from_degrees(40.0, 30.0, 0.0));
    let base = [0.03, 2.0, 0.2, 2.0, 1.6, 0.05];
    let with = |i: usize, v: f64| {
        let mut a = base;
        a[i] = v;
        Params::from_array(a)
    };
    // rho_s = 0 and rho_d = 0: the derivatives are the one-sided ones at the bound.
    for (i, params) in [(RHO_S, with(RHO_S, 0.0)), (RHO_D, with(RHO_D, 0.0))] {
        let (lf, g) = ln_f_gradient(spec, &params, Channel::Pp, &pt);
        assert!(lf.is_finite() && g.iter().all(|v| v.is_finite()), "{g:?}");
        let h = 1e-9;
        let mut a = params.to_array();
        a[i] = h;
        let fwd = (ln_f(spec, &Params::from_array(a), Channel::Pp, &pt) - lf) / h;
        assert!(
            (g[i] - fwd).abs() <= 1e-6 * fwd.abs(),
            "{} {} {fwd}",
            PARAM_NAMES[i],
            g[i]
        );
    }
    // rho_s = 0: s, q, n, kappa have no effect.
    let (_, g) = ln_f_gradient(spec, &with(RHO_S, 0.0), Channel::Pp, &pt);
    assert_eq!([g[S], g[Q], g[N], g[KAPPA]], [0.0; 4]);
    // n~ = 1: Q = 0, the specular term is off and only rho_d matters.
    let vacuum = Params::from_array([0.03, 2.0, 0.2, 2.0, 1.0, 0.0]);
    for ch in Channel::ALL {
        let d = ln_f_derivatives(spec, &vacuum, ch, &pt);
        assert!(d.ln_f.is_finite());
        assert_eq!(
            d.grad[RHO_S..].iter().map(|v| v.abs()).sum::<f64>(),
            0.0,
            "{ch} {d:?}"
        );
        assert_eq!(d.d_kappa2, 0.0);
        assert!(d.grad[RHO_D] > 0.0);
    }
    // In-plane sp: Q_sp = 0 exactly.
    let (_, g) = ln_f_gradient(spec, &with(N, 1.6), Channel::Sp, &pt);
    assert_eq!(g[RHO_S..].iter().map(|v| v.abs()).sum::<f64>(), 0.0);
    // Nothing at all: ln f = -inf, gradient zero, no NaN.
    let nothing = Params::from_array([0.0, 2.0, 0.2, 2.0, 1.0, 0.0]);
    let (lf, g) = ln_f_gradient(spec, &nothing, Channel::Ss, &pt);
    assert_eq!(lf, f64::NEG_INFINITY);
    assert_eq!(g, [0.0; 6]);
}

/// A problem of more than `PARALLEL_POINTS` points, evaluated in parallel chunks, gives the
/// per-point functions' values bit for bit: residuals, delta (`log_error`'s sum), the weighted
/// delta, `delta_and_cost`, and Jacobian rows equal to those of the same points in problems
/// small enough to run on one thread.
#[test]
fn a_large_problem_evaluated_in_chunks_gives_the_per_point_values() {
    let spec = thesis_rr();
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    let n = 2 * PARALLEL_POINTS + 123;
    let points: Vec<EvalPoint> = (0..n)
        .map(|k| {
            let ti = 5.0 + 80.0 * (k / 997) as f64 / (n / 997) as f64;
            let ts = -85.0 + 170.0 * (k % 997) as f64 / 996.0;
            let terms = PointTerms::new(Geometry::from_degrees(ti, ts, 30.0 * (k % 7) as f64));
            let channel = Channel::ALL[k % 5];
            let ln_x = ln_f(spec, &truth(), channel, &terms) + rng.random_range(-0.1..0.1);
            EvalPoint {
                terms,
                channel,
                ln_x,
            }
        })
        .collect();
    let at = nearby(&truth());
    let mut fp = FitProblem::new(spec, points.clone(), ParamSpace::default());
    let r = fp.residuals(&at);
    for (k, pt) in points.iter().enumerate() {
        let want = ln_f(spec, &at, pt.channel, &pt.terms) - pt.ln_x;
        assert_eq!(r[k].to_bits(), want.to_bits(), "residual {k}");
    }
    let delta = log_error(spec, &at, &points);
    assert_eq!(fp.delta(&at).to_bits(), delta.to_bits());
    let (d, c) = fp.delta_and_cost(&at);
    assert_eq!(
        (d.to_bits(), c.to_bits()),
        (delta.to_bits(), fp.cost(&at).to_bits())
    );

    let u = fp.to_internal(&at);
    let j = fp.jacobian_internal(&u);
    for first in [0, PARALLEL_POINTS - 5, n - 100] {
        let part = points[first..first + 100].to_vec();
        let small = FitProblem::new(spec, part, ParamSpace::default());
        let js = small.jacobian_internal(&u);
        for k in 0..100 {
            for c in 0..js.ncols() {
                assert_eq!(
                    j[(first + k, c)].to_bits(),
                    js[(k, c)].to_bits(),
                    "row {}",
                    first + k
                );
            }
        }
    }

    let w: Vec<f64> = (0..n).map(|k| 0.5 + (k % 3) as f64 * 0.5).collect();
    fp.weights = Some(w.clone().into());
    let mut sum = 0.0;
    for (k, pt) in points.iter().enumerate() {
        sum += w[k] * (ln_f(spec, &at, pt.channel, &pt.terms) - pt.ln_x).abs();
    }
    assert_eq!(fp.delta(&at).to_bits(), (sum / n as f64).to_bits());
    let r = fp.residuals(&at);
    for k in [0, PARALLEL_POINTS, n - 1] {
        let want =
            w[k].sqrt() * (ln_f(spec, &at, points[k].channel, &points[k].terms) - points[k].ln_x);
        assert_eq!(r[k].to_bits(), want.to_bits(), "weighted residual {k}");
    }
}

// ---------------------------------------------------------------------------------------------
// Levenberg-Marquardt on synthetic scenes

/// The in-plane grid of the brief: theta_i x theta_s -85..85 step 1 (degrees), noise-free.
fn scene(
    spec: ModelSpec,
    truth: &Params,
    channels: &[Channel],
    incident: &[f64],
) -> Vec<EvalPoint> {
    let mut points = Vec::new();
    for &ti in incident {
        for ts in -85..=85 {
            let terms = PointTerms::new(Geometry::from_degrees(ti, ts as f64, 0.0));
            for &channel in channels {
                let ln_x = ln_f(spec, truth, channel, &terms);
                assert!(ln_x.is_finite());
                points.push(EvalPoint {
                    terms,
                    channel,
                    ln_x,
                });
            }
        }
    }
    points
}

const INCIDENT: [f64; 4] = [20.0, 40.0, 60.0, 80.0];

fn thesis_rr() -> ModelSpec {
    ModelSpec {
        kind: ModelKind::Rr,
        convention: Convention::Thesis,
    }
}

/// The realistic truth of the brief.
fn truth() -> Params {
    p([0.03, 2.0, 0.2, 2.0, 1.6, 0.05])
}

/// A start within a few tens of percent of the truth (kappa twice too large).
fn nearby(t: &Params) -> Params {
    p([
        t.rho_d * 1.4,
        t.rho_s * 0.6,
        t.s * 1.3,
        t.q * 0.85,
        t.n * 1.1,
        t.kappa * 2.0,
    ])
}

/// Invariants of every outcome: finite, inside the space, fixed values kept bit for bit, a
/// trace with increasing times and finite deltas.
fn check_outcome(problem: &FitProblem, out: &LmOutcome, label: &str) {
    let a = out.params.to_array();
    for i in 0..6 {
        assert!(a[i].is_finite(), "{label}: {} not finite", PARAM_NAMES[i]);
        match problem.space.fixed[i] {
            Some(v) => assert_eq!(
                a[i].to_bits(),
                v.to_bits(),
                "{label}: fixed {}",
                PARAM_NAMES[i]
            ),
            None => assert!(
                a[i] >= problem.space.lo[i] && a[i] <= problem.space.hi[i],
                "{label}: {} = {} outside [{}, {}]",
                PARAM_NAMES[i],
                a[i],
                problem.space.lo[i],
                problem.space.hi[i]
            ),
        }
    }
    assert!(
        out.cost.is_finite() && out.log_error.is_finite(),
        "{label}: {out:?}"
    );
    assert!(!out.trace.is_empty(), "{label}");
    assert!(
        out.trace.windows(2).all(|w| w[0].0 <= w[1].0),
        "{label}: trace times"
    );
    assert!(
        out.trace
            .iter()
            .all(|(t, d)| t.is_finite() && d.is_finite()),
        "{label}"
    );
    // The last entry is the returned point (rejected trials never move it).
    let last = out.trace.last().map(|t| t.1);
    assert_eq!(
        last.map(f64::to_bits),
        Some(out.log_error.to_bits()),
        "{label}"
    );
    assert!(out.evaluations >= out.iterations, "{label}");
    eprintln!(
        "{label}: {:?} after {} iterations, {} evaluations, delta {:.3e} (start {:.3e}), {:.1} ms; {}",
        out.stop,
        out.iterations,
        out.evaluations,
        out.log_error,
        out.trace[0].1,
        1e3 * out.trace.last().map_or(0.0, |t| t.0),
        out.params
    );
}

/// Noise-free data are fitted to the rounding floor: delta far below 1e-6.
const RECOVERY_DELTA: f64 = 1e-6;
/// ... and every parameter comes back to within this relative error of the truth (measured:
/// 4e-11 or better, also at the stiff corners; the fit stops on a relative step of ~1e-10).
const RECOVERY_REL: f64 = 1e-6;

/// The fit returned to the truth: delta at the rounding floor, each parameter within
/// `RECOVERY_REL`.
fn assert_recovered(out: &LmOutcome, truth: &Params, label: &str) {
    assert!(
        out.log_error < RECOVERY_DELTA,
        "{label}: delta {}",
        out.log_error
    );
    let (a, b) = (out.params.to_array(), truth.to_array());
    for i in 0..6 {
        assert!(
            (a[i] - b[i]).abs() <= RECOVERY_REL * b[i],
            "{label}: {} {} vs {}",
            PARAM_NAMES[i],
            a[i],
            b[i]
        );
    }
}

fn recover(spec: ModelSpec, channels: &[Channel], label: &str) {
    let t = truth();
    let problem = FitProblem::new(
        spec,
        scene(spec, &t, channels, &INCIDENT),
        ParamSpace::default(),
    );
    let out = refine(&problem, nearby(&t), &LmConfig::default());
    check_outcome(&problem, &out, label);
    assert_eq!(out.stop, StopReason::Converged, "{label}");
    assert_recovered(&out, &t, label);
}

/// The Jacobian in the solver's coordinates (offset logs, kappa^2, a fixed q) against
/// differences of the residuals in those coordinates, one-sided on a bound. The first step is
/// fixed in u, so sets where ln f changes by O(1) within 1e-3 of a coordinate (rho_s = 0 under
/// a lobe of s = 1e-6, n~ within 1e-4 of 1) are left to the tests of the physical derivatives.
#[test]
fn internal_jacobian_matches_finite_differences() {
    use argmin::core::{Jacobian, Operator};
    let spec = thesis_rr();
    let t = truth();
    let points = scene(spec, &t, &[Channel::Pp, Channel::Ss], &[20.0, 60.0, 85.0]);
    let space = ParamSpace::default().with_fixed("q=2.2").unwrap();
    let problem = FitProblem::new(spec, points, space);
    let (ulo, uhi) = problem.internal_bounds();
    for params in [
        t,
        p([0.5, 900.0, 0.001, 2.2, 99.5, 99.0]),
        p([1e-5, 0.05, 5.0, 2.2, 1.05, 1e-3]),
        p([0.0, 2.0, 0.2, 2.2, 1.3, 0.0]),
        p([0.01, 0.0, 0.3, 2.2, 1.0, 0.05]),
        p([1.0, 1000.0, 10.0, 2.2, 100.0, 100.0]),
    ] {
        let u = problem.to_internal(&params);
        let j = problem.jacobian(&u).unwrap();
        assert_eq!(j.ncols(), 5);
        for c in 0..u.len() {
            // Residual vectors at the steps Ridders' tableau visits, formed once per column.
            // 1e-3 in log coordinates is a relative step of 1e-3 in x - lo + c.
            const H0: f64 = 1e-3;
            let r_at = |d: f64| {
                let mut v = u.clone();
                v[c] += d;
                problem.apply(&v).unwrap()
            };
            let r0 = r_at(0.0);
            let steps: Vec<f64> = (0..14).map(|l| H0 * 0.5f64.powi(l)).collect();
            let side = if u[c] - H0 < ulo[c] {
                1
            } else if u[c] + H0 > uhi[c] {
                -1
            } else {
                0
            };
            let plus: Vec<_> = steps.iter().map(|&h| r_at(h)).collect();
            let minus: Vec<_> = steps.iter().map(|&h| r_at(-h)).collect();
            let level = |h: f64| steps.iter().position(|&s| s == h).unwrap();
            let column: Vec<f64> = (0..r0.len())
                .map(|k| match side {
                    1 => ridders(|h| (plus[level(h)][k] - r0[k]) / h, H0, 1),
                    -1 => ridders(|h| (r0[k] - minus[level(h)][k]) / h, H0, 1),
                    _ => ridders(
                        |h| (plus[level(h)][k] - minus[level(h)][k]) / (2.0 * h),
                        H0,
                        2,
                    ),
                })
                .collect();
            let size = column.iter().fold(0.0f64, |m, v| m.max(v.abs()));
            for (k, fd) in column.iter().enumerate() {
                assert!(
                    (j[(k, c)] - fd).abs() <= JAC_RTOL * size + JAC_ATOL,
                    "{params} column {c} row {k}: {} vs {fd}",
                    j[(k, c)]
                );
            }
        }
    }
}

#[test]
fn recovers_known_parameters_pp() {
    recover(thesis_rr(), &[Channel::Pp], "pp");
}

#[test]
fn recovers_known_parameters_ss() {
    recover(thesis_rr(), &[Channel::Ss], "ss");
}

#[test]
fn recovers_known_parameters_joint_pp_ss_mueller() {
    let spec = ModelSpec {
        kind: ModelKind::Rr,
        convention: Convention::Mueller,
    };
    recover(spec, &[Channel::Pp, Channel::Ss], "joint pp+ss");
}

#[test]
fn recovers_known_parameters_classic_unpolarized() {
    let spec = ModelSpec {
        kind: ModelKind::Classic,
        convention: Convention::Thesis,
    };
    recover(spec, &[Channel::Unpolarized], "classic unpolarized");
}

/// A noise-free pp scene of `truth` fitted from `start`: it must come back to the truth.
fn stiff(truth: Params, start: Params, channel: Channel, label: &str) -> LmOutcome {
    let spec = thesis_rr();
    let problem = FitProblem::new(
        spec,
        scene(spec, &truth, &[channel], &INCIDENT),
        ParamSpace::default(),
    );
    let out = refine(&problem, start, &LmConfig::default());
    check_outcome(&problem, &out, label);
    assert!(out.log_error <= out.trace[0].1, "{label}");
    assert_recovered(&out, &truth, label);
    out
}

#[test]
fn stiff_narrow_lobe_cauchy() {
    // PNT 01014 NIR: s = 0.001 (a lobe far narrower than the 1 degree sampling), q = 1.5 on
    // its bound.
    let t = p([0.005, 0.651, 0.001, 1.5, 1.444, 0.021]);
    let out = stiff(
        t,
        p([0.007, 0.9, 0.002, 1.8, 1.5, 0.03]),
        Channel::Pp,
        "s = 0.001, q = 1.5",
    );
    assert_eq!(out.stop, StopReason::Converged);
}

#[test]
fn stiff_large_rho_s() {
    let t = p([0.108, 935.7, 0.421, 3.302, 1.679, 0.001]);
    let out = stiff(
        t,
        p([0.08, 500.0, 0.3, 3.0, 1.5, 0.01]),
        Channel::Pp,
        "rho_s = 935.7",
    );
    assert_eq!(out.stop, StopReason::Converged);
}

#[test]
fn stiff_conductor_at_upper_bounds() {
    let t = p([0.01, 5.0, 0.3, 3.0, 99.96, 100.0]);
    let out = stiff(
        t,
        p([0.02, 3.0, 0.25, 2.5, 50.0, 50.0]),
        Channel::Pp,
        "kappa = 100, n = 99.96",
    );
    assert_eq!(out.stop, StopReason::Converged);
}

#[test]
fn fixed_parameters_stay_fixed() {
    let spec = thesis_rr();
    let t = truth();
    // n at its true value, q at a wrong one: both must come back bit for bit.
    let space = ParamSpace::default().with_fixed("n=1.6,q=2.5").unwrap();
    let problem = FitProblem::new(spec, scene(spec, &t, &[Channel::Pp], &INCIDENT), space);
    let out = refine(&problem, nearby(&t), &LmConfig::default());
    check_outcome(&problem, &out, "fixed n, q");
    assert_eq!(out.params.n.to_bits(), 1.6f64.to_bits());
    assert_eq!(out.params.q.to_bits(), 2.5f64.to_bits());
    assert!(out.stop == StopReason::Converged, "{:?}", out.stop);
    // Nothing free: the start (clamped, fixed values applied) comes back, converged at once.
    let all = ParamSpace::default()
        .with_fixed("rho_d=0.03,rho_s=2,s=0.2,q=2,n=1.6,kappa=0.05")
        .unwrap();
    let problem = FitProblem::new(spec, scene(spec, &t, &[Channel::Pp], &INCIDENT), all);
    let out = refine(&problem, nearby(&t), &LmConfig::default());
    check_outcome(&problem, &out, "all fixed");
    assert_eq!(out.params, t);
    assert_eq!((out.stop, out.iterations), (StopReason::Converged, 0));
    assert!(out.log_error < 1e-15);
}

#[test]
fn bounds_are_never_violated() {
    // Boxes that exclude the truth in n (1.6 > 1.4) and s (0.2 < 0.25): the fit must end on
    // those bounds exactly, from any start.
    let spec = thesis_rr();
    let t = truth();
    let space = ParamSpace::default()
        .with_bounds("n=1:1.4,s=0.25:1,q=1.5:10")
        .unwrap();
    let problem = FitProblem::new(
        spec,
        scene(spec, &t, &[Channel::Pp], &INCIDENT),
        space.clone(),
    );
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    for k in 0..6 {
        let mut a = [0.0; 6];
        for (i, v) in a.iter_mut().enumerate() {
            *v = rng.random_range(space.lo[i]..=space.hi[i]);
        }
        let out = refine(&problem, Params::from_array(a), &LmConfig::default());
        check_outcome(&problem, &out, &format!("tight box, start {k}"));
    }
    let out = refine(&problem, nearby(&t), &LmConfig::default());
    check_outcome(&problem, &out, "tight box, nearby start");
    assert_eq!(out.params.n, 1.4);
    assert_eq!(out.params.s, 0.25);
    // A start outside the box is clamped into it.
    let out = refine(
        &problem,
        p([5.0, -1.0, 50.0, 0.0, 200.0, f64::NAN]),
        &LmConfig::default(),
    );
    check_outcome(&problem, &out, "start outside the box");
}

#[test]
fn random_starts_in_the_thesis_box_never_give_nan() {
    // The thesis seeds LM from uniform random guesses within the bounds: every one must end
    // finite, inside the box, with a reason.
    let spec = thesis_rr();
    let t = truth();
    let space = ParamSpace::default();
    let problem = FitProblem::new(
        spec,
        scene(spec, &t, &[Channel::Pp], &INCIDENT),
        space.clone(),
    );
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    let mut converged = 0;
    for k in 0..12 {
        let mut a = [0.0; 6];
        for (i, v) in a.iter_mut().enumerate() {
            *v = rng.random_range(space.lo[i]..=space.hi[i]);
        }
        let out = refine(
            &problem,
            Params::from_array(a),
            &LmConfig {
                max_iters: 100,
                ..LmConfig::default()
            },
        );
        check_outcome(&problem, &out, &format!("random start {k}"));
        converged += usize::from(out.log_error < RECOVERY_DELTA);
    }
    eprintln!("random starts: {converged} of 12 reach the global optimum");
}

#[test]
fn a_start_on_bounds_leaves_them() {
    // kappa = 0 (where d ln f / d kappa = 0), q = 1.5 and rho_d = 1 on their bounds; then n = 1
    // on its bound. (n = 1 and kappa = 0 together make Q = 0 at every point: no specular term
    // and no gradient for rho_s, s, q, n, kappa, a stationary point no local method leaves.)
    let spec = thesis_rr();
    let t = truth();
    let problem = FitProblem::new(
        spec,
        scene(spec, &t, &[Channel::Pp], &INCIDENT),
        ParamSpace::default(),
    );
    for (label, start) in [
        (
            "start on kappa, q, rho_d bounds",
            p([1.0, 2.5, 0.25, 1.5, 1.7, 0.0]),
        ),
        ("start on the n bound", p([0.02, 2.5, 0.25, 2.5, 1.0, 0.1])),
    ] {
        let out = refine(&problem, start, &LmConfig::default());
        check_outcome(&problem, &out, label);
        assert_eq!(out.stop, StopReason::Converged, "{label}");
        assert!(out.log_error < RECOVERY_DELTA, "{label}: {}", out.log_error);
    }
}

#[test]
fn a_start_where_the_model_vanishes_stalls_cleanly() {
    // rho_d = 0 and n~ = 1 (Q = 0): f = 0 everywhere, ln f = -inf. No NaN, a reason, no steps.
    let spec = thesis_rr();
    let t = truth();
    let problem = FitProblem::new(
        spec,
        scene(spec, &t, &[Channel::Pp], &INCIDENT),
        ParamSpace::default(),
    );
    let out = refine(
        &problem,
        p([0.0, 2.0, 0.2, 2.0, 1.0, 0.0]),
        &LmConfig::default(),
    );
    assert_eq!(out.stop, StopReason::Stalled);
    assert_eq!(out.iterations, 0);
    assert!(out.params.to_array().iter().all(|v| v.is_finite()));
    assert_eq!(out.cost, f64::INFINITY);
    assert_eq!(out.log_error, f64::INFINITY);
}

#[test]
fn the_iteration_limit_is_a_stop_reason() {
    let spec = thesis_rr();
    let t = truth();
    let problem = FitProblem::new(
        spec,
        scene(spec, &t, &[Channel::Pp], &INCIDENT),
        ParamSpace::default(),
    );
    let out = refine(
        &problem,
        nearby(&t),
        &LmConfig {
            max_iters: 2,
            ..LmConfig::default()
        },
    );
    check_outcome(&problem, &out, "2 iterations");
    assert_eq!((out.stop, out.iterations), (StopReason::MaxIterations, 2));
    assert_eq!(out.trace.len(), 3);
    assert!(out.trace[2].1 < out.trace[0].1);
}

// ---------------------------------------------------------------------------------------------
// Uncertainty

/// The scene with seeded log-normal noise of 2 % (sum of two uniforms: bounded, deterministic).
fn noisy(points: &mut [EvalPoint], seed: u64) {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    for pt in points {
        let z: f64 = rng.random_range(-1.0..1.0) + rng.random_range(-1.0..1.0);
        pt.ln_x += 0.02 * z;
    }
}

#[test]
fn uncertainty_of_a_noisy_fit() {
    let spec = thesis_rr();
    let t = truth();
    let mut points = scene(spec, &t, &[Channel::Pp], &INCIDENT);
    noisy(&mut points, 5);
    let problem = FitProblem::new(spec, points, ParamSpace::default());
    let out = refine(&problem, t, &LmConfig::default());
    check_outcome(&problem, &out, "noisy pp");
    assert_eq!(out.stop, StopReason::Converged);
    let u = uncertainty(&problem, &out.params);
    eprintln!(
        "noisy pp: stderr {:?}, cond {:.3e}, {:?}",
        u.stderr,
        u.condition_jtj,
        u.correlations.first()
    );
    let (a, b) = (out.params.to_array(), t.to_array());
    for i in 0..6 {
        let se = u.stderr[i].expect("every parameter is estimated");
        assert!(se.is_finite() && se > 0.0, "{}: {se}", PARAM_NAMES[i]);
        // The truth lies within a few standard errors of the estimate.
        assert!(
            (a[i] - b[i]).abs() < 5.0 * se,
            "{}: {} vs {} +- {se}",
            PARAM_NAMES[i],
            a[i],
            b[i]
        );
    }
    assert_eq!(u.correlations.len(), 15);
    assert!(
        u.correlations
            .windows(2)
            .all(|w| w[0].2.abs() >= w[1].2.abs())
    );
    assert!(u.correlations.iter().all(|c| c.0 < c.1 && c.2.abs() <= 1.0));
    assert!(u.condition_jtj.is_finite() && u.condition_jtj >= 1.0);
    assert!(u.unidentifiable.is_empty(), "{:?}", u.unidentifiable);
}

#[test]
fn uncertainty_treats_fixed_and_bound_parameters_as_fixed() {
    let spec = thesis_rr();
    let t = p([0.03, 2.0, 0.2, 2.0, 1.6, 0.0]);
    let mut points = scene(spec, &t, &[Channel::Pp], &INCIDENT);
    noisy(&mut points, 9);
    let space = ParamSpace::default().with_fixed("q=2").unwrap();
    let problem = FitProblem::new(spec, points, space);
    let u = uncertainty(&problem, &t);
    assert_eq!(u.stderr[Q], None, "fixed");
    assert_eq!(u.stderr[KAPPA], None, "at its lower bound");
    assert!(u.stderr[N].is_some_and(f64::is_finite));
    assert_eq!(u.correlations.len(), 6, "4 estimated parameters");
    assert!(
        u.correlations
            .iter()
            .all(|c| ![Q, KAPPA].contains(&c.0) && ![Q, KAPPA].contains(&c.1))
    );
    assert!(
        u.unidentifiable
            .iter()
            .any(|m| m.starts_with("kappa = 0 is at its lower bound")),
        "{:?}",
        u.unidentifiable
    );
}

#[test]
fn uncertainty_flags_what_the_data_cannot_separate() {
    // Only specular points (th = 0): D(0) = (q - 1) / (2 pi s^2), so rho_s, s and q enter only
    // through rho_s (q - 1) / s^2. J^T J is singular along two directions of (rho_s, s, q).
    let spec = thesis_rr();
    let t = truth();
    let mut points: Vec<EvalPoint> = (20..=80)
        .map(|ti| {
            let terms = PointTerms::new(Geometry::from_degrees(ti as f64, ti as f64, 0.0));
            EvalPoint {
                terms,
                channel: Channel::Pp,
                ln_x: ln_f(spec, &t, Channel::Pp, &terms),
            }
        })
        .collect();
    noisy(&mut points, 2);
    let problem = FitProblem::new(spec, points, ParamSpace::default());
    let u = uncertainty(&problem, &t);
    eprintln!(
        "specular only: {:?} {:?} cond {:e} {:#?}",
        u.stderr, u.correlations, u.condition_jtj, u.unidentifiable
    );
    assert_eq!(u.condition_jtj, f64::INFINITY);
    for i in [RHO_S, S, Q] {
        assert_eq!(u.stderr[i], Some(f64::INFINITY), "{}", PARAM_NAMES[i]);
    }
    let singular = u
        .unidentifiable
        .iter()
        .filter(|m| m.starts_with("the data do not constrain"))
        .count();
    assert_eq!(singular, 2, "{:?}", u.unidentifiable);
    assert!(
        u.unidentifiable
            .iter()
            .any(|m| m.contains("rho_s and s are strongly correlated")),
        "{:?}",
        u.unidentifiable
    );
    assert!(u.stderr[RHO_D].is_some_and(f64::is_finite));
}

#[test]
fn uncertainty_with_fewer_points_than_parameters() {
    let spec = thesis_rr();
    let t = truth();
    let points: Vec<EvalPoint> = scene(spec, &t, &[Channel::Pp], &[40.0])
        .into_iter()
        .step_by(60)
        .collect();
    assert_eq!(points.len(), 3);
    let problem = FitProblem::new(spec, points, ParamSpace::default());
    let u = uncertainty(&problem, &t);
    assert_eq!(u.stderr, [None; 6]);
    assert_eq!(u.condition_jtj, f64::INFINITY);
    assert!(
        u.unidentifiable
            .iter()
            .any(|m| m.starts_with("3 points for 6")),
        "{:?}",
        u.unidentifiable
    );
}

// ---------------------------------------------------------------------------------------------
// The smoothed absolute deviation of the polish

/// soft_l1's identities hold to rounding.
const SOFT_L1_TOL: f64 = 1e-12;
/// Central differences of a smooth function of one variable, step 1e-6 relative.
const SOFT_L1_FD_TOL: f64 = 1e-7;

#[test]
fn soft_l1_is_a_smoothed_absolute_value_with_its_derivative() {
    for eps in [1e-6, 1e-3, 0.02, 1.0] {
        for r in [-30.0, -1.0, -0.05, -1e-4, 0.0, 1e-9, 1e-4, 0.003, 0.5, 7.0] {
            let (rt, d) = soft_l1(r, eps);
            // 0.5 r~^2 = sqrt(r^2 + eps^2) - eps = r^2 / (sqrt(r^2 + eps^2) + eps), the sign
            // of r kept.
            let target = r * r / (r.hypot(eps) + eps);
            assert!(
                (0.5 * rt * rt - target).abs() <= SOFT_L1_TOL * target.max(1e-300) + 1e-300,
                "eps {eps} r {r}: {rt}"
            );
            assert!(rt * r >= 0.0, "eps {eps} r {r}: sign of {rt}");
            // Which tends to |r| for |r| >> eps.
            if r.abs() > 1e3 * eps {
                assert!((target - r.abs()).abs() <= 1.01 * eps, "eps {eps} r {r}");
            }
            let h = 1e-6 * r.abs().max(eps);
            let fd = (soft_l1(r + h, eps).0 - soft_l1(r - h, eps).0) / (2.0 * h);
            assert!(
                (d - fd).abs() <= SOFT_L1_FD_TOL * d.abs(),
                "eps {eps} r {r}: derivative {d}, central difference {fd}"
            );
            assert!(d.is_finite() && d > 0.0);
        }
        assert!((soft_l1(0.0, eps).1 - 1.0 / eps.sqrt()).abs() <= SOFT_L1_TOL / eps.sqrt());
    }
}

#[test]
fn least_squares_on_soft_l1_residuals_approaches_the_least_absolute_deviation() {
    // One outlier among flat data: the least-squares level is pulled towards it, the least
    // absolute deviation (the median) is not. Fit rho_d alone to diffuse-only data.
    let mut space = ParamSpace::default()
        .with_fixed("rho_s=0,s=0.2,q=2,n=1.5,kappa=0")
        .expect("fix");
    space.lo[RHO_D] = 0.0;
    let geoms: Vec<Geometry> = (0..41)
        .map(|k| Geometry::from_degrees(30.0, -80.0 + 4.0 * k as f64, 0.0))
        .collect();
    let spec = ModelSpec {
        kind: ModelKind::Rr,
        convention: Convention::Thesis,
    };
    let truth = p([0.05, 0.0, 0.2, 2.0, 1.5, 0.0]);
    let points: Vec<EvalPoint> = geoms
        .iter()
        .enumerate()
        .map(|(k, g)| {
            let terms = PointTerms::new(*g);
            let ln_x = ln_f(spec, &truth, Channel::Ss, &terms) + if k == 7 { 3.0 } else { 0.0 };
            EvalPoint {
                terms,
                channel: Channel::Ss,
                ln_x,
            }
        })
        .collect();
    let start = Params {
        rho_d: 0.2,
        ..truth
    };
    let l2 = FitProblem::new(spec, points.clone(), space.clone());
    let l1 = FitProblem {
        soft_l1: Some(1e-4),
        ..l2.clone()
    };
    let cfg = LmConfig::default();
    let a = refine(&l2, start, &cfg);
    let b = refine(&l1, start, &cfg);
    // Least squares: ln rho_d moves by 3 / 41 towards the outlier; soft L1 stays at the median.
    assert!(
        (a.params.rho_d.ln() - (0.05f64.ln() + 3.0 / 41.0)).abs() < 1e-6,
        "{:?}",
        a.params
    );
    assert!(
        (b.params.rho_d - 0.05).abs() < 1e-4 * 0.05,
        "{:?}",
        b.params
    );
    assert!(b.log_error < a.log_error);
}

// ---------------------------------------------------------------------------------------------
// The driver: tolerances and the best iterate

/// Outliers of +1 on every tenth point of a noisy scene: least squares is pulled towards
/// them, the mean absolute deviation much less.
fn with_outliers(points: &mut [EvalPoint], seed: u64) {
    noisy(points, seed);
    for pt in points.iter_mut().step_by(10) {
        pt.ln_x += 1.0;
    }
}

#[test]
fn the_best_iterate_is_the_least_delta_on_the_path() {
    // From the truth, least squares walks towards the outliers, so delta rises along the path:
    // the start is the best iterate, not the end.
    let spec = thesis_rr();
    let t = truth();
    let mut points = scene(spec, &t, &[Channel::Pp], &INCIDENT);
    with_outliers(&mut points, 3);
    let problem = FitProblem::new(spec, points, ParamSpace::default());
    let out = refine(&problem, t, &LmConfig::default());
    check_outcome(&problem, &out, "outliers");
    let least = out.trace.iter().map(|d| d.1).fold(f64::INFINITY, f64::min);
    assert!(
        least < out.log_error,
        "the path must dip below its end: {least} vs {}",
        out.log_error
    );
    let (best, d) = out.best_iterate;
    assert_eq!(d.to_bits(), problem.delta(&best).to_bits());
    assert!(
        (d - least).abs() <= 1e-12 * least,
        "best iterate {d} vs least on the path {least}"
    );
}

#[test]
fn each_tolerance_reaches_the_solver() {
    // A loose tolerance stops the solver early and says so; with all of them off it goes on.
    let spec = thesis_rr();
    let t = truth();
    let mut points = scene(spec, &t, &[Channel::Pp], &INCIDENT);
    noisy(&mut points, 7);
    let problem = FitProblem::new(spec, points, ParamSpace::default());
    let off = LmConfig {
        ftol: 0.0,
        xtol: 0.0,
        gtol: 0.0,
        ..LmConfig::default()
    };
    let full = refine(&problem, nearby(&t), &off);
    let loose = [
        ("ftol", LmConfig { ftol: 1e-1, ..off }),
        ("xtol", LmConfig { xtol: 1e-1, ..off }),
        ("gtol", LmConfig { gtol: 1e-1, ..off }),
    ];
    for (name, config) in loose {
        let out = refine(&problem, nearby(&t), &config);
        assert_eq!(out.stop, StopReason::Converged, "{name}");
        assert!(
            out.iterations < full.iterations,
            "{name}: {} iterations, {} with every tolerance off",
            out.iterations,
            full.iterations
        );
    }
    // NaN, negative and infinite tolerances count as off.
    for bad in [f64::NAN, -1.0, f64::INFINITY] {
        let out = refine(
            &problem,
            nearby(&t),
            &LmConfig {
                ftol: bad,
                xtol: bad,
                gtol: bad,
                ..off
            },
        );
        assert_eq!(
            (out.iterations, out.log_error.to_bits()),
            (full.iterations, full.log_error.to_bits()),
            "tolerance {bad}"
        );
    }
}

/// A coordinate map and its inverse agree to this relative error; the chain factor matches a
/// central difference of the inverse to this.
const COORD_TOL: f64 = 1e-12;
const CHAIN_TOL: f64 = 1e-7;

#[test]
fn each_coordinate_map_is_inverted_and_differentiated_with_a_lower_bound() {
    // Lower bounds away from 0, so that a slip in the bound's term shows.
    let maps = [
        (Coord::Linear, 1.0),
        (
            Coord::Log {
                lo: 0.3,
                offset: 1e-3,
            },
            1.0,
        ),
        (
            Coord::SquaredLog {
                lo: 0.2,
                offset: 1e-2,
            },
            2.0,
        ),
    ];
    for (map, power) in maps {
        for x in [0.35, 1.0, 4.0] {
            let u = map.to_internal(x);
            assert!(
                (map.to_physical(u) - x).abs() <= COORD_TOL * x,
                "{map:?} at {x}: {}",
                map.to_physical(u)
            );
            // dx/du (Log, Linear) or d(x^2)/du (SquaredLog) by a central difference.
            let h = 1e-5;
            let g = |u: f64| map.to_physical(u).powf(power);
            let fd = (g(u + h) - g(u - h)) / (2.0 * h);
            assert!(
                (map.chain(x) - fd).abs() <= CHAIN_TOL * fd.abs(),
                "{map:?} at {x}: chain {} against {fd}",
                map.chain(x)
            );
        }
    }
    // The bound itself maps to ln(offset), or ln(offset^2).
    let at_lo = Coord::SquaredLog {
        lo: 0.2,
        offset: 1e-2,
    }
    .to_internal(0.2);
    assert!((at_lo - (1e-4f64).ln()).abs() < COORD_TOL);
}

#[test]
fn the_cost_is_half_the_sum_of_squared_log_residuals() {
    let spec = thesis_rr();
    let t = truth();
    let mut points = scene(spec, &t, &[Channel::Pp, Channel::Ss], &INCIDENT);
    noisy(&mut points, 11);
    let problem = FitProblem::new(spec, points.clone(), ParamSpace::default());
    let at = nearby(&t);
    let by_hand: f64 = points
        .iter()
        .map(|pt| 0.5 * (ln_f(spec, &at, pt.channel, &pt.terms) - pt.ln_x).powi(2))
        .sum();
    let cost = problem.cost(&at);
    assert!(
        (cost - by_hand).abs() <= 1e-12 * by_hand,
        "{cost} against {by_hand}"
    );
    assert_eq!(problem.delta_and_cost(&at).1.to_bits(), cost.to_bits());
}

/// The trace's delta, from the solver's transformed residuals, against the weighted delta
/// from the model: relative (the soft-L1 inversion rounds).
const TRACE_DELTA_TOL: f64 = 1e-10;

#[test]
fn the_trace_inverts_the_soft_l1_transform_and_the_weights() {
    let spec = thesis_rr();
    let t = truth();
    let mut points = scene(spec, &t, &[Channel::Pp], &INCIDENT);
    with_outliers(&mut points, 13);
    let weights: Vec<f64> = (0..points.len())
        .map(|k| if k % 2 == 0 { 0.5 } else { 1.5 })
        .collect();
    for (soft_l1, weights) in [
        (Some(0.05), None),
        (None, Some(weights.clone())),
        (Some(0.05), Some(weights)),
    ] {
        let problem = FitProblem {
            soft_l1,
            weights: weights.map(Into::into),
            ..FitProblem::new(spec, points.clone(), ParamSpace::default())
        };
        let start = nearby(&t);
        let out = refine(&problem, start, &LmConfig::default());
        let label = format!(
            "soft_l1 {soft_l1:?}, weighted {}",
            problem.weights.is_some()
        );
        let (d, c) = problem.delta_and_cost(&start);
        assert_eq!(
            (d.to_bits(), c.to_bits()),
            (
                problem.delta(&start).to_bits(),
                problem.cost(&start).to_bits()
            ),
            "{label}"
        );
        for (got, at) in [
            (out.trace[0].1, start),
            (out.trace[out.trace.len() - 1].1, out.params),
        ] {
            let want = problem.delta(&at);
            assert!(
                (got - want).abs() <= TRACE_DELTA_TOL * want,
                "{label}: trace {got} against {want}"
            );
        }
    }
}

#[test]
fn a_space_built_by_hand_gets_sound_coordinates() {
    // ParamSpace's fields are public: a point box that is not marked fixed is no coordinate of
    // the solver, and a parameter without a finite lower bound moves linearly.
    let mut space = ParamSpace::default();
    (space.lo[N], space.hi[N]) = (1.5, 1.5);
    space.lo[RHO_D] = f64::NEG_INFINITY;
    let spec = thesis_rr();
    let t = p([0.03, 2.0, 0.2, 2.0, 1.5, 0.05]);
    let problem = FitProblem::new(spec, scene(spec, &t, &[Channel::Pp], &INCIDENT), space);
    assert!(!problem.is_free(N));
    assert_eq!(problem.free(), vec![RHO_D, RHO_S, S, Q, KAPPA]);
    assert_eq!(problem.coord(RHO_D), Coord::Linear);
    let out = refine(&problem, nearby(&t), &LmConfig::default());
    assert_eq!(out.params.n.to_bits(), 1.5f64.to_bits());
    assert_eq!(out.stop, StopReason::Converged);
    assert_recovered(&out, &t, "n on a point box");
}

#[test]
fn clamp_puts_a_non_finite_value_in_its_box_and_at_bound_sees_the_edges() {
    let mut space = ParamSpace::default();
    (space.lo[N], space.hi[N]) = (1.2, 9.2);
    (space.lo[RHO_D], space.hi[RHO_D]) = (f64::NEG_INFINITY, 0.4);
    (space.lo[S], space.hi[S]) = (0.01, f64::INFINITY);
    (space.lo[Q], space.hi[Q]) = (f64::NEG_INFINITY, f64::INFINITY);
    let spec = thesis_rr();
    let rho_s_mid = 0.5 * (space.lo[RHO_S] + space.hi[RHO_S]);
    let problem = FitProblem::new(spec, Vec::new(), space);
    let c = problem.clamp(&p([
        f64::NAN,
        f64::INFINITY,
        f64::NAN,
        f64::NAN,
        f64::NAN,
        0.1,
    ]));
    // The box centre where both bounds are finite, else the finite bound, else 0.
    assert_eq!(
        c.to_array()[..5],
        [0.4, rho_s_mid, 0.01, 0.0, 0.5 * (1.2 + 9.2)]
    );
    // Within 1e-9 of the box width of an edge counts as on it.
    let width = 9.2 - 1.2;
    for (x, on) in [
        (1.2, true),
        (9.2, true),
        (1.2 + 0.5e-9 * width, true),
        (9.2 - 0.5e-9 * width, true),
        (1.2 + 2e-9 * width, false),
        (9.2 - 2e-9 * width, false),
        (5.2, false),
    ] {
        assert_eq!(problem.at_bound(N, x), on, "n = {x}");
    }
    // An unbounded side: the tolerance is 1e-9 absolute.
    assert!(problem.at_bound(S, 0.01 + 0.5e-9));
    assert!(!problem.at_bound(S, 0.01 + 2e-9));
}

/// Both Jacobians of a transformed, weighted problem against central differences of its
/// residuals: relative to the largest entry of the row (steps of 1e-6 of each scale).
const TRANSFORMED_JAC_TOL: f64 = 1e-6;

#[test]
fn the_jacobians_carry_the_soft_l1_transform_and_the_weights() {
    use argmin::core::{Jacobian, Operator};
    let spec = thesis_rr();
    let t = truth();
    let mut points = scene(spec, &t, &[Channel::Pp, Channel::Ss], &[30.0, 60.0]);
    with_outliers(&mut points, 17);
    let weights: Vec<f64> = (0..points.len()).map(|k| 0.5 + (k % 3) as f64).collect();
    let problem = FitProblem {
        soft_l1: Some(0.05),
        weights: Some(weights.into()),
        ..FitProblem::new(spec, points, ParamSpace::default())
    };
    let at = nearby(&t);
    let scale = natural_scale(&at);
    let physical = problem.jacobian_physical(&at);
    let u = problem.to_internal(&at);
    let internal = problem.jacobian(&u).unwrap();
    let mut fd_physical = physical.clone();
    for i in 0..6 {
        let h = 1e-6 * scale[i];
        let shifted = |d: f64| {
            let mut a = at.to_array();
            a[i] += d;
            problem.residuals(&Params::from_array(a))
        };
        fd_physical.set_column(i, &((shifted(h) - shifted(-h)) / (2.0 * h)));
    }
    let mut fd_internal = internal.clone();
    for c in 0..u.len() {
        let shifted = |d: f64| {
            let mut v = u.clone();
            v[c] += d;
            problem.apply(&v).unwrap()
        };
        fd_internal.set_column(c, &((shifted(1e-6) - shifted(-1e-6)) / 2e-6));
    }
    for (name, j, fd) in [
        ("physical", &physical, &fd_physical),
        ("internal", &internal, &fd_internal),
    ] {
        for k in 0..j.nrows() {
            let row_max = fd.row(k).amax().max(1e-12);
            for c in 0..j.ncols() {
                assert!(
                    (j[(k, c)] - fd[(k, c)]).abs() <= TRANSFORMED_JAC_TOL * row_max,
                    "{name} ({k}, {c}): {} against {}",
                    j[(k, c)],
                    fd[(k, c)]
                );
            }
        }
    }
}
