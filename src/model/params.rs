//! The six model parameters, their bounds (thesis Table 2) and fixed/free flags.

use std::fmt;
use std::str::FromStr;

/// Names in the order used everywhere (arrays, shaders, reports).
pub const PARAM_NAMES: [&str; 6] = ["rho_d", "rho_s", "s", "q", "n", "kappa"];

/// Index of each parameter in `Params::to_array`.
pub const RHO_D: usize = 0;
/// Index of rho_s.
pub const RHO_S: usize = 1;
/// Index of s.
pub const S: usize = 2;
/// Index of q.
pub const Q: usize = 3;
/// Index of n.
pub const N: usize = 4;
/// Index of kappa.
pub const KAPPA: usize = 5;

/// s = 0 is singular (MODEL.md): the default lower bound of s is this small positive floor.
pub const S_FLOOR: f64 = 1e-6;

/// One parameter set of Eq. 27.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Params {
    /// The diffuse (Lambertian) coefficient; thesis bounds [0, 1].
    pub rho_d: f64,
    /// The specular scale; thesis bounds [0, 1000].
    pub rho_s: f64,
    /// The Hyper-Cauchy width; thesis bounds (0, 10] (s = 0 is singular).
    pub s: f64,
    /// The Hyper-Cauchy shape; thesis bounds [1.5, 10] (q = 3/2 is the Cauchy distribution).
    pub q: f64,
    /// The real part of the complex index n~ = n + i kappa; thesis bounds [1, 100].
    pub n: f64,
    /// The imaginary part (absorption) of the complex index; thesis bounds [0, 100].
    pub kappa: f64,
}

impl Params {
    /// The six values in `PARAM_NAMES` order.
    pub fn to_array(&self) -> [f64; 6] {
        [self.rho_d, self.rho_s, self.s, self.q, self.n, self.kappa]
    }

    /// A parameter set from six values in `PARAM_NAMES` order.
    pub fn from_array(a: [f64; 6]) -> Self {
        Self {
            rho_d: a[RHO_D],
            rho_s: a[RHO_S],
            s: a[S],
            q: a[Q],
            n: a[N],
            kappa: a[KAPPA],
        }
    }
}

impl fmt::Display for Params {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let a = self.to_array();
        for (i, (name, v)) in PARAM_NAMES.iter().zip(a).enumerate() {
            if i > 0 {
                f.write_str(",")?;
            }
            write!(f, "{name}={v}")?;
        }
        Ok(())
    }
}

/// Why a parameter, fixed-value or bounds setting was rejected.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ParamError {
    /// A comma-separated part is not `name=value` (for bounds, `name=lo:hi`); the string is the
    /// part.
    #[error(
        "'{0}' is not name=value (expected e.g. rho_d=0.05,rho_s=1,s=0.2,q=2,n=1.5,kappa=0.01)"
    )]
    Syntax(String),
    /// A name that is none of `PARAM_NAMES`.
    #[error("unknown parameter '{0}' (expected one of rho_d, rho_s, s, q, n, kappa)")]
    Unknown(String),
    /// A value that does not parse as a finite number.
    #[error("parameter {name}: '{text}' is not a finite number")]
    NotANumber {
        /// The parameter it was given for.
        name: String,
        /// The text as given.
        text: String,
    },
    /// The same parameter assigned twice in one setting.
    #[error("parameter {0} is given twice")]
    Duplicate(String),
    /// A full parameter set lacks this parameter.
    #[error("parameter {0} is missing (all six are needed: rho_d, rho_s, s, q, n, kappa)")]
    Missing(String),
    /// A value outside the parameter's bounds.
    #[error("parameter {name} = {value} is outside [{lo}, {hi}]")]
    OutOfBounds {
        /// The parameter.
        name: String,
        /// The value given.
        value: f64,
        /// Its lower bound.
        lo: f64,
        /// Its upper bound.
        hi: f64,
    },
    /// Unusable bounds: lower not below upper, lower negative, s not above 0 or q not above 1.
    #[error("bounds of {name}: lower {lo} must be below upper {hi}, both finite")]
    BadBounds {
        /// The parameter.
        name: String,
        /// The lower bound given.
        lo: f64,
        /// The upper bound given.
        hi: f64,
    },
}

