//! Errors of the GPU backend.

use thiserror::Error;

/// Everything that can go wrong on the GPU path.
#[derive(Debug, Error)]
pub enum GpuError {
    /// No adapter matched (no Vulkan driver, or none with what was asked for).
    #[error(
        "no usable GPU adapter: looked for {looked_for}; found {found}. Install a Vulkan driver (NVIDIA's, or Mesa's lavapipe: `apt-get install mesa-vulkan-drivers`) or use the CPU backend"
    )]
    NoAdapter {
        /// What was asked for.
        looked_for: String,
        /// The adapters seen, or "none".
        found: String,
    },
    /// The device could not be created or a limit is too low.
    #[error("GPU device {adapter}: {reason}")]
    Device {
        /// Adapter name.
        adapter: String,
        /// What failed.
        reason: String,
    },
    /// A WGSL module failed validation or a pipeline could not be made.
    #[error("shader `{entry}`: {message}")]
    Shader {
        /// Entry point or module.
        entry: String,
        /// Validation message.
        message: String,
    },
    /// An input is out of range.
    #[error("`{field}` = {value}: {allowed}")]
    Invalid {
        /// Field name.
        field: String,
        /// Its value.
        value: String,
        /// The allowed range.
        allowed: String,
    },
    /// An ensemble too large for the device: a buffer that cannot be split is larger than a
    /// storage binding may be, a kernel binds more storage buffers (parts of split buffers
    /// included) than a stage may, a dispatch needs more workgroups than the device allows,
    /// the rows need more workgroup memory, or an index would pass u32.
    #[error(
        "an ensemble of {particles} particles is too large for this device: {what} needs {needed}, the device allows {limit}; {}",
        advice(.what, *.max_particles)
    )]
    TooLarge {
        /// Particles of the ensemble.
        particles: usize,
        /// What exceeds its limit.
        what: DeviceLimit,
        /// What it needs (bytes or workgroups).
        needed: u64,
        /// What the device allows.
        limit: u64,
        /// Particles one ensemble can hold at this precision and row capacity
        /// ([`crate::GpuEnsemble::max_particles`]).
        max_particles: usize,
    },
    /// A neighbour row outgrew its capacity: the run since the last check is void.
    #[error(
        "system {system}: a neighbour row needs {needed} slots, the capacity is {capacity}; continue from the last checkpoint with a larger row capacity (`resume --backend gpu --row-capacity N` on the command line, `row_capacity=` in Python)"
    )]
    RowOverflow {
        /// System index.
        system: usize,
        /// Slots needed.
        needed: u32,
        /// Slots available (upper and lower rows).
        capacity: u32,
    },
    /// A system blew up.
    #[error("system {system}: unstable at step {step}: {reason}")]
    Unstable {
        /// System index.
        system: usize,
        /// Step (of that system) at which it was seen.
        step: u64,
        /// What was seen.
        reason: String,
    },
    /// Reading results back failed.
    #[error("reading GPU results back: {0}")]
    Readback(String),
    /// The core refused a state or parameters.
    #[error(transparent)]
    Core(#[from] spherocyl_core::Error),
}

/// A device limit that an ensemble can exceed.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum DeviceLimit {
    /// The bytes of one storage binding, exceeded by the named buffer.
    BindingBytes {
        /// WGSL name of the buffer.
        buffer: &'static str,
    },
    /// The workgroups of one dispatch, exceeded by the named kernel.
    Workgroups {
        /// Entry point.
        kernel: &'static str,
    },
    /// The workgroup memory of the named kernel (the rows it sorts there).
    WorkgroupStorage {
        /// Entry point.
        kernel: &'static str,
    },
    /// The storage buffers one kernel may bind, exceeded by the named kernel.
    StorageBuffers {
        /// Entry point.
        kernel: &'static str,
    },
    /// The elements a u32 index reaches, exceeded by the named buffer.
    Elements {
        /// WGSL name of the buffer.
        buffer: &'static str,
    },
}

impl std::fmt::Display for DeviceLimit {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            DeviceLimit::BindingBytes { buffer } => write!(f, "the buffer `{buffer}` (bytes in one storage binding)"),
            DeviceLimit::Workgroups { kernel } => write!(f, "the kernel `{kernel}` (workgroups in one dispatch)"),
            DeviceLimit::WorkgroupStorage { kernel } => {
                write!(f, "the kernel `{kernel}` (bytes of workgroup memory for its rows)")
            }
            DeviceLimit::StorageBuffers { kernel } => write!(f, "the kernel `{kernel}` (storage buffers it binds)"),
            DeviceLimit::Elements { buffer } => write!(f, "the buffer `{buffer}` (elements a u32 index reaches)"),
        }
    }
}

fn advice(what: &DeviceLimit, max_particles: usize) -> String {
    let fit = format!(
        "at most {max_particles} particles fit in one ensemble at this precision and row capacity: split it into smaller ensembles"
    );
    match what {
        DeviceLimit::BindingBytes { .. } | DeviceLimit::StorageBuffers { .. } => {
            fit + ", or use f32 or a smaller row capacity"
        }
        DeviceLimit::WorkgroupStorage { .. } if max_particles == 0 => {
            "the rows are too long for this device: use a smaller row capacity".into()
        }
        DeviceLimit::WorkgroupStorage { .. } => fit + ", or use a smaller row capacity",
        DeviceLimit::Workgroups { .. } | DeviceLimit::Elements { .. } => fit,
    }
}

/// Result of the GPU backend.
pub type Result<T> = std::result::Result<T, GpuError>;

impl GpuError {
    pub(crate) fn invalid(
        field: impl Into<String>,
        value: impl std::fmt::Display,
        allowed: impl Into<String>,
    ) -> Self {
        GpuError::Invalid {
            field: field.into(),
            value: value.to_string(),
            allowed: allowed.into(),
        }
    }
}
