//! ln f of the thesis model (Eq. 27), of the classic microfacet model (Eqs. 13-15) and of the
//! Priest-Germer facet model, formed as a log-sum-exp of the specular and diffuse terms.
//! WGSL twin: `shaders/shared/model.wgsl`.
//!
//! Eq. 27:   f = rho_s D(th) (c_s Q_ab) / (cos ti + cos ts)^2 + c_d rho_d / pi
//! classic:  f = rho_s G D(th) F_ab(td) sigma + c_d rho_d / pi,  sigma = 1 / (4 cos ti cos ts)
//! PG:       f = rho_s D(th) |T_ab|^2 sigma + c_d rho_d / pi      (`model::facet`)
//!
//! c_s, c_d are the channel scales of the convention (MODEL.md): thesis c_s = 1/2, c_d = 1;
//! Mueller-consistent: polarized c_s = 1, c_d = 1/2; unpolarized c_s = 1/2, c_d = 1. The
//! classic model's Fresnel factor and PG's |T_ab|^2 are reflectances already (unpolarized:
//! the mean), so c_s = 1 there.

use std::f64::consts::{LN_2, PI};
use std::fmt;
use std::str::FromStr;

use super::angle_cache::AngleCache;
use super::channel::{Channel, Convention};
use super::complex::C64;
use super::distribution::{ln_d_consts, ln_d_point_and_ln_1p_u};
use super::facet::ln_t2_channel;
use super::geometry::PointTerms;
use super::log_error::EvalPoint;
use super::params::Params;
pub use super::q::log_sum_exp;
use super::q::log_sum_exp_and_ratio;
use super::q::{
    IncidenceQ, ScatterQ, channel_needs, eps_minus_one, ln_fresnel_channel, ln_q_channel_at,
    ln_q_factors_with, ln_q_of_factors,
};
use super::q_lanes;
use crate::search::lanes;
use wide::f64x4;

/// Which model is fitted.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ModelKind {
    /// Thesis Eq. 27 with the Rayleigh-Rice polarization factor.
    #[default]
    Rr,
    /// The classic microfacet model (Blinn G, Fresnel F, sigma).
    Classic,
    /// The Priest-Germer polarimetric facet model (Jones matrix of the facet, `model::facet`).
    #[serde(rename = "priest-germer")]
    PriestGermer,
}

impl ModelKind {
    /// Every model, in `code` order.
    pub const ALL: [ModelKind; 3] = [ModelKind::Rr, ModelKind::Classic, ModelKind::PriestGermer];

    /// The name on the command line and in JSON.
    pub fn name(self) -> &'static str {
        match self {
            ModelKind::Rr => "rr",
            ModelKind::Classic => "classic",
            ModelKind::PriestGermer => "priest-germer",
        }
    }
    /// A longer name for menus and titles.
    pub fn label(self) -> &'static str {
        match self {
            ModelKind::Rr => "Rayleigh-Rice (Eq. 27)",
            ModelKind::Classic => "classic microfacet",
            ModelKind::PriestGermer => "Priest-Germer facet",
        }
    }
    /// The `MODEL` override of the shaders (`shaders/search.wgsl`, `shaders/evaluate.wgsl`).
    pub fn code(self) -> u32 {
        match self {
            ModelKind::Rr => 0,
            ModelKind::Classic => 1,
            ModelKind::PriestGermer => 2,
        }
    }
}

impl fmt::Display for ModelKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for ModelKind {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        let s = s.trim();
        ModelKind::ALL
            .into_iter()
            .find(|k| k.name() == s)
            .ok_or_else(|| format!("unknown model '{s}' (expected rr, classic or priest-germer)"))
    }
}

/// The model and the channel convention together.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
pub struct ModelSpec {
    /// Which model is fitted.
    pub kind: ModelKind,
    /// Which channel scales c_s, c_d apply (MODEL.md).
    pub convention: Convention,
}

