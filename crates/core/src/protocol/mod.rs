//! Protocols: how a run is prepared and driven, as data.

mod compress;
mod engine;
pub mod fire;
mod prepare;
mod replicate;
pub mod sample;
mod shear;

pub use compress::{CompressParams, CompressRun, Relaxation, Stage, jamming_density};
pub use engine::Engine;
pub use prepare::{
    MAX_PARTICLES, PHI_MAX, PreparationPlan, PrepareParams, plan_preparation, prepare_random,
    prepare_random_until, random_quaternion,
};
pub use replicate::replicate;
pub use sample::{
    NullSink, Quantity, RunSink, SCALAR_NAMES, SCALARS, Sample, TENSOR_NAMES, TENSORS, block_average,
};
pub use shear::{
    BETA_BINS, PressureControl, ShearParams, ShearResults, ShearRun, strain_per_step, steps_for_strain,
};
