// The candidate search: three entry points over one bind group.
//   index_table: T_index[j, p] = ln_index_term for index sample j (n - 1, kappa) at point p
//   shape_table: T_shape[m, p] = ln D for shape sample m (s, q) at point p
//   search:      one invocation per candidate (index sample j, shape sample m): the best
//                scale (rho_s, rho_d) of that row and its delta (solve_scale), and the best
//                candidate of each workgroup.
// Needs shared/complex.wgsl, shared/model.wgsl and shared/sequence.wgsl before it.
// Twin: src/search/cpu.rs. Bindings and Config: keep in sync with src/gpu/layout.rs.

// Specialization (pipeline-overridable constants; keys are the @id numbers).
@id(0) override CHANNEL: u32 = 0u;        // 0 ss, 1 sp, 2 ps, 3 pp, 4 unpolarized, 5 per point
@id(1) override MODEL: u32 = 0u;          // 0 rr (Eq. 27), 1 classic, 2 priest-germer
@id(2) override CONVENTION: u32 = 0u;     // 0 thesis, 1 mueller
@id(3) override HAS_DIFFUSE: bool = true; // false when rho_d is fixed at 0
@id(4) override WRITE_ALL: bool = false;  // also write every candidate's delta
// Map codes of the internal parameters (rho_d, rho_s, s, q, n - 1, kappa), 2 bits each:
// 0 fixed, 1 linear, 2 log, 3 solved by the scale solve (rho_d, rho_s) (ParamMap::code).
@id(5) override MAP_CODES: u32 = 0u;

const CHANNEL_PER_POINT: u32 = 5u;
const WG: u32 = 64u;

struct Config {
    n_points: u32,
    base: u32,          // first candidate of this dispatch
    count: u32,         // candidates in the whole search
    seed: u32,
    bits_shape: u32,
    bits_index: u32,
    wg_x: u32,          // workgroups per row of the dispatch grid
    pad0: u32,
    sampled: vec4<u32>, // x: bit mask of parameters that are sampled, per group (see group_units)
    map_a: array<vec4<f32>, 2>,
    map_b: array<vec4<f32>, 2>,
}

struct Best {
    delta: f32,
    index: u32,
    rho_d: f32,
    rho_s: f32,
}

// Storage, not uniform: lavapipe recompiles a shader for every new uniform value
// (gpu::context::layout_entries).
@group(0) @binding(0) var<storage, read> config: Config;
@group(0) @binding(1) var<storage, read> points: array<GpuPoint>;
@group(0) @binding(2) var<storage, read> fit: array<vec2<f32>>; // (ln x, ln(c_d / pi)) per point
@group(0) @binding(3) var<storage, read_write> t_index: array<f32>;
@group(0) @binding(4) var<storage, read_write> t_shape: array<f32>;
@group(0) @binding(5) var<storage, read_write> best: array<Best>;
@group(0) @binding(6) var<storage, read_write> scored: array<Best>; // every candidate (WRITE_ALL)

fn map_a(p: u32) -> f32 {
    return config.map_a[p / 4u][p % 4u];
}

fn map_b(p: u32) -> f32 {
    return config.map_b[p / 4u][p % 4u];
}

// Rust twin: ParamMap::value
fn map_value(p: u32, u: f32) -> f32 {
    let code = (MAP_CODES >> (2u * p)) & 3u;
    if code == 0u {
        return map_a(p);
    }
    if code == 1u {
        return map_a(p) + u * map_b(p);
    }
    return exp(map_a(p) + u * map_b(p));
}

// Rust twin: SearchPlan::group_units. Bit 2g of config.sampled.x: the group's first parameter is
// sampled, bit 2g+1: its second one. A group with only its second parameter sampled gives it
// the first dimension.
fn group_units(group: u32, sample: u32) -> vec2<f32> {
    let u = unit2(sample, group_seed(config.seed, group));
    let first = (config.sampled.x >> (2u * group)) & 1u;
    let second = (config.sampled.x >> (2u * group + 1u)) & 1u;
    if first == 0u && second == 1u {
        return vec2<f32>(0.5, u.x);
    }
    return u;
}

fn point_channel(pt: GpuPoint) -> u32 {
    return select(CHANNEL, pt.channel, CHANNEL == CHANNEL_PER_POINT);
}

fn linear_id(wid: vec3<u32>, lid: u32) -> u32 {
    return (wid.y * config.wg_x + wid.x) * WG + lid;
}

