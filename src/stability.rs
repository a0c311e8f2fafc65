//! The stability report (`rrfit stability`): the f32 GPU model (`model::gpu::evaluate`, the twin of
//! `model::ln_f`) against the f64 reference on a grid of extreme parameters and geometries,
//! for every channel. It gives the largest |ln f_gpu - ln f_cpu|, the largest relative errors
//! of Q_ab and ln D, where they occur, and the same figures for each region where f32 is known
//! to be at risk, with what the code does there.
//!
//! Error measures, per (parameter set, geometry, channel) value, where both sides are finite:
//! - ln f: |ln f_gpu - ln f_cpu| (to first order the relative error of f), and the same
//!   divided by max(|ln f_cpu|, 1) (f32 logarithms carry a relative error, so far from f = 1
//!   the absolute error grows with |ln f|);
//! - Q_ab: |Q_gpu / Q_cpu - 1| = |expm1(ln Q_gpu - ln Q_cpu)|;
//! - ln D: |ln D_gpu - ln D_cpu| / max(|ln D_cpu|, 1) (relative, and absolute where ln D
//!   crosses 0, so that a crossing does not inflate it).
//!
//! Where the reference is finite and the GPU result is not, the value counts in
//! `nonfinite_unexpected` (it must be 0); where the reference is not finite (a model that is
//! exactly 0: in-plane Q_sp and Q_ps, n~ = 1 exactly, with rho_d = 0) the GPU must give the
//! same -inf, and any other result counts in `nonfinite_mismatch`.

use std::f64::consts::SQRT_2;
use std::time::Instant;

use rayon::prelude::*;
use serde::Serialize;

use crate::gpu::GpuError;
use crate::model::complex::{C64, c_abs2, c_add, c_mul, c_scale};
use crate::model::distribution::ln_d;
use crate::model::facet::ln_t2_channel;
use crate::model::gpu::evaluate::{Evaluator, GpuEvalOut};
use crate::model::q::{eps_minus_one, ln_q_channel, root_a};
use crate::model::{Channel, EvalPoint, Geometry, ModelKind, ModelSpec, Params, PointTerms, ln_f};

/// How many of the worst values of ln f the report lists.
pub const WORST_KEPT: usize = 12;

/// The target of the issue that asked for this report: |ln f_gpu - ln f_cpu| everywhere on
/// the grid.
pub const TARGET_LN_F: f64 = 1e-3;

/// The grid: parameter sets times geometries, evaluated for every channel.
#[derive(Clone, Debug)]
pub struct Grid {
    /// The parameter sets, each evaluated at every geometry.
    pub params: Vec<Params>,
    /// (theta_i, signed theta_s, phi_s) in degrees.
    pub geometries: Vec<[f64; 3]>,
}

/// `n` values from `lo` to `hi`, evenly spaced in ln.
pub fn log_space(lo: f64, hi: f64, n: usize) -> Vec<f64> {
    if n <= 1 {
        return vec![lo];
    }
    (0..n)
        .map(|k| {
            let v = (lo.ln() + (hi / lo).ln() * k as f64 / (n - 1) as f64).exp();
            // Rounded to 12 digits, so that decades come out as 1e-6, 1e-5, ... exactly.
            format!("{v:.11e}").parse().unwrap_or(v)
        })
        .collect()
}

impl Grid {
    /// The grid of the report: s from 1e-6 to 10 (8 values, log-spaced), q = 1.5, 2.5, 5, 10,
    /// n - 1 = 0 (n = 1 exactly) and 1e-6 to 99 (8, log), kappa = 0 and 1e-6 to 100 (5, log),
    /// rho_d = 0 and 0.1, rho_s = 1; times theta_i = 0 to 89.9 deg (9 values), signed theta_s
    /// from -89.9 to 89.9 deg (17) plus the exact specular (+theta_i) and retro (-theta_i)
    /// directions, and out-of-plane directions theta_s = 30, 60, 89.9 deg at phi_s = 45, 90,
    /// 135, 179.9 deg. 3456 parameter sets x 261 geometries x 5 channels = 4,510,080 values.
    pub fn standard() -> Self {
        let mut n_minus_1 = vec![0.0];
        n_minus_1.extend(log_space(1e-6, 99.0, 8));
        let mut kappa = vec![0.0];
        kappa.extend(log_space(1e-6, 100.0, 5));
        let mut params = Vec::new();
        for &s in &log_space(1e-6, 10.0, 8) {
            for &q in &[1.5, 2.5, 5.0, 10.0] {
                for &nm1 in &n_minus_1 {
                    for &k in &kappa {
                        for &rho_d in &[0.0, 0.1] {
                            params.push(Params {
                                rho_d,
                                rho_s: 1.0,
                                s,
                                q,
                                n: 1.0 + nm1,
                                kappa: k,
                            });
                        }
                    }
                }
            }
        }
        let theta_i = [0.0, 10.0, 30.0, 45.0, 60.0, 75.0, 85.0, 89.0, 89.9];
        let theta_s = [
            -89.9, -89.0, -85.0, -75.0, -60.0, -45.0, -30.0, -10.0, 0.0, 10.0, 30.0, 45.0, 60.0,
            75.0, 85.0, 89.0, 89.9,
        ];
        let mut geometries = Vec::new();
        for &ti in &theta_i {
            let mut add = |g: [f64; 3]| {
                if !geometries.contains(&g) {
                    geometries.push(g);
                }
            };
            for &ts in &theta_s {
                add([ti, ts, 0.0]);
            }
            add([ti, ti, 0.0]);
            add([ti, -ti, 0.0]);
            for &ts in &[30.0, 60.0, 89.9] {
                for &ps in &[45.0, 90.0, 135.0, 179.9] {
                    add([ti, ts, ps]);
                }
            }
        }
        Self { params, geometries }
    }

