//! Rayleigh-Rice polarization factors Q_ab and Fresnel reflectances (MODEL.md, verified against
//! SCATMECH), formed in log space. WGSL twin: `shaders/shared/model.wgsl`, same names, same order.
//!
//! The index enters only through eps - 1 = (n - 1)(n + 1) - kappa^2 + 2 i n kappa, formed from
//! n - 1 so that n~ near 1 does not cancel; eps - sin^2 t is written (eps - 1) + cos^2 t. Each Q
//! is a product of squared moduli, so ln Q is a sum of their logarithms: no product of small
//! factors can underflow (in f32, |eps - 1|^2 cos^2 ps at n~ = 1 + 1e-6 i and ps = 90 degrees
//! is 1e-44) and none of large ones can overflow.

use super::channel::Channel;
use super::complex::{C64, c_add, c_add_re, c_div, c_ln_abs2, c_mul, c_scale, c_sqrt};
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

/// x_pp = A_i A_s cos ps - eps sin ti sin ts, the numerator of Q_pp, in the identical form
///   x_pp = x_pp_vacuum + (eps - 1) (x_pp_conductor + cos ps (R - 1)),
///   R - 1 = ((A_i - A_s)^2 + (cos ti - cos ts)^2) / (2 (A_i A_s + cos ti cos ts)),
///   A_i - A_s = (cos^2 ti - cos^2 ts) / (A_i + A_s),
/// with x_pp_vacuum and x_pp_conductor formed in f64 per point. Written as printed, x_pp
/// cancels in f32 for n~ near 1 (it tends to x_pp_vacuum, zero at ti + ts = 90 deg: Q_pp off
/// by 15 % at n~ = 1 + 1e-6, ti = ts = 45 deg) and for large |n~| at grazing angles (A_i A_s
/// and eps sin ti sin ts agree to ~1/|eps|: Q_pp off by 0.4 % at n~ = 101 + 100i, ti = ts =
/// 89.9 deg); this form has no such cancellation. WGSL: `x_pp`.
pub fn x_pp(em1: C64, a_i: C64, a_s: C64, pt: &PointTerms) -> C64 {
    let d_cos = pt.cos_ti - pt.cos_ts;
    let d_a = c_div(
        C64::new(d_cos * (pt.cos_ti + pt.cos_ts), 0.0),
        c_add(a_i, a_s),
    );
    let r_minus_1 = c_div(
        c_add_re(c_mul(d_a, d_a), d_cos * d_cos),
        c_scale(c_add_re(c_mul(a_i, a_s), pt.cos_ti * pt.cos_ts), 2.0),
    );
    c_add_re(
        c_mul(
            em1,
            c_add_re(c_scale(r_minus_1, pt.cos_ps), pt.x_pp_conductor),
        ),
        pt.x_pp_vacuum,
    )
}

/// ln of the four Q factors [ss, sp, ps, pp] at one point. WGSL: `ln_q_all`.
pub fn ln_q_all(em1: C64, pt: &PointTerms) -> [f64; 4] {
    ln_q_some(em1, pt, [true; 4])
}

/// The parts of the Q factors that depend on the index and the incident angle alone: the same
/// at every point of one incident angle, so a fit over many points forms them once per angle
/// (`ModelAt`). `need` as in `ln_q_some`: the factors of the other channels are NaN.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct IncidenceQ {
    /// eps - 1 of the index these parts belong to.
    pub em1: C64,
    /// cos ti of the incident angle they belong to (`ModelAt` compares it to reuse them).
    pub cos_ti: f64,
    a_i: C64,
    /// ln |cos ti + A_i|^2 (s-type denominator).
    ln_ds_i: f64,
    /// ln |eps cos ti + A_i|^2 (p-type denominator).
    ln_dp_i: f64,
    /// ln |eps - 1|^2.
    ln_e2: f64,
}

impl IncidenceQ {
    /// With no factor needed (the classic model) only eps - 1 is kept.
    pub fn new(em1: C64, cos_ti: f64, need: [bool; 4]) -> Self {
        let any = need.iter().any(|&n| n);
        let eps = c_add_re(em1, 1.0);
        let a_i = if any {
            root_a(em1, cos_ti)
        } else {
            C64::new(f64::NAN, f64::NAN)
        };
        Self {
            em1,
            cos_ti,
            a_i,
            ln_ds_i: when(need[0] || need[1], || c_ln_abs2(c_add_re(a_i, cos_ti))),
            ln_dp_i: when(need[2] || need[3], || {
                c_ln_abs2(c_add(c_scale(eps, cos_ti), a_i))
            }),
            ln_e2: when(any, || c_ln_abs2(em1)),
        }
    }
}

impl IncidenceQ {
    /// A_i = sqrt(eps - sin^2 ti).
    pub(crate) fn a_i(&self) -> C64 {
        self.a_i
    }

    /// [ln |cos ti + A_i|^2, ln |eps cos ti + A_i|^2, ln |eps - 1|^2].
    pub(crate) fn logs(&self) -> [f64; 3] {
        [self.ln_ds_i, self.ln_dp_i, self.ln_e2]
    }
}

