//! Analytic derivatives of ln f at one point with respect to the six physical parameters
//! (rho_d, rho_s, s, q, n, kappa), for the three models, both conventions and every channel, and
//! with respect to kappa^2 (the solver's coordinate for kappa, see `problem`).
//!
//! ln f = logsumexp(A, B) with A = ln rho_s + ln D(s, q) + ln_index(n, kappa) and
//! B = ln(c_d rho_d / pi), so d ln f = w_A dA + w_B dB with the softmax weights
//! w_A = e^(A - ln f), w_B = e^(B - ln f) (each in [0, 1], formed without overflow).
//! The rho terms are w_A / rho_s and w_B / rho_d, from the shares ln f was formed with
//! (`LnFParts::shares`); at rho_s = 0 or rho_d = 0 they are e^(ln D + ln_index - ln f) and
//! e^(ln(c_d / pi) - ln f), which stay finite there (the one-sided derivatives at the bound,
//! which is what a bounded solver needs).
//!
//! ln D = ln(q - 1) - ln(2 pi s^2) + 2 ln(1 + tan^2 th) - q ln(1 + u), u = tan^2 th / (2 s^2):
//!   d ln D / ds = (2 / s) (q u / (1 + u) - 1),   d ln D / dq = 1 / (q - 1) - ln(1 + u).
//!
//! The index enters through eps = (n + i kappa)^2 only. Every factor of Q and of the Fresnel
//! reflectances is |g(eps)|^2 for a holomorphic g, so d ln|g|^2 / dt = 2 Re(h deps/dt) with
//! h = g'(eps) / g, deps/dn = 2 (n + i kappa) and deps/dkappa = 2 i (n + i kappa). The
//! channel's h is the sum over its factors (numerator +, denominator -); a sum of channels
//! (unpolarized Q, the classic mean reflectance) takes the X-weighted mean of the channels' h.
//! With A = sqrt(eps - 1 + cos^2 t): A' = 1 / (2 A). The channel scales c_s, c_d, the
//! (cos ti + cos ts)^-2 factor and the classic G sigma do not depend on the parameters.
//! The facet model's T_ab = (eps - 1)(k_s rs~ + k_p rp~) (`model::facet`) is holomorphic in
//! eps too (k_s, k_p are real); its unpolarized |T|^2 is the mean Fresnel reflectance at td,
//! as in the classic model.
//!
//! kappa^2: the model is even in kappa (Q(conj eps) = Q(eps)), so d ln f / d kappa = 0 at
//! kappa = 0 and a solver moving in kappa is blind there; in w = kappa^2 it is not.
//! d ln f / dw = (d ln f / d kappa) / (2 kappa) = -2 w_A (Re h + n Im h / kappa), and
//! Im h / kappa = 2 n Im h / Im eps is carried exactly, without dividing by kappa, as the
//! divided difference of h across the real axis (`Dd`), which is Re h'(eps) at kappa = 0.
//!
//! The solver takes Eq. 27's derivatives four points at a time (`DerivativesAt::at_parts_run`,
//! `lanes`), the same to rounding; `at` and `at_parts` are the reference, one point at a time.
//!
//! Zeros: a factor that vanishes (Q = 0 in-plane for sp/ps, rho_s = 0, eps = 1) switches its term
//! off (w_A = 0) and every derivative through that term is 0; nothing here returns NaN or inf
//! (a non-finite derivative, which only a degenerate point can produce, is reported as 0).

use std::f64::consts::PI;

use crate::model::angle_cache::AngleCache;
use crate::model::brdf::{LnFParts, ModelAt};
use crate::model::complex::{C64, c_abs2, c_add, c_add_re, c_mul, c_scale, c_sqrt};
use crate::model::params::{KAPPA, N, Q, RHO_D, RHO_S, S};
use crate::model::q::{channel_needs, fresnel};
use crate::model::{Channel, EvalPoint, ModelKind, ModelSpec, Params, PointTerms};
use crate::search::lanes::WIDTH;

mod lanes;

/// ln f at one point with its derivatives.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LnFDerivatives {
    /// ln f, bit-for-bit `rrfit::model::ln_f`.
    pub ln_f: f64,
    /// d ln f / d [rho_d, rho_s, s, q, n, kappa] (`Params::to_array` order).
    pub grad: [f64; 6],
    /// d ln f / d (kappa^2), finite at kappa = 0.
    pub d_kappa2: f64,
}

