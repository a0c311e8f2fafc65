//! The search's GPU kernel (`shaders/search.wgsl`): pipelines cached per specialization,
//! buffers sized once per search and refilled per dispatch, dispatches chunked so that any
//! candidate count up to 2^30 and any scene that fits the device's storage limits work.

pub mod layout;

use std::sync::Arc;
use std::time::Instant;

use layout::*;

use super::plan::{SearchPlan, group_of};
use super::sequence::{GROUP_INDEX, GROUP_SHAPE};
use super::{Scored, SearchProblem, SearchTimes, WORKGROUP};
use crate::gpu::kernel::record_dispatch;
use crate::gpu::{AdapterPolicy, GpuContext, GpuError, Kernel, WORKGROUP_SIZE, shaders};
use crate::model::gpu::{CHANNEL_PER_POINT, GpuPoint};
use crate::model::params::RHO_D;

/// Candidates per dispatch: small enough for progress and a time trace, large enough to keep
/// a big GPU busy.
pub const CHUNK_CANDIDATES: u64 = 1 << 22;

/// What a pipeline is specialized for: the values of the shader's override constants.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct Specialization {
    /// Channel code (`Channel::code`), or `CHANNEL_PER_POINT` when each point has its own.
    pub channel: u32,
    /// Model code (`ModelKind::code`).
    pub model: u32,
    /// Channel convention code (`Convention::code`).
    pub convention: u32,
    /// Whether the diffuse term is in the model (false when rho_d is fixed at 0).
    pub has_diffuse: bool,
    /// Whether every candidate's result is written, not only each workgroup's best.
    pub write_all: bool,
    /// `ParamMap::code` of each internal parameter, 2 bits each (parameter p at bit 2 p).
    pub map_codes: u32,
}

impl Specialization {
    /// The specialization for `problem` laid out by `plan`; with `write_all`, every candidate's
    /// result is written too.
    pub fn new(problem: &SearchProblem, plan: &SearchPlan, write_all: bool) -> Self {
        let mut map_codes = 0;
        for (p, m) in plan.maps.iter().enumerate() {
            map_codes |= m.code() << (2 * p);
        }
        Self {
            channel: problem.channel.map_or(CHANNEL_PER_POINT, |c| c.code()),
            model: problem.spec.kind.code(),
            convention: problem.spec.convention.code(),
            has_diffuse: problem.space.fixed[RHO_D] != Some(0.0),
            write_all,
            map_codes,
        }
    }
}

impl crate::gpu::Specialization for Specialization {
    fn constants(&self) -> Vec<(&'static str, f64)> {
        let flag = |b: bool| if b { 1.0 } else { 0.0 };
        vec![
            (OVERRIDE_CHANNEL, self.channel as f64),
            (OVERRIDE_MODEL, self.model as f64),
            (OVERRIDE_CONVENTION, self.convention as f64),
            (OVERRIDE_HAS_DIFFUSE, flag(self.has_diffuse)),
            (OVERRIDE_WRITE_ALL, flag(self.write_all)),
            (OVERRIDE_MAP_CODES, self.map_codes as f64),
        ]
    }
}

/// The three pipelines of one specialization.
pub struct SearchPipelines {
    /// Fills T_index (entry point `index_table`).
    pub index_table: Arc<wgpu::ComputePipeline>,
    /// Fills T_shape (entry point `shape_table`).
    pub shape_table: Arc<wgpu::ComputePipeline>,
    /// Scores the candidates and keeps each workgroup's best (entry point `search`).
    pub search: Arc<wgpu::ComputePipeline>,
}

/// What a GPU search returns to `search::run`.
pub struct GpuRun {
    /// The best of each workgroup of 64 consecutive candidates, in candidate order.
    pub bests: Vec<Scored>,
    /// Every candidate's result in index order; `None` unless `write_all`.
    pub all: Option<Vec<Scored>>,
    /// Where the time went; `total` is left 0 for `search::run` to set.
    pub times: SearchTimes,
    /// (seconds since `run` started, best delta so far) at the end of each dispatch chunk.
    pub trace: Vec<(f64, f64)>,
}

