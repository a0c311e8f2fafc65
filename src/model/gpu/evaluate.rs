//! The GPU model evaluator: ln f, ln Q of the channel and ln D for every (parameter set, point)
//! pair, in f32 (`shaders/evaluate.wgsl`). It is the GPU twin of `model::ln_f`,
//! `model::q::ln_q_channel` and `model::distribution::ln_d`, built from the same shared WGSL
//! functions as the search, so what it measures holds for the search too. `rrfit stability`
//! compares it with the f64 reference on a grid of extreme parameters and geometries.
//!
//! A `Kernel` like the search's: pipelines cached per specialization (channel, model,
//! convention as override constants), buffers sized once per call and refilled per chunk. The
//! evaluator borrows its `GpuContext`, so it can share the device of a searcher
//! (`Evaluator::new(searcher.context())`).

use bytemuck::{Pod, Zeroable};

use super::{CHANNEL_PER_POINT, GpuPoint};
use crate::gpu::kernel::record_dispatch;
use crate::gpu::{BindingTable, GpuContext, GpuError, Kernel, WORKGROUP_SIZE, shaders};
use crate::model::{Channel, EvalPoint, ModelSpec, Params};

/// Binding numbers of `shaders/evaluate.wgsl`.
pub const EVAL_BINDING_CONFIG: u32 = 0;
/// The points, one `GpuPoint` each (read-only).
pub const EVAL_BINDING_POINTS: u32 = 1;
/// The parameter sets of the chunk, one `GpuEvalParams` each (read-only).
pub const EVAL_BINDING_PARAMS: u32 = 2;
/// The results, one `GpuEvalOut` per (parameter set, point) pair (written by the shader).
pub const EVAL_BINDING_RESULTS: u32 = 3;

/// The storage bindings and whether the shader writes them, in binding order.
pub const EVAL_STORAGE_BINDINGS: [(u32, bool); 3] = [
    (EVAL_BINDING_POINTS, false),
    (EVAL_BINDING_PARAMS, false),
    (EVAL_BINDING_RESULTS, true),
];

/// The evaluator's bind group.
pub const EVAL_BINDINGS: BindingTable = BindingTable {
    config: EVAL_BINDING_CONFIG,
    config_size: std::mem::size_of::<GpuEvalConfig>() as u64,
    storage: &EVAL_STORAGE_BINDINGS,
};

/// Override ids of `shaders/evaluate.wgsl` (the same ids as the search's).
pub const EVAL_OVERRIDE_CHANNEL: &str = "0";
/// Override id of `MODEL`, the `ModelKind::code`.
pub const EVAL_OVERRIDE_MODEL: &str = "1";
/// Override id of `CONVENTION`, the `Convention::code`.
pub const EVAL_OVERRIDE_CONVENTION: &str = "2";

/// Pairs per dispatch at most: 64 MiB of results, and far below 2^32 (the kernel's index).
pub const CHUNK_PAIRS: u64 = 1 << 22;

/// Per-dispatch configuration (a read-only storage buffer, see `BindingTable`). Keep in sync
/// with `EvalConfig` in evaluate.wgsl.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, Pod, Zeroable)]
pub struct GpuEvalConfig {
    /// Parameter sets in this chunk.
    pub n_params: u32,
    /// Points per parameter set (every point of the call).
    pub n_points: u32,
    /// Workgroups per row of the 2-D dispatch grid, for the shader to form its pair index.
    pub wg_x: u32,
    /// Padding to 16 bytes; always 0.
    pub _pad: u32,
}

/// One parameter set, with n as n - 1. Keep in sync with `EvalParams` in evaluate.wgsl.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, Pod, Zeroable)]
pub struct GpuEvalParams {
    /// rho_d, the diffuse (Lambertian) coefficient.
    pub rho_d: f32,
    /// rho_s, the specular scale.
    pub rho_s: f32,
    /// s, the Hyper-Cauchy width.
    pub s: f32,
    /// q, the Hyper-Cauchy shape.
    pub q: f32,
    /// n - 1, formed in f64 so that an index n near 1 keeps its digits in f32.
    pub n_minus_1: f32,
    /// kappa, the imaginary part (absorption) of the complex index.
    pub kappa: f32,
    /// Padding to 32 bytes; always 0.
    pub _pad0: f32,
    /// Padding to 32 bytes; always 0.
    pub _pad1: f32,
}

impl GpuEvalParams {
    /// `p` in f32, with n - 1 formed before the conversion.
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
    /// Padding to 16 bytes.
    pub _pad: f32,
}

