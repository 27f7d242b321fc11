//! spherocyl: discrete-element simulation of dense sheared spherocylinders.
//!
//! This crate re-exports the engine of [`spherocyl_core`] and holds the `spherocyl` command
//! line program.

pub use spherocyl_core::*;
