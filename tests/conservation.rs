//! Energy and momentum conservation of an elastic, frictionless gas of spherocylinders
//! (c_n = 0 via e = 1, mu = 0, no shear) over 1e5 steps with many collisions.

use std::collections::HashSet;

use nalgebra::Vector3;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use spherocyl_core::{ParticleState, PrepareParams, SimParams, Simulation, prepare_random};

#[test]
fn elastic_gas_conserves_energy_and_momentum() {
    let n = 300;
    let (prepared, bx) = prepare_random(&PrepareParams {
        n,
        aspect_ratio: 1.0,
        phi: 0.15,
        seed: 3,
        ..Default::default()
    })
    .unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    let mut g = |s: f64| [0; 3].map(|_| s * (rng.random::<f64>() - 0.5));
    let mut vel: Vec<[f64; 3]> = (0..n).map(|_| g(0.2)).collect();
    let omega: Vec<[f64; 3]> = (0..n).map(|_| g(0.2)).collect();
    // Zero total momentum.
    let mean: Vec<f64> = (0..3)
        .map(|k| vel.iter().map(|v| v[k]).sum::<f64>() / n as f64)
        .collect();
    for v in &mut vel {
        for k in 0..3 {
            v[k] -= mean[k];
        }
    }
    let s = prepared;
    let state = ParticleState::from_arrays(
        &s.position_arrays(),
        &s.quaternion_arrays(),
        s.diameters(),
        s.lengths(),
        Some(&vel),
        Some(&omega),
        1.0,
    )
    .unwrap();
    let params = SimParams {
        restitution: 1.0,
        mu: 0.0,
        shear_rate: 0.0,
        ..SimParams::default()
    };
    assert_eq!(params.c_n(), 0.0);
    let mut sim = Simulation::new(state, bx.lengths(), params).unwrap();

    let e0 = sim.observe().unwrap().energies.total();
    let p_scale = n as f64 * 0.1;
    let mut energies = Vec::new();
    let mut pairs_met = HashSet::new();
    for _ in 0..1000 {
        sim.run(100).unwrap();
        let o = sim.observe().unwrap();
        energies.push(o.energies.total());
        for c in sim.contacts().unwrap() {
            pairs_met.insert((c.i, c.j));
        }
        let p: Vector3<f64> = sim.state().velocities().iter().sum();
        assert!(p.norm() <= 1e-13 * p_scale, "momentum drifted to {p}");
    }
    assert_eq!(sim.step_count(), 100_000);
    let worst = energies
        .iter()
        .map(|e| ((e - e0) / e0).abs())
        .fold(0.0, f64::max);
    assert!(worst < 1e-3, "energy deviated by {worst:e} relative");
    // No drift: the mean over the last tenth equals the mean over the first tenth.
    let tenth = energies.len() / 10;
    let first: f64 = energies[..tenth].iter().sum::<f64>() / tenth as f64;
    let last: f64 = energies[energies.len() - tenth..].iter().sum::<f64>() / tenth as f64;
    assert!(
        ((last - first) / e0).abs() < 1e-4,
        "energy drifted by {:e}",
        (last - first) / e0
    );
    assert!(
        pairs_met.len() > 300,
        "only {} distinct pairs collided",
        pairs_met.len()
    );
}
