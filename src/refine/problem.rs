//! The least-squares problem of a fit: residuals r_k = ln f_k - ln x_k over the points of a
//! scene, and their Jacobian with respect to the free parameters in the solver's internal
//! coordinates, as argmin's `Operator` and `Jacobian`.
//!
//! # Internal coordinates
//!
//! The parameters span decades (rho_s from 0.65 to 935 in the thesis' fits, s from 0.001 to 1.2,
//! kappa from 0 to 100, n - 1 from 0 to 99), and ln f is close to linear in the logarithm of
//! most of them (exactly so in ln rho_s where the specular term dominates). So each of rho_d,
//! rho_s, s, n and kappa moves in an offset log coordinate
//!
//! ```text
//! u = ln(x - lo + c),    x = lo + e^u - c,    dx/du = x - lo + c,
//! ```
//!
//! with a fixed offset c per parameter (`LOG_OFFSET`): the coordinate is logarithmic above
//! lo + c and linear below it, so the lower bound itself (rho_d = 0, n = 1) is an ordinary
//! finite point u = ln c with a nonzero derivative there, and a start at a bound can leave it.
//!
//! kappa is different: the model is even in kappa (it depends on eps = (n + i kappa)^2 only
//! through |.|^2 of holomorphic factors, and Q(conj eps) = Q(eps)), so d ln f / d kappa = 0 at
//! kappa = 0 for every point. In any coordinate of kappa itself, kappa = 0 is then a stationary
//! point that Gauss-Newton cannot see past: a step projected onto kappa = 0 never leaves it
//! (observed: an ss fit from kappa = 0.1 stuck at kappa = 0 with delta 5e-5 instead of 1e-15).
//! The model is smooth in kappa^2 with a nonzero derivative at 0, so kappa moves in
//!
//! ```text
//! u = ln(kappa^2 - lo^2 + c^2),    d kappa^2 / du = kappa^2 - lo^2 + c^2,
//! ```
//!
//! with d ln f / d kappa^2 from `jacobian::ln_f_derivatives` (exact at kappa = 0 too).
//!
//! q spans less than a decade (1.5 to 10) and stays linear, u = q. Units do not matter beyond
//! this: the solver scales each coordinate by its Jacobian column (Marquardt).
//!
//! # Bounds
//!
//! The box [lo, hi] maps to a box in u, [ln c, ln(hi - lo + c)] (for kappa [ln c^2,
//! ln(hi^2 - lo^2 + c^2)], for q [lo, hi]), and the
//! solver (`super::lm`) keeps it by projection with an active set: a coordinate sitting on a
//! bound whose gradient points out of the box is held for that iteration, the damped step is
//! solved for the others, and the trial point is projected onto the box. This reaches a bound
//! exactly (the thesis flags parameters that end at a bound, so they must be able to end there)
//! and leaves it again when the gradient turns; a smooth transform to an unbounded coordinate
//! (sin, tanh) would only approach a bound asymptotically and has a zero derivative on it.
//!
//! Fixed parameters are not coordinates at all; a free parameter whose box is a single point
//! (or empty) is treated as fixed at its lower bound.

use std::cell::RefCell;
use std::sync::Arc;

use argmin::core::{Error, Jacobian, Operator};
use nalgebra::{DMatrix, DVector};
use rayon::prelude::*;

use super::jacobian::{DerivativesAt, ln_f_gradient};
use crate::model::brdf::abs_log_error;
use crate::model::brdf::{LnFParts, ModelAt};
use crate::model::params::KAPPA;
use crate::model::{EvalPoint, ModelSpec, ParamSpace, Params, log_error};

/// 0.5 sum r_k^2, +inf when that is not finite.
fn cost_of_residuals(r: &DVector<f64>) -> f64 {
    let c = 0.5 * r.norm_squared();
    if c.is_finite() { c } else { f64::INFINITY }
}

/// The mean of delta's terms |ln f_k - ln x_k| (weighted ones too), summed in order as
/// `log_error` sums them: +inf once the sum is not finite.
fn mean_of_terms(terms: &[f64]) -> f64 {
    let mut sum = 0.0;
    for &a in terms {
        sum += a;
        if !sum.is_finite() {
            return f64::INFINITY;
        }
    }
    sum / terms.len() as f64
}

/// Problems of at least this many points evaluate their residuals, Jacobian and delta in
/// parallel chunks of this many (a large scene's polish runs one refinement at a time).
pub const PARALLEL_POINTS: usize = 16_384;

