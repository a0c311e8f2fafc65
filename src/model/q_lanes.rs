//! Eq. 27's ln Q factors four points at a time, for the refinement's model
//! (`ModelAt::parts_run`): the formulas of `model::q` (`root_a`, `ScatterQ`, `x_pp`,
//! `ln_q_some_with`) in `wide::f64x4` lanes, the incidence's parts (`IncidenceQ`) formed
//! point by point as there. They agree with `q` to a few units in the last place; a run whose
//! squared moduli leave the range where ln is formed directly (`complex::c_ln_abs2`'s) is not
//! formed here, and the caller forms it with `q`.

use wide::{CmpEq, CmpGe, CmpGt, CmpLt, f64x4};

use super::complex::C64;
use super::geometry::PointTerms;
use super::q::IncidenceQ;
use crate::search::lanes::{self, WIDTH};

/// Four complex numbers.
#[derive(Clone, Copy, Debug)]
pub(crate) struct C4 {
    pub(crate) re: f64x4,
    pub(crate) im: f64x4,
}

impl C4 {
    pub(crate) fn of(z: [C64; WIDTH]) -> Self {
        Self {
            re: f64x4::from(z.map(|z| z.re)),
            im: f64x4::from(z.map(|z| z.im)),
        }
    }

    pub(crate) fn splat(z: C64) -> Self {
        Self {
            re: f64x4::splat(z.re),
            im: f64x4::splat(z.im),
        }
    }

    pub(crate) fn add(self, o: Self) -> Self {
        Self {
            re: self.re + o.re,
            im: self.im + o.im,
        }
    }

    pub(crate) fn add_re(self, c: f64x4) -> Self {
        Self {
            re: self.re + c,
            im: self.im,
        }
    }

    pub(crate) fn scale(self, k: f64x4) -> Self {
        Self {
            re: self.re * k,
            im: self.im * k,
        }
    }

    pub(crate) fn mul(self, o: Self) -> Self {
        Self {
            re: self.re * o.re - self.im * o.im,
            im: self.re * o.im + self.im * o.re,
        }
    }

    pub(crate) fn abs2(self) -> f64x4 {
        self.re * self.re + self.im * self.im
    }

    /// self / o as self conj(o) / |o|^2 (`complex::c_div`).
    pub(crate) fn div(self, o: Self) -> Self {
        let inv = f64x4::ONE / o.abs2();
        Self {
            re: (self.re * o.re + self.im * o.im) * inv,
            im: (self.im * o.re - self.re * o.im) * inv,
        }
    }

    /// The principal square root, both branches of `complex::c_sqrt` formed and blended.
    pub(crate) fn sqrt(self) -> Self {
        let half = f64x4::splat(0.5);
        let r = self.abs2().sqrt();
        let t = ((r + self.re.abs()) * half).sqrt();
        let other = self.im / (t + t);
        let sign = self.im.cmp_lt(f64x4::ZERO).blend(-f64x4::ONE, f64x4::ONE);
        let right = self.re.cmp_ge(f64x4::ZERO);
        let zero = r.cmp_eq(f64x4::ZERO);
        Self {
            re: zero.blend(f64x4::ZERO, right.blend(t, other.abs())),
            im: zero.blend(f64x4::ZERO, right.blend(other, sign * t)),
        }
    }
}

/// Squared moduli in this range have their ln formed directly (as `complex::c_ln_abs2` does
/// for |z| between 1e-150 and 1e150).
const ABS2_RANGE: (f64, f64) = (1e-300, 1e300);

/// Whether every lane's squared modulus lies within `ABS2_RANGE` (false for NaN).
pub(crate) fn abs2_in_range(x: f64x4) -> bool {
    let ok = x.cmp_gt(f64x4::splat(ABS2_RANGE.0)) & x.cmp_lt(f64x4::splat(ABS2_RANGE.1));
    ok.move_mask() == 0b1111
}

/// ln of squared moduli, or None when a lane is outside `ABS2_RANGE` (or NaN).
fn ln_abs2(x: f64x4) -> Option<f64x4> {
    abs2_in_range(x).then(|| lanes::ln_normal(x))
}