// Rust: index_table
@compute @workgroup_size(WG)
fn index_table(@builtin(workgroup_id) wid: vec3<u32>, @builtin(local_invocation_index) lid: u32) {
    let id = linear_id(wid, lid);
    let n_index = 1u << config.bits_index;
    if id >= n_index * config.n_points {
        return;
    }
    let j = id / config.n_points;
    let p = id % config.n_points;
    let u = group_units(2u, j);
    let em1 = eps_minus_one(map_value(4u, u.x), map_value(5u, u.y));
    let pt = points[p];
    t_index[id] = ln_index_term(MODEL, CONVENTION, point_channel(pt), em1, pt);
}

// Rust: shape_table. Stored point-major (t_shape[p * n_shape + m]): the 64 candidates of a
// workgroup read 64 consecutive entries.
@compute @workgroup_size(WG)
fn shape_table(@builtin(workgroup_id) wid: vec3<u32>, @builtin(local_invocation_index) lid: u32) {
    let id = linear_id(wid, lid);
    let n_shape = 1u << config.bits_shape;
    if id >= n_shape * config.n_points {
        return;
    }
    let m = id / config.n_points;
    let p = id % config.n_points;
    let u = group_units(1u, m);
    let s = map_value(2u, u.x);
    let q = map_value(3u, u.y);
    let pt = points[p];
    t_shape[p * n_shape + m] = ln_d_point(ln_d_consts(s, q), q, pt.tan2_th, pt.ln_1p_tan2);
}

// Rust twin: ParamMap::ln_range. ln bounds of rho_s (p = 1) or rho_d (p = 0): solved (map
// code 3) between map_a and map_b, otherwise the fixed value.
fn scale_range(p: u32) -> vec2<f32> {
    let code = (MAP_CODES >> (2u * p)) & 3u;
    if code == 3u {
        return vec2<f32>(map_a(p), map_b(p));
    }
    let v = safe_ln(map_a(p));
    return vec2<f32>(v, v);
}

struct Pass {
    l1: f32,
    h: vec3<f32>,
    g: vec2<f32>,
}

// Rust: scale_pass. One pass over a candidate (row_i: offset of its index row, m: its shape
// sample) at
// (u, v) = (ln rho_s, ln rho_d).
fn scale_pass(row_i: u32, m: u32, u: f32, v: f32, eta: f32) -> Pass {
    let n_shape = 1u << config.bits_shape;
    var out = Pass(0.0, vec3<f32>(0.0), vec2<f32>(0.0));
    for (var p = 0u; p < config.n_points; p++) {
        let x = fit[p];
        let a = t_shape[p * n_shape + m] + t_index[row_i + p];
        let b = select(neg_inf(), x.y, HAS_DIFFUSE);
        let fw = ln_f_weight(a + u, b + v);
        let r = fw.x - x.x;
        out.l1 += abs(r);
        let w = select(1.0, 1.0 / max(abs(r), eta), eta > 0.0);
        let ws = fw.y;
        let wd = 1.0 - ws;
        out.h += w * vec3<f32>(ws * ws, ws * wd, wd * wd);
        out.g += (w * r) * vec2<f32>(ws, wd);
    }
    return out;
}

struct StartSums {
    m0: vec3<f32>,
    m1: vec3<f32>,
}

// Rust: start_sums. The sums of linear_scales over a candidate's row, each free term's basis
// at its reference (us, vs) (the envelope), a fixed term at its value.
fn start_sums(row_i: u32, m: u32, us: f32, vs: f32, free: vec2<bool>) -> StartSums {
    let n_shape = 1u << config.bits_shape;
    var out = StartSums(vec3<f32>(0.0), vec3<f32>(0.0));
    for (var p = 0u; p < config.n_points; p++) {
        let x = fit[p];
        let a = t_shape[p * n_shape + m] + t_index[row_i + p];
        let b = select(neg_inf(), x.y, HAS_DIFFUSE);
        let ps0 = exp(a + us - x.x);
        let pd0 = exp(b + vs - x.x);
        let t = 1.0 - select(ps0, 0.0, free.x) - select(pd0, 0.0, free.y);
        let ps = select(0.0, ps0, free.x);
        let pd = select(0.0, pd0, free.y);
        out.m0 += vec3<f32>(ps * ps, ps * pd, pd * pd);
        out.m1 += vec3<f32>(ps * t, pd * t, t * t);
    }
    return out;
}

