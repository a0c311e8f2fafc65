// The model in f32. Twin of src/model/{geometry,q,distribution,brdf}.rs: same function names,
// same order. Needs shared/complex.wgsl and shared/facet.wgsl before it.

const PI: f32 = 3.14159265358979;
const LN_2: f32 = 0.693147180559945;
const LN_PI: f32 = 1.1447298858494;
// Largest finite f32; anything beyond it (inf) or unordered (NaN) counts as not finite.
const F32_MAX: f32 = 3.40282347e38;

fn neg_inf() -> f32 {
    return bitcast<f32>(0xff800000u);
}

fn pos_inf() -> f32 {
    return bitcast<f32>(0x7f800000u);
}

// ln that gives -inf for 0 (WGSL leaves log(0) undefined); Rust: f64::ln.
fn safe_ln(x: f32) -> f32 {
    return select(log(x), neg_inf(), x <= 0.0);
}

// Rust: PointTerms (src/model/geometry.rs) plus what the search needs per point.
// Keep in sync with GpuPoint in src/gpu/layout.rs.
struct GpuPoint {
    cos_ti: f32,
    sin_ti: f32,
    cos_ts: f32,
    sin_ts: f32,
    cos_ps: f32,
    sin_ps: f32,
    tan2_th: f32,
    ln_1p_tan2: f32,
    ln_cos_sum2: f32,
    cos_td: f32,
    ln_g_sigma: f32,
    ln_x: f32,
    ln_diffuse_scale: f32,
    channel: u32,
    x_pp_vacuum: f32,
    x_pp_conductor: f32,
    cos_2td: f32,
    ln_sigma: f32,
    // The facet model's (k_s, k_p) per channel (PointTerms::facet).
    k_ss_s: f32,
    k_ss_p: f32,
    k_sp_s: f32,
    k_sp_p: f32,
    k_ps_s: f32,
    k_ps_p: f32,
    k_pp_s: f32,
    k_pp_p: f32,
    // The facet model's x_vac, x_cond per channel (PointTerms::facet_limits).
    x_vac_ss: f32,
    x_cond_ss: f32,
    x_vac_sp: f32,
    x_cond_sp: f32,
    x_vac_ps: f32,
    x_cond_ps: f32,
    x_vac_pp: f32,
    x_cond_pp: f32,
}

// Rust: PointTerms::facet_coefficients. (k_s, k_p) of a polarized channel, (0, 0) otherwise.
fn facet_coefficients(channel: u32, pt: GpuPoint) -> vec2<f32> {
    switch channel {
        case 0u: { return vec2<f32>(pt.k_ss_s, pt.k_ss_p); }
        case 1u: { return vec2<f32>(pt.k_sp_s, pt.k_sp_p); }
        case 2u: { return vec2<f32>(pt.k_ps_s, pt.k_ps_p); }
        case 3u: { return vec2<f32>(pt.k_pp_s, pt.k_pp_p); }
        default: { return vec2<f32>(0.0); }
    }
}

// Rust: PointTerms::facet_limits. (x_vac, x_cond) of a polarized channel, (0, 0) otherwise.
fn facet_limits(channel: u32, pt: GpuPoint) -> vec2<f32> {
    switch channel {
        case 0u: { return vec2<f32>(pt.x_vac_ss, pt.x_cond_ss); }
        case 1u: { return vec2<f32>(pt.x_vac_sp, pt.x_cond_sp); }
        case 2u: { return vec2<f32>(pt.x_vac_ps, pt.x_cond_ps); }
        case 3u: { return vec2<f32>(pt.x_vac_pp, pt.x_cond_pp); }
        default: { return vec2<f32>(0.0); }
    }
}

// ---- q.rs ----

// Rust: eps_minus_one
fn eps_minus_one(n_minus_1: f32, kappa: f32) -> vec2<f32> {
    let n = 1.0 + n_minus_1;
    return vec2<f32>(n_minus_1 * (n + 1.0) - kappa * kappa, 2.0 * n * kappa);
}

