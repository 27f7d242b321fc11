//! Helpers shared by the integration tests.
#![allow(dead_code)]

use spherocyl_core::{ParticleState, SimParams, Simulation};

/// Two particles with explicit positions, axes given as quaternions `[w, x, y, z]`, in a cubic
/// box of side `l`.
pub fn pair(
    l: f64,
    pos: [[f64; 3]; 2],
    quat: [[f64; 4]; 2],
    diam: [f64; 2],
    len: [f64; 2],
    vel: [[f64; 3]; 2],
    params: SimParams,
) -> Simulation {
    let state = ParticleState::from_arrays(&pos, &quat, &diam, &len, Some(&vel), None, params.mass)
        .unwrap();
    Simulation::new(state, [l; 3], params).unwrap()
}

/// Quaternion `[w, x, y, z]` turning the body z axis onto x.
pub const AXIS_X: [f64; 4] = [
    std::f64::consts::FRAC_1_SQRT_2,
    0.0,
    std::f64::consts::FRAC_1_SQRT_2,
    0.0,
];
/// Identity quaternion (axis along z).
pub const AXIS_Z: [f64; 4] = [1.0, 0.0, 0.0, 0.0];

/// Every bit of the dynamical state, for bit-for-bit comparisons.
pub fn state_bits(sim: &Simulation) -> Vec<u64> {
    let s = sim.state();
    let mut bits = Vec::new();
    for i in 0..s.len() {
        for v in [
            s.positions()[i],
            s.velocities()[i],
            s.angular_momenta()[i],
            s.forces()[i],
            s.torques()[i],
        ] {
            bits.extend(v.iter().map(|x| x.to_bits()));
        }
        bits.extend(s.orientations()[i].coords.iter().map(|x| x.to_bits()));
    }
    bits.push(sim.domain().offset().to_bits());
    bits
}