/// The points' fields the ln Q factors read.
struct Terms {
    cos_ti: f64x4,
    cos_ts: f64x4,
    cos_ps: f64x4,
    x_pp_vacuum: f64x4,
    x_pp_conductor: f64x4,
    ln_cos2_ps: f64x4,
    ln_sin2_ps: f64x4,
}

impl Terms {
    fn of(pts: [&PointTerms; WIDTH]) -> Self {
        let at = |f: fn(&PointTerms) -> f64| f64x4::from(pts.map(f));
        Self {
            cos_ti: at(|p| p.cos_ti),
            cos_ts: at(|p| p.cos_ts),
            cos_ps: at(|p| p.cos_ps),
            x_pp_vacuum: at(|p| p.x_pp_vacuum),
            x_pp_conductor: at(|p| p.x_pp_conductor),
            ln_cos2_ps: at(|p| p.ln_cos2_ps),
            ln_sin2_ps: at(|p| p.ln_sin2_ps),
        }
    }
}

/// `q::x_pp` in lanes.
fn x_pp(em1: C4, a_i: C4, a_s: C4, t: &Terms) -> C4 {
    let d_cos = t.cos_ti - t.cos_ts;
    let d_a = C4 {
        re: d_cos * (t.cos_ti + t.cos_ts),
        im: f64x4::ZERO,
    }
    .div(a_i.add(a_s));
    let r_minus_1 = d_a.mul(d_a).add_re(d_cos * d_cos).div(
        a_i.mul(a_s)
            .add_re(t.cos_ti * t.cos_ts)
            .scale(f64x4::splat(2.0)),
    );
    em1.mul(r_minus_1.scale(t.cos_ps).add_re(t.x_pp_conductor))
        .add_re(t.x_pp_vacuum)
}

