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
    /// Another process runs this run file.
    #[error(transparent)]
    Lock(#[from] crate::lock::LockError),
    /// The run file holds a run that this one would destroy.
    #[error("{path} holds {what}; {advice}")]
    Exists {
        /// The run file.
        path: std::path::PathBuf,
        /// What it holds.
        what: String,
        /// What to do.
        advice: String,
    },
    /// Stopped by an interrupt before the run took its first sample.
    #[error("interrupted {during}, before the first sample (`spherocyl resume` starts the run over where its file exists)")]
    Interrupted {
        /// What was interrupted.
        during: &'static str,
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
        matches!(
            self,
            RunError::Config(_) | RunError::Unsupported { .. } | RunError::Exists { .. }
        )
            || matches!(self, RunError::Core(e) if e.is_input_error())
    }
}
