//! Levenberg-Marquardt for box-bounded nonlinear least squares, as an argmin `Solver` written on
//! the pattern of argmin's Gauss-Newton solver (`init` + `next_iter` + `terminate`, a builder
//! that validates, termination reasons). argmin has no Levenberg-Marquardt of its own.
//!
//! Minimizes F(u) = 0.5 |r(u)|^2 over lo <= u <= hi. Each iteration, at u with residuals r,
//! Jacobian J and gradient g = J^T r:
//!
//! 1. Active set: coordinates on a bound whose gradient points out of the box are held.
//! 2. Marquardt scaling: D = diag(J^T J), kept as a running maximum over the iterations (as in
//!    MINPACK) so a column that fades does not shrink its damping to zero.
//! 3. The damped step solves (J^T J + lambda D) delta = -g for the other coordinates. It is
//!    formed from one SVD of the column-scaled J_s = J D^(-1/2) = U S V^T per Jacobian, as
//!    delta = -D^(-1/2) V diag(1 / (s_k^2 + lambda)) V^T J_s^T r (= V diag(s_k / (s_k^2 +
//!    lambda)) U^T r), which never squares the condition number of J (n and kappa are often
//!    correlated to 0.999) and gives the step for every trial lambda at O(p^2). The SVD is
//!    that of the p x p R of J_s = Q R: the same S and V, without bidiagonalizing the N x p
//!    J_s or forming U (`FitProblem` refinements at 171 points: 75 -> 67 us per iteration).
//!    If the SVD fails, the normal equations are solved by Cholesky, and if that fails too,
//!    by the scaled gradient step -g / (diag + lambda).
//! 4. The trial point is projected onto the box; the gain ratio rho = (F - F_trial) / (L(0) -
//!    L(step)) uses the projected step in the linear model L. A trial is accepted when its cost
//!    is finite and lower; damping follows Nielsen's rule (accept: lambda *= max(1/3,
//!    1 - (2 rho - 1)^3), nu = 2; reject: lambda *= nu, nu *= 2). A non-finite trial cost is a
//!    rejection, so no NaN ever becomes the current point. Rejected trials are retried inside
//!    the same iteration, so an iteration is one accepted step (or the end).
//! 5. Optionally (`with_geodesic_acceleration`), each trial step v gets the geodesic
//!    acceleration: a = -(J^T J + lambda D)^-1 J^T r_vv, with r_vv the second directional
//!    derivative of the residuals along v by one more residual evaluation, and the step is
//!    v + a / 2 where 2 |a| <= `GEODESIC_ALPHA` |v| (scaled norms), v otherwise. It bends the
//!    steps along a curved valley, where plain LM crawls.
//!
//! It stops with a reason (`LmTermination`): converged when the relative cost change of an
//! accepted step and its predicted change are both <= ftol, when a step is <= xtol (|u| + xtol)
//! (an accepted one, or a rejected one: no lower cost within xtol of the point, a minimum to
//! that resolution, as MINPACK's xtol test), when the scaled projected gradient
//! max_j |g_j| / (|J_j| |r|) is <= gtol, or when the cost is 0; stalled when damping passes
//! `LAMBDA_MAX` or the start or a Jacobian is not finite; argmin's executor adds the iteration
//! limit.
//!
//! References: K. Madsen, H. B. Nielsen, O. Tingleff, *Methods for Non-Linear Least Squares
//! Problems* (2004), Sec. 3.2 (damping rule); J. J. More, *The Levenberg-Marquardt algorithm:
//! implementation and theory* (1978) (scaling, tests); C. Kanzow, N. Yamashita, M. Fukushima,
//! J. Comput. Appl. Math. 172 (2004) (projected LM); M. K. Transtrum, J. P. Sethna,
//! *Improvements to the Levenberg-Marquardt algorithm for nonlinear least-squares
//! minimization*, arXiv:1201.5885 (2012) (geodesic acceleration).

use argmin::core::{
    Error, IterState, Jacobian, KV, KvValue, Operator, Problem, Solver, State, TerminationReason,
    TerminationStatus,
};
use argmin::{argmin_error, argmin_error_closure, kv};
use nalgebra::{DMatrix, DVector};

/// The argmin state the solver works on: parameters, gradient, Jacobian and residuals are
/// nalgebra vectors and matrices.
pub type LmState = IterState<DVector<f64>, DVector<f64>, DMatrix<f64>, (), DVector<f64>, f64>;

/// Damping beyond which a step cannot change anything measurable: the scaled Jacobian has
/// columns of norm <= 1, so steps are then below 1e-16 of the residual norm.
pub const LAMBDA_MAX: f64 = 1e16;
/// Damping floor: keeps the step bounded along directions with tiny singular values.
pub const LAMBDA_MIN: f64 = 1e-12;
/// Finite-difference step of the geodesic acceleration, as a fraction of the velocity.
pub const GEODESIC_H: f64 = 0.1;
/// The geodesic acceleration is used only where 2 |a| <= GEODESIC_ALPHA |v| (Transtrum and
/// Sethna's 0.75).
pub const GEODESIC_ALPHA: f64 = 0.75;

/// Which convergence test ended the run.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ConvergedBy {
    /// Relative cost change and predicted change of an accepted step below ftol.
    CostChange,
    /// Step below xtol relative to the coordinates.
    Step,
    /// Scaled projected gradient below gtol (a first-order stationary point in the box).
    Gradient,
    /// The residuals are exactly zero.
    ZeroCost,
}

/// Why the solver cannot make progress.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum StallReason {
    /// Damping passed `LAMBDA_MAX` without a lower cost.
    DampingExploded,
    /// The cost at the start is not finite (the model is not finite and positive somewhere).
    NonFiniteStart,
    /// The Jacobian has a non-finite entry.
    NonFiniteJacobian,
}

/// How the solver itself ended (argmin adds `MaxItersReached`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum LmTermination {
    /// A convergence test passed, and which one.
    Converged(ConvergedBy),
    /// The solver could not make progress, and why.
    Stalled(StallReason),
}

impl LmTermination {
    /// Whether the solver converged (a stall is not a success).
    pub fn was_successful(self) -> bool {
        matches!(self, LmTermination::Converged(_))
    }

    /// A one-line description, also the message of argmin's `SolverExit` for a stall.
    pub fn text(self) -> &'static str {
        match self {
            LmTermination::Converged(ConvergedBy::CostChange) => {
                "converged: relative cost change below ftol"
            }
            LmTermination::Converged(ConvergedBy::Step) => "converged: step below xtol",
            LmTermination::Converged(ConvergedBy::Gradient) => {
                "converged: scaled gradient below gtol"
            }
            LmTermination::Converged(ConvergedBy::ZeroCost) => "converged: zero residuals",
            LmTermination::Stalled(StallReason::DampingExploded) => {
                "stalled: damping exploded without a decrease of the cost"
            }
            LmTermination::Stalled(StallReason::NonFiniteStart) => {
                "stalled: the cost at the start is not finite"
            }
            LmTermination::Stalled(StallReason::NonFiniteJacobian) => {
                "stalled: the Jacobian is not finite"
            }
        }
    }

    fn reason(self) -> TerminationReason {
        match self {
            LmTermination::Converged(_) => TerminationReason::SolverConverged,
            LmTermination::Stalled(_) => TerminationReason::SolverExit(self.text().to_string()),
        }
    }
}

