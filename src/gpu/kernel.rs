//! One compute kernel: a shader module, its bind group layout from a binding table, pipelines
//! cached by specialization and entry point, and bind groups from (binding, buffer) pairs.
//! The search and the model evaluator are both built on it; what their buffers hold is theirs.

use std::collections::HashMap;
use std::hash::Hash;
use std::sync::{Arc, Mutex};

use super::context::{GpuContext, GpuError};

/// Workgroup size of every entry point of the search and evaluation shaders (their `WG` and
/// `EVAL_WG`; `tests/gpu_layout.rs` reads both through naga).
pub const WORKGROUP_SIZE: u32 = 64;

/// The values of a shader's override constants that one pipeline is compiled for.
pub trait Specialization: Copy + Eq + Hash {
    /// (override id, value) pairs, as wgpu's `PipelineCompilationOptions::constants` takes them.
    fn constants(&self) -> Vec<(&'static str, f64)>;
}

/// The bind group of a kernel as data: a read-only config buffer, then storage buffers as
/// (binding, writable), shared by the layout builder and the layout test.
#[derive(Clone, Copy, Debug)]
pub struct BindingTable {
    /// Binding number of the config buffer.
    pub config: u32,
    /// Size of the config struct in bytes, the binding's minimum size.
    pub config_size: u64,
    /// The storage buffers as (binding, writable by the shader), with no minimum size.
    pub storage: &'static [(u32, bool)],
}

impl BindingTable {
    /// The layout entries. The config is a read-only storage buffer, not a uniform one:
    /// lavapipe inlines uniform values into the shader it compiles, so every new config
    /// recompiled the pipeline (docs/TUNING.md); on real GPUs the two cost the same here.
    pub fn entries(&self) -> Vec<wgpu::BindGroupLayoutEntry> {
        let mut entries = vec![layout_entry(self.config, true, self.config_size)];
        entries.extend(self.storage.iter().map(|&(b, w)| layout_entry(b, !w, 0)));
        entries
    }
}

/// A compute-stage buffer binding; `min` 0 for no minimum size.
fn layout_entry(binding: u32, read_only: bool, min: u64) -> wgpu::BindGroupLayoutEntry {
    wgpu::BindGroupLayoutEntry {
        binding,
        visibility: wgpu::ShaderStages::COMPUTE,
        ty: wgpu::BindingType::Buffer {
            ty: wgpu::BufferBindingType::Storage { read_only },
            has_dynamic_offset: false,
            min_binding_size: wgpu::BufferSize::new(min),
        },
        count: None,
    }
}

/// A shader module with its layouts and its pipelines, built on first use per
/// (specialization, entry point).
pub struct Kernel<S> {
    name: &'static str,
    module: wgpu::ShaderModule,
    bind_layout: wgpu::BindGroupLayout,
    pipeline_layout: wgpu::PipelineLayout,
    cache: Mutex<HashMap<(S, &'static str), Arc<wgpu::ComputePipeline>>>,
}

impl<S: Specialization> Kernel<S> {
    /// Builds the module of `source` and the layouts of `table` on `ctx`.
    pub fn new(
        ctx: &GpuContext,
        name: &'static str,
        source: String,
        table: &BindingTable,
    ) -> Result<Self, GpuError> {
        let module = ctx.shader_module(name, source)?;
        let (bind_layout, pipeline_layout) = ctx.layouts(name, &table.entries())?;
        Ok(Self {
            name,
            module,
            bind_layout,
            pipeline_layout,
            cache: Mutex::new(HashMap::new()),
        })
    }

    /// The pipeline of `entry` specialized to `spec`, built on first use.
    pub fn pipeline(
        &self,
        ctx: &GpuContext,
        spec: S,
        entry: &'static str,
    ) -> Result<Arc<wgpu::ComputePipeline>, GpuError> {
        let key = (spec, entry);
        if let Some(p) = self.cache.lock().ok().and_then(|c| c.get(&key).cloned()) {
            return Ok(p);
        }
        let constants = spec.constants();
        let pipeline = ctx.scoped(&format!("pipeline {entry}"), || {
            ctx.device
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
        })?;
        let pipeline = Arc::new(pipeline);
        if let Ok(mut c) = self.cache.lock() {
            c.insert(key, pipeline.clone());
        }
        Ok(pipeline)
    }

    /// The bind group of (binding, buffer) pairs, whole buffers bound.
    pub fn bind_group(
        &self,
        ctx: &GpuContext,
        buffers: &[(u32, &wgpu::Buffer)],
    ) -> Result<wgpu::BindGroup, GpuError> {
        let entries: Vec<wgpu::BindGroupEntry> = buffers
            .iter()
            .map(|(b, buf)| wgpu::BindGroupEntry {
                binding: *b,
                resource: buf.as_entire_binding(),
            })
            .collect();
        ctx.scoped(&format!("{} bind group", self.name), || {
            ctx.device.create_bind_group(&wgpu::BindGroupDescriptor {
                label: Some(self.name),
                layout: &self.bind_layout,
                entries: &entries,
            })
        })
    }
}

/// Records one dispatch of `pipeline` over a `grid` of workgroups into `enc`.
pub fn record_dispatch(
    enc: &mut wgpu::CommandEncoder,
    pipeline: &wgpu::ComputePipeline,
    group: &wgpu::BindGroup,
    grid: (u32, u32),
) {
    let mut pass = enc.begin_compute_pass(&Default::default());
    pass.set_pipeline(pipeline);
    pass.set_bind_group(0, group, &[]);
    pass.dispatch_workgroups(grid.0, grid.1, 1);
}