    /// Values per channel.
    pub fn pairs(&self) -> usize {
        self.params.len() * self.geometries.len()
    }
}

/// What the region tests look at, all from the f64 reference.
pub struct PairInfo<'a> {
    /// The parameter set.
    pub params: &'a Params,
    /// The geometry's per-point terms.
    pub terms: &'a PointTerms,
    /// (theta_i, theta_s, phi_s), degrees.
    pub geometry: [f64; 3],
    /// The channel evaluated.
    pub channel: Channel,
    /// |n~|.
    pub abs_n: f64,
    /// |eps - 1|.
    pub abs_em1: f64,
    /// |x| / (|A_i A_s cos ps| + |eps sin ti sin ts|) for the numerator of Q_pp as printed,
    /// x = A_i A_s cos ps - eps sin ti sin ts: 1 where its terms do not cancel, 0 at a zero.
    pub pp_printed_ratio: f64,
    /// ln f of the f64 reference (-inf where the model is exactly 0).
    pub ln_f: f64,
    /// ln D of the f64 reference.
    pub ln_d: f64,
}

impl<'a> PairInfo<'a> {
    fn new(
        spec: ModelSpec,
        params: &'a Params,
        terms: &'a PointTerms,
        geometry: [f64; 3],
        channel: Channel,
    ) -> Self {
        let em1 = eps_minus_one(params.n - 1.0, params.kappa);
        Self {
            params,
            terms,
            geometry,
            channel,
            abs_n: params.n.hypot(params.kappa),
            abs_em1: c_abs2(em1).sqrt(),
            pp_printed_ratio: pp_printed_ratio(em1, terms),
            ln_f: ln_f(spec, params, channel, terms),
            ln_d: ln_d(params.s, params.q, terms.tan2_th),
        }
    }
}

fn pp_printed_ratio(em1: C64, t: &PointTerms) -> f64 {
    let eps = C64::new(em1.re + 1.0, em1.im);
    let prod = c_scale(
        c_mul(root_a(em1, t.cos_ti), root_a(em1, t.cos_ts)),
        t.cos_ps,
    );
    let cross = c_scale(eps, -t.sin_ti * t.sin_ts);
    let scale = c_abs2(prod).sqrt() + c_abs2(cross).sqrt();
    if scale == 0.0 {
        1.0
    } else {
        c_abs2(c_add(prod, cross)).sqrt() / scale
    }
}

/// A region where f32 is at risk: when a value belongs to it, and what the code does there.
pub struct Region {
    /// Short name, as the report's tables show it.
    pub name: &'static str,
    /// When a value belongs to the region, in words.
    pub condition: &'static str,
    /// What the code does there, in words.
    pub handling: &'static str,
    /// Whether a value belongs to the region.
    pub test: fn(&PairInfo) -> bool,
}

