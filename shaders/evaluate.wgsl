// The model evaluator: one invocation per (parameter set, point) pair, writing ln f, ln Q of the
// channel (ln |T_ab|^2 for the facet model) and ln D. This is the GPU twin of `rrfit::model::ln_f` (src/model/brdf.rs), composed
// from the same shared functions as the search; `rrfit stability` compares the two on a grid of
// extreme parameters and geometries.
// Needs shared/complex.wgsl and shared/model.wgsl before it.
// Bindings and structs: keep in sync with src/gpu/evaluate.rs (tests/gpu_layout.rs checks).

// Specialization (pipeline-overridable constants; keys are the @id numbers, as in search.wgsl).
@id(0) override CHANNEL: u32 = 0u;    // 0 ss, 1 sp, 2 ps, 3 pp, 4 unpolarized, 5 per point
@id(1) override MODEL: u32 = 0u;      // 0 rr (Eq. 27), 1 classic, 2 priest-germer
@id(2) override CONVENTION: u32 = 0u; // 0 thesis, 1 mueller

const EVAL_CHANNEL_PER_POINT: u32 = 5u;
const EVAL_WG: u32 = 64u;

struct EvalConfig {
    n_params: u32,
    n_points: u32,
    wg_x: u32,      // workgroups per row of the dispatch grid
    _pad: u32,
}

// One parameter set. n enters as n - 1 (as the search passes it), so that n~ near 1 keeps
// its digits in f32: 1 + 1e-6 rounds to 1 + 9.5e-7 in f32, 1e-6 itself does not.
struct EvalParams {
    rho_d: f32,
    rho_s: f32,
    s: f32,
    q: f32,
    n_minus_1: f32,
    kappa: f32,
    _pad0: f32,
    _pad1: f32,
}

// What one pair produces.
struct EvalOut {
    ln_f: f32,
    ln_q: f32,
    ln_d: f32,
    _pad: f32,
}

@group(0) @binding(0) var<storage, read> config: EvalConfig;
@group(0) @binding(1) var<storage, read> points: array<GpuPoint>;
@group(0) @binding(2) var<storage, read> params: array<EvalParams>;
@group(0) @binding(3) var<storage, read_write> results: array<EvalOut>;

// Rust: ln_f (src/model/brdf.rs), operation for operation.
fn ln_f(p: EvalParams, channel: u32, pt: GpuPoint) -> f32 {
    let em1 = eps_minus_one(p.n_minus_1, p.kappa);
    let ln_d = ln_d_point(ln_d_consts(p.s, p.q), p.q, pt.tan2_th, pt.ln_1p_tan2);
    let ln_index = ln_index_term(MODEL, CONVENTION, channel, em1, pt);
    let ln_diffuse = ln_diffuse_level(p.rho_d) + ln_diffuse_scale(CONVENTION, channel);
    return ln_f_parts(safe_ln(p.rho_s), ln_d, ln_index, ln_diffuse);
}

// Rust: stability::ln_polarization_factor. ln Q_ab (rr, classic) or ln |T_ab|^2 (priest-germer).
fn ln_polarization_factor(channel: u32, em1: vec2<f32>, pt: GpuPoint) -> f32 {
    if MODEL == 2u {
        let k = facet_coefficients(channel, pt);
        let x = facet_limits(channel, pt);
        return ln_t2_channel(channel, em1, k.x, x, pt.cos_td, pt.cos_2td);
    }
    return ln_q_channel(channel, em1, pt);
}

@compute @workgroup_size(EVAL_WG)
fn evaluate(@builtin(workgroup_id) wid: vec3<u32>, @builtin(local_invocation_index) lid: u32) {
    let id = (wid.y * config.wg_x + wid.x) * EVAL_WG + lid;
    if id >= config.n_params * config.n_points {
        return;
    }
    let k = id / config.n_points;
    let pt = points[id % config.n_points];
    let p = params[k];
    let channel = select(CHANNEL, pt.channel, CHANNEL == EVAL_CHANNEL_PER_POINT);
    let em1 = eps_minus_one(p.n_minus_1, p.kappa);
    results[id] = EvalOut(
        ln_f(p, channel, pt),
        ln_polarization_factor(channel, em1, pt),
        ln_d_point(ln_d_consts(p.s, p.q), p.q, pt.tan2_th, pt.ln_1p_tan2),
        0.0,
    );
}
