//! Four points at a time for the CPU twin's scale solve and the refinement's model
//! (`wide::f64x4`): e^x and ln x as lane polynomials instead of libm's scalar calls, and
//! `ln_f_weight` and the shares of f without their branches. The
//! functions agree with `f64::exp` and `f64::ln` to a few units in the last place
//! (`EXP_ULPS`, `LN_ULPS` in the tests), so the twin's sums change only in their rounding
//! and order (four partial sums).

use wide::{CmpGe, CmpLe, CmpLt, f64x4, u64x4};

use crate::model::brdf::EXP_ARG_MAX;

/// Points per lane vector.
pub const WIDTH: usize = 4;

/// The instructions the lanes take in this build: `wide` picks its layout when it is
/// compiled, from the target features (`.cargo/config.toml` builds for the CPU at hand).
pub const fn instructions() -> &'static str {
    if cfg!(target_feature = "avx") {
        "256-bit AVX"
    } else if cfg!(target_feature = "sse2") {
        "2 x 128-bit SSE2"
    } else if cfg!(all(target_feature = "neon", target_arch = "aarch64")) {
        "2 x 128-bit NEON"
    } else if cfg!(target_feature = "simd128") {
        "2 x 128-bit WebAssembly SIMD"
    } else {
        "scalar"
    }
}

/// A note when the CPU has AVX but this build's lanes do not take it (RUSTFLAGS set in the
/// environment replaces `.cargo/config.toml`'s flags): such a build searches about half as
/// fast (bench/README.md, "Session 19").
pub fn build_note() -> Option<String> {
    #[cfg(target_arch = "x86_64")]
    let cpu_has_avx = std::arch::is_x86_feature_detected!("avx");
    #[cfg(not(target_arch = "x86_64"))]
    let cpu_has_avx = false;
    missed_avx_note(cpu_has_avx, cfg!(target_feature = "avx"))
}

fn missed_avx_note(cpu_has_avx: bool, build_has_avx: bool) -> Option<String> {
    (cpu_has_avx && !build_has_avx).then(|| {
        format!(
            "this CPU has AVX but this build's lanes are {}: built for the CPU (.cargo/config.toml, \
             which a RUSTFLAGS setting replaces) the CPU twin searches about twice as fast",
            instructions()
        )
    })
}

const LN2_HI: f64 = 0.693_145_751_953_125;
const LN2_LO: f64 = 1.428_606_820_309_417_2e-6;
/// `wide`'s e^x agrees with libm's on this range (normal results; it gives 0 past 708.39).
const EXP_FAST: (f64, f64) = (-708.0, 708.0);
/// Below this e^x rounds to 0 in f64.
const EXP_ZERO_BELOW: f64 = -746.0;
const MANTISSA_MASK: u64 = 0x000F_FFFF_FFFF_FFFF;
/// 1/3, 1/5, ..., 1/19: (atanh(s) / s - 1) / z = 1/3 + z/5 + ... in z = s^2.
const ATANH_SERIES: [f64; 9] = [
    1.0 / 3.0,
    1.0 / 5.0,
    1.0 / 7.0,
    1.0 / 9.0,
    1.0 / 11.0,
    1.0 / 13.0,
    1.0 / 15.0,
    1.0 / 17.0,
    1.0 / 19.0,
];
const TWO_52: f64 = 4_503_599_627_370_496.0;

/// The four values of `x` from `start`, padded with 0 past its end.
#[inline(always)]
pub fn load(x: &[f64], start: usize) -> f64x4 {
    match x.get(start..start + WIDTH) {
        Some(v) => f64x4::from([v[0], v[1], v[2], v[3]]),
        None => f64x4::from(std::array::from_fn(|k| {
            x.get(start + k).copied().unwrap_or(0.0)
        })),
    }
}

/// The lanes below `live` set, the rest clear: the mask of a padded last load.
#[inline(always)]
fn live_lanes(live: usize) -> f64x4 {
    let v: [f64; WIDTH] = std::array::from_fn(|k| if k < live { 1.0 } else { 0.0 });
    f64x4::from(v).cmp_ge(f64x4::ONE)
}

