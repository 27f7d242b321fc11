//! Errors of runs: one enum for everything that stops a run, with the typed errors of each
//! layer inside it.

use crate::config::{ConfigError, ProtocolKind};
use crate::io::IoError;

/// Everything that stops a run.
#[derive(Debug, thiserror::Error)]
pub enum RunError {
    /// Bad configuration.
    #[error(transparent)]
    Config(#[from] ConfigError),
    /// The engine refused or the state blew up.
    #[error(transparent)]
    Core(#[from] spherocyl_core::Error),
    /// A file could not be read or written.
    #[error(transparent)]
    Io(#[from] IoError),
    /// The chosen backend does not run this protocol.
    #[error(
        "the `{}` protocol changes the box and runs on the CPU backend; the GPU backend runs `shear`",
        protocol.name()
    )]
    Unsupported {
        /// The protocol asked for.
        protocol: ProtocolKind,
    },
    /// The GPU backend failed (no adapter, a device limit, a blown-up system).
    #[cfg(feature = "gpu")]
    #[error(transparent)]
    Gpu(#[from] spherocyl_gpu::GpuError),
}

impl RunError {
    /// Whether the input was at fault (a configuration, a backend that cannot run the
    /// protocol), rather than the run.
    pub fn is_input_error(&self) -> bool {
        matches!(self, RunError::Config(_) | RunError::Unsupported { .. })
            || matches!(self, RunError::Core(e) if e.is_input_error())
    }
}
