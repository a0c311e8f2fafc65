//! The Priest-Germer polarimetric facet model (MODEL.md; NIST SCATMECH's `Facet_BRDF_Model`
//! without shadowing): specular reflection from facets whose normal is the half vector, with
//! the Fresnel amplitudes at the local incidence angle beta (cos beta = cos td) and the
//! rotations between the global s/p bases and the facet's.
//!
//!   f_ab = rho_s D(th) |T_ab|^2 / (4 cos ti cos ts) + c_d rho_d / pi,
//!   T_ab = k_s r_s(beta) + k_p r_p(beta),
//!
//! with k_s = (e_out . s_f)(s_f . e_in) and k_p = (e_out . p_f,out)(p_f,in . e_in) real
//! coefficients of the geometry alone (`facet_coefficients`, formed once per point in f64,
//! `PointTerms::facet`). The amplitudes are written free of cancellation,
//! r_s = (eps - 1) rs~, rs~ = -1 / (cos + A)^2 and r_p = (eps - 1) rp~,
//! rp~ = ((eps - 1) cos^2 + cos 2 beta) / (eps cos + A)^2, A = sqrt(eps - sin^2 beta), so that
//! ln|T_ab|^2 = ln|eps - 1|^2 + ln|k_s rs~ + k_p rp~|^2 does not cancel for n~ near 1 and
//! never forms (eps + 1) cos^2 - 1 in f32 near beta = 45 degrees (cos 2 beta comes from f64).
//! The sum itself is written as
//!   k_s rs~ + k_p rp~ = [x_vac + (eps - 1) c (c x_cond - 2 k_s sin^2 beta / (c + A))] v,
//! c = cos beta, v = 1 / (eps c + A)^2 (from 1/(c + A)^2 = v + (eps - 1) c (c (1 + eps) +
//! 2 A) v / (c + A)^2 and c (c (1 + eps) + 2 A) = (c + A)^2 - (eps - 1) sin^2 beta), with the
//! vacuum limit x_vac = k_p cos 2 beta - k_s and the conductor limit x_cond = k_p - k_s
//! formed per point in f64 (`PointTerms::facet_x_vacuum`, `facet_x_conductor`): in f32,
//! k_s rs~ + k_p rp~ cancels where x_vac = 0 for n~ near 1, and near the plane at grazing
//! angles, where k_s ~ k_p and r_s ~ -r_p for large |eps|.
//! Unpolarized: (ss + sp + ps + pp)/2 = (R_s + R_p)/2, because (k_s) and (k_p) are the
//! products of two unit vectors' components in orthonormal bases (sum k_s^2 = sum k_p^2 = 1,
//! sum k_s k_p = s_f . p_f = 0). WGSL twin: `shaders/shared/facet.wgsl`, same names, same order.

use super::channel::Channel;
use super::complex::{C64, c_add, c_add_re, c_div, c_ln_abs2, c_mul, c_scale, c_sqrt};

/// [k_s, k_p] of T_ab = k_s r_s + k_p r_p for the data channels [ss, sp, ps, pp] (first letter
/// incident, second detected; `Channel::code` order).
pub type FacetCoefficients = [[f64; 2]; 4];

type V3 = [f64; 3];

fn dot(a: V3, b: V3) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

fn cross(a: V3, b: V3) -> V3 {
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}

/// a / |a|, or `fallback` where a is exactly 0 (a direction along z, or the retro direction
/// for the facet: then any perpendicular s gives the same |T_ab|^2).
fn unit_or(a: V3, fallback: V3) -> V3 {
    let n = dot(a, a).sqrt();
    if n == 0.0 {
        fallback
    } else {
        [a[0] / n, a[1] / n, a[2] / n]
    }
}

/// The coefficients [k_s, k_p] of every channel for w_i (pointing to the source) and w_s.
/// Bases as MODEL.md states them, p = s x k: s_in = unit(k_in x z), s_out = unit(w_s x z),
/// s_f = unit(k_in x h), with k_in = -w_i; `azimuth` = (cos ps, sin ps) picks s_out at
/// theta_s = 0 (its limit from the side of phi_s). In plane the cross-polarized coefficients
/// are exactly 0.
pub fn facet_coefficients(w_i: V3, w_s: V3, azimuth: (f64, f64)) -> FacetCoefficients {
    let z = [0.0, 0.0, 1.0];
    let k_in = [-w_i[0], -w_i[1], -w_i[2]];
    let h = [w_i[0] + w_s[0], w_i[1] + w_s[1], w_i[2] + w_s[2]];
    let s_in = unit_or(cross(k_in, z), [0.0, -1.0, 0.0]);
    let p_in = cross(s_in, k_in);
    let s_out = unit_or(cross(w_s, z), [azimuth.1, -azimuth.0, 0.0]);
    let p_out = cross(s_out, w_s);
    let s_f = unit_or(cross(k_in, h), s_in);
    let p_f_in = cross(s_f, k_in);
    let p_f_out = cross(s_f, w_s);
    // Data channel "xy": incident x (e_in), detected y (e_out).
    let k = |e_in: V3, e_out: V3| {
        [
            dot(e_out, s_f) * dot(s_f, e_in),
            dot(e_out, p_f_out) * dot(p_f_in, e_in),
        ]
    };
    [
        k(s_in, s_out),
        k(s_in, p_out),
        k(p_in, s_out),
        k(p_in, p_out),
    ]
}

