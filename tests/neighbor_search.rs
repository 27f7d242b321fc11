//! The Verlet list finds exactly the contacts of a brute-force O(N^2) search over the periodic
//! images (5 x 3 x 3: next to a y image shifted by the offset, the nearest x image can be two
//! boxes away), for several aspect ratios and Lees-Edwards offsets, along a sheared run.

use std::collections::BTreeSet;

use nalgebra::Vector3;
use spherocyl_core::geometry::closest_points_segment_segment;
use spherocyl_core::{LeesEdwardsBox, PrepareParams, SimParams, Simulation, prepare_random};

/// Touching pairs by checking every pair against every image of j, and the pairs within
/// rounding (1e-10) of touching, which either answer may classify.
fn brute_force_contacts(sim: &Simulation) -> (BTreeSet<(u32, u32)>, BTreeSet<(u32, u32)>) {
    let s = sim.state();
    let [lx, ly, lz] = sim.domain().lengths();
    let delta = sim.domain().offset();
    let mut set = BTreeSet::new();
    let mut borderline = BTreeSet::new();
    for i in 0..s.len() {
        for j in i + 1..s.len() {
            let reach = 0.5 * (s.diameters()[i] + s.diameters()[j]);
            let mut best = f64::INFINITY;
            // With the offset up to Lx, the x image next to a shifted y image can be 2 boxes away.
            for a in -2..=2 {
                for b in -1..=1 {
                    for c in -1..=1 {
                        let image = s.positions()[j]
                            + Vector3::new(
                                a as f64 * lx + b as f64 * delta,
                                b as f64 * ly,
                                c as f64 * lz,
                            );
                        let (p, q) = (s.positions()[i], image);
                        let (ui, uj) = (s.axes()[i], s.axes()[j]);
                        let (hi, hj) = (0.5 * s.lengths()[i], 0.5 * s.lengths()[j]);
                        let (si, tj) = closest_points_segment_segment(&p, &ui, hi, &q, &uj, hj);
                        best = best.min(((p + si * ui) - (q + tj * uj)).norm());
                    }
                }
            }
            if (best - reach).abs() < 1e-10 {
                borderline.insert((i as u32, j as u32));
            } else if best < reach {
                set.insert((i as u32, j as u32));
            }
        }
    }
    (set, borderline)
}

fn listed_contacts(sim: &Simulation) -> BTreeSet<(u32, u32)> {
    sim.contacts().unwrap().iter().map(|c| (c.i, c.j)).collect()
}

fn check(aspect_ratio: f64, n: usize, phi: f64) {
    let (state, bx) = prepare_random(&PrepareParams {
        n,
        aspect_ratio,
        phi,
        seed: 5,
        ..Default::default()
    })
    .unwrap();
    for (k, frac) in [0.0, 0.37, 0.81].into_iter().enumerate() {
        let lx = bx.lengths()[0];
        let domain = LeesEdwardsBox::new(bx.lengths(), 0.0)
            .unwrap()
            .with_offset(frac * lx);
        let params = SimParams {
            mu: 0.5,
            shear_rate: 0.02,
            ..SimParams::default()
        };
        let mut sim = Simulation::with_box(state.clone(), domain, params).unwrap();
        sim.add_shear_profile();
        let builds0 = sim.neighbors().builds();
        for segment in 0..8 {
            sim.run(200 + 37 * k as u64).unwrap();
            let (brute, borderline) = brute_force_contacts(&sim);
            let listed: BTreeSet<_> = listed_contacts(&sim)
                .difference(&borderline)
                .copied()
                .collect();
            assert!(!brute.is_empty());
            assert!(
                borderline.len() <= 2,
                "{} pairs within rounding of touching",
                borderline.len()
            );
            assert_eq!(
                listed, brute,
                "AR {aspect_ratio}, offset {frac} Lx, segment {segment}"
            );
        }
        assert!(
            sim.neighbors().builds() > builds0,
            "the list was never rebuilt: the test did not exercise rebuilds"
        );
    }
}

#[test]
fn spheres_match_brute_force() {
    check(0.0, 400, 0.6);
}

#[test]
fn short_spherocylinders_match_brute_force() {
    check(0.5, 400, 0.58);
}

#[test]
fn long_spherocylinders_match_brute_force() {
    check(2.0, 400, 0.5);
}

/// A regression test for the rebuild criterion: two spheres carried by the shear flow alone
/// (no peculiar motion) close their gap only through the affine term; the list must be rebuilt
/// in time for the contact to be seen at the first step the spheres overlap.
#[test]
fn affine_approach_is_caught_at_the_first_overlapping_step() {
    use spherocyl_core::ParticleState;
    let l = [10.0, 10.0, 10.0];
    let gd = 0.1;
    let ri = [2.0, 5.9, 5.0];
    let rj = [5.0, 5.0, 5.0];
    let stream = |y: f64| gd * (y - 0.5 * l[1]);
    let state = ParticleState::from_arrays(
        &[ri, rj],
        &[[1.0, 0.0, 0.0, 0.0]; 2],
        &[1.0, 1.0],
        &[0.0, 0.0],
        Some(&[[stream(ri[1]), 0.0, 0.0], [stream(rj[1]), 0.0, 0.0]]),
        None,
        1.0,
    )
    .unwrap();
    let params = SimParams {
        shear_rate: gd,
        mu: 0.0,
        ..SimParams::default()
    };
    let mut sim = Simulation::new(state, l, params).unwrap();
    assert!(
        sim.neighbors().is_empty(),
        "the pair must start outside the list"
    );
    let mut met = false;
    for _ in 0..5000 {
        sim.step_recording().unwrap();
        let s = sim.state();
        let (d, _) = sim
            .domain()
            .minimum_image(&(s.positions()[0] - s.positions()[1]));
        let touching = d.norm() < 1.0;
        assert_eq!(
            !sim.contacts().unwrap().is_empty(),
            touching,
            "at step {}",
            sim.step_count()
        );
        if touching {
            met = true;
            break;
        }
    }
    assert!(met, "the spheres never met");
}