/// ln f at one point and its gradient with respect to [rho_d, rho_s, s, q, n, kappa].
/// When ln f is not finite the gradient is all zeros.
pub fn ln_f_gradient(
    spec: ModelSpec,
    p: &Params,
    channel: Channel,
    pt: &PointTerms,
) -> (f64, [f64; 6]) {
    let d = ln_f_derivatives(spec, p, channel, pt);
    (d.ln_f, d.grad)
}

/// ln f, its gradient and its derivative with respect to kappa^2 (see the module docs).
pub fn ln_f_derivatives(
    spec: ModelSpec,
    p: &Params,
    channel: Channel,
    pt: &PointTerms,
) -> LnFDerivatives {
    DerivativesAt::new(spec, p).at(channel, pt)
}

/// `ln_f_derivatives` at one parameter set for many points: the parameters' and each incident
/// angle's parts formed once (`ModelAt`, `IncidenceH`), the same values bit for bit.
pub struct DerivativesAt {
    spec: ModelSpec,
    p: Params,
    model: ModelAt,
    inc: Option<(u64, IncidenceH)>,
    scatter: AngleCache<ScatterH>,
}

impl DerivativesAt {
    /// The parameters' parts of `spec` at `p`, formed once; the incident-angle parts are formed
    /// on first use and kept while the incident angle repeats.
    pub fn new(spec: ModelSpec, p: &Params) -> Self {
        Self {
            spec,
            p: *p,
            model: ModelAt::new(spec, p),
            inc: None,
            scatter: AngleCache::default(),
        }
    }

    /// The incidence's parts of H at cos ti, formed when the angle changes.
    fn incidence_h(&mut self, cos_ti: f64) -> IncidenceH {
        match self.inc {
            Some((bits, h)) if bits == cos_ti.to_bits() => h,
            _ => {
                let h = IncidenceH::new(self.model.em1(), cos_ti);
                self.inc = Some((cos_ti.to_bits(), h));
                h
            }
        }
    }

    /// ln f and its derivatives at one point.
    pub fn at(&mut self, channel: Channel, pt: &PointTerms) -> LnFDerivatives {
        let parts = self.model.parts(channel, pt);
        self.at_parts(channel, pt, parts)
    }

    /// `at_parts` at a run of points with their parts (`ModelAt::parts_run` of the same
    /// parameters), four at a time in lanes for Eq. 27 (`lanes`), the same to rounding.
    pub fn at_parts_run(
        &mut self,
        points: &[EvalPoint],
        parts: &[LnFParts],
        out: &mut Vec<LnFDerivatives>,
    ) {
        for (four, parts) in points.chunks(WIDTH).zip(parts.chunks(WIDTH)) {
            if let Some(d) = self.at_parts_lanes(four, parts) {
                out.extend(d);
                continue;
            }
            for (pt, x) in four.iter().zip(parts) {
                out.push(self.at_parts(pt.channel, &pt.terms, *x));
            }
        }
    }

    /// `at_parts` at four points of Eq. 27 in lanes; None for another model, a shorter run,
    /// or what `lanes` leaves to the points one by one.
    fn at_parts_lanes(
        &mut self,
        four: &[EvalPoint],
        parts: &[LnFParts],
    ) -> Option<[LnFDerivatives; WIDTH]> {
        if self.spec.kind != ModelKind::Rr || four.len() < WIDTH {
            return None;
        }
        let inc: [IncidenceH; WIDTH] =
            std::array::from_fn(|k| self.incidence_h(four[k].terms.cos_ti));
        lanes::at_parts(
            &self.p,
            std::array::from_fn(|k| &inc[k]),
            std::array::from_fn(|k| &four[k].terms),
            std::array::from_fn(|k| four[k].channel),
            std::array::from_fn(|k| &parts[k]),
        )
    }