/// The reduced Fresnel amplitudes [r_s / (eps - 1), r_p / (eps - 1)] at the local incidence
/// angle beta, from cos beta and cos 2 beta. WGSL: `facet_amplitudes`.
pub fn facet_amplitudes(em1: C64, cos_b: f64, cos_2b: f64) -> [C64; 2] {
    let eps = c_add_re(em1, 1.0);
    let a = c_sqrt(c_add_re(em1, cos_b * cos_b));
    let ds = c_add_re(a, cos_b);
    let dp = c_add(c_scale(eps, cos_b), a);
    let xp = c_add_re(c_scale(em1, cos_b * cos_b), cos_2b);
    [
        c_div(C64::new(-1.0, 0.0), c_mul(ds, ds)),
        c_div(xp, c_mul(dp, dp)),
    ]
}

/// ln(|a|^2 + |b|^2), scaled by the largest part so that nothing overflows or underflows.
/// WGSL: `ln_abs2_sum`.
pub fn ln_abs2_sum(a: C64, b: C64) -> f64 {
    let m = a.re.abs().max(a.im.abs()).max(b.re.abs()).max(b.im.abs());
    if m == 0.0 {
        return f64::NEG_INFINITY;
    }
    let (ar, ai, br, bi) = (a.re / m, a.im / m, b.re / m, b.im / m);
    2.0 * m.ln() + (ar * ar + ai * ai + br * br + bi * bi).ln()
}

/// The limits of T_ab / (eps - 1) a polarized channel needs besides k_s, formed per point in
/// f64: x_vac = k_p cos 2 beta - k_s (n~ -> 1) and x_cond = k_p - k_s (|eps| -> inf).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FacetLimits {
    /// k_p cos 2 beta - k_s, the limit for n~ -> 1 (eps -> 1).
    pub x_vac: f64,
    /// k_p - k_s, the limit for |eps| -> inf (a perfect conductor).
    pub x_cond: f64,
}

/// ln |T_ab / (eps - 1)|^2 of a polarized channel from k_s, its limits and cos beta, in the
/// form of the module docs. WGSL: `ln_facet_reduced_t2`.
pub fn ln_facet_reduced_t2(em1: C64, k_s: f64, x: FacetLimits, cos_b: f64) -> f64 {
    let a = c_sqrt(c_add_re(em1, cos_b * cos_b));
    let ds = c_add_re(a, cos_b);
    let dp = c_add(c_scale(c_add_re(em1, 1.0), cos_b), a);
    let sin2 = 1.0 - cos_b * cos_b;
    let ks_term = c_div(C64::new(-2.0 * k_s * sin2, 0.0), ds);
    let inner = c_add_re(ks_term, cos_b * x.x_cond);
    let w = c_add_re(c_scale(c_mul(em1, inner), cos_b), x.x_vac);
    c_ln_abs2(w) - 2.0 * c_ln_abs2(dp)
}

/// ln |T_ab|^2 of a channel from its k_s and limits (both unused for `Unpolarized`, which is
/// ln((R_s + R_p)/2), see the module docs); -inf where T_ab = 0 (cross-polarized channels in
/// plane, n~ = 1). WGSL: `ln_t2_channel`.
pub fn ln_t2_channel(
    channel: Channel,
    em1: C64,
    k_s: f64,
    x: FacetLimits,
    cos_b: f64,
    cos_2b: f64,
) -> f64 {
    let ln_e2 = c_ln_abs2(em1);
    match channel {
        Channel::Unpolarized => {
            let r = facet_amplitudes(em1, cos_b, cos_2b);
            ln_e2 + ln_abs2_sum(r[0], r[1]) - std::f64::consts::LN_2
        }
        _ => ln_e2 + ln_facet_reduced_t2(em1, k_s, x, cos_b),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// How far the coefficients move between theta = 0 and 1e-9 rad (first order in the
    /// angle).
    const LIMIT_TOL: f64 = 1e-8;

    #[test]
    fn at_theta_zero_the_coefficients_are_their_limits() {
        // At theta_s = 0, w_s x z = 0 and s_out falls back to (sin ps, -cos ps, 0), the limit
        // of unit(w_s x z) as theta_s -> 0 at azimuth ps; off the multiples of 90 degrees a
        // wrong sign there would swap part of ss into sp.
        let w_i = |ti: f64| [-ti.sin(), 0.0, ti.cos()];
        for ps_deg in [0.0, 45.0, 120.0, 200.0, 300.0] {
            let (sin_ps, cos_ps) = f64::to_radians(ps_deg).sin_cos();
            let w_s = |ts: f64| [ts.sin() * cos_ps, ts.sin() * sin_ps, ts.cos()];
            let ti = 30f64.to_radians();
            let at_zero = facet_coefficients(w_i(ti), w_s(0.0), (cos_ps, sin_ps));
            let near = facet_coefficients(w_i(ti), w_s(1e-9), (cos_ps, sin_ps));
            for (a, b) in at_zero.iter().flatten().zip(near.iter().flatten()) {
                assert!(
                    (a - b).abs() < LIMIT_TOL,
                    "phi_s {ps_deg}: {at_zero:?} vs {near:?}"
                );
            }
        }
        // At theta_i = 0 likewise s_in falls back to (0, -1, 0), the limit as theta_i -> 0.
        let w_s = [0.3, 0.4, (1.0f64 - 0.25).sqrt()];
        let at_zero = facet_coefficients(w_i(0.0), w_s, (0.6, 0.8));
        let near = facet_coefficients(w_i(1e-9), w_s, (0.6, 0.8));
        for (a, b) in at_zero.iter().flatten().zip(near.iter().flatten()) {
            assert!(
                (a - b).abs() < LIMIT_TOL,
                "theta_i 0: {at_zero:?} vs {near:?}"
            );
        }
    }
}
