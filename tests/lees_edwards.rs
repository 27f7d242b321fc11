//! Lees-Edwards boundaries: a pair interacting across the sheared boundary feels what the same
//! pair feels placed without wrapping, and a crossing particle is shifted by exactly the offset
//! and the velocity jump.

mod common;

use spherocyl_core::{LeesEdwardsBox, ParticleState, SimParams, Simulation};

const L: [f64; 3] = [12.0, 11.0, 10.0];

fn sim_with(pos: [[f64; 3]; 2], vel: [[f64; 3]; 2], offset: f64, params: SimParams) -> Simulation {
    let quats = [[0.9, 0.1, -0.3, 0.2], [0.6, -0.4, 0.5, 0.1]];
    let omega = [[0.01, -0.02, 0.03], [-0.02, 0.01, 0.02]];
    let state = ParticleState::from_arrays(
        &pos,
        &quats,
        &[1.0, 1.4],
        &[1.0, 1.4],
        Some(&vel),
        Some(&omega),
        1.0,
    )
    .unwrap();
    let bx = LeesEdwardsBox::new(L, 0.0).unwrap().with_offset(offset);
    Simulation::with_box(state, bx, params).unwrap()
}

#[test]
fn pair_across_the_sheared_boundary_feels_the_unwrapped_forces() {
    let params = SimParams {
        shear_rate: 0.05,
        ..SimParams::default()
    };
    let (gd, ly) = (params.shear_rate, L[1]);
    let offset = 4.3;
    // i just below the top, j just above the bottom: j's image above i is at x_j + offset.
    let (ri, vi) = ([6.0, ly - 0.4, 5.0], [0.01, 0.002, -0.003]);
    let (rj, vj) = ([6.0 - offset + 0.3, 0.6, 5.2], [-0.02, 0.001, 0.004]);
    let wrapped = sim_with([ri, rj], [vi, vj], offset, params);
    assert!(
        !wrapped.contacts().unwrap().is_empty(),
        "the pair must touch across the boundary"
    );
    // The same pair moved down by Ly/2 as a whole: j's image becomes a plain particle.
    let down = 0.5 * ly;
    let ri2 = [ri[0], ri[1] - down, ri[2]];
    let rj2 = [rj[0] + offset, rj[1] + ly - down, rj[2]];
    let vj2 = [vj[0] + gd * ly, vj[1], vj[2]];
    let plain = sim_with([ri2, rj2], [vi, vj2], offset, params);
    for k in 0..2 {
        let (fa, fb) = (wrapped.state().forces()[k], plain.state().forces()[k]);
        let (ta, tb) = (wrapped.state().torques()[k], plain.state().torques()[k]);
        assert!(fa.norm() > 1e-4);
        assert!(
            (fa - fb).norm() <= 1e-12 * fa.norm(),
            "force on {k}: {fa} vs {fb}"
        );
        assert!(
            (ta - tb).norm() <= 1e-12 * ta.norm().max(1e-6),
            "torque on {k}: {ta} vs {tb}"
        );
    }
}

#[test]
fn crossing_the_top_shifts_x_and_vx_by_exactly_the_offset_and_jump() {
    let params = SimParams {
        shear_rate: 0.05,
        ..SimParams::default()
    };
    let mut sim = sim_with(
        [[3.0, L[1] - 1e-3, 5.0], [9.0, 5.0, 1.0]],
        [[0.02, 0.5, 0.0], [0.0; 3]],
        2.0,
        params,
    );
    let r0 = sim.state().positions()[0];
    let v0 = sim.state().velocities()[0];
    sim.step().unwrap();
    let (r1, v1) = (sim.state().positions()[0], sim.state().velocities()[0]);
    let delta = sim.domain().offset();
    // No force acts, so the drift is exactly dt v.
    let x_free = r0.x + params.dt * v0.x;
    assert!(r1.y < 1.0, "did not cross");
    assert_eq!(r1.x, (x_free - delta).rem_euclid(L[0]));
    assert_eq!(v1.x, v0.x - params.shear_rate * L[1]);
    assert_eq!(r1.y, r0.y + params.dt * v0.y - L[1]);
}