    /// `at` from the model's parts at the point (`ModelAt::parts` of the same parameters),
    /// formed already: the same values.
    pub fn at_parts(
        &mut self,
        channel: Channel,
        pt: &PointTerms,
        parts: LnFParts,
    ) -> LnFDerivatives {
        let (spec, p) = (self.spec, self.p);
        let LnFParts {
            ln_d,
            ln_1p_u,
            ln_index,
            ln_c_d,
            ln_rho_s: _,
            u_per_tan2,
            ln_f,
            shares: [w_spec, w_diffuse],
            ln_q,
        } = parts;
        let mut out = LnFDerivatives {
            ln_f,
            grad: [0.0; 6],
            d_kappa2: 0.0,
        };
        if !ln_f.is_finite() {
            return out;
        }
        let grad = &mut out.grad;

        // Diffuse term: d ln f / d rho_d = (c_d / pi) / f, the diffuse share over rho_d.
        grad[RHO_D] = if p.rho_d > 0.0 {
            w_diffuse / p.rho_d
        } else {
            (ln_c_d - PI.ln() - ln_f).exp()
        };

        // Specular term per unit rho_s; -inf when D or the index factor vanishes.
        let ln_spec_unit = ln_d + ln_index;
        if ln_spec_unit.is_finite() {
            grad[RHO_S] = if p.rho_s > 0.0 {
                w_spec / p.rho_s
            } else {
                (ln_spec_unit - ln_f).exp()
            };
            // w_A = e^(A - ln f), the specular share; 0 at rho_s = 0.
            let w_a = w_spec;
            if w_a > 0.0 {
                let u = pt.tan2_th * u_per_tan2;
                // u / (1 + u) written so that u = 0 and u = inf are both exact.
                let frac = 1.0 / (1.0 + 1.0 / u);
                grad[S] = w_a * (2.0 / p.s) * (p.q * frac - 1.0);
                grad[Q] = w_a * (1.0 / (p.q - 1.0) - ln_1p_u);
                // w_a > 0: the channel's index factor is live here.
                let em1 = self.model.em1();
                let h = match spec.kind {
                    ModelKind::Rr => {
                        let inc = self.incidence_h(pt.cos_ti);
                        let sc = self.scatter.get(channel, pt.cos_ts, || {
                            ScatterH::new(&inc, pt.cos_ts, channel_needs(channel))
                        });
                        q_log_derivative(channel, ln_q, pt, &inc, &sc)
                    }
                    ModelKind::Classic => {
                        fresnel_log_derivative(channel, em1, pt.cos_td, pt.cos_2td)
                    }
                    ModelKind::PriestGermer => facet_log_derivative(channel, em1, pt),
                };
                if let Some(h) = h {
                    let (n, k) = (p.n, p.kappa);
                    // d ln_index / dt = 2 Re(h deps/dt).
                    // deps/dn = 2 (n + i kappa):       2 Re(h 2 (n + i k)) = 4 (h.re n - h.im k)
                    // deps/dkappa = 2i (n + i kappa):  2 Re(h (2 i n - 2 k)) = -4 (h.re k + h.im n)
                    grad[N] = w_a * 4.0 * (h.v.re * n - h.v.im * k);
                    grad[KAPPA] = -w_a * 4.0 * (h.v.re * k + h.v.im * n);
                    // d/dw with w = kappa^2 at fixed n: deps/dw = -1 + i n / kappa, and
                    // Im h / kappa = 2 n dd(h) (Im eps = 2 n kappa), exact also at kappa = 0.
                    out.d_kappa2 = -2.0 * w_a * (h.v.re + 2.0 * n * n * h.dd);
                }
            }
        }
        for g in grad.iter_mut().chain(std::iter::once(&mut out.d_kappa2)) {
            if !g.is_finite() {
                *g = 0.0;
            }
        }
        out
    }
}

/// A function of eps that is real on the real axis (f(conj eps) = conj f(eps)), carried with
/// its divided difference across the real axis,
///
/// ```text
/// dd = (f(eps) - f(conj eps)) / (eps - conj eps) = Im f / Im eps   (a real number),
/// ```
///
/// which tends to Re f'(eps) as Im eps -> 0. The arithmetic is exact (no division by Im eps):
/// dd(f + g) = dd f + dd g, dd(f g) = Re f dd g + dd f Re g, dd(1/g) = -dd g / |g|^2,
/// dd(sqrt g) = dd g / (2 Re sqrt g).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Dd {
    pub v: C64,
    pub dd: f64,
}

impl Dd {
    fn real(c: f64) -> Self {
        Self {
            v: C64::new(c, 0.0),
            dd: 0.0,
        }
    }

