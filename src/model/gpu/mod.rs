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
    pub cos_ti: f32,
    pub sin_ti: f32,
    pub cos_ts: f32,
    pub sin_ts: f32,
    pub cos_ps: f32,
    pub sin_ps: f32,
    pub tan2_th: f32,
    pub ln_1p_tan2: f32,
    pub ln_cos_sum2: f32,
    pub cos_td: f32,
    pub ln_g_sigma: f32,
    pub ln_x: f32,
    pub ln_diffuse_scale: f32,
    pub channel: u32,
    pub x_pp_vacuum: f32,
    pub x_pp_conductor: f32,
    pub cos_2td: f32,
    pub ln_sigma: f32,
    /// The facet model's [k_s, k_p] per channel (`PointTerms::facet`).
    pub k_ss_s: f32,
    pub k_ss_p: f32,
    pub k_sp_s: f32,
    pub k_sp_p: f32,
    pub k_ps_s: f32,
    pub k_ps_p: f32,
    pub k_pp_s: f32,
    pub k_pp_p: f32,
    /// The facet model's x_vac, x_cond per channel (`PointTerms::facet_limits`).
    pub x_vac_ss: f32,
    pub x_cond_ss: f32,
    pub x_vac_sp: f32,
    pub x_cond_sp: f32,
    pub x_vac_ps: f32,
    pub x_cond_ps: f32,
    pub x_vac_pp: f32,
    pub x_cond_pp: f32,
}

impl GpuPoint {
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
