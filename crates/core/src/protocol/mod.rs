//! Protocols: how a run is prepared and driven.

mod prepare;
mod replicate;

pub use prepare::{PHI_MAX, PrepareParams, prepare_random, random_quaternion};
pub use replicate::replicate;
