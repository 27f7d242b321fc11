//! The wgpu instance, adapter and device, and the precision they allow.

use crate::error::{GpuError, Result};

/// Floating-point precision of the shaders.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub enum Precision {
    /// f64 everywhere (needs `SHADER_F64`; NVIDIA's Vulkan driver and lavapipe have it).
    #[default]
    F64,
    /// f32 everywhere, for adapters without f64 (see docs/gpu.md for its measured error).
    F32,
}

impl Precision {
    /// Bytes per real.
    pub fn bytes(self) -> usize {
        match self {
            Precision::F64 => 8,
            Precision::F32 => 4,
        }
    }

    /// Name as used on the command line and in Python (`"f64"`, `"f32"`).
    pub fn name(self) -> &'static str {
        match self {
            Precision::F64 => "f64",
            Precision::F32 => "f32",
        }
    }

    /// Parses `"f64"` or `"f32"`.
    pub fn parse(s: &str) -> Result<Self> {
        match s {
            "f64" => Ok(Precision::F64),
            "f32" => Ok(Precision::F32),
            _ => Err(GpuError::invalid("precision", s, "\"f64\" or \"f32\"")),
        }
    }
}

/// Which adapter to open.
#[derive(Debug, Clone, Default)]
pub struct ContextOptions {
    /// Only adapters whose name contains this (case-insensitive); `None` takes the first
    /// discrete GPU, else any (lavapipe included). The `SPHEROCYL_GPU_ADAPTER` environment
    /// variable sets it when `None`.
    pub adapter: Option<String>,
    /// The precision the device must support.
    pub precision: Precision,
    /// Treat one storage binding as holding at most this many bytes (below the device's own
    /// limit): to try the split of large ensembles across bindings on a small ensemble.
    pub max_binding_bytes: Option<u64>,
}

/// An open GPU device.
#[derive(Debug)]
pub struct GpuContext {
    pub(crate) device: wgpu::Device,
    pub(crate) queue: wgpu::Queue,
    info: wgpu::AdapterInfo,
    f64: bool,
    binding_cap: Option<u64>,
    timestamps: bool,
}

impl GpuContext {
    /// Opens a Vulkan adapter and a device with what `options` needs. Fails at once, naming
    /// what it looked for and what it found, when there is none.
    pub fn new(options: &ContextOptions) -> Result<Self> {
        pollster::block_on(Self::open(options))
    }

    async fn open(options: &ContextOptions) -> Result<Self> {
        let mut desc = wgpu::InstanceDescriptor::new_without_display_handle();
        desc.backends = wgpu::Backends::VULKAN;
        let instance = wgpu::Instance::new(desc);
        let adapters = instance.enumerate_adapters(wgpu::Backends::VULKAN).await;
        let filter = options
            .adapter
            .clone()
            .or_else(|| std::env::var("SPHEROCYL_GPU_ADAPTER").ok())
            .map(|s| s.to_lowercase());
        let want_f64 = options.precision == Precision::F64;
        let looked_for = format!(
            "a Vulkan adapter{}{}",
            filter
                .as_ref()
                .map(|f| format!(" named like {f:?}"))
                .unwrap_or_default(),
            if want_f64 {
                " with SHADER_F64 (use precision f32 otherwise)"
            } else {
                ""
            }
        );
        let found = if adapters.is_empty() {
            "none".to_string()
        } else {
            adapters
                .iter()
                .map(|a| {
                    let i = a.get_info();
                    format!(
                        "{} ({:?}{})",
                        i.name,
                        i.device_type,
                        if a.features().contains(wgpu::Features::SHADER_F64) {
                            ", f64"
                        } else {
                            ", no f64"
                        }
                    )
                })
                .collect::<Vec<_>>()
                .join("; ")
        };
        let mut candidates: Vec<wgpu::Adapter> = adapters
            .into_iter()
            .filter(|a| {
                let name = a.get_info().name.to_lowercase();
                filter.as_ref().is_none_or(|f| name.contains(f.as_str()))
                    && (!want_f64 || a.features().contains(wgpu::Features::SHADER_F64))
            })
            .collect();
        // Discrete GPUs first, then integrated, then software.
        candidates.sort_by_key(|a| match a.get_info().device_type {
            wgpu::DeviceType::DiscreteGpu => 0,
            wgpu::DeviceType::IntegratedGpu => 1,
            wgpu::DeviceType::VirtualGpu => 2,
            wgpu::DeviceType::Other => 3,
            wgpu::DeviceType::Cpu => 4,
        });
        let Some(adapter) = candidates.into_iter().next() else {
            return Err(GpuError::NoAdapter { looked_for, found });
        };
        let info = adapter.get_info();
        let have = adapter.limits();
        // What the device allows: each ensemble checks its buffers, bindings per kernel,
        // workgroups and workgroup memory against these (`GpuError::TooLarge`).
        let limits = wgpu::Limits {
            max_storage_buffers_per_shader_stage: have.max_storage_buffers_per_shader_stage,
            max_buffers_and_acceleration_structures_per_shader_stage: have
                .max_buffers_and_acceleration_structures_per_shader_stage,
            max_storage_buffer_binding_size: have.max_storage_buffer_binding_size,
            max_buffer_size: have.max_buffer_size,
            max_compute_workgroups_per_dimension: have.max_compute_workgroups_per_dimension,
            max_compute_workgroup_storage_size: have.max_compute_workgroup_storage_size,
            ..Default::default()
        };
        let mut features = if want_f64 {
            wgpu::Features::SHADER_F64
        } else {
            wgpu::Features::empty()
        };
        // Timestamps of kernels, where the adapter offers them (GpuEnsemble::profile_step).
        let timestamps = adapter.features().contains(wgpu::Features::TIMESTAMP_QUERY);
        if timestamps {
            features |= wgpu::Features::TIMESTAMP_QUERY;
        }
        let (device, queue) = adapter
            .request_device(&wgpu::DeviceDescriptor {
                label: Some("spherocyl"),
                required_features: features,
                required_limits: limits,
                experimental_features: wgpu::ExperimentalFeatures::disabled(),
                memory_hints: wgpu::MemoryHints::Performance,
                trace: wgpu::Trace::Off,
            })
            .await
            .map_err(|e| GpuError::Device {
                adapter: info.name.clone(),
                reason: e.to_string(),
            })?;
        Ok(GpuContext {
            device,
            queue,
            f64: want_f64,
            info,
            binding_cap: options.max_binding_bytes,
            timestamps,
        })
    }

    /// Adapter name, type and driver, e.g. "llvmpipe (LLVM 15.0.6, 256 bits), Cpu, Mesa 22.3.6".
    pub fn describe(&self) -> String {
        format!(
            "{} ({:?}, {} {})",
            self.info.name, self.info.device_type, self.info.driver, self.info.driver_info
        )
    }

    /// Whether kernels can be timed on this device (`TIMESTAMP_QUERY`).
    pub fn has_timestamps(&self) -> bool {
        self.timestamps
    }

    /// Whether f64 shaders are enabled on this device.
    pub fn has_f64(&self) -> bool {
        self.f64
    }

    /// Largest storage buffer binding, in bytes (the device's, or the lower one asked for in
    /// [`ContextOptions::max_binding_bytes`]).
    pub fn max_binding_bytes(&self) -> u64 {
        let own = self.device.limits().max_storage_buffer_binding_size;
        self.binding_cap.map_or(own, |cap| cap.min(own))
    }
}