/// The long-lived GPU side of the search: the context and the search kernel.
pub struct GpuSearcher {
    ctx: GpuContext,
    kernel: Kernel<Specialization>,
    device_seconds: f64,
}

/// The sizes of one search's buffers, in bytes.
struct Sizes {
    points: u64,
    index_rows: u64,
    shape_rows: u64,
    best: u64,
    scored: u64,
}

impl Sizes {
    fn new(np: u64, plan: &SearchPlan, write_all: bool) -> Self {
        let best = std::mem::size_of::<GpuBest>() as u64;
        let count = plan.candidates();
        Self {
            points: np * std::mem::size_of::<GpuPoint>() as u64,
            index_rows: plan.group_size(GROUP_INDEX) as u64,
            shape_rows: plan.group_size(GROUP_SHAPE) as u64,
            best: count.div_ceil(WORKGROUP) * best,
            scored: if write_all { count * best } else { 16 },
        }
    }

    /// Every size is checked before anything is allocated: a scene or a candidate count too
    /// big for this device is one clear error.
    fn check(&self, np: u64, max: u64) -> Result<(), GpuError> {
        let sizes = [
            (self.points, format!("{np} points")),
            (self.index_rows * np * 4, "the index table".to_string()),
            (self.shape_rows * np * 4, "the shape table".to_string()),
            (self.best, "the per-group results".to_string()),
            (self.scored, "every candidate's result".to_string()),
        ];
        match sizes.iter().find(|(b, _)| *b > max) {
            Some((bytes, what)) => Err(GpuError::TooBig(format!(
                "{what} need {bytes} bytes, the device allows {max} per buffer (use fewer candidates or points)"
            ))),
            None => Ok(()),
        }
    }
}

/// The buffers of one search, allocated once; the config is refilled before each dispatch.
struct SearchBuffers {
    config: wgpu::Buffer,
    group: wgpu::BindGroup,
    best: wgpu::Buffer,
    scored: wgpu::Buffer,
}

impl GpuSearcher {
    /// Opens the default adapter and prepares the search.
    pub fn new() -> Result<Self, GpuError> {
        Self::open(AdapterPolicy::Any)
    }

    /// Opens the default adapter if the policy allows it and prepares the search.
    pub fn open(policy: AdapterPolicy) -> Result<Self, GpuError> {
        let t = Instant::now();
        let ctx = GpuContext::open(policy)?;
        let mut s = Self::with_context(ctx)?;
        s.device_seconds = t.elapsed().as_secs_f64();
        Ok(s)
    }

    /// Prepares the search on a context the caller owns (tests, the viewer).
    pub fn with_context(ctx: GpuContext) -> Result<Self, GpuError> {
        let kernel = Kernel::new(&ctx, "search.wgsl", shaders::search_source(), &BINDINGS)?;
        Ok(Self {
            ctx,
            kernel,
            device_seconds: 0.0,
        })
    }

    /// The GPU context the search runs on.
    pub fn context(&self) -> &GpuContext {
        &self.ctx
    }

    /// The pipelines of a specialization, built on first use.
    pub fn pipelines(&self, spec: Specialization) -> Result<SearchPipelines, GpuError> {
        let build = |entry| self.kernel.pipeline(&self.ctx, spec, entry);
        Ok(SearchPipelines {
            index_table: build("index_table")?,
            shape_table: build("shape_table")?,
            search: build("search")?,
        })
    }

    /// Builds the pipelines that `run` will use for `problem` with `plan`, so that their
    /// compilation (a one-time cost per process and specialization) is not timed as search.
    pub fn prepare(
        &self,
        problem: &SearchProblem,
        plan: &SearchPlan,
        write_all: bool,
    ) -> Result<(), GpuError> {
        self.pipelines(Specialization::new(problem, plan, write_all))
            .map(|_| ())
    }