/// # Levenberg-Marquardt with box bounds
///
/// Requires an initial parameter vector; the problem must implement [`Operator`] (residuals)
/// and [`Jacobian`]. See the module documentation for the method.
#[derive(Clone, Debug)]
pub struct LevenbergMarquardt {
    ftol: f64,
    xtol: f64,
    gtol: f64,
    tau: f64,
    lower: Option<DVector<f64>>,
    upper: Option<DVector<f64>>,
    lambda: f64,
    nu: f64,
    scale: DVector<f64>,
    geodesic: bool,
    termination: Option<LmTermination>,
}

impl Default for LevenbergMarquardt {
    fn default() -> Self {
        Self::new()
    }
}

impl LevenbergMarquardt {
    /// ftol = xtol = 1e-10, gtol = 1e-10, initial damping tau = 1e-3, no bounds.
    pub fn new() -> Self {
        Self {
            ftol: 1e-10,
            xtol: 1e-10,
            gtol: 1e-10,
            tau: 1e-3,
            lower: None,
            upper: None,
            lambda: 0.0,
            nu: 2.0,
            scale: DVector::zeros(0),
            geodesic: false,
            termination: None,
        }
    }

    fn tolerance(value: f64, name: &str) -> Result<f64, Error> {
        if value.is_finite() && value >= 0.0 {
            Ok(value)
        } else {
            Err(argmin_error!(
                InvalidParameter,
                format!("Levenberg-Marquardt: {name} must be finite and >= 0, got {value}")
            ))
        }
    }

    /// Relative cost change tolerance (>= 0; 0 switches the test off).
    pub fn with_ftol(mut self, ftol: f64) -> Result<Self, Error> {
        self.ftol = Self::tolerance(ftol, "ftol")?;
        Ok(self)
    }

    /// Relative step tolerance (>= 0).
    pub fn with_xtol(mut self, xtol: f64) -> Result<Self, Error> {
        self.xtol = Self::tolerance(xtol, "xtol")?;
        Ok(self)
    }

    /// Scaled gradient tolerance (>= 0).
    pub fn with_gtol(mut self, gtol: f64) -> Result<Self, Error> {
        self.gtol = Self::tolerance(gtol, "gtol")?;
        Ok(self)
    }

    /// Adds the geodesic acceleration to every trial step (off by default; see the module
    /// documentation).
    pub fn with_geodesic_acceleration(mut self, on: bool) -> Self {
        self.geodesic = on;
        self
    }

    /// The geodesic acceleration a of scaled velocity z (Transtrum & Sethna 2012): the second
    /// directional derivative r_vv = (2 / h) ((r(u + h v) - r(u)) / h - J v) of the residuals
    /// along v = D^-1/2 z by finite differences (h = GEODESIC_H), then a = -(J_s^T J_s +
    /// lambda I)^-1 J_s^T r_vv. `None` where it is not finite, or 2 |a| > GEODESIC_ALPHA |z|
    /// (the second-order term would not be small).
    fn acceleration<O>(
        &self,
        problem: &mut Problem<O>,
        at: &Linearized,
        z: &DVector<f64>,
    ) -> Result<Option<DVector<f64>>, Error>
    where
        O: Operator<Param = DVector<f64>, Output = DVector<f64>>,
    {
        let mut uh = at.u.clone();
        for (c, &i) in at.moving.iter().enumerate() {
            uh[i] = at.u[i] + GEODESIC_H * z[c] / at.d[i];
        }
        let r_h = problem.apply(&uh)?;
        let r_vv = ((&r_h - &at.r) / GEODESIC_H - &at.js * z) * (2.0 / GEODESIC_H);
        if !r_vv.iter().all(|x| x.is_finite()) {
            return Ok(None);
        }
        let a = at.solver.solve(&at.js.tr_mul(&r_vv), self.lambda);
        Ok(
            (a.iter().all(|x| x.is_finite()) && 2.0 * a.norm() <= GEODESIC_ALPHA * z.norm())
                .then_some(a),
        )
    }

    /// Initial damping relative to the scaled J^T J (> 0; 1e-3 by default, 1e-6 for a start
    /// that is known to be close).
    pub fn with_initial_damping(mut self, tau: f64) -> Result<Self, Error> {
        if !(tau.is_finite() && tau > 0.0) {
            return Err(argmin_error!(
                InvalidParameter,
                format!("Levenberg-Marquardt: initial damping must be finite and > 0, got {tau}")
            ));
        }
        self.tau = tau;
        Ok(self)
    }

    /// Box bounds lo <= u <= hi (infinite bounds allowed, lo <= hi, no NaN).
    pub fn with_bounds(mut self, lower: DVector<f64>, upper: DVector<f64>) -> Result<Self, Error> {
        if lower.len() != upper.len() {
            return Err(argmin_error!(
                InvalidParameter,
                "Levenberg-Marquardt: lower and upper bounds differ in length"
            ));
        }
        if lower
            .iter()
            .zip(upper.iter())
            .any(|(l, h)| l.is_nan() || h.is_nan() || l > h)
        {
            return Err(argmin_error!(
                InvalidParameter,
                "Levenberg-Marquardt: every lower bound must be <= its upper bound (and not NaN)"
            ));
        }
        self.lower = Some(lower);
        self.upper = Some(upper);
        Ok(self)
    }

    /// How the solver ended, once it has (`None` while running or when argmin's iteration
    /// limit ended it).
    pub fn termination(&self) -> Option<LmTermination> {
        self.termination
    }

    /// The damping parameter lambda (relative to the scaled J^T J).
    pub fn damping(&self) -> f64 {
        self.lambda
    }

    /// Marquardt scaling: raises the running maximum of diag(J^T J) and returns the column
    /// scales, its square roots floored so no column is undamped.
    fn scaling(&mut self, j: &DMatrix<f64>) -> Vec<f64> {
        for (i, c) in j.column_iter().enumerate() {
            self.scale[i] = self.scale[i].max(c.norm_squared());
        }
        let max_scale = self.scale.max();
        let floor = if max_scale > 0.0 {
            max_scale * f64::EPSILON
        } else {
            1.0
        };
        self.scale.iter().map(|s| s.max(floor).sqrt()).collect()
    }

    /// The point the step of the current damping reaches (geodesic acceleration added where
    /// on), clamped to the bounds, and its cost.
    fn trial<O>(&self, problem: &mut Problem<O>, at: &Linearized) -> Result<Trial, Error>
    where
        O: Operator<Param = DVector<f64>, Output = DVector<f64>>,
    {
        let u = &at.u;
        let mut z = at.solver.step(self.lambda);
        if self.geodesic
            && let Some(a) = self.acceleration(problem, at, &z)?
        {
            z += a * 0.5;
        }
        let mut point = u.clone();
        for (c, &i) in at.moving.iter().enumerate() {
            point[i] = (u[i] + z[c] / at.d[i]).clamp(at.lo[i], at.hi[i]);
        }
        let step = &point - u;
        let small = step.norm() <= self.xtol * (u.norm() + self.xtol);
        // L(0) - L(step) = -g.step - 0.5 |J step|^2, for the projected step.
        let predicted = -at.g.dot(&step) - 0.5 * (&at.j * &step).norm_squared();
        let residuals = problem.apply(&point)?;
        let cost = 0.5 * residuals.norm_squared();
        Ok(Trial {
            point,
            residuals,
            cost,
            predicted,
            small,
        })
    }