/// The regions, in report order. A value may lie in several.
pub fn regions() -> Vec<Region> {
    vec![
        Region {
            name: "n~ near 1",
            condition: "|eps - 1| < 1e-3",
            handling: "eps - 1 = (n-1)(n+1) - kappa^2 + 2i n kappa is formed from n - 1, which the GPU receives as n - 1 (n itself would lose n - 1 below 1e-7 in f32); ln Q is a sum of ln|z|^2 with ln|eps - 1|^2 as one term, so |eps - 1|^2 (1e-24 at n - 1 = 1e-12) is never formed; the numerator of Q_pp is x_pp_vacuum + (eps - 1)(...), with x_pp_vacuum = cos ti cos ts cos ps - sin ti sin ts formed per point in f64 (as printed, A_i A_s cos ps - eps sin ti sin ts cancels to eps - 1 where ti + ts = 90 deg: Q_pp was 15 % off at n~ = 1 + 1e-6, ti = ts = 45 deg)",
            test: |i| i.abs_em1 < 1e-3,
        },
        Region {
            name: "grazing, large |n~|",
            condition: "|n~| >= 10 and theta_i or |theta_s| >= 85 deg",
            handling: "the denominators (cos t + A) and (eps cos t + A) enter as ln|z|^2, never multiplied; the numerator of Q_pp is x_pp_vacuum + (eps - 1)(x_pp_conductor + cos ps (R - 1)) with x_pp_conductor = cos ps - sin ti sin ts formed per point in f64 (~cos^2 ti at the grazing specular direction), so that A_i A_s cos ps and eps sin ti sin ts, equal to ~1/|eps|, are never subtracted (as printed, ln Q_pp was 3.7e-3 off at n~ = 100 + 100i, ti = ts = 89.9 deg)",
            test: |i| i.abs_n >= 10.0 && (i.geometry[0] >= 85.0 || i.geometry[1].abs() >= 85.0),
        },
        Region {
            name: "Q_pp near a zero",
            condition: "pp or unpolarized, where the printed numerator A_i A_s cos ps - eps sin ti sin ts cancels to < 1 % of its terms (Brewster-type zeros, and the two regions above)",
            handling: "the cancellation-free form of x_pp (src/model/q.rs `x_pp`); what remains is the f32 rounding of the per-point inputs, amplified near a true zero of Q_pp, where ln Q_pp -> -inf",
            test: |i| {
                matches!(i.channel, Channel::Pp | Channel::Unpolarized) && i.pp_printed_ratio < 1e-2
            },
        },
        Region {
            name: "tan th near 90 deg",
            condition: "tan^2 th > 1e4 (th > 89.43 deg: grazing backscatter)",
            handling: "tan^2 th = |h_xy|^2 / h_z^2 and ln(1 + tan^2 th) are formed per point in f64 from the half vector's components (no tan of an angle near 90 deg) and rounded to f32 once",
            test: |i| i.terms.tan2_th > 1e4,
        },
        Region {
            name: "(s sqrt2)^(2q-2) underflows f32",
            condition: "(2q - 2) ln(s sqrt2) < ln(1.18e-38)",
            handling: "ln D = ln(q - 1) - ln(2 pi s^2) + 2 ln(1 + tan^2 th) - q ln(1 + tan^2 th / (2 s^2)): neither the factor nor D exists as a number",
            test: |i| {
                (2.0 * i.params.q - 2.0) * (i.params.s * SQRT_2).ln()
                    < (f32::MIN_POSITIVE as f64).ln()
            },
        },
        Region {
            name: "|ln D| > 50",
            condition: "narrow lobes far from the specular direction, or s = 1e-6 near it",
            handling: "nothing special: f32 logarithms carry ~1e-7 relative error, so the absolute error of ln f grows like ~2e-7 |ln f| (a relative error of f of the same size)",
            test: |i| i.ln_d.abs() > 50.0,
        },
        Region {
            name: "f = 0 exactly",
            condition: "the reference gives ln f = -inf (in-plane Q_sp, Q_ps; n~ = 1 exactly) with rho_d = 0",
            handling: "ln 0 = -inf by `safe_ln` (WGSL's log(0) is undefined), -inf propagates through the sums and log-sum-exp keeps it; the GPU must give the same -inf (counted as a mismatch otherwise)",
            test: |i| i.ln_f == f64::NEG_INFINITY,
        },
    ]
}

/// Error statistics of a set of values.
#[derive(Clone, Debug, Default, Serialize)]
pub struct Stats {
    /// How many values the figures cover.
    pub values: u64,
    /// Values where a quantity is finite in the reference and not on the GPU (must be 0).
    pub nonfinite_unexpected: u64,
    /// Values where a quantity is not finite in the reference and the GPU gives the same.
    pub nonfinite_expected: u64,
    /// Values where a quantity is not finite in the reference and the GPU gives another result.
    pub nonfinite_mismatch: u64,
    /// max |ln f_gpu - ln f_cpu| where both are finite.
    pub max_abs_err_ln_f: f64,
    /// max |ln f_gpu - ln f_cpu| / max(|ln f_cpu|, 1).
    pub max_scaled_err_ln_f: f64,
    /// max |Q_gpu / Q_cpu - 1| of the polarization factor (|T_ab|^2 for Priest-Germer).
    pub max_rel_err_q: f64,
    /// max |ln D_gpu - ln D_cpu| / max(|ln D_cpu|, 1).
    pub max_rel_err_ln_d: f64,
}

impl Stats {
    fn merge(&mut self, o: &Stats) {
        self.values += o.values;
        self.nonfinite_unexpected += o.nonfinite_unexpected;
        self.nonfinite_expected += o.nonfinite_expected;
        self.nonfinite_mismatch += o.nonfinite_mismatch;
        self.max_abs_err_ln_f = self.max_abs_err_ln_f.max(o.max_abs_err_ln_f);
        self.max_scaled_err_ln_f = self.max_scaled_err_ln_f.max(o.max_scaled_err_ln_f);
        self.max_rel_err_q = self.max_rel_err_q.max(o.max_rel_err_q);
        self.max_rel_err_ln_d = self.max_rel_err_ln_d.max(o.max_rel_err_ln_d);
    }
}

