//! The model's points as the shaders read them (`GpuPoint` of `shaders/shared/model.wgsl`,
//! checked against naga by `tests/gpu_layout.rs`), and the model evaluated on the GPU.

pub mod evaluate;

use bytemuck::{Pod, Zeroable};

use crate::model::brdf::ln_diffuse_scale;
use crate::model::{Convention, EvalPoint};

/// `CHANNEL` value that makes the shaders read each point's own channel (joint fits).
pub const CHANNEL_PER_POINT: u32 = 5;

/// One point: `PointTerms` in f32 plus ln x, the diffuse channel scale and the channel code.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, Pod, Zeroable)]
pub struct GpuPoint {
    /// `PointTerms::cos_ti`: cos theta_i.
    pub cos_ti: f32,
    /// `PointTerms::sin_ti`: sin theta_i.
    pub sin_ti: f32,
    /// `PointTerms::cos_ts`: cos theta_s.
    pub cos_ts: f32,
    /// `PointTerms::sin_ts`: sin theta_s (signed in plane).
    pub sin_ts: f32,
    /// `PointTerms::cos_ps`: cos phi_s.
    pub cos_ps: f32,
    /// `PointTerms::sin_ps`: sin phi_s.
    pub sin_ps: f32,
    /// `PointTerms::tan2_th`: tan^2 th of the half vector.
    pub tan2_th: f32,
    /// `PointTerms::ln_1p_tan2`: ln(1 + tan^2 th).
    pub ln_1p_tan2: f32,
    /// `PointTerms::ln_cos_sum2`: 2 ln(cos ti + cos ts).
    pub ln_cos_sum2: f32,
    /// `PointTerms::cos_td`: cos of the local incidence angle on the facet.
    pub cos_td: f32,
    /// `PointTerms::ln_g_sigma`: ln(G sigma) of the classic model.
    pub ln_g_sigma: f32,
    /// ln x, the log of the measured value (`EvalPoint::ln_x`).
    pub ln_x: f32,
    /// ln c_d of the point's channel under the convention (`brdf::ln_diffuse_scale`).
    pub ln_diffuse_scale: f32,
    /// `Channel::code` of the point's channel, read when `CHANNEL` is `CHANNEL_PER_POINT`.
    pub channel: u32,
    /// `PointTerms::x_pp_vacuum`: x_pp of Q_pp at eps = 1.
    pub x_pp_vacuum: f32,
    /// `PointTerms::x_pp_conductor`: the limit of x_pp / eps for |eps| -> inf.
    pub x_pp_conductor: f32,
    /// `PointTerms::cos_2td`: cos 2 td = w_i . w_s.
    pub cos_2td: f32,
    /// `PointTerms::ln_sigma`: ln sigma = -ln(4 cos ti cos ts).
    pub ln_sigma: f32,
    /// The facet model's [k_s, k_p] per channel (`PointTerms::facet`).
    pub k_ss_s: f32,
    /// k_p of channel ss.
    pub k_ss_p: f32,
    /// k_s of channel sp.
    pub k_sp_s: f32,
    /// k_p of channel sp.
    pub k_sp_p: f32,
    /// k_s of channel ps.
    pub k_ps_s: f32,
    /// k_p of channel ps.
    pub k_ps_p: f32,
    /// k_s of channel pp.
    pub k_pp_s: f32,
    /// k_p of channel pp.
    pub k_pp_p: f32,
    /// The facet model's x_vac, x_cond per channel (`PointTerms::facet_limits`).
    pub x_vac_ss: f32,
    /// x_cond of channel ss.
    pub x_cond_ss: f32,
    /// x_vac of channel sp.
    pub x_vac_sp: f32,
    /// x_cond of channel sp.
    pub x_cond_sp: f32,
    /// x_vac of channel ps.
    pub x_vac_ps: f32,
    /// x_cond of channel ps.
    pub x_cond_ps: f32,
    /// x_vac of channel pp.
    pub x_vac_pp: f32,
    /// x_cond of channel pp.
    pub x_cond_pp: f32,
}

impl GpuPoint {
    /// The point `p` in f32, with its diffuse channel scale under `convention`.
    pub fn new(p: &EvalPoint, convention: Convention) -> Self {
        let t = &p.terms;
        let k = t.facet.map(|c| c.map(|v| v as f32));
        let x = t.facet_limits.map(|l| [l.x_vac as f32, l.x_cond as f32]);
        Self {
            cos_ti: t.cos_ti as f32,
            sin_ti: t.sin_ti as f32,
            cos_ts: t.cos_ts as f32,
            sin_ts: t.sin_ts as f32,
            cos_ps: t.cos_ps as f32,
            sin_ps: t.sin_ps as f32,
            tan2_th: t.tan2_th as f32,
            ln_1p_tan2: t.ln_1p_tan2 as f32,
            ln_cos_sum2: t.ln_cos_sum2 as f32,
            cos_td: t.cos_td as f32,
            ln_g_sigma: t.ln_g_sigma as f32,
            ln_x: p.ln_x as f32,
            ln_diffuse_scale: ln_diffuse_scale(convention, p.channel) as f32,
            channel: p.channel.code(),
            x_pp_vacuum: t.x_pp_vacuum as f32,
            x_pp_conductor: t.x_pp_conductor as f32,
            cos_2td: t.cos_2td as f32,
            ln_sigma: t.ln_sigma as f32,
            k_ss_s: k[0][0],
            k_ss_p: k[0][1],
            k_sp_s: k[1][0],
            k_sp_p: k[1][1],
            k_ps_s: k[2][0],
            k_ps_p: k[2][1],
            k_pp_s: k[3][0],
            k_pp_p: k[3][1],
            x_vac_ss: x[0][0],
            x_cond_ss: x[0][1],
            x_vac_sp: x[1][0],
            x_cond_sp: x[1][1],
            x_vac_ps: x[2][0],
            x_cond_ps: x[2][1],
            x_vac_pp: x[3][0],
            x_cond_pp: x[3][1],
        }
    }
}
