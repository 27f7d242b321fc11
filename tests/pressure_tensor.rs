//! The pressure tensor against the virial of pairs placed by hand: value and sign convention
//! (`sigma = -P_xy > 0` for contacts along the compressional axis of `v_x = gd y`).

use spherocyl::{ParticleState, SimParams, Simulation};

const L: [f64; 3] = [12.0, 11.0, 10.0];

#[test]
fn pressure_tensor_of_a_pressed_pair_has_the_virial_value_and_sign() {
    // Two spheres pressed along x: P_xx = d f / V = (1 - delta) k_n delta / V > 0, no shear part.
    let params = SimParams {
        shear_rate: 0.0,
        mu: 0.0,
        ..SimParams::default()
    };
    let delta = 0.01;
    let state = ParticleState::from_arrays(
        &[[5.0 + 1.0 - delta, 5.0, 5.0], [5.0, 5.0, 5.0]],
        &[[1.0, 0.0, 0.0, 0.0]; 2],
        &[1.0, 1.0],
        &[0.0, 0.0],
        None,
        None,
        1.0,
    )
    .unwrap();
    let sim = Simulation::new(state, L, params).unwrap();
    let p = sim.observe().unwrap().pressure_tensor;
    let volume = L.iter().product::<f64>();
    let expect = (1.0 - delta) * params.k_n * delta / volume;
    assert!(
        (p.contact[(0, 0)] - expect).abs() < 1e-15 * expect.max(1.0),
        "{} vs {expect}",
        p.contact[(0, 0)]
    );
    assert!(p.contact[(0, 1)].abs() < 1e-18 && p.pressure() > 0.0);
    // A contact along the compressional axis of the flow v_x = gd y (i up and left of j) carries
    // a positive shear stress: -P_xy = s k_n delta / (sqrt 2 V) with branch (-s, s, 0).
    let s = 0.5_f64.sqrt() * (1.0 - delta);
    let state = ParticleState::from_arrays(
        &[[5.0 - s, 5.0 + s, 5.0], [5.0, 5.0, 5.0]],
        &[[1.0, 0.0, 0.0, 0.0]; 2],
        &[1.0, 1.0],
        &[0.0, 0.0],
        None,
        None,
        1.0,
    )
    .unwrap();
    let sim = Simulation::new(state, L, params).unwrap();
    let sigma = sim.observe().unwrap().shear_stress();
    let expect = s * params.k_n * delta / (2.0_f64.sqrt() * volume);
    assert!(
        (sigma - expect).abs() < 1e-12 * expect,
        "{sigma} vs {expect}"
    );
}
