//! GPU infrastructure, free of the domain: the context (device, error scopes, buffers,
//! readback), WGSL shader sources and one kernel helper. The search (`search::gpu`) and the
//! model evaluator (`model::gpu`) build their kernels on it.

pub mod context;
pub(crate) mod kernel;
pub mod shaders;

pub use context::{AdapterPolicy, GpuContext, GpuError};
pub use kernel::{BindingTable, Kernel, Specialization, WORKGROUP_SIZE};
