//! ln f of the thesis model (Eq. 27) and of the classic microfacet model (Eqs. 13-15), formed as
//! a log-sum-exp of the specular and diffuse terms. WGSL twin: `shaders/shared/model.wgsl`.
//!
//! Eq. 27:   f = rho_s D(th) (c_s Q_ab) / (cos ti + cos ts)^2 + c_d rho_d / pi
//! classic:  f = rho_s G D(th) F_ab(td) sigma + c_d rho_d / pi,  sigma = 1 / (4 cos ti cos ts)
//!
//! c_s, c_d are the channel scales of the convention (MODEL.md): thesis c_s = 1/2, c_d = 1;
//! Mueller-consistent: polarized c_s = 1, c_d = 1/2; unpolarized c_s = 1/2, c_d = 1. The
//! classic model's Fresnel factor is a reflectance already (R_s, R_p, mean), so c_s = 1 there.

use std::f64::consts::{LN_2, PI};
use std::fmt;
use std::str::FromStr;

use super::channel::{Channel, Convention};
use super::complex::C64;
use super::distribution::{ln_d_consts, ln_d_point};
use super::geometry::PointTerms;
use super::params::Params;
pub use super::q::log_sum_exp;
use super::q::{eps_minus_one, ln_fresnel_channel, ln_q_channel};

/// Which model is fitted.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ModelKind {
    /// Thesis Eq. 27 with the Rayleigh-Rice polarization factor.
    #[default]
    Rr,
    /// The classic microfacet model (Blinn G, Fresnel F, sigma).
    Classic,
}

impl ModelKind {
    pub fn name(self) -> &'static str {
        match self {
            ModelKind::Rr => "rr",
            ModelKind::Classic => "classic",
        }
    }
    /// Keep in sync with the `MODEL` override in `shaders/shared/model.wgsl`.
    pub fn code(self) -> u32 {
        match self {
            ModelKind::Rr => 0,
            ModelKind::Classic => 1,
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
        match s.trim() {
            "rr" => Ok(ModelKind::Rr),
            "classic" => Ok(ModelKind::Classic),
            other => Err(format!("unknown model '{other}' (expected rr or classic)")),
        }
    }
}

/// The model and the channel convention together.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
pub struct ModelSpec {
    pub kind: ModelKind,
    pub convention: Convention,
}

/// ln c_s, the specular channel scale. WGSL: `ln_spec_scale`.
pub fn ln_spec_scale(kind: ModelKind, convention: Convention, channel: Channel) -> f64 {
    match (kind, convention, channel) {
        (ModelKind::Classic, _, _) => 0.0,
        (ModelKind::Rr, Convention::Mueller, c) if c.is_polarized() => 0.0,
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
/// Eq. 27: ln(c_s Q_ab) - 2 ln(cos ti + cos ts); classic: ln(F_ab(td)) + ln(G sigma).
/// Depends on (n, kappa) only. WGSL: `ln_index_term`.
pub fn ln_index_term(spec: ModelSpec, channel: Channel, em1: C64, pt: &PointTerms) -> f64 {
    match spec.kind {
        ModelKind::Rr => {
            ln_q_channel(channel, em1, pt) + ln_spec_scale(spec.kind, spec.convention, channel)
                - pt.ln_cos_sum2
        }
        ModelKind::Classic => ln_fresnel_channel(channel, em1, pt.cos_td) + pt.ln_g_sigma,
    }
}

/// ln f from its parts: ln rho_s + ln D + ln_index_term and the diffuse term
/// ln(c_d rho_d / pi). WGSL: `ln_f_parts`.
pub fn ln_f_parts(ln_rho_s: f64, ln_d: f64, ln_index: f64, ln_diffuse: f64) -> f64 {
    log_sum_exp(ln_rho_s + ln_d + ln_index, ln_diffuse)
}

/// The candidate-independent half of ln f at a point, for a search whose candidates share
/// A = ln D + ln_index_term and B = ln(c_d / pi) and differ in rho_s, rho_d:
/// f = rho_s e^A + rho_d e^B = e^shift (hi + lo w), with (hi, lo) = (rho_s, rho_d) when
/// `spec_first` (A >= B) and (rho_d, rho_s) otherwise, and w = e^-|A - B| <= 1, so that
/// neither factor can overflow. Returns (shift, w, spec_first). WGSL: `ln_f_split`.
pub fn ln_f_split(a: f64, b: f64) -> (f64, f64, bool) {
    let spec_first = a >= b;
    let shift = if spec_first { a } else { b };
    (shift, (-(a - b).abs().min(88.0)).exp(), spec_first)
}

/// ln f of one candidate from the split of `ln_f_split`: one fused multiply-add and one ln.
/// WGSL: `ln_f_combine`.
pub fn ln_f_combine(split: (f64, f64, bool), rho_s: f64, rho_d: f64) -> f64 {
    let (shift, w, spec_first) = split;
    let (hi, lo) = if spec_first {
        (rho_s, rho_d)
    } else {
        (rho_d, rho_s)
    };
    shift + lo.mul_add(w, hi).ln()
}

/// ln(rho_d / pi), the diffuse level before the channel scale. WGSL: `ln_diffuse_level`.
pub fn ln_diffuse_level(rho_d: f64) -> f64 {
    rho_d.ln() - PI.ln()
}

/// ln f_ab at one point: the full model in f64. The search kernel composes the same parts on the GPU.
pub fn ln_f(spec: ModelSpec, p: &Params, channel: Channel, pt: &PointTerms) -> f64 {
    let em1 = eps_minus_one(p.n - 1.0, p.kappa);
    let ln_d = ln_d_point(ln_d_consts(p.s, p.q), p.q, pt.tan2_th, pt.ln_1p_tan2);
    let ln_index = ln_index_term(spec, channel, em1, pt);
    let ln_diffuse = ln_diffuse_level(p.rho_d) + ln_diffuse_scale(spec.convention, channel);
    ln_f_parts(p.rho_s.ln(), ln_d, ln_index, ln_diffuse)
}

/// |ln x - ln f| for one point: a term of the log error delta (thesis Eq. 29).
/// Non-finite ln f (the model is not finite and positive) gives +inf. WGSL: `abs_log_error`.
pub fn abs_log_error(ln_f: f64, ln_x: f64) -> f64 {
    let e = (ln_f - ln_x).abs();
    if e.is_finite() { e } else { f64::INFINITY }
}
