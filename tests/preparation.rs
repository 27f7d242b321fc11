//! Random initial states: deterministic, at the target volume fraction, isotropic, and reached
//! without numerical blow-up at the densities the issue asks for.

use spherocyl_core::observables::{nematic_tensor, s2_and_director};
use spherocyl_core::{PrepareParams, SimParams, Simulation, prepare_random};

/// Prepares, then checks the state and returns the deepest overlap relative to the small
/// diameter and S2.
fn prepared(aspect_ratio: f64, phi: f64, seed: u64) -> (f64, f64, Vec<u64>) {
    let n = 500;
    let (state, bx) = prepare_random(&PrepareParams {
        n,
        aspect_ratio,
        phi,
        seed,
        ..Default::default()
    })
    .unwrap();
    let measured = state.particle_volume() / bx.volume();
    assert!(
        (measured / phi - 1.0).abs() < 1e-12,
        "phi {measured} instead of {phi}"
    );
    assert!(
        state
            .positions()
            .iter()
            .all(|r| r.iter().all(|c| c.is_finite()))
    );
    let sim = Simulation::new(
        state.clone(),
        bx.lengths(),
        SimParams {
            shear_rate: 0.0,
            ..SimParams::default()
        },
    )
    .unwrap();
    let contacts = sim.contacts().unwrap();
    let deepest = contacts.iter().map(|c| c.overlap).fold(0.0, f64::max);
    let mean = contacts.iter().map(|c| c.overlap).sum::<f64>() / contacts.len().max(1) as f64;
    // A blow-up shows as overlaps comparable to the radius; a sound dense packing keeps them to
    // a few percent of the diameter, on average well below that.
    assert!(
        mean < 0.02,
        "mean overlap {mean} at AR {aspect_ratio}, phi {phi}"
    );
    let (s2, _) = s2_and_director(&nematic_tensor(state.axes()));
    let bits = state
        .positions()
        .iter()
        .flat_map(|r| r.iter().map(|c| c.to_bits()).collect::<Vec<_>>())
        .collect();
    (deepest, s2, bits)
}

#[test]
fn dense_spheres_at_phi_065() {
    let (deepest, _, _) = prepared(0.0, 0.65, 1);
    assert!(deepest < 0.1, "overlap {deepest}");
}

#[test]
fn dense_long_spherocylinders_at_phi_060() {
    let (deepest, s2, _) = prepared(2.0, 0.60, 1);
    assert!(deepest < 0.1, "overlap {deepest}");
    // Random orientations: S2 of 500 isotropic axes is of order 3/sqrt(N) at most.
    assert!(s2 < 0.15, "S2 = {s2}: orientations are not isotropic");
}

#[test]
fn same_seed_same_state_other_seed_other_state() {
    let (_, _, a) = prepared(1.0, 0.5, 4);
    let (_, _, b) = prepared(1.0, 0.5, 4);
    let (_, _, c) = prepared(1.0, 0.5, 5);
    assert!(a == b);
    assert!(a != c);
}

#[test]
fn out_of_range_parameters_are_refused_by_name() {
    for (p, field) in [
        (
            PrepareParams {
                phi: 0.0,
                ..Default::default()
            },
            "phi",
        ),
        (
            PrepareParams {
                phi: 0.9,
                ..Default::default()
            },
            "phi",
        ),
        (
            PrepareParams {
                aspect_ratio: -1.0,
                ..Default::default()
            },
            "aspect_ratio",
        ),
        (
            PrepareParams {
                n: 1,
                ..Default::default()
            },
            "`n`",
        ),
    ] {
        let e = prepare_random(&p).unwrap_err().to_string();
        assert!(e.contains(field), "{e}");
    }
}