/// The offset c of each parameter's log coordinate (`None`: linear), in the parameter's units,
/// in `PARAM_NAMES` order. Below lo + c a coordinate is linear, so c is set near the value
/// below which ln f hardly changes character in that parameter: a log coordinate that reaches
/// far below it makes the way back up slow (observed: kappa with c = 1e-3, dropped to 0 by a
/// projected step, climbed back by a factor 1.7 per iteration: 46 iterations instead of 9).
/// rho_d 1e-3 (the diffuse level at which it is seen beside a lobe; thesis >= 0.005),
/// rho_s 1e-2 (thesis >= 0.65), s 1e-4 (the lobe width matters at every scale; thesis >=
/// 0.001), n - 1: 1e-2, kappa 0.1 (in kappa^2: for dielectrics kappa < 0.1 enters Q only as the
/// linear kappa^2 term; metals reach 100).
pub const LOG_OFFSET: [Option<f64>; 6] = [
    Some(1e-3),
    Some(1e-2),
    Some(1e-4),
    None,
    Some(1e-2),
    Some(0.1),
];

/// How one free parameter maps to its internal coordinate.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Coord {
    /// u = x.
    Linear,
    /// u = ln(x - lo + offset).
    Log {
        /// Lower bound of the parameter's box (finite), in its units.
        lo: f64,
        /// The offset c of `LOG_OFFSET`, in the parameter's units.
        offset: f64,
    },
    /// u = ln(x^2 - lo^2 + offset^2), for kappa (lo >= 0): the model is even in kappa, so it
    /// is smooth in kappa^2 with a nonzero derivative at kappa = 0.
    SquaredLog {
        /// Lower bound of kappa's box (finite, >= 0).
        lo: f64,
        /// The offset c of `LOG_OFFSET` for kappa; it enters squared.
        offset: f64,
    },
}

impl Coord {
    /// The internal coordinate u of physical value x.
    pub fn to_internal(self, x: f64) -> f64 {
        match self {
            Coord::Linear => x,
            Coord::Log { lo, offset } => (x - lo + offset).ln(),
            Coord::SquaredLog { lo, offset } => (x * x - lo * lo + offset * offset).ln(),
        }
    }

    /// The physical value x at internal coordinate u, the inverse of `to_internal` (`SquaredLog`
    /// clamps x^2 at 0 before the square root).
    pub fn to_physical(self, u: f64) -> f64 {
        match self {
            Coord::Linear => u,
            Coord::Log { lo, offset } => lo + (u.exp() - offset),
            Coord::SquaredLog { lo, offset } => {
                (lo * lo + (u.exp() - offset * offset)).max(0.0).sqrt()
            }
        }
    }

    /// The chain factor at physical value x: dx/du for `Linear` and `Log`, d(x^2)/du for
    /// `SquaredLog` (whose model derivative is taken with respect to x^2).
    pub fn chain(self, x: f64) -> f64 {
        match self {
            Coord::Linear => 1.0,
            Coord::Log { lo, offset } => x - lo + offset,
            Coord::SquaredLog { lo, offset } => x * x - lo * lo + offset * offset,
        }
    }
}

/// One fit: the model, the points, and the space (bounds, fixed values) it moves in.
#[derive(Clone, Debug)]
pub struct FitProblem {
    /// The model and channel convention fitted.
    pub spec: ModelSpec,
    /// The measured points (geometry terms, channel, ln x), one residual each; shared by the
    /// problems of one fit that differ only in their objective (a large scene's points are
    /// hundreds of megabytes).
    pub points: Arc<[EvalPoint]>,
    /// Bounds and fixed values of the six parameters.
    pub space: ParamSpace,
    /// `Some(eps)`: the solver's residuals are `soft_l1(r_k, eps)`, so least squares minimizes
    /// a smoothed sum |r_k| (delta itself as eps -> 0); `None`: plain r_k.
    pub soft_l1: Option<f64>,
    /// Point weights w_k (mean 1, one per point): the solver's residuals are sqrt(w_k) times
    /// the above and the objective is the weighted delta `delta`; `None`: every point alike.
    pub weights: Option<Arc<[f64]>>,
}

