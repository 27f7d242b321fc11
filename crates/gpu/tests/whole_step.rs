//! Whole steps on the device against the core: trajectories of dense sheared systems, batched
//! ensembles against the same systems one by one, the f32 error.

mod common;

use nalgebra::Vector3;
use spherocyl_core::Simulation;
use spherocyl_core::observables::fabric_tensor;
use spherocyl_gpu::{EnsembleOptions, GpuEnsemble, Precision};

/// Largest difference of positions (minimum image) and of velocities between two runs.
fn position_difference(a: &Simulation, b: &Simulation) -> f64 {
    let bx = a.domain();
    a.state()
        .positions()
        .iter()
        .zip(b.state().positions())
        .map(|(x, y)| bx.minimum_image(&(x - y)).0.norm())
        .fold(0.0, f64::max)
}

fn max_diff(a: &[Vector3<f64>], b: &[Vector3<f64>]) -> f64 {
    a.iter().zip(b).map(|(x, y)| (x - y).norm()).fold(0.0, f64::max)
}

/// How far 200 steps of `sim` carry a change of one ulp in every position: what differences
/// of rounding (an FMA contraction, another order of a sum) grow to.
fn growth_of_one_ulp(sim: &Simulation, steps: u64) -> f64 {
    let mut c = sim.checkpoint();
    for r in &mut c.position {
        r[0] = r[0].next_up();
    }
    let (mut a, mut b) = (sim.clone(), Simulation::restore(c).unwrap());
    a.run(steps).unwrap();
    b.run(steps).unwrap();
    position_difference(&a, &b)
}

/// Positions, velocities and orientations within 1e-9 of the core after 200 steps (lavapipe:
/// 3.5e-14). A driver that contracts a * b + c into one FMA (naga asks for no
/// `NoContraction`) rounds differently at every step, by about an ulp per operation; the test
/// measures what one ulp in every position grows to in the same 200 steps and asserts that a
/// hundred ulps injected at each of the 200 steps would still be within the tolerance. Only
/// what involves no rounding is asserted equal: step counts, and the offset, one f64 addition
/// of the same operands per step (exact wherever f64 addition is IEEE, as on NVIDIA GPUs).
/// Box crossings depend on where positions fall against a face: they may differ by one for a
/// particle that was within the rounding difference of a face when it crossed.
#[test]
fn two_hundred_steps_of_dense_shear_follow_the_core_in_f64() {
    let ctx = common::context(Precision::F64);
    for (ar, mu, phi) in [(1.0, 1.0, 0.6), (0.0, 0.5, 0.62), (2.0, 0.0, 0.5)] {
        let mut cpu = common::sheared(400, ar, phi, mu, 3e-2, 5, 200);
        let growth = growth_of_one_ulp(&cpu, 200);
        assert!(200.0 * 100.0 * growth < 1e-9, "AR {ar}: one ulp grows to {growth:.1e} in 200 steps");
        let builds0 = cpu.neighbors().builds();
        let mut gpu = GpuEnsemble::new(&ctx, &[&cpu], EnsembleOptions::default()).unwrap();
        cpu.run(200).unwrap();
        gpu.run(200).unwrap();
        let got = gpu.download(0).unwrap();
        let dr = position_difference(&cpu, &got);
        let dv = max_diff(cpu.state().velocities(), got.state().velocities());
        let dq = cpu
            .state()
            .orientations()
            .iter()
            .zip(got.state().orientations())
            .map(|(p, q)| (p - q).norm())
            .fold(0.0, f64::max);
        println!("AR {ar} mu {mu}: |dr| {dr:.2e} |dv| {dv:.2e} |dq| {dq:.2e}; one ulp grows to {growth:.1e}");
        assert!(dr < 1e-9, "AR {ar}: positions differ by {dr}");
        assert!(dv < 1e-9 && dq < 1e-9, "AR {ar}: {dv} {dq}");
        assert_eq!(got.step_count(), cpu.step_count());
        assert_eq!(got.domain().offset(), cpu.domain().offset(), "the same Lees-Edwards offset");
        let (ig, ic) = (got.state().images().to_vec(), cpu.state().images().to_vec());
        let crossed_apart: Vec<usize> = (0..ic.len()).filter(|&i| ig[i] != ic[i]).collect();
        assert!(crossed_apart.len() <= 1, "AR {ar}: box crossings differ for {crossed_apart:?}");
        for &i in &crossed_apart {
            let d: i32 = (0..3).map(|a| (ig[i][a] - ic[i][a]).abs()).sum();
            assert_eq!(d, 1, "AR {ar}: particle {i} crossed one face at another step, no more");
        }
        // The device rebuilt its list (cell list, rows, history carried) along the way.
        assert!(gpu.builds(0).unwrap() > builds0, "AR {ar}: no rebuild in 200 steps");
    }
}