/// The N sums over `len` points of the terms that `terms(start)` gives for the four points
/// from `start`: each sum kept in four lanes, the lanes past the end left out, and the lanes
/// added in one fixed order at the end, (x0 + x1) + (x2 + x3).
#[inline(always)]
pub fn sum_points<const N: usize>(
    len: usize,
    mut terms: impl FnMut(usize) -> [f64x4; N],
) -> [f64; N] {
    let mut acc = [f64x4::ZERO; N];
    for start in (0..len).step_by(WIDTH) {
        let t = terms(start);
        let live = len - start;
        let mask = (live < WIDTH).then(|| live_lanes(live));
        for (acc, t) in acc.iter_mut().zip(t) {
            *acc += mask.map_or(t, |m| m.blend(t, f64x4::ZERO));
        }
    }
    acc.map(|x| {
        let v = x.to_array();
        (v[0] + v[1]) + (v[2] + v[3])
    })
}

#[inline(always)]
fn bits(x: f64x4) -> u64x4 {
    bytemuck::cast(x)
}

#[inline(always)]
fn from_bits(x: u64x4) -> f64x4 {
    bytemuck::cast(x)
}

/// e^x: `wide`'s exp (Cody-Waite reduction, a degree-13 polynomial) where it agrees with
/// libm's, that is for a vector whose lanes are all within the normal range or below e^x's
/// underflow to 0; a vector with a lane that is NaN, +inf or past those goes to `f64::exp`
/// lane by lane.
#[inline(always)]
pub fn exp(x: f64x4) -> f64x4 {
    let zero = x.cmp_lt(f64x4::splat(EXP_ZERO_BELOW));
    let fast = x.cmp_ge(f64x4::splat(EXP_FAST.0)) & x.cmp_le(f64x4::splat(EXP_FAST.1));
    if (fast | zero).move_mask() != 0b1111 {
        return each_lane(x, f64::exp);
    }
    zero.blend(f64x4::ZERO, x.exp())
}

/// ln x of lanes that are all positive normal numbers: x = 2^e m with m in [sqrt(1/2),
/// sqrt(2)), ln m = 2 atanh(s) with s = (m - 1) / (m + 1) (|s| <= 0.172) by its series to s^19
/// (truncation below 3e-17). (`wide`'s own ln carries ln 2 to f32's precision: 1.6e-13 off in
/// ln 1.5.)
#[inline(always)]
pub fn ln_normal(x: f64x4) -> f64x4 {
    let b = bits(x);
    let biased = from_bits((b >> 52) | bits(f64x4::splat(TWO_52)));
    let e = biased - f64x4::splat(TWO_52 + 1023.0);
    let m = from_bits((b & u64x4::splat(MANTISSA_MASK)) | bits(f64x4::ONE));
    ln_reduced(m, e)
}

/// `ln_normal` of lanes within [1, 2] (1 + e^-|s - t| in ln f), without the exponent's
/// extraction: there it is 0 and the mantissa is x itself, so the values are the same.
#[inline(always)]
fn ln_one_to_two(x: f64x4) -> f64x4 {
    ln_reduced(x, f64x4::ZERO)
}

/// ln(2^e m) for m in [1, 2]: `ln_normal`'s series after the exponent's extraction.
#[inline(always)]
fn ln_reduced(m: f64x4, e: f64x4) -> f64x4 {
    let big = m.cmp_ge(f64x4::splat(std::f64::consts::SQRT_2));
    let m = big.blend(m * f64x4::splat(0.5), m);
    let e = big.blend(e + f64x4::ONE, e);
    let s = (m - f64x4::ONE) / (m + f64x4::ONE);
    let s2 = s + s;
    let z = s * s;
    e * f64x4::splat(LN2_HI) + (e * f64x4::splat(LN2_LO) + (s2 + s2 * z * atanh_series(z)))
}

/// 1/3 + z/5 + ... + z^8/19 by Estrin's scheme: independent pairs instead of Horner's one
/// chain of dependent multiply-adds (bench/README.md).
#[inline(always)]
fn atanh_series(z: f64x4) -> f64x4 {
    let c = ATANH_SERIES.map(f64x4::splat);
    let z2 = z * z;
    let z4 = z2 * z2;
    let low = (c[0] + c[1] * z) + z2 * (c[2] + c[3] * z);
    let high = (c[4] + c[5] * z) + z2 * (c[6] + c[7] * z);
    low + z4 * (high + z4 * c[8])
}

/// Each lane by the scalar function: the rare vectors with a lane outside exp's fast range.
#[cold]
#[inline(never)]
fn each_lane(x: f64x4, f: fn(f64) -> f64) -> f64x4 {
    f64x4::from(x.to_array().map(f))
}

