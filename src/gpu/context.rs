//! One GPU context per run: instance, adapter, device and queue, chosen the way wgpu's examples
//! do (`WGPU_BACKEND` picks the backends, `WGPU_ADAPTER_NAME` an adapter by name, otherwise
//! wgpu's default adapter). Errors never panic: uncaptured errors and device loss are recorded
//! and turned into `GpuError`s by the next call that checks.

use std::sync::{Arc, Mutex};

/// A GPU failure, with what the user can do about it.
#[derive(Debug, Clone, thiserror::Error)]
pub enum GpuError {
    /// No adapter could be had; the string is appended to the message as it stands (it starts
    /// with its own separator, e.g. ": ..." or " named like ...").
    #[error(
        "no GPU adapter found{0} (install a Vulkan driver, e.g. Debian's mesa-vulkan-drivers, or use --backend cpu)"
    )]
    NoAdapter(String),
    /// The adapter was found, but opening a device on it (with the limits asked for) failed.
    #[error("cannot open the GPU device {adapter}: {message} (try --backend cpu)")]
    Device {
        /// The adapter's name, as wgpu reports it.
        adapter: String,
        /// wgpu's reason.
        message: String,
    },
    /// A validation error caught by an error scope, or an uncaptured error recorded on the
    /// device.
    #[error(
        "GPU validation error in {what}: {message} (this is a bug in rrfit; --backend cpu avoids it)"
    )]
    Validation {
        /// The operation that was checked, e.g. "readback copy" or "staging buffer".
        what: String,
        /// wgpu's error text.
        message: String,
    },
    /// An out-of-memory error caught by an error scope.
    #[error(
        "GPU out of memory in {what} (use fewer candidates, a smaller scene, or --backend cpu)"
    )]
    OutOfMemory {
        /// The operation that ran out of memory.
        what: String,
    },
    /// The device was lost (recorded by its callback) or a poll of it failed; the string says why.
    #[error("GPU device lost: {0} (try again, or use --backend cpu)")]
    DeviceLost(String),
    /// A buffer the work needs exceeds the device's per-buffer limit, or the scene has no
    /// points; the string says which.
    #[error("the scene is too big for this GPU: {0} (or use --backend cpu)")]
    TooBig(String),
    /// Mapping a staging buffer for reading failed; the string is wgpu's reason.
    #[error("GPU readback failed: {0} (try --backend cpu)")]
    Readback(String),
    /// [`AdapterPolicy::Hardware`] refused a software renderer; the string is its name and
    /// backend.
    #[error(
        "the GPU adapter {0} is a software renderer, slower than the CPU twin (--backend gpu uses it all the same)"
    )]
    SoftwareAdapter(String),
}

/// Which adapters a context may open.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum AdapterPolicy {
    /// Whatever the environment or wgpu's default picks, software renderers included.
    #[default]
    Any,
    /// Real GPUs only: a software renderer (wgpu device type `Cpu`, e.g. llvmpipe) is refused
    /// with [`GpuError::SoftwareAdapter`], because the f64 CPU twin outruns it.
    Hardware,
}

/// Whether an adapter renders in software on the CPU (llvmpipe, SwiftShader, WARP).
pub fn is_software(info: &wgpu::AdapterInfo) -> bool {
    info.device_type == wgpu::DeviceType::Cpu
}

/// The device and what is known about it.
pub struct GpuContext {
    /// The logical device everything is created on.
    pub device: wgpu::Device,
    /// The device's queue, for writes and submissions.
    pub queue: wgpu::Queue,
    /// Name, backend and device type of the adapter the device was opened on.
    pub adapter_info: wgpu::AdapterInfo,
    /// The limits the device was opened with (or, for a wrapped device, its own).
    pub limits: wgpu::Limits,
    lost: Arc<Mutex<Option<String>>>,
    uncaptured: Arc<Mutex<Vec<String>>>,
}