#[test]
fn a_batch_of_different_systems_equals_each_run_alone() {
    let ctx = common::context(Precision::F64);
    let systems = [
        common::sheared(200, 0.0, 0.55, 1.0, 1e-2, 1, 100),
        common::sheared(300, 1.0, 0.5, 0.5, 3e-3, 2, 100),
        common::sheared(150, 2.0, 0.45, 0.0, 2e-2, 3, 100),
        common::sheared(250, 0.5, 0.58, 1.0, -5e-3, 4, 100),
    ];
    let refs: Vec<&Simulation> = systems.iter().collect();
    let mut batch = GpuEnsemble::new(&ctx, &refs, EnsembleOptions::default()).unwrap();
    batch.run(300).unwrap();
    let together = batch.observe().unwrap();
    for (b, sim) in systems.iter().enumerate() {
        let mut alone = GpuEnsemble::new(
            &ctx,
            &[sim],
            EnsembleOptions {
                // Rows as long as the batch's, so that the layout is the same.
                row_capacity: Some(batch.row_capacity()),
                ..Default::default()
            },
        )
        .unwrap();
        alone.run(300).unwrap();
        let (x, y) = (batch.download_checkpoint(b).unwrap(), alone.download_checkpoint(0).unwrap());
        assert_eq!(x, y, "system {b}: the batch changed its trajectory");
        assert_eq!(together[b], alone.observe().unwrap()[0], "system {b}: observations");
    }
    // And the systems really differ from each other.
    let s: Vec<f64> = together.iter().map(|o| o.observation.shear_stress()).collect();
    assert!(s[0] != s[1] && s[1] != s[2], "{s:?}");
}

#[test]
fn an_inactive_system_keeps_its_state_while_the_others_run() {
    let ctx = common::context(Precision::F64);
    let a = common::sheared(120, 1.0, 0.5, 1.0, 1e-2, 6, 50);
    let b = common::sheared(120, 1.0, 0.5, 1.0, 1e-2, 7, 50);
    let mut e = GpuEnsemble::new(&ctx, &[&a, &b], EnsembleOptions::default()).unwrap();
    e.run(20).unwrap();
    let frozen = e.download_checkpoint(1).unwrap();
    e.set_active(1, false).unwrap();
    e.run(30).unwrap();
    assert_eq!(e.download_checkpoint(1).unwrap(), frozen);
    assert_eq!(e.step_count(0), a.step_count() + 50);
    assert_eq!(e.step_count(1), b.step_count() + 20);
}