// Rust: solve_scale. Returns (delta, ln rho_s, ln rho_d).
fn solve_scale(row_i: u32, m: u32) -> vec3<f32> {
    let n_shape = 1u << config.bits_shape;
    let ur = scale_range(1u);
    let vr = scale_range(0u);
    let free = vec2<bool>(ur.y > ur.x, vr.y > vr.x);
    var u_env = pos_inf();
    var v_env = pos_inf();
    for (var p = 0u; p < config.n_points; p++) {
        let x = fit[p];
        let a = t_shape[p * n_shape + m] + t_index[row_i + p];
        let b = select(neg_inf(), x.y, HAS_DIFFUSE);
        u_env = min(u_env, x.x - a);
        v_env = min(v_env, x.x - b);
    }
    let n = f32(config.n_points);
    // A term that is zero at every point has no finite envelope: its basis is 0 at any
    // reference.
    let us = select(ur.x, u_env, free.x && u_env <= F32_MAX);
    let vs = select(vr.x, v_env, free.y && v_env <= F32_MAX);
    let passes = select(0u, SCALE_PASSES, free.x || free.y);
    var u = clamp(u_env, ur.x, ur.y);
    var v = clamp(v_env, vr.x, vr.y);
    var eta = 0.0;
    if passes > 0u {
        let sums = start_sums(row_i, m, us, vs, free);
        let start = linear_scales(sums.m0, sums.m1, free);
        if start.w > 0.0 {
            u = select(ur.x, clamp(us + log(start.x), ur.x, ur.y), start.x > 0.0);
            v = select(vr.x, clamp(vs + log(start.y), vr.x, vr.y), start.y > 0.0);
            eta = SCALE_IRLS_FLOOR * sqrt(max(start.z, 0.0) / n);
        }
    }
    var best = vec3<f32>(pos_inf(), u, v);
    var step = vec2<f32>(0.0);
    for (var k = 0u; k <= passes; k++) {
        let ps = scale_pass(row_i, m, u, v, eta);
        if ps.l1 < best.x {
            best = vec3<f32>(ps.l1, u, v);
            step = scale_step(ps.h, ps.g, free);
            eta = SCALE_IRLS_FLOOR * ps.l1 / n;
        } else {
            step = 0.5 * step;
        }
        u = clamp(best.y + step.x, ur.x, ur.y);
        v = clamp(best.z + step.y, vr.x, vr.y);
    }
    // NaN or inf in a sum (the model was not finite and positive somewhere): +inf.
    let delta = select(pos_inf(), best.x / n, best.x <= F32_MAX);
    return vec3<f32>(delta, best.y, best.z);
}

// Keep in sync with search::cpu::{SCALE_PASSES, SCALE_IRLS_FLOOR}.
const SCALE_PASSES: u32 = 5u;
const SCALE_IRLS_FLOOR: f32 = 0.1;

var<workgroup> group_best: array<Best, 64>;

// Rust: run
// One invocation per candidate; workgroup g holds candidates 64 g .. 64 g + 63 and reports
// their best (ties to the lower index, as on the CPU). Consecutive candidates share their
// index row (the shape sample is the low part of the index), so a workgroup reads one index
// row and 64 shape rows.
@compute @workgroup_size(WG)
fn search(@builtin(workgroup_id) wid: vec3<u32>, @builtin(local_invocation_index) lid: u32) {
    let g = config.base / WG + wid.y * config.wg_x + wid.x;
    let c = g * WG + lid;
    var mine = Best(pos_inf(), c, 0.0, 0.0);
    if c < config.count {
        let n = config.n_points;
        let m = c & ((1u << config.bits_shape) - 1u);
        // With 64 or more shape samples the workgroup shares one index row: computed from the
        // workgroup id alone, its loads are uniform (one load for all lanes on SIMD devices).
        var fit_c: vec3<f32>;
        if config.bits_shape >= 6u {
            fit_c = solve_scale(((g * WG) >> config.bits_shape) * n, m);
        } else {
            fit_c = solve_scale((c >> config.bits_shape) * n, m);
        }
        mine = Best(fit_c.x, c, exp(fit_c.z), exp(fit_c.y));
        if WRITE_ALL {
            scored[c] = mine;
        }
    }
    group_best[lid] = mine;
    workgroupBarrier();
    if lid == 0u && g * WG < config.count {
        var b = group_best[0];
        for (var l = 1u; l < WG; l++) {
            if group_best[l].delta < b.delta {
                b = group_best[l];
            }
        }
        best[g] = b;
    }
}
