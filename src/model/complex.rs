//! Complex arithmetic written out by hand, so that the WGSL twin (`shaders/shared/complex.wgsl`,
//! `vec2<f32>`) can follow it operation for operation.

/// A complex number `re + i im`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct C64 {
    /// The real part.
    pub re: f64,
    /// The imaginary part.
    pub im: f64,
}

impl C64 {
    /// `re + i im`.
    pub const fn new(re: f64, im: f64) -> Self {
        Self { re, im }
    }
}

/// WGSL: `c_add`.
pub fn c_add(a: C64, b: C64) -> C64 {
    C64::new(a.re + b.re, a.im + b.im)
}

/// WGSL: `c_add_re`.
pub fn c_add_re(a: C64, b: f64) -> C64 {
    C64::new(a.re + b, a.im)
}

/// WGSL: `c_scale`.
pub fn c_scale(a: C64, k: f64) -> C64 {
    C64::new(a.re * k, a.im * k)
}

/// WGSL: `c_mul`.
pub fn c_mul(a: C64, b: C64) -> C64 {
    C64::new(a.re * b.re - a.im * b.im, a.re * b.im + a.im * b.re)
}

/// a / b, as a conj(b) / |b|^2 (within the thesis bounds the model's divisors lie between
/// ~3e-3 and ~4e4 in modulus, so |b|^2 stays far inside the f32 range). WGSL: `c_div`.
pub fn c_div(a: C64, b: C64) -> C64 {
    let d = c_abs2(b);
    C64::new(
        (a.re * b.re + a.im * b.im) / d,
        (a.im * b.re - a.re * b.im) / d,
    )
}

/// |a|^2. WGSL: `c_abs2`.
pub fn c_abs2(a: C64) -> f64 {
    a.re * a.re + a.im * a.im
}

/// ln |a|^2, without forming |a|^2 where that could underflow or overflow; -inf for 0.
/// In f64 |a|^2 is safe for |a| between 1e-150 and 1e150, which covers every factor of the
/// model within Table 2's bounds, so it is formed directly there (one ln; the scaled form
/// below, which the f32 twin always needs, costs a ln and a ln_1p). WGSL: `c_ln_abs2`.
pub fn c_ln_abs2(a: C64) -> f64 {
    let (x, y) = (a.re.abs(), a.im.abs());
    let m = x.max(y);
    if m > 1e-150 && m < 1e150 {
        return (x * x + y * y).ln();
    }
    if m == 0.0 {
        return f64::NEG_INFINITY;
    }
    let r = x.min(y) / m;
    2.0 * m.ln() + (r * r).ln_1p()
}

/// Principal square root without cancellation: the larger of the two parts is formed from
/// (|z| + |re|)/2 and the other one from im / (2 * larger). WGSL: `c_sqrt`.
pub fn c_sqrt(z: C64) -> C64 {
    let r = c_abs2(z).sqrt();
    if r == 0.0 {
        return C64::new(0.0, 0.0);
    }
    let t = ((r + z.re.abs()) * 0.5).sqrt();
    if z.re >= 0.0 {
        C64::new(t, z.im / (2.0 * t))
    } else {
        // Principal branch: the imaginary part takes the sign of z.im (+ for a zero im).
        let sign = if z.im < 0.0 { -1.0 } else { 1.0 };
        C64::new(z.im.abs() / (2.0 * t), sign * t)
    }
}