/// ln c_s, Eq. 27's specular channel scale (the classic and facet models have none).
/// WGSL: `ln_spec_scale`.
pub fn ln_spec_scale(convention: Convention, channel: Channel) -> f64 {
    match convention {
        Convention::Mueller if channel.is_polarized() => 0.0,
        _ => -LN_2,
    }
}

/// ln c_d, the diffuse channel scale. WGSL: `ln_diffuse_scale`.
pub fn ln_diffuse_scale(convention: Convention, channel: Channel) -> f64 {
    match convention {
        Convention::Mueller if channel.is_polarized() => -LN_2,
        _ => 0.0,
    }
}

/// The index-dependent factor of the specular term at one point, in log form:
/// Eq. 27: ln(c_s Q_ab) - 2 ln(cos ti + cos ts); classic: ln(F_ab(td)) + ln(G sigma);
/// PG: ln |T_ab|^2 + ln sigma. Depends on (n, kappa) only. WGSL: `ln_index_term`.
pub fn ln_index_term(spec: ModelSpec, channel: Channel, em1: C64, pt: &PointTerms) -> f64 {
    let need = match spec.kind {
        ModelKind::Rr => channel_needs(channel),
        ModelKind::Classic | ModelKind::PriestGermer => [false; 4],
    };
    ln_index_term_at(spec, channel, &IncidenceQ::new(em1, pt.cos_ti, need), pt)
}

/// `ln_index_term` with the incidence's parts of Q formed already (at `pt`'s incident angle,
/// with at least the channel's needs); the same value.
pub fn ln_index_term_at(
    spec: ModelSpec,
    channel: Channel,
    inc: &IncidenceQ,
    pt: &PointTerms,
) -> f64 {
    match spec.kind {
        ModelKind::Rr => rr_index_term(spec, channel, ln_q_channel_at(channel, inc, pt), pt),
        ModelKind::Classic => {
            ln_fresnel_channel(channel, inc.em1, pt.cos_td, pt.cos_2td) + pt.ln_g_sigma
        }
        ModelKind::PriestGermer => {
            let (k, x) = (pt.facet_coefficients(channel), pt.facet_limits(channel));
            ln_t2_channel(channel, inc.em1, k[0], x, pt.cos_td, pt.cos_2td) + pt.ln_sigma
        }
    }
}

/// Eq. 27's index term from ln Q_ab: ln(c_s Q_ab) - 2 ln(cos ti + cos ts).
fn rr_index_term(spec: ModelSpec, channel: Channel, ln_q: f64, pt: &PointTerms) -> f64 {
    ln_q + ln_spec_scale(spec.convention, channel) - pt.ln_cos_sum2
}

/// The model at one parameter set, for evaluation at many points: what depends on the
/// parameters alone (eps - 1, the constants of ln D, ln rho_s, the diffuse level) is formed
/// once, and the incidence's parts of Q once per incident angle (the points of a fit come
/// grouped by angle; any order is correct). `ln_f` is one point of it.
#[derive(Clone, Debug)]
pub struct ModelAt {
    spec: ModelSpec,
    q: f64,
    dc: [f64; 2],
    ln_rho_s: f64,
    ln_level: f64,
    em1: C64,
    inc: Option<IncidenceQ>,
    /// The scattering angles' parts of Q (Eq. 27 only).
    scatter: AngleCache<ScatterQ>,
}

impl ModelAt {
    /// Forms the parameter-only parts of `p` for `spec`; no incident angle is formed yet.
    pub fn new(spec: ModelSpec, p: &Params) -> Self {
        Self {
            spec,
            q: p.q,
            dc: ln_d_consts(p.s, p.q),
            ln_rho_s: p.rho_s.ln(),
            ln_level: ln_diffuse_level(p.rho_d),
            em1: eps_minus_one(p.n - 1.0, p.kappa),
            inc: None,
            scatter: AngleCache::default(),
        }
    }

