//! How a search lays out its candidates: which parameters are dimensions, how a unit
//! coordinate maps into the bounds, and how a candidate index splits into (index, shape,
//! scale) samples. The GPU receives the same numbers through `search::gpu::layout::GpuConfig`.

use crate::model::params::{KAPPA, N, Q, RHO_D, RHO_S, S};
use crate::model::{ParamSpace, Params};

use super::sequence::{GROUP_INDEX, GROUP_SCALE, GROUP_SHAPE, group_seed, unit2};

/// Lower ends of the log-uniform ranges where a bound is 0 (rho_d, rho_s, kappa) or where
/// n - 1 = 0: values below these change the model by less than the data can tell.
pub const LOG_FLOOR: [f64; 6] = [1e-6, 1e-4, 1e-4, 1.0, 1e-4, 1e-5];
/// A parameter is sampled log-uniformly when its range spans at least this ratio.
pub const LOG_SPAN: f64 = 100.0;
/// Most candidates in one search (2^30); dispatches are chunked well below it.
pub const MAX_CANDIDATE_BITS: u32 = 30;

/// Order in which the candidate bits go to the parameters (round robin): the shape and index
/// parameters, which decide the basin, take them all. rho_s and rho_d are not sampled: f is
/// linear in them, so each candidate (index, shape) gets its own best scale, solved in the
/// kernel (variable projection, `solve_scale`). Measured in the 64-scale-samples design this
/// replaces: with the bits spread over all six, 2^18 candidates left s with 4 samples per axis
/// and missed the s = 0.001 lobe of PNT 01014 NIR at 60 degrees for one seed in ten.
const BIT_ORDER: [usize; 4] = [S, N, Q, KAPPA];

/// How one internal parameter (rho_d, rho_s, s, q, n - 1, kappa) is sampled.
/// Keep the codes in sync with `MAP_*` in `shaders/search.wgsl`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum ParamMap {
    /// Constant: a fixed parameter, or a free one whose group has no bits.
    Fixed(f64),
    /// a + u b
    Linear {
        /// The value at u = 0: the lower bound.
        a: f64,
        /// The width of the range: the value at u = 1 minus a.
        b: f64,
    },
    /// exp(a + u b)
    Log {
        /// ln of the value at u = 0, the lower end of the log-uniform range.
        a: f64,
        /// ln of the range's ratio: ln of the value at u = 1 minus a.
        b: f64,
    },
    /// rho_s or rho_d solved per candidate within [e^lo, e^hi] (ln bounds).
    Solved {
        /// ln of the lowest scale the solve may return.
        lo: f64,
        /// ln of the highest scale the solve may return.
        hi: f64,
    },
}

impl ParamMap {
    /// The value at unit coordinate u (a solved scale: the geometric middle of its range,
    /// until the kernel's value replaces it).
    pub fn value(self, u: f64) -> f64 {
        match self {
            ParamMap::Fixed(v) => v,
            ParamMap::Linear { a, b } => a + u * b,
            ParamMap::Log { a, b } => (a + u * b).exp(),
            ParamMap::Solved { lo, hi } => (0.5 * (lo + hi)).exp(),
        }
    }

    /// ln bounds of a scale for the solve: the range of a solved one, the value of a fixed one.
    pub fn ln_range(self) -> (f64, f64) {
        match self {
            ParamMap::Solved { lo, hi } => (lo, hi),
            other => {
                let v = other.value(0.5).ln();
                (v, v)
            }
        }
    }

    /// The map's code for the shader's `MAP_CODES`: 0 fixed, 1 linear, 2 log, 3 solved.
    pub fn code(self) -> u32 {
        match self {
            ParamMap::Fixed(_) => 0,
            ParamMap::Linear { .. } => 1,
            ParamMap::Log { .. } => 2,
            ParamMap::Solved { .. } => 3,
        }
    }

    /// (a, b) as the shader reads them; a fixed value travels in a.
    pub fn coefficients(self) -> (f64, f64) {
        match self {
            ParamMap::Fixed(v) => (v, 0.0),
            ParamMap::Linear { a, b } | ParamMap::Log { a, b } => (a, b),
            ParamMap::Solved { lo, hi } => (lo, hi),
        }
    }
}

/// The layout of one search.
#[derive(Clone, Debug, PartialEq)]
pub struct SearchPlan {
    /// The parameter space the plan was laid out in.
    pub space: ParamSpace,
    /// Seed of the scrambled sequences: the 64-bit seed folded, seed ^ (seed >> 32).
    pub seed: u32,
    /// Maps of the internal parameters [rho_d, rho_s, s, q, n - 1, kappa].
    pub maps: [ParamMap; 6],
    /// Bits of each group's sample count: [scale, shape, index].
    pub group_bits: [u32; 3],
    /// Bits given to each parameter (0 for a constant).
    pub param_bits: [u32; 6],
}

/// A candidate decoded from its index.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Candidate {
    /// The candidate's index.
    pub index: u64,
    /// Its physical parameters (n, not n - 1), a solved scale at the geometric middle of its
    /// range (`TopCandidate` carries the solved one).
    pub params: Params,
    /// Unit coordinates of the six parameters (0.5 for constants): for basin distances.
    pub unit: [f64; 6],
}