/// One value of the report, with where it lies.
#[derive(Clone, Debug, Serialize)]
pub struct Worst {
    /// "ln_f", "q_ss", ..., "q_unp" or "ln_d".
    pub quantity: &'static str,
    /// The error of `quantity`, in its measure (module docs).
    pub error: f64,
    /// The channel evaluated.
    pub channel: Channel,
    /// The parameter set.
    pub params: Params,
    /// Incident angle, degrees.
    pub theta_i_deg: f64,
    /// Signed scatter angle, degrees.
    pub theta_s_deg: f64,
    /// Scatter azimuth, degrees.
    pub phi_s_deg: f64,
    /// The f64 reference's value of the logarithm compared (ln f, ln Q_ab, ln |T_ab|^2 or ln D).
    pub cpu: f64,
    /// The f32 GPU model's value of it.
    pub gpu: f64,
    /// The names of the regions the value lies in.
    pub regions: Vec<&'static str>,
}

/// One region's figures.
#[derive(Clone, Debug, Serialize)]
pub struct RegionReport {
    /// The region's name (`Region::name`).
    pub name: &'static str,
    /// When a value belongs to the region, in words.
    pub condition: &'static str,
    /// What the code does there, in words.
    pub handling: &'static str,
    /// The error statistics of the region's values.
    #[serde(flatten)]
    pub stats: Stats,
    /// The value with the largest ln f error in the region.
    pub worst: Option<Worst>,
}

/// The largest relative errors of Q per channel, and of ln D.
#[derive(Clone, Debug, Default, Serialize)]
pub struct MaxRel {
    /// Largest relative error of Q_ss (|T_ss|^2 for Priest-Germer), as `Stats::max_rel_err_q`.
    pub q_ss: f64,
    /// Largest relative error of Q_sp.
    pub q_sp: f64,
    /// Largest relative error of Q_ps.
    pub q_ps: f64,
    /// Largest relative error of Q_pp.
    pub q_pp: f64,
    /// Largest relative error of the unpolarized factor.
    pub q_unp: f64,
    /// Largest relative error of ln D over every channel, as `Stats::max_rel_err_ln_d`.
    pub ln_d: f64,
}

/// Seconds spent on each side.
#[derive(Clone, Copy, Debug, Default, Serialize)]
pub struct TimeSplit {
    /// Seconds of GPU evaluation over every channel.
    pub gpu: f64,
    /// Seconds of the f64 reference and the comparison over every channel.
    pub cpu: f64,
}

/// The report (`rrfit stability --json` writes it as is).
#[derive(Clone, Debug, Serialize)]
pub struct StabilityReport {
    /// The name of the GPU adapter that ran the f32 model.
    pub adapter: String,
    /// The model evaluated (kind and convention).
    pub model: ModelSpec,
    /// How many parameter sets the grid holds.
    pub parameter_sets: usize,
    /// How many geometries the grid holds.
    pub geometries: usize,
    /// The channels evaluated (every channel).
    pub channels: Vec<Channel>,
    /// Values compared: parameter sets x geometries x channels.
    pub values: u64,
    /// Over the whole grid, as `Stats::nonfinite_unexpected` (must be 0).
    pub nonfinite_unexpected: u64,
    /// Over the whole grid, as `Stats::nonfinite_expected`.
    pub nonfinite_expected: u64,
    /// Over the whole grid, as `Stats::nonfinite_mismatch` (must be 0).
    pub nonfinite_mismatch: u64,
    /// max |ln f_gpu - ln f_cpu| over the whole grid (the target is `TARGET_LN_F`).
    pub max_abs_err_ln_f: f64,
    /// max |ln f_gpu - ln f_cpu| / max(|ln f_cpu|, 1) over the whole grid.
    pub max_scaled_err_ln_f: f64,
    /// The largest relative errors of Q per channel, and of ln D.
    pub max_rel_err: MaxRel,
    /// The worst values of ln f over all channels, then the worst of each Q and of ln D.
    pub worst: Vec<Worst>,
    /// The figures of each region, in the order of `regions()`.
    pub regions: Vec<RegionReport>,
    /// The values in none of the regions.
    pub elsewhere: Stats,
    /// The value with the largest ln f error among them.
    pub elsewhere_worst: Option<Worst>,
    /// Seconds spent on the GPU and on the CPU.
    pub time_s: TimeSplit,
}

/// A value found while scanning: (error, parameter index, point index, cpu, gpu).
/// One compared value: its error, where it is (parameter set and point) and both values.
#[derive(Clone, Copy, Debug)]
struct Hit {
    error: f64,
    /// Index into `Grid::params`.
    param: usize,
    /// Index into `Grid::geometries`.
    point: usize,
    cpu: f64,
    gpu: f64,
}

/// Keeps the `keep` largest errors of `v`, largest first.
fn keep_worst(v: &mut Vec<Hit>, e: Hit, keep: usize) {
    if v.len() >= keep && v.last().is_some_and(|w| w.error >= e.error) {
        return;
    }
    v.push(e);
    v.sort_by(|a, b| b.error.total_cmp(&a.error));
    v.truncate(keep);
}

