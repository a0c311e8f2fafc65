// The Priest-Germer facet model's Fresnel part in f32. Twin of src/model/facet.rs: same
// function names, same order (facet_coefficients is formed per point in f64 and arrives in
// GpuPoint). Needs shared/complex.wgsl before it.

const FACET_LN_2: f32 = 0.693147180559945;

// Rust: facet_amplitudes. Returns (r_s / (eps - 1), r_p / (eps - 1)) as two complex numbers.
fn facet_amplitudes(em1: vec2<f32>, cos_b: f32, cos_2b: f32) -> vec4<f32> {
    let eps = c_add_re(em1, 1.0);
    let a = c_sqrt(c_add_re(em1, cos_b * cos_b));
    let ds = c_add_re(a, cos_b);
    let dp = c_add(c_scale(eps, cos_b), a);
    let xp = c_add_re(c_scale(em1, cos_b * cos_b), cos_2b);
    return vec4<f32>(c_div(vec2<f32>(-1.0, 0.0), c_mul(ds, ds)), c_div(xp, c_mul(dp, dp)));
}

// Rust: ln_abs2_sum. ln(|a|^2 + |b|^2), scaled by the largest part.
fn ln_abs2_sum(a: vec2<f32>, b: vec2<f32>) -> f32 {
    let m = max(max(abs(a.x), abs(a.y)), max(abs(b.x), abs(b.y)));
    if m == 0.0 {
        return bitcast<f32>(0xff800000u);
    }
    let u = a / m;
    let v = b / m;
    return 2.0 * log(m) + log(dot(u, u) + dot(v, v));
}

// Rust: ln_t2_channel. k = (k_s, k_p) of the channel (unused for unpolarized, code 4).
fn ln_t2_channel(channel: u32, em1: vec2<f32>, k: vec2<f32>, cos_b: f32, cos_2b: f32) -> f32 {
    let r = facet_amplitudes(em1, cos_b, cos_2b);
    let ln_e2 = c_ln_abs2(em1);
    if channel == 4u {
        return ln_e2 + ln_abs2_sum(r.xy, r.zw) - FACET_LN_2;
    }
    return ln_e2 + c_ln_abs2(c_add(c_scale(r.xy, k.x), c_scale(r.zw, k.y)));
}
