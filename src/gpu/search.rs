//! The GPU search: one shader module, pipelines cached per specialization, buffers per scene,
//! dispatches chunked so that any candidate count up to 2^30 and any scene that fits the
//! device's storage limits work.

use std::collections::HashMap;
use std::sync::{Arc, Mutex};
use std::time::Instant;

use super::context::{AdapterPolicy, GpuContext, GpuError, layout_entries};
use super::layout::*;
use super::shaders;
use crate::model::params::RHO_D;
use crate::search::plan::SearchPlan;
use crate::search::{Scored, SearchProblem, SearchTimes, WORKGROUP};

/// Candidates per dispatch: small enough for progress and a time trace, large enough to keep
/// a big GPU busy.
pub const CHUNK_CANDIDATES: u64 = 1 << 22;

/// What a pipeline is specialized for: the values of the shader's override constants.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct Specialization {
    pub channel: u32,
    pub model: u32,
    pub convention: u32,
    pub has_diffuse: bool,
    pub write_all: bool,
    pub map_codes: u32,
}

impl Specialization {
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

    fn constants(&self) -> [(&'static str, f64); 6] {
        [
            (OVERRIDE_CHANNEL, self.channel as f64),
            (OVERRIDE_MODEL, self.model as f64),
            (OVERRIDE_CONVENTION, self.convention as f64),
            (
                OVERRIDE_HAS_DIFFUSE,
                if self.has_diffuse { 1.0 } else { 0.0 },
            ),
            (OVERRIDE_WRITE_ALL, if self.write_all { 1.0 } else { 0.0 }),
            (OVERRIDE_MAP_CODES, self.map_codes as f64),
        ]
    }
}

/// The three pipelines of one specialization.
pub struct SearchPipelines {
    pub index_table: wgpu::ComputePipeline,
    pub shape_table: wgpu::ComputePipeline,
    pub search: wgpu::ComputePipeline,
}

/// What a GPU search returns to `search::run`.
pub struct GpuRun {
    pub bests: Vec<Scored>,
    pub all: Option<Vec<Scored>>,
    pub times: SearchTimes,
    pub trace: Vec<(f64, f64)>,
}

/// The long-lived GPU side of the search: context, shader module, layouts, pipeline cache.
pub struct GpuSearcher {
    ctx: GpuContext,
    module: wgpu::ShaderModule,
    bind_layout: wgpu::BindGroupLayout,
    pipeline_layout: wgpu::PipelineLayout,
    cache: Mutex<HashMap<Specialization, Arc<SearchPipelines>>>,
    device_seconds: f64,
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
        let module = ctx.shader_module("search.wgsl", shaders::search_source())?;
        let entries = layout_entries(
            BINDING_CONFIG,
            std::mem::size_of::<GpuConfig>() as u64,
            &STORAGE_BINDINGS,
        );
        let (bind_layout, pipeline_layout) = ctx.layouts("search", &entries)?;
        Ok(Self {
            ctx,
            module,
            bind_layout,
            pipeline_layout,
            cache: Mutex::new(HashMap::new()),
            device_seconds: 0.0,
        })
    }

    pub fn context(&self) -> &GpuContext {
        &self.ctx
    }