/// What one thread gathers over one channel.
#[derive(Clone, Default)]
struct Acc {
    all: Stats,
    regions: Vec<(Stats, Vec<Hit>)>,
    elsewhere: Stats,
    elsewhere_worst: Vec<Hit>,
    worst_ln_f: Vec<Hit>,
    worst_q: Vec<Hit>,
    worst_ln_d: Vec<Hit>,
}

impl Acc {
    fn new(n_regions: usize) -> Self {
        Self {
            regions: vec![(Stats::default(), Vec::new()); n_regions],
            ..Default::default()
        }
    }

    fn merge(mut self, o: Acc) -> Acc {
        self.all.merge(&o.all);
        for (a, b) in self.regions.iter_mut().zip(o.regions) {
            a.0.merge(&b.0);
            for h in b.1 {
                keep_worst(&mut a.1, h, 1);
            }
        }
        self.elsewhere.merge(&o.elsewhere);
        for h in o.elsewhere_worst {
            keep_worst(&mut self.elsewhere_worst, h, 1);
        }
        for h in o.worst_ln_f {
            keep_worst(&mut self.worst_ln_f, h, WORST_KEPT);
        }
        for h in o.worst_q {
            keep_worst(&mut self.worst_q, h, 1);
        }
        for h in o.worst_ln_d {
            keep_worst(&mut self.worst_ln_d, h, 1);
        }
        self
    }
}

/// Compares one quantity. Returns the error where both are finite, and (unexpected,
/// expected, mismatch) flags for the non-finite cases.
fn compare(cpu: f64, gpu: f64, err: impl Fn(f64, f64) -> f64) -> (Option<f64>, [bool; 3]) {
    match (cpu.is_finite(), gpu.is_finite()) {
        (true, true) => (Some(err(cpu, gpu)), [false; 3]),
        (true, false) => (None, [true, false, false]),
        (false, _) if cpu == gpu => (None, [false, true, false]),
        (false, _) => (None, [false, false, true]),
    }
}

/// The polarization factor the report compares besides ln f: ln Q_ab (rr, classic: the
/// Rayleigh-Rice factor the classic model does not use is still checked) or ln |T_ab|^2
/// (priest-germer). WGSL: `ln_polarization_factor` in evaluate.wgsl.
pub fn ln_polarization_factor(kind: ModelKind, channel: Channel, em1: C64, t: &PointTerms) -> f64 {
    match kind {
        ModelKind::PriestGermer => ln_t2_channel(
            channel,
            em1,
            t.facet_coefficients(channel)[0],
            t.facet_limits(channel),
            t.cos_td,
            t.cos_2td,
        ),
        _ => ln_q_channel(channel, em1, t),
    }
}

fn q_name(channel: Channel) -> &'static str {
    match channel {
        Channel::Ss => "q_ss",
        Channel::Sp => "q_sp",
        Channel::Ps => "q_ps",
        Channel::Pp => "q_pp",
        Channel::Unpolarized => "q_unp",
    }
}

/// Evaluates `grid` for every channel on the GPU and in f64, and compares them.
pub fn run(ev: &Evaluator<'_>, spec: ModelSpec, grid: &Grid) -> Result<StabilityReport, GpuError> {
    let run = Run::new(spec, grid);
    let mut gathered = Gathered::new(run.regions.len());
    for channel in Channel::ALL {
        let points: Vec<EvalPoint> = run
            .terms
            .iter()
            .map(|&t| EvalPoint {
                terms: t,
                channel,
                ln_x: 0.0,
            })
            .collect();
        let t0 = Instant::now();
        let gpu: Vec<GpuEvalOut> = ev.evaluate(spec, Some(channel), &grid.params, &points)?;
        gathered.times.gpu += t0.elapsed().as_secs_f64();
        let t0 = Instant::now();
        let acc = run.gather(channel, &gpu);
        gathered.times.cpu += t0.elapsed().as_secs_f64();
        gathered.add(&run, channel, acc);
    }
    Ok(gathered.report(ev.context().adapter_name(), &run))
}

/// One parameter set of the grid, with its index and eps - 1.
struct ParamSet<'p> {
    index: usize,
    params: &'p Params,
    em1: C64,
}

/// What every channel's comparison shares: the model, the grid, the regions and the points'
/// terms.
struct Run<'g> {
    spec: ModelSpec,
    grid: &'g Grid,
    regions: Vec<Region>,
    terms: Vec<PointTerms>,
}

impl<'g> Run<'g> {
    fn new(spec: ModelSpec, grid: &'g Grid) -> Self {
        let terms = grid
            .geometries
            .iter()
            .map(|g| PointTerms::new(Geometry::from_degrees(g[0], g[1], g[2])))
            .collect();
        Self {
            spec,
            grid,
            regions: regions(),
            terms,
        }
    }