/// `model::brdf::ln_f_weight` in four lanes: ln f = max(s, t) + ln(1 + e^-|s - t|) and the
/// specular share e^s / (e^s + e^t), with the same clamp of exp's argument and the same
/// choice when s or t is NaN.
#[inline(always)]
pub fn ln_f_weight(s: f64x4, t: f64x4) -> (f64x4, f64x4) {
    // The argument is within [-EXP_ARG_MAX, 0] (NaN goes to the bound, as f64::min does), and
    // 1 + e within [1, 2]: no lane needs the scalar functions.
    let e = (-((s - t).abs().min(f64x4::splat(EXP_ARG_MAX)))).exp();
    let one_e = f64x4::ONE + e;
    let inv = f64x4::ONE / one_e;
    let s_larger = s.cmp_ge(t);
    (
        s_larger.blend(s, t) + ln_one_to_two(one_e),
        s_larger.blend(inv, e * inv),
    )
}

/// ln(1 + x) of lanes that are all finite and >= 0 (else `f64::ln_1p` lane by lane): ln y
/// of the rounded y = 1 + x, corrected by the rounding's share, (x - (y - 1)) / y.
#[inline(always)]
pub fn ln_1p(x: f64x4) -> f64x4 {
    let ok = x.cmp_ge(f64x4::ZERO) & x.cmp_le(f64x4::splat(f64::MAX));
    if ok.move_mask() != 0b1111 {
        return each_lane(x, f64::ln_1p);
    }
    let y = f64x4::ONE + x;
    ln_normal(y) + (x - (y - f64x4::ONE)) / y
}