    /// Takes a trial that lowered the cost: updates the damping from the gain ratio, and
    /// stops on a non-finite Jacobian, a zero cost, a small cost change or a small step.
    fn accept<O>(
        &mut self,
        problem: &mut Problem<O>,
        state: LmState,
        trial: Trial,
        cost: f64,
        trials: u64,
    ) -> Result<(LmState, Option<KV>), Error>
    where
        O: Jacobian<Param = DVector<f64>, Jacobian = DMatrix<f64>>,
    {
        let Trial {
            point,
            residuals,
            cost: cost_trial,
            predicted,
            small,
        } = trial;
        let rho = if predicted > 0.0 {
            (cost - cost_trial) / predicted
        } else {
            0.5
        };
        self.lambda =
            (self.lambda * (1.0 / 3.0f64).max(1.0 - (2.0 * rho - 1.0).powi(3))).max(LAMBDA_MIN);
        self.nu = 2.0;
        let j_trial = problem.jacobian(&point)?;
        let kv = kv!(
            "accepted" => true;
            "lambda" => self.lambda;
            "rho" => rho;
            "trials" => trials;
        );
        if !all_finite(&j_trial) {
            // Keep the better point (its cost is finite) and stop there.
            self.termination = Some(LmTermination::Stalled(StallReason::NonFiniteJacobian));
            let next = state.param(point).residuals(residuals).cost(cost_trial);
            return Ok((next, Some(kv)));
        }
        let g_trial = j_trial.tr_mul(&residuals);
        if cost_trial == 0.0 {
            self.termination = Some(LmTermination::Converged(ConvergedBy::ZeroCost));
        } else if cost - cost_trial <= self.ftol * cost && predicted.abs() <= self.ftol * cost {
            self.termination = Some(LmTermination::Converged(ConvergedBy::CostChange));
        } else if small {
            self.termination = Some(LmTermination::Converged(ConvergedBy::Step));
        }
        let next = state
            .param(point)
            .residuals(residuals)
            .cost(cost_trial)
            .jacobian(j_trial)
            .gradient(g_trial);
        Ok((next, Some(kv)))
    }

    fn bounds(&self, n: usize) -> (DVector<f64>, DVector<f64>) {
        (
            self.lower
                .clone()
                .unwrap_or_else(|| DVector::from_element(n, f64::NEG_INFINITY)),
            self.upper
                .clone()
                .unwrap_or_else(|| DVector::from_element(n, f64::INFINITY)),
        )
    }

    /// Scaled projected gradient: max_j |g_j| / (|J_j| |r|) over the coordinates that may move.
    fn gradient_measure(&self, state: &LmState) -> Option<f64> {
        let u = state.get_param()?;
        let g = state.get_gradient()?;
        let j = state.get_jacobian()?;
        let r_norm = (2.0 * state.get_cost()).sqrt();
        let (lo, hi) = self.bounds(u.len());
        let mut worst: f64 = 0.0;
        for i in 0..u.len() {
            if is_held(u[i], g[i], lo[i], hi[i]) {
                continue;
            }
            let col = j.column(i).norm();
            if col > 0.0 {
                worst = worst.max(g[i].abs() / (col * r_norm));
            }
        }
        Some(worst)
    }
}

/// The current point of one iteration, linearized: what its trial steps share.
struct Linearized {
    u: DVector<f64>,
    r: DVector<f64>,
    j: DMatrix<f64>,
    /// J^T r.
    g: DVector<f64>,
    lo: DVector<f64>,
    hi: DVector<f64>,
    /// Column scales.
    d: Vec<f64>,
    /// The parameters not held at a bound.
    moving: Vec<usize>,
    /// The moving columns of J, scaled.
    js: DMatrix<f64>,
    solver: StepSolver,
}

/// One trial step: where it lands, its residuals and cost.
struct Trial {
    point: DVector<f64>,
    residuals: DVector<f64>,
    cost: f64,
    /// L(0) - L(step), the decrease the linear model predicts.
    predicted: f64,
    /// Within xtol of the current point.
    small: bool,
}

/// The columns of J of the moving parameters, each divided by its scale.
fn scaled_columns(j: &DMatrix<f64>, moving: &[usize], d: &[f64]) -> DMatrix<f64> {
    let mut js = DMatrix::zeros(j.nrows(), moving.len());
    for (c, &i) in moving.iter().enumerate() {
        js.set_column(c, &(j.column(i) / d[i]));
    }
    js
}

/// A coordinate on a bound whose descent direction -g leaves the box.
fn is_held(u: f64, g: f64, lo: f64, hi: f64) -> bool {
    (u <= lo && g > 0.0) || (u >= hi && g < 0.0)
}

fn all_finite(m: &DMatrix<f64>) -> bool {
    m.iter().all(|v| v.is_finite())
}

/// The damped step for any lambda, from one factorization of the scaled Jacobian.
struct StepSolver {
    /// J_s^T r.
    jtr: DVector<f64>,
    factor: Factor,
}

/// How `StepSolver` solves (J_s^T J_s + lambda I) x = -b.
enum Factor {
    /// x = -V diag(1 / (s^2 + lambda)) V^T b (= -V diag(s / (s^2 + lambda)) U^T y for
    /// b = J_s^T y, J_s = U S V^T, without forming U); directions with s = 0 get none.
    Svd {
        v: DMatrix<f64>,
        sigma: DVector<f64>,
    },
    /// Cholesky of the normal equations, or -b / (diag + lambda) where that fails.
    Normal { jtj: DMatrix<f64> },
}

impl StepSolver {
    /// The SVD is that of R in J_s = Q R (p x p) when J_s has at least as many rows as
    /// columns: the same singular values and V as J_s's own, at a fraction of the cost of
    /// bidiagonalizing the N x p matrix and accumulating its U.
    fn new(js: &DMatrix<f64>, r: &DVector<f64>) -> Self {
        let small = if js.nrows() >= js.ncols() {
            js.clone().qr().r()
        } else {
            js.clone()
        };
        let factor = match small
            .try_svd(false, true, f64::EPSILON, 10_000)
            .and_then(|svd| svd.v_t.map(|v_t| (v_t.transpose(), svd.singular_values)))
        {
            Some((v, sigma)) => Factor::Svd { v, sigma },
            None => Factor::Normal { jtj: js.tr_mul(js) },
        };
        Self {
            jtr: js.tr_mul(r),
            factor,
        }
    }

    /// -(J_s^T J_s + lambda I)^-1 b.
    fn solve(&self, b: &DVector<f64>, lambda: f64) -> DVector<f64> {
        match &self.factor {
            Factor::Svd { v, sigma } => {
                // A direction the Jacobian does not see gets no step (its V^T b is rounding
                // noise, which 1 / lambda would amplify).
                let s_max = sigma.iter().copied().fold(0.0, f64::max);
                let vtb = v.tr_mul(b);
                let coef = DVector::from_iterator(
                    sigma.len(),
                    sigma.iter().zip(vtb.iter()).map(|(&s, &c)| {
                        if s <= s_max * f64::EPSILON {
                            0.0
                        } else {
                            -c / (s * s + lambda)
                        }
                    }),
                );
                v * coef
            }
            Factor::Normal { jtj } => {
                let n = b.len();
                let a = jtj + DMatrix::identity(n, n) * lambda;
                let fallback =
                    || DVector::from_iterator(n, (0..n).map(|i| -b[i] / (jtj[(i, i)] + lambda)));
                match a.cholesky() {
                    Some(ch) => {
                        let d = ch.solve(&(-b));
                        if d.iter().all(|x| x.is_finite()) {
                            d
                        } else {
                            fallback()
                        }
                    }
                    None => fallback(),
                }
            }
        }
    }

