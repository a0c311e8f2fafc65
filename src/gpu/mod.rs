//! The GPU side: context, Rust mirrors of the WGSL structs, shader sources, the search.

pub mod context;
pub mod evaluate;
pub mod layout;
pub mod search;
pub mod shaders;

pub use context::{AdapterPolicy, GpuContext, GpuError};
pub use search::GpuSearcher;