impl GpuContext {
    /// Opens the adapter chosen by the environment (or wgpu's default).
    pub fn new() -> Result<Self, GpuError> {
        Self::open(AdapterPolicy::Any)
    }

    /// Opens the adapter chosen by the environment (or wgpu's default) if the policy allows it;
    /// a refused adapter opens no device.
    pub fn open(policy: AdapterPolicy) -> Result<Self, GpuError> {
        pollster::block_on(Self::open_async(policy))
    }

    async fn open_async(policy: AdapterPolicy) -> Result<Self, GpuError> {
        let instance =
            wgpu::Instance::new(wgpu::InstanceDescriptor::new_without_display_handle_from_env());
        let adapter = match std::env::var("WGPU_ADAPTER_NAME") {
            Ok(wanted) if !wanted.is_empty() => {
                let wanted_lc = wanted.to_lowercase();
                let adapters = instance.enumerate_adapters(wgpu::Backends::all()).await;
                let names: Vec<String> = adapters.iter().map(|a| a.get_info().name).collect();
                adapters
                    .into_iter()
                    .find(|a| a.get_info().name.to_lowercase().contains(&wanted_lc))
                    .ok_or_else(|| {
                        GpuError::NoAdapter(format!(
                            " named like WGPU_ADAPTER_NAME={wanted} (available: {})",
                            if names.is_empty() {
                                "none".to_string()
                            } else {
                                names.join(", ")
                            }
                        ))
                    })?
            }
            _ => instance
                .request_adapter(&wgpu::RequestAdapterOptions {
                    power_preference: wgpu::PowerPreference::from_env()
                        .unwrap_or(wgpu::PowerPreference::HighPerformance),
                    ..Default::default()
                })
                .await
                .map_err(|e| GpuError::NoAdapter(format!(": {e}")))?,
        };
        let adapter_info = adapter.get_info();
        if policy == AdapterPolicy::Hardware && is_software(&adapter_info) {
            return Err(GpuError::SoftwareAdapter(format!(
                "{} ({:?})",
                adapter_info.name, adapter_info.backend
            )));
        }
        // Ask for the adapter's own storage limits: big scenes and candidate counts need them.
        let supported = adapter.limits();
        let limits = wgpu::Limits {
            max_storage_buffer_binding_size: supported.max_storage_buffer_binding_size,
            max_buffer_size: supported.max_buffer_size,
            max_compute_workgroups_per_dimension: supported.max_compute_workgroups_per_dimension,
            max_storage_buffers_per_shader_stage: 8,
            ..wgpu::Limits::downlevel_defaults()
        };
        let (device, queue) = adapter
            .request_device(&wgpu::DeviceDescriptor {
                label: Some("rrfit"),
                required_features: wgpu::Features::empty(),
                required_limits: limits.clone(),
                ..Default::default()
            })
            .await
            .map_err(|e| GpuError::Device {
                adapter: adapter_info.name.clone(),
                message: e.to_string(),
            })?;
        Ok(Self::wrap(device, queue, adapter_info, limits))
    }

    /// Wraps a device that someone else opened, e.g. the one eframe renders the viewer with, so
    /// that the search shares it. The limits are the device's own. Device loss and uncaptured
    /// errors are recorded as for [`GpuContext::new`] (this replaces wgpu's default handler,
    /// which panics, for the whole device).
    pub fn from_device(
        device: wgpu::Device,
        queue: wgpu::Queue,
        adapter_info: wgpu::AdapterInfo,
    ) -> Self {
        let limits = device.limits();
        Self::wrap(device, queue, adapter_info, limits)
    }