/// f() where needed, NaN (not formed) otherwise.
fn when(needed: bool, f: impl FnOnce() -> f64) -> f64 {
    if needed { f() } else { f64::NAN }
}

/// ln of the Q factors [ss, sp, ps, pp] that `need` asks for (the others are NaN), forming only
/// the factors those need: a single-channel fit skips more than half of the work. The values
/// are bit for bit those of `ln_q_all`.
fn ln_q_some(em1: C64, pt: &PointTerms, need: [bool; 4]) -> [f64; 4] {
    ln_q_some_at(&IncidenceQ::new(em1, pt.cos_ti, need), pt, need)
}

/// The parts of the Q factors that depend on the index and the scattering polar angle alone
/// (the s-side twins of `IncidenceQ`'s): the same at every point of one theta_s, so a fit
/// whose points share scattering angles across incidences or azimuths forms them once per
/// angle (`ModelAt`). `need` as in `ln_q_some`: the parts no factor needs are NaN.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ScatterQ {
    a_s: C64,
    /// ln |cos ts + A_s|^2 (s-type denominator).
    ln_ds_s: f64,
    /// ln |eps cos ts + A_s|^2 (p-type denominator).
    ln_dp_s: f64,
    /// ln |A_s|^2 (the numerator of Q_sp).
    ln_a2_s: f64,
}

impl ScatterQ {
    /// The parts at cos ts for the index eps - 1 = `em1`.
    #[inline]
    pub fn new(em1: C64, cos_ts: f64, need: [bool; 4]) -> Self {
        let eps = c_add_re(em1, 1.0);
        let a_s = root_a(em1, cos_ts);
        Self {
            a_s,
            ln_ds_s: when(need[0] || need[2], || c_ln_abs2(c_add_re(a_s, cos_ts))),
            ln_dp_s: when(need[1] || need[3], || {
                c_ln_abs2(c_add(c_scale(eps, cos_ts), a_s))
            }),
            ln_a2_s: when(need[1], || c_ln_abs2(a_s)),
        }
    }
}

/// `ln_q_some` from the incidence's parts (formed with at least `need`).
fn ln_q_some_at(inc: &IncidenceQ, pt: &PointTerms, need: [bool; 4]) -> [f64; 4] {
    ln_q_some_with(inc, &ScatterQ::new(inc.em1, pt.cos_ts, need), pt, need)
}

/// `ln_q_some` from the incidence's and the scattering angle's parts (each formed with at
/// least `need`, `sc` at `pt`'s cos ts).
fn ln_q_some_with(inc: &IncidenceQ, sc: &ScatterQ, pt: &PointTerms, need: [bool; 4]) -> [f64; 4] {
    let em1 = inc.em1;
    let (a_i, a_s) = (inc.a_i, sc.a_s);
    // Denominator factors: s-type (cos t + A) and p-type (eps cos t + A).
    let (ln_ds_i, ln_ds_s) = (inc.ln_ds_i, sc.ln_ds_s);
    let (ln_dp_i, ln_dp_s) = (inc.ln_dp_i, sc.ln_dp_s);
    let ln_e2 = inc.ln_e2;
    let ln_sin2_ps = pt.ln_sin2_ps;
    [
        when(need[0], || ln_e2 + pt.ln_cos2_ps - ln_ds_i - ln_ds_s),
        when(need[1], || {
            ln_e2 + sc.ln_a2_s + ln_sin2_ps - ln_ds_i - ln_dp_s
        }),
        when(need[2], || {
            ln_e2 + c_ln_abs2(a_i) + ln_sin2_ps - ln_dp_i - ln_ds_s
        }),
        when(need[3], || {
            ln_e2 + c_ln_abs2(x_pp(em1, a_i, a_s, pt)) - ln_dp_i - ln_dp_s
        }),
    ]
}

/// The four Q factors [ss, sp, ps, pp].
pub fn q_all(em1: C64, pt: &PointTerms) -> [f64; 4] {
    ln_q_all(em1, pt).map(f64::exp)
}

/// ln Q of one channel; `Unpolarized` is the sum of the four (thesis Eq. 24).
/// WGSL: `ln_q_channel`, which picks the channel from all four (the search forms it once per
/// index sample and point, in its index table); here a single channel forms only its own
/// factors (the fit evaluates it at every point of every iteration), the incidence's parts
/// (`IncidenceQ`) and the azimuth logs (`PointTerms::ln_cos2_ps`) may come formed already, to
/// the same value.
pub fn ln_q_channel(channel: Channel, em1: C64, pt: &PointTerms) -> f64 {
    ln_q_channel_at(
        channel,
        &IncidenceQ::new(em1, pt.cos_ti, channel_needs(channel)),
        pt,
    )
}

/// The factors [ss, sp, ps, pp] a channel's Q is formed from.
pub fn channel_needs(channel: Channel) -> [bool; 4] {
    match channel {
        Channel::Ss => [true, false, false, false],
        Channel::Sp => [false, true, false, false],
        Channel::Ps => [false, false, true, false],
        Channel::Pp => [false, false, false, true],
        Channel::Unpolarized => [true; 4],
    }
}