/// ln f = ln(e^s + e^t) and the shares [e^s / f, e^t / f] of the specular and diffuse terms,
/// in four lanes, from one e^-|s - t| (not clamped: a term at -inf has share 0). A lane
/// where s - t is NaN (both terms -inf, or a NaN) is wrong here: the caller forms it alone.
#[inline(always)]
pub fn ln_f_shares(s: f64x4, t: f64x4) -> (f64x4, [f64x4; 2]) {
    let e = exp(-(s - t).abs());
    let one_e = f64x4::ONE + e;
    let inv = f64x4::ONE / one_e;
    let s_larger = s.cmp_ge(t);
    let (large, small) = (inv, e * inv);
    (
        s_larger.blend(s, t) + ln_one_to_two(one_e),
        [s_larger.blend(large, small), s_larger.blend(small, large)],
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Largest error of the lane e^x against `f64::exp`, in units of the last place.
    const EXP_ULPS: f64 = 2.0;
    /// Largest error of the lane ln x against `f64::ln`, in units of the last place of ln x.
    const LN_ULPS: f64 = 3.0;
    /// Largest error of the lane ln(1 + x) against `f64::ln_1p`, in units of its last place.
    const LN_1P_ULPS: f64 = 4.0;

    fn ulps(got: f64, want: f64) -> f64 {
        if got == want {
            return 0.0;
        }
        (got - want).abs() / (want.abs() * f64::EPSILON)
    }

    fn each(x: f64, f: fn(f64x4) -> f64x4) -> f64 {
        f(f64x4::splat(x)).to_array()[0]
    }

    #[test]
    fn exp_agrees_with_libm_over_the_normal_range_and_its_edges() {
        for k in 0..=200_000 {
            let x = EXP_FAST.0 + (EXP_FAST.1 - EXP_FAST.0) * f64::from(k) / 200_000.0;
            let u = ulps(each(x, exp), x.exp());
            assert!(u <= EXP_ULPS, "exp({x}): {u} ulp");
        }
        for x in [-1e-300, 0.0, -88.0, 1e-17] {
            assert!(ulps(each(x, exp), x.exp()) <= EXP_ULPS, "exp({x})");
        }
        for (x, want) in [
            (f64::NEG_INFINITY, 0.0),
            (-800.0, 0.0),
            (f64::INFINITY, f64::INFINITY),
        ] {
            assert_eq!(each(x, exp), want, "exp({x})");
        }
        assert_eq!(each(-720.0, exp), (-720.0f64).exp(), "a subnormal result");
        assert_eq!(each(708.5, exp), 708.5f64.exp(), "past the fast range");
        assert!(each(f64::NAN, exp).is_nan());
    }

    #[test]
    fn ln_agrees_with_libm_over_mantissas_and_exponents() {
        for k in 0..=200_000 {
            let m = 1.0 + f64::from(k) / 200_000.0;
            for scale in [1.0, 0.5, 2.0f64.powi(-1000), 2.0f64.powi(1000)] {
                let x = m * scale;
                let u = ulps(each(x, ln_normal), x.ln());
                assert!(u <= LN_ULPS, "ln({x}): {u} ulp");
            }
        }
        assert_eq!(each(1.0, ln_normal), 0.0);
        let tiny = f64::MIN_POSITIVE;
        assert!(
            ulps(each(tiny, ln_normal), tiny.ln()) <= LN_ULPS,
            "the least normal"
        );
    }

    #[test]
    fn the_log_on_one_to_two_is_the_general_one_to_the_bit() {
        for k in 0..=100_000 {
            let x = 1.0 + f64::from(k) / 100_000.0;
            let (got, want) = (each(x, ln_one_to_two), each(x, ln_normal));
            assert_eq!(got.to_bits(), want.to_bits(), "ln {x}");
        }
        let below_two = 2.0 - f64::EPSILON;
        assert_eq!(each(below_two, ln_one_to_two), each(below_two, ln_normal));
    }

    #[test]
    fn the_lane_weight_is_the_scalar_one() {
        let cases = [
            (0.3, -1.2),
            (-2.0, 5.0),
            (4.0, 4.0),
            (1.0, f64::NEG_INFINITY),
            (f64::NAN, 0.5),
            (-100.0, 100.0),
        ];
        for (s, t) in cases {
            let (lf, w) = ln_f_weight(f64x4::splat(s), f64x4::splat(t));
            let (want_lf, want_w) = crate::model::brdf::ln_f_weight(s, t);
            assert!(
                ulps(lf.to_array()[0], want_lf) <= LN_ULPS + EXP_ULPS,
                "ln f({s}, {t}): {lf:?} against {want_lf}"
            );
            assert!(
                ulps(w.to_array()[0], want_w) <= EXP_ULPS + 1.0,
                "w({s}, {t}): {w:?} against {want_w}"
            );
        }
    }

    #[test]
    fn ln_1p_agrees_with_libm_from_tiny_to_huge_arguments() {
        for k in 0..=200_000 {
            // 1e-20 .. 1e20: the correction matters below 1e-3, ln y alone above.
            let x = 10f64.powf(-20.0 + 40.0 * f64::from(k) / 200_000.0);
            let u = ulps(each(x, ln_1p), x.ln_1p());
            assert!(u <= LN_1P_ULPS, "ln_1p({x}): {u} ulp");
        }
        assert_eq!(each(0.0, ln_1p), 0.0);
        for x in [f64::INFINITY, -0.5, f64::NAN] {
            let (got, want) = (each(x, ln_1p), x.ln_1p());
            assert!(got == want || (got.is_nan() && want.is_nan()), "ln_1p({x})");
        }
    }

    #[test]
    fn the_lane_shares_are_the_scalar_ones() {
        let cases = [
            (0.3, -1.2),
            (-2.0, 5.0),
            (4.0, 4.0),
            (1.0, f64::NEG_INFINITY),
            (f64::NEG_INFINITY, -3.0),
            (-100.0, 100.0),
            (-800.0, 0.0),
        ];
        for (s, t) in cases {
            let (lf, w) = ln_f_shares(f64x4::splat(s), f64x4::splat(t));
            let (want_lf, want_w) = crate::model::brdf::ln_f_and_shares(s, t);
            let lf = lf.to_array()[0];
            assert!(
                ulps(lf, want_lf) <= LN_ULPS + EXP_ULPS,
                "ln f({s}, {t}): {lf} against {want_lf}"
            );
            for (w, want) in w.iter().zip(want_w) {
                let w = w.to_array()[0];
                assert!(
                    ulps(w, want) <= EXP_ULPS + 1.0,
                    "shares({s}, {t}): {w} against {want}"
                );
            }
        }
    }

    #[test]
    fn the_build_note_is_given_only_where_the_cpu_has_avx_and_the_build_not() {
        assert!(missed_avx_note(true, false).is_some_and(|n| n.contains("RUSTFLAGS")));
        for (cpu, build) in [(true, true), (false, false), (false, true)] {
            assert_eq!(
                missed_avx_note(cpu, build),
                None,
                "cpu {cpu}, build {build}"
            );
        }
    }

    #[test]
    fn the_sums_leave_out_the_padding_of_the_last_load() {
        let x = [1.0, 2.0, 3.0, 4.0, 5.0, 6.0];
        assert_eq!(load(&x, 4).to_array(), [5.0, 6.0, 0.0, 0.0]);
        assert_eq!(load(&x, 0).to_array(), [1.0, 2.0, 3.0, 4.0]);
        let sums =
            sum_points(x.len(), |start| {
                // Padding of 100 would show in the total.
                [load(&x, start)
                    + live_lanes(x.len() - start).blend(f64x4::ZERO, f64x4::splat(100.0))]
            });
        assert_eq!(sums, [21.0]);
    }
}