    /// Records device loss and uncaptured errors (instead of wgpu's default handler, which
    /// panics) for `check` to report.
    fn wrap(
        device: wgpu::Device,
        queue: wgpu::Queue,
        adapter_info: wgpu::AdapterInfo,
        limits: wgpu::Limits,
    ) -> Self {
        let lost = Arc::new(Mutex::new(None));
        let lost_cb = lost.clone();
        device.set_device_lost_callback(move |reason, message| {
            if let Ok(mut l) = lost_cb.lock() {
                *l = Some(format!("{reason:?}: {message}"));
            }
        });
        let uncaptured = Arc::new(Mutex::new(Vec::new()));
        let uncaptured_cb = uncaptured.clone();
        device.on_uncaptured_error(Arc::new(move |e: wgpu::Error| {
            if let Ok(mut u) = uncaptured_cb.lock() {
                u.push(e.to_string());
            }
        }));
        Self {
            device,
            queue,
            adapter_info,
            limits,
            lost,
            uncaptured,
        }
    }

    /// A one-line description of the adapter, e.g. "llvmpipe (LLVM 15.0.6, 256 bits) (Vulkan)".
    pub fn adapter_name(&self) -> String {
        format!(
            "{} ({:?})",
            self.adapter_info.name, self.adapter_info.backend
        )
    }

    /// Runs `f` inside validation and out-of-memory error scopes and turns what they catch, and
    /// any recorded device loss or uncaptured error, into a `GpuError`.
    pub fn scoped<T>(&self, what: &str, f: impl FnOnce() -> T) -> Result<T, GpuError> {
        let oom = self.device.push_error_scope(wgpu::ErrorFilter::OutOfMemory);
        let validation = self.device.push_error_scope(wgpu::ErrorFilter::Validation);
        let value = f();
        let validation_error = pollster::block_on(validation.pop());
        let oom_error = pollster::block_on(oom.pop());
        if let Some(e) = validation_error {
            return Err(GpuError::Validation {
                what: what.to_string(),
                message: e.to_string(),
            });
        }
        if oom_error.is_some() {
            return Err(GpuError::OutOfMemory {
                what: what.to_string(),
            });
        }
        self.check(what)?;
        Ok(value)
    }

    /// Reports a device loss or an uncaptured error recorded since the last check.
    pub fn check(&self, what: &str) -> Result<(), GpuError> {
        if let Some(reason) = self.lost.lock().ok().and_then(|l| l.clone()) {
            return Err(GpuError::DeviceLost(reason));
        }
        if let Ok(mut u) = self.uncaptured.lock()
            && let Some(first) = u.drain(..).next()
        {
            return Err(GpuError::Validation {
                what: what.to_string(),
                message: first,
            });
        }
        Ok(())
    }

