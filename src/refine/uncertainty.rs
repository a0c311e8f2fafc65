//! Standard errors and correlations of a fit at its optimum, for the estimator the fit reports:
//! the least-absolute-deviation (LAD) estimate that minimizes delta = (1/N) sum w_k |r_k|,
//! r_k = ln f_k - ln x_k (thesis Eq. 29; w_k = 1 without weights).
//!
//! # Method: the LAD sandwich with the Siddiqui sparsity (Koenker 2005, chapter 3)
//!
//! With J the N x m Jacobian d r_k / d x_i of the m estimated parameters and W = diag(w_k),
//! the asymptotic covariance of the weighted median-regression estimate under errors with a
//! common density f is
//!
//! ```text
//! Cov = (s^2 / 4) H^-1 M H^-1,   H = J^T W J,   M = J^T W^2 J,   s = 1 / f(0),
//! ```
//!
//! (the score sum w_k sign(r_k) J_k has covariance M; the expected Hessian of sum w_k |r_k| is
//! 2 f(0) H). Without weights Cov = (s^2 / 4) (J^T J)^-1: least squares' s^2 (J^T J)^-1 with
//! s^2 / 4 in place of the residual variance; for Gaussian errors of deviation sigma,
//! s^2 / 4 = (pi / 2) sigma^2, so LAD standard errors are sqrt(pi / 2) = 1.25 times those of
//! least squares on the same data.
//!
//! The sparsity s = 1 / f(0) is Siddiqui's difference quotient of the residual quantiles,
//! s = (Q(1/2 + h) - Q(1/2 - h)) / (2 h), over the N - m residuals left when the m closest to
//! zero are set aside (a LAD fit passes through m points; Koenker's `summary.rq`, `se = "iid"`,
//! does the same), with the Hall-Sheather bandwidth at the median (`hall_sheather`). Quantiles
//! are unweighted: the weights say how much a point counts, not how noisy it is.
//!
//! Fixed parameters and parameters at a bound are not estimated (the thesis treats the latter
//! as unreliable); the pseudo-inverse of H is taken on the column-scaled sqrt(W) J, cut at
//! `PINV_RCOND`.

use nalgebra::{DMatrix, DVector};

use super::jacobian::ln_f_gradient;
use super::problem::FitProblem;
use crate::model::{PARAM_NAMES, Params};

/// Relative singular value below which J^T J counts as singular in a direction (the SVD of the
/// column-scaled J resolves singular values to ~1e-16 of the largest, so 1e-10 leaves them
/// accurate to 1e-6 relative; 1e-10 on J is a condition number of 1e20 for J^T J).
pub const PINV_RCOND: f64 = 1e-10;
/// |r| above which two parameters are reported as determined only in combination.
pub const CORRELATION_FLAG: f64 = 0.99;
/// Share of a singular direction above which a parameter is named in it.
const NULL_COMPONENT: f64 = 0.1;
/// z_(1 - alpha/2) of the Hall-Sheather bandwidth, alpha = 0.05 (Koenker's default).
pub const HALL_SHEATHER_Z: f64 = 1.959_963_984_540_054;

/// How the standard errors were formed.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum StderrMethod {
    /// s^2 (J^T J)^-1 with s^2 = sum r^2 / (N - p), as for least squares (rrfit before the LAD
    /// sandwich; what a report without the field was written with).
    #[default]
    LeastSquares,
    /// The LAD sandwich (s^2 / 4) H^-1 M H^-1 with the Siddiqui sparsity s (module docs).
    LadSandwich,
}

/// Uncertainty of a fit at its optimum, from the Jacobian of the physical parameters.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct Uncertainty {
    /// Standard errors, `PARAM_NAMES` order: `None` for fixed parameters, parameters at a
    /// bound (treated as fixed) and when there are fewer than m + 2 points for m estimated
    /// parameters; `Some(inf)` for a parameter along a direction the data do not constrain.
    pub stderr: [Option<f64>; 6],
    /// Correlations (i, j, r) of the estimated parameters, i < j, sorted by |r| descending.
    pub correlations: Vec<(usize, usize, f64)>,
    /// Condition number of the column-equilibrated J^T W J (unit-free; inf when singular to
    /// `PINV_RCOND`, 1 with nothing estimated).
    pub condition_jtj: f64,
    /// Plain-language warnings: strongly correlated pairs, unconstrained directions,
    /// parameters at a bound.
    pub unidentifiable: Vec<String>,
    /// Always `StderrMethod::LadSandwich`.
    pub method: StderrMethod,
    /// The sparsity s = 1 / f(0) of the residuals (`sparsity`); None where not formed.
    pub sparsity: Option<f64>,
}