    fn add(self, o: Self) -> Self {
        Self {
            v: c_add(self.v, o.v),
            dd: self.dd + o.dd,
        }
    }

    fn sub(self, o: Self) -> Self {
        Self {
            v: c_sub(self.v, o.v),
            dd: self.dd - o.dd,
        }
    }

    fn add_re(self, c: f64) -> Self {
        Self {
            v: c_add_re(self.v, c),
            dd: self.dd,
        }
    }

    fn scale(self, k: f64) -> Self {
        Self {
            v: c_scale(self.v, k),
            dd: self.dd * k,
        }
    }

    fn mul(self, o: Self) -> Self {
        Self {
            v: c_mul(self.v, o.v),
            dd: self.v.re * o.dd + self.dd * o.v.re,
        }
    }

    fn inv(self) -> Self {
        let (v, inv_abs2) = c_inv(self.v);
        Self {
            v,
            dd: -self.dd * inv_abs2,
        }
    }

    fn sqrt(self) -> Self {
        let r = c_sqrt(self.v);
        Self {
            v: r,
            dd: self.dd / (2.0 * r.re),
        }
    }

    /// The log-derivative g'/g of a factor g with derivative g1.
    fn log_derivative(g: Self, g1: Self) -> Self {
        g1.mul(g.inv())
    }
}

/// A = sqrt(eps - 1 + cos^2 t) and A' = 1 / (2 A), as `model::q::root_a` forms A.
fn root(em1: Dd, cos_t: f64) -> (Dd, Dd) {
    let a = em1.add_re(cos_t * cos_t).sqrt();
    (a, a.scale(2.0).inv())
}

/// The parts of Q's h that depend on the index and the incident angle alone (the same at
/// every point of one incident angle): e = eps - 1, eps, h of eps - 1, A_i and A_i', and the
/// h of the incidence's s- and p-type denominators and of A_i.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct IncidenceH {
    e: Dd,
    eps: Dd,
    h_e: Dd,
    a_i: Dd,
    a1_i: Dd,
    h_ds_i: Dd,
    h_dp_i: Dd,
    h_a_i: Dd,
}

impl IncidenceH {
    pub fn new(em1: C64, cos_ti: f64) -> Self {
        let e = Dd { v: em1, dd: 1.0 };
        let eps = e.add_re(1.0);
        let (a_i, a1_i) = root(e, cos_ti);
        Self {
            e,
            eps,
            h_e: e.inv(),
            a_i,
            a1_i,
            h_ds_i: h_ds(a_i, a1_i, cos_ti),
            h_dp_i: h_dp(eps, a_i, a1_i, cos_ti),
            h_a_i: Dd::log_derivative(a_i, a1_i),
        }
    }
}

/// h of an s-type denominator factor (A + cos t): (A + cos t)' = A'.
fn h_ds(a: Dd, a1: Dd, c: f64) -> Dd {
    Dd::log_derivative(a.add_re(c), a1)
}

/// h of a p-type denominator factor (eps cos t + A): (eps cos t + A)' = cos t + A'.
fn h_dp(eps: Dd, a: Dd, a1: Dd, c: f64) -> Dd {
    Dd::log_derivative(eps.scale(c).add(a), a1.add_re(c))
}

/// h of Q_ab (Eq. 27), from the factors of the printed (textbook) form. `model::q::ln_q_all`
/// forms Q_pp's numerator differently (`x_pp`, free of f32 cancellation); the two are equal
/// algebraically and, in f64, to rounding, which is all a derivative needs. The unpolarized
/// sum takes the Q-weighted mean of the four. `inc`: the incidence's parts at pt's angle.
/// Called where w_A > 0, i.e. where the channel's Q is positive and finite: a single channel's
/// Q is not formed again (it would only say that the channel is live); the unpolarized sum
/// forms all four, its weights.
/// The scattering angle's parts of h at one index (the s-side twins of `IncidenceH`'s): A_s,
/// A_s' and the log-derivatives of the factors of Q that depend on ts alone, formed for the
/// factors `need` asks for (the others NaN). Kept per angle by `DerivativesAt`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ScatterH {
    a_s: Dd,
    a1_s: Dd,
    h_ds_s: Dd,
    h_dp_s: Dd,
    h_a_s: Dd,
}