/// The residual transform of a smoothed absolute deviation: r~ = r sqrt(2 / (s + eps)) with
/// s = sqrt(r^2 + eps^2), so that r~^2 / 2 = s - eps and least squares in r~ minimizes
/// sum (sqrt(r_k^2 + eps^2) - eps), which tends to sum |r_k| = N delta as eps -> 0 (the form
/// avoids the cancellation of s - eps). Returns (r~, d r~ / d r); both finite for eps > 0,
/// d r~ / d r = 1 / sqrt(eps) at r = 0.
pub fn soft_l1(r: f64, eps: f64) -> (f64, f64) {
    let s = (r * r + eps * eps).sqrt();
    (r * (2.0 / (s + eps)).sqrt(), ((s + eps) / 2.0).sqrt() / s)
}

/// delta = mean |ln f_k - ln x_k| from the residuals (`FitProblem::residuals`) of a problem
/// with this `soft_l1`, inverting the soft-L1 transform where there is one: r'^2 = 2 (s - eps)
/// with s = sqrt(r^2 + eps^2), so r^2 = (r'^2 / 2) (2 eps + r'^2 / 2); +inf where one is not
/// finite or there are none. Equal to `log_error` at the same point up to rounding; lets the
/// solver's trace use the residuals it already has instead of evaluating the model again.
/// With `weights` (`FitProblem::weights`) the residuals are sqrt(w_k) times the transformed
/// ones and the result is the weighted delta (1/N) sum w_k |r_k|.
pub fn weighted_delta_of_residuals(
    soft_l1: Option<f64>,
    weights: Option<&[f64]>,
    r: &DVector<f64>,
) -> f64 {
    if r.is_empty() {
        return f64::INFINITY;
    }
    let mut sum = 0.0;
    for (k, &v) in r.iter().enumerate() {
        let w = weights.map_or(1.0, |w| w[k]);
        let v = if weights.is_some() { v / w.sqrt() } else { v };
        let a = match soft_l1 {
            Some(eps) => {
                let h = 0.5 * v * v;
                (h * (2.0 * eps + h)).sqrt()
            }
            None => v.abs(),
        };
        if !a.is_finite() {
            return f64::INFINITY;
        }
        sum += if weights.is_some() { w * a } else { a };
    }
    sum / r.len() as f64
}

impl FitProblem {
    /// A plain least-squares problem: residuals r_k, no soft-L1 transform, no weights.
    pub fn new(spec: ModelSpec, points: Vec<EvalPoint>, space: ParamSpace) -> Self {
        Self {
            spec,
            points: points.into(),
            space,
            soft_l1: None,
            weights: None,
        }
    }

    /// The objective the answer is chosen by: delta (`log_error`, bit for bit) without
    /// weights, else the weighted delta (1/N) sum w_k |ln f_k - ln x_k| (+inf where the model
    /// is not finite).
    pub fn delta(&self, p: &Params) -> f64 {
        if self.points.is_empty() {
            return f64::INFINITY;
        }
        if self.weights.is_none() && self.points.len() < PARALLEL_POINTS {
            return log_error(self.spec, p, &self.points);
        }
        // The same terms summed in the same order as `log_error` (bit for bit), formed in
        // parallel chunks on a large problem.
        let terms = self.map_points(
            || ModelAt::new(self.spec, p),
            |model, k, pt| self.delta_term(k, model.ln_f(pt.channel, &pt.terms)),
        );
        mean_of_terms(&terms)
    }

    /// Point k's term of `delta` at ln f: |ln f - ln x|, times its weight when there are weights.
    fn delta_term(&self, k: usize, ln_f: f64) -> f64 {
        let a = abs_log_error(ln_f, self.points[k].ln_x);
        self.weights.as_ref().map_or(a, |w| w[k] * a)
    }

    /// f(state, k, point) at every point in order, with `init()` as the state (a `ModelAt` or
    /// `DerivativesAt` of one parameter set): on one thread below `PARALLEL_POINTS` points, in
    /// parallel chunks of that many above, each with its own state, so the values are the same
    /// either way.
    fn map_points<S, T: Send>(
        &self,
        init: impl Fn() -> S + Sync,
        f: impl Fn(&mut S, usize, &EvalPoint) -> T + Sync,
    ) -> Vec<T> {
        self.map_chunks(|first, chunk| {
            let mut state = init();
            chunk
                .iter()
                .enumerate()
                .map(|(i, pt)| f(&mut state, first + i, pt))
                .collect()
        })
    }