    /// The incidence's parts of Q at `pt` (every channel's), formed when the angle changes.
    fn incidence(&mut self, pt: &PointTerms) -> IncidenceQ {
        match self.inc {
            Some(inc) if inc.cos_ti.to_bits() == pt.cos_ti.to_bits() => inc,
            _ => {
                // The facet model needs none of Q's parts.
                let need = [self.spec.kind != ModelKind::PriestGermer; 4];
                let inc = IncidenceQ::new(self.em1, pt.cos_ti, need);
                self.inc = Some(inc);
                inc
            }
        }
    }

    /// ln f at one point: `ln_f`.
    pub fn ln_f(&mut self, channel: Channel, pt: &PointTerms) -> f64 {
        self.parts(channel, pt).ln_f
    }

    /// ln f at one point with the parts it is formed from (the Jacobian needs them).
    pub fn parts(&mut self, channel: Channel, pt: &PointTerms) -> LnFParts {
        let (ln_index, ln_q) = self.ln_index(channel, pt);
        let (ln_d, ln_1p_u) = ln_d_point_and_ln_1p_u(self.dc, self.q, pt.tan2_th, pt.ln_1p_tan2);
        let ln_c_d = ln_diffuse_scale(self.spec.convention, channel);
        let (ln_f, shares) =
            ln_f_and_shares(self.ln_rho_s + ln_d + ln_index, self.ln_level + ln_c_d);
        LnFParts {
            ln_d,
            ln_1p_u,
            ln_index,
            ln_c_d,
            ln_rho_s: self.ln_rho_s,
            u_per_tan2: self.dc[1],
            ln_f,
            shares,
            ln_q,
        }
    }

    /// `ln_index_term` at one point, from the incidence's and scattering angle's parts, and
    /// Eq. 27's ln Q factors it is formed from (NaN where not formed, and for other models).
    fn ln_index(&mut self, channel: Channel, pt: &PointTerms) -> (f64, [f64; 4]) {
        let inc = self.incidence(pt);
        match self.spec.kind {
            ModelKind::Rr => {
                let em1 = self.em1;
                let sc = self.scatter.get(channel, pt.cos_ts, || {
                    ScatterQ::new(em1, pt.cos_ts, channel_needs(channel))
                });
                let q = ln_q_factors_with(channel, &inc, &sc, pt);
                let ln_q = ln_q_of_factors(channel, q);
                (rr_index_term(self.spec, channel, ln_q, pt), q)
            }
            _ => (
                ln_index_term_at(self.spec, channel, &inc, pt),
                [f64::NAN; 4],
            ),
        }
    }

    /// `ln_index` at four points of Eq. 27, their Q factors in lanes (`q_lanes`); None for
    /// another model, a shorter run, or factors out of the lanes' range.
    fn ln_index_lanes(&mut self, four: &[EvalPoint]) -> Option<[(f64, [f64; 4]); lanes::WIDTH]> {
        if self.spec.kind != ModelKind::Rr || four.len() < lanes::WIDTH {
            return None;
        }
        let inc: [IncidenceQ; lanes::WIDTH] =
            std::array::from_fn(|k| self.incidence(&four[k].terms));
        let need = four.iter().fold([false; 4], |acc, pt| {
            let n = channel_needs(pt.channel);
            std::array::from_fn(|f| acc[f] || n[f])
        });
        let factors = q_lanes::ln_q_factors(
            self.em1,
            std::array::from_fn(|k| &inc[k]),
            std::array::from_fn(|k| &four[k].terms),
            need,
        )?
        .map(|f| f.to_array());
        Some(std::array::from_fn(|k| {
            let (channel, pt) = (four[k].channel, &four[k].terms);
            let own = channel_needs(channel);
            let q = std::array::from_fn(|f| if own[f] { factors[f][k] } else { f64::NAN });
            let ln_q = ln_q_of_factors(channel, q);
            (rr_index_term(self.spec, channel, ln_q, pt), q)
        }))
    }

