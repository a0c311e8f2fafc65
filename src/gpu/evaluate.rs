//! The GPU model evaluator: ln f, ln Q of the channel and ln D for every (parameter set, point)
//! pair, in f32 (`shaders/evaluate.wgsl`). It is the GPU twin of `model::ln_f`,
//! `model::q::ln_q_channel` and `model::distribution::ln_d`, built from the same shared WGSL
//! functions as the search, so what it measures holds for the search too. `rrfit stability`
//! compares it with the f64 reference on a grid of extreme parameters and geometries.
//!
//! Like `GpuSearcher`: one shader module, pipelines cached per specialization (channel, model,
//! convention as override constants), buffers sized once per call and refilled per chunk,
//! every device call inside error scopes so that failures are `GpuError`s, never panics. The
//! evaluator borrows its `GpuContext`, so it can share the device of a searcher
//! (`Evaluator::new(searcher.context())`).

use std::collections::HashMap;
use std::sync::{Arc, Mutex};

use bytemuck::{Pod, Zeroable};

use super::context::{GpuContext, GpuError, layout_entries};
use super::layout::{CHANNEL_PER_POINT, GpuPoint, WORKGROUP_SIZE};
use super::shaders;
use crate::model::{Channel, EvalPoint, ModelSpec, Params};

/// Binding numbers of `shaders/evaluate.wgsl`.
pub const EVAL_BINDING_CONFIG: u32 = 0;
pub const EVAL_BINDING_POINTS: u32 = 1;
pub const EVAL_BINDING_PARAMS: u32 = 2;
pub const EVAL_BINDING_RESULTS: u32 = 3;

/// The storage bindings and whether the shader writes them, in binding order.
pub const EVAL_STORAGE_BINDINGS: [(u32, bool); 3] = [
    (EVAL_BINDING_POINTS, false),
    (EVAL_BINDING_PARAMS, false),
    (EVAL_BINDING_RESULTS, true),
];

/// Override ids of `shaders/evaluate.wgsl` (the same ids as the search's).
pub const EVAL_OVERRIDE_CHANNEL: &str = "0";
pub const EVAL_OVERRIDE_MODEL: &str = "1";
pub const EVAL_OVERRIDE_CONVENTION: &str = "2";

/// Pairs per dispatch at most: 64 MiB of results, and far below 2^32 (the kernel's index).
pub const CHUNK_PAIRS: u64 = 1 << 22;

/// Per-dispatch configuration (a read-only storage buffer, see `layout_entries`). Keep in sync
/// with `EvalConfig` in evaluate.wgsl.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, Pod, Zeroable)]
pub struct GpuEvalConfig {
    pub n_params: u32,
    pub n_points: u32,
    pub wg_x: u32,
    pub _pad: u32,
}

/// One parameter set, with n as n - 1. Keep in sync with `EvalParams` in evaluate.wgsl.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, Pod, Zeroable)]
pub struct GpuEvalParams {
    pub rho_d: f32,
    pub rho_s: f32,
    pub s: f32,
    pub q: f32,
    pub n_minus_1: f32,
    pub kappa: f32,
    pub _pad0: f32,
    pub _pad1: f32,
}

impl GpuEvalParams {
    pub fn new(p: &Params) -> Self {
        Self {
            rho_d: p.rho_d as f32,
            rho_s: p.rho_s as f32,
            s: p.s as f32,
            q: p.q as f32,
            // Formed in f64: n itself in f32 would lose n - 1 below ~1e-7.
            n_minus_1: (p.n - 1.0) as f32,
            kappa: p.kappa as f32,
            _pad0: 0.0,
            _pad1: 0.0,
        }
    }
}

/// What the GPU computes for one pair. Keep in sync with `EvalOut` in evaluate.wgsl.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, Pod, Zeroable)]
pub struct GpuEvalOut {
    /// ln f of the model (twin of `model::ln_f`).
    pub ln_f: f32,
    /// ln Q_ab of the channel (twin of `model::q::ln_q_channel`).
    pub ln_q: f32,
    /// ln D (twin of `model::distribution::ln_d_point`).
    pub ln_d: f32,
    pub _pad: f32,
}

/// The override values of one evaluator pipeline.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct EvalSpecialization {
    pub channel: u32,
    pub model: u32,
    pub convention: u32,
}