    /// f(first, chunk) over the points in chunks of `PARALLEL_POINTS`, in parallel when there
    /// are several, concatenated: the chunks are the same either way, so are the values.
    fn map_chunks<T: Send>(&self, f: impl Fn(usize, &[EvalPoint]) -> Vec<T> + Sync) -> Vec<T> {
        if self.points.len() < PARALLEL_POINTS {
            return f(0, &self.points);
        }
        self.points
            .par_chunks(PARALLEL_POINTS)
            .enumerate()
            .flat_map_iter(|(c, chunk)| f(c * PARALLEL_POINTS, chunk))
            .collect()
    }

    /// The model's parts at every point (`ModelAt::parts_run`, four points at a time).
    fn parts_at(&self, p: &Params) -> Vec<LnFParts> {
        self.map_chunks(|_, chunk| {
            let mut out = Vec::with_capacity(chunk.len());
            ModelAt::new(self.spec, p).parts_run(chunk, &mut out);
            out
        })
    }

    /// sqrt(w_k), the factor of point k's solver residual (1 without weights).
    fn root_weight(&self, k: usize) -> f64 {
        self.weights.as_ref().map_or(1.0, |w| w[k].sqrt())
    }

    /// The solver's residual for a model residual r, and its derivative with respect to r.
    pub fn transform(&self, r: f64) -> (f64, f64) {
        match self.soft_l1 {
            Some(eps) => soft_l1(r, eps),
            None => (r, 1.0),
        }
    }

    /// Whether parameter i is a coordinate of the solver: not fixed, with a nonempty box.
    pub fn is_free(&self, i: usize) -> bool {
        self.space.fixed[i].is_none() && self.space.lo[i] < self.space.hi[i]
    }

    /// Indices of the solver's coordinates, in `PARAM_NAMES` order.
    pub fn free(&self) -> Vec<usize> {
        (0..6).filter(|&i| self.is_free(i)).collect()
    }

    /// The internal coordinate of parameter i.
    pub fn coord(&self, i: usize) -> Coord {
        let lo = self.space.lo[i];
        match LOG_OFFSET[i] {
            Some(offset) if i == KAPPA && lo >= 0.0 && lo.is_finite() => {
                Coord::SquaredLog { lo, offset }
            }
            Some(offset) if lo.is_finite() => Coord::Log { lo, offset },
            _ => Coord::Linear,
        }
    }

    /// A parameter set inside the space: fixed values applied, free ones clamped to their box,
    /// non-finite ones replaced by the box centre (or a finite bound).
    pub fn clamp(&self, p: &Params) -> Params {
        let mut a = p.to_array();
        for (i, v) in a.iter_mut().enumerate() {
            let (lo, hi) = (self.space.lo[i], self.space.hi[i]);
            *v = if let Some(f) = self.space.fixed[i] {
                f
            } else if !self.is_free(i) {
                // A point (or empty, or NaN) box: its lower bound, or whatever is finite.
                [lo, hi, 0.0]
                    .into_iter()
                    .find(|b| b.is_finite())
                    .unwrap_or(0.0)
            } else if !v.is_finite() {
                match (lo.is_finite(), hi.is_finite()) {
                    (true, true) => 0.5 * (lo + hi),
                    (true, false) => lo,
                    (false, true) => hi,
                    (false, false) => 0.0,
                }
            } else {
                v.clamp(lo, hi)
            };
        }
        Params::from_array(a)
    }

    /// The internal coordinates of a parameter set (clamped into the space first).
    pub fn to_internal(&self, p: &Params) -> DVector<f64> {
        let a = self.clamp(p).to_array();
        let free = self.free();
        DVector::from_iterator(
            free.len(),
            free.iter().map(|&i| self.coord(i).to_internal(a[i])),
        )
    }

    /// The parameter set at internal coordinates u: exactly on a bound where u is on (or
    /// beyond) the internal bound, fixed values from the space.
    pub fn to_params(&self, u: &DVector<f64>) -> Params {
        let base = self.clamp(&Params::from_array([f64::NAN; 6]));
        let mut a = base.to_array();
        let (ulo, uhi) = self.internal_bounds();
        for (j, &i) in self.free().iter().enumerate() {
            let (lo, hi) = (self.space.lo[i], self.space.hi[i]);
            a[i] = if u[j] <= ulo[j] {
                lo
            } else if u[j] >= uhi[j] {
                hi
            } else {
                self.coord(i).to_physical(u[j]).clamp(lo, hi)
            };
        }
        Params::from_array(a)
    }

