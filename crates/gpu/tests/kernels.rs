//! Each kernel against its CPU twin: closest points and the contact law on random pairs, one
//! force evaluation of whole dense systems, contact sets.

mod common;

use nalgebra::Vector3;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use spherocyl_core::contact::{PairKinematics, contact_force};
use spherocyl_core::geometry::closest_points_segment_segment_rel;
use spherocyl_core::{ContactLaw, SimParams};
use spherocyl_gpu::probe::probe_pairs;
use spherocyl_gpu::shader::{probe_source, step_source};
use spherocyl_gpu::{EnsembleOptions, GpuEnsemble, Precision};

fn unit(rng: &mut ChaCha8Rng) -> Vector3<f64> {
    loop {
        let v = Vector3::new(
            rng.random_range(-1.0..1.0),
            rng.random_range(-1.0..1.0),
            rng.random_range(-1.0..1.0),
        );
        let n = v.norm();
        if n > 0.1 && n < 1.0 {
            return v / n;
        }
    }
}

fn vec3(rng: &mut ChaCha8Rng, scale: f64) -> Vector3<f64> {
    unit(rng) * rng.random_range(0.0..scale)
}

/// Random dense pairs: most overlap, some are near or exactly parallel, some are spheres.
fn random_pairs(n: usize, seed: u64) -> Vec<(PairKinematics, Vector3<f64>, ContactLaw)> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let halves = [0.0, 0.05, 0.25, 0.5, 0.7, 1.0];
    (0..n)
        .map(|k| {
            let h_i = halves[rng.random_range(0..halves.len())];
            let h_j = if h_i == 0.0 && k % 3 == 0 { 0.0 } else { halves[rng.random_range(0..halves.len())] };
            let rad_i = if rng.random::<bool>() { 0.5 } else { 0.7 };
            let rad_j = if rng.random::<bool>() { 0.5 } else { 0.7 };
            let u_i = unit(&mut rng);
            let u_j = match k % 5 {
                // Exactly parallel, anti-parallel, within the parallel tolerance.
                0 => u_i,
                1 => -u_i,
                2 => (u_i + unit(&mut rng) * 1e-8).normalize(),
                _ => unit(&mut rng),
            };
            let reach = rad_i + rad_j + h_i + h_j;
            let branch = unit(&mut rng) * rng.random_range(0.2..1.05) * reach;
            let mu = [0.0, 0.5, 1.0][k % 3];
            let law = ContactLaw::from(&SimParams {
                mu,
                ..Default::default()
            });
            let kin = PairKinematics {
                branch,
                dv: vec3(&mut rng, 0.05),
                u_i,
                u_j,
                h_i,
                h_j,
                rad_i,
                rad_j,
                w_i: vec3(&mut rng, 0.05),
                w_j: vec3(&mut rng, 0.05),
            };
            let xi = match k % 4 {
                0 => Vector3::zeros(),
                1 => vec3(&mut rng, 2.0),
                _ => vec3(&mut rng, 0.05),
            };
            (kin, xi, law)
        })
        .collect()
}

fn close(a: Vector3<f64>, b: Vector3<f64>, scale: f64, tol: f64) -> bool {
    (a - b).norm() <= tol * scale.max(1e-300)
}

#[test]
fn every_shader_compiles_in_both_precisions() {
    for p in [Precision::F64, Precision::F32] {
        let ctx = common::context(p);
        // Building an ensemble compiles the step module and makes a pipeline per entry point.
        let sim = common::sheared(60, 0.5, 0.3, 1.0, 1e-2, 3, 0);
        let e = GpuEnsemble::new(
            &ctx,
            &[&sim],
            EnsembleOptions {
                precision: p,
                ..Default::default()
            },
        );
        assert!(e.is_ok(), "{p:?}: {:?}", e.err());
        let plan = e.as_ref().unwrap().plan();
        assert!(step_source(plan).contains("fn pair_forces"));
        assert!(probe_source(p).contains("fn probe_pairs"));
        let pairs = random_pairs(4, 1);
        probe_pairs(&ctx, p, &pairs).expect("probe module compiles");
    }
}

