//! Which engine advances the particles, and what each can run.

use crate::config::{ConfigError, ProtocolKind};
use crate::error::RunError;

#[cfg(feature = "gpu")]
pub use spherocyl_gpu::Precision;

/// Which engine advances the particles. Not part of the physics, so not a configuration key:
/// results agree between backends within rounding (docs/gpu.md).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Backend {
    /// The core's rayon-parallel CPU engine.
    #[default]
    Cpu,
    /// The wgpu compute-shader engine, in the given precision (shear at fixed volume only).
    #[cfg(feature = "gpu")]
    Gpu(Precision),
}

impl Backend {
    /// Parses `"cpu"` or `"gpu"` with a precision `"f64"` or `"f32"` (checked, then ignored,
    /// for the CPU). A build without the `gpu` feature refuses `"gpu"`.
    pub fn parse(name: &str, precision: &str) -> Result<Backend, ConfigError> {
        let bad = |field: &str, value: &str, allowed: &str| ConfigError::Parse {
            origin: field.to_string(),
            message: format!("{value:?}: allowed: {allowed}"),
        };
        if !matches!(precision, "f64" | "f32") {
            return Err(bad("precision", precision, "\"f64\", \"f32\""));
        }
        match name {
            "cpu" => Ok(Backend::Cpu),
            #[cfg(feature = "gpu")]
            "gpu" => Ok(Backend::Gpu(if precision == "f32" {
                Precision::F32
            } else {
                Precision::F64
            })),
            #[cfg(not(feature = "gpu"))]
            "gpu" => Err(bad(
                "backend",
                name,
                "\"cpu\" (this build has no GPU backend: build with the `gpu` feature)",
            )),
            _ => Err(bad("backend", name, "\"cpu\", \"gpu\"")),
        }
    }

    /// Name as written to the results: `cpu`, `gpu-f64`, `gpu-f32`.
    pub fn name(&self) -> String {
        match self {
            Backend::Cpu => "cpu".into(),
            #[cfg(feature = "gpu")]
            Backend::Gpu(p) => format!("gpu-{}", p.name()),
        }
    }

    /// Whether this backend runs `protocol`: the GPU backend keeps the box fixed, so it runs
    /// steady shear only. The one place where that rule is checked.
    pub fn check(&self, protocol: ProtocolKind) -> Result<(), RunError> {
        let _ = protocol;
        match self {
            Backend::Cpu => Ok(()),
            #[cfg(feature = "gpu")]
            Backend::Gpu(_) if protocol == ProtocolKind::Shear => Ok(()),
            #[cfg(feature = "gpu")]
            Backend::Gpu(_) => Err(RunError::Unsupported { protocol }),
        }
    }
}

/// Opens the GPU device for `precision`.
#[cfg(feature = "gpu")]
pub fn gpu_context(precision: Precision) -> Result<std::sync::Arc<spherocyl_gpu::GpuContext>, RunError> {
    Ok(std::sync::Arc::new(spherocyl_gpu::GpuContext::new(
        &spherocyl_gpu::ContextOptions {
            precision,
            ..Default::default()
        },
    )?))
}