/// The override values of one evaluator pipeline.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct EvalSpecialization {
    /// `Channel::code`, or `CHANNEL_PER_POINT` for each point's own channel.
    pub channel: u32,
    /// `ModelKind::code`.
    pub model: u32,
    /// `Convention::code`.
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
}

impl crate::gpu::Specialization for EvalSpecialization {
    fn constants(&self) -> Vec<(&'static str, f64)> {
        vec![
            (EVAL_OVERRIDE_CHANNEL, self.channel as f64),
            (EVAL_OVERRIDE_MODEL, self.model as f64),
            (EVAL_OVERRIDE_CONVENTION, self.convention as f64),
        ]
    }
}

/// The GPU evaluator on a borrowed context.
pub struct Evaluator<'c> {
    ctx: &'c GpuContext,
    kernel: Kernel<EvalSpecialization>,
    chunk_pairs: u64,
}

impl<'c> Evaluator<'c> {
    /// Builds the shader module and the layouts on `ctx`.
    pub fn new(ctx: &'c GpuContext) -> Result<Self, GpuError> {
        let source = shaders::evaluate_source();
        Ok(Self {
            ctx,
            kernel: Kernel::new(ctx, "evaluate.wgsl", source, &EVAL_BINDINGS)?,
            chunk_pairs: CHUNK_PAIRS,
        })
    }

    /// Sets the most pairs per dispatch (default `CHUNK_PAIRS`; whole rows of points are
    /// always kept together). Small values exercise the chunking in tests.
    pub fn with_chunk_pairs(mut self, pairs: u64) -> Self {
        self.chunk_pairs = pairs.max(1);
        self
    }

    /// The context the evaluator borrows.
    pub fn context(&self) -> &GpuContext {
        self.ctx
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
        let max_binding = self.ctx.limits.max_storage_buffer_binding_size;
        let per_chunk = rows_per_chunk(np, params.len(), self.chunk_pairs, max_binding)?;
        let pipeline =
            self.kernel
                .pipeline(self.ctx, EvalSpecialization::new(spec, channel), "evaluate")?;
        let buffers = self.buffers(spec, points, per_chunk)?;
        let mut out = Vec::with_capacity(params.len() * points.len());
        for chunk in params.chunks(per_chunk) {
            self.dispatch(&buffers, &pipeline, chunk, np)?;
            let bytes = chunk.len() as u64 * np * OUT_BYTES;
            self.ctx.read_mapped(&buffers.staging, bytes, &mut out)?;
        }
        Ok(out)
    }

    /// The points uploaded, the config, params, results and staging buffers sized for
    /// `per_chunk` parameter sets, and the bind group over them.
    fn buffers(
        &self,
        spec: ModelSpec,
        points: &[EvalPoint],
        per_chunk: usize,
    ) -> Result<EvalBuffers, GpuError> {
        use wgpu::BufferUsages as U;
        let ctx = self.ctx;
        let gpu_points: Vec<GpuPoint> = points
            .iter()
            .map(|p| GpuPoint::new(p, spec.convention))
            .collect();
        let points_buf = ctx.scoped("evaluator points buffer", || {
            ctx.init_buffer(
                "evaluate points",
                bytemuck::cast_slice(&gpu_points),
                U::STORAGE,
            )
        })?;
        let result_bytes = per_chunk as u64 * points.len() as u64 * OUT_BYTES;
        let config_bytes = std::mem::size_of::<GpuEvalConfig>() as u64;
        let params_bytes = per_chunk as u64 * std::mem::size_of::<GpuEvalParams>() as u64;
        let config = ctx.buffer("evaluator config", config_bytes, U::STORAGE | U::COPY_DST)?;
        let params = ctx.buffer("evaluator params", params_bytes, U::STORAGE | U::COPY_DST)?;
        let results = ctx.buffer("evaluator results", result_bytes, U::STORAGE | U::COPY_SRC)?;
        let staging = ctx.buffer("evaluator staging", result_bytes, U::MAP_READ | U::COPY_DST)?;
        let group = self.kernel.bind_group(
            ctx,
            &[
                (EVAL_BINDING_CONFIG, &config),
                (EVAL_BINDING_POINTS, &points_buf),
                (EVAL_BINDING_PARAMS, &params),
                (EVAL_BINDING_RESULTS, &results),
            ],
        )?;
        Ok(EvalBuffers {
            config,
            params,
            results,
            staging,
            group,
        })
    }

