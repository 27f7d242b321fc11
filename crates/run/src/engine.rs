//! The engine of one run: the CPU simulation, or one system on the GPU.

use spherocyl_core::protocol::Engine;
use spherocyl_core::{SimParams, Simulation};

use crate::backend::Backend;
use crate::config::ProtocolKind;
use crate::error::RunError;

/// The engine of one run.
#[allow(clippy::large_enum_variant)] // one per run, never moved in a loop
pub enum RunEngine {
    /// The CPU simulation.
    Cpu(Simulation),
    /// One system on the device, with the adapter's description.
    #[cfg(feature = "gpu")]
    Gpu(Box<spherocyl_gpu::GpuSimulation>, String),
}

impl RunEngine {
    /// `sim` on `backend` for a run of `kind`; a GPU device is opened here (a clear error when
    /// there is none, or when the backend does not run `kind`).
    pub fn new(
        sim: Simulation,
        backend: Backend,
        kind: ProtocolKind,
        row_capacity: Option<u32>,
    ) -> Result<Self, RunError> {
        backend.check(kind)?;
        let _ = row_capacity;
        match backend {
            Backend::Cpu => Ok(RunEngine::Cpu(sim)),
            #[cfg(feature = "gpu")]
            Backend::Gpu(precision) => {
                let ctx = crate::backend::gpu_context(precision)?;
                let adapter = ctx.describe();
                let options = spherocyl_gpu::EnsembleOptions {
                    precision,
                    row_capacity,
                    ..Default::default()
                };
                let g = spherocyl_gpu::GpuSimulation::new(ctx, sim, options)?;
                Ok(RunEngine::Gpu(Box::new(g), adapter))
            }
        }
    }

    /// The engine, for the protocols.
    pub fn engine(&mut self) -> &mut dyn Engine {
        match self {
            RunEngine::Cpu(s) => s,
            #[cfg(feature = "gpu")]
            RunEngine::Gpu(g, _) => g.as_mut(),
        }
    }

    /// The CPU simulation (protocols that change the box run only there).
    pub fn cpu(&mut self) -> Option<&mut Simulation> {
        match self {
            RunEngine::Cpu(s) => Some(s),
            #[cfg(feature = "gpu")]
            RunEngine::Gpu(..) => None,
        }
    }

    /// Number of particles.
    pub fn len(&self) -> usize {
        match self {
            RunEngine::Cpu(s) => s.particle_count(),
            #[cfg(feature = "gpu")]
            RunEngine::Gpu(g, _) => g.len(),
        }
    }

    /// Whether there is no particle (never, for a prepared run).
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Steps done.
    pub fn step_count(&self) -> u64 {
        match self {
            RunEngine::Cpu(s) => s.step_count(),
            #[cfg(feature = "gpu")]
            RunEngine::Gpu(g, _) => g.step_count(),
        }
    }

    /// Accumulated strain.
    pub fn strain(&self) -> f64 {
        match self {
            RunEngine::Cpu(s) => s.strain(),
            #[cfg(feature = "gpu")]
            RunEngine::Gpu(g, _) => g.strain(),
        }
    }

    /// Volume fraction.
    pub fn volume_fraction(&self) -> f64 {
        match self {
            RunEngine::Cpu(s) => s.volume_fraction(),
            #[cfg(feature = "gpu")]
            RunEngine::Gpu(g, _) => g.volume_fraction(),
        }
    }

    /// Parameters.
    pub fn params(&self) -> SimParams {
        match self {
            RunEngine::Cpu(s) => *s.params(),
            #[cfg(feature = "gpu")]
            RunEngine::Gpu(g, _) => *Engine::params(g.as_ref()),
        }
    }

    /// Which backend and device, for the results.
    pub fn describe(&self) -> String {
        match self {
            RunEngine::Cpu(_) => "cpu".into(),
            #[cfg(feature = "gpu")]
            RunEngine::Gpu(_, adapter) => format!("gpu: {adapter}"),
        }
    }
}