/// The Hall-Sheather bandwidth at the median for n residuals (Koenker 2005, chapter 3, at
/// tau = 1/2): h = n^(-1/3) z^(2/3) (1.5 phi(0)^2)^(1/3) with phi(0)^2 = 1 / (2 pi), z =
/// `HALL_SHEATHER_Z`; 0.97 n^(-1/3), held below 1/2 so that 1/2 +- h stay quantiles.
pub fn hall_sheather(n: usize) -> f64 {
    let core = (1.5 / (2.0 * std::f64::consts::PI)).cbrt();
    let h = (n as f64).powf(-1.0 / 3.0) * HALL_SHEATHER_Z.powf(2.0 / 3.0) * core;
    h.min(0.49)
}

/// The empirical quantile of sorted values at probability t (linear between order
/// statistics, R's type 7).
fn quantile(sorted: &[f64], t: f64) -> f64 {
    let pos = t.clamp(0.0, 1.0) * (sorted.len() - 1) as f64;
    let (lo, frac) = (pos.floor() as usize, pos.fract());
    let hi = (lo + 1).min(sorted.len() - 1);
    sorted[lo] + frac * (sorted[hi] - sorted[lo])
}

/// The sparsity s = 1 / f(0) of residuals r of a LAD fit of m parameters: Siddiqui's
/// difference quotient at the median over the residuals less the m closest to zero, with the
/// Hall-Sheather bandwidth. None with fewer than two residuals left or a non-finite one.
pub fn sparsity(r: &[f64], m: usize) -> Option<f64> {
    if r.iter().any(|v| !v.is_finite()) {
        return None;
    }
    let mut by_size = r.to_vec();
    by_size.sort_by(|a, b| a.abs().total_cmp(&b.abs()));
    let mut rest = by_size.split_off(m.min(by_size.len()));
    if rest.len() < 2 {
        return None;
    }
    rest.sort_by(f64::total_cmp);
    let h = hall_sheather(rest.len());
    Some((quantile(&rest, 0.5 + h) - quantile(&rest, 0.5 - h)) / (2.0 * h))
}

/// The free parameters that are estimated (not at a bound), and a warning for each at one.
fn estimated_parameters(problem: &FitProblem, a: &[f64; 6]) -> (Vec<usize>, Vec<String>) {
    let mut messages = Vec::new();
    let mut estimated = Vec::new();
    for i in problem.free() {
        if problem.at_bound(i, a[i]) {
            let (lo, hi) = (problem.space.lo[i], problem.space.hi[i]);
            let which = if (a[i] - lo).abs() <= (hi - a[i]).abs() {
                "lower"
            } else {
                "upper"
            };
            messages.push(format!(
                "{} = {} is at its {which} bound: treated as fixed, its uncertainty is not estimated",
                PARAM_NAMES[i], a[i]
            ));
        } else {
            estimated.push(i);
        }
    }
    (estimated, messages)
}

/// The model residuals r_k = ln f_k - ln x_k (no soft-L1 transform, no weights) and
/// d r_k / d x_i of all six physical parameters (N x 6).
fn model_linearization(problem: &FitProblem, p: &Params) -> (Vec<f64>, DMatrix<f64>) {
    let mut r = Vec::with_capacity(problem.points.len());
    let mut j = DMatrix::zeros(problem.points.len(), 6);
    for (k, pt) in problem.points.iter().enumerate() {
        let (ln_f, g) = ln_f_gradient(problem.spec, p, pt.channel, &pt.terms);
        r.push(ln_f - pt.ln_x);
        for (i, gi) in g.iter().enumerate() {
            j[(k, i)] = *gi;
        }
    }
    (r, j)
}