/// The group each parameter belongs to and its dimension in that group's 2-D sequence.
pub fn group_of(param: usize) -> (usize, usize) {
    match param {
        RHO_D => (GROUP_SCALE, 0),
        RHO_S => (GROUP_SCALE, 1),
        S => (GROUP_SHAPE, 0),
        Q => (GROUP_SHAPE, 1),
        N => (GROUP_INDEX, 0),
        _ => (GROUP_INDEX, 1),
    }
}

impl SearchPlan {
    /// At least `candidates` candidates (rounded up to a power of two, at most 2^30).
    pub fn new(space: &ParamSpace, candidates: u64, seed: u64) -> Self {
        let total_bits = candidates
            .max(1)
            .next_power_of_two()
            .trailing_zeros()
            .min(MAX_CANDIDATE_BITS);
        let free = space.free();
        let mut param_bits = [0u32; 6];
        let order: Vec<usize> = BIT_ORDER
            .iter()
            .copied()
            .filter(|p| free.contains(p))
            .collect();
        if !order.is_empty() {
            for k in 0..total_bits as usize {
                param_bits[order[k % order.len()]] += 1;
            }
        }
        let mut group_bits = [0u32; 3];
        for p in 0..6 {
            group_bits[group_of(p).0] += param_bits[p];
        }
        let maps = std::array::from_fn(|p| param_map(space, p, param_bits[p] > 0));

        Self {
            space: space.clone(),
            seed: (seed ^ (seed >> 32)) as u32,
            maps,
            group_bits,
            param_bits,
        }
    }

    /// The number of candidates, 2^(sum of `group_bits`).
    pub fn candidates(&self) -> u64 {
        1u64 << self.group_bits.iter().sum::<u32>()
    }

    /// The number of samples of a group (2 to the power `group_bits[group]`).
    pub fn group_size(&self, group: usize) -> u32 {
        1u32 << self.group_bits[group]
    }

    /// Splits a candidate index into its [scale, shape, index] sample numbers.
    pub fn split(&self, c: u64) -> [u32; 3] {
        let [bs, bd, _] = self.group_bits;
        let l = c & ((1u64 << bs) - 1);
        let m = (c >> bs) & ((1u64 << bd) - 1);
        let j = c >> (bs + bd);
        [l as u32, m as u32, j as u32]
    }

    /// Unit coordinates of a group's sample: for a group with two sampled parameters, the 2-D
    /// sequence; with one, its first dimension goes to that parameter.
    pub fn group_units(&self, group: usize, sample: u32) -> [f64; 2] {
        let u = unit2(sample, group_seed(self.seed, group as u32));
        let (p0, p1) = match group {
            GROUP_SCALE => (RHO_D, RHO_S),
            GROUP_SHAPE => (S, Q),
            _ => (N, KAPPA),
        };
        let (u0, u1) = (u[0] as f64, u[1] as f64);
        match (self.param_bits[p0] > 0, self.param_bits[p1] > 0) {
            (false, true) => [0.5, u0],
            _ => [u0, u1],
        }
    }

    /// Internal values [rho_d, rho_s, s, q, n - 1, kappa] and unit coordinates of a candidate.
    pub fn internal(&self, c: u64) -> ([f64; 6], [f64; 6]) {
        let samples = self.split(c);
        let mut values = [0.0; 6];
        let mut unit = [0.5; 6];
        for p in 0..6 {
            let (g, d) = group_of(p);
            let u = self.group_units(g, samples[g])[d];
            if self.param_bits[p] > 0 {
                unit[p] = u;
            }
            values[p] = self.maps[p].value(u);
        }
        (values, unit)
    }

    /// Candidate c decoded: its physical parameters and unit coordinates.
    pub fn candidate(&self, c: u64) -> Candidate {
        let (mut v, unit) = self.internal(c);
        v[N] += 1.0;
        Candidate {
            index: c,
            params: Params::from_array(v),
            unit,
        }
    }
}

/// The map of one internal parameter within the space's bounds.
fn param_map(space: &ParamSpace, p: usize, sampled: bool) -> ParamMap {
    // n is carried as n - 1 so that n~ near 1 keeps its digits in f32.
    let shift = if p == N { 1.0 } else { 0.0 };
    let (lo, hi) = (space.lo[p] - shift, space.hi[p] - shift);
    if let Some(v) = space.fixed[p] {
        return ParamMap::Fixed(v - shift);
    }
    let floor = lo.max(LOG_FLOOR[p].min(hi / LOG_SPAN));
    if p == RHO_D || p == RHO_S {
        return ParamMap::Solved {
            lo: floor.ln(),
            hi: hi.ln(),
        };
    }
    if !sampled {
        return ParamMap::Fixed(0.5 * (lo + hi));
    }
    if floor > 0.0 && hi / floor >= LOG_SPAN {
        let a = floor.ln();
        ParamMap::Log { a, b: hi.ln() - a }
    } else {
        ParamMap::Linear { a: lo, b: hi - lo }
    }
}
