//! One device for the window and the search: eframe opens the wgpu device with the storage
//! limits the search needs (those `GpuContext::new` asks for), and the Fit button's search runs
//! on that device (`GpuContext::from_device`), so a run opens no second device.

use std::sync::Arc;

use eframe::egui_wgpu::{self, WgpuSetup};

use crate::gpu::{GpuContext, GpuError};
use crate::search::GpuSearcher;

/// The device eframe opens: egui's own request (default limits, 8192 px textures) raised to the
/// adapter's storage limits where the search needs more. A GL adapter keeps egui's WebGL2
/// limits (it has no compute shaders for the search).
pub fn device_descriptor(adapter: &wgpu::Adapter) -> wgpu::DeviceDescriptor<'static> {
    let info = adapter.get_info();
    let supported = adapter.limits();
    let base = if info.backend == wgpu::Backend::Gl {
        wgpu::Limits::downlevel_webgl2_defaults()
    } else {
        wgpu::Limits {
            max_storage_buffer_binding_size: supported.max_storage_buffer_binding_size,
            max_buffer_size: supported.max_buffer_size,
            max_compute_workgroups_per_dimension: supported.max_compute_workgroups_per_dimension,
            ..wgpu::Limits::default()
        }
    };
    wgpu::DeviceDescriptor {
        label: Some("rrfit viewer"),
        required_limits: wgpu::Limits {
            max_texture_dimension_2d: 8192.min(supported.max_texture_dimension_2d),
            ..base
        },
        ..Default::default()
    }
}

/// Makes a wgpu setup open its device with [`device_descriptor`].
pub fn with_search_limits(setup: &mut WgpuSetup) {
    if let WgpuSetup::CreateNew(create) = setup {
        create.device_descriptor = Arc::new(device_descriptor);
    }
}

/// The search on the window's device. Fails on an adapter without compute shaders (GL) or
/// where the search's shaders do not build there; the Fit button then opens its own device.
pub fn shared_searcher(rs: &egui_wgpu::RenderState) -> Result<GpuSearcher, GpuError> {
    let info = rs.adapter.get_info();
    if info.backend == wgpu::Backend::Gl {
        return Err(GpuError::Device {
            adapter: info.name,
            message: "the GL backend has no compute shaders for the search".into(),
        });
    }
    let ctx = GpuContext::from_device(rs.device.clone(), rs.queue.clone(), info);
    GpuSearcher::with_context(ctx)
}