impl EvalSpecialization {
    /// `channel` None: each point's own channel.
    pub fn new(spec: ModelSpec, channel: Option<Channel>) -> Self {
        Self {
            channel: channel.map_or(CHANNEL_PER_POINT, |c| c.code()),
            model: spec.kind.code(),
            convention: spec.convention.code(),
        }
    }

    fn constants(&self) -> [(&'static str, f64); 3] {
        [
            (EVAL_OVERRIDE_CHANNEL, self.channel as f64),
            (EVAL_OVERRIDE_MODEL, self.model as f64),
            (EVAL_OVERRIDE_CONVENTION, self.convention as f64),
        ]
    }
}

/// The GPU evaluator on a borrowed context.
pub struct Evaluator<'c> {
    ctx: &'c GpuContext,
    module: wgpu::ShaderModule,
    bind_layout: wgpu::BindGroupLayout,
    pipeline_layout: wgpu::PipelineLayout,
    cache: Mutex<HashMap<EvalSpecialization, Arc<wgpu::ComputePipeline>>>,
    chunk_pairs: u64,
}

impl<'c> Evaluator<'c> {
    /// Builds the shader module and the layouts on `ctx`.
    pub fn new(ctx: &'c GpuContext) -> Result<Self, GpuError> {
        let module = ctx.shader_module("evaluate.wgsl", shaders::evaluate_source())?;
        let entries = layout_entries(
            EVAL_BINDING_CONFIG,
            std::mem::size_of::<GpuEvalConfig>() as u64,
            &EVAL_STORAGE_BINDINGS,
        );
        let (bind_layout, pipeline_layout) = ctx.layouts("evaluate", &entries)?;
        Ok(Self {
            ctx,
            module,
            bind_layout,
            pipeline_layout,
            cache: Mutex::new(HashMap::new()),
            chunk_pairs: CHUNK_PAIRS,
        })
    }

    /// Sets the most pairs per dispatch (default `CHUNK_PAIRS`; whole rows of points are
    /// always kept together). Small values exercise the chunking in tests.
    pub fn with_chunk_pairs(mut self, pairs: u64) -> Self {
        self.chunk_pairs = pairs.max(1);
        self
    }

    pub fn context(&self) -> &GpuContext {
        self.ctx
    }

    /// The pipeline of a specialization, built on first use.
    pub fn pipeline(
        &self,
        spec: EvalSpecialization,
    ) -> Result<Arc<wgpu::ComputePipeline>, GpuError> {
        if let Some(p) = self.cache.lock().ok().and_then(|c| c.get(&spec).cloned()) {
            return Ok(p);
        }
        let constants = spec.constants();
        let pipeline = self.ctx.scoped("pipeline evaluate", || {
            self.ctx
                .device
                .create_compute_pipeline(&wgpu::ComputePipelineDescriptor {
                    label: Some("evaluate"),
                    layout: Some(&self.pipeline_layout),
                    module: &self.module,
                    entry_point: Some("evaluate"),
                    compilation_options: wgpu::PipelineCompilationOptions {
                        constants: &constants,
                        zero_initialize_workgroup_memory: false,
                    },
                    cache: None,
                })
        })?;
        let pipeline = Arc::new(pipeline);
        if let Ok(mut c) = self.cache.lock() {
            c.insert(spec, pipeline.clone());
        }
        Ok(pipeline)
    }

