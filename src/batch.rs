//! A sweep's shear points as one batched ensemble on the GPU: every point keeps its own run
//! file, checkpoint and protocol, and all of them advance in the same dispatches.
//!
//! Each point is started (preparation, velocity profile, sample 0, snapshot 0) or resumed from
//! its checkpoint on the CPU, then copied to the device. At each step every point's protocol
//! says whether it needs a recorded step; the batch records when any does, and each protocol
//! then takes its sample, snapshot or end from the same read-back. A finished point is
//! retired from the batch and its results written; a point that fails (unstable, a neighbour
//! row overflow) is retired with its error while the others go on. Checkpoints of every live
//! point are written on the wall-clock interval and on a stop signal; a resumed batch gives
//! the trajectories an uninterrupted one gives (the systems of a batch are independent).

use std::sync::atomic::Ordering;
use std::time::Instant;

use spherocyl_core::Simulation;
use spherocyl_core::protocol::{ShearRun, prepare_random};
use spherocyl_gpu::{EnsembleOptions, GpuBatch, GpuError, Precision};

use crate::config::{Config, ProtocolKind};
use crate::io::{
    H5mdWriter, ProtocolState, checkpoint_path, read_checkpoint,
};
use crate::run::{
    Outcome, Report, RunEngine, RunError, RunOptions, Running, checkpoint, describe, gpu_context,
    results_complete, write_results,
};

/// Opens (resuming from its checkpoint) or starts one point, on the CPU, up to its sample 0.
fn open_point(config: &Config) -> Result<Running, RunError> {
    let kind = ProtocolKind::Shear;
    let path = config.output.path.clone();
    let ckpt = checkpoint_path(&path);
    if ckpt.exists() {
        let c = read_checkpoint(&ckpt)?;
        let writer = H5mdWriter::reopen(&path, c.samples, c.stages, c.snapshots)?;
        return Ok(Running {
            kind,
            config: config.clone(),
            config_toml: c.config_toml,
            sim: RunEngine::Cpu(Simulation::restore(c.sim)?),
            protocol: c.protocol,
            writer,
            wall_seconds: c.wall_seconds,
            timed_steps: c.timed_steps,
            backend_label: None,
        });
    }
    config.validate(kind)?;
    let config_toml = config.to_toml();
    let mut writer = H5mdWriter::create(&path, &config_toml, kind.name(), config.system.n, true)?;
    let (state, bx) = prepare_random(&config.system)?;
    let mut sim = Simulation::with_box(state, bx, config.dynamics)?;
    let mut run = ShearRun::new(config.shear, None)?;
    run.start(&mut sim, &mut writer)?;
    Ok(Running {
        kind,
        config: config.clone(),
        config_toml,
        sim: RunEngine::Cpu(sim),
        protocol: ProtocolState::Shear(run),
        writer,
        wall_seconds: 0.0,
        timed_steps: 0,
        backend_label: None,
    })
}

fn shear(run: &mut Running) -> &mut ShearRun {
    match &mut run.protocol {
        ProtocolState::Shear(r) => r,
        ProtocolState::Compress(_) => unreachable!("batches hold shear runs"),
    }
}

/// Refreshes a point's CPU mirror from the device.
fn pull(batch: &mut GpuBatch, b: usize, run: &mut Running) -> Result<(), RunError> {
    let sim = batch
        .ensemble()
        .download(b)
        .map_err(|e| RunError::Backend(e.to_string()))?;
    run.sim = RunEngine::Cpu(sim);
    Ok(())
}

/// Retires, with its error, every live system that the device reports in trouble (unstable,
/// a neighbour row outgrown); an error of the device itself stops the batch.
fn retire_failures(
    batch: &mut GpuBatch,
    active: &mut [bool],
    mut fail: impl FnMut(usize, RunError),
) -> Result<(), RunError> {
    while let Err(e) = batch.ensemble().check() {
        let b = match &e {
            GpuError::Unstable { system, .. } | GpuError::RowOverflow { system, .. } => *system,
            _ => return Err(RunError::Backend(e.to_string())),
        };
        active[b] = false;
        let _ = batch.retire(b);
        fail(b, RunError::Backend(e.to_string()));
    }
    Ok(())
}