/// The ln Q factors [ss, sp, ps, pp] that `need` asks for (the others NaN) at four points,
/// each with its incidence's parts (formed with every factor's needs, at the same eps - 1
/// `em1`): `q::ln_q_some_with` lane by lane. None where a squared modulus leaves
/// `ABS2_RANGE`.
pub(crate) fn ln_q_factors(
    em1: C64,
    inc: [&IncidenceQ; WIDTH],
    pts: [&PointTerms; WIDTH],
    need: [bool; 4],
) -> Option<[f64x4; 4]> {
    let t = Terms::of(pts);
    let e = C4::splat(em1);
    let eps = e.add_re(f64x4::ONE);
    let a_i = C4::of(inc.map(|i| i.a_i()));
    let [ln_ds_i, ln_dp_i, ln_e2] = [0, 1, 2].map(|k| f64x4::from(inc.map(|i| i.logs()[k])));
    let a_s = e.add_re(t.cos_ts * t.cos_ts).sqrt();
    let nan = f64x4::splat(f64::NAN);
    let ln_ds_s = if need[0] || need[2] {
        ln_abs2(a_s.add_re(t.cos_ts).abs2())?
    } else {
        nan
    };
    let ln_dp_s = if need[1] || need[3] {
        ln_abs2(eps.scale(t.cos_ts).add(a_s).abs2())?
    } else {
        nan
    };
    let ss = if need[0] {
        ln_e2 + t.ln_cos2_ps - ln_ds_i - ln_ds_s
    } else {
        nan
    };
    let sp = if need[1] {
        ln_e2 + ln_abs2(a_s.abs2())? + t.ln_sin2_ps - ln_ds_i - ln_dp_s
    } else {
        nan
    };
    let ps = if need[2] {
        ln_e2 + ln_abs2(a_i.abs2())? + t.ln_sin2_ps - ln_dp_i - ln_ds_s
    } else {
        nan
    };
    let pp = if need[3] {
        ln_e2 + ln_abs2(x_pp(e, a_i, a_s, &t).abs2())? - ln_dp_i - ln_dp_s
    } else {
        nan
    };
    Some([ss, sp, ps, pp])
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::channel::Channel;
    use crate::model::q::{ScatterQ, channel_needs, eps_minus_one, ln_q_factors_with};
    use crate::model::{Geometry, PointTerms};

    /// Largest difference from `q`'s ln Q factors: each is a sum of up to five logs of
    /// magnitude up to ~50 (|eps - 1|^2 ~ 4e8 at n~ = 101 + 100 i, cos^2 ps ~ 1e-33 near 90
    /// degrees), each a few units in its last place off, so the sum is off by up to ~1e-13
    /// absolute (relative 1e-13 in Q) wherever it cancels to a small value.
    const LANE_Q_ABS: f64 = 2e-13;
    /// The square root's parts, relative.
    const SQRT_ULPS: f64 = 4.0;

    fn close(got: f64, want: f64) -> bool {
        got == want || (got - want).abs() <= LANE_Q_ABS
    }

    fn close_ulps(got: f64, want: f64) -> bool {
        got == want || (got - want).abs() <= SQRT_ULPS * want.abs() * f64::EPSILON
    }

    /// Every factor at points in and out of the plane, incidences 0-89 degrees, azimuths where
    /// sin or cos vanishes, indices from n~ = 1 + 1e-6 i to 101 + 100 i.
    #[test]
    fn the_lane_factors_are_q_s_to_a_few_ulps() {
        let mut checked = 0;
        for (n1, kappa) in [(1e-6, 1e-6), (0.6, 0.05), (0.5, 3.0), (100.0, 100.0)] {
            let em1 = eps_minus_one(n1, kappa);
            for ti in [0.0, 30.0, 60.0, 89.0] {
                for phi in [0.0, 45.0, 90.0, 180.0] {
                    let pts: Vec<PointTerms> = (0..WIDTH)
                        .map(|k| {
                            let ts = -85.0 + 55.0 * k as f64 + ti / 10.0;
                            let ti = ti + 0.25 * k as f64;
                            PointTerms::new(Geometry::from_degrees(ti, ts, phi))
                        })
                        .collect();
                    let incs: Vec<IncidenceQ> = pts
                        .iter()
                        .map(|p| IncidenceQ::new(em1, p.cos_ti, [true; 4]))
                        .collect();
                    let inc = std::array::from_fn(|k| &incs[k]);
                    let pt = std::array::from_fn(|k| &pts[k]);
                    for channel in Channel::ALL {
                        let need = channel_needs(channel);
                        let got = ln_q_factors(em1, inc, pt, need).expect("in range");
                        for k in 0..WIDTH {
                            let sc = ScatterQ::new(em1, pts[k].cos_ts, need);
                            let want = ln_q_factors_with(channel, &incs[k], &sc, &pts[k]);
                            for f in 0..4 {
                                let g = got[f].to_array()[k];
                                assert!(
                                    close(g, want[f]) || (g.is_nan() && want[f].is_nan()),
                                    "n-1 {n1}, kappa {kappa}, ti {ti}, phi {phi}, {channel:?} \
                                     point {k} factor {f}: {g} against {}",
                                    want[f]
                                );
                                checked += 1;
                            }
                        }
                    }
                }
            }
        }
        assert_eq!(checked, 4 * 4 * 4 * 5 * WIDTH * 4);
    }

    /// A squared modulus of 0, below or above the range, or NaN in any lane leaves the run
    /// to `q`; within the range every lane is the ln.
    #[test]
    fn the_logs_of_squared_moduli_are_formed_only_within_their_range() {
        for bad in [0.0, 1e-310, 1e301, f64::INFINITY, f64::NAN] {
            assert!(
                ln_abs2(f64x4::from([1.0, bad, 2.0, 3.0])).is_none(),
                "{bad}"
            );
        }
        let x = [1e-299, 0.5, 7.0, 1e299];
        let got = ln_abs2(f64x4::from(x)).expect("in range").to_array();
        for (g, x) in got.iter().zip(x) {
            assert!(close(*g, x.ln()), "ln {x}: {g}");
        }
    }

    #[test]
    fn the_square_root_takes_the_principal_branch() {
        let z = [
            C64::new(4.0, 0.0),
            C64::new(-4.0, 0.0),
            C64::new(-4.0, -1e-3),
            C64::new(0.0, 0.0),
        ];
        let r = C4::of(z).sqrt();
        for (k, z) in z.iter().enumerate() {
            let want = crate::model::complex::c_sqrt(*z);
            let got = C64::new(r.re.to_array()[k], r.im.to_array()[k]);
            assert!(
                close_ulps(got.re, want.re) && close_ulps(got.im, want.im),
                "sqrt {z:?}: {got:?} against {want:?}"
            );
        }
    }
}