#[test]
fn closest_points_and_contact_law_match_the_core_in_f64() {
    let ctx = common::context(Precision::F64);
    let pairs = random_pairs(4000, 7);
    let gpu = probe_pairs(&ctx, Precision::F64, &pairs).unwrap();
    let (mut touching, mut sliding) = (0, 0);
    for (k, ((kin, xi0, law), g)) in pairs.iter().zip(&gpu).enumerate() {
        let (s, t) = closest_points_segment_segment_rel(&kin.branch, &kin.u_i, kin.h_i, &kin.u_j, kin.h_j);
        let hs = kin.h_i.max(kin.h_j).max(1.0);
        assert!((g.s - s).abs() <= 1e-12 * hs && (g.t - t).abs() <= 1e-12 * hs, "pair {k}: ({}, {}) vs ({s}, {t})", g.s, g.t);
        let mut xi = *xi0;
        let cpu = contact_force(kin, law, &mut xi);
        assert_eq!(g.touching, cpu.is_some(), "pair {k}: contact set differs");
        let Some(c) = cpu else {
            assert_eq!(g.xi, Vector3::zeros(), "pair {k}: an open pair forgets its history");
            continue;
        };
        touching += 1;
        sliding += c.sliding as usize;
        assert_eq!(g.sliding, c.sliding, "pair {k}");
        let f = c.force().norm();
        assert!((g.overlap - c.overlap).abs() <= 1e-12 * c.overlap.max(1e-3), "pair {k}");
        assert!(close(g.normal, c.normal, 1.0, 1e-12), "pair {k}: normal");
        assert!(close(g.lever_i, c.lever_i, c.lever_i.norm(), 1e-12), "pair {k}: lever");
        assert!(close(g.f_n, c.f_n(), f, 1e-12), "pair {k}: f_n {} vs {}", g.f_n, c.f_n());
        assert!(close(g.f_t, c.f_t, f, 1e-12), "pair {k}: f_t {} vs {}", g.f_t, c.f_t);
        assert!(close(g.xi, xi, xi.norm(), 1e-12), "pair {k}: xi");
        let tg = g.lever_i.cross(&(g.f_n + g.f_t));
        assert!(close(tg, c.torque_i(), f * c.lever_i.norm(), 1e-12), "pair {k}: torque");
    }
    // The sample must exercise what it claims to.
    assert!(touching > 1000 && sliding > 50, "{touching} touching, {sliding} sliding");
}

#[test]
fn contact_law_in_f32_is_within_its_precision() {
    let ctx = common::context(Precision::F32);
    let pairs = random_pairs(2000, 8);
    let gpu = probe_pairs(&ctx, Precision::F32, &pairs).unwrap();
    let mut worst: f64 = 0.0;
    for ((kin, xi0, law), g) in pairs.iter().zip(&gpu) {
        let mut xi = *xi0;
        // Pairs within f32 rounding of touching may differ; the rest must agree.
        if let (Some(c), true) = (contact_force(kin, law, &mut xi), g.touching)
            && c.overlap > 1e-4
        {
            let f = c.force().norm();
            worst = worst.max((g.f_n + g.f_t - c.force()).norm() / f);
        }
    }
    println!("f32 contact force, largest relative error: {worst:.2e}");
    assert!(worst < 1e-2, "{worst}");
}

/// Pairs in one of two sorted lists only.
fn symmetric_difference(a: &[(u32, u32)], b: &[(u32, u32)]) -> Vec<(u32, u32)> {
    let (sa, sb): (std::collections::BTreeSet<_>, std::collections::BTreeSet<_>) =
        (a.iter().copied().collect(), b.iter().copied().collect());
    sa.symmetric_difference(&sb).copied().collect()
}

/// Distance between the surfaces of particles i and j of `sim` (negative: the overlap).
fn surface_gap(sim: &spherocyl_core::Simulation, i: u32, j: u32) -> f64 {
    let (i, j) = (i as usize, j as usize);
    let s = sim.state();
    let branch = sim.domain().minimum_image(&(s.positions()[i] - s.positions()[j])).0;
    let (u_i, u_j) = (s.axes()[i], s.axes()[j]);
    let (h_i, h_j) = (0.5 * s.lengths()[i], 0.5 * s.lengths()[j]);
    let (p, q) = closest_points_segment_segment_rel(&branch, &u_i, h_i, &u_j, h_j);
    (branch + u_i * p - u_j * q).norm() - 0.5 * (s.diameters()[i] + s.diameters()[j])
}