/// The pseudo-inverse of H = J^T W J and its diagnostics, in column-scaled coordinates.
struct ScaledInverse {
    /// H^+ of the column-scaled sqrt(W) J.
    h_pinv: DMatrix<f64>,
    /// The column norms of sqrt(W) J (the scaling).
    col_norm: Vec<f64>,
    /// Estimated parameters that lie along a direction H^+ cuts off.
    unconstrained: Vec<bool>,
    condition: f64,
}

/// H^+ from the SVD of the column-scaled sqrt(W) J (rows `root_w[k]` J_k of the estimated
/// columns), with a warning for each direction cut at `PINV_RCOND`.
fn scaled_inverse(
    j: &DMatrix<f64>,
    root_w: &[f64],
    estimated: &[usize],
    messages: &mut Vec<String>,
) -> ScaledInverse {
    let m = estimated.len();
    // At least m rows (zero rows leave J^T J unchanged) so the SVD has all m directions.
    let mut js = DMatrix::zeros(j.nrows().max(m), m);
    let mut col_norm = vec![0.0; m];
    for (c, &i) in estimated.iter().enumerate() {
        col_norm[c] = j
            .column(i)
            .iter()
            .zip(root_w)
            .map(|(v, w)| (v * w).powi(2))
            .sum::<f64>()
            .sqrt();
        if col_norm[c] > 0.0 {
            for k in 0..j.nrows() {
                js[(k, c)] = root_w[k] * j[(k, i)] / col_norm[c];
            }
        }
    }
    let (sigma, v) = match js.try_svd(false, true, f64::EPSILON, 10_000) {
        Some(svd) => (
            svd.singular_values,
            svd.v_t
                .map(|vt| vt.transpose())
                .unwrap_or_else(|| DMatrix::identity(m, m)),
        ),
        None => (DVector::zeros(m), DMatrix::identity(m, m)),
    };
    let s_max = sigma.iter().cloned().fold(0.0, f64::max);
    let s_min = sigma.iter().cloned().fold(f64::INFINITY, f64::min);
    let cut = s_max * PINV_RCOND;
    // Singular (as the pseudo-inverse treats it): inf, not the rounding noise of s_min.
    let condition = if s_min > cut {
        (s_max / s_min).powi(2)
    } else {
        f64::INFINITY
    };
    let mut h_pinv = DMatrix::zeros(m, m);
    let mut unconstrained = vec![false; m];
    for k in 0..m {
        let s = sigma[k];
        let vk = v.column(k);
        if s > cut && s > 0.0 {
            h_pinv += vk * vk.transpose() / (s * s);
        } else {
            let names: Vec<String> = (0..m)
                .filter(|&c| vk[c].abs() >= NULL_COMPONENT)
                .map(|c| {
                    unconstrained[c] = true;
                    format!("{} ({:+.2})", PARAM_NAMES[estimated[c]], vk[c])
                })
                .collect();
            messages.push(format!(
                "the data do not constrain the combination {}: J^T J is singular in that direction",
                names.join(", ")
            ));
        }
    }
    ScaledInverse {
        h_pinv,
        col_norm,
        unconstrained,
        condition,
    }
}

/// The sandwich H^+ M H^+ in the scaled coordinates of `inv`, M = J^T W^2 J; equal to H^+ where
/// every weight is 1.
fn sandwich(
    inv: &ScaledInverse,
    j: &DMatrix<f64>,
    weights: Option<&[f64]>,
    estimated: &[usize],
) -> DMatrix<f64> {
    let Some(w) = weights else {
        return inv.h_pinv.clone();
    };
    let m = estimated.len();
    let mut meat = DMatrix::zeros(m, m);
    let mut row = DVector::zeros(m);
    for k in 0..j.nrows() {
        for (c, &i) in estimated.iter().enumerate() {
            row[c] = if inv.col_norm[c] > 0.0 {
                w[k] * j[(k, i)] / inv.col_norm[c]
            } else {
                0.0
            };
        }
        meat += &row * row.transpose();
    }
    &inv.h_pinv * meat * &inv.h_pinv
}