    /// Evaluates every (parameter set, point) pair; result `k * points.len() + p` belongs to
    /// `params[k]` at `points[p]`. `channel` None evaluates each point in its own channel. The
    /// points' `ln_x` is not used.
    pub fn evaluate(
        &self,
        spec: ModelSpec,
        channel: Option<Channel>,
        params: &[Params],
        points: &[EvalPoint],
    ) -> Result<Vec<GpuEvalOut>, GpuError> {
        let np = points.len() as u64;
        if np == 0 || params.is_empty() {
            return Ok(Vec::new());
        }
        let out_size = std::mem::size_of::<GpuEvalOut>() as u64;
        let max = self.ctx.limits.max_storage_buffer_binding_size;
        let points_bytes = np * std::mem::size_of::<GpuPoint>() as u64;
        if points_bytes > max || np * out_size > max {
            return Err(GpuError::TooBig(format!(
                "{np} points need {} bytes, the device allows {max} per buffer (evaluate fewer points, or use the CPU reference)",
                points_bytes.max(np * out_size)
            )));
        }
        let pipeline = self.pipeline(EvalSpecialization::new(spec, channel))?;
        // Parameter sets per chunk: whole rows of points, within CHUNK_PAIRS and the limit.
        let max_pairs = self.chunk_pairs.min(max / out_size).max(np);
        let per_chunk = (max_pairs / np).clamp(1, params.len() as u64) as usize;
        let chunk_pairs = per_chunk as u64 * np;

        let dev = &self.ctx.device;
        let gpu_points: Vec<GpuPoint> = points
            .iter()
            .map(|p| GpuPoint::new(p, spec.convention))
            .collect();
        let points_buf = self.ctx.scoped("evaluator points buffer", || {
            self.ctx.init_buffer(
                "evaluate points",
                bytemuck::cast_slice(&gpu_points),
                wgpu::BufferUsages::STORAGE,
            )
        })?;
        let buffer = |label: &str, size: u64, usage: wgpu::BufferUsages| {
            self.ctx.scoped(label, || {
                dev.create_buffer(&wgpu::BufferDescriptor {
                    label: Some(label),
                    size: size.max(16),
                    usage,
                    mapped_at_creation: false,
                })
            })
        };
        use wgpu::BufferUsages as U;
        let config_buf = buffer(
            "evaluator config",
            std::mem::size_of::<GpuEvalConfig>() as u64,
            U::STORAGE | U::COPY_DST,
        )?;
        let params_buf = buffer(
            "evaluator params",
            per_chunk as u64 * std::mem::size_of::<GpuEvalParams>() as u64,
            U::STORAGE | U::COPY_DST,
        )?;
        let results_buf = buffer(
            "evaluator results",
            chunk_pairs * out_size,
            U::STORAGE | U::COPY_SRC,
        )?;
        let staging = buffer(
            "evaluator staging",
            chunk_pairs * out_size,
            U::MAP_READ | U::COPY_DST,
        )?;
        let bind_group = self.ctx.scoped("evaluator bind group", || {
            let buffers = [
                (EVAL_BINDING_CONFIG, &config_buf),
                (EVAL_BINDING_POINTS, &points_buf),
                (EVAL_BINDING_PARAMS, &params_buf),
                (EVAL_BINDING_RESULTS, &results_buf),
            ];
            let entries: Vec<wgpu::BindGroupEntry> = buffers
                .iter()
                .map(|(b, buf)| wgpu::BindGroupEntry {
                    binding: *b,
                    resource: buf.as_entire_binding(),
                })
                .collect();
            dev.create_bind_group(&wgpu::BindGroupDescriptor {
                label: Some("evaluate"),
                layout: &self.bind_layout,
                entries: &entries,
            })
        })?;

        let mut out = Vec::with_capacity(params.len() * points.len());
        for chunk in params.chunks(per_chunk) {
            let gpu_params: Vec<GpuEvalParams> = chunk.iter().map(GpuEvalParams::new).collect();
            let pairs = chunk.len() as u64 * np;
            let grid = self.ctx.grid(pairs.div_ceil(WORKGROUP_SIZE as u64));
            let config = GpuEvalConfig {
                n_params: chunk.len() as u32,
                n_points: np as u32,
                wg_x: grid.0,
                _pad: 0,
            };
            let bytes = pairs * out_size;
            self.ctx.scoped("evaluator dispatch", || {
                self.ctx
                    .queue
                    .write_buffer(&config_buf, 0, bytemuck::bytes_of(&config));
                self.ctx
                    .queue
                    .write_buffer(&params_buf, 0, bytemuck::cast_slice(&gpu_params));
                let mut enc = dev.create_command_encoder(&Default::default());
                {
                    let mut pass = enc.begin_compute_pass(&Default::default());
                    pass.set_pipeline(&pipeline);
                    pass.set_bind_group(0, &bind_group, &[]);
                    pass.dispatch_workgroups(grid.0, grid.1, 1);
                }
                enc.copy_buffer_to_buffer(&results_buf, 0, &staging, 0, bytes);
                self.ctx.queue.submit([enc.finish()]);
            })?;
            self.ctx.read_mapped(&staging, bytes, &mut out)?;
        }
        Ok(out)
    }
}