    /// A buffer holding `contents` (padded to 4 bytes), written through the queue. wgpu's
    /// `create_buffer_init` panics when the device is lost (it cannot map the invalid buffer);
    /// here a lost device gives an invalid buffer and an error for the scopes and `check`.
    pub fn init_buffer(
        &self,
        label: &str,
        contents: &[u8],
        usage: wgpu::BufferUsages,
    ) -> wgpu::Buffer {
        let align = wgpu::COPY_BUFFER_ALIGNMENT as usize;
        let size = contents.len().div_ceil(align).max(1) * align;
        let buffer = self.device.create_buffer(&wgpu::BufferDescriptor {
            label: Some(label),
            size: size as u64,
            usage: usage | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        let mut padded = contents.to_vec();
        padded.resize(size, 0);
        self.queue.write_buffer(&buffer, 0, &padded);
        buffer
    }

    /// An uninitialised buffer of at least `bytes` (16 at least: wgpu refuses empty bindings),
    /// inside error scopes.
    pub fn buffer(
        &self,
        label: &str,
        bytes: u64,
        usage: wgpu::BufferUsages,
    ) -> Result<wgpu::Buffer, GpuError> {
        self.scoped(label, || {
            self.device.create_buffer(&wgpu::BufferDescriptor {
                label: Some(label),
                size: bytes.max(16),
                usage,
                mapped_at_creation: false,
            })
        })
    }

    /// Records commands with `record` and submits them, inside error scopes.
    pub fn submit(
        &self,
        what: &str,
        record: impl FnOnce(&mut wgpu::CommandEncoder),
    ) -> Result<(), GpuError> {
        self.scoped(what, || {
            let mut enc = self.device.create_command_encoder(&Default::default());
            record(&mut enc);
            self.queue.submit([enc.finish()]);
        })
    }

    /// Copies the first `bytes` of a storage buffer (COPY_SRC) to the host.
    pub fn read_buffer<T: bytemuck::Pod>(
        &self,
        buf: &wgpu::Buffer,
        bytes: u64,
    ) -> Result<Vec<T>, GpuError> {
        use wgpu::BufferUsages as U;
        let staging = self.buffer("staging buffer", bytes, U::MAP_READ | U::COPY_DST)?;
        self.submit("readback copy", |enc| {
            enc.copy_buffer_to_buffer(buf, 0, &staging, 0, bytes)
        })?;
        let mut out = Vec::new();
        self.read_mapped(&staging, bytes, &mut out)?;
        Ok(out)
    }

    /// A shader module from composed WGSL, inside error scopes.
    pub fn shader_module(
        &self,
        name: &str,
        source: String,
    ) -> Result<wgpu::ShaderModule, GpuError> {
        self.scoped(&format!("shader module {name}"), || {
            self.device
                .create_shader_module(wgpu::ShaderModuleDescriptor {
                    label: Some(name),
                    source: wgpu::ShaderSource::Wgsl(source.into()),
                })
        })
    }

    /// Splits a workgroup count into a 2-D grid within the per-dimension limit.
    pub fn grid(&self, workgroups: u64) -> (u32, u32) {
        let max = self.limits.max_compute_workgroups_per_dimension.max(1) as u64;
        let x = workgroups.clamp(1, max);
        (x as u32, workgroups.div_ceil(x) as u32)
    }

    /// A bind group layout over `entries` and the pipeline layout of that one group.
    pub fn layouts(
        &self,
        label: &str,
        entries: &[wgpu::BindGroupLayoutEntry],
    ) -> Result<(wgpu::BindGroupLayout, wgpu::PipelineLayout), GpuError> {
        self.scoped(&format!("{label} bind group layout"), || {
            let bind = self
                .device
                .create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
                    label: Some(label),
                    entries,
                });
            let pipeline = self
                .device
                .create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
                    label: Some(label),
                    bind_group_layouts: &[Some(&bind)],
                    immediate_size: 0,
                });
            (bind, pipeline)
        })
    }

    /// Maps the first `bytes` of a MAP_READ buffer whose copy was submitted, appends them to
    /// `out` and unmaps it.
    pub fn read_mapped<T: bytemuck::Pod>(
        &self,
        staging: &wgpu::Buffer,
        bytes: u64,
        out: &mut Vec<T>,
    ) -> Result<(), GpuError> {
        let (tx, rx) = std::sync::mpsc::channel();
        staging.map_async(wgpu::MapMode::Read, ..bytes, move |r| {
            let _ = tx.send(r);
        });
        self.wait("readback")?;
        match rx.recv() {
            Ok(Ok(())) => {}
            Ok(Err(e)) => return Err(GpuError::Readback(e.to_string())),
            Err(e) => return Err(GpuError::Readback(e.to_string())),
        }
        {
            let data = staging
                .get_mapped_range(..bytes)
                .map_err(|e| GpuError::Readback(e.to_string()))?;
            out.extend_from_slice(bytemuck::cast_slice::<u8, T>(&data));
        }
        staging.unmap();
        Ok(())
    }

    /// Blocks until the queue is idle.
    pub fn wait(&self, what: &str) -> Result<(), GpuError> {
        self.device
            .poll(wgpu::PollType::wait_indefinitely())
            .map_err(|e| GpuError::DeviceLost(format!("{what}: {e}")))?;
        self.check(what)
    }
}
