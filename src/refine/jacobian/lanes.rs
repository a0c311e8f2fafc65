//! `DerivativesAt::at_parts` for Eq. 27 four points at a time (`wide::f64x4`): the same
//! h of Q (`IncidenceH` point by point, `ScatterH` and the factors in lanes) and the same
//! gradient, to rounding. A run with a point where ln f is not finite, or a factor whose
//! squared modulus leaves the range where it is inverted directly, is not formed here: the
//! caller forms it point by point.

use std::f64::consts::PI;

use wide::{CmpEq, CmpGt, CmpLt, f64x4};

use super::{Dd, IncidenceH, LnFDerivatives};
use crate::model::brdf::LnFParts;
use crate::model::params::{KAPPA, N, Q, RHO_D, RHO_S, S};
use crate::model::q::channel_needs;
use crate::model::q_lanes::{C4, abs2_in_range};
use crate::model::{Channel, Params, PointTerms};
use crate::search::lanes::{self, WIDTH};

/// `Dd` in four lanes.
#[derive(Clone, Copy, Debug)]
struct Dd4 {
    v: C4,
    dd: f64x4,
}

impl Dd4 {
    fn splat(d: Dd) -> Self {
        Self {
            v: C4::splat(d.v),
            dd: f64x4::splat(d.dd),
        }
    }

    fn of(d: [Dd; WIDTH]) -> Self {
        Self {
            v: C4::of(d.map(|d| d.v)),
            dd: f64x4::from(d.map(|d| d.dd)),
        }
    }

    fn add(self, o: Self) -> Self {
        Self {
            v: self.v.add(o.v),
            dd: self.dd + o.dd,
        }
    }

    fn sub(self, o: Self) -> Self {
        self.add(o.scale(-f64x4::ONE))
    }

    fn add_re(self, c: f64x4) -> Self {
        Self {
            v: self.v.add_re(c),
            dd: self.dd,
        }
    }

    fn scale(self, k: f64x4) -> Self {
        Self {
            v: self.v.scale(k),
            dd: self.dd * k,
        }
    }

    fn mul(self, o: Self) -> Self {
        Self {
            v: self.v.mul(o.v),
            dd: self.v.re * o.dd + self.dd * o.v.re,
        }
    }

    /// 1 / self, None where a lane's squared modulus is outside the directly inverted range
    /// (`super::c_inv`'s fast path).
    fn inv(self) -> Option<Self> {
        let a2 = self.v.abs2();
        if !abs2_in_range(a2) {
            return None;
        }
        let inv = f64x4::ONE / a2;
        Some(Self {
            v: C4 {
                re: self.v.re * inv,
                im: -self.v.im * inv,
            },
            dd: -self.dd * inv,
        })
    }

    fn sqrt(self) -> Self {
        let r = self.v.sqrt();
        Self {
            v: r,
            dd: self.dd / (r.re + r.re),
        }
    }

    fn log_derivative(g: Self, g1: Self) -> Option<Self> {
        Some(g1.mul(g.inv()?))
    }
}

/// `super::root`: A = sqrt(eps - 1 + cos^2 t) and A' = 1 / (2 A).
fn root(em1: Dd4, cos_t: f64x4) -> Option<(Dd4, Dd4)> {
    let a = em1.add_re(cos_t * cos_t).sqrt();
    Some((a, a.scale(f64x4::splat(2.0)).inv()?))
}

/// `IncidenceH` of four points.
struct Incidence4 {
    e: Dd4,
    eps: Dd4,
    h_e: Dd4,
    a_i: Dd4,
    a1_i: Dd4,
    h_ds_i: Dd4,
    h_dp_i: Dd4,
    h_a_i: Dd4,
}

impl Incidence4 {
    fn of(inc: [&IncidenceH; WIDTH]) -> Self {
        let at = |f: fn(&IncidenceH) -> Dd| Dd4::of(inc.map(f));
        Self {
            e: Dd4::splat(inc[0].e),
            eps: Dd4::splat(inc[0].eps),
            h_e: Dd4::splat(inc[0].h_e),
            a_i: at(|i| i.a_i),
            a1_i: at(|i| i.a1_i),
            h_ds_i: at(|i| i.h_ds_i),
            h_dp_i: at(|i| i.h_dp_i),
            h_a_i: at(|i| i.h_a_i),
        }
    }
}