    /// The scaled step for damping lambda.
    fn step(&self, lambda: f64) -> DVector<f64> {
        self.solve(&self.jtr, lambda)
    }
}

impl<O> Solver<O, LmState> for LevenbergMarquardt
where
    O: Operator<Param = DVector<f64>, Output = DVector<f64>>
        + Jacobian<Param = DVector<f64>, Jacobian = DMatrix<f64>>,
{
    fn name(&self) -> &str {
        "Levenberg-Marquardt (box-bounded)"
    }

    fn init(
        &mut self,
        problem: &mut Problem<O>,
        mut state: LmState,
    ) -> Result<(LmState, Option<KV>), Error> {
        let mut u = state.take_param().ok_or_else(argmin_error_closure!(
            NotInitialized,
            concat!(
                "`LevenbergMarquardt` requires an initial parameter vector. ",
                "Please provide an initial guess via `Executor`s `configure` method."
            )
        ))?;
        let n = u.len();
        if self.lower.as_ref().is_some_and(|l| l.len() != n) {
            return Err(argmin_error!(
                InvalidParameter,
                "Levenberg-Marquardt: bounds and initial parameters differ in length"
            ));
        }
        let (lo, hi) = self.bounds(n);
        for i in 0..n {
            u[i] = u[i].clamp(lo[i], hi[i]);
        }
        self.termination = None;
        self.lambda = self.tau;
        self.nu = 2.0;
        let r = problem.apply(&u)?;
        let cost = 0.5 * r.norm_squared();
        if !cost.is_finite() {
            self.termination = Some(LmTermination::Stalled(StallReason::NonFiniteStart));
            return Ok((state.param(u).residuals(r).cost(f64::INFINITY), None));
        }
        let j = problem.jacobian(&u)?;
        if !all_finite(&j) {
            self.termination = Some(LmTermination::Stalled(StallReason::NonFiniteJacobian));
            return Ok((state.param(u).residuals(r).cost(cost), None));
        }
        self.scale = DVector::from_iterator(n, j.column_iter().map(|c| c.norm_squared()));
        let g = j.tr_mul(&r);
        Ok((
            state
                .param(u)
                .residuals(r)
                .cost(cost)
                .jacobian(j)
                .gradient(g),
            Some(kv!("lambda" => self.lambda;)),
        ))
    }

    fn next_iter(
        &mut self,
        problem: &mut Problem<O>,
        state: LmState,
    ) -> Result<(LmState, Option<KV>), Error> {
        let missing =
            argmin_error_closure!(PotentialBug, "`LevenbergMarquardt`: state not initialized");
        let u = state.get_param().ok_or_else(missing)?.clone();
        let r = state.get_residuals().ok_or_else(missing)?.clone();
        let j = state.get_jacobian().ok_or_else(missing)?.clone();
        let g = state.get_gradient().ok_or_else(missing)?.clone();
        let cost = state.get_cost();
        let (lo, hi) = self.bounds(u.len());
        let d = self.scaling(&j);
        let moving: Vec<usize> = (0..u.len())
            .filter(|&i| !is_held(u[i], g[i], lo[i], hi[i]))
            .collect();
        if moving.is_empty() {
            self.termination = Some(LmTermination::Converged(ConvergedBy::Gradient));
            return Ok((state, Some(kv!("accepted" => false;))));
        }
        let js = scaled_columns(&j, &moving, &d);
        let at = Linearized {
            solver: StepSolver::new(&js, &r),
            u,
            r,
            j,
            g,
            lo,
            hi,
            d,
            moving,
            js,
        };

        let mut trials: u64 = 0;
        loop {
            trials += 1;
            let trial = self.trial(problem, &at)?;
            if trial.cost.is_finite() && trial.cost < cost {
                return self.accept(problem, state, trial, cost, trials);
            }
            // Rejected: a step this small that does not lower the cost means the point is a
            // minimum to within xtol; otherwise raise the damping and try again.
            if trial.small {
                self.termination = Some(LmTermination::Converged(ConvergedBy::Step));
                return Ok((state, Some(kv!("accepted" => false; "trials" => trials;))));
            }
            self.lambda *= self.nu;
            self.nu *= 2.0;
            if self.lambda > LAMBDA_MAX {
                self.termination = Some(LmTermination::Stalled(StallReason::DampingExploded));
                return Ok((state, Some(kv!("accepted" => false; "trials" => trials;))));
            }
        }
    }

    fn terminate(&mut self, state: &LmState) -> TerminationStatus {
        if self.termination.is_none() {
            if state.get_param().is_some_and(|u| u.is_empty()) {
                self.termination = Some(LmTermination::Converged(ConvergedBy::Gradient));
            } else if state.get_cost() == 0.0 {
                self.termination = Some(LmTermination::Converged(ConvergedBy::ZeroCost));
            } else if self.gradient_measure(state).is_some_and(|m| m <= self.gtol) {
                self.termination = Some(LmTermination::Converged(ConvergedBy::Gradient));
            }
        }
        match self.termination {
            Some(t) => TerminationStatus::Terminated(t.reason()),
            None => TerminationStatus::NotTerminated,
        }
    }
}

/// Whether an iteration's key-value log says its step was accepted.
pub fn was_accepted(kv: &KV) -> bool {
    matches!(kv.get("accepted"), Some(KvValue::Bool(true)))
}

#[cfg(test)]
mod tests {
    use super::*;
    use argmin::core::{Executor, OptimizationResult};

    #[test]
    fn each_termination_says_what_it_is() {
        let all = [
            LmTermination::Converged(ConvergedBy::CostChange),
            LmTermination::Converged(ConvergedBy::Step),
            LmTermination::Converged(ConvergedBy::Gradient),
            LmTermination::Converged(ConvergedBy::ZeroCost),
            LmTermination::Stalled(StallReason::DampingExploded),
            LmTermination::Stalled(StallReason::NonFiniteStart),
            LmTermination::Stalled(StallReason::NonFiniteJacobian),
        ];
        let texts: std::collections::HashSet<_> = all.iter().map(|t| t.text()).collect();
        assert_eq!(texts.len(), all.len(), "{texts:?}");
        for t in all {
            let prefix = if t.was_successful() {
                "converged: "
            } else {
                "stalled: "
            };
            assert!(t.text().starts_with(prefix), "{t:?}: {}", t.text());
        }
    }

    /// A problem given by its residuals and the Jacobian it reports (which need not be theirs).
    #[derive(Clone, Copy)]
    struct Given {
        r: fn(&DVector<f64>) -> DVector<f64>,
        j: fn(&DVector<f64>) -> DMatrix<f64>,
    }

    impl Operator for Given {
        type Param = DVector<f64>;
        type Output = DVector<f64>;
        fn apply(&self, p: &DVector<f64>) -> Result<DVector<f64>, Error> {
            Ok((self.r)(p))
        }
    }

    impl Jacobian for Given {
        type Param = DVector<f64>;
        type Jacobian = DMatrix<f64>;
        fn jacobian(&self, p: &DVector<f64>) -> Result<DMatrix<f64>, Error> {
            Ok((self.j)(p))
        }
    }

    /// ROSENBROCK as least squares: r = (10 (y - x^2), 1 - x); minimum (1, 1) with zero cost.
    const ROSENBROCK: Given = Given {
        r: |p| DVector::from_vec(vec![10.0 * (p[1] - p[0] * p[0]), 1.0 - p[0]]),
        j: |p| DMatrix::from_row_slice(2, 2, &[-20.0 * p[0], 10.0, -1.0, 0.0]),
    };

