//! Rust mirrors of the structs, binding numbers and override ids of `shaders/search.wgsl`
//! (Config, Best, bindings); `tests/gpu_layout.rs` checks them against naga.

use bytemuck::{Pod, Zeroable};

use crate::gpu::kernel::BindingTable;

pub const BINDING_CONFIG: u32 = 0;
pub const BINDING_POINTS: u32 = 1;
pub const BINDING_FIT: u32 = 2;
pub const BINDING_T_INDEX: u32 = 3;
pub const BINDING_T_SHAPE: u32 = 4;
pub const BINDING_BEST: u32 = 5;
pub const BINDING_SCORED: u32 = 6;

/// Override ids of `shaders/search.wgsl`.
pub const OVERRIDE_CHANNEL: &str = "0";
pub const OVERRIDE_MODEL: &str = "1";
pub const OVERRIDE_CONVENTION: &str = "2";
pub const OVERRIDE_HAS_DIFFUSE: &str = "3";
pub const OVERRIDE_WRITE_ALL: &str = "4";
pub const OVERRIDE_MAP_CODES: &str = "5";

/// Per-dispatch configuration (a read-only storage buffer, see `BindingTable`).
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, Pod, Zeroable)]
pub struct GpuConfig {
    pub n_points: u32,
    pub base: u32,
    pub count: u32,
    pub seed: u32,
    pub bits_shape: u32,
    pub bits_index: u32,
    pub wg_x: u32,
    pub pad0: u32,
    pub sampled: [u32; 4],
    pub map_a: [f32; 8],
    pub map_b: [f32; 8],
}

/// A scored candidate: the best of one workgroup, or any candidate (WRITE_ALL).
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, Pod, Zeroable)]
pub struct GpuBest {
    pub delta: f32,
    pub index: u32,
    pub rho_d: f32,
    pub rho_s: f32,
}

impl GpuBest {
    pub fn scored(&self) -> crate::search::Scored {
        crate::search::Scored {
            delta: self.delta as f64,
            index: self.index as u64,
            rho_d: self.rho_d as f64,
            rho_s: self.rho_s as f64,
        }
    }
}

/// The storage bindings and whether the shader writes them, in binding order: bind layouts as
/// data, shared by the layout builder and the layout test.
pub const STORAGE_BINDINGS: [(u32, bool); 6] = [
    (BINDING_POINTS, false),
    (BINDING_FIT, false),
    (BINDING_T_INDEX, true),
    (BINDING_T_SHAPE, true),
    (BINDING_BEST, true),
    (BINDING_SCORED, true),
];

/// The search's bind group.
pub const BINDINGS: BindingTable = BindingTable {
    config: BINDING_CONFIG,
    config_size: std::mem::size_of::<GpuConfig>() as u64,
    storage: &STORAGE_BINDINGS,
};