/// The h of the factors [ss, sp, ps, pp] that `need` asks for (`super::q_log_derivative`'s
/// `factors`, with `ScatterH`'s parts), the others None.
fn factors(
    inc: &Incidence4,
    pts: [&PointTerms; WIDTH],
    need: [bool; 4],
) -> Option<[Option<Dd4>; 4]> {
    let at = |f: fn(&PointTerms) -> f64| f64x4::from(pts.map(f));
    let cos_ts = at(|p| p.cos_ts);
    let (a_s, a1_s) = root(inc.e, cos_ts)?;
    let h_ds_s = if need[0] || need[2] {
        Some(Dd4::log_derivative(a_s.add_re(cos_ts), a1_s)?)
    } else {
        None
    };
    let h_dp_s = if need[1] || need[3] {
        Some(Dd4::log_derivative(
            inc.eps.scale(cos_ts).add(a_s),
            a1_s.add_re(cos_ts),
        )?)
    } else {
        None
    };
    let ss = need[0].then(|| inc.h_e.sub(inc.h_ds_i).sub(h_ds_s.unwrap()));
    let sp = match need[1] {
        true => Some(
            inc.h_e
                .add(Dd4::log_derivative(a_s, a1_s)?)
                .sub(inc.h_ds_i)
                .sub(h_dp_s.unwrap()),
        ),
        false => None,
    };
    let ps = need[2].then(|| inc.h_e.add(inc.h_a_i).sub(inc.h_dp_i).sub(h_ds_s.unwrap()));
    let pp = match need[3] {
        true => {
            let (cos_ps, sin_ti, sin_ts) = (at(|p| p.cos_ps), at(|p| p.sin_ti), at(|p| p.sin_ts));
            let ss = sin_ti * sin_ts;
            let x = inc.a_i.mul(a_s).scale(cos_ps).add(inc.eps.scale(-ss));
            let x1 = inc
                .a1_i
                .mul(a_s)
                .add(inc.a_i.mul(a1_s))
                .scale(cos_ps)
                .add_re(-ss);
            Some(
                inc.h_e
                    .add(Dd4::log_derivative(x, x1)?)
                    .sub(inc.h_dp_i)
                    .sub(h_dp_s.unwrap()),
            )
        }
        false => None,
    };
    Some([ss, sp, ps, pp])
}

/// The h of each point's channel, and where it is defined (`super::select`: an unpolarized
/// point whose four Q factors are all 0 has none).
fn channel_h(
    f: &[Option<Dd4>; 4],
    channels: [Channel; WIDTH],
    ln_q: [[f64; 4]; WIDTH],
) -> (Dd4, f64x4) {
    let zero = Dd4::splat(Dd::real(0.0));
    let code = f64x4::from(channels.map(|c| f64::from(c.code())));
    let (mut h, mut defined) = (zero, f64x4::ZERO.cmp_lt(f64x4::ZERO));
    for (k, factor) in f.iter().enumerate() {
        let Some(factor) = factor else { continue };
        let mine = code.cmp_eq(f64x4::splat(k as f64));
        h = blend(mine, *factor, h);
        defined |= mine;
    }
    if channels.contains(&Channel::Unpolarized) {
        // The four weights relative to the largest, as `super::q_log_derivative` takes them.
        let m = ln_q.map(|q| q.iter().copied().fold(f64::NEG_INFINITY, f64::max));
        let x: [f64x4; 4] = std::array::from_fn(|k| {
            lanes::exp(f64x4::from(std::array::from_fn(|j| ln_q[j][k] - m[j])))
        });
        let live = x.map(|x| x.cmp_gt(f64x4::ZERO) & x.cmp_lt(f64x4::splat(f64::INFINITY)));
        let total = (0..4).fold(f64x4::ZERO, |acc, k| acc + live[k].blend(x[k], f64x4::ZERO));
        let valid = total.cmp_gt(f64x4::ZERO) & total.cmp_lt(f64x4::splat(f64::INFINITY));
        let mut sum = zero;
        for k in 0..4 {
            if let Some(factor) = f[k] {
                let term = factor.scale(x[k] / total);
                sum = blend(live[k], sum.add(term), sum);
            }
        }
        let mine = code.cmp_eq(f64x4::splat(f64::from(Channel::Unpolarized.code())));
        h = blend(mine, sum, h);
        defined = mine.blend(valid, defined);
    }
    (h, defined)
}