/// Correlations (i, j, r) of the estimated parameters from a covariance, |r| descending.
fn correlations(cov: &DMatrix<f64>, estimated: &[usize]) -> Vec<(usize, usize, f64)> {
    let m = estimated.len();
    let mut out = Vec::new();
    for a in 0..m {
        for b in a + 1..m {
            let (va, vb) = (cov[(a, a)], cov[(b, b)]);
            if va > 0.0 && vb > 0.0 {
                let r = (cov[(a, b)] / (va * vb).sqrt()).clamp(-1.0, 1.0);
                out.push((estimated[a], estimated[b], r));
            }
        }
    }
    out.sort_by(|x, y| y.2.abs().total_cmp(&x.2.abs()));
    out
}

/// Standard errors and correlations of the LAD estimate at `params` (module docs): the
/// sandwich over the free parameters not at a bound, with the sparsity of the residuals.
/// The problem's soft-L1 transform is not used (the reported estimate minimizes |r| itself);
/// its weights are.
pub fn uncertainty(problem: &FitProblem, params: &Params) -> Uncertainty {
    let p = problem.clamp(params);
    let (estimated, mut messages) = estimated_parameters(problem, &p.to_array());
    let mut out = Uncertainty {
        stderr: [None; 6],
        correlations: Vec::new(),
        condition_jtj: 1.0,
        unidentifiable: Vec::new(),
        method: StderrMethod::LadSandwich,
        sparsity: None,
    };
    let m = estimated.len();
    if m == 0 {
        out.unidentifiable = messages;
        return out;
    }
    let (r, j) = model_linearization(problem, &p);
    let weights = problem.weights.as_deref();
    let root_w: Vec<f64> = (0..r.len())
        .map(|k| weights.map_or(1.0, |w| w[k].sqrt()))
        .collect();
    let inv = scaled_inverse(&j, &root_w, &estimated, &mut messages);
    out.condition_jtj = inv.condition;
    let cov = sandwich(&inv, &j, weights, &estimated);
    let n_pts = r.len();
    // None below m + 2 points (`sparsity` needs two residuals besides the m set aside).
    out.sparsity = sparsity(&r, m);
    if n_pts < m + 2 {
        messages.push(format!(
            "{n_pts} points for {m} estimated parameters: no standard errors (at least {} needed)",
            m + 2
        ));
    } else if out.sparsity.is_none() {
        messages.push("the model is not finite at every point: no standard errors".to_string());
    }
    if let Some(s) = out.sparsity {
        for (c, &i) in estimated.iter().enumerate() {
            out.stderr[i] = Some(if inv.unconstrained[c] || inv.col_norm[c] == 0.0 {
                f64::INFINITY
            } else {
                0.5 * s * cov[(c, c)].sqrt() / inv.col_norm[c]
            });
        }
    }
    // Correlations do not depend on the sparsity or on the column scaling.
    out.correlations = correlations(&cov, &estimated);
    for &(a, b, rho) in &out.correlations {
        if rho.abs() > CORRELATION_FLAG {
            messages.push(format!(
                "{} and {} are strongly correlated (r = {rho:.3}): only their combination is constrained",
                PARAM_NAMES[a], PARAM_NAMES[b]
            ));
        }
    }
    out.unidentifiable = messages;
    out
}

#[cfg(test)]
mod tests {
    use std::sync::Arc;

    use super::*;
    use crate::model::params::{Q, RHO_D};
    use crate::model::{Channel, ModelSpec, ParamSpace};
    use crate::synth::{SynthSpec, eval_points, generate};

    /// Relative agreement of the sandwich with its explicit form (rounding of two routes to
    /// the same 6 x 6 inverse of a matrix of condition ~1e3).
    const SANDWICH_TOL: f64 = 1e-8;

    /// The logistic distribution's quantiles at (k - 1/2) / n: a sample with sparsity exactly
    /// 1 / f(0) = 4 and a smooth density at 0 (the Siddiqui quotient's bias there is
    /// ln((1/2 + h) / (1/2 - h)) / h - 4, 0.8 % at n = 2001).
    fn logistic_sample(n: usize) -> Vec<f64> {
        (0..n)
            .map(|k| {
                let u = (k as f64 + 0.5) / n as f64;
                (u / (1.0 - u)).ln()
            })
            .collect()
    }

