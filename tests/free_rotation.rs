//! A torque-free symmetric top: energy and angular momentum are kept, and its axis precesses
//! about the angular momentum at the analytic rate |J| / I_perp.

mod common;

use nalgebra::{Rotation3, Unit, Vector3};
use spherocyl_core::{ParticleState, SimParams, Simulation};

/// Runs a torque-free AR = 2 top for 1000 time units at step `dt`, checking J and the
/// precession on the way; returns the largest relative energy deviation.
fn spin_top(dt: f64) -> f64 {
    // One spherocylinder of AR = 2 spinning off its axes; a second far away never touches it.
    let q0 = nalgebra::UnitQuaternion::from_axis_angle(
        &Unit::new_normalize(Vector3::new(0.2, -0.7, 0.4)),
        0.9,
    );
    let qa = [q0.w, q0.i, q0.j, q0.k];
    let omega = [[0.31, -0.12, 0.47], [0.0; 3]];
    let state = ParticleState::from_arrays(
        &[[5.0, 5.0, 5.0], [20.0, 20.0, 20.0]],
        &[qa, [1.0, 0.0, 0.0, 0.0]],
        &[1.0, 1.0],
        &[2.0, 2.0],
        None,
        Some(&omega),
        1.0,
    )
    .unwrap();
    let params = SimParams {
        shear_rate: 0.0,
        dt,
        ..SimParams::default()
    };
    let mut sim = Simulation::new(state, [30.0; 3], params).unwrap();
    let (i_par, i_perp) = sim.state().inertia(0);
    assert!(i_par < i_perp);
    let j0 = sim.state().angular_momenta()[0];
    let u0 = sim.state().axes()[0];
    let e0 = 0.5 * j0.dot(&sim.state().angular_velocities()[0]);
    let rate = j0.norm() / i_perp;
    let jhat = Unit::new_normalize(j0);

    let steps = (1000.0 / dt).round() as u64;
    let mut worst_e = 0.0_f64;
    for k in 1..=100 {
        sim.run(steps / 100).unwrap();
        let s = sim.state();
        assert_eq!(s.angular_momenta()[0], j0, "J changed without torque");
        let e = 0.5 * s.angular_momenta()[0].dot(&s.angular_velocities()[0]);
        worst_e = worst_e.max(((e - e0) / e0).abs());
        // Axis on the analytic cone: rotate u0 about J by rate * t.
        let t = sim.time();
        let expect = Rotation3::from_axis_angle(&jhat, rate * t) * u0;
        let err = (s.axes()[0] - expect).norm();
        // Second-order phase error grows linearly in time: (rate dt)^2 rate t / 6 rad at most.
        let bound = (rate * params.dt).powi(2) * rate * t / 6.0 + 1e-9;
        assert!(
            err < bound.max(1e-7),
            "after {} steps the axis is {err:e} off the analytic precession (bound {bound:e})",
            k * steps / 100
        );
    }
    worst_e
}

#[test]
fn torque_free_spherocylinder_precesses_at_the_analytic_rate() {
    // 1e5 steps of the paper's dt: the Richardson scheme is at least second order, so its energy
    // error is small and falls at least fourfold when dt is halved (it drifts slowly, at third
    // order in dt: 3.3e-6 over these 1e5 steps, 4.1e-7 at dt/2).
    let e1 = spin_top(0.01);
    assert!(e1 < 1e-5, "energy deviated by {e1:e} over 1e5 steps");
    let e2 = spin_top(0.005);
    let order = (e1 / e2).log2();
    assert!(order > 1.8, "energy error order {order} ({e1:e}, {e2:e})");
}