    /// Runs the search of `problem` with the layout of `plan`.
    pub fn run(
        &self,
        problem: &SearchProblem,
        plan: &SearchPlan,
        write_all: bool,
    ) -> Result<GpuRun, GpuError> {
        let start = Instant::now();
        let np = problem.points.len() as u64;
        if np == 0 {
            return Err(GpuError::TooBig("the scene has no points".into()));
        }
        let sizes = Sizes::new(np, plan, write_all);
        sizes.check(np, self.ctx.limits.max_storage_buffer_binding_size)?;
        let pipelines = self.pipelines(Specialization::new(problem, plan, write_all))?;
        let pipeline_s = start.elapsed().as_secs_f64();

        let buffers = self.buffers(problem, &sizes)?;
        let base = base_config(plan, np);
        let t_dispatch = Instant::now();
        for (pipeline, rows) in [
            (&pipelines.index_table, sizes.index_rows),
            (&pipelines.shape_table, sizes.shape_rows),
        ] {
            let grid = self.ctx.grid((rows * np).div_ceil(WORKGROUP));
            self.dispatch(
                &buffers,
                pipeline,
                GpuConfig {
                    wg_x: grid.0,
                    ..base
                },
                grid,
            )?;
        }
        let chunk_ends = self.search_chunks(&buffers, &pipelines.search, base, start)?;
        let dispatch_s = t_dispatch.elapsed().as_secs_f64();

        let t_read = Instant::now();
        let raw_best: Vec<GpuBest> = self.ctx.read_buffer(&buffers.best, sizes.best)?;
        let all = match write_all {
            true => Some(self.read_scored(&buffers.scored, sizes.scored)?),
            false => None,
        };
        let readback_s = t_read.elapsed().as_secs_f64();
        let bests: Vec<Scored> = raw_best.iter().map(GpuBest::scored).collect();
        let trace = chunk_trace(&bests, &chunk_ends);
        Ok(GpuRun {
            bests,
            all,
            times: SearchTimes {
                total: 0.0,
                device: self.device_seconds,
                pipeline: pipeline_s,
                dispatch: dispatch_s,
                readback: readback_s,
            },
            trace,
        })
    }

    /// The scene's points and fit data uploaded, the tables and results allocated, and the
    /// bind group over them.
    fn buffers(&self, problem: &SearchProblem, sizes: &Sizes) -> Result<SearchBuffers, GpuError> {
        use wgpu::BufferUsages as U;
        let np = problem.points.len() as u64;
        let conv = problem.spec.convention;
        let points: Vec<GpuPoint> = problem
            .points
            .iter()
            .map(|p| GpuPoint::new(p, conv))
            .collect();
        let fit: Vec<[f32; 2]> = problem
            .points
            .iter()
            .map(|p| [p.ln_x as f32, problem.ln_diffuse_base(p) as f32])
            .collect();
        let upload = |label: &str, bytes: &[u8]| {
            self.ctx.scoped(&format!("{label} buffer"), || {
                self.ctx.init_buffer(label, bytes, U::STORAGE)
            })
        };
        let points_buf = upload("points", bytemuck::cast_slice(&points))?;
        let fit_buf = upload("fit", bytemuck::cast_slice(&fit))?;
        let storage =
            |label: &str, bytes: u64| self.ctx.buffer(label, bytes, U::STORAGE | U::COPY_SRC);
        let t_index = storage("t_index", sizes.index_rows * np * 4)?;
        let t_shape = storage("t_shape", sizes.shape_rows * np * 4)?;
        let best = storage("best", sizes.best)?;
        let scored = storage("scored", sizes.scored)?;
        let config_bytes = std::mem::size_of::<GpuConfig>() as u64;
        let config = self
            .ctx
            .buffer("config", config_bytes, U::STORAGE | U::COPY_DST)?;
        let group = self.kernel.bind_group(
            &self.ctx,
            &[
                (BINDING_CONFIG, &config),
                (BINDING_POINTS, &points_buf),
                (BINDING_FIT, &fit_buf),
                (BINDING_T_INDEX, &t_index),
                (BINDING_T_SHAPE, &t_shape),
                (BINDING_BEST, &best),
                (BINDING_SCORED, &scored),
            ],
        )?;
        Ok(SearchBuffers {
            config,
            group,
            best,
            scored,
        })
    }