    /// Compares the GPU's values of one channel with the f64 reference, in parallel over the
    /// parameter sets.
    fn gather(&self, channel: Channel, gpu: &[GpuEvalOut]) -> Acc {
        let np = self.terms.len();
        let n_regions = self.regions.len();
        self.grid
            .params
            .par_iter()
            .enumerate()
            .fold(
                || Acc::new(n_regions),
                |mut acc, (k, params)| {
                    let set = ParamSet {
                        index: k,
                        params,
                        em1: eps_minus_one(params.n - 1.0, params.kappa),
                    };
                    for (pi, t) in self.terms.iter().enumerate() {
                        self.add_pair(&mut acc, channel, &set, pi, t, gpu[k * np + pi]);
                    }
                    acc
                },
            )
            .reduce(|| Acc::new(n_regions), Acc::merge)
    }

    /// Adds one (parameter set, point) pair to `acc`: its statistics, its regions and the
    /// worst values seen.
    fn add_pair(
        &self,
        acc: &mut Acc,
        channel: Channel,
        set: &ParamSet<'_>,
        pi: usize,
        t: &PointTerms,
        g: GpuEvalOut,
    ) {
        let (k, p, em1) = (set.index, set.params, set.em1);
        let spec = self.spec;
        let info = PairInfo::new(spec, p, t, self.grid.geometries[pi], channel);
        let c_ln_q = ln_polarization_factor(spec.kind, channel, em1, t);
        let (gf, gq, gd) = (g.ln_f as f64, g.ln_q as f64, g.ln_d as f64);
        let (ef, ff) = compare(info.ln_f, gf, |c, g| (g - c).abs());
        let (eq, fq) = compare(c_ln_q, gq, |c, g| (g - c).exp_m1().abs());
        let (ed, fd) = compare(info.ln_d, gd, |c, g| (g - c).abs() / c.abs().max(1.0));
        let flag = |i: usize| (ff[i] || fq[i] || fd[i]) as u64;
        let s = Stats {
            values: 1,
            nonfinite_unexpected: flag(0),
            nonfinite_expected: flag(1),
            nonfinite_mismatch: flag(2),
            max_abs_err_ln_f: ef.unwrap_or(0.0),
            max_scaled_err_ln_f: ef.map_or(0.0, |e| e / info.ln_f.abs().max(1.0)),
            max_rel_err_q: eq.unwrap_or(0.0),
            max_rel_err_ln_d: ed.unwrap_or(0.0),
        };
        let hit = |error, cpu, gpu| Hit {
            error,
            param: k,
            point: pi,
            cpu,
            gpu,
        };
        acc.all.merge(&s);
        let mut any = false;
        for (r, slot) in self.regions.iter().zip(acc.regions.iter_mut()) {
            if (r.test)(&info) {
                slot.0.merge(&s);
                if let Some(e) = ef {
                    keep_worst(&mut slot.1, hit(e, info.ln_f, gf), 1);
                }
                any = true;
            }
        }
        if !any {
            acc.elsewhere.merge(&s);
            if let Some(e) = ef {
                keep_worst(&mut acc.elsewhere_worst, hit(e, info.ln_f, gf), 1);
            }
        }
        if let Some(e) = ef {
            keep_worst(&mut acc.worst_ln_f, hit(e, info.ln_f, gf), WORST_KEPT);
        }
        if let Some(e) = eq {
            keep_worst(&mut acc.worst_q, hit(e, c_ln_q, gq), 1);
        }
        if let Some(e) = ed {
            keep_worst(&mut acc.worst_ln_d, hit(e, info.ln_d, gd), 1);
        }
    }

    /// A hit of `channel` described for the report: the parameters, the geometry and its
    /// regions.
    fn describe(&self, quantity: &'static str, channel: Channel, h: Hit) -> Worst {
        let p = &self.grid.params[h.param];
        let g = self.grid.geometries[h.point];
        let info = PairInfo::new(self.spec, p, &self.terms[h.point], g, channel);
        Worst {
            quantity,
            error: h.error,
            channel,
            params: *p,
            theta_i_deg: g[0],
            theta_s_deg: g[1],
            phi_s_deg: g[2],
            cpu: h.cpu,
            gpu: h.gpu,
            regions: self
                .regions
                .iter()
                .filter(|r| (r.test)(&info))
                .map(|r| r.name)
                .collect(),
        }
    }
}

/// What the channels add up to: the totals, the worst values described, the largest relative
/// error of each channel's polarization factor and the time split.
struct Gathered {
    total: Acc,
    worst: Vec<Worst>,
    region_worst: Vec<Option<Worst>>,
    elsewhere_worst: Option<Worst>,
    max_rel: MaxRel,
    times: TimeSplit,
}

impl Gathered {
    fn new(n_regions: usize) -> Self {
        Self {
            total: Acc::new(n_regions),
            worst: Vec::new(),
            region_worst: vec![None; n_regions],
            elsewhere_worst: None,
            max_rel: MaxRel::default(),
            times: TimeSplit::default(),
        }
    }