    /// `parts` at a run of points, four at a time: the index term point by point as there,
    /// ln D, ln f and the shares in lanes (`search::lanes`), which agree with `parts` to a few
    /// units in the last place (the refinement's model; `ln_f` stays the reference).
    pub fn parts_run(&mut self, points: &[EvalPoint], out: &mut Vec<LnFParts>) {
        for four in points.chunks(lanes::WIDTH) {
            let index = match self.ln_index_lanes(four) {
                Some(index) => index,
                None => std::array::from_fn(|k| {
                    four.get(k).map_or((0.0, [f64::NAN; 4]), |pt| {
                        self.ln_index(pt.channel, &pt.terms)
                    })
                }),
            };
            let ln_index = index.map(|x| x.0);
            let at = |f: &dyn Fn(&EvalPoint) -> f64| {
                f64x4::from(std::array::from_fn(|k| four.get(k).map_or(0.0, f)))
            };
            let tan2 = at(&|pt| pt.terms.tan2_th);
            let ln_1p_tan2 = at(&|pt| pt.terms.ln_1p_tan2);
            let ln_c_d = at(&|pt| ln_diffuse_scale(self.spec.convention, pt.channel));
            let (c0, c1, q) = (f64x4::splat(self.dc[0]), self.dc[1], f64x4::splat(self.q));
            let ln_1p_u = lanes::ln_1p(tan2 * c1);
            let ln_d = c0 + (ln_1p_tan2 + ln_1p_tan2) - q * ln_1p_u;
            let spec = f64x4::splat(self.ln_rho_s) + ln_d + f64x4::from(ln_index);
            let diffuse = f64x4::splat(self.ln_level) + ln_c_d;
            let (ln_f, [ws, wd]) = lanes::ln_f_shares(spec, diffuse);
            let lanes_of = |x: f64x4| x.to_array();
            let (ln_d, ln_1p_u, ln_c_d) = (lanes_of(ln_d), lanes_of(ln_1p_u), lanes_of(ln_c_d));
            let (ln_f, ws, wd, nan) = (
                lanes_of(ln_f),
                lanes_of(ws),
                lanes_of(wd),
                lanes_of(spec - diffuse),
            );
            for (k, pt) in four.iter().enumerate() {
                if nan[k].is_nan() {
                    // Both terms -inf (or a NaN): the scalar rules decide.
                    out.push(self.parts(pt.channel, &pt.terms));
                    continue;
                }
                out.push(LnFParts {
                    ln_d: ln_d[k],
                    ln_1p_u: ln_1p_u[k],
                    ln_index: ln_index[k],
                    ln_c_d: ln_c_d[k],
                    ln_rho_s: self.ln_rho_s,
                    u_per_tan2: c1,
                    ln_f: ln_f[k],
                    shares: [ws[k], wd[k]],
                    ln_q: index[k].1,
                });
            }
        }
    }

    /// eps - 1 of the parameters.
    pub fn em1(&self) -> C64 {
        self.em1
    }
}

/// ln f at one point and its parts (`ModelAt::parts`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LnFParts {
    /// ln D(th), the slope distribution at the point's half-angle (thesis Eq. 28).
    pub ln_d: f64,
    /// ln(1 + u), u = tan^2 th / (2 s^2).
    pub ln_1p_u: f64,
    /// `ln_index_term`: the index-dependent factor of the specular term, in log form.
    pub ln_index: f64,
    /// ln c_d, the channel's diffuse scale.
    pub ln_c_d: f64,
    /// ln rho_s of the parameters.
    pub ln_rho_s: f64,
    /// 1 / (2 s^2): u = tan^2 th times this.
    pub u_per_tan2: f64,
    /// ln f, the whole model (specular and diffuse terms) at the point.
    pub ln_f: f64,
    /// The specular and diffuse terms' shares of f: d ln f / d ln rho_s and / d ln rho_d.
    pub shares: [f64; 2],
    /// Eq. 27's ln Q factors [ss, sp, ps, pp] of the channel (NaN where not formed, and for
    /// the other models): the unpolarized sum's derivative weighs the four by them.
    pub ln_q: [f64; 4],
}