// Rust: root_a
fn root_a(em1: vec2<f32>, cos_t: f32) -> vec2<f32> {
    return c_sqrt(c_add_re(em1, cos_t * cos_t));
}

// Rust: x_pp. A_i A_s cos ps - eps sin ti sin ts without cancellation (see the Rust doc):
// x_pp_vacuum + (eps - 1) (x_pp_conductor + cos ps (R - 1)).
fn x_pp(em1: vec2<f32>, a_i: vec2<f32>, a_s: vec2<f32>, pt: GpuPoint) -> vec2<f32> {
    let d_cos = pt.cos_ti - pt.cos_ts;
    let d_a = c_div(vec2<f32>(d_cos * (pt.cos_ti + pt.cos_ts), 0.0), c_add(a_i, a_s));
    let r_minus_1 = c_div(
        c_add_re(c_mul(d_a, d_a), d_cos * d_cos),
        c_scale(c_add_re(c_mul(a_i, a_s), pt.cos_ti * pt.cos_ts), 2.0),
    );
    return c_add_re(c_mul(em1, c_add_re(c_scale(r_minus_1, pt.cos_ps), pt.x_pp_conductor)), pt.x_pp_vacuum);
}

// Rust: ln_q_all. Returns ln of (ss, sp, ps, pp).
fn ln_q_all(em1: vec2<f32>, pt: GpuPoint) -> vec4<f32> {
    let eps = c_add_re(em1, 1.0);
    let a_i = root_a(em1, pt.cos_ti);
    let a_s = root_a(em1, pt.cos_ts);
    let ln_ds_i = c_ln_abs2(c_add_re(a_i, pt.cos_ti));
    let ln_ds_s = c_ln_abs2(c_add_re(a_s, pt.cos_ts));
    let ln_dp_i = c_ln_abs2(c_add(c_scale(eps, pt.cos_ti), a_i));
    let ln_dp_s = c_ln_abs2(c_add(c_scale(eps, pt.cos_ts), a_s));
    let ln_e2 = c_ln_abs2(em1);
    let ln_cos2_ps = 2.0 * safe_ln(abs(pt.cos_ps));
    let ln_sin2_ps = 2.0 * safe_ln(abs(pt.sin_ps));
    let x_pp = x_pp(em1, a_i, a_s, pt);
    return vec4<f32>(
        ln_e2 + ln_cos2_ps - ln_ds_i - ln_ds_s,
        ln_e2 + c_ln_abs2(a_s) + ln_sin2_ps - ln_ds_i - ln_dp_s,
        ln_e2 + c_ln_abs2(a_i) + ln_sin2_ps - ln_dp_i - ln_ds_s,
        ln_e2 + c_ln_abs2(x_pp) - ln_dp_i - ln_dp_s,
    );
}

// (Rust's q_all is exp of ln_q_all, for `rrfit eval`; the shaders need only logarithms.)

// Rust: ln_q_channel. Channel codes: 0 ss, 1 sp, 2 ps, 3 pp, 4 unpolarized (Channel::code).
fn ln_q_channel(channel: u32, em1: vec2<f32>, pt: GpuPoint) -> f32 {
    let q = ln_q_all(em1, pt);
    switch channel {
        case 0u: { return q.x; }
        case 1u: { return q.y; }
        case 2u: { return q.z; }
        case 3u: { return q.w; }
        default: { return log_sum_exp(log_sum_exp(q.x, q.y), log_sum_exp(q.z, q.w)); }
    }
}

// Rust: ln_fresnel. Returns ln of (R_s, R_p).
fn ln_fresnel(em1: vec2<f32>, cos_t: f32, cos_2t: f32) -> vec2<f32> {
    let eps = c_add_re(em1, 1.0);
    let a = root_a(em1, cos_t);
    let ln_ds = c_ln_abs2(c_add_re(a, cos_t));
    let ln_dp = c_ln_abs2(c_add(c_scale(eps, cos_t), a));
    let ln_e2 = c_ln_abs2(em1);
    let xp = c_add_re(c_scale(em1, cos_t * cos_t), cos_2t);
    return vec2<f32>(ln_e2 - 2.0 * ln_ds, ln_e2 + c_ln_abs2(xp) - 2.0 * ln_dp);
}