    /// Adds one channel's comparison.
    fn add(&mut self, run: &Run<'_>, channel: Channel, acc: Acc) {
        let describe = |quantity, h| run.describe(quantity, channel, h);
        let q_max = acc.worst_q.first().map_or(0.0, |h| h.error);
        match channel {
            Channel::Ss => self.max_rel.q_ss = q_max,
            Channel::Sp => self.max_rel.q_sp = q_max,
            Channel::Ps => self.max_rel.q_ps = q_max,
            Channel::Pp => self.max_rel.q_pp = q_max,
            Channel::Unpolarized => self.max_rel.q_unp = q_max,
        }
        let worst = &mut self.worst;
        worst.extend(acc.worst_ln_f.iter().map(|&h| describe("ln_f", h)));
        worst.extend(acc.worst_q.iter().map(|&h| describe(q_name(channel), h)));
        worst.extend(acc.worst_ln_d.iter().map(|&h| describe("ln_d", h)));
        for (slot, (_, hits)) in self.region_worst.iter_mut().zip(&acc.regions) {
            if let Some(&h) = hits.first()
                && slot.as_ref().is_none_or(|w| h.error > w.error)
            {
                *slot = Some(describe("ln_f", h));
            }
        }
        if let Some(&h) = acc.elsewhere_worst.first()
            && self
                .elsewhere_worst
                .as_ref()
                .is_none_or(|w| h.error > w.error)
        {
            self.elsewhere_worst = Some(describe("ln_f", h));
        }
        let total = std::mem::take(&mut self.total);
        self.total = total.merge(acc);
    }

    /// The report of all channels.
    fn report(mut self, adapter: String, run: &Run<'_>) -> StabilityReport {
        self.max_rel.ln_d = self.total.worst_ln_d.first().map_or(0.0, |h| h.error);
        let all = &self.total.all;
        StabilityReport {
            adapter,
            model: run.spec,
            parameter_sets: run.grid.params.len(),
            geometries: run.grid.geometries.len(),
            channels: Channel::ALL.to_vec(),
            values: all.values,
            nonfinite_unexpected: all.nonfinite_unexpected,
            nonfinite_expected: all.nonfinite_expected,
            nonfinite_mismatch: all.nonfinite_mismatch,
            max_abs_err_ln_f: all.max_abs_err_ln_f,
            max_scaled_err_ln_f: all.max_scaled_err_ln_f,
            max_rel_err: self.max_rel,
            worst: order_worst(self.worst),
            regions: run
                .regions
                .iter()
                .zip(self.total.regions)
                .zip(self.region_worst)
                .map(|((r, (stats, _)), worst)| RegionReport {
                    name: r.name,
                    condition: r.condition,
                    handling: r.handling,
                    stats,
                    worst,
                })
                .collect(),
            elsewhere: self.total.elsewhere,
            elsewhere_worst: self.elsewhere_worst,
            time_s: self.times,
        }
    }
}

/// The `WORST_KEPT` worst ln f values over all channels, then the single worst of each other
/// quantity.
fn order_worst(all: Vec<Worst>) -> Vec<Worst> {
    let (mut out, rest): (Vec<Worst>, Vec<Worst>) =
        all.into_iter().partition(|w| w.quantity == "ln_f");
    out.sort_by(|a, b| b.error.total_cmp(&a.error));
    out.truncate(WORST_KEPT);
    let mut others: Vec<Worst> = Vec::new();
    for w in rest {
        match others.iter_mut().find(|o| o.quantity == w.quantity) {
            Some(o) if o.error >= w.error => {}
            Some(o) => *o = w,
            None => others.push(w),
        }
    }
    out.extend(others);
    out
}

fn sci(x: f64) -> String {
    if x == 0.0 {
        "0".into()
    } else {
        format!("{x:.1e}")
    }
}

impl StabilityReport {
    /// The report as the JSON document of `rrfit stability --json`.
    pub fn json(&self) -> serde_json::Value {
        serde_json::to_value(self).unwrap_or_default()
    }

    /// Whether the report meets its targets: no unexpected non-finite value, no mismatch, and
    /// |ln f_gpu - ln f_cpu| <= `TARGET_LN_F` everywhere.
    pub fn meets_targets(&self) -> bool {
        self.nonfinite_unexpected == 0
            && self.nonfinite_mismatch == 0
            && self.max_abs_err_ln_f <= TARGET_LN_F
    }

    fn headline(&self) -> String {
        format!(
            "{} values ({} parameter sets x {} geometries x {} channels, {} model, {} convention) on {}: \
             max |ln f_gpu - ln f_cpu| = {}, max relative error Q_ss {}, Q_pp {}, ln D {}; \
             non-finite where the reference is finite: {}; -inf matched: {}, mismatched: {}",
            self.values,
            self.parameter_sets,
            self.geometries,
            self.channels.len(),
            self.model.kind,
            self.model.convention,
            self.adapter,
            sci(self.max_abs_err_ln_f),
            sci(self.max_rel_err.q_ss),
            sci(self.max_rel_err.q_pp),
            sci(self.max_rel_err.ln_d),
            self.nonfinite_unexpected,
            self.nonfinite_expected,
            self.nonfinite_mismatch
        )
    }