/// ln f from its parts: ln rho_s + ln D + ln_index_term and the diffuse term
/// ln(c_d rho_d / pi). WGSL: `ln_f_parts`.
pub fn ln_f_parts(ln_rho_s: f64, ln_d: f64, ln_index: f64, ln_diffuse: f64) -> f64 {
    log_sum_exp(ln_rho_s + ln_d + ln_index, ln_diffuse)
}

/// `ln_f_parts`'s ln f from the specular and diffuse terms in log form, a and b (the same
/// value, bit for bit), with their shares [e^a / f, e^b / f] from the same e^-|a - b|.
pub fn ln_f_and_shares(a: f64, b: f64) -> (f64, [f64; 2]) {
    let (ln_f, e) = log_sum_exp_and_ratio(a, b);
    let (large, small) = (1.0 / (1.0 + e), e / (1.0 + e));
    (
        ln_f,
        if a >= b {
            [large, small]
        } else {
            [small, large]
        },
    )
}

/// Damping of the scale solve's Gauss-Newton steps (Marquardt, relative to the diagonal).
pub const SCALE_DAMPING: f64 = 1e-3;
/// Added to the diagonal so that a term that contributes nothing anywhere gives a zero step.
pub const SCALE_TINY: f64 = 1e-30;
/// Largest move of ln rho_s or ln rho_d in one step of the scale solve.
pub const SCALE_STEP_MAX: f64 = 4.0;

/// exp's argument is kept above -EXP_ARG_MAX in `ln_f_weight` (and the WGSL `log_sum_exp`), so
/// that f32, in the WGSL twins, never overflows; the shaders hold the same constant
/// (tests/gpu_layout.rs).
pub const EXP_ARG_MAX: f64 = 88.0;

/// ln f and the specular share of f at a point, from s = ln(rho_s e^A) and t = ln(rho_d e^B)
/// (A = ln D + ln_index_term, B = ln(c_d / pi)): ln f = max(s, t) + ln(1 + e^-|s - t|) and
/// w = e^s / (e^s + e^t), which is d ln f / d ln rho_s (1 - w is d ln f / d ln rho_d).
/// WGSL: `ln_f_weight`.
pub fn ln_f_weight(s: f64, t: f64) -> (f64, f64) {
    let e = (-(s - t).abs().min(EXP_ARG_MAX)).exp();
    let inv = 1.0 / (1.0 + e);
    if s >= t {
        (s + (1.0 + e).ln(), inv)
    } else {
        (t + (1.0 + e).ln(), e * inv)
    }
}

/// One damped Gauss-Newton step in (ln rho_s, ln rho_d) from a pass's normal equations
/// h = (sum w_k ws_k^2, sum w_k ws_k wd_k, sum w_k wd_k^2), g = (sum w_k ws_k r_k,
/// sum w_k wd_k r_k), with ws, wd the shares of `ln_f_weight` and w_k the reweighting. The
/// damping scales with the diagonal, so a term that barely contributes (wd ~ 1e-9 everywhere)
/// still gets its Gauss-Newton step; a variable that is not free stays; each component is
/// clamped to +-SCALE_STEP_MAX (non-finite: 0). WGSL: `scale_step`.
pub fn scale_step(h: [f64; 3], g: [f64; 2], free: [bool; 2]) -> [f64; 2] {
    let h00 = h[0] * (1.0 + SCALE_DAMPING) + SCALE_TINY;
    let h11 = h[2] * (1.0 + SCALE_DAMPING) + SCALE_TINY;
    let (du, dv) = match free {
        [true, true] => {
            let det = h00 * h11 - h[1] * h[1];
            (
                (h[1] * g[1] - h11 * g[0]) / det,
                (h[1] * g[0] - h00 * g[1]) / det,
            )
        }
        [true, false] => (-g[0] / h00, 0.0),
        [false, true] => (0.0, -g[1] / h11),
        [false, false] => (0.0, 0.0),
    };
    [clamp_step(du), clamp_step(dv)]
}