// Rust: ln_fresnel_channel
fn ln_fresnel_channel(channel: u32, em1: vec2<f32>, cos_t: f32, cos_2t: f32) -> f32 {
    let r = ln_fresnel(em1, cos_t, cos_2t);
    switch channel {
        case 0u: { return r.x; }
        case 3u: { return r.y; }
        case 4u: { return log_sum_exp(r.x, r.y) - LN_2; }
        default: { return neg_inf(); }
    }
}

// exp's argument is kept above -EXP_ARG_MAX so that no inf reaches it (the same constant in
// model::brdf; tests/gpu_layout.rs holds them equal).
const EXP_ARG_MAX: f32 = 88.0;

// Rust: log_sum_exp.
fn log_sum_exp(a: f32, b: f32) -> f32 {
    let m = max(a, b);
    if m == neg_inf() {
        return m;
    }
    return m + log(1.0 + exp(-min(abs(a - b), EXP_ARG_MAX)));
}

// ---- distribution.rs ----

// Rust: ln_d_consts. Returns (ln(q-1) - ln(2 pi s^2), 1 / (2 s^2)).
fn ln_d_consts(s: f32, q: f32) -> vec2<f32> {
    let two_s2 = 2.0 * s * s;
    return vec2<f32>(log(q - 1.0) - log(PI * two_s2), 1.0 / two_s2);
}

// Rust: ln_d_point
fn ln_d_point(c: vec2<f32>, q: f32, tan2_th: f32, ln_1p_tan2: f32) -> f32 {
    return c.x + 2.0 * ln_1p_tan2 - q * log(1.0 + tan2_th * c.y);
}

// Rust: ln_d
fn ln_d(s: f32, q: f32, tan2_th: f32) -> f32 {
    return ln_d_point(ln_d_consts(s, q), q, tan2_th, log(1.0 + tan2_th));
}

// ---- brdf.rs ----

// Rust: ln_spec_scale (Eq. 27's; the classic and facet models have none). convention: 0 thesis,
// 1 mueller.
fn ln_spec_scale(convention: u32, channel: u32) -> f32 {
    return select(-LN_2, 0.0, convention == 1u && channel != 4u);
}

// Rust: ln_diffuse_scale (the search receives it per point, formed on the CPU).
fn ln_diffuse_scale(convention: u32, channel: u32) -> f32 {
    return select(0.0, -LN_2, convention == 1u && channel != 4u);
}

// Rust: ln_index_term
fn ln_index_term(model: u32, convention: u32, channel: u32, em1: vec2<f32>, pt: GpuPoint) -> f32 {
    if model == 0u {
        return ln_q_channel(channel, em1, pt) + ln_spec_scale(convention, channel)
            - pt.ln_cos_sum2;
    }
    if model == 2u {
        let k = facet_coefficients(channel, pt);
        let x = facet_limits(channel, pt);
        return ln_t2_channel(channel, em1, k.x, x, pt.cos_td, pt.cos_2td) + pt.ln_sigma;
    }
    return ln_fresnel_channel(channel, em1, pt.cos_td, pt.cos_2td) + pt.ln_g_sigma;
}

// Rust: ln_f_parts
fn ln_f_parts(ln_rho_s: f32, ln_d: f32, ln_index: f32, ln_diffuse: f32) -> f32 {
    return log_sum_exp(ln_rho_s + ln_d + ln_index, ln_diffuse);
}

const SCALE_DAMPING: f32 = 1e-3;
const SCALE_TINY: f32 = 1e-30;
const SCALE_STEP_MAX: f32 = 4.0;

// Rust: ln_f_weight. Returns (ln f, specular share w).
fn ln_f_weight(s: f32, t: f32) -> vec2<f32> {
    // Branch-free: the two cases differ only in which term leads.
    let e = exp(-min(abs(s - t), EXP_ARG_MAX));
    let inv = 1.0 / (1.0 + e);
    let spec_first = s >= t;
    return vec2<f32>(select(t, s, spec_first) + log(1.0 + e), select(e * inv, inv, spec_first));
}