impl ScatterH {
    /// The parts at cos ts for the index of `inc`.
    #[inline]
    pub fn new(inc: &IncidenceH, cos_ts: f64, need: [bool; 4]) -> Self {
        let (a_s, a1_s) = root(inc.e, cos_ts);
        Self {
            a_s,
            a1_s,
            h_ds_s: when(need[0] || need[2], || h_ds(a_s, a1_s, cos_ts)),
            h_dp_s: when(need[1] || need[3], || h_dp(inc.eps, a_s, a1_s, cos_ts)),
            h_a_s: when(need[1], || Dd::log_derivative(a_s, a1_s)),
        }
    }
}

/// f() where needed, NaN (not formed) otherwise.
#[inline(always)]
fn when(needed: bool, f: impl FnOnce() -> Dd) -> Dd {
    if needed {
        f()
    } else {
        Dd {
            v: C64::new(f64::NAN, f64::NAN),
            dd: f64::NAN,
        }
    }
}

fn q_log_derivative(
    channel: Channel,
    ln_q: [f64; 4],
    pt: &PointTerms,
    inc: &IncidenceH,
    sc: &ScatterH,
) -> Option<Dd> {
    let one = |k: usize| {
        let mut q = [0.0; 4];
        q[k] = 1.0;
        q
    };
    let q = match channel {
        Channel::Ss => one(0),
        Channel::Sp => one(1),
        Channel::Ps => one(2),
        Channel::Pp => one(3),
        Channel::Unpolarized => {
            // The four weights relative to the largest (`select` takes their shares).
            let m = ln_q.iter().copied().fold(f64::NEG_INFINITY, f64::max);
            ln_q.map(|l| (l - m).exp())
        }
    };
    let (eps, h_e, a_i, a1_i) = (inc.eps, inc.h_e, inc.a_i, inc.a1_i);
    let (a_s, a1_s) = (sc.a_s, sc.a1_s);
    let factors = |k: usize| -> Dd {
        match k {
            0 => h_e.sub(inc.h_ds_i).sub(sc.h_ds_s),
            1 => h_e.add(sc.h_a_s).sub(inc.h_ds_i).sub(sc.h_dp_s),
            2 => h_e.add(inc.h_a_i).sub(inc.h_dp_i).sub(sc.h_ds_s),
            _ => {
                // x = A_i A_s cos ps - eps sin ti sin ts, x' = cos ps (A_i' A_s + A_i A_s') - sin ti sin ts.
                let ss = pt.sin_ti * pt.sin_ts;
                let x = a_i.mul(a_s).scale(pt.cos_ps).add(eps.scale(-ss));
                let x1 = a1_i
                    .mul(a_s)
                    .add(a_i.mul(a1_s))
                    .scale(pt.cos_ps)
                    .add_re(-ss);
                h_e.add(Dd::log_derivative(x, x1))
                    .sub(inc.h_dp_i)
                    .sub(sc.h_dp_s)
            }
        }
    };
    select(channel, &q, factors)
}

/// h of the classic model's Fresnel factor at local incidence cos t (R_s, R_p, their mean).
/// R_s = |eps - 1|^2 / |cos + A|^4, R_p = |eps - 1|^2 |(eps - 1) cos^2 + cos 2t|^2 /
/// |eps cos + A|^4.
fn fresnel_log_derivative(channel: Channel, em1: C64, cos_t: f64, cos_2t: f64) -> Option<Dd> {
    let r = fresnel(em1, cos_t, cos_2t);
    let e = Dd { v: em1, dd: 1.0 };
    let eps = e.add_re(1.0);
    let (a, a1) = root(e, cos_t);
    let h_e = e.inv();
    let c2 = cos_t * cos_t;
    let factors = |k: usize| -> Dd {
        if k == 0 {
            h_e.sub(Dd::log_derivative(a.add_re(cos_t), a1).scale(2.0))
        } else {
            let xp = e.scale(c2).add_re(cos_2t);
            let dp = eps.scale(cos_t).add(a);
            h_e.add(Dd::log_derivative(xp, Dd::real(c2)))
                .sub(Dd::log_derivative(dp, a1.add_re(cos_t)).scale(2.0))
        }
    };
    // [R_s, 0, 0, R_p] so that `select` serves both models (None for sp and ps).
    let x = [r[0], 0.0, 0.0, r[1]];
    select(channel, &x, |k| factors(if k == 0 { 0 } else { 1 }))
}