#[test]
fn composition_sets_sizes_and_volume_fraction() {
    let p = PrepareParams {
        n: 200,
        aspect_ratio: 0.5,
        phi: 0.4,
        size_ratio: 2.0,
        big_fraction: 0.25,
        ..Default::default()
    };
    let (state, bx) = prepare_random(&p).unwrap();
    let d = state.diameters();
    assert_eq!(d.iter().filter(|&&x| x == 2.0).count(), 50);
    assert_eq!(d.iter().filter(|&&x| x == 1.0).count(), 150);
    let volume: f64 = d
        .iter()
        .zip(state.lengths())
        .map(|(&d, &l)| {
            assert!((l - 0.5 * d).abs() < 1e-15);
            std::f64::consts::PI * (d * d * l / 4.0 + d * d * d / 6.0)
        })
        .sum();
    let phi = volume / bx.volume();
    assert!((phi - 0.4).abs() < 1e-9, "phi = {phi}");
    for (bad, field) in [
        (
            PrepareParams {
                size_ratio: 0.5,
                ..p
            },
            "size_ratio",
        ),
        (
            PrepareParams {
                big_fraction: 1.5,
                ..p
            },
            "big_fraction",
        ),
    ] {
        let e = prepare_random(&bad).unwrap_err().to_string();
        assert!(e.contains(field), "{e}");
    }
}

/// The deepest overlap (relative to `D_s`), the largest net force on a particle and S2 of a
/// prepared state, its forces computed afresh by a simulation of it at rest.
fn relaxed_state_measures(
    state: &spherocyl_core::ParticleState,
    lengths: [f64; 3],
) -> (f64, f64, f64) {
    let mut sim = Simulation::new(
        state.clone(),
        lengths,
        SimParams {
            shear_rate: 0.0,
            mu: 0.0,
            ..SimParams::default()
        },
    )
    .unwrap();
    sim.step_recording().unwrap();
    let deepest = sim.contacts().unwrap().iter().map(|c| c.overlap).fold(0.0, f64::max);
    let largest_force = sim.state().forces().iter().map(|f| f.norm()).fold(0.0, f64::max);
    let (s2, _) = s2_and_director(&nematic_tensor(state.axes()));
    (deepest, largest_force, s2)
}

#[test]
fn fire_relaxes_a_fast_compression_to_rest_on_any_thread_count() {
    use spherocyl_core::protocol::Relaxation;
    // A fast compression (rate 0.1, 1065 steps from phi 0.2) to phi 0.58, below the
    // frictionless jamming density of AR = 1 (about 0.70), then FIRE: an unjammed packing at
    // rest carries almost no load.
    let p = PrepareParams {
        n: 600,
        aspect_ratio: 1.0,
        phi: 0.58,
        seed: 3,
        compression_rate: 0.1,
        relaxation: Relaxation::Fire,
        ..Default::default()
    };
    let run = |p: &PrepareParams, threads: usize| {
        let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
        pool.install(|| prepare_random(p)).unwrap()
    };
    let (state, bx) = run(&p, 1);
    let (deepest, largest_force, s2) = relaxed_state_measures(&state, bx.lengths());
    // Forces are k_n overlap, in k_n D_s: the compressed state before any relaxation is far
    // above these bounds (checked below, so that they can fail).
    assert!(deepest < 1e-4, "overlap {deepest} D_s after FIRE");
    assert!(largest_force < 1e-4, "net force {largest_force} after FIRE");
    assert!(s2 < 0.15, "S2 = {s2}: orientations are not isotropic");
    let measured = state.particle_volume() / bx.volume();
    assert!((measured / 0.58 - 1.0).abs() < 1e-12, "phi {measured}");
    // The bits do not depend on the thread count.
    let (other, _) = run(&p, 2);
    assert_eq!(state.positions(), other.positions());
    assert_eq!(state.orientations(), other.orientations());
    // The same compression not relaxed at all, and relaxed by damping alone (at most 5000
    // steps against FIRE's few hundred).
    let unrelaxed = PrepareParams {
        max_relax_steps: 0,
        ..p
    };
    let (raw, bx) = run(&unrelaxed, 1);
    let (deepest_raw, force_raw, _) = relaxed_state_measures(&raw, bx.lengths());
    assert!(
        deepest_raw > 1e-3 && force_raw > 1e-3,
        "unrelaxed: overlap {deepest_raw}, force {force_raw}"
    );
    let damped = PrepareParams {
        relaxation: Relaxation::Damped,
        ..p
    };
    let (damped, bx) = run(&damped, 1);
    let (deepest_damped, force_damped, _) = relaxed_state_measures(&damped, bx.lengths());
    assert!(
        deepest_damped < 1e-4 && force_damped < 1e-4,
        "damped: overlap {deepest_damped}, force {force_damped}"
    );
}