#[test]
fn one_step_forces_torques_and_contacts_match_the_core() {
    let ctx = common::context(Precision::F64);
    for (ar, mu) in [(0.0, 1.0), (1.0, 0.5), (2.0, 0.0)] {
        let mut cpu = common::sheared(300, ar, 0.6, mu, 1e-2, 11, 300);
        let mut gpu = GpuEnsemble::new(&ctx, &[&cpu], EnsembleOptions::default()).unwrap();
        cpu.step_recording().unwrap();
        gpu.run(1).unwrap();
        let got = gpu.download(0).unwrap();
        let (sc, sg) = (cpu.state(), got.state());
        let (fc, fg) = (sc.forces(), sg.forces());
        let (tc, tg) = (sc.torques(), sg.torques());
        let fs = fc.iter().map(|f| f.norm()).fold(0.0, f64::max);
        let ts = tc.iter().map(|t| t.norm()).fold(0.0, f64::max).max(1e-300);
        // A torque moves with its contacts' closest points, and those of nearly parallel
        // spines are ill-conditioned: the spine parameter moves by the rounding of the
        // inputs times 1 / (1 - cos^2) of the angle between the axes (the probe test above
        // allows 1e-12 half-lengths for random pairs). So each particle's torque may differ
        // by its contacts' forces times that conditioning, on top of 1e-12 of the largest.
        let mut t_tol = vec![1e-12 * ts; fc.len()];
        for c in cpu.contacts().unwrap() {
            let (i, j) = (c.i as usize, c.j as usize);
            let cos = sc.axes()[i].dot(&sc.axes()[j]);
            let h = (0.5 * sc.lengths()[i].max(sc.lengths()[j])).max(1.0);
            let moved = 1e-13 * h * c.force().norm() / (1.0 - cos * cos).max(1e-12);
            t_tol[i] += moved;
            t_tol[j] += moved;
        }
        for i in 0..fc.len() {
            assert!((fc[i] - fg[i]).norm() <= 1e-12 * fs, "AR {ar}: force {i}: {} vs {}", fc[i], fg[i]);
            assert!((tc[i] - tg[i]).norm() <= t_tol[i], "AR {ar}: torque {i}: {} vs {} (largest {ts})", tc[i], tg[i]);
        }
        // The contact sets and the lists agree but for pairs within rounding of touching or
        // of the list's cut (none on lavapipe; an FMA-contracting driver rounds one step's
        // drift apart by about an ulp).
        let want: Vec<(u32, u32)> = cpu.contacts().unwrap().iter().map(|c| (c.i, c.j)).collect();
        assert!(want.len() > 300, "AR {ar}: a dense system ({} contacts)", want.len());
        let (a, b) = (cpu.checkpoint(), got.checkpoint());
        for (i, j) in symmetric_difference(&gpu.touching_pairs(0).unwrap(), &want) {
            let gap = surface_gap(&cpu, i, j);
            assert!(gap.abs() < 1e-12, "AR {ar}: contact ({i}, {j}) {gap:e} from touching");
        }
        // The listed pairs in the user's indices, each spring seen from the lower one (the
        // CPU sorts its particles at a rebuild; the device keeps the order it was given).
        let springs = |c: &spherocyl_core::SimulationCheckpoint| {
            let user = |i: u32| c.order.get(i as usize).copied().unwrap_or(i);
            let mut v: Vec<((u32, u32), Vector3<f64>)> = c
                .pair_owner
                .iter()
                .zip(&c.pair_partner)
                .zip(&c.pair_history)
                .map(|((&i, &j), h)| {
                    let (a, b, h) = (user(i), user(j), Vector3::from(*h));
                    if a < b { ((a, b), h) } else { ((b, a), -h) }
                })
                .collect();
            v.sort_unstable_by_key(|p| p.0);
            v
        };
        let (sa, sb) = (springs(&a), springs(&b));
        let pairs = |s: &[((u32, u32), Vector3<f64>)]| s.iter().map(|p| p.0).collect::<Vec<_>>();
        let (pa, pb) = (pairs(&sa), pairs(&sb));
        for (i, j) in symmetric_difference(&pa, &pb) {
            let gap = surface_gap(&cpu, i, j) - cpu.params().skin;
            assert!(gap.abs() < 1e-12, "AR {ar}: listed pair ({i}, {j}) {gap:e} from the cut");
        }
        if pa != pb {
            continue;
        }
        let hs = sa.iter().map(|p| p.1.norm()).fold(0.0, f64::max);
        if mu > 0.0 {
            assert!(hs > 0.0, "AR {ar}: histories are loaded");
        }
        for ((p, x), (_, y)) in sa.iter().zip(&sb) {
            assert!((x - y).norm() <= 1e-12 * hs.max(1e-300), "AR {ar}: spring of {p:?}");
        }
    }
}

#[test]
fn a_missing_adapter_is_a_clear_error_not_a_hang() {
    let t = std::time::Instant::now();
    let e = spherocyl_gpu::GpuContext::new(&spherocyl_gpu::ContextOptions {
        adapter: Some("no-such-gpu".into()),
        ..Default::default()
    })
    .unwrap_err()
    .to_string();
    assert!(e.contains("looked for") && e.contains("no-such-gpu") && e.contains("found"), "{e}");
    assert!(t.elapsed().as_secs() < 30);
}

#[test]
fn bad_ensemble_options_are_refused_by_name() {
    let ctx = common::context(Precision::F64);
    let sim = common::sheared(60, 0.5, 0.3, 1.0, 1e-2, 3, 0);
    let e = GpuEnsemble::new(&ctx, &[&sim], EnsembleOptions { row_capacity: Some(1), ..Default::default() })
        .unwrap_err()
        .to_string();
    assert!(e.contains("row_capacity"), "{e}");
    let e = GpuEnsemble::new(&ctx, &[], EnsembleOptions::default()).unwrap_err().to_string();
    assert!(e.contains("systems"), "{e}");
    let e = GpuEnsemble::new(&ctx, &[&sim], EnsembleOptions { steps_per_submit: 0, ..Default::default() })
        .unwrap_err()
        .to_string();
    assert!(e.contains("steps_per_submit"), "{e}");
}
