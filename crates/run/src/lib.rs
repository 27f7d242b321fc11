//! # spherocyl-run
//!
//! Runs of spherocyl: what turns the engine of [`spherocyl_core`] into runs that a person
//! starts, stops and reads back. One layer for the command line, the Python package and GPU
//! batches alike:
//!
//! - [`config`]: the TOML configuration, validated once before anything runs;
//! - [`schema`]: every name of the run file, the results and the sweep summary, with units;
//! - [`driver`]: the one run loop (chunks, interrupts, the checkpoint clock) over a [`driver::Job`];
//! - [`progress`]: where progress goes (silent, lines, a bar);
//! - [`run`]: protocol runs (shear, pressure-shear, compression) with their files;
//! - [`sampling`]: a run without files, sampled in memory (Python's `Simulation.run`);
//! - [`batch`] (feature `gpu`): many shear runs as one batched GPU ensemble;
//! - [`sweep`]: sweep files, their points and summary;
//! - [`io`]: the H5MD run file, its results, checkpoints and the XYZ export;
//! - [`info`]: reading a run file back.

pub mod backend;
#[cfg(feature = "gpu")]
pub mod batch;
pub mod config;
pub mod driver;
pub mod engine;
pub mod error;
pub mod faults;
pub mod info;
pub mod io;
pub mod lock;
pub mod preflight;
pub mod progress;
pub mod run;
pub mod sampling;
pub mod schema;
pub mod sweep;

/// The GPU backend crate, for callers that drive the device themselves.
#[cfg(feature = "gpu")]
pub use spherocyl_gpu as gpu;

pub use backend::Backend;
pub use config::{Config, ConfigError, ProtocolKind};
pub use driver::{Interrupt, Job, Outcome, drive};
pub use error::RunError;
pub use run::{RunOptions, Running, resume, start};