/// h of the facet model's |T_ab|^2 (`model::facet`): T = (eps - 1) B, B = k_s rs~ + k_p rp~,
/// rs~ = -1 / ds^2, ds = A + cos, rs~' = 2 A' / ds^3; rp~ = xp / dp^2, xp = (eps - 1) cos^2 +
/// cos 2 td, dp = eps cos + A, rp~' = cos^2 / dp^2 - 2 xp (cos + A') / dp^3. Unpolarized:
/// (R_s + R_p)/2 at td, the classic model's mean. None where B = 0 (no live term).
fn facet_log_derivative(channel: Channel, em1: C64, pt: &PointTerms) -> Option<Dd> {
    if channel == Channel::Unpolarized {
        return fresnel_log_derivative(channel, em1, pt.cos_td, pt.cos_2td);
    }
    let [k_s, k_p] = pt.facet_coefficients(channel);
    let (c, c2) = (pt.cos_td, pt.cos_td * pt.cos_td);
    let e = Dd { v: em1, dd: 1.0 };
    let eps = e.add_re(1.0);
    let (a, a1) = root(e, c);
    let inv_ds = a.add_re(c).inv();
    let inv_ds2 = inv_ds.mul(inv_ds);
    let inv_dp = eps.scale(c).add(a).inv();
    let inv_dp2 = inv_dp.mul(inv_dp);
    let xp = e.scale(c2).add_re(pt.cos_2td);
    let rs = inv_ds2.scale(-1.0);
    let rs1 = a1.mul(inv_ds2).mul(inv_ds).scale(2.0);
    let rp = xp.mul(inv_dp2);
    let rp1 = inv_dp2
        .scale(c2)
        .sub(xp.mul(a1.add_re(c)).mul(inv_dp2).mul(inv_dp).scale(2.0));
    let b = rs.scale(k_s).add(rp.scale(k_p));
    if c_abs2(b.v) == 0.0 {
        return None;
    }
    let b1 = rs1.scale(k_s).add(rp1.scale(k_p));
    Some(e.inv().add(Dd::log_derivative(b, b1)))
}

/// The h of one channel of X = [ss, sp, ps, pp] (or of their sum for `Unpolarized`, as the
/// X-weighted mean); a term with X_k = 0 has no effect and is left out.
fn select(channel: Channel, x: &[f64; 4], factors: impl Fn(usize) -> Dd) -> Option<Dd> {
    let live = |k: usize| x[k] > 0.0 && x[k].is_finite();
    let one = |k: usize| live(k).then(|| factors(k));
    match channel {
        Channel::Ss => one(0),
        Channel::Sp => one(1),
        Channel::Ps => one(2),
        Channel::Pp => one(3),
        Channel::Unpolarized => {
            let total: f64 = (0..4).filter(|&k| live(k)).map(|k| x[k]).sum();
            if !(total > 0.0 && total.is_finite()) {
                return None;
            }
            Some((0..4).filter(|&k| live(k)).fold(Dd::real(0.0), |acc, k| {
                acc.add(factors(k).scale(x[k] / total))
            }))
        }
    }
}

fn c_sub(a: C64, b: C64) -> C64 {
    C64::new(a.re - b.re, a.im - b.im)
}

/// 1 / z and 1 / |z|^2, from one division where |z|^2 is safe to form (|z| between 1e-150
/// and 1e150, as in `model::complex::c_ln_abs2`), else scaled so that |z| near the overflow
/// or underflow limits stays exact.
fn c_inv(z: C64) -> (C64, f64) {
    let m = z.re.abs().max(z.im.abs());
    if m > 1e-150 && m < 1e150 {
        let inv_abs2 = 1.0 / (z.re * z.re + z.im * z.im);
        return (C64::new(z.re * inv_abs2, -z.im * inv_abs2), inv_abs2);
    }
    if m == 0.0 {
        return (C64::new(f64::INFINITY, 0.0), f64::INFINITY);
    }
    let (re, im) = (z.re / m, z.im / m);
    let d = m * (re * re + im * im);
    (C64::new(re / d, -im / d), 1.0 / (m * d))
}