    /// The box of the internal coordinates.
    pub fn internal_bounds(&self) -> (DVector<f64>, DVector<f64>) {
        let free = self.free();
        let lo = free
            .iter()
            .map(|&i| self.coord(i).to_internal(self.space.lo[i]));
        let hi = free
            .iter()
            .map(|&i| self.coord(i).to_internal(self.space.hi[i]));
        (
            DVector::from_iterator(free.len(), lo),
            DVector::from_iterator(free.len(), hi),
        )
    }

    /// Whether physical value x of parameter i lies on a bound of its box (to 1e-9 of the box
    /// width, the resolution of a round trip through the internal coordinate).
    pub fn at_bound(&self, i: usize, x: f64) -> bool {
        let (lo, hi) = (self.space.lo[i], self.space.hi[i]);
        let width = if (hi - lo).is_finite() { hi - lo } else { 1.0 };
        let tol = 1e-9 * width;
        (x - lo).abs() <= tol || (hi - x).abs() <= tol
    }

    /// r_k = ln f_k - ln x_k, with ln f the reference `ln_f` (bit for bit).
    pub fn residuals(&self, p: &Params) -> DVector<f64> {
        DVector::from_vec(self.map_points(
            || ModelAt::new(self.spec, p),
            |model, k, pt| self.residual(k, model.ln_f(pt.channel, &pt.terms)),
        ))
    }

    /// The solver's residual of point k where the model gives ln f.
    fn residual(&self, k: usize, ln_f: f64) -> f64 {
        self.root_weight(k) * self.transform(ln_f - self.points[k].ln_x).0
    }

    /// The solver's residuals and the model's parts at every point they are formed from:
    /// `residuals` from the refinement's model (`parts_at`), the same to a few units in the
    /// last place of ln f.
    fn residuals_and_parts(&self, p: &Params) -> (DVector<f64>, Vec<LnFParts>) {
        let parts = self.parts_at(p);
        let r = DVector::from_iterator(
            parts.len(),
            parts
                .iter()
                .enumerate()
                .map(|(k, x)| self.residual(k, x.ln_f)),
        );
        (r, parts)
    }

    /// 0.5 sum r_k^2 (+inf when the model is not finite somewhere).
    pub fn cost(&self, p: &Params) -> f64 {
        cost_of_residuals(&self.residuals(p))
    }

    /// (`delta`, `cost`) from one evaluation of the model: the same values, bit for bit, as
    /// the two calls.
    pub fn delta_and_cost(&self, p: &Params) -> (f64, f64) {
        if self.points.is_empty() {
            return (self.delta(p), self.cost(p));
        }
        let rows = self.map_points(
            || ModelAt::new(self.spec, p),
            |model, k, pt| {
                let ln_f = model.ln_f(pt.channel, &pt.terms);
                (self.delta_term(k, ln_f), self.residual(k, ln_f))
            },
        );
        let (terms, r): (Vec<f64>, Vec<f64>) = rows.into_iter().unzip();
        (
            mean_of_terms(&terms),
            cost_of_residuals(&DVector::from_vec(r)),
        )
    }

    /// d r_k / d x_i for all six physical parameters (N x 6, `PARAM_NAMES` order).
    pub fn jacobian_physical(&self, p: &Params) -> DMatrix<f64> {
        let mut j = DMatrix::zeros(self.points.len(), 6);
        for (k, pt) in self.points.iter().enumerate() {
            let (ln_f, g) = ln_f_gradient(self.spec, p, pt.channel, &pt.terms);
            let w = self.transform(ln_f - pt.ln_x).1 * self.root_weight(k);
            for (i, gi) in g.iter().enumerate() {
                j[(k, i)] = w * *gi;
            }
        }
        j
    }

    /// d r_k / d u_j in the internal coordinates of the free parameters (N x p).
    pub fn jacobian_internal(&self, u: &DVector<f64>) -> DMatrix<f64> {
        self.jacobian_with(u, None)
    }

