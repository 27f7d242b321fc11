//! The core's shear protocol driven on the device: steady-state statistics against the CPU,
//! batched protocols against single ones.

mod common;

use std::sync::Arc;

use spherocyl_core::protocol::{NullSink, ShearParams, ShearRun};
use spherocyl_core::Simulation;
use spherocyl_gpu::{EnsembleOptions, GpuBatch, GpuSimulation, Precision};

fn shear_params(strain: f64) -> ShearParams {
    ShearParams {
        transient: 0.5,
        strain,
        sample_interval: 0.01,
        snapshot_interval: 0.0,
        blocks: 10,
        ..Default::default()
    }
}

fn system(n: usize, ar: f64, phi: f64, mu: f64, rate: f64, seed: u64) -> Simulation {
    common::sheared(n, ar, phi, mu, rate, seed, 0)
}

#[test]
fn steady_shear_stress_and_s2_agree_with_the_cpu_within_error_bars() {
    let ctx = Arc::new(common::context(Precision::F64));
    let sim = system(200, 1.0, 0.5, 1.0, 2e-2, 21);
    let mut cpu_run = ShearRun::new(shear_params(2.5), None).unwrap();
    let mut cpu = sim.clone();
    while !cpu_run.advance(&mut cpu, 100_000, &mut NullSink).unwrap() {}
    let mut gpu_run = ShearRun::new(shear_params(2.5), None).unwrap();
    // Another realisation of the same system (seed), so that the comparison is statistical.
    let other = system(200, 1.0, 0.5, 1.0, 2e-2, 22);
    let mut gpu = GpuSimulation::new(ctx, other, EnsembleOptions::default()).unwrap();
    while !gpu_run.advance(&mut gpu, 100_000, &mut NullSink).unwrap() {}
    let (a, b) = (cpu_run.results(), gpu_run.results());
    assert_eq!(a.samples, b.samples);
    for name in ["shear_stress", "pressure", "coordination_number"] {
        let (ma, ea) = a.get(name).unwrap();
        let (mb, eb) = b.get(name).unwrap();
        let z = (ma - mb).abs() / (ea * ea + eb * eb).sqrt();
        println!("{name}: cpu {ma:.4e} ± {ea:.1e}, gpu {mb:.4e} ± {eb:.1e}, {z:.2} sigma");
        // Four combined standard errors: five comparisons, each error itself from 10 blocks.
        assert!(ea > 0.0 && eb > 0.0 && z < 4.0, "{name}: {z} sigma apart");
    }
    let z = (a.s2 - b.s2).abs() / (a.s2_error.powi(2) + b.s2_error.powi(2)).sqrt();
    println!("S2: cpu {:.4} ± {:.1e}, gpu {:.4} ± {:.1e}, {z:.2} sigma", a.s2, a.s2_error, b.s2, b.s2_error);
    assert!(z < 4.0, "S2 {z} sigma apart");
}

#[test]
fn batched_shear_runs_equal_the_same_runs_one_by_one() {
    let ctx = Arc::new(common::context(Precision::F64));
    // Different AR, mu, phi, rates (so different sample and end steps) and sizes.
    let systems = vec![
        system(150, 0.0, 0.55, 1.0, 3e-2, 31),
        system(200, 1.0, 0.5, 0.0, 2e-2, 32),
        system(120, 2.0, 0.45, 0.5, 5e-2, 33),
    ];
    let params = shear_params(0.3);
    // Each run started on the CPU (profile, sample 0), then batched.
    let mut runs: Vec<ShearRun> = Vec::new();
    let mut started = Vec::new();
    for s in &systems {
        let mut r = ShearRun::new(params, None).unwrap();
        let mut s = s.clone();
        r.start(&mut s, &mut NullSink).unwrap();
        runs.push(r);
        started.push(s);
    }
    let mut batch = GpuBatch::new(&ctx, started, EnsembleOptions::default()).unwrap();
    let mut live = vec![true; runs.len()];
    while live.iter().any(|&l| l) {
        let mut record = false;
        for b in 0..runs.len() {
            if !live[b] {
                continue;
            }
            let p = *batch.ensemble().params(b);
            match runs[b].next_step(&p, batch.ensemble().step_count(b)).unwrap() {
                None => {
                    live[b] = false;
                    batch.retire(b).unwrap();
                }
                Some(r) => record |= r,
            }
        }
        if !live.iter().any(|&l| l) {
            break;
        }
        batch.step(record);
        for b in 0..runs.len() {
            if live[b] {
                runs[b].after_step(&mut batch.view(b), &mut NullSink).unwrap();
            }
        }
    }
    for (b, s) in systems.into_iter().enumerate() {
        let mut alone = GpuSimulation::new(
            ctx.clone(),
            s,
            EnsembleOptions {
                row_capacity: Some(batch.ensemble().row_capacity()),
                ..Default::default()
            },
        )
        .unwrap();
        let mut r = ShearRun::new(params, None).unwrap();
        while !r.advance(&mut alone, 100_000, &mut NullSink).unwrap() {}
        assert_eq!(r.samples.len(), runs[b].samples.len(), "system {b}");
        assert_eq!(r.samples, runs[b].samples, "system {b}: batched samples differ");
        assert_eq!(r.results(), runs[b].results());
    }
}

#[test]
fn pressure_control_is_refused_on_the_device_with_a_clear_error() {
    let ctx = Arc::new(common::context(Precision::F64));
    let mut gpu = GpuSimulation::new(ctx, system(100, 0.5, 0.4, 1.0, 1e-2, 3), EnsembleOptions::default()).unwrap();
    let mut run = ShearRun::new(shear_params(0.2), Some(Default::default())).unwrap();
    let e = run.advance(&mut gpu, 1000, &mut NullSink).unwrap_err().to_string();
    assert!(e.contains("backend") && e.contains("CPU"), "{e}");
}