    /// Agreement of a bandwidth with the same formula evaluated in Python (f64 rounding of a
    /// few powers).
    const BANDWIDTH_TOL: f64 = 1e-14;

    #[test]
    fn the_hall_sheather_bandwidth_is_koenkers_at_the_median() {
        // n^(-1/3) z^(2/3) (1.5 phi(0)^2)^(1/3) with z = qnorm(0.975), from Python's
        // statistics.NormalDist; n = 1 is capped at 0.49, n = 8 (0.4858) is not.
        for (n, want) in [
            (8, 0.485_779_513_102_589_2),
            (10, 0.450_957_752_722_966_1),
            (100, 0.209_316_046_947_003_26),
            (2001, 0.077_099_843_179_569_33),
        ] {
            let h = hall_sheather(n);
            assert!(
                (h / want - 1.0).abs() < BANDWIDTH_TOL,
                "n = {n}: {h} vs {want}"
            );
        }
        assert_eq!(hall_sheather(1), 0.49);
    }

    #[test]
    fn quantiles_are_linear_between_order_statistics() {
        // R's type 7 (its default) by hand: sorted (-5, -1, 1.5, 2.6, 3, 4, 9), position
        // 6 t, e.g. t = 0.25 -> -1 + 0.5 (1.5 + 1) = 0.25, t = 0.9 -> 4 + 0.4 (9 - 4) = 6.
        let sorted = [-5.0, -1.0, 1.5, 2.6, 3.0, 4.0, 9.0];
        for (t, want) in [
            (0.0, -5.0),
            (0.1, -2.6),
            (0.25, 0.25),
            (0.5, 2.6),
            (0.9, 6.0),
            (1.0, 9.0),
            (-0.5, -5.0),
            (1.5, 9.0),
        ] {
            let q = quantile(&sorted, t);
            assert!((q - want).abs() < 1e-12, "t = {t}: {q} vs {want}");
        }
        assert_eq!(quantile(&[7.0], 0.5), 7.0);
    }

    #[test]
    fn sparsity_of_a_known_density() {
        let r = logistic_sample(2001);
        let s = sparsity(&r, 0).expect("a sparsity");
        assert!((s / 4.0 - 1.0).abs() < 0.02, "{s}");
        // The m residuals closest to zero are set aside: m exact zeros change nothing.
        let mut with_zeros = r.clone();
        with_zeros.extend([0.0; 6]);
        assert_eq!(sparsity(&with_zeros, 6), Some(s));
        assert_eq!(sparsity(&[0.1, f64::NAN, 0.2], 0), None);
        assert_eq!(sparsity(&[0.1, 0.2], 1), None, "one residual left");
        // Two left: h = 0.49, (Q(0.99) - Q(0.01)) / 0.98 = (0.199 - 0.101) / 0.98 = 0.1.
        let two = sparsity(&[0.1, 0.0, 0.2], 1).expect("two residuals left");
        assert!((two - 0.1).abs() < 1e-12, "{two}");
    }

    fn problem(weights: Option<Vec<f64>>) -> (FitProblem, Params) {
        let truth = Params {
            rho_d: 0.05,
            rho_s: 2.0,
            s: 0.15,
            q: 2.5,
            n: 1.6,
            kappa: 0.05,
        };
        let spec = SynthSpec {
            material: "synthetic".into(),
            wavelength_um: 1.0,
            params: truth,
            model: ModelSpec::default(),
            theta_i_deg: vec![20.0, 60.0],
            theta_s_deg: (-80..=85).step_by(3).map(f64::from).collect(),
            channels: vec![Channel::Pp],
            noise: 0.05,
            floor: 1e-6,
            seed: 7,
        };
        let points = eval_points(&generate(&spec).expect("rows"));
        let mut fp = FitProblem::new(spec.model, points, ParamSpace::default());
        fp.weights = weights.map(Arc::from);
        (fp, truth)
    }

