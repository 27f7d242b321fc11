//! # spherocyl-gpu
//!
//! The GPU backend of spherocyl: WGSL compute shaders (run through wgpu on Vulkan) for the
//! whole time step of [`spherocyl_core::Simulation`], for one large system or a batched
//! ensemble of many small independent ones ([`GpuEnsemble`]).
//!
//! One definition of the physics: each shader file mirrors a core module (see [`shader`]),
//! constants come from the core, and the device continues a core simulation's state, Verlet
//! list and tangential histories exactly as given. Tests compare every kernel with its CPU
//! twin.
//!
//! ```no_run
//! use spherocyl_core::{prepare_random, PrepareParams, SimParams, Simulation};
//! use spherocyl_gpu::{ContextOptions, EnsembleOptions, GpuContext, GpuEnsemble};
//! let (state, bx) = prepare_random(&PrepareParams { n: 500, phi: 0.5, ..Default::default() }).unwrap();
//! let mut sim = Simulation::new(state, bx.lengths(), SimParams::default()).unwrap();
//! sim.add_shear_profile();
//! let ctx = GpuContext::new(&ContextOptions::default()).unwrap();
//! let mut ens = GpuEnsemble::new(&ctx, &[&sim], EnsembleOptions::default()).unwrap();
//! ens.run(1000).unwrap();
//! let obs = ens.observe().unwrap();
//! println!("shear stress {}", obs[0].observation.shear_stress());
//! ```

#![forbid(unsafe_code)]
#![warn(missing_docs)]

pub mod context;
pub mod counts;
mod device;
pub mod engine;
pub mod ensemble;
pub mod error;
pub mod layout;
pub mod probe;
pub mod reflect;
pub mod shader;

pub use context::{ContextOptions, GpuContext, Precision};
pub use engine::{GpuBatch, GpuSimulation, SystemView};
pub use ensemble::{ASSUMED_ROW_CAPACITY, EnsembleOptions, GpuEnsemble, GpuObservation, particle_budget};
pub use error::{DeviceLimit, GpuError, Result};
