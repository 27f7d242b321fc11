//! spherocyl: discrete-element simulation of dense sheared spherocylinders.
//!
//! This crate re-exports the engine of [`spherocyl_core`] and holds what turns it into runs:
//! the configuration ([`config`]), the H5MD run files and checkpoints ([`io`]), the driver
//! ([`run`]), sweeps ([`sweep`]), the reading of results ([`info`]) and the `spherocyl`
//! command line.

pub use spherocyl_core::*;

pub mod batch;
pub mod config;
pub mod info;
pub mod io;
pub mod run;
pub mod sweep;