    #[test]
    fn a_parameter_at_a_bound_is_named_with_the_bound_it_is_at() {
        // q's bounds 5:6 put its lower bound far from 0 (nearer its upper bound than to 0);
        // rho_d sits on its upper bound 1.
        let (mut fp, truth) = problem(None);
        fp.space = ParamSpace::default().with_bounds("q=5:6").expect("bounds");
        let p = Params {
            q: 5.0,
            rho_d: 1.0,
            ..truth
        };
        let u = uncertainty(&fp, &p);
        for (i, message) in [
            (Q, "q = 5 is at its lower bound"),
            (RHO_D, "rho_d = 1 is at its upper bound"),
        ] {
            assert_eq!(u.stderr[i], None, "{}", PARAM_NAMES[i]);
            assert!(
                u.unidentifiable.iter().any(|m| m.starts_with(message)),
                "{message}: {:?}",
                u.unidentifiable
            );
        }
    }

    /// `fp` without its weights and soft-L1 transform: the model residuals and their J.
    fn plain(fp: &FitProblem) -> FitProblem {
        FitProblem {
            weights: None,
            soft_l1: None,
            ..fp.clone()
        }
    }

    /// (s^2 / 4) H^-1 M H^-1 by explicit inverses, from the unweighted problem's Jacobian.
    fn explicit_stderr(fp: &FitProblem, p: &Params, w: &[f64]) -> ([f64; 6], DMatrix<f64>) {
        let plain = plain(fp);
        let j = plain.jacobian_physical(p);
        let r = plain.residuals(p);
        let s = sparsity(r.as_slice(), 6).expect("a sparsity");
        let wm = DMatrix::from_diagonal(&DVector::from_column_slice(w));
        let h = j.transpose() * &wm * &j;
        let m = j.transpose() * &wm * &wm * &j;
        let hi = h.try_inverse().expect("H is regular");
        let cov = &hi * m * &hi * (s * s / 4.0);
        let se = std::array::from_fn(|i| cov[(i, i)].sqrt());
        (se, cov)
    }

    /// The condition number of J^T W J after its columns are scaled to unit diagonal, by an
    /// SVD of the explicitly formed matrix (its eigenvalues).
    fn equilibrated_condition(fp: &FitProblem, p: &Params, w: &[f64]) -> f64 {
        let j = plain(fp).jacobian_physical(p);
        let wm = DMatrix::from_diagonal(&DVector::from_column_slice(w));
        let h = j.transpose() * &wm * &j;
        let d = DMatrix::from_fn(6, 6, |a, b| h[(a, b)] / (h[(a, a)] * h[(b, b)]).sqrt());
        let sv = d.singular_values();
        sv.max() / sv.min()
    }

    #[test]
    fn a_column_of_zeros_is_an_unconstrained_direction() {
        // rho_d's column [3, 4, 0] (norm 5) and rho_s's column of zeros: the scaled J has
        // singular values 1 and 0, so H^+ = e_1 e_1^T, rho_s alone is unconstrained, and the
        // condition is infinite; nothing divides by the zero norm.
        let j = DMatrix::from_row_slice(3, 2, &[3.0, 0.0, 4.0, 0.0, 0.0, 0.0]);
        let mut messages = Vec::new();
        let inv = scaled_inverse(&j, &[1.0; 3], &[0, 1], &mut messages);
        assert_eq!(inv.col_norm, vec![5.0, 0.0]);
        assert_eq!(inv.unconstrained, vec![false, true]);
        assert_eq!(inv.condition, f64::INFINITY);
        assert!((inv.h_pinv[(0, 0)] - 1.0).abs() < 1e-15, "{}", inv.h_pinv);
        assert_eq!(inv.h_pinv.iter().filter(|v| **v != 0.0).count(), 1);
        assert_eq!(messages.len(), 1, "{messages:?}");
        assert!(messages[0].contains("rho_s (+1.00)"), "{messages:?}");
        // The weighted meat leaves the zero column at 0 as well.
        let cov = sandwich(&inv, &j, Some(&[1.0, 2.0, 3.0]), &[0, 1]);
        // (3^2 + 2^2 4^2) / 5^2 = 73 / 25, in the scaled coordinate of rho_d.
        assert!((cov[(0, 0)] - 73.0 / 25.0).abs() < 1e-13, "{cov}");
        assert_eq!([cov[(0, 1)], cov[(1, 0)], cov[(1, 1)]], [0.0; 3]);
        assert_eq!(correlations(&cov, &[0, 1]), vec![], "rho_s has no variance");
        let swapped = DMatrix::from_fn(2, 2, |a, b| cov[(1 - a, 1 - b)]);
        assert_eq!(
            correlations(&swapped, &[1, 0]),
            vec![],
            "nor when it comes first"
        );
        // A J of zeros: singular in every direction, never a 0 / 0 condition.
        let zeros = scaled_inverse(&DMatrix::zeros(3, 2), &[1.0; 3], &[0, 1], &mut messages);
        assert_eq!(zeros.condition, f64::INFINITY);
        assert_eq!(zeros.unconstrained, vec![true, true]);
    }