#[test]
fn observations_reduced_on_the_device_match_the_core() {
    let ctx = common::context(Precision::F64);
    let mut cpu = common::sheared(300, 1.0, 0.58, 1.0, 1e-2, 9, 300);
    let mut gpu = GpuEnsemble::new(&ctx, &[&cpu], EnsembleOptions::default()).unwrap();
    cpu.run(50).unwrap();
    gpu.run(50).unwrap();
    let want = cpu.observe().unwrap();
    let got = &gpu.observe().unwrap()[0];
    let o = &got.observation;
    let rel = |a: f64, b: f64| (a - b).abs() / a.abs().max(b.abs()).max(1e-300);
    let (pw, pg) = (want.pressure_tensor, o.pressure_tensor);
    assert!((pw.kinetic - pg.kinetic).norm() <= 1e-9 * pw.kinetic.norm());
    assert!((pw.contact - pg.contact).norm() <= 1e-9 * pw.contact.norm());
    assert!(rel(want.shear_stress(), o.shear_stress()) < 1e-9);
    assert!((want.nematic - o.nematic).norm() < 1e-9);
    assert!(rel(want.s2, o.s2) < 1e-9);
    // Counts agree unless a pair is within rounding of touching (on lavapipe none is; a
    // driver that rounds 50 steps apart by ~1e-14 could move one pair across): each of them
    // may then be off by one, and the fractions and the fabric by one contact's weight.
    let (nw, ng) = (want.contacts.contacts, o.contacts.contacts);
    assert!(nw.abs_diff(ng) <= 1, "contacts {nw} vs {ng}");
    let one = if nw == ng { 1e-12 } else { 2.0 / nw as f64 };
    assert!(want.contacts.underconnected.abs_diff(o.contacts.underconnected) <= 2 * nw.abs_diff(ng));
    assert!(rel(want.contacts.side_end_ratio, o.contacts.side_end_ratio) < one);
    assert!(rel(want.contacts.sliding_fraction, o.contacts.sliding_fraction) < one.max(1e-12));
    let (ew, eg) = (want.energies, o.energies);
    for (a, b) in [
        (ew.translational, eg.translational),
        (ew.translational_peculiar, eg.translational_peculiar),
        (ew.rotational, eg.rotational),
        (ew.elastic_normal, eg.elastic_normal),
        (ew.elastic_tangential, eg.elastic_tangential),
    ] {
        assert!(rel(a, b) < 1e-9, "{a} vs {b}");
    }
    // The fabric of the same contacts, each pair once, summed in another order.
    let fabric = fabric_tensor(cpu.contacts().unwrap());
    assert_eq!(want.fabric, fabric);
    let df = (o.fabric - fabric).abs().max();
    println!("f64 fabric: largest entry error {df:.1e} over {} contacts", want.contacts.contacts);
    assert!(df < if nw == ng { 1e-14 } else { one }, "fabric {} vs {}", o.fabric, fabric);
    assert!((o.fabric.trace() - 1.0).abs() < 1e-13 && o.fabric.transpose() == o.fabric);
    assert_eq!((o.step, o.time, o.strain), (want.step, want.time, want.strain));
    let h = spherocyl_core::observables::beta_xy_histogram(cpu.state().axes(), 36);
    let w = 5.0;
    let moved: f64 = h.iter().zip(&got.beta_xy_histogram).map(|(a, b)| (a - b).abs()).sum::<f64>() * w * 300.0;
    assert!(moved <= 2.0, "beta histogram: {moved} counts in other bins");
    assert!(!got.nonfinite && got.max_overlap_ratio > 0.0 && got.max_overlap_ratio < 0.3);
}

#[test]
fn observations_reduced_on_the_device_in_f32_are_within_its_precision() {
    let ctx = common::context(Precision::F32);
    let mut cpu = common::sheared(300, 1.0, 0.58, 1.0, 1e-2, 9, 300);
    let options = EnsembleOptions { precision: Precision::F32, ..Default::default() };
    let mut gpu = GpuEnsemble::new(&ctx, &[&cpu], options).unwrap();
    cpu.run(1).unwrap();
    gpu.run(1).unwrap();
    let want = cpu.observe().unwrap();
    let o = gpu.observe().unwrap()[0].observation;
    let df = (o.fabric - want.fabric).abs().max();
    let dp = (o.pressure_tensor.contact - want.pressure_tensor.contact).abs().max() / want.pressure_tensor.contact.abs().max();
    println!(
        "f32 fabric: largest entry error {df:.1e}; contact pressure {dp:.1e} relative; contacts {} vs {}",
        o.contacts.contacts, want.contacts.contacts
    );
    assert!(df < 1e-6, "fabric {} vs {}", o.fabric, want.fabric);
    assert!(dp < 1e-3, "{dp}");
    assert!((o.fabric.trace() - 1.0).abs() < 1e-6);
}

#[test]
fn f32_trajectories_stay_close_for_a_short_time() {
    let ctx = common::context(Precision::F32);
    let mut cpu = common::sheared(300, 1.0, 0.58, 1.0, 1e-2, 12, 200);
    let mut gpu = GpuEnsemble::new(
        &ctx,
        &[&cpu],
        EnsembleOptions {
            precision: Precision::F32,
            ..Default::default()
        },
    )
    .unwrap();
    cpu.run(200).unwrap();
    gpu.run(200).unwrap();
    let got = gpu.download(0).unwrap();
    let dr = position_difference(&cpu, &got);
    let ds = (cpu.observe().map(|o| o.shear_stress()).unwrap() - gpu.observe().unwrap()[0].observation.shear_stress()).abs();
    println!("f32 after 200 steps: |dr| {dr:.2e}, |d sigma| {ds:.2e}");
    // Positions near 1e1 resolve to 1e-6 in f32; 200 steps of chaotic dynamics amplify it.
    assert!(dr < 1e-3, "{dr}");
}