/// Parses `name=value` pairs separated by commas into (index, value), in input order.
pub fn parse_assignments(text: &str) -> Result<Vec<(usize, f64)>, ParamError> {
    let mut out: Vec<(usize, f64)> = Vec::new();
    for part in text.split(',').map(str::trim).filter(|p| !p.is_empty()) {
        let (name, value) = part
            .split_once('=')
            .ok_or_else(|| ParamError::Syntax(part.to_string()))?;
        let name = name.trim();
        let index = param_index(name).ok_or_else(|| ParamError::Unknown(name.to_string()))?;
        let value: f64 = value
            .trim()
            .parse()
            .ok()
            .filter(|v: &f64| v.is_finite())
            .ok_or_else(|| ParamError::NotANumber {
                name: name.to_string(),
                text: value.trim().to_string(),
            })?;
        if out.iter().any(|(i, _)| *i == index) {
            return Err(ParamError::Duplicate(name.to_string()));
        }
        out.push((index, value));
    }
    Ok(out)
}

/// The index of a parameter name in `PARAM_NAMES`; None for an unknown name.
pub fn param_index(name: &str) -> Option<usize> {
    PARAM_NAMES.iter().position(|n| *n == name)
}

impl FromStr for Params {
    type Err = ParamError;
    fn from_str(text: &str) -> Result<Self, Self::Err> {
        let given = parse_assignments(text)?;
        let mut a = [f64::NAN; 6];
        for (i, v) in given {
            a[i] = v;
        }
        if let Some(i) = a.iter().position(|v| v.is_nan()) {
            return Err(ParamError::Missing(PARAM_NAMES[i].to_string()));
        }
        Ok(Params::from_array(a))
    }
}

/// Bounds and fixed values: the space a search and a fit move in.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct ParamSpace {
    /// Lower bounds, in `PARAM_NAMES` order.
    pub lo: [f64; 6],
    /// Upper bounds, in `PARAM_NAMES` order.
    pub hi: [f64; 6],
    /// `Some(v)`: the parameter is fixed at v and is not a search dimension.
    pub fixed: [Option<f64>; 6],
}

impl Default for ParamSpace {
    /// The thesis bounds (Table 2), with s bounded below by `S_FLOOR`.
    fn default() -> Self {
        Self {
            lo: [0.0, 0.0, S_FLOOR, 1.5, 1.0, 0.0],
            hi: [1.0, 1000.0, 10.0, 10.0, 100.0, 100.0],
            fixed: [None; 6],
        }
    }
}

impl ParamSpace {
    /// Applies `name=lo:hi` bound settings, e.g. "n=1:3,kappa=0:1".
    pub fn with_bounds(mut self, text: &str) -> Result<Self, ParamError> {
        for part in text.split(',').map(str::trim).filter(|p| !p.is_empty()) {
            let (name, range) = part
                .split_once('=')
                .ok_or_else(|| ParamError::Syntax(part.to_string()))?;
            let name = name.trim();
            let i = param_index(name).ok_or_else(|| ParamError::Unknown(name.to_string()))?;
            let (lo, hi) = range
                .split_once(':')
                .ok_or_else(|| ParamError::Syntax(part.to_string()))?;
            let parse = |t: &str| {
                t.trim()
                    .parse::<f64>()
                    .ok()
                    .filter(|v| v.is_finite())
                    .ok_or_else(|| ParamError::NotANumber {
                        name: name.to_string(),
                        text: t.trim().to_string(),
                    })
            };
            let (lo, hi) = (parse(lo)?, parse(hi)?);
            let min_lo = if i == S { 0.0 } else { f64::NEG_INFINITY };
            if lo >= hi || (i == S && lo <= min_lo) || (i == Q && lo <= 1.0) || lo < 0.0 {
                return Err(ParamError::BadBounds {
                    name: name.to_string(),
                    lo,
                    hi,
                });
            }
            self.lo[i] = lo;
            self.hi[i] = hi;
        }
        Ok(self)
    }

