// Complex arithmetic on vec2<f32> (x = re, y = im).
// Twin of src/model/complex.rs: same functions, same order.

// Rust: c_add
fn c_add(a: vec2<f32>, b: vec2<f32>) -> vec2<f32> {
    return a + b;
}

// Rust: c_add_re
fn c_add_re(a: vec2<f32>, b: f32) -> vec2<f32> {
    return vec2<f32>(a.x + b, a.y);
}

// Rust: c_scale
fn c_scale(a: vec2<f32>, k: f32) -> vec2<f32> {
    return a * k;
}

// Rust: c_mul
fn c_mul(a: vec2<f32>, b: vec2<f32>) -> vec2<f32> {
    return vec2<f32>(a.x * b.x - a.y * b.y, a.x * b.y + a.y * b.x);
}

// Rust: c_div. a conj(b) / |b|^2.
fn c_div(a: vec2<f32>, b: vec2<f32>) -> vec2<f32> {
    let d = c_abs2(b);
    return vec2<f32>((a.x * b.x + a.y * b.y) / d, (a.y * b.x - a.x * b.y) / d);
}

// Rust: c_abs2
fn c_abs2(a: vec2<f32>) -> f32 {
    return a.x * a.x + a.y * a.y;
}

// Rust: c_ln_abs2. ln |a|^2 without forming |a|^2; -inf for 0.
fn c_ln_abs2(a: vec2<f32>) -> f32 {
    let x = abs(a.x);
    let y = abs(a.y);
    let m = max(x, y);
    if m == 0.0 {
        return bitcast<f32>(0xff800000u);
    }
    let r = min(x, y) / m;
    return 2.0 * log(m) + log(1.0 + r * r);
}

// Rust: c_sqrt. Principal root without cancellation.
fn c_sqrt(z: vec2<f32>) -> vec2<f32> {
    let r = sqrt(c_abs2(z));
    if r == 0.0 {
        return vec2<f32>(0.0, 0.0);
    }
    let t = sqrt((r + abs(z.x)) * 0.5);
    if z.x >= 0.0 {
        return vec2<f32>(t, z.y / (2.0 * t));
    }
    let sign = select(1.0, -1.0, z.y < 0.0);
    return vec2<f32>(abs(z.y) / (2.0 * t), sign * t);
}