    #[test]
    fn standard_errors_need_two_points_more_than_parameters() {
        // Six estimated parameters: 8 points give standard errors, 7 give a message instead.
        let (fp, p) = problem(None);
        let first = |n: usize| FitProblem::new(fp.spec, fp.points[..n].to_vec(), fp.space.clone());
        let u = uncertainty(&first(8), &p);
        assert!(u.stderr.iter().all(Option::is_some), "{:?}", u.stderr);
        assert!(u.unidentifiable.iter().all(|m| !m.contains("points for")));
        let u = uncertainty(&first(7), &p);
        assert_eq!(u.stderr, [None; 6]);
        assert!(
            u.unidentifiable.iter().any(|m| m
                == "7 points for 6 estimated parameters: no standard errors (at least 8 needed)"),
            "{:?}",
            u.unidentifiable
        );
    }

    #[test]
    fn the_weighted_sandwich_is_its_explicit_form() {
        let n = problem(None).0.points.len();
        // Weights of mean 1 that differ between the two incidence groups and within them.
        let w: Vec<f64> = (0..n)
            .map(|k| if k < n / 2 { 0.5 } else { 1.5 } * (1.0 + 0.3 * (k as f64).sin()))
            .collect();
        let (fp, p) = problem(Some(w.clone()));
        let u = uncertainty(&fp, &p);
        let (se, cov) = explicit_stderr(&fp, &p, &w);
        for i in 0..6 {
            let got = u.stderr[i].expect("estimated");
            assert!(
                (got / se[i] - 1.0).abs() < SANDWICH_TOL,
                "{}: {got} vs {}",
                PARAM_NAMES[i],
                se[i]
            );
        }
        for &(a, b, r) in &u.correlations {
            let expect = cov[(a, b)] / (cov[(a, a)] * cov[(b, b)]).sqrt();
            assert!(
                (r - expect).abs() < SANDWICH_TOL,
                "r({a}, {b}) {r} vs {expect}"
            );
        }
        let cond = equilibrated_condition(&fp, &p, &w);
        assert!(
            (u.condition_jtj / cond - 1.0).abs() < SANDWICH_TOL,
            "condition {} vs {cond}",
            u.condition_jtj
        );
        // The weights change the answer (so the test sees them), and their scale does not.
        let plain = uncertainty(&problem(None).0, &p);
        assert!((plain.stderr[0].unwrap() / se[0] - 1.0).abs() > 1e-3);
        let doubled: Vec<f64> = w.iter().map(|v| 2.0 * v).collect();
        let scaled = uncertainty(&problem(Some(doubled)).0, &p);
        for (name, (a, b)) in PARAM_NAMES.iter().zip(scaled.stderr.iter().zip(u.stderr)) {
            let (a, b) = (a.expect("estimated"), b.expect("estimated"));
            assert!((a / b - 1.0).abs() < SANDWICH_TOL, "{name}");
        }
    }

    #[test]
    fn unweighted_errors_are_the_sparsity_over_two_times_those_of_j() {
        let (fp, p) = problem(None);
        let u = uncertainty(&fp, &p);
        let (se, _) = explicit_stderr(&fp, &p, &vec![1.0; fp.points.len()]);
        assert_eq!(u.method, StderrMethod::LadSandwich);
        for i in 0..6 {
            let got = u.stderr[i].expect("estimated");
            assert!(
                (got / se[i] - 1.0).abs() < SANDWICH_TOL,
                "{}",
                PARAM_NAMES[i]
            );
        }
    }
}