    /// Fixes parameters from `name=value` pairs; each value must lie within its bounds.
    pub fn with_fixed(mut self, text: &str) -> Result<Self, ParamError> {
        for (i, v) in parse_assignments(text)? {
            self.check(i, v)?;
            self.fixed[i] = Some(v);
        }
        Ok(self)
    }

    /// Whether `v` lies within the bounds of parameter `i` (inclusive); OutOfBounds if not.
    pub fn check(&self, i: usize, v: f64) -> Result<(), ParamError> {
        if v < self.lo[i] || v > self.hi[i] {
            return Err(ParamError::OutOfBounds {
                name: PARAM_NAMES[i].to_string(),
                value: v,
                lo: self.lo[i],
                hi: self.hi[i],
            });
        }
        Ok(())
    }

    /// Indices of the free parameters, in `PARAM_NAMES` order.
    pub fn free(&self) -> Vec<usize> {
        (0..6).filter(|&i| self.fixed[i].is_none()).collect()
    }

    /// `p` with fixed parameters set to their values and free ones clamped to their bounds.
    pub fn clamp(&self, p: Params) -> Params {
        let mut a = p.to_array();
        for (i, v) in a.iter_mut().enumerate() {
            *v = match self.fixed[i] {
                Some(f) => f,
                None => v.clamp(self.lo[i], self.hi[i]),
            };
        }
        Params::from_array(a)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn bad_bounds(text: &str) -> bool {
        matches!(
            ParamSpace::default().with_bounds(text),
            Err(ParamError::BadBounds { .. })
        )
    }

    #[test]
    fn params_print_as_name_value_pairs_that_parse_back() {
        let p = Params {
            rho_d: 0.05,
            rho_s: 2.0,
            s: 0.15,
            q: 2.5,
            n: 1.6,
            kappa: 1e-7,
        };
        let text = p.to_string();
        assert_eq!(
            text,
            "rho_d=0.05,rho_s=2,s=0.15,q=2.5,n=1.6,kappa=0.0000001"
        );
        assert_eq!(text.parse::<Params>(), Ok(p));
    }

    #[test]
    fn each_bounds_rule_rejects_on_its_own() {
        // Lower not below upper; s not above 0; q not above 1; a negative lower bound.
        for text in ["n=3:2", "n=2:2", "s=0:1", "q=1:5", "q=0.5:5", "kappa=-1:2"] {
            assert!(bad_bounds(text), "{text} must be rejected");
        }
        let ok = ParamSpace::default()
            .with_bounds("s=0.001:1,q=1.01:5,n=0:3,rho_d=0:0.5")
            .expect("usable bounds");
        assert_eq!(
            (ok.lo[S], ok.hi[S], ok.lo[Q], ok.hi[Q]),
            (0.001, 1.0, 1.01, 5.0)
        );
        assert_eq!(
            (ok.lo[N], ok.hi[N], ok.lo[RHO_D], ok.hi[RHO_D]),
            (0.0, 3.0, 0.0, 0.5)
        );
    }

    #[test]
    fn fixed_values_must_lie_within_the_bounds_inclusive() {
        let space = ParamSpace::default();
        let fixed = space
            .clone()
            .with_fixed("n=1,kappa=100")
            .expect("on the bounds");
        assert_eq!(
            (fixed.fixed[N], fixed.fixed[KAPPA]),
            (Some(1.0), Some(100.0))
        );
        assert_eq!(fixed.free(), vec![RHO_D, RHO_S, S, Q]);
        for text in ["n=0.5", "n=101", "q=1.4"] {
            assert!(
                matches!(
                    space.clone().with_fixed(text),
                    Err(ParamError::OutOfBounds { .. })
                ),
                "{text} is out of bounds"
            );
        }
    }
}