/// Runs the shear points `configs` as one ensemble in `precision`. Returns each point's
/// outcome, in order.
pub fn run_batch(
    configs: &[Config],
    precision: Precision,
    opts: &RunOptions,
) -> Result<Vec<Result<Outcome, RunError>>, RunError> {
    let quiet = opts.report == Report::Quiet;
    let mut outcomes: Vec<Option<Result<Outcome, RunError>>> = Vec::with_capacity(configs.len());
    let mut runs: Vec<Option<Running>> = Vec::new();
    for c in configs {
        if results_complete(&c.output.path) {
            outcomes.push(Some(Ok(Outcome::AlreadyFinished)));
            runs.push(None);
            continue;
        }
        match open_point(c) {
            Ok(r) => {
                outcomes.push(None);
                runs.push(Some(r));
            }
            Err(e) => {
                outcomes.push(Some(Err(e)));
                runs.push(None);
            }
        }
    }
    // The live points, in the batch's order.
    let live: Vec<usize> = (0..runs.len()).filter(|&k| runs[k].is_some()).collect();
    if live.is_empty() {
        return Ok(outcomes.into_iter().map(|o| o.expect("decided")).collect());
    }
    let ctx = gpu_context(precision)?;
    let adapter = ctx.describe();
    let sims: Vec<Simulation> = live
        .iter()
        .map(|&k| match &mut runs[k].as_mut().expect("live").sim {
            RunEngine::Cpu(s) => s.clone(),
            RunEngine::Gpu(..) => unreachable!("opened on the CPU"),
        })
        .collect();
    let particles: usize = sims.iter().map(|s| s.state().len()).sum();
    let mut batch = GpuBatch::new(
        &ctx,
        sims,
        EnsembleOptions {
            precision,
            ..Default::default()
        },
    )
    .map_err(|e| RunError::Backend(e.to_string()))?;
    if !quiet {
        eprintln!(
            "batch of {} runs, {particles} particles, on {adapter} ({})",
            live.len(),
            precision.name()
        );
    }
    let interval = configs
        .iter()
        .map(|c| c.output.checkpoint_interval)
        .fold(f64::INFINITY, f64::min);
    let label = format!("gpu ({} batch of {}): {adapter}", precision.name(), live.len());
    for &k in &live {
        runs[k].as_mut().expect("live").backend_label = Some(label.clone());
    }
    let mut active = vec![true; live.len()];
    let mut last_checkpoint = Instant::now();
    let t0 = Instant::now();
    let mut steps = 0u64;
    let fail = |outcomes: &mut Vec<Option<Result<Outcome, RunError>>>, k: usize, e: RunError| {
        if !quiet {
            eprintln!("{}: failed: {e}", configs[k].output.path.display());
        }
        outcomes[k] = Some(Err(e));
    };
    loop {
        let t_chunk = Instant::now();
        // Decide this step for every live point.
        let mut record = false;
        let mut finishing = Vec::new();
        for (b, &k) in live.iter().enumerate() {
            if !active[b] {
                continue;
            }
            let p = *batch.ensemble().params(b);
            let step = batch.ensemble().step_count(b);
            match shear(runs[k].as_mut().expect("live")).next_step(&p, step) {
                Ok(Some(r)) => record |= r,
                Ok(None) => finishing.push(b),
                Err(e) => {
                    active[b] = false;
                    let _ = batch.retire(b);
                    fail(&mut outcomes, k, e.into());
                }
            }
        }
        if !finishing.is_empty() {
            // Read finished points back from a sound device state: retire any system in
            // trouble first.
            retire_failures(&mut batch, &mut active, |b, e| fail(&mut outcomes, live[b], e))?;
            for b in finishing {
                if !active[b] {
                    continue;
                }
                active[b] = false;
                let k = live[b];
                let run = runs[k].as_mut().expect("live");
                let done = batch
                    .retire(b)
                    .map_err(|e| RunError::Backend(e.to_string()))
                    .and_then(|_| pull(&mut batch, b, run))
                    .and_then(|_| write_results(run));
                match done {
                    Ok(()) => {
                        let _ = std::fs::remove_file(checkpoint_path(run.writer.path()));
                        if !quiet {
                            eprintln!("finished: {}", run.writer.path().display());
                        }
                        outcomes[k] = Some(Ok(Outcome::Finished));
                    }
                    Err(e) => fail(&mut outcomes, k, e),
                }
            }
        }
        if !active.iter().any(|&a| a) {
            break;
        }
        batch.step(record);
        steps += 1;
        if record {
            // A system in trouble is retired with its error; the others go on.
            retire_failures(&mut batch, &mut active, |b, e| fail(&mut outcomes, live[b], e))?;
        }
        for (b, &k) in live.iter().enumerate() {
            if !active[b] {
                continue;
            }
            let run = runs[k].as_mut().expect("live");
            let r = match &mut run.protocol {
                ProtocolState::Shear(r) => r.after_step(&mut batch.view(b), &mut run.writer),
                ProtocolState::Compress(_) => unreachable!("batches hold shear runs"),
            };
            run.timed_steps += 1;
            if let Err(e) = r {
                active[b] = false;
                let _ = batch.retire(b);
                fail(&mut outcomes, k, e.into());
            }
        }
        let dt = t_chunk.elapsed().as_secs_f64();
        for (b, &k) in live.iter().enumerate() {
            if active[b] {
                runs[k].as_mut().expect("live").wall_seconds += dt;
            }
        }
        if steps % 1000 == 0 {
            if opts.poll.as_ref().is_some_and(|p| p()) {
                opts.stop.store(true, Ordering::SeqCst);
            }
            let stop = opts.stop.load(Ordering::SeqCst);
            if stop || last_checkpoint.elapsed().as_secs_f64() >= interval {
                retire_failures(&mut batch, &mut active, |b, e| fail(&mut outcomes, live[b], e))?;
                for (b, &k) in live.iter().enumerate() {
                    if active[b] {
                        let run = runs[k].as_mut().expect("live");
                        pull(&mut batch, b, run)?;
                        checkpoint(run)?;
                    }
                }
                last_checkpoint = Instant::now();
            }
            if stop {
                for (b, &k) in live.iter().enumerate() {
                    if active[b] {
                        outcomes[k] = Some(Ok(Outcome::Interrupted));
                    }
                }
                if !quiet {
                    eprintln!("interrupted: checkpoints written; run the sweep again to continue");
                }
                break;
            }
            if opts.report == Report::Lines && steps % 10_000 == 0 {
                let rate = steps as f64 * particles as f64 / t0.elapsed().as_secs_f64();
                let first = live.iter().zip(&active).find(|(_, a)| **a).map(|(&k, _)| k);
                if let Some(k) = first {
                    eprintln!(
                        "batch step {steps}: {} running, {rate:.3e} particle-steps/s; {}: {}",
                        active.iter().filter(|&&a| a).count(),
                        configs[k].output.path.display(),
                        describe(runs[k].as_ref().expect("live"))
                    );
                }
            }
        }
    }
    Ok(outcomes
        .into_iter()
        .map(|o| o.unwrap_or(Ok(Outcome::Interrupted)))
        .collect())
}