    /// Refills the config and submits one dispatch.
    fn dispatch(
        &self,
        buffers: &SearchBuffers,
        pipeline: &wgpu::ComputePipeline,
        config: GpuConfig,
        grid: (u32, u32),
    ) -> Result<(), GpuError> {
        self.ctx
            .queue
            .write_buffer(&buffers.config, 0, bytemuck::bytes_of(&config));
        self.ctx.submit("dispatch", |enc| {
            record_dispatch(enc, pipeline, &buffers.group, grid)
        })
    }

    /// The search in chunks of `CHUNK_CANDIDATES`, each waited for; returns (seconds since
    /// `start`, candidates done) at the end of each chunk.
    fn search_chunks(
        &self,
        buffers: &SearchBuffers,
        pipeline: &wgpu::ComputePipeline,
        base_config: GpuConfig,
        start: Instant,
    ) -> Result<Vec<(f64, u64)>, GpuError> {
        let count = u64::from(base_config.count);
        let mut chunk_ends = Vec::new();
        let mut base = 0u64;
        while base < count {
            let n = CHUNK_CANDIDATES.min(count - base);
            // One invocation per candidate, one workgroup per group of WORKGROUP candidates.
            let grid = self.ctx.grid(n.div_ceil(WORKGROUP_SIZE as u64));
            let config = GpuConfig {
                base: base as u32,
                wg_x: grid.0,
                ..base_config
            };
            self.dispatch(buffers, pipeline, config, grid)?;
            self.ctx.wait("search dispatch")?;
            base += n;
            chunk_ends.push((start.elapsed().as_secs_f64(), base));
        }
        Ok(chunk_ends)
    }

    fn read_scored(&self, buf: &wgpu::Buffer, bytes: u64) -> Result<Vec<Scored>, GpuError> {
        let raw: Vec<GpuBest> = self.ctx.read_buffer(buf, bytes)?;
        Ok(raw.iter().map(GpuBest::scored).collect())
    }
}

/// The config every dispatch of a search starts from: sizes, seed, the sampled parameters and
/// the maps from unit samples to parameter values.
fn base_config(plan: &SearchPlan, np: u64) -> GpuConfig {
    let mut config = GpuConfig {
        n_points: np as u32,
        base: 0,
        count: plan.candidates() as u32,
        seed: plan.seed,
        bits_shape: plan.group_bits[1],
        bits_index: plan.group_bits[2],
        wg_x: 1,
        pad0: 0,
        sampled: [0; 4],
        map_a: [0.0; 8],
        map_b: [0.0; 8],
    };
    for (p, m) in plan.maps.iter().enumerate() {
        let (a, b) = m.coefficients();
        config.map_a[p] = a as f32;
        config.map_b[p] = b as f32;
        if plan.param_bits[p] > 0 {
            let (g, d) = group_of(p);
            config.sampled[0] |= 1 << (2 * g + d);
        }
    }
    config
}

/// (seconds, best delta so far) at the end of each chunk, from the per-group bests.
fn chunk_trace(bests: &[Scored], chunk_ends: &[(f64, u64)]) -> Vec<(f64, f64)> {
    let mut trace = Vec::with_capacity(chunk_ends.len());
    let mut best = f64::INFINITY;
    let mut done = 0usize;
    for &(t, end) in chunk_ends {
        let upto = end.div_ceil(WORKGROUP) as usize;
        best = bests[done..upto]
            .iter()
            .map(|b| b.delta)
            .fold(best, f64::min);
        done = upto;
        trace.push((t, best));
    }
    trace
}
