//! Rust mirrors of the structs, binding numbers and override ids of `shaders/search.wgsl`
//! (Config, Best, bindings); `tests/gpu_layout.rs` checks them against naga.

use bytemuck::{Pod, Zeroable};

use crate::gpu::kernel::BindingTable;

/// Binding of `Config` (`GpuConfig`), a read-only storage buffer refilled per dispatch.
pub const BINDING_CONFIG: u32 = 0;
/// Binding of the points (one `GpuPoint` each), read-only.
pub const BINDING_POINTS: u32 = 1;
/// Binding of (ln x, ln(c_d / pi)) per point as f32 pairs, read-only.
pub const BINDING_FIT: u32 = 2;
/// Binding of the index table, row-major (T_index[j * n_points + p]), written by the
/// `index_table` entry point.
pub const BINDING_T_INDEX: u32 = 3;
/// Binding of the shape table, point-major (T_shape[p * n_shape + m]), written by the
/// `shape_table` entry point.
pub const BINDING_T_SHAPE: u32 = 4;
/// Binding of the best candidate of each workgroup (`GpuBest`), written by `search`.
pub const BINDING_BEST: u32 = 5;
/// Binding of every candidate's result (`GpuBest`), written only with `OVERRIDE_WRITE_ALL`.
pub const BINDING_SCORED: u32 = 6;

/// Override ids of `shaders/search.wgsl`.
pub const OVERRIDE_CHANNEL: &str = "0";
/// Model code (`ModelKind::code`: 0 rr, 1 classic, 2 priest-germer).
pub const OVERRIDE_MODEL: &str = "1";
/// Channel convention code (`Convention::code`: 0 thesis, 1 mueller).
pub const OVERRIDE_CONVENTION: &str = "2";
/// Whether the model has its diffuse term (false when rho_d is fixed at 0).
pub const OVERRIDE_HAS_DIFFUSE: &str = "3";
/// Whether `search` also writes every candidate's result (`BINDING_SCORED`).
pub const OVERRIDE_WRITE_ALL: &str = "4";
/// `ParamMap::code` of each internal parameter, 2 bits each (parameter p at bit 2 p).
pub const OVERRIDE_MAP_CODES: &str = "5";

/// Per-dispatch configuration (a read-only storage buffer, see `BindingTable`).
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, Pod, Zeroable)]
pub struct GpuConfig {
    /// Number of points in the scene.
    pub n_points: u32,
    /// First candidate of this dispatch (a multiple of the workgroup size; 0 for the tables).
    pub base: u32,
    /// Candidates in the whole search (`SearchPlan::candidates`).
    pub count: u32,
    /// The plan's 32-bit seed of the scrambled sequences (`SearchPlan::seed`).
    pub seed: u32,
    /// log2 of the number of shape samples (`SearchPlan::group_bits[1]`).
    pub bits_shape: u32,
    /// log2 of the number of index samples (`SearchPlan::group_bits[2]`).
    pub bits_index: u32,
    /// Workgroups per row of the 2-D dispatch grid, to form the linear workgroup id.
    pub wg_x: u32,
    /// Padding (0) that puts `sampled` on the 16-byte boundary WGSL's vec4 needs.
    pub pad0: u32,
    /// Element 0: bit 2 g + d set when dimension d of group g is sampled (`plan::group_of`);
    /// the others 0.
    pub sampled: [u32; 4],
    /// `ParamMap::coefficients` a of [rho_d, rho_s, s, q, n - 1, kappa]; the last two unused.
    pub map_a: [f32; 8],
    /// `ParamMap::coefficients` b of [rho_d, rho_s, s, q, n - 1, kappa]; the last two unused.
    pub map_b: [f32; 8],
}

/// A scored candidate: the best of one workgroup, or any candidate (WRITE_ALL).
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, Pod, Zeroable)]
pub struct GpuBest {
    /// delta at the solved scale (+inf when the model is not finite and positive somewhere).
    pub delta: f32,
    /// The candidate's index.
    pub index: u32,
    /// The solved diffuse scale rho_d.
    pub rho_d: f32,
    /// The solved specular scale rho_s.
    pub rho_s: f32,
}

impl GpuBest {
    /// The same result in f64, as the CPU twin reports it.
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