    /// A plain-text summary for the terminal.
    pub fn terminal(&self) -> String {
        let mut s = self.headline();
        s.push_str(&format!(
            "\n(GPU {:.2} s, CPU {:.2} s)\n{:<34} {:>9} {:>9} {:>9} {:>9} {:>9}\n",
            self.time_s.gpu,
            self.time_s.cpu,
            "region",
            "values",
            "ln f",
            "ln f/|lnf|",
            "Q rel",
            "ln D rel"
        ));
        let line = |name: &str, st: &Stats| {
            format!(
                "{:<34} {:>9} {:>9} {:>9} {:>9} {:>9}\n",
                name,
                st.values,
                sci(st.max_abs_err_ln_f),
                sci(st.max_scaled_err_ln_f),
                sci(st.max_rel_err_q),
                sci(st.max_rel_err_ln_d)
            )
        };
        for r in &self.regions {
            s.push_str(&line(r.name, &r.stats));
        }
        s.push_str(&line("none of these", &self.elsewhere));
        if let Some(w) = &self.elsewhere_worst {
            s.push_str(&format!(
                "worst outside the regions:\n  {}\n",
                worst_line(w)
            ));
        }
        for r in &self.regions {
            if let Some(w) = &r.worst {
                s.push_str(&format!("worst in '{}':\n  {}\n", r.name, worst_line(w)));
            }
        }
        s.push_str("worst values:\n");
        for w in &self.worst {
            s.push_str(&format!("  {}\n", worst_line(w)));
        }
        s
    }

    /// The summary table in Markdown (the README's "Numerical stability" table).
    pub fn markdown(&self) -> String {
        let mut s = format!("{}.\n\n", self.headline());
        s.push_str(
            "| region | values | max abs. err. ln f | max rel. err. Q | max rel. err. ln D | what the code does there |\n",
        );
        s.push_str("| --- | ---: | ---: | ---: | ---: | --- |\n");
        // A | inside a cell would end it.
        let cell = |t: &str| t.replace('|', "\\|");
        for r in &self.regions {
            s.push_str(&format!(
                "| {} ({}) | {} | {} | {} | {} | {} |\n",
                cell(r.name),
                cell(r.condition),
                r.stats.values,
                sci(r.stats.max_abs_err_ln_f),
                sci(r.stats.max_rel_err_q),
                sci(r.stats.max_rel_err_ln_d),
                cell(r.handling)
            ));
        }
        let e = &self.elsewhere;
        s.push_str(&format!(
            "| none of these | {} | {} | {} | {} | |\n| **whole grid** | {} | {} | {} | {} | |\n",
            e.values,
            sci(e.max_abs_err_ln_f),
            sci(e.max_rel_err_q),
            sci(e.max_rel_err_ln_d),
            self.values,
            sci(self.max_abs_err_ln_f),
            sci(self.max_rel_err.q_ss.max(self.max_rel_err.q_pp).max(
                self.max_rel_err
                    .q_sp
                    .max(self.max_rel_err.q_ps)
                    .max(self.max_rel_err.q_unp)
            )),
            sci(self.max_rel_err.ln_d),
        ));
        s.push_str("\nWorst values:\n\n");
        for w in &self.worst {
            s.push_str(&format!("- {}\n", worst_line(w)));
        }
        s
    }
}

/// The six parameters with 4 significant digits.
fn params_short(p: &Params) -> String {
    let short = |v: f64| {
        let s = format!("{v:.4}");
        if v != 0.0 && (v.abs() < 1e-3 || v.abs() >= 1e4) {
            format!("{v:.3e}")
        } else {
            s.trim_end_matches('0').trim_end_matches('.').to_string()
        }
    };
    crate::model::PARAM_NAMES
        .iter()
        .zip(p.to_array())
        .map(|(name, v)| match *name {
            // n - 1 is what matters near 1, and 4 digits of n would hide it.
            "n" if v > 1.0 && v - 1.0 < 1e-3 => format!("n=1+{:.3e}", v - 1.0),
            _ => format!("{name}={}", short(v)),
        })
        .collect::<Vec<_>>()
        .join(",")
}

fn worst_line(w: &Worst) -> String {
    format!(
        "{} {}: {} at {}, theta_i {} theta_s {} phi_s {} deg (f64 {:.6e}, f32 {:.6e}){}",
        w.quantity,
        sci(w.error),
        w.channel,
        params_short(&w.params),
        w.theta_i_deg,
        w.theta_s_deg,
        w.phi_s_deg,
        w.cpu,
        w.gpu,
        if w.regions.is_empty() {
            String::new()
        } else {
            format!(" [{}]", w.regions.join("; "))
        }
    )
}
