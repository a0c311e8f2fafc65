//! Rayleigh-Rice polarization factors Q_ab and Fresnel reflectances (MODEL.md, verified against
//! SCATMECH). WGSL twin: `shaders/shared/model.wgsl`, same names, same order.
//!
//! The index enters only through eps - 1 = (n - 1)(n + 1) - kappa^2 + 2 i n kappa, formed from
//! n - 1 so that n~ near 1 does not cancel; eps - sin^2 t is written (eps - 1) + cos^2 t.

use super::channel::Channel;
use super::complex::{C64, c_abs2, c_add, c_add_re, c_mul, c_scale, c_sqrt};
use super::geometry::PointTerms;

/// eps - 1 for n~ = (1 + n_minus_1) + i kappa. WGSL: `eps_minus_one`.
pub fn eps_minus_one(n_minus_1: f64, kappa: f64) -> C64 {
    let n = 1.0 + n_minus_1;
    C64::new(n_minus_1 * (n + 1.0) - kappa * kappa, 2.0 * n * kappa)
}

/// sqrt(eps - sin^2 t) = sqrt((eps - 1) + cos^2 t). WGSL: `root_a`.
pub fn root_a(em1: C64, cos_t: f64) -> C64 {
    c_sqrt(c_add_re(em1, cos_t * cos_t))
}

/// The four Q factors [ss, sp, ps, pp] at one point. WGSL: `q_all`.
pub fn q_all(em1: C64, pt: &PointTerms) -> [f64; 4] {
    let eps = c_add_re(em1, 1.0);
    let a_i = root_a(em1, pt.cos_ti);
    let a_s = root_a(em1, pt.cos_ts);
    // Denominator factors: s-type (cos t + A) and p-type (eps cos t + A).
    let ds_i = c_add_re(a_i, pt.cos_ti);
    let ds_s = c_add_re(a_s, pt.cos_ts);
    let dp_i = c_add(c_scale(eps, pt.cos_ti), a_i);
    let dp_s = c_add(c_scale(eps, pt.cos_ts), a_s);
    let e2 = c_abs2(em1);
    let q_ss = e2 * pt.cos_ps * pt.cos_ps / (c_abs2(ds_i) * c_abs2(ds_s));
    let sin2_ps = pt.sin_ps * pt.sin_ps;
    let q_sp = e2 * c_abs2(a_s) * sin2_ps / (c_abs2(ds_i) * c_abs2(dp_s));
    let q_ps = e2 * c_abs2(a_i) * sin2_ps / (c_abs2(dp_i) * c_abs2(ds_s));
    let x_pp = c_add(
        c_scale(c_mul(a_i, a_s), pt.cos_ps),
        c_scale(eps, -pt.sin_ti * pt.sin_ts),
    );
    let q_pp = e2 * c_abs2(x_pp) / (c_abs2(dp_i) * c_abs2(dp_s));
    [q_ss, q_sp, q_ps, q_pp]
}

/// Q of one channel; `Unpolarized` is the sum of the four (thesis Eq. 24). WGSL: `q_channel`.
pub fn q_channel(channel: Channel, em1: C64, pt: &PointTerms) -> f64 {
    let q = q_all(em1, pt);
    match channel {
        Channel::Ss => q[0],
        Channel::Sp => q[1],
        Channel::Ps => q[2],
        Channel::Pp => q[3],
        Channel::Unpolarized => q[0] + q[1] + q[2] + q[3],
    }
}

/// Fresnel reflectances [R_s, R_p] at local incidence td, free of cancellation:
/// r_s = -(eps-1)/(cos + A)^2, r_p = (eps-1)((eps+1) cos^2 - 1)/(eps cos + A)^2. WGSL: `fresnel`.
pub fn fresnel(em1: C64, cos_t: f64) -> [f64; 2] {
    let eps = c_add_re(em1, 1.0);
    let a = root_a(em1, cos_t);
    let ds = c_abs2(c_add_re(a, cos_t));
    let dp = c_abs2(c_add(c_scale(eps, cos_t), a));
    let e2 = c_abs2(em1);
    let xp = c_add_re(c_scale(c_add_re(em1, 2.0), cos_t * cos_t), -1.0);
    [e2 / (ds * ds), e2 * c_abs2(xp) / (dp * dp)]
}

/// The Fresnel factor of the classic model for a channel: R_s, R_p, their mean for unpolarized
/// light, and 0 for the cross-polarized channels (specular reflection does not depolarize).
/// WGSL: `fresnel_channel`.
pub fn fresnel_channel(channel: Channel, em1: C64, cos_t: f64) -> f64 {
    let r = fresnel(em1, cos_t);
    match channel {
        Channel::Ss => r[0],
        Channel::Pp => r[1],
        Channel::Unpolarized => 0.5 * (r[0] + r[1]),
        Channel::Sp | Channel::Ps => 0.0,
    }
}
