//! Two-body collisions without friction: restitution and contact time against the analytic
//! damped oscillator, for spheres, spherocylinders side to side and end to end.

mod common;

use common::{AXIS_X, AXIS_Z, pair};
use spherocyl_core::SimParams;

struct Outcome {
    restitution: f64,
    contact_time: f64,
    max_spin: f64,
}

/// Particles approach along x with relative speed `v0`; returns the measured outcome.
fn collide(pos: [[f64; 3]; 2], quat: [[f64; 4]; 2], len: [f64; 2]) -> Outcome {
    let params = SimParams {
        mu: 0.0,
        shear_rate: 0.0,
        ..SimParams::default()
    };
    let v0 = 0.1;
    let mut sim = pair(
        20.0,
        pos,
        quat,
        [1.0, 1.0],
        len,
        [[0.5 * v0, 0.0, 0.0], [-0.5 * v0, 0.0, 0.0]],
        params,
    );
    let mut touching_steps = 0u64;
    let mut touched = false;
    let mut max_spin = 0.0_f64;
    for _ in 0..5000 {
        sim.step_recording().unwrap();
        let c = sim.contacts().unwrap().len();
        if c > 0 {
            touching_steps += 1;
            touched = true;
        } else if touched {
            break;
        }
        for w in sim.state().angular_velocities() {
            max_spin = max_spin.max(w.norm());
        }
    }
    assert!(touched, "the particles never met");
    let state = sim.state();
    let v = state.velocities();
    Outcome {
        restitution: (v[1].x - v[0].x) / v0,
        contact_time: touching_steps as f64 * params.dt,
        max_spin,
    }
}

fn check(name: &str, o: Outcome) {
    let p = SimParams::default();
    assert!(
        (o.restitution - 0.7).abs() <= 0.005,
        "{name}: e = {}",
        o.restitution
    );
    let expect = p.contact_time();
    assert!(
        (o.contact_time / expect - 1.0).abs() <= 0.02,
        "{name}: contact time {} vs {expect}",
        o.contact_time
    );
    assert!(
        o.max_spin < 1e-12,
        "{name}: head-on contact made the particles spin ({})",
        o.max_spin
    );
}

#[test]
fn head_on_spheres() {
    let o = collide(
        [[9.0, 10.0, 10.0], [10.2, 10.0, 10.0]],
        [AXIS_Z, AXIS_Z],
        [0.0, 0.0],
    );
    check("spheres", o);
}

#[test]
fn spherocylinders_side_to_side() {
    // Parallel spines along z, approaching along x: the overlap-midpoint rule gives no torque.
    let o = collide(
        [[9.0, 10.0, 10.0], [10.2, 10.0, 10.0]],
        [AXIS_Z, AXIS_Z],
        [2.0, 2.0],
    );
    check("side to side", o);
}

#[test]
fn spherocylinders_end_to_end() {
    // Collinear spines along x, caps meeting.
    let o = collide(
        [[8.0, 10.0, 10.0], [11.2, 10.0, 10.0]],
        [AXIS_X, AXIS_X],
        [2.0, 2.0],
    );
    check("end to end", o);
}
