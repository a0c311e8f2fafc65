//! The candidate search: candidates from their index (`sequence`, `plan`), evaluated on the
//! GPU (`gpu`, on the infrastructure of `crate::gpu`) or by the CPU twin (`cpu`), reduced to the K best basins (`topk`).

pub mod cpu;
pub mod gpu;
pub(crate) mod lanes;
pub mod plan;
pub(crate) mod sequence;
pub mod subset;
pub mod topk;

use std::time::Instant;

use crate::gpu::GpuError;
use crate::model::brdf::ln_diffuse_scale;
use crate::model::{Channel, EvalPoint, ModelSpec, ParamSpace, Params};
pub use gpu::GpuSearcher;
pub use plan::SearchPlan;

/// Candidates per workgroup; each workgroup reports its best (the shaders' `WG`).
pub const WORKGROUP: u64 = crate::gpu::WORKGROUP_SIZE as u64;
/// Up to this many candidates the top K are chosen from every candidate, above it from the
/// best of each workgroup (whose 64 candidates share one index sample: when one shape fits
/// best for every index sample, the per-group bests all have that shape, and the strata of
/// `topk` cannot spread the starts over shapes; seen on PNT 66 MWIR ss at 60 degrees with
/// 4096 candidates). 2^20 results are 16 MiB on the GPU.
pub const TOPK_FROM_ALL_MAX: u64 = 1 << 20;

/// What is searched: the model, the points and the parameter space.
#[derive(Clone, Debug)]
pub struct SearchProblem {
    /// The model and channel convention searched.
    pub spec: ModelSpec,
    /// The measured points (geometry terms, channel, ln x).
    pub points: Vec<EvalPoint>,
    /// `Some(c)`: every point is of channel c (the shader is specialized to it);
    /// `None`: each point's own channel (joint fits).
    pub channel: Option<Channel>,
    /// Bounds and fixed values of the six parameters.
    pub space: ParamSpace,
}

impl SearchProblem {
    /// A problem over points whose channels are all the same gets that channel.
    pub fn new(spec: ModelSpec, points: Vec<EvalPoint>, space: ParamSpace) -> Self {
        let channel = points
            .first()
            .map(|p| p.channel)
            .filter(|c| points.iter().all(|p| p.channel == *c));
        Self {
            spec,
            points,
            channel,
            space,
        }
    }

    /// False when rho_d is fixed at 0: the diffuse term is left out.
    pub fn has_diffuse(&self) -> bool {
        self.space.fixed[crate::model::params::RHO_D] != Some(0.0)
    }

    /// ln(c_d / pi) at a point: the diffuse term is rho_d times its exponential.
    pub fn ln_diffuse_base(&self, p: &EvalPoint) -> f64 {
        ln_diffuse_scale(self.spec.convention, p.channel) - std::f64::consts::PI.ln()
    }
}

/// A scored candidate: its delta at its solved scale (rho_d, rho_s). The search returns the
/// best of each workgroup of 64 consecutive candidates, and every candidate when asked.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Scored {
    /// delta at the solved scale (+inf when the model is not finite and positive somewhere).
    pub delta: f64,
    /// The candidate's index (`SearchPlan::candidate` decodes it).
    pub index: u64,
    /// The solved diffuse scale rho_d.
    pub rho_d: f64,
    /// The solved specular scale rho_s.
    pub rho_s: f64,
}

/// A candidate of the top K.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct TopCandidate {
    /// The candidate's index in the search's plan.
    pub index: u64,
    /// The candidate's parameters, with its solved scale (rho_d, rho_s).
    pub params: Params,
    /// delta at `params` as the search scored it (in f32 on the GPU).
    pub log_error: f64,
}

/// Where the time went, seconds.
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize)]
pub struct SearchTimes {
    /// The whole `run`, from layout to the top K.
    pub total: f64,
    /// Opening the GPU device and preparing the kernel (`GpuSearcher::open`), the same for every
    /// run of one searcher; 0 on the CPU or on a context the caller opened.
    pub device: f64,
    /// Getting the specialized pipelines, compiled on first use (0 on the CPU).
    pub pipeline: f64,
    /// Dispatching the tables and the search chunks until the last finished (CPU: the evaluation).
    pub dispatch: f64,
    /// Copying the results back from the GPU (0 on the CPU).
    pub readback: f64,
}