/// `mask ? a : b` lane by lane.
fn blend(mask: f64x4, a: Dd4, b: Dd4) -> Dd4 {
    Dd4 {
        v: C4 {
            re: mask.blend(a.v.re, b.v.re),
            im: mask.blend(a.v.im, b.v.im),
        },
        dd: mask.blend(a.dd, b.dd),
    }
}

/// `DerivativesAt::at_parts` of Eq. 27 at four points, each with its incidence's parts and
/// its model parts; None where the run is not formed here (module docs).
pub(super) fn at_parts(
    p: &Params,
    inc: [&IncidenceH; WIDTH],
    pts: [&PointTerms; WIDTH],
    channels: [Channel; WIDTH],
    parts: [&LnFParts; WIDTH],
) -> Option<[LnFDerivatives; WIDTH]> {
    if parts.iter().any(|x| !x.ln_f.is_finite()) {
        return None;
    }
    let of = |f: fn(&LnFParts) -> f64| f64x4::from(parts.map(f));
    let (ln_f, ws, wd) = (of(|x| x.ln_f), of(|x| x.shares[0]), of(|x| x.shares[1]));
    let (ln_d, ln_index, ln_1p_u) = (of(|x| x.ln_d), of(|x| x.ln_index), of(|x| x.ln_1p_u));
    let zero = f64x4::ZERO;
    let grad_rho_d = if p.rho_d > 0.0 {
        wd / f64x4::splat(p.rho_d)
    } else {
        lanes::exp(of(|x| x.ln_c_d) - f64x4::splat(PI.ln()) - ln_f)
    };
    let ln_spec_unit = ln_d + ln_index;
    let finite = ln_spec_unit.cmp_gt(f64x4::splat(f64::NEG_INFINITY))
        & ln_spec_unit.cmp_lt(f64x4::splat(f64::INFINITY));
    let grad_rho_s = if p.rho_s > 0.0 {
        ws / f64x4::splat(p.rho_s)
    } else {
        lanes::exp(ln_spec_unit - ln_f)
    };
    let w_a = finite.blend(ws, zero);
    let live = w_a.cmp_gt(zero);
    let u = of(|x| x.u_per_tan2) * f64x4::from(pts.map(|p| p.tan2_th));
    let frac = f64x4::ONE / (f64x4::ONE + f64x4::ONE / u);
    let (s, q) = (f64x4::splat(p.s), f64x4::splat(p.q));
    let grad_s = w_a * (f64x4::splat(2.0) / s) * (q * frac - f64x4::ONE);
    let grad_q = w_a * (f64x4::ONE / (q - f64x4::ONE) - ln_1p_u);

    let need = channels.iter().fold([false; 4], |acc, &c| {
        let n = channel_needs(c);
        std::array::from_fn(|k| acc[k] || n[k])
    });
    let inc4 = Incidence4::of(inc);
    let f = factors(&inc4, pts, need)?;
    let (h, defined) = channel_h(&f, channels, parts.map(|x| x.ln_q));
    let on = live & defined;
    let (n, k) = (f64x4::splat(p.n), f64x4::splat(p.kappa));
    let four = f64x4::splat(4.0);
    let grad_n = on.blend(w_a * four * (h.v.re * n - h.v.im * k), zero);
    let grad_kappa = on.blend(-w_a * four * (h.v.re * k + h.v.im * n), zero);
    let d_kappa2 = on.blend(
        f64x4::splat(-2.0) * w_a * (h.v.re + f64x4::splat(2.0) * n * n * h.dd),
        zero,
    );
    let mut grad = [zero; 6];
    grad[RHO_D] = grad_rho_d;
    grad[RHO_S] = finite.blend(grad_rho_s, zero);
    grad[S] = live.blend(grad_s, zero);
    grad[Q] = live.blend(grad_q, zero);
    grad[N] = grad_n;
    grad[KAPPA] = grad_kappa;
    let finite_or_zero = |x: f64x4| {
        let ok = x.cmp_gt(f64x4::splat(f64::NEG_INFINITY)) & x.cmp_lt(f64x4::splat(f64::INFINITY));
        ok.blend(x, zero).to_array()
    };
    let grad = grad.map(finite_or_zero);
    let d_kappa2 = finite_or_zero(d_kappa2);
    let ln_f = ln_f.to_array();
    Some(std::array::from_fn(|j| LnFDerivatives {
        ln_f: ln_f[j],
        grad: std::array::from_fn(|i| grad[i][j]),
        d_kappa2: d_kappa2[j],
    }))
}