    /// Refills the config and params with one chunk, dispatches, and copies the results to
    /// the staging buffer.
    fn dispatch(
        &self,
        buffers: &EvalBuffers,
        pipeline: &wgpu::ComputePipeline,
        chunk: &[Params],
        np: u64,
    ) -> Result<(), GpuError> {
        let gpu_params: Vec<GpuEvalParams> = chunk.iter().map(GpuEvalParams::new).collect();
        let pairs = chunk.len() as u64 * np;
        let grid = self.ctx.grid(pairs.div_ceil(WORKGROUP_SIZE as u64));
        let config = GpuEvalConfig {
            n_params: chunk.len() as u32,
            n_points: np as u32,
            wg_x: grid.0,
            _pad: 0,
        };
        let queue = &self.ctx.queue;
        queue.write_buffer(&buffers.config, 0, bytemuck::bytes_of(&config));
        queue.write_buffer(&buffers.params, 0, bytemuck::cast_slice(&gpu_params));
        self.ctx.submit("evaluator dispatch", |enc| {
            record_dispatch(enc, pipeline, &buffers.group, grid);
            let bytes = pairs * OUT_BYTES;
            enc.copy_buffer_to_buffer(&buffers.results, 0, &buffers.staging, 0, bytes);
        })
    }
}

/// Bytes of one result.
const OUT_BYTES: u64 = std::mem::size_of::<GpuEvalOut>() as u64;
/// Bytes of one point.
const POINT_BYTES: u64 = std::mem::size_of::<GpuPoint>() as u64;
// A row of results is smaller than the points, so the points' buffer is the one to check.
const _: () = assert!(OUT_BYTES <= POINT_BYTES);

/// Parameter sets per dispatch: whole rows of `np` points, at most `chunk_pairs` pairs (one
/// row at least) and within the device's storage-binding limit `max_binding`; an error when
/// the points alone exceed that limit.
pub fn rows_per_chunk(
    np: u64,
    n_params: usize,
    chunk_pairs: u64,
    max_binding: u64,
) -> Result<usize, GpuError> {
    let points_bytes = np * POINT_BYTES;
    if points_bytes > max_binding {
        return Err(GpuError::TooBig(format!(
            "{np} points need {points_bytes} bytes, the device allows {max_binding} per buffer \
             (evaluate fewer points, or use the CPU reference)"
        )));
    }
    let max_pairs = chunk_pairs.min(max_binding / OUT_BYTES).max(np);
    Ok((max_pairs / np).clamp(1, n_params as u64) as usize)
}

/// The buffers of one `evaluate` call.
struct EvalBuffers {
    config: wgpu::Buffer,
    params: wgpu::Buffer,
    results: wgpu::Buffer,
    staging: wgpu::Buffer,
    group: wgpu::BindGroup,
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A device limit far above every chunk below.
    const ROOMY: u64 = 1 << 30;

    #[test]
    fn a_chunk_holds_whole_rows_within_its_pair_count() {
        assert_eq!(rows_per_chunk(10, 100, 35, ROOMY).unwrap(), 3);
        assert_eq!(rows_per_chunk(10, 100, 40, ROOMY).unwrap(), 4);
        // Fewer sets than fit: one chunk of all of them.
        assert_eq!(rows_per_chunk(10, 2, 35, ROOMY).unwrap(), 2);
        // A row longer than the chunk still goes whole.
        assert_eq!(rows_per_chunk(50, 100, 35, ROOMY).unwrap(), 1);
    }

    #[test]
    fn the_default_chunk_takes_a_search_sized_batch_in_one_dispatch() {
        // 2^22 pairs: 4,096 sets of 1,000 points, 2^16 sets of 64.
        assert_eq!(
            rows_per_chunk(1_000, 10_000, CHUNK_PAIRS, ROOMY).unwrap(),
            4_194
        );
        assert_eq!(
            rows_per_chunk(64, 1 << 16, CHUNK_PAIRS, ROOMY).unwrap(),
            1 << 16
        );
    }

    #[test]
    fn the_device_limit_bounds_a_chunk_by_its_results() {
        // 60 results' bytes hold the 5 points too: 12 rows of 5.
        assert_eq!(rows_per_chunk(5, 100, 1_000, 60 * OUT_BYTES).unwrap(), 12);
        // 62 results' bytes and a few: still 12 rows (whole rows only).
        assert_eq!(
            rows_per_chunk(5, 100, 1_000, 62 * OUT_BYTES + 3).unwrap(),
            12
        );
    }

    #[test]
    fn points_beyond_the_device_limit_are_too_big() {
        let exact = 10 * POINT_BYTES;
        assert_eq!(rows_per_chunk(10, 4, 1_000, exact).unwrap(), 4);
        let e = rows_per_chunk(10, 4, 1_000, exact - 1).unwrap_err();
        assert!(matches!(e, GpuError::TooBig(_)), "{e}");
        assert!(
            e.to_string()
                .contains(&format!("10 points need {exact} bytes")),
            "{e}"
        );
    }
}