/// Two terms whose bases are this close to collinear (det < SCALE_COLLINEAR * spp * sdd in
/// `linear_scales`) get the better one-term fit instead of the two-term one.
pub const SCALE_COLLINEAR: f64 = 1e-3;

/// The scale solve's start: the coefficients (alpha, beta) >= 0 of the two terms' bases P_k,
/// R_k (each term over the data, at a reference scale) that minimize the relative squared
/// error sum_k (alpha P_k + beta R_k - T_k)^2, T_k = 1 - the fixed terms over the data, and
/// that error. `m` = (sum P^2, sum P R, sum R^2, sum P T, sum R T, sum T^2); a term that is
/// not free has P = 0 (R = 0). Where the two-term solution has a coefficient <= 0 (or the
/// bases are collinear), the better one-term fit; a coefficient of 0 puts its scale at the
/// lower bound. None: no finite fit (the solve starts at the envelope). Every division and
/// comparison is guarded so that no NaN decides anything (the GPU twin may not order NaN).
/// WGSL: `linear_scales`.
pub fn linear_scales(m: [f64; 6], free: [bool; 2]) -> Option<(f64, f64, f64)> {
    let [spp, spr, srr, spt, srt, stt] = m;
    let ssr = |al: f64, be: f64| {
        stt - 2.0 * (al * spt + be * srt) + al * al * spp + 2.0 * al * be * spr + be * be * srr
    };
    let det = spp * srr - spr * spr;
    if free[0] && free[1] && spp > 0.0 && srr > 0.0 && det > SCALE_COLLINEAR * spp * srr {
        let al = (srr * spt - spr * srt) / det;
        let be = (spp * srt - spr * spt) / det;
        if al > 0.0 && be > 0.0 && al <= f64::MAX && be <= f64::MAX {
            return Some((al, be, ssr(al, be)));
        }
    }
    // One term alone (the other at its lower bound): the better of those with a positive
    // coefficient.
    let al = spt / if spp > 0.0 { spp } else { 1.0 };
    let be = srt / if srr > 0.0 { srr } else { 1.0 };
    let one_s =
        (free[0] && spp > 0.0 && al > 0.0 && al <= f64::MAX).then(|| (al, 0.0, ssr(al, 0.0)));
    let one_d =
        (free[1] && srr > 0.0 && be > 0.0 && be <= f64::MAX).then(|| (0.0, be, ssr(0.0, be)));
    match (one_s, one_d) {
        (Some(s), Some(d)) => Some(if d.2 < s.2 { d } else { s }),
        (s, d) => s.or(d),
    }
}

/// A step component within +-SCALE_STEP_MAX; NaN or inf gives 0. WGSL: `clamp_step`.
pub fn clamp_step(x: f64) -> f64 {
    if x.abs() <= f64::MAX {
        x.clamp(-SCALE_STEP_MAX, SCALE_STEP_MAX)
    } else {
        0.0
    }
}

/// ln(rho_d / pi), the diffuse level before the channel scale. WGSL: `ln_diffuse_level`.
pub fn ln_diffuse_level(rho_d: f64) -> f64 {
    rho_d.ln() - PI.ln()
}

/// ln f_ab at one point: the full model in f64. The search kernel composes the same parts on the GPU.
/// (Over many points at one parameter set, `ModelAt` shares the parts this forms.)
pub fn ln_f(spec: ModelSpec, p: &Params, channel: Channel, pt: &PointTerms) -> f64 {
    ModelAt::new(spec, p).ln_f(channel, pt)
}