    /// `jacobian_internal`, from the model's parts at every point where they are formed
    /// already (`residuals_and_parts` at the same u): the same values.
    fn jacobian_with(&self, u: &DVector<f64>, parts: Option<&[LnFParts]>) -> DMatrix<f64> {
        let p = self.to_params(u);
        let formed;
        let parts = match parts {
            Some(parts) => parts,
            None => {
                formed = self.parts_at(&p);
                &formed
            }
        };
        let a = p.to_array();
        let free = self.free();
        let coords: Vec<Coord> = free.iter().map(|&i| self.coord(i)).collect();
        let chain: Vec<f64> = free
            .iter()
            .zip(&coords)
            .map(|(&i, c)| c.chain(a[i]))
            .collect();
        let rows = self.map_chunks(|first, chunk| {
            let mut d = Vec::with_capacity(chunk.len());
            let parts = &parts[first..first + chunk.len()];
            DerivativesAt::new(self.spec, &p).at_parts_run(chunk, parts, &mut d);
            d.iter()
                .zip(chunk)
                .enumerate()
                .map(|(i, (d, pt))| {
                    let k = first + i;
                    let w = self.transform(d.ln_f - pt.ln_x).1 * self.root_weight(k);
                    let mut row = [0.0; 6];
                    for (c, &i) in free.iter().enumerate() {
                        let dx = match coords[c] {
                            Coord::SquaredLog { .. } => d.d_kappa2,
                            _ => d.grad[i],
                        };
                        row[c] = w * dx * chain[c];
                    }
                    row
                })
                .collect()
        });
        DMatrix::from_fn(self.points.len(), free.len(), |k, c| rows[k][c])
    }
}

impl Operator for FitProblem {
    type Param = DVector<f64>;
    type Output = DVector<f64>;

    fn apply(&self, u: &DVector<f64>) -> Result<DVector<f64>, Error> {
        Ok(self.residuals_and_parts(&self.to_params(u)).0)
    }
}

impl Jacobian for FitProblem {
    type Param = DVector<f64>;
    type Jacobian = DMatrix<f64>;

    fn jacobian(&self, u: &DVector<f64>) -> Result<DMatrix<f64>, Error> {
        Ok(self.jacobian_internal(u))
    }
}

/// One refinement's view of a problem, for argmin's `Executor` (which takes its problem by
/// value): borrowed, not a copy of the points, and keeping the model's parts at every point
/// from the last residuals it formed, so that the Jacobian at that same u (the solver asks for
/// it right after the residuals of its start and of each accepted trial) does not form the
/// model again. The values are those of `FitProblem`'s own `apply` and `jacobian`.
pub(crate) struct Remembering<'a> {
    problem: &'a FitProblem,
    last: RefCell<Option<(DVector<f64>, Vec<LnFParts>)>>,
}

impl<'a> Remembering<'a> {
    pub(crate) fn new(problem: &'a FitProblem) -> Self {
        Self {
            problem,
            last: RefCell::new(None),
        }
    }
}

impl Operator for Remembering<'_> {
    type Param = DVector<f64>;
    type Output = DVector<f64>;

    fn apply(&self, u: &DVector<f64>) -> Result<DVector<f64>, Error> {
        let (r, parts) = self.problem.residuals_and_parts(&self.problem.to_params(u));
        *self.last.borrow_mut() = Some((u.clone(), parts));
        Ok(r)
    }
}

