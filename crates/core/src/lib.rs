//! # spherocyl-core
//!
//! Molecular dynamics of dense, sheared spherocylinders (capsules) with linear visco-elastic
//! contacts, a tangential history spring, Coulomb friction and Lees-Edwards boundaries, as
//! specified in MODEL.md. Units are those of [`units`].
//!
//! ```
//! use spherocyl_core::{prepare_random, PrepareParams, SimParams, Simulation};
//! let (state, bx) = prepare_random(&PrepareParams { n: 100, aspect_ratio: 0.5, phi: 0.3, ..Default::default() }).unwrap();
//! let mut sim = Simulation::new(state, bx.lengths(), SimParams::default()).unwrap();
//! sim.add_shear_profile();
//! sim.run(100).unwrap();
//! let obs = sim.observe().unwrap();
//! assert!(obs.pressure().is_finite());
//! ```

// The one `unsafe` is the call of the force passes compiled for an instruction set the CPU
// was checked to have (`simulation/forces.rs`, `dispatch_pass`).
#![deny(unsafe_code)]
#![warn(missing_docs)]

mod buffers;
pub mod contact;
pub mod domain;
pub mod error;
pub mod geometry;
pub mod integrate;
pub mod lanes;
pub mod neighbor;
pub mod observables;
pub mod params;
pub mod protocol;
pub mod restart;
pub mod simd;
pub mod simulation;
pub mod state;
pub mod units;

pub use contact::{Contact, ContactForce, ContactLaw};
pub use domain::LeesEdwardsBox;
pub use error::{Error, Result, ShowValue, compact};
pub use observables::Observation;
pub use params::SimParams;
pub use protocol::{PrepareParams, prepare_random};
pub use restart::SimulationCheckpoint;
pub use simd::SimdPath;
pub use simulation::Simulation;
pub use state::ParticleState;
