//! The pressure tensor against the virial of pairs placed by hand: value and sign convention
//! (`sigma = -P_xy > 0` for contacts along the compressional axis of `v_x = gd y`).

mod common;

use common::{AXIS_Z, pair};
use spherocyl_core::SimParams;

#[test]
fn pressure_tensor_of_a_pressed_pair_has_the_virial_value_and_sign() {
    let l = 12.0;
    let volume = l * l * l;
    let params = SimParams {
        shear_rate: 0.0,
        mu: 0.0,
        ..SimParams::default()
    };
    let delta = 0.01;
    let at_rest = [[0.0; 3]; 2];
    // Two spheres pressed along x: P_xx = d f / V = (1 - delta) k_n delta / V > 0, no shear part.
    let sim = pair(
        l,
        [[6.0 - delta, 5.0, 5.0], [5.0, 5.0, 5.0]],
        [AXIS_Z; 2],
        [1.0; 2],
        [0.0; 2],
        at_rest,
        params,
    );
    let p = sim.observe().unwrap().pressure_tensor;
    let expect = (1.0 - delta) * params.k_n * delta / volume;
    assert!(
        (p.contact[(0, 0)] - expect).abs() < 1e-15,
        "{} vs {expect}",
        p.contact[(0, 0)]
    );
    assert!(p.contact[(0, 1)].abs() < 1e-18 && p.pressure() > 0.0);
    // A contact along the compressional axis of the flow v_x = gd y (i up and left of j) carries
    // a positive shear stress: -P_xy = s k_n delta / (sqrt 2 V) with branch (-s, s, 0).
    let s = 0.5_f64.sqrt() * (1.0 - delta);
    let sim = pair(
        l,
        [[5.0 - s, 5.0 + s, 5.0], [5.0, 5.0, 5.0]],
        [AXIS_Z; 2],
        [1.0; 2],
        [0.0; 2],
        at_rest,
        params,
    );
    let sigma = sim.observe().unwrap().shear_stress();
    let expect = s * params.k_n * delta / (2.0_f64.sqrt() * volume);
    assert!(
        (sigma - expect).abs() < 1e-12 * expect,
        "{sigma} vs {expect}"
    );
}