#[test]
fn the_f32_offset_keeps_increments_far_below_its_rounding() {
    // At gd = 1e-6 one step moves the offset by about 1e-7, a fifth of an f32 ulp at 7: a
    // plain f32 running sum would not move at all.
    use spherocyl_core::{LeesEdwardsBox, PrepareParams, SimParams, prepare_random};
    let ctx = common::context(Precision::F32);
    let (state, bx) = prepare_random(&PrepareParams { n: 100, aspect_ratio: 0.5, phi: 0.4, seed: 2, ..Default::default() }).unwrap();
    let params = SimParams { shear_rate: 1e-6, ..Default::default() };
    let start = LeesEdwardsBox::new(bx.lengths(), 1e-6).unwrap().with_offset(7.3);
    let mut sim = Simulation::with_box(state, start, params).unwrap();
    sim.add_shear_profile();
    let mut exact = *sim.domain();
    let steps = 10_000;
    for _ in 0..steps {
        exact.advance(params.dt);
    }
    let mut gpu = GpuEnsemble::new(&ctx, &[&sim], EnsembleOptions { precision: Precision::F32, ..Default::default() }).unwrap();
    gpu.run(steps).unwrap();
    let got = gpu.download(0).unwrap();
    let moved = exact.offset() - sim.domain().offset();
    let err = (gpu.device_offset(0).unwrap() - exact.offset()).abs();
    assert_eq!(got.domain().offset(), exact.offset());
    println!("offset moved {moved:.3e}, f32 error {err:.1e}");
    assert!(moved > 5e-4, "{moved}");
    assert!(err < 2e-6, "the f32 offset is off by {err} after moving {moved}");
    assert_eq!(got.domain().strain_path(), exact.strain_path(), "the host keeps the strain path in f64");
}

#[test]
fn an_outgrown_neighbour_row_stops_the_system_with_a_named_error() {
    let ctx = common::context(Precision::F64);
    let sim = common::sheared(300, 1.0, 0.6, 1.0, 3e-2, 8, 0);
    // Rows exactly as long as the longest initial one: shear soon brings one more partner.
    let c = sim.checkpoint();
    let mut count = vec![0u32; 2 * sim.state().len()];
    for (&i, &j) in c.pair_owner.iter().zip(&c.pair_partner) {
        count[2 * i as usize] += 1;
        count[2 * j as usize + 1] += 1;
    }
    let longest = *count.iter().max().unwrap();
    let mut gpu = GpuEnsemble::new(&ctx, &[&sim], EnsembleOptions { row_capacity: Some(longest), ..Default::default() }).unwrap();
    match gpu.run(3000) {
        Err(spherocyl_gpu::GpuError::RowOverflow { system, needed, capacity }) => {
            assert_eq!((system, capacity), (0, longest));
            assert!(needed > capacity);
        }
        other => panic!("expected a row overflow, got {other:?}"),
    }
    // Nothing is read back from the void state: the error stands.
    let e = gpu.download(0).unwrap_err().to_string();
    assert!(e.contains("row capacity"), "{e}");
}

/// The device counts the whole turns of the offset as the core does, and adds them to the x
/// image counts of particles crossing the sheared boundary, so that the unwrapped positions
/// agree (they are continuous, so they agree even for a particle that crossed one step apart
/// by rounding). The offset starts just below Lx and turns within the first step.
#[test]
fn unwrapped_positions_and_offset_turns_follow_the_core() {
    for precision in [Precision::F64, Precision::F32] {
        let ctx = common::context(precision);
        let sim = common::sheared(300, 1.0, 0.55, 1.0, 1e-1, 6, 100);
        let mut c = sim.checkpoint();
        c.offset = c.lengths[0] - 1e-3;
        let mut cpu = Simulation::restore(c).unwrap();
        let opts = EnsembleOptions { precision, ..Default::default() };
        let mut gpu = GpuEnsemble::new(&ctx, &[&cpu], opts).unwrap();
        cpu.run(400).unwrap();
        gpu.run(400).unwrap();
        let got = gpu.download(0).unwrap();
        assert!(cpu.domain().turns() >= 1);
        assert_eq!(got.domain().turns(), cpu.domain().turns(), "{precision:?}: the same turns");
        let crossed = cpu.state().images().iter().filter(|k| k[1] != 0).count();
        assert!(crossed >= 1, "{precision:?}: no particle crossed the sheared boundary");
        let (a, b) = (cpu.state().unwrapped_positions(cpu.domain()), got.state().unwrapped_positions(got.domain()));
        let d = a
            .iter()
            .zip(&b)
            .map(|(x, y)| (Vector3::from(*x) - Vector3::from(*y)).norm())
            .fold(0.0, f64::max);
        let tol = if precision == Precision::F64 { 1e-9 } else { 1e-2 };
        println!("{precision:?}: {crossed} particles in another y image, unwrapped positions within {d:.1e}");
        assert!(d < tol, "{precision:?}: unwrapped positions differ by {d}");
    }
}
