//! Coulomb friction: a pressed pair sticks below mu |f_n| and slides at exactly mu |f_n|
//! above it; in a dense sheared run no contact ever exceeds the Coulomb limit.

use nalgebra::Vector3;
use spherocyl_core::contact::{ContactLaw, PairKinematics, contact_force};
use spherocyl_core::{PrepareParams, SimParams, Simulation, prepare_random};

/// Spheres of diameter 1 overlapping by `overlap` along x, with relative velocity `dv`.
fn pressed(overlap: f64, dv: Vector3<f64>) -> PairKinematics {
    PairKinematics {
        branch: Vector3::new(1.0 - overlap, 0.0, 0.0),
        dv,
        u_i: Vector3::z(),
        u_j: Vector3::z(),
        h_i: 0.0,
        h_j: 0.0,
        rad_i: 0.5,
        rad_j: 0.5,
        w_i: Vector3::zeros(),
        w_j: Vector3::zeros(),
    }
}

#[test]
fn pulled_at_constant_speed_the_spring_loads_then_slides_at_the_limit() {
    let p = SimParams {
        mu: 0.5,
        ..SimParams::default()
    };
    let law = ContactLaw::from(&p);
    let (overlap, vt) = (0.02, 5e-3);
    let fn_mag = p.k_n * overlap;
    let mut xi = Vector3::zeros();
    let mut slid_at = None;
    for k in 1..=2000u32 {
        let c =
            contact_force(&pressed(overlap, Vector3::new(0.0, vt, 0.0)), &law, &mut xi).unwrap();
        assert!((c.f_n().norm() - fn_mag).abs() < 1e-15);
        let elastic = p.k_t() * vt * p.dt * k as f64;
        if elastic <= p.mu * fn_mag * (1.0 - 1e-12) {
            assert!(!c.sliding, "slid at step {k} below the limit");
            assert!(
                (c.f_t.y + elastic).abs() <= 1e-12 * elastic,
                "stick force {} vs {}",
                c.f_t.y,
                -elastic
            );
        } else if elastic > p.mu * fn_mag * (1.0 + 1e-12) {
            assert!(c.sliding);
            slid_at.get_or_insert(k);
            assert!(
                (c.f_t.norm() - p.mu * fn_mag).abs() <= 1e-15,
                "sliding force {} vs {}",
                c.f_t.norm(),
                p.mu * fn_mag
            );
            assert!(c.f_t.y < 0.0, "friction opposes the motion");
        }
    }
    assert!(slid_at.is_some(), "never reached the Coulomb limit");
}

/// A particle of mass 1 pressed on a fixed one with a constant overlap, pushed tangentially by
/// `push(t)`; returns the tangential velocity history.
fn push_tangentially(mu: f64, push: impl Fn(f64) -> f64, steps: u32) -> (Vec<f64>, Vec<f64>, bool) {
    let p = SimParams {
        mu,
        ..SimParams::default()
    };
    let law = ContactLaw::from(&p);
    let overlap = 0.02;
    let (mut y, mut v) = (0.0_f64, 0.0_f64);
    let mut xi = Vector3::zeros();
    let mut f_t = 0.0;
    let (mut vs, mut ys) = (Vec::new(), Vec::new());
    let mut slid = false;
    for k in 0..steps {
        let t = k as f64 * p.dt;
        v += 0.5 * p.dt * (push(t) + f_t);
        y += p.dt * v;
        let c = contact_force(&pressed(overlap, Vector3::new(0.0, v, 0.0)), &law, &mut xi).unwrap();
        slid |= c.sliding;
        f_t = c.f_t.y;
        v += 0.5 * p.dt * (push(t + p.dt) + f_t);
        vs.push(v);
        ys.push(y);
    }
    (vs, ys, slid)
}

#[test]
fn below_the_limit_a_slowly_pushed_contact_sticks() {
    // Limit mu f_n = 0.01; push ramps slowly to half of it.
    let (_, ys, slid) = push_tangentially(0.5, |t| 0.005 * (t / 200.0).min(1.0), 60_000);
    assert!(!slid, "slid below the Coulomb limit");
    let k_t = SimParams::default().k_t();
    let y_end = *ys.last().unwrap();
    assert!(y_end.abs() < 2.0 * 0.005 / k_t, "crept to {y_end}");
}

#[test]
fn above_the_limit_it_slides_with_exactly_the_coulomb_force() {
    // Push 0.03 against a limit of 0.01: acceleration (0.03 - 0.01) / m once sliding.
    let (vs, _, slid) = push_tangentially(0.5, |_| 0.03, 4000);
    assert!(slid);
    for w in vs[3000..].windows(2) {
        let accel = (w[1] - w[0]) / 0.01;
        assert!(
            (accel - 0.02).abs() < 1e-9,
            "acceleration {accel} instead of 0.02"
        );
    }
}

#[test]
fn dense_sheared_run_never_exceeds_the_coulomb_limit() {
    let (state, bx) = prepare_random(&PrepareParams {
        n: 400,
        aspect_ratio: 1.0,
        phi: 0.58,
        seed: 11,
        ..Default::default()
    })
    .unwrap();
    let params = SimParams {
        mu: 0.5,
        shear_rate: 1e-2,
        ..SimParams::default()
    };
    let mut sim = Simulation::new(state, bx.lengths(), params).unwrap();
    sim.add_shear_profile();
    let mut sliding = 0usize;
    for _ in 0..3000 {
        sim.step_recording().unwrap();
        for c in sim.contacts().unwrap() {
            let (ft, fnm) = (c.f_t.norm(), c.f_n().norm());
            assert!(
                ft <= params.mu * fnm * (1.0 + 1e-12),
                "|f_t| = {ft} > mu |f_n| = {}",
                params.mu * fnm
            );
            sliding += c.sliding as usize;
        }
    }
    assert!(
        sliding > 0,
        "no contact ever reached the limit: the check was vacuous"
    );
}