    /// The solver run on `problem` from `start` for at most `iters` iterations.
    fn execute<P>(
        problem: P,
        solver: LevenbergMarquardt,
        start: &[f64],
        iters: u64,
    ) -> OptimizationResult<P, LevenbergMarquardt, LmState>
    where
        P: Operator<Param = DVector<f64>, Output = DVector<f64>>
            + Jacobian<Param = DVector<f64>, Jacobian = DMatrix<f64>>,
    {
        Executor::new(problem, solver)
            .configure(|s| s.param(DVector::from_vec(start.to_vec())).max_iters(iters))
            .ctrlc(false)
            .run()
            .unwrap()
    }

    fn run(solver: LevenbergMarquardt, start: [f64; 2]) -> (DVector<f64>, LevenbergMarquardt, u64) {
        let res = execute(ROSENBROCK, solver, &start, 200);
        let iters = res.state.get_iter();
        (
            res.state.get_best_param().unwrap().clone(),
            res.solver,
            iters,
        )
    }

    /// r = ln(1 - x) - ln(1/4): the root x = 0.75 lies next to a region (x >= 1) where the
    /// residual is NaN; the first Gauss-Newton step from 0 lands there.
    const NEAR_NAN: Given = Given {
        r: |p| DVector::from_vec(vec![(1.0 - p[0]).ln() - 0.25f64.ln()]),
        j: |p| DMatrix::from_element(1, 1, -1.0 / (1.0 - p[0])),
    };

    /// r = A u - b for an inconsistent system (least cost 1/3 at u = (1, 1)): the linear
    /// model of the cost is exact, so every step's actual decrease is the predicted one.
    const LINEAR: Given = Given {
        r: |p| DVector::from_vec(vec![p[0] - 1.0, 2.0 * p[1] - 1.0, p[0] + p[1] - 3.0]),
        j: |_| DMatrix::from_row_slice(3, 2, &[1.0, 0.0, 0.0, 2.0, 1.0, 1.0]),
    };

    /// `LINEAR` with its residuals multiplied by a constant.
    struct ScaledLinear(f64);

    impl Operator for ScaledLinear {
        type Param = DVector<f64>;
        type Output = DVector<f64>;
        fn apply(&self, p: &DVector<f64>) -> Result<DVector<f64>, Error> {
            Ok(LINEAR.apply(p)? * self.0)
        }
    }

    impl Jacobian for ScaledLinear {
        type Param = DVector<f64>;
        type Jacobian = DMatrix<f64>;
        fn jacobian(&self, p: &DVector<f64>) -> Result<DMatrix<f64>, Error> {
            Ok(LINEAR.jacobian(p)? * self.0)
        }
    }

    /// A solver with initial damping 1e-2 and the tolerances (ftol, xtol, gtol).
    fn tuned((ftol, xtol, gtol): (f64, f64, f64)) -> LevenbergMarquardt {
        LevenbergMarquardt::new()
            .with_initial_damping(1e-2)
            .and_then(|s| s.with_ftol(ftol))
            .and_then(|s| s.with_xtol(xtol))
            .and_then(|s| s.with_gtol(gtol))
            .unwrap()
    }

    /// The linear problem, residuals scaled by `scale`, from u = 0 with the tolerances given
    /// as (ftol, xtol, gtol): (solver, iterations, end point).
    fn scaled_linear_run(
        scale: f64,
        (ftol, xtol, gtol): (f64, f64, f64),
        iters: u64,
    ) -> (LevenbergMarquardt, u64, DVector<f64>) {
        let res = execute(
            ScaledLinear(scale),
            tuned((ftol, xtol, gtol)),
            &[0.0; 2],
            iters,
        );
        let iters = res.state.get_iter();
        let u = res.state.get_best_param().unwrap().clone();
        (res.solver, iters, u)
    }

    /// The linear problem from u = 0 with every tolerance off but those given.
    fn linear_run(ftol: f64, gtol: f64, iters: u64) -> (LevenbergMarquardt, u64) {
        let (solver, iters, _) = scaled_linear_run(1.0, (ftol, 0.0, gtol), iters);
        (solver, iters)
    }

    #[test]
    fn the_steps_do_not_depend_on_the_scale_of_the_residuals() {
        // Marquardt's scaling and a damping relative to it make every step invariant to
        // r -> c r: the same path, the same damping, for residuals of any size.
        let (solver, _, u) = scaled_linear_run(1.0, (0.0, 0.0, 0.0), 4);
        for c in [1e-4, 1e4] {
            let (scaled, _, v) = scaled_linear_run(c, (0.0, 0.0, 0.0), 4);
            assert!((&u - &v).norm() <= 1e-12 * u.norm(), "c = {c}: {v} vs {u}");
            let (a, b) = (scaled.damping(), solver.damping());
            assert!((a - b).abs() <= 1e-12 * b, "c = {c}: {a} vs {b}");
        }
    }

    #[test]
    fn the_step_test_stops_on_a_step_below_xtol() {
        // Steps of ~1.4, ~1e-2, ~1e-6 (each about lambda times the last) from u = 0: with
        // xtol = 1e-3 the third one is below xtol (|u| + xtol) ~ 1.4e-3.
        let (solver, done, _) = scaled_linear_run(1.0, (0.0, 1e-3, 0.0), 50);
        assert_eq!(
            (solver.termination(), done),
            (Some(LmTermination::Converged(ConvergedBy::Step)), 3)
        );
    }

    /// r = (u - 1, u + 1): least cost 1 at u = 0, where |u| is far below any xtol.
    const CENTERED: Given = Given {
        r: |p| DVector::from_vec(vec![p[0] - 1.0, p[0] + 1.0]),
        j: |_| DMatrix::from_element(2, 1, 1.0),
    };

    #[test]
    fn the_step_test_holds_at_the_origin_through_its_xtol_squared_term() {
        // From u = 0.5 the steps shrink with u towards the least cost at 0. Near 0 the test
        // |step| <= xtol (|u| + xtol) is |step| <= xtol^2 = 0.01, and the first step that
        // small ends the run; without the xtol^2 term no step could pass it near the origin.
        let res = execute(CENTERED, tuned((0.0, 0.1, 0.0)), &[0.5], 100);
        let u = res.state.get_best_param().unwrap()[0];
        assert_eq!(
            res.solver.termination(),
            Some(LmTermination::Converged(ConvergedBy::Step)),
            "at u = {u}"
        );
        assert!(u.abs() < 1e-3, "{u}");
    }

    #[test]
    fn the_scales_are_the_running_column_maxima_floored() {
        // d_i = sqrt(max over iterations of |J_i|^2), floored at sqrt(eps max_i d_i^2); a J
        // of zeros has scales 1, so that no step divides by 0.
        let mut solver = LevenbergMarquardt::new();
        solver.scale = DVector::zeros(2);
        assert_eq!(solver.scaling(&DMatrix::zeros(3, 2)), vec![1.0, 1.0]);
        let j = DMatrix::from_row_slice(2, 2, &[3.0, 0.0, 4.0, 0.0]);
        let floor = (25.0 * f64::EPSILON).sqrt();
        assert_eq!(solver.scaling(&j), vec![5.0, floor]);
        let smaller = DMatrix::from_row_slice(2, 2, &[0.0, 1.0, 1.0, 0.0]);
        assert_eq!(solver.scaling(&smaller), vec![5.0, 1.0]);
    }