/// `ln_q_channel` from the incidence's parts (formed with at least the channel's needs).
pub fn ln_q_channel_at(channel: Channel, inc: &IncidenceQ, pt: &PointTerms) -> f64 {
    let sc = ScatterQ::new(inc.em1, pt.cos_ts, channel_needs(channel));
    ln_q_channel_with(channel, inc, &sc, pt)
}

/// `ln_q_channel` from the incidence's and the scattering angle's parts (each formed with at
/// least the channel's needs, `sc` at `pt`'s cos ts).
pub fn ln_q_channel_with(
    channel: Channel,
    inc: &IncidenceQ,
    sc: &ScatterQ,
    pt: &PointTerms,
) -> f64 {
    ln_q_of_factors(channel, ln_q_factors_with(channel, inc, sc, pt))
}

/// The ln Q factors [ss, sp, ps, pp] a channel's Q is formed from (the others NaN), from the
/// incidence's and the scattering angle's parts.
pub fn ln_q_factors_with(
    channel: Channel,
    inc: &IncidenceQ,
    sc: &ScatterQ,
    pt: &PointTerms,
) -> [f64; 4] {
    ln_q_some_with(inc, sc, pt, channel_needs(channel))
}

/// ln Q of one channel from its factors (`ln_q_factors_with`).
pub fn ln_q_of_factors(channel: Channel, q: [f64; 4]) -> f64 {
    match channel {
        Channel::Ss => q[0],
        Channel::Sp => q[1],
        Channel::Ps => q[2],
        Channel::Pp => q[3],
        Channel::Unpolarized => log_sum_exp(log_sum_exp(q[0], q[1]), log_sum_exp(q[2], q[3])),
    }
}

/// ln of the Fresnel reflectances [R_s, R_p] at local incidence t, free of cancellation:
/// r_s = -(eps-1)/(cos + A)^2, r_p = (eps-1)((eps+1) cos^2 - 1)/(eps cos + A)^2, with
/// (eps+1) cos^2 - 1 = (eps-1) cos^2 + cos 2t and cos 2t from f64 (in f32 the first form
/// cancels for n~ near 1 and t near 45 degrees). WGSL: `ln_fresnel`.
pub fn ln_fresnel(em1: C64, cos_t: f64, cos_2t: f64) -> [f64; 2] {
    let eps = c_add_re(em1, 1.0);
    let a = root_a(em1, cos_t);
    let ln_ds = c_ln_abs2(c_add_re(a, cos_t));
    let ln_dp = c_ln_abs2(c_add(c_scale(eps, cos_t), a));
    let ln_e2 = c_ln_abs2(em1);
    let xp = c_add_re(c_scale(em1, cos_t * cos_t), cos_2t);
    [ln_e2 - 2.0 * ln_ds, ln_e2 + c_ln_abs2(xp) - 2.0 * ln_dp]
}

/// [R_s, R_p] at local incidence t, from cos t and cos 2t.
pub fn fresnel(em1: C64, cos_t: f64, cos_2t: f64) -> [f64; 2] {
    ln_fresnel(em1, cos_t, cos_2t).map(f64::exp)
}

/// ln of the classic model's Fresnel factor for a channel: R_s, R_p, their mean for
/// unpolarized light, and 0 (ln = -inf) for the cross-polarized channels (specular reflection
/// does not depolarize). WGSL: `ln_fresnel_channel`.
pub fn ln_fresnel_channel(channel: Channel, em1: C64, cos_t: f64, cos_2t: f64) -> f64 {
    let r = ln_fresnel(em1, cos_t, cos_2t);
    match channel {
        Channel::Ss => r[0],
        Channel::Pp => r[1],
        Channel::Unpolarized => log_sum_exp(r[0], r[1]) - std::f64::consts::LN_2,
        Channel::Sp | Channel::Ps => f64::NEG_INFINITY,
    }
}

/// Below this, ln(1 + e) is e to double precision: the first case of log1p itself (glibc
/// returns x for |x| < 2^-54), so skipping the call changes no bit.
const LN_1P_IS_IDENTITY: f64 = 5.551_115_123_125_783e-17;

/// ln(e^a + e^b) without overflow; -inf when both are -inf. WGSL: `log_sum_exp`.
pub fn log_sum_exp(a: f64, b: f64) -> f64 {
    log_sum_exp_and_ratio(a, b).0
}

/// `log_sum_exp` and the ratio e^-|a - b| of the smaller term to the larger one (0 when
/// both are -inf).
pub fn log_sum_exp_and_ratio(a: f64, b: f64) -> (f64, f64) {
    let m = a.max(b);
    if m == f64::NEG_INFINITY {
        return (m, 0.0);
    }
    let e = (-(a - b).abs()).exp();
    // One term far below the other (the tails of a narrow lobe): no log needed.
    if e < LN_1P_IS_IDENTITY {
        (m + e, e)
    } else {
        (m + e.ln_1p(), e)
    }
}
