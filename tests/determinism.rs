//! Bit-for-bit determinism: the same seed gives the same trajectory, with any thread count.

mod common;

use common::state_bits;
use spherocyl_core::protocol::replicate;
use spherocyl_core::simulation::PARALLEL_MIN_PARTICLES;
use spherocyl_core::{PrepareParams, SimParams, Simulation, prepare_random};

fn trajectory(threads: usize) -> Vec<u64> {
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .unwrap();
    pool.install(|| {
        let (state, bx) = prepare_random(&PrepareParams {
            n: 600,
            aspect_ratio: 1.0,
            phi: 0.58,
            seed: 9,
            ..Default::default()
        })
        .unwrap();
        let params = SimParams {
            mu: 1.0,
            shear_rate: 1e-2,
            ..SimParams::default()
        };
        // Eight copies: enough particles for the parallel passes to run with two threads.
        let (state, bx) = replicate(&state, &bx, [2, 2, 2]).unwrap();
        assert!(state.len() >= PARALLEL_MIN_PARTICLES);
        let mut sim = Simulation::new(state, bx.lengths(), params).unwrap();
        sim.add_shear_profile();
        // Mix plain and recording steps: both force paths must agree.
        for k in 0..2000 {
            if k % 7 == 0 {
                sim.step_recording().unwrap()
            } else {
                sim.step().unwrap()
            }
        }
        assert!(sim.neighbors().builds() > 1);
        state_bits(&sim)
    })
}

#[test]
fn one_and_two_threads_and_two_runs_give_identical_states() {
    let a = trajectory(1);
    let b = trajectory(2);
    assert!(a == b, "1 and 2 threads differ");
    let c = trajectory(2);
    assert!(b == c, "two runs with the same seed differ");
}
