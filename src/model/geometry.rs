//! Measurement geometry and the per-point quantities that do not depend on the parameters.
//!
//! Conventions (MODEL.md): angles in radians; in-plane rows carry a signed theta_s (> 0 on the
//! specular side) and phi_s = 0; w_i = (-sin ti, 0, cos ti), w_s = (sin ts cos ps, sin ts sin ps,
//! cos ts). The same formulas hold for a signed theta_s at any azimuth.

use super::channel::Channel;
use super::facet::{FacetCoefficients, FacetLimits, facet_coefficients};

/// One incident/scattered direction pair, radians.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Geometry {
    /// Incident polar angle theta_i from the surface normal, radians.
    pub theta_i: f64,
    /// Scattered polar angle theta_s, radians; signed in plane (> 0 on the specular side).
    pub theta_s: f64,
    /// Scattered azimuth phi_s from the forward in-plane direction, radians (0 in plane).
    pub phi_s: f64,
}

impl Geometry {
    /// A geometry from its angles in radians.
    pub fn new(theta_i: f64, theta_s: f64, phi_s: f64) -> Self {
        Self {
            theta_i,
            theta_s,
            phi_s,
        }
    }

    /// A geometry from its angles in degrees (stored in radians).
    pub fn from_degrees(theta_i_deg: f64, theta_s_deg: f64, phi_s_deg: f64) -> Self {
        Self::new(
            theta_i_deg.to_radians(),
            theta_s_deg.to_radians(),
            phi_s_deg.to_radians(),
        )
    }
}

/// Everything about one point that does not depend on the parameters, formed once in f64.
/// The GPU receives the same fields as f32 (`model::gpu::GpuPoint`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PointTerms {
    /// cos theta_i.
    pub cos_ti: f64,
    /// sin theta_i.
    pub sin_ti: f64,
    /// cos theta_s.
    pub cos_ts: f64,
    /// sin theta_s (negative for a signed in-plane theta_s < 0).
    pub sin_ts: f64,
    /// cos phi_s.
    pub cos_ps: f64,
    /// sin phi_s.
    pub sin_ps: f64,
    /// tan^2 th of the half vector, from its components (no tan of an angle near 90 degrees).
    pub tan2_th: f64,
    /// ln(1 + tan^2 th) = -2 ln cos th.
    pub ln_1p_tan2: f64,
    /// 2 ln(cos ti + cos ts): the (cos ti + cos ts)^-2 factor of Eq. 27, in log form.
    pub ln_cos_sum2: f64,
    /// cos td, the local incidence angle on the facet (|w_i + w_s| / 2).
    pub cos_td: f64,
    /// ln(G sigma) of the classic model: Blinn's G and sigma = 1 / (4 cos ti cos ts).
    pub ln_g_sigma: f64,
    /// cos ti cos ts cos ps - sin ti sin ts: the numerator x_pp of Q_pp at eps = 1 (in-plane
    /// cos(ti + ts), zero at ti + ts = 90 deg), formed here so that f32 keeps its digits.
    pub x_pp_vacuum: f64,
    /// cos ps - sin ti sin ts: the limit of x_pp / eps for |eps| -> inf (in-plane and near the
    /// specular direction at grazing angles it is ~cos^2 ti, far below 1).
    pub x_pp_conductor: f64,
    /// 2 ln |cos ps| and 2 ln |sin ps|: the azimuth factors of Q_ss and of Q_sp, Q_ps.
    pub ln_cos2_ps: f64,
    /// 2 ln |sin ps|: the azimuth factor of Q_sp and Q_ps (-inf in plane).
    pub ln_sin2_ps: f64,
    /// cos 2 td = w_i . w_s (the facet model's Fresnel r_p needs it; from cos td in f32 it
    /// would cancel near td = 45 degrees).
    pub cos_2td: f64,
    /// ln sigma = -ln(4 cos ti cos ts), the facet model's cross-section conversion.
    pub ln_sigma: f64,
    /// The facet model's coefficients [k_s, k_p] of T_ab = k_s r_s + k_p r_p per channel
    /// [ss, sp, ps, pp] (`model::facet`).
    pub facet: FacetCoefficients,
    /// The limits x_vac = k_p cos 2 td - k_s and x_cond = k_p - k_s of T_ab / (eps - 1) per
    /// channel, formed here because in f32 their terms cancel (`model::facet` module docs).
    pub facet_limits: [FacetLimits; 4],
}