/// The outcome of a search.
#[derive(Clone, Debug)]
pub struct SearchOutput {
    /// Which backend ran: "gpu" or "cpu".
    pub backend: &'static str,
    /// The GPU adapter's name, or "CPU, f64, N threads".
    pub adapter: String,
    /// The layout the candidates came from.
    pub plan: SearchPlan,
    /// Up to K starts for the refinement, chosen by `topk::select`.
    pub top: Vec<TopCandidate>,
    /// Every candidate, when asked for.
    pub all: Option<Vec<Scored>>,
    /// The best of each workgroup of 64 consecutive candidates, in candidate order.
    pub bests: Vec<Scored>,
    /// Where the time went.
    pub times: SearchTimes,
    /// (seconds since the search started, best delta so far), one entry per chunk.
    pub trace: Vec<(f64, f64)>,
}

/// Settings of one search: how many candidates, how many starts to keep, the seed.
#[derive(Clone, Copy, Debug)]
pub struct SearchOptions {
    /// At least this many candidates (rounded up to a power of two, at most 2^30).
    pub candidates: u64,
    /// How many starts to keep (K).
    pub top_k: usize,
    /// Seed of the scrambled sequences (folded to 32 bits by `SearchPlan::new`).
    pub seed: u64,
    /// Also return every candidate (tests, studies of the landscape).
    pub all: bool,
}

impl Default for SearchOptions {
    fn default() -> Self {
        Self {
            candidates: 1 << 12,
            top_k: 32,
            seed: 1,
            all: false,
        }
    }
}

/// Which evaluator runs the search.
pub enum Backend<'a> {
    /// The search kernel on this searcher's GPU.
    Gpu(&'a GpuSearcher),
    /// The CPU twin (f64, on rayon's threads).
    Cpu,
}

/// The plan of a search and whether every candidate's result is read back (for the top K).
fn layout(problem: &SearchProblem, opts: &SearchOptions) -> (SearchPlan, bool) {
    let plan = SearchPlan::new(&problem.space, opts.candidates, opts.seed);
    let want_all = opts.all || plan.candidates() <= TOPK_FROM_ALL_MAX;
    (plan, want_all)
}

/// Does a search's one-time set-up ahead of it: builds the GPU pipelines that `run` with these
/// options will use on `problem` (or on any problem with the same model, channels and space);
/// nothing to do on the CPU. Returns the seconds it took.
pub fn prepare(
    backend: &Backend<'_>,
    problem: &SearchProblem,
    opts: &SearchOptions,
) -> Result<f64, GpuError> {
    let start = Instant::now();
    if let Backend::Gpu(g) = backend {
        let (plan, want_all) = layout(problem, opts);
        g.prepare(problem, &plan, want_all)?;
    }
    Ok(start.elapsed().as_secs_f64())
}

/// Runs a search on the given backend.
pub fn run(
    backend: &Backend<'_>,
    problem: &SearchProblem,
    opts: &SearchOptions,
) -> Result<SearchOutput, GpuError> {
    let start = Instant::now();
    let (plan, want_all) = layout(problem, opts);
    let (bests, all, mut times, trace, backend_name, adapter) = match backend {
        Backend::Gpu(g) => {
            let out = g.run(problem, &plan, want_all)?;
            (
                out.bests,
                out.all,
                out.times,
                out.trace,
                "gpu",
                g.context().adapter_name(),
            )
        }
        Backend::Cpu => {
            let t = Instant::now();
            let (bests, all) = cpu::run(problem, &plan, want_all);
            let dispatch = t.elapsed().as_secs_f64();
            let best = bests.iter().map(|b| b.delta).fold(f64::INFINITY, f64::min);
            let threads = rayon::current_num_threads();
            (
                bests,
                all,
                SearchTimes {
                    dispatch,
                    ..Default::default()
                },
                vec![(dispatch, best)],
                "cpu",
                format!("CPU, f64, {threads} threads"),
            )
        }
    };
    let pool = all.as_deref().unwrap_or(&bests);
    let top = topk::select(&plan, pool, opts.top_k)
        .into_iter()
        .map(|b| TopCandidate {
            index: b.index,
            params: Params {
                rho_d: b.rho_d,
                rho_s: b.rho_s,
                ..plan.candidate(b.index).params
            },
            log_error: b.delta,
        })
        .collect();
    times.total = start.elapsed().as_secs_f64();
    let all = if opts.all { all } else { None };
    Ok(SearchOutput {
        backend: backend_name,
        adapter,
        plan,
        top,
        all,
        bests,
        times,
        trace,
    })
}