    /// (u, cost) after init and each accepted step, with that step's logged (rho, lambda,
    /// trials).
    type Steps = Vec<(DVector<f64>, f64, Option<(f64, f64, u64)>)>;

    #[derive(Clone, Default)]
    struct StepLog(std::sync::Arc<std::sync::Mutex<Steps>>);

    impl StepLog {
        fn push(&self, state: &LmState, logged: Option<(f64, f64, u64)>) {
            let u = state.get_param().unwrap().clone();
            self.0.lock().unwrap().push((u, state.get_cost(), logged));
        }
    }

    impl argmin::core::observers::Observe<LmState> for StepLog {
        fn observe_init(&mut self, _: &str, state: &LmState, _: &KV) -> Result<(), Error> {
            self.push(state, None);
            Ok(())
        }

        fn observe_iter(&mut self, state: &LmState, kv: &KV) -> Result<(), Error> {
            let float = |k| match kv.get(k) {
                Some(KvValue::Float(v)) => *v,
                other => panic!("{k}: {other:?}"),
            };
            if was_accepted(kv) {
                let trials = match kv.get("trials") {
                    Some(KvValue::Uint(n)) => *n,
                    other => panic!("trials: {other:?}"),
                };
                self.push(state, Some((float("rho"), float("lambda"), trials)));
            }
            Ok(())
        }
    }

    /// Checks every accepted step of `problem` from `start` (initial damping `tau`) against the
    /// definitions: rho = actual / predicted decrease, predicted = -g.s - |J s|^2 / 2 from the
    /// problem's own J at the step's start; each rejected trial multiplies lambda by nu = 2, 4,
    /// 8, ...; the accepted one by max(1/3, 1 - (2 rho - 1)^3) (Nielsen), floored at
    /// LAMBDA_MIN. Returns (steps checked, steps with a factor above 1/3, the most rejections).
    fn check_steps<P>(problem: P, start: &[f64], tau: f64) -> (usize, usize, u64)
    where
        P: Operator<Param = DVector<f64>, Output = DVector<f64>>
            + Jacobian<Param = DVector<f64>, Jacobian = DMatrix<f64>>
            + Clone
            + 'static,
    {
        let log = StepLog::default();
        let solver = LevenbergMarquardt::new().with_initial_damping(tau).unwrap();
        Executor::new(problem.clone(), solver)
            .configure(|s| s.param(DVector::from_vec(start.to_vec())).max_iters(200))
            .add_observer(log.clone(), argmin::core::observers::ObserverMode::Always)
            .ctrlc(false)
            .run()
            .unwrap();
        let steps = log.0.lock().unwrap().clone();
        let (mut lambda, mut checked, mut slowed, mut most) = (tau, 0, 0, 0);
        for w in steps.windows(2) {
            let ((u0, c0, _), (u1, c1, Some((rho, lambda1, trials)))) = (&w[0], &w[1]) else {
                panic!("an accepted step without its log");
            };
            let (r, j) = (problem.apply(u0).unwrap(), problem.jacobian(u0).unwrap());
            let s = u1 - u0;
            let predicted = -(j.tr_mul(&r)).dot(&s) - 0.5 * (&j * &s).norm_squared();
            if predicted > 1e-20 {
                let want = (c0 - c1) / predicted;
                assert!(
                    (rho - want).abs() <= 1e-6 * want.abs().max(1.0),
                    "{rho} vs {want}"
                );
            }
            let rejected = (trials - 1) as i32;
            let raised = lambda * 2f64.powi(rejected * (rejected + 1) / 2);
            let factor = (1.0 / 3.0f64).max(1.0 - (2.0 * rho - 1.0).powi(3));
            let want = (raised * factor).max(LAMBDA_MIN);
            assert!(
                (lambda1 - want).abs() <= 1e-12 * want,
                "after {rejected} rejections: {lambda1} vs {want}"
            );
            checked += 1;
            slowed += usize::from(factor > 0.34);
            most = most.max(trials - 1);
            lambda = *lambda1;
        }
        (checked, slowed, most)
    }

    #[test]
    fn the_gain_ratio_and_the_damping_follow_their_definitions() {
        // Rosenbrock: many steps, some where the rule gives more than the floor factor 1/3.
        let (checked, slowed, _) = check_steps(ROSENBROCK, &[-1.2, 1.0], 1e-3);
        assert!(
            checked >= 5 && slowed >= 1,
            "{checked} checked, {slowed} slowed"
        );
        // NEAR_NAN from 0 with almost no damping: the Gauss-Newton step lands where r is NaN,
        // and lambda must rise through several rejected trials (nu = 2, 4, 8, not 2, 4, 6).
        let (checked, _, most) = check_steps(NEAR_NAN, &[0.0], 1e-9);
        assert!(
            checked >= 1 && most >= 3,
            "{checked} checked, at most {most} rejected"
        );
    }

    #[test]
    fn the_normal_equations_give_the_damped_step_of_the_svd() {
        // The normal-equations factor is the fallback where the SVD fails: the same step
        // -(J^T J + lambda I)^-1 b, and -b_i / (J^T J_ii + lambda) where Cholesky fails.
        let js = DMatrix::from_row_slice(
            4,
            3,
            &[1.0, 2.0, 0.5, 0.0, 1.0, -1.0, 3.0, 0.2, 0.1, 1.0, 1.0, 1.0],
        );
        let r = DVector::from_vec(vec![0.3, -1.0, 2.0, 0.5]);
        let svd = StepSolver::new(&js, &r);
        let normal = StepSolver {
            jtr: js.tr_mul(&r),
            factor: Factor::Normal {
                jtj: js.tr_mul(&js),
            },
        };
        for lambda in [1e-3, 1.0] {
            let (a, b) = (svd.step(lambda), normal.step(lambda));
            let lhs = (js.tr_mul(&js) + DMatrix::identity(3, 3) * lambda) * &b;
            assert!(
                (lhs + js.tr_mul(&r)).norm() <= 1e-12,
                "lambda {lambda}: {b}"
            );
            assert!((a - &b).norm() <= 1e-12 * b.norm(), "lambda {lambda}");
        }
        // An indefinite matrix (no Cholesky factor): the diagonal step.
        let indefinite = StepSolver {
            jtr: DVector::from_vec(vec![1.0, -2.0]),
            factor: Factor::Normal {
                jtj: DMatrix::from_row_slice(2, 2, &[1.0, 3.0, 3.0, 1.0]),
            },
        };
        let d = indefinite.step(0.5);
        assert_eq!(d, DVector::from_vec(vec![-1.0 / 1.5, 2.0 / 1.5]));
    }

    #[test]
    fn the_gradient_measure_scales_each_component_and_skips_held_ones() {
        // At u = 0 of `LINEAR`: r = (-1, -1, -3), g = J^T r = (-4, -5), |J_1| = sqrt 2,
        // |J_2| = sqrt 5, |r| = sqrt 11: the measure is max(4 / sqrt 22, 5 / sqrt 55).
        let u = DVector::zeros(2);
        let (r, j) = (LINEAR.apply(&u).unwrap(), LINEAR.jacobian(&u).unwrap());
        let state = LmState::new()
            .param(u)
            .cost(0.5 * r.norm_squared())
            .gradient(j.tr_mul(&r))
            .jacobian(j);
        let free = LevenbergMarquardt::new();
        let m = free.gradient_measure(&state).unwrap();
        assert!((m - 4.0 / 22f64.sqrt()).abs() < 1e-15, "{m}");
        // With u_1 <= 0 its descent direction (+4) leaves the box: only u_2 counts.
        let v = |a: &[f64]| DVector::from_vec(a.to_vec());
        let bounded = LevenbergMarquardt::new()
            .with_bounds(v(&[-1.0, -1.0]), v(&[0.0, 1.0]))
            .unwrap();
        let m = bounded.gradient_measure(&state).unwrap();
        assert!((m - 5.0 / 55f64.sqrt()).abs() < 1e-15, "{m}");
    }

