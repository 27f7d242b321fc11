//! Shared set-up of the GPU tests: a device (lavapipe in CI) and dense sheared systems.
#![allow(dead_code)]

use spherocyl_core::{PrepareParams, SimParams, Simulation, prepare_random};
use spherocyl_gpu::{ContextOptions, GpuContext, Precision};

/// The device, or a panic that names what is missing: these tests must run in CI (lavapipe).
pub fn context(precision: Precision) -> GpuContext {
    GpuContext::new(&ContextOptions {
        precision,
        ..Default::default()
    })
    .unwrap_or_else(|e| panic!("the GPU tests need a Vulkan device: {e}"))
}

/// A dense frictional system under shear, run on the CPU for `warm` steps so that contacts
/// carry tangential history.
pub fn sheared(n: usize, ar: f64, phi: f64, mu: f64, rate: f64, seed: u64, warm: u64) -> Simulation {
    let (state, bx) = prepare_random(&PrepareParams {
        n,
        aspect_ratio: ar,
        phi,
        seed,
        ..Default::default()
    })
    .expect("prepared");
    let params = SimParams {
        mu,
        shear_rate: rate,
        ..Default::default()
    };
    let mut sim = Simulation::new(state, bx.lengths(), params).expect("simulation");
    sim.add_shear_profile();
    sim.run(warm).expect("warm-up");
    sim
}
