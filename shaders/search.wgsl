// The candidate search: three entry points over one bind group.
//   index_table: T_index[j, p] = ln_index_term for index sample j (n - 1, kappa) at point p
//   shape_table: T_shape[m, p] = ln D for shape sample m (s, q) at point p
//   search:      one invocation per group of 64 candidates (j, m, l..l+63): loop over
//                points, deltas out, and the best candidate of the group.
// Needs shared/complex.wgsl, shared/model.wgsl and shared/sequence.wgsl before it.
// Twin: src/search/cpu.rs. Bindings and Config: keep in sync with src/gpu/layout.rs.

// Specialization (pipeline-overridable constants; keys are the @id numbers).
@id(0) override CHANNEL: u32 = 0u;        // 0 ss, 1 sp, 2 ps, 3 pp, 4 unpolarized, 5 per point
@id(1) override MODEL: u32 = 0u;          // 0 rr (Eq. 27), 1 classic
@id(2) override CONVENTION: u32 = 0u;     // 0 thesis, 1 mueller
@id(3) override HAS_DIFFUSE: bool = true; // false when rho_d is fixed at 0
@id(4) override WRITE_ALL: bool = false;  // also write every candidate's delta
// Map codes of the internal parameters (rho_d, rho_s, s, q, n - 1, kappa), 2 bits each:
// 0 fixed, 1 linear, 2 log (ParamMap::code).
@id(5) override MAP_CODES: u32 = 0u;

const CHANNEL_PER_POINT: u32 = 5u;
const WG: u32 = 64u;

struct Config {
    n_points: u32,
    base: u32,          // first candidate of this dispatch
    count: u32,         // candidates in the whole search
    seed: u32,
    bits_scale: u32,
    bits_shape: u32,
    bits_index: u32,
    wg_x: u32,          // workgroups per row of the dispatch grid
    sampled: vec4<u32>, // x: bit mask of parameters that are sampled, per group (see group_units)
    map_a: array<vec4<f32>, 2>,
    map_b: array<vec4<f32>, 2>,
}

struct Best {
    delta: f32,
    index: u32,
}

@group(0) @binding(0) var<uniform> config: Config;
@group(0) @binding(1) var<storage, read> points: array<GpuPoint>;
@group(0) @binding(2) var<storage, read> fit: array<vec2<f32>>; // (ln x, ln(c_d / pi)) per point
@group(0) @binding(3) var<storage, read_write> t_index: array<f32>;
@group(0) @binding(4) var<storage, read_write> t_shape: array<f32>;
@group(0) @binding(5) var<storage, read_write> best: array<Best>;
@group(0) @binding(6) var<storage, read_write> deltas: array<f32>;

fn map_a(p: u32) -> f32 {
    return config.map_a[p / 4u][p % 4u];
}

fn map_b(p: u32) -> f32 {
    return config.map_b[p / 4u][p % 4u];
}

// Rust: ParamMap::value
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

// Rust: ParamMap::ln_value
fn map_ln_value(p: u32, u: f32) -> f32 {
    let code = (MAP_CODES >> (2u * p)) & 3u;
    if code == 2u {
        return map_a(p) + u * map_b(p);
    }
    return safe_ln(map_value(p, u));
}

// Rust: SearchPlan::group_units. Bit 2g of config.sampled.x: the group's first parameter is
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

@compute @workgroup_size(64)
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

@compute @workgroup_size(64)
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
    t_shape[id] = ln_d_point(ln_d_consts(s, q), q, pt.tan2_th, pt.ln_1p_tan2);
}

// Candidates per invocation: one invocation scores 64 consecutive candidates and reports their
// best (one GroupBest). Keep in sync with search::WORKGROUP.
const GROUP: u32 = 64u;

// Rust: cpu::row_delta, for a group whose candidates lie in different (index, shape) rows
// (fewer than 64 scale samples): the mean of |ln x - ln f| of one candidate.
fn row_delta(row_i: u32, row_s: u32, rho_s: f32, rho_d: f32) -> f32 {
    let n = config.n_points;
    var sum = 0.0;
    for (var p = 0u; p < n; p++) {
        let x = fit[p];
        let a = t_shape[row_s + p] + t_index[row_i + p];
        let b = select(neg_inf(), x.y, HAS_DIFFUSE);
        sum += abs(ln_f_combine(ln_f_split(a, b), rho_s, rho_d) - x.x);
    }
    return sum;
}

// One invocation per group of 64 candidates. With at least 64 scale samples per (index,
// shape) row (bits_scale >= 6, the usual case) the group shares one row: each point's table
// entries are loaded and split (ln_f_split) once for all 64 candidates, which then cost one
// fused multiply-add and one log each (Rust twin: cpu::run with cpu::row_split).
@compute @workgroup_size(64)
fn search(@builtin(workgroup_id) wid: vec3<u32>, @builtin(local_invocation_index) lid: u32) {
    let g = config.base / GROUP + (wid.y * config.wg_x + wid.x) * WG + lid;
    let first = g * GROUP;
    if first >= config.count {
        return;
    }
    let k = min(GROUP, config.count - first);
    let bs = config.bits_scale;
    let bd = config.bits_shape;
    let n = config.n_points;
    var rho_s: array<f32, 64>;
    var rho_d: array<f32, 64>;
    var acc: array<f32, 64>;
    for (var l = 0u; l < k; l++) {
        let u = group_units(0u, (first + l) & ((1u << bs) - 1u));
        rho_d[l] = map_value(0u, u.x);
        rho_s[l] = map_value(1u, u.y);
        acc[l] = 0.0;
    }
    if bs >= 6u {
        let row_i = (first >> (bs + bd)) * n;
        let row_s = ((first >> bs) & ((1u << bd) - 1u)) * n;
        for (var p = 0u; p < n; p++) {
            let x = fit[p];
            let a = t_shape[row_s + p] + t_index[row_i + p];
            let split = ln_f_split(a, select(neg_inf(), x.y, HAS_DIFFUSE));
            for (var l = 0u; l < GROUP; l++) {
                acc[l] += abs(ln_f_combine(split, rho_s[l], rho_d[l]) - x.x);
            }
        }
    } else {
        for (var l = 0u; l < k; l++) {
            let c = first + l;
            acc[l] = row_delta((c >> (bs + bd)) * n, ((c >> bs) & ((1u << bd) - 1u)) * n, rho_s[l], rho_d[l]);
        }
    }
    // The best of the group; ties go to the lower index, as on the CPU. NaN or inf in a sum
    // (the model was not finite and positive somewhere) fails `sum <= F32_MAX`: +inf.
    var best_delta = pos_inf();
    var best_index = first;
    for (var l = 0u; l < k; l++) {
        let delta = select(pos_inf(), acc[l] / f32(n), acc[l] <= F32_MAX);
        if WRITE_ALL {
            deltas[first + l] = delta;
        }
        if delta < best_delta {
            best_delta = delta;
            best_index = first + l;
        }
    }
    best[g] = Best(best_delta, best_index);
}