    #[test]
    fn a_coordinate_is_held_only_on_a_bound_it_would_leave() {
        let (lo, hi) = (0.0, 1.0);
        for (u, g, held) in [
            (lo, 1.0, true),
            (lo, -1.0, false),
            (lo, 0.0, false),
            (hi, -1.0, true),
            (hi, 1.0, false),
            (hi, 0.0, false),
            (0.5, 1.0, false),
            (0.5, -1.0, false),
        ] {
            assert_eq!(is_held(u, g, lo, hi), held, "u = {u}, g = {g}");
        }
        assert!(all_finite(&DMatrix::from_element(2, 2, 1.0)));
        let mut m = DMatrix::from_element(2, 2, 1.0);
        m[(1, 0)] = f64::NAN;
        assert!(!all_finite(&m));
        assert!(was_accepted(&kv!("accepted" => true;)));
        assert!(!was_accepted(&kv!("accepted" => false;)));
        assert!(!was_accepted(&kv!("trials" => 3u64;)));
    }

    /// ROSENBROCK linearized at `u` as `next_iter` does it (no bounds).
    fn rosenbrock_at(solver: &mut LevenbergMarquardt, u: &[f64]) -> Linearized {
        let u = DVector::from_vec(u.to_vec());
        let (r, j) = (
            ROSENBROCK.apply(&u).unwrap(),
            ROSENBROCK.jacobian(&u).unwrap(),
        );
        solver.scale = DVector::zeros(2);
        let d = solver.scaling(&j);
        let moving = vec![0, 1];
        let js = scaled_columns(&j, &moving, &d);
        Linearized {
            solver: StepSolver::new(&js, &r),
            g: j.tr_mul(&r),
            lo: DVector::from_element(2, f64::NEG_INFINITY),
            hi: DVector::from_element(2, f64::INFINITY),
            u,
            r,
            j,
            d,
            moving,
            js,
        }
    }

    #[test]
    fn the_geodesic_acceleration_solves_for_the_residuals_curvature() {
        // Rosenbrock's residuals are quadratic: along the scaled step z (du = z / d) the second
        // directional derivative is exactly r'' = (-20 du_x^2, 0), and the acceleration a
        // solves (J_s^T J_s + lambda I) a = -J_s^T r''. It is used (and added as a / 2) only
        // where 2 |a| <= GEODESIC_ALPHA |z|.
        let mut used = [false, false];
        // (Used at 0.1 with 2 |a| = 0.30 against GEODESIC_ALPHA |z| = 2.3; not used at 1.5e-3,
        // 2 |a| = 22.5 against 19.8, where a sum GEODESIC_ALPHA + |z| would let it through.)
        let cases = [
            ([-1.2, 1.0], 1e-3),
            ([-1.2, 1.0], 1.5e-3),
            ([0.9, 0.8], 1.0),
            ([-1.2, 1.0], 0.1),
        ];
        for (u, lambda) in cases {
            let mut solver = LevenbergMarquardt::new().with_geodesic_acceleration(true);
            solver.lambda = lambda;
            let at = rosenbrock_at(&mut solver, &u);
            let z = at.solver.step(lambda);
            let du_x = z[0] / at.d[0];
            let r_vv = DVector::from_vec(vec![-20.0 * du_x * du_x, 0.0]);
            let lhs = at.js.tr_mul(&at.js) + DMatrix::identity(2, 2) * lambda;
            let want = lhs.lu().solve(&-at.js.tr_mul(&r_vv)).unwrap();
            let mut problem = Problem::new(ROSENBROCK);
            let got = solver.acceleration(&mut problem, &at, &z).unwrap();
            let usable = 2.0 * want.norm() <= GEODESIC_ALPHA * z.norm();
            used[usize::from(usable)] = true;
            match got {
                Some(a) => {
                    assert!(
                        usable,
                        "{u:?}: used 2|a| = {} > {}",
                        2.0 * a.norm(),
                        GEODESIC_ALPHA * z.norm()
                    );
                    assert!(
                        (&a - &want).norm() <= 1e-6 * want.norm(),
                        "{u:?}: {a} vs {want}"
                    );
                    let trial = solver.trial(&mut problem, &at).unwrap();
                    let bent = &z + &a * 0.5;
                    for i in 0..2 {
                        let x = at.u[i] + bent[i] / at.d[i];
                        assert!((trial.point[i] - x).abs() <= 1e-12 * x.abs().max(1.0));
                    }
                }
                None => assert!(!usable, "{u:?}: not used, 2|a| = {}", 2.0 * want.norm()),
            }
        }
        assert_eq!(used, [true, true], "both a used and an unused acceleration");
    }

    #[test]
    fn an_exact_linear_model_divides_the_damping_by_three() {
        // rho = 1 on every step: lambda <- lambda max(1/3, 1 - (2 rho - 1)^3) = lambda / 3.
        for iters in 1..=3 {
            let (solver, done) = linear_run(0.0, 0.0, iters);
            assert_eq!(done, iters);
            let want = 1e-2 / 3f64.powi(iters as i32);
            assert!(
                (solver.damping() - want).abs() <= 1e-12 * want,
                "after {iters}: {} against {want}",
                solver.damping()
            );
        }
    }

    #[test]
    fn each_convergence_test_stops_the_solver_by_its_own_measure() {
        // Each step leaves about lambda^2 of the cost's excess over 1/3 (5.2, then ~5e-4,
        // then ~5e-9): the decrease first falls below ftol x cost (3e-5) at the third step.
        let (solver, done) = linear_run(1e-4, 0.0, 50);
        assert_eq!(
            (solver.termination(), done),
            (Some(LmTermination::Converged(ConvergedBy::CostChange)), 3)
        );
        // With only the gradient test on, it is the one that stops the solver.
        let (solver, done) = linear_run(0.0, 1e-6, 50);
        assert_eq!(
            solver.termination(),
            Some(LmTermination::Converged(ConvergedBy::Gradient))
        );
        assert!(done < 50, "{done}");
    }

    /// The solver after accepting, from cost 4 at u = 0, a step of the given actual and
    /// predicted decreases (ftol 1e-3).
    fn accept_at_cost_4(actual: f64, predicted: f64) -> LevenbergMarquardt {
        let mut solver = LevenbergMarquardt::new().with_ftol(1e-3).unwrap();
        solver.lambda = 1e-2;
        let point = DVector::from_vec(vec![0.5, 0.5]);
        let trial = Trial {
            residuals: LINEAR.apply(&point).unwrap(),
            point,
            cost: 4.0 - actual,
            predicted,
            small: false,
        };
        let state = LmState::new().param(DVector::zeros(2)).cost(4.0);
        let mut problem = Problem::new(LINEAR);
        solver.accept(&mut problem, state, trial, 4.0, 1).unwrap();
        solver
    }