#[cfg(test)]
mod tests {
    use super::super::DerivativesAt;
    use crate::model::brdf::ModelAt;
    use crate::model::{Channel, EvalPoint, Geometry, ModelSpec, Params, PointTerms};

    /// Largest difference from the point-by-point derivatives, relative to the point's
    /// largest derivative (a norm-wise error of the Jacobian row; rounding gives ~1e-15).
    const LANE_JACOBIAN_REL: f64 = 1e-11;

    /// Runs of one channel and of mixed channels, in and out of the plane, at parameters with
    /// both terms, without the diffuse term, without the specular one, at kappa = 0 and where f
    /// underflows.
    #[test]
    fn the_lane_derivatives_are_the_point_by_point_ones() {
        let spec = ModelSpec::default();
        let mut points = Vec::new();
        for (k, ts) in (-84..=84).step_by(4).enumerate() {
            for (ti, phi) in [(0.5, 0.0), (30.0, 0.0), (45.0, 40.0), (70.0, 95.0)] {
                for channel in [Channel::ALL[k % 5], Channel::Pp, Channel::Unpolarized] {
                    let terms = PointTerms::new(Geometry::from_degrees(ti, ts as f64, phi));
                    points.push(EvalPoint {
                        terms,
                        channel,
                        ln_x: 0.0,
                    });
                }
            }
        }
        let mut lanes_used = 0;
        for x in [
            [0.05, 2.0, 0.15, 2.5, 1.6, 0.05],
            [0.0, 900.0, 0.01, 10.0, 60.0, 90.0],
            [0.3, 0.0, 0.3, 1.5, 1.2, 0.0],
            [0.01, 0.5, 0.6, 1.1, 1.0, 1e-7],
            // f below 1e-308 with rho_d = 0: d ln f / d rho_d overflows, and is zeroed.
            [0.0, 1e-300, 0.01, 10.0, 1.6, 0.05],
        ] {
            let p = Params::from_array(x);
            let mut parts = Vec::new();
            ModelAt::new(spec, &p).parts_run(&points, &mut parts);
            let mut got = Vec::new();
            let mut at = DerivativesAt::new(spec, &p);
            at.at_parts_run(&points, &parts, &mut got);
            for (four, x) in points.chunks(4).zip(parts.chunks(4)) {
                lanes_used += usize::from(at.at_parts_lanes(four, x).is_some());
            }
            for (k, (pt, d)) in points.iter().zip(&got).enumerate() {
                let want = DerivativesAt::new(spec, &p).at_parts(pt.channel, &pt.terms, parts[k]);
                let all = |d: &super::LnFDerivatives| {
                    let mut v = d.grad.to_vec();
                    v.push(d.d_kappa2);
                    v
                };
                let (g, w) = (all(d), all(&want));
                let scale = w.iter().fold(0.0f64, |m, x| m.max(x.abs()));
                for (i, (a, b)) in g.iter().zip(&w).enumerate() {
                    assert!(
                        (a - b).abs() <= LANE_JACOBIAN_REL * scale,
                        "{x:?} point {k} ({:?}) derivative {i}: {a} against {b}",
                        pt.channel
                    );
                }
                assert_eq!(d.ln_f.to_bits(), want.ln_f.to_bits());
            }
        }
        // Most runs go through the lanes (not all of them to the point-by-point code).
        assert!(
            lanes_used * 4 > 3 * points.len(),
            "{lanes_used} runs in lanes"
        );
    }
}