/// |ln x - ln f| for one point: a term of the log error delta (thesis Eq. 29).
/// Non-finite ln f (the model is not finite and positive) gives +inf. WGSL: `abs_log_error`.
pub fn abs_log_error(ln_f: f64, ln_x: f64) -> f64 {
    let e = (ln_f - ln_x).abs();
    if e.is_finite() { e } else { f64::INFINITY }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every model's name (and its display, padded) reads back as that model; the labels are
    /// distinct; an unknown name is an error that lists the names.
    #[test]
    fn model_names_read_back() {
        for k in ModelKind::ALL {
            assert_eq!(k.name().parse::<ModelKind>(), Ok(k));
            assert_eq!(format!(" {k} ").parse::<ModelKind>(), Ok(k));
        }
        let labels: Vec<&str> = ModelKind::ALL.iter().map(|k| k.label()).collect();
        assert!(labels.iter().all(|l| !l.is_empty()));
        assert!((1..labels.len()).all(|i| !labels[..i].contains(&labels[i])));
        let err = "rr2".parse::<ModelKind>().unwrap_err();
        assert!(
            err.contains("'rr2'") && err.contains("priest-germer"),
            "{err}"
        );
    }

    /// `ln_index_term` (the search's tables) is ln f's index factor: f = rho_s D e^index +
    /// c_d rho_d / pi for every model, convention and channel, in and out of the plane.
    #[test]
    fn the_index_term_is_that_of_ln_f() {
        use crate::model::Geometry;
        use crate::model::distribution::ln_d;
        let p = Params::from_array([0.2, 3.0, 0.3, 2.5, 1.6, 0.05]);
        let em1 = eps_minus_one(p.n - 1.0, p.kappa);
        for (ti, ts, phi) in [(40.0, 20.0, 0.0), (30.0, 50.0, 140.0), (70.0, 80.0, 30.0)] {
            let pt = PointTerms::new(Geometry::from_degrees(ti, ts, phi));
            for kind in ModelKind::ALL {
                for convention in [Convention::Thesis, Convention::Mueller] {
                    let spec = ModelSpec { kind, convention };
                    for ch in Channel::ALL {
                        let index = ln_index_term(spec, ch, em1, &pt);
                        let diffuse = p.rho_d / PI * ln_diffuse_scale(convention, ch).exp();
                        let want =
                            p.rho_s * ln_d(p.s, p.q, pt.tan2_th).exp() * index.exp() + diffuse;
                        let got = ln_f(spec, &p, ch, &pt).exp();
                        assert!(
                            (got - want).abs() <= 1e-13 * want,
                            "{kind} {convention:?} {ch:?} at ({ti}, {ts}, {phi}): {got} against {want}"
                        );
                    }
                }
            }
        }
    }

    /// The codes are those the shaders' `MODEL` override documents ("0 rr (Eq. 27), 1 classic,
    /// 2 priest-germer"), in both shaders.
    #[test]
    fn model_codes_are_the_shaders() {
        for source in [
            include_str!("../../shaders/search.wgsl"),
            include_str!("../../shaders/evaluate.wgsl"),
        ] {
            let line = source
                .lines()
                .find(|l| l.contains("override MODEL:"))
                .expect("a MODEL override");
            let doc = line.split("//").nth(1).expect("its comment");
            let mut seen = 0;
            for pair in doc.split(',') {
                let mut words = pair.split_whitespace();
                let code: u32 = words.next().unwrap().parse().expect("a code");
                let kind: ModelKind = words.next().unwrap().parse().expect("a model name");
                assert_eq!(kind.code(), code, "{kind} in `{line}`");
                seen += 1;
            }
            assert_eq!(seen, ModelKind::ALL.len(), "`{line}`");
        }
    }
}