    /// The pipelines of a specialization, built on first use.
    pub fn pipelines(&self, spec: Specialization) -> Result<Arc<SearchPipelines>, GpuError> {
        if let Some(p) = self.cache.lock().ok().and_then(|c| c.get(&spec).cloned()) {
            return Ok(p);
        }
        let constants = spec.constants();
        let build = |entry: &str| {
            self.ctx.scoped(&format!("pipeline {entry}"), || {
                self.ctx
                    .device
                    .create_compute_pipeline(&wgpu::ComputePipelineDescriptor {
                        label: Some(entry),
                        layout: Some(&self.pipeline_layout),
                        module: &self.module,
                        entry_point: Some(entry),
                        compilation_options: wgpu::PipelineCompilationOptions {
                            constants: &constants,
                            zero_initialize_workgroup_memory: false,
                        },
                        cache: None,
                    })
            })
        };
        let p = Arc::new(SearchPipelines {
            index_table: build("index_table")?,
            shape_table: build("shape_table")?,
            search: build("search")?,
        });
        if let Ok(mut c) = self.cache.lock() {
            c.insert(spec, p.clone());
        }
        Ok(p)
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

    fn storage(&self, label: &str, bytes: u64) -> Result<wgpu::Buffer, GpuError> {
        self.ctx.scoped(label, || {
            self.ctx.device.create_buffer(&wgpu::BufferDescriptor {
                label: Some(label),
                size: bytes.max(16),
                usage: wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_SRC,
                mapped_at_creation: false,
            })
        })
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
        let count = plan.candidates();
        let spec = Specialization::new(problem, plan, write_all);
        let pipelines = self.pipelines(spec)?;
        let pipeline_s = start.elapsed().as_secs_f64();

        let dev = &self.ctx.device;
        let gpu_points: Vec<GpuPoint> = problem
            .points
            .iter()
            .map(|p| GpuPoint::new(p, problem.spec.convention))
            .collect();
        let fit: Vec<[f32; 2]> = problem
            .points
            .iter()
            .map(|p| [p.ln_x as f32, problem.ln_diffuse_base(p) as f32])
            .collect();
        let n_index = plan.group_size(crate::search::sequence::GROUP_INDEX) as u64;
        let n_shape = plan.group_size(crate::search::sequence::GROUP_SHAPE) as u64;
        // Every size is checked before anything is allocated: a scene or a candidate count too
        // big for this device is one clear error.
        let groups = count.div_ceil(WORKGROUP);
        let best_bytes = groups * std::mem::size_of::<GpuBest>() as u64;
        let scored_bytes = if write_all {
            count * std::mem::size_of::<GpuBest>() as u64
        } else {
            16
        };
        let sizes = [
            (
                np * std::mem::size_of::<GpuPoint>() as u64,
                format!("{np} points"),
            ),
            (n_index * np * 4, "the index table".to_string()),
            (n_shape * np * 4, "the shape table".to_string()),
            (best_bytes, "the per-group results".to_string()),
            (scored_bytes, "every candidate's result".to_string()),
        ];
        let max = self.ctx.limits.max_storage_buffer_binding_size;
        if let Some((bytes, what)) = sizes.iter().find(|(b, _)| *b > max) {
            return Err(GpuError::TooBig(format!(
                "{what} need {bytes} bytes, the device allows {max} per buffer (use fewer candidates or points)"
            )));
        }
        let points_buf = self.ctx.scoped("points buffer", || {
            self.ctx.init_buffer(
                "points",
                bytemuck::cast_slice(&gpu_points),
                wgpu::BufferUsages::STORAGE,
            )
        })?;
        let fit_buf = self.ctx.scoped("fit buffer", || {
            self.ctx.init_buffer(
                "fit",
                bytemuck::cast_slice(&fit),
                wgpu::BufferUsages::STORAGE,
            )
        })?;
        let t_index = self.storage("t_index", n_index * np * 4)?;
        let t_shape = self.storage("t_shape", n_shape * np * 4)?;
        let best_buf = self.storage("best", best_bytes)?;
        let scored_buf = self.storage("scored", scored_bytes)?;

        let mut base_config = GpuConfig {
            n_points: np as u32,
            base: 0,
            count: count as u32,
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
            base_config.map_a[p] = a as f32;
            base_config.map_b[p] = b as f32;
            if plan.param_bits[p] > 0 {
                let (g, d) = crate::search::plan::group_of(p);
                base_config.sampled[0] |= 1 << (2 * g + d);
            }
        }
        let bind = |config: &GpuConfig| {
            let ubuf = self.ctx.init_buffer(
                "config",
                bytemuck::bytes_of(config),
                wgpu::BufferUsages::STORAGE,
            );
            let buffers = [
                (BINDING_CONFIG, &ubuf),
                (BINDING_POINTS, &points_buf),
                (BINDING_FIT, &fit_buf),
                (BINDING_T_INDEX, &t_index),
                (BINDING_T_SHAPE, &t_shape),
                (BINDING_BEST, &best_buf),
                (BINDING_SCORED, &scored_buf),
            ];
            let entries: Vec<wgpu::BindGroupEntry> = buffers
                .iter()
                .map(|(b, buf)| wgpu::BindGroupEntry {
                    binding: *b,
                    resource: buf.as_entire_binding(),
                })
                .collect();
            dev.create_bind_group(&wgpu::BindGroupDescriptor {
                label: Some("search"),
                layout: &self.bind_layout,
                entries: &entries,
            })
        };
        let dispatch = |pipeline: &wgpu::ComputePipeline, config: GpuConfig, grid: (u32, u32)| {
            self.ctx.scoped("dispatch", || {
                let group = bind(&config);
                let mut enc = dev.create_command_encoder(&Default::default());
                {
                    let mut pass = enc.begin_compute_pass(&Default::default());
                    pass.set_pipeline(pipeline);
                    pass.set_bind_group(0, &group, &[]);
                    pass.dispatch_workgroups(grid.0, grid.1, 1);
                }
                self.ctx.queue.submit([enc.finish()]);
            })
        };

        let t_dispatch = Instant::now();
        for (pipeline, rows) in [
            (&pipelines.index_table, n_index),
            (&pipelines.shape_table, n_shape),
        ] {
            let grid = self.ctx.grid((rows * np).div_ceil(WORKGROUP));
            dispatch(
                pipeline,
                GpuConfig {
                    wg_x: grid.0,
                    ..base_config
                },
                grid,
            )?;
        }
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
            dispatch(&pipelines.search, config, grid)?;
            self.ctx.wait("search dispatch")?;
            base += n;
            chunk_ends.push((start.elapsed().as_secs_f64(), base));
        }
        let dispatch_s = t_dispatch.elapsed().as_secs_f64();

        let t_read = Instant::now();
        let raw_best: Vec<GpuBest> = self.read(&best_buf, best_bytes)?;
        let all = if write_all {
            let d: Vec<GpuBest> = self.read(&scored_buf, scored_bytes)?;
            Some(d.iter().map(GpuBest::scored).collect())
        } else {
            None
        };
        let readback_s = t_read.elapsed().as_secs_f64();
        let bests: Vec<Scored> = raw_best.iter().map(GpuBest::scored).collect();
        let mut trace = Vec::with_capacity(chunk_ends.len());
        let mut best = f64::INFINITY;
        let mut done = 0usize;
        for (t, end) in chunk_ends {
            let upto = end.div_ceil(WORKGROUP) as usize;
            best = bests[done..upto]
                .iter()
                .map(|b| b.delta)
                .fold(best, f64::min);
            done = upto;
            trace.push((t, best));
        }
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

    /// Copies a storage buffer to the host.
    fn read<T: bytemuck::Pod>(&self, buf: &wgpu::Buffer, bytes: u64) -> Result<Vec<T>, GpuError> {
        let dev = &self.ctx.device;
        let staging = self.ctx.scoped("staging buffer", || {
            dev.create_buffer(&wgpu::BufferDescriptor {
                label: Some("staging"),
                size: bytes,
                usage: wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
                mapped_at_creation: false,
            })
        })?;
        self.ctx.scoped("readback copy", || {
            let mut enc = dev.create_command_encoder(&Default::default());
            enc.copy_buffer_to_buffer(buf, 0, &staging, 0, bytes);
            self.ctx.queue.submit([enc.finish()]);
        })?;
        let mut out = Vec::new();
        self.ctx.read_mapped(&staging, bytes, &mut out)?;
        Ok(out)
    }
}
