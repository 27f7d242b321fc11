//! Protocols: how a run is prepared and driven.

mod prepare;

pub use prepare::{prepare_random, random_quaternion, PrepareParams, PHI_MAX};