    #[test]
    fn a_step_the_model_predicts_no_gain_for_keeps_the_damping() {
        // rho is taken as 1/2 where the predicted decrease is not > 0 (a projected step can
        // get there): lambda max(1/3, 1 - 0) = lambda, whatever the actual decrease.
        for predicted in [0.0, -1.0] {
            let solver = accept_at_cost_4(1.0, predicted);
            assert_eq!(solver.damping(), 1e-2, "predicted {predicted}");
        }
    }

    #[test]
    fn the_cost_change_test_needs_both_decreases_below_ftol_times_the_cost() {
        // An accepted step stops the solver by the cost change only where both the actual and
        // the predicted decrease are <= ftol cost (here 1e-3 x 4 = 4e-3); a step whose two
        // decreases differ (a nonlinear model) must not stop it on one alone.
        let accepted = |actual, predicted| accept_at_cost_4(actual, predicted).termination();
        let by_cost = Some(LmTermination::Converged(ConvergedBy::CostChange));
        assert_eq!(accepted(2e-3, 2e-3), by_cost);
        assert_eq!(accepted(2e-3, 1.0), None, "the predicted decrease is large");
        assert_eq!(accepted(1.0, 2e-3), None, "the actual decrease is large");
    }

    /// ROSENBROCK with the sign of its Jacobian flipped: no step ever goes downhill.
    const WRONG_JACOBIAN: Given = Given {
        r: |p| ROSENBROCK.apply(p).unwrap(),
        j: |p| -ROSENBROCK.jacobian(p).unwrap(),
    };

    #[test]
    fn non_finite_trials_are_rejected() {
        let res = execute(NEAR_NAN, LevenbergMarquardt::new(), &[0.0], 100);
        let x = res.state.get_best_param().unwrap()[0];
        assert!((x - 0.75).abs() < 1e-10, "{x}");
        assert!(res.state.get_cost().is_finite());
        assert!(
            res.solver
                .termination()
                .is_some_and(LmTermination::was_successful)
        );
        assert_eq!(
            res.state.get_termination_reason(),
            Some(&TerminationReason::SolverConverged)
        );
    }

    /// Residuals that never change, with a Jacobian that says they do: every step is flat.
    const FLAT: Given = Given {
        r: |_| DVector::from_element(1, 1.0),
        j: |_| DMatrix::from_element(1, 1, 1.0),
    };

    #[test]
    fn a_step_that_leaves_the_cost_unchanged_is_refused() {
        // Only a strictly lower cost is accepted: on a flat cost every trial is refused, the
        // damping grows until it gives up, and the start is kept.
        let solver = LevenbergMarquardt::new().with_xtol(0.0).unwrap();
        let res = execute(FLAT, solver, &[0.0], 20);
        assert_eq!(
            res.solver.termination(),
            Some(LmTermination::Stalled(StallReason::DampingExploded))
        );
        assert_eq!(res.state.get_best_param().unwrap()[0], 0.0);
        assert_eq!(
            Solver::<Given, LmState>::name(&res.solver),
            "Levenberg-Marquardt (box-bounded)"
        );
    }

    #[test]
    fn a_start_with_non_finite_cost_stalls() {
        let res = execute(NEAR_NAN, LevenbergMarquardt::new(), &[2.0], 100);
        assert_eq!(
            res.solver.termination(),
            Some(LmTermination::Stalled(StallReason::NonFiniteStart))
        );
        // argmin's own record of the stop carries the solver's reason.
        assert_eq!(
            res.state.get_termination_reason(),
            Some(&TerminationReason::SolverExit(
                "stalled: the cost at the start is not finite".into()
            ))
        );
        assert_eq!(res.state.get_iter(), 0);
    }

    #[test]
    fn damping_explodes_without_a_descent_direction() {
        // With xtol = 0 a vanishing step is not taken for convergence, so the damping runs
        // away; with the default xtol the same run ends as converged by step (as in MINPACK).
        let solver = LevenbergMarquardt::new().with_xtol(0.0).unwrap();
        let res = execute(WRONG_JACOBIAN, solver, &[-1.2, 1.0], 100);
        assert_eq!(
            res.solver.termination(),
            Some(LmTermination::Stalled(StallReason::DampingExploded))
        );
        assert_eq!(
            res.state.get_best_param().unwrap(),
            &DVector::from_vec(vec![-1.2, 1.0])
        );
    }

    #[test]
    fn builder_validates() {
        assert!(LevenbergMarquardt::new().with_ftol(-1.0).is_err());
        assert!(LevenbergMarquardt::new().with_xtol(f64::NAN).is_err());
        assert!(LevenbergMarquardt::new().with_gtol(f64::INFINITY).is_err());
        assert!(LevenbergMarquardt::new().with_initial_damping(0.0).is_err());
        let v = |a: &[f64]| DVector::from_vec(a.to_vec());
        assert!(
            LevenbergMarquardt::new()
                .with_bounds(v(&[0.0]), v(&[1.0, 2.0]))
                .is_err()
        );
        assert!(
            LevenbergMarquardt::new()
                .with_bounds(v(&[2.0]), v(&[1.0]))
                .is_err()
        );
        assert!(
            LevenbergMarquardt::new()
                .with_bounds(v(&[f64::NAN]), v(&[1.0]))
                .is_err()
        );
        assert!(LevenbergMarquardt::new().with_ftol(0.0).is_ok());
        // A point box is a box.
        assert!(
            LevenbergMarquardt::new()
                .with_bounds(v(&[1.0]), v(&[1.0]))
                .is_ok()
        );
    }

    #[test]
    fn rosenbrock_unbounded() {
        let (p, solver, iters) = run(LevenbergMarquardt::new(), [-1.2, 1.0]);
        assert!(
            (p[0] - 1.0).abs() < 1e-8 && (p[1] - 1.0).abs() < 1e-8,
            "{p}"
        );
        assert!(
            solver
                .termination()
                .is_some_and(LmTermination::was_successful)
        );
        assert!(iters < 100, "{iters}");
    }

    #[test]
    fn geodesic_acceleration_follows_the_curved_valley_in_fewer_iterations() {
        // Rosenbrock's minimum lies at the end of a curved valley, like the lobe-width /
        // shape valleys of narrow lobes (s grows with q along it).
        let (plain, _, plain_iters) = run(LevenbergMarquardt::new(), [-1.2, 1.0]);
        let (p, solver, iters) = run(
            LevenbergMarquardt::new().with_geodesic_acceleration(true),
            [-1.2, 1.0],
        );
        eprintln!("iterations: {plain_iters} plain, {iters} with the acceleration");
        for q in [&plain, &p] {
            assert!(
                (q[0] - 1.0).abs() < 1e-8 && (q[1] - 1.0).abs() < 1e-8,
                "{q}"
            );
        }
        assert!(
            solver
                .termination()
                .is_some_and(LmTermination::was_successful)
        );
        assert!(iters < plain_iters, "{iters} >= {plain_iters}");
    }

    #[test]
    fn rosenbrock_bounded_ends_on_the_bound() {
        // With x <= 0.5 the constrained minimum is at x = 0.5, y = 0.25.
        let v = |a: &[f64]| DVector::from_vec(a.to_vec());
        let solver = LevenbergMarquardt::new()
            .with_bounds(v(&[-2.0, -2.0]), v(&[0.5, 2.0]))
            .unwrap();
        let (p, solver, _) = run(solver, [-1.2, 1.0]);
        assert_eq!(p[0], 0.5);
        assert!((p[1] - 0.25).abs() < 1e-8, "{p}");
        assert!(
            solver
                .termination()
                .is_some_and(LmTermination::was_successful)
        );
    }
}
