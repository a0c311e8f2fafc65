//! The Hyper-Cauchy slope distribution (thesis Eq. 28), in log space.
//!
//! D(th) = (q - 1) a^(2q-2) / (pi cos^4 th (a^2 + tan^2 th)^q), a = s sqrt 2. Written as
//! ln D = ln(q - 1) - ln(2 pi s^2) + 2 ln(1 + tan^2 th) - q ln(1 + tan^2 th / (2 s^2)),
//! which equals MODEL.md's form exactly but avoids subtracting two large logarithms
//! ((2q - 2) ln(s sqrt2) and q ln(2 s^2 + tan^2 th) are each ~ -120 for s = 0.001, q = 10).
//! WGSL twin: `shaders/shared/model.wgsl`.

use std::f64::consts::PI;

/// The per-candidate part of ln D: [ln(q-1) - ln(2 pi s^2), 1 / (2 s^2)]. WGSL: `ln_d_consts`.
pub fn ln_d_consts(s: f64, q: f64) -> [f64; 2] {
    let two_s2 = 2.0 * s * s;
    [(q - 1.0).ln() - (PI * two_s2).ln(), 1.0 / two_s2]
}

/// ln D at a point from the candidate constants. WGSL: `ln_d_point`.
pub fn ln_d_point(c: [f64; 2], q: f64, tan2_th: f64, ln_1p_tan2: f64) -> f64 {
    ln_d_point_and_ln_1p_u(c, q, tan2_th, ln_1p_tan2).0
}

/// `ln_d_point` and the ln(1 + u), u = tan^2 th / (2 s^2), it is formed from (which
/// d ln D / dq = 1 / (q - 1) - ln(1 + u) needs too).
pub fn ln_d_point_and_ln_1p_u(c: [f64; 2], q: f64, tan2_th: f64, ln_1p_tan2: f64) -> (f64, f64) {
    let ln_1p_u = (tan2_th * c[1]).ln_1p();
    (c[0] + 2.0 * ln_1p_tan2 - q * ln_1p_u, ln_1p_u)
}

/// ln D(th) for width s and shape q, given tan^2 th. WGSL: `ln_d`.
pub fn ln_d(s: f64, q: f64, tan2_th: f64) -> f64 {
    ln_d_point(ln_d_consts(s, q), q, tan2_th, tan2_th.ln_1p())
}
