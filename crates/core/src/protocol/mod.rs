//! Protocols: how a run is prepared and driven.

mod prepare;
mod replicate;

pub use prepare::{prepare_random, random_quaternion, PrepareParams, PHI_MAX};
pub use replicate::replicate;
