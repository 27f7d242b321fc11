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
    let deepest = contacts.iter().map(|c| c.force.overlap).fold(0.0, f64::max);
    let mean = contacts.iter().map(|c| c.force.overlap).sum::<f64>() / contacts.len().max(1) as f64;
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