// Rust: scale_step. h = (hss, hsd, hdd), g = (gs, gd), free = (ln rho_s, ln rho_d) free.
fn scale_step(h: vec3<f32>, g: vec2<f32>, free: vec2<bool>) -> vec2<f32> {
    let h00 = h.x * (1.0 + SCALE_DAMPING) + SCALE_TINY;
    let h11 = h.z * (1.0 + SCALE_DAMPING) + SCALE_TINY;
    var d = vec2<f32>(0.0, 0.0);
    if free.x && free.y {
        let det = h00 * h11 - h.y * h.y;
        d = vec2<f32>((h.y * g.y - h11 * g.x) / det, (h.y * g.x - h00 * g.y) / det);
    } else if free.x {
        d = vec2<f32>(-g.x / h00, 0.0);
    } else if free.y {
        d = vec2<f32>(0.0, -g.y / h11);
    }
    return vec2<f32>(clamp_step(d.x), clamp_step(d.y));
}

const SCALE_COLLINEAR: f32 = 1e-3;

// The scale solve's relative squared error at coefficients (al, be); m as in linear_scales.
fn scale_ssr(m0: vec3<f32>, m1: vec3<f32>, al: f32, be: f32) -> f32 {
    return m1.z - 2.0 * (al * m1.x + be * m1.y) + al * al * m0.x + 2.0 * al * be * m0.y
        + be * be * m0.z;
}

// Rust: linear_scales. m0 = (sum P^2, sum P R, sum R^2), m1 = (sum P T, sum R T, sum T^2).
// Returns (alpha, beta, ssr, ok): ok = 1 when there is a finite fit.
fn linear_scales(m0: vec3<f32>, m1: vec3<f32>, free: vec2<bool>) -> vec4<f32> {
    let det = m0.x * m0.z - m0.y * m0.y;
    if free.x && free.y && m0.x > 0.0 && m0.z > 0.0 && det > SCALE_COLLINEAR * m0.x * m0.z {
        let al = (m0.z * m1.x - m0.y * m1.y) / det;
        let be = (m0.x * m1.y - m0.y * m1.x) / det;
        if al > 0.0 && be > 0.0 && al <= F32_MAX && be <= F32_MAX {
            return vec4<f32>(al, be, scale_ssr(m0, m1, al, be), 1.0);
        }
    }
    // One term alone (the other at its lower bound): the better of those with a positive
    // coefficient.
    let al = m1.x / select(1.0, m0.x, m0.x > 0.0);
    let be = m1.y / select(1.0, m0.z, m0.z > 0.0);
    let ok_s = free.x && m0.x > 0.0 && al > 0.0 && al <= F32_MAX;
    let ok_d = free.y && m0.z > 0.0 && be > 0.0 && be <= F32_MAX;
    let ssr_s = scale_ssr(m0, m1, al, 0.0);
    let ssr_d = scale_ssr(m0, m1, 0.0, be);
    if ok_s && ok_d {
        if ssr_d < ssr_s {
            return vec4<f32>(0.0, be, ssr_d, 1.0);
        }
        return vec4<f32>(al, 0.0, ssr_s, 1.0);
    }
    if ok_s {
        return vec4<f32>(al, 0.0, ssr_s, 1.0);
    }
    if ok_d {
        return vec4<f32>(0.0, be, ssr_d, 1.0);
    }
    return vec4<f32>(0.0);
}

// Rust: clamp_step
fn clamp_step(x: f32) -> f32 {
    return select(0.0, clamp(x, -SCALE_STEP_MAX, SCALE_STEP_MAX), abs(x) <= F32_MAX);
}

// Rust: ln_diffuse_level
fn ln_diffuse_level(rho_d: f32) -> f32 {
    return safe_ln(rho_d) - LN_PI;
}

// Rust: abs_log_error. Not finite (inf or NaN) -> +inf.
fn abs_log_error(ln_f: f32, ln_x: f32) -> f32 {
    let e = abs(ln_f - ln_x);
    return select(pos_inf(), e, e <= F32_MAX);
}