impl Jacobian for Remembering<'_> {
    type Param = DVector<f64>;
    type Jacobian = DMatrix<f64>;

    fn jacobian(&self, u: &DVector<f64>) -> Result<DMatrix<f64>, Error> {
        // Bit for bit the same u: the same parameters, so the same parts.
        let same = |v: &DVector<f64>| {
            v.len() == u.len()
                && v.iter()
                    .zip(u.iter())
                    .all(|(a, b)| a.to_bits() == b.to_bits())
        };
        let last = self.last.borrow_mut().take();
        let parts = last
            .as_ref()
            .filter(|(v, _)| same(v))
            .map(|(_, p)| p.as_slice());
        Ok(self.problem.jacobian_with(u, parts))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::{Channel, Geometry, PointTerms, ln_f};

    /// Two incidences, ss and pp, in and out of the plane, ln x off the model by a wave.
    fn problem() -> FitProblem {
        let spec = ModelSpec::default();
        let truth = Params::from_array([0.05, 2.0, 0.15, 2.5, 1.6, 0.05]);
        let mut points = Vec::new();
        for (k, ts) in (-80..=80).step_by(5).enumerate() {
            for (ti, phi, channel) in [(20.0, 0.0, Channel::Ss), (50.0, 30.0, Channel::Pp)] {
                let terms = PointTerms::new(Geometry::from_degrees(ti, ts as f64, phi));
                let ln_x = ln_f(spec, &truth, channel, &terms) + 0.1 * (k as f64).sin();
                points.push(EvalPoint {
                    terms,
                    channel,
                    ln_x,
                });
            }
        }
        FitProblem {
            soft_l1: Some(0.05),
            ..FitProblem::new(spec, points, ParamSpace::default())
        }
    }

    fn bits<'a>(m: impl IntoIterator<Item = &'a f64>) -> Vec<u64> {
        m.into_iter().map(|x| x.to_bits()).collect()
    }

    /// A value is on a bound within 1e-9 of its box's width: rho_s in [0, 1000] to 1e-6, n in
    /// [1, 100] to 9.9e-8, each side of the tolerance.
    #[test]
    fn at_bound_is_within_a_billionth_of_the_box() {
        let fp = problem();
        let (rho_s, n) = (1, 4);
        assert!(fp.at_bound(rho_s, 1000.0 - 0.9e-6));
        assert!(!fp.at_bound(rho_s, 1000.0 - 1.1e-6));
        assert!(fp.at_bound(rho_s, 0.9e-6));
        assert!(fp.at_bound(n, 1.0 + 0.98e-7));
        assert!(!fp.at_bound(n, 1.0 + 1.0e-7));
        assert!(!fp.at_bound(n, 1.6));
    }

    /// Largest difference between the solver's residuals (the model four points at a time)
    /// and the reference's, absolute in ln f (relative in f): the lanes' ln Q factors are
    /// within 2e-13 (`model::q_lanes`), ln D and the log-sum-exp a few units in the last place.
    const SOLVER_LN_F_ABS: f64 = 4e-13;

    #[test]
    fn the_solver_residuals_are_the_reference_ones_to_a_few_ulps() {
        // Every channel, in the plane (sp and ps -inf there) and out of it; the last
        // four-point run is a partial one.
        let spec = ModelSpec::default();
        let mut points = problem().points.to_vec();
        for (k, ts) in (-80..=80).step_by(3).enumerate() {
            for (phi, ti) in [(0.0, 10.0), (45.0, 35.0), (90.0, 70.0)] {
                let channel = Channel::ALL[k % 5];
                let terms = PointTerms::new(Geometry::from_degrees(ti, ts as f64, phi));
                points.push(EvalPoint {
                    terms,
                    channel,
                    ln_x: -1.0 + 0.01 * k as f64,
                });
            }
        }
        points.pop();
        assert_ne!(points.len() % 4, 0);
        let fp = FitProblem::new(spec, points, ParamSpace::default());
        for x in [
            [0.04, 3.0, 0.2, 3.0, 1.5, 0.1],
            [0.0, 1.0, 0.1, 2.0, 1.8, 0.0],
            [0.06, 0.0, 0.1, 2.0, 1.8, 0.0],
        ] {
            let p = Params::from_array(x);
            let solver = fp.residuals_and_parts(&p).0;
            let reference = fp.residuals(&p);
            for (k, (a, b)) in solver.iter().zip(reference.iter()).enumerate() {
                assert!(
                    a == b || (a - b).abs() <= SOLVER_LN_F_ABS,
                    "{x:?}, point {k}: {a} against {b}"
                );
            }
        }
    }

    #[test]
    fn the_kept_parts_serve_only_the_u_they_were_formed_at() {
        let fp = problem();
        let u1 = fp.to_internal(&Params::from_array([0.04, 3.0, 0.2, 3.0, 1.5, 0.1]));
        let u2 = fp.to_internal(&Params::from_array([0.06, 1.0, 0.1, 2.0, 1.8, 0.0]));
        let view = Remembering::new(&fp);
        let r = view.apply(&u1).unwrap();
        assert_eq!(bits(&r), bits(&fp.apply(&u1).unwrap()));
        assert_eq!(
            bits(&view.jacobian(&u1).unwrap()),
            bits(&fp.jacobian_internal(&u1))
        );
        // Residuals at u1, the Jacobian asked at u2: formed afresh there.
        view.apply(&u1).unwrap();
        assert_eq!(
            bits(&view.jacobian(&u2).unwrap()),
            bits(&fp.jacobian_internal(&u2))
        );
        // A second Jacobian at one u: the parts went to the first, the second forms its own.
        view.apply(&u2).unwrap();
        view.jacobian(&u2).unwrap();
        assert_eq!(
            bits(&view.jacobian(&u2).unwrap()),
            bits(&fp.jacobian_internal(&u2))
        );
    }
}