impl PointTerms {
    /// Forms every term of the point at `g`.
    pub fn new(g: Geometry) -> Self {
        let (sin_ti, cos_ti) = g.theta_i.sin_cos();
        let (sin_ts, cos_ts) = g.theta_s.sin_cos();
        let (sin_ps, cos_ps) = g.phi_s.sin_cos();
        // w_i + w_s, with w_i = (-sin ti, 0, cos ti) and w_s = (sin ts cos ps, sin ts sin ps, cos ts).
        let hx = sin_ts * cos_ps - sin_ti;
        let hy = sin_ts * sin_ps;
        let hz = cos_ti + cos_ts;
        let hxy2 = hx * hx + hy * hy;
        let h2 = hxy2 + hz * hz;
        let tan2_th = hxy2 / (hz * hz);
        let cos_td = 0.5 * h2.sqrt();
        // cos th = hz / |h|, so 2 cos th / cos td = 4 hz / |h|^2.
        let two_cos_th_over_cos_td = 4.0 * hz / h2;
        let g_blinn = 1.0_f64
            .min(two_cos_th_over_cos_td * cos_ts)
            .min(two_cos_th_over_cos_td * cos_ti);
        let sigma = 1.0 / (4.0 * cos_ti * cos_ts);
        let w_i = [-sin_ti, 0.0, cos_ti];
        let w_s = [sin_ts * cos_ps, hy, cos_ts];
        let cos_2td = cos_ti * cos_ts - sin_ti * sin_ts * cos_ps;
        let facet = facet_coefficients(w_i, w_s, (cos_ps, sin_ps));
        Self {
            cos_ti,
            sin_ti,
            cos_ts,
            sin_ts,
            cos_ps,
            sin_ps,
            tan2_th,
            ln_1p_tan2: tan2_th.ln_1p(),
            ln_cos_sum2: 2.0 * hz.ln(),
            cos_td,
            ln_g_sigma: (g_blinn * sigma).ln(),
            x_pp_vacuum: cos_ti * cos_ts * cos_ps - sin_ti * sin_ts,
            x_pp_conductor: cos_ps - sin_ti * sin_ts,
            ln_cos2_ps: 2.0 * cos_ps.abs().ln(),
            ln_sin2_ps: 2.0 * sin_ps.abs().ln(),
            cos_2td,
            ln_sigma: sigma.ln(),
            facet,
            facet_limits: facet.map(|[k_s, k_p]| FacetLimits {
                x_vac: k_p * cos_2td - k_s,
                x_cond: k_p - k_s,
            }),
        }
    }

    /// The facet model's [k_s, k_p] of a polarized channel ([0, 0] for `Unpolarized`, whose
    /// |T|^2 needs none).
    pub fn facet_coefficients(&self, channel: Channel) -> [f64; 2] {
        match channel {
            Channel::Unpolarized => [0.0, 0.0],
            c => self.facet[c.code() as usize],
        }
    }

    /// The facet model's limits of T_ab / (eps - 1) of a polarized channel (zeros for
    /// `Unpolarized`).
    pub fn facet_limits(&self, channel: Channel) -> FacetLimits {
        match channel {
            Channel::Unpolarized => FacetLimits {
                x_vac: 0.0,
                x_cond: 0.0,
            },
            c => self.facet_limits[c.code() as usize],
        }
    }
}
