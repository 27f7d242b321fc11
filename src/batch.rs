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
use spherocyl_gpu::{EnsembleOptions, GpuBatch, GpuContext, GpuError, Precision};

use crate::config::{Config, ProtocolKind};
use crate::io::{
    H5mdWriter, ProtocolState, checkpoint_path, read_checkpoint,
};
use crate::run::{
    Outcome, Report, RunEngine, RunError, RunOptions, Running, checkpoint, gpu_context,
    results_complete, write_results,
};

/// Opens (resuming from its checkpoint) or starts one point, on the CPU, up to its sample 0.
fn open_point(config: &Config) -> Result<Running, RunError> {
    let kind = ProtocolKind::Shear;
    let path = config.output.path.clone();
    let ckpt = checkpoint_path(&path);
    if ckpt.exists() {
        let c = read_checkpoint(&ckpt)?;
        if c.kind != kind {
            return Err(RunError::Backend(format!(
                "{}: a checkpoint of a `{}` run; the GPU batch runs `shear`",
                ckpt.display(),
                c.kind.name()
            )));
        }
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

/// Particles that one ensemble can hold on `ctx` in `precision`: the pair outputs (particles x
/// row capacity x 10 reals) must fit one binding; rows of 40 slots are assumed (the paper's
/// dense systems need 24 to 32).
fn particle_budget(ctx: &GpuContext, precision: Precision) -> usize {
    let per_particle = 40 * 10 * precision.bytes() as u64;
    ((ctx.max_binding_bytes() / per_particle) as usize).max(1)
}

type Outcomes = Vec<Option<Result<Outcome, RunError>>>;

/// Runs the shear points `configs` on the GPU in `precision`, as few batched ensembles as the
/// device's buffers allow (each point keeps its own run file and checkpoint). Returns each
/// point's outcome, in order; an error is returned only when no device could be opened.
pub fn run_batch(
    configs: &[Config],
    precision: Precision,
    opts: &RunOptions,
) -> Result<Vec<Result<Outcome, RunError>>, RunError> {
    let ctx = gpu_context(precision)?;
    let mut outcomes: Outcomes = (0..configs.len()).map(|_| None).collect();
    let mut pending = Vec::new();
    for (k, c) in configs.iter().enumerate() {
        if results_complete(&c.output.path) {
            // A kill between the results and the removal of the checkpoint leaves a stale one.
            let _ = std::fs::remove_file(checkpoint_path(&c.output.path));
            outcomes[k] = Some(Ok(Outcome::AlreadyFinished));
        } else {
            pending.push(k);
        }
    }
    let budget = particle_budget(&ctx, precision);
    let mut chunks: Vec<Vec<usize>> = Vec::new();
    let mut filled = usize::MAX;
    for k in pending {
        let n = configs[k].system.n;
        if filled.saturating_add(n) > budget {
            chunks.push(Vec::new());
            filled = 0;
        }
        chunks.last_mut().expect("pushed").push(k);
        filled += n;
    }
    for chunk in chunks {
        run_chunk(&ctx, configs, &chunk, precision, opts, &mut outcomes);
    }
    Ok(outcomes
        .into_iter()
        .map(|o| o.unwrap_or(Ok(Outcome::Interrupted)))
        .collect())
}

/// Opens (in parallel: the preparations are independent) and runs the points `chunk` as one
/// ensemble, halving it if the device refuses its size.
fn run_chunk(
    ctx: &GpuContext,
    configs: &[Config],
    chunk: &[usize],
    precision: Precision,
    opts: &RunOptions,
    outcomes: &mut Outcomes,
) {
    use rayon::prelude::*;
    if opts.stop.load(Ordering::SeqCst) {
        return;
    }
    let opened: Vec<(usize, Result<Running, RunError>)> = chunk
        .par_iter()
        .map(|&k| (k, open_point(&configs[k])))
        .collect();
    let mut runs: Vec<(usize, Running)> = Vec::new();
    for (k, r) in opened {
        match r {
            Ok(r) => runs.push((k, r)),
            Err(e) => outcomes[k] = Some(Err(e)),
        }
    }
    if runs.is_empty() {
        return;
    }
    let sims: Vec<Simulation> = runs
        .iter_mut()
        .map(|(_, r)| match &mut r.sim {
            RunEngine::Cpu(s) => s.clone(),
            RunEngine::Gpu(..) => unreachable!("opened on the CPU"),
        })
        .collect();
    let options = EnsembleOptions {
        precision,
        row_capacity: opts.row_capacity,
        ..Default::default()
    };
    let batch = match GpuBatch::new(ctx, sims, options) {
        Ok(b) => b,
        Err(GpuError::Invalid { field, .. }) if field == "particles" && runs.len() > 1 => {
            // Too big for one binding: two halves (their points reopen from their files).
            let keys: Vec<usize> = runs.iter().map(|(k, _)| *k).collect();
            drop(runs);
            let (a, b) = keys.split_at(keys.len() / 2);
            run_chunk(ctx, configs, a, precision, opts, outcomes);
            run_chunk(ctx, configs, b, precision, opts, outcomes);
            return;
        }
        Err(e) => {
            for (k, _) in &runs {
                outcomes[*k] = Some(Err(RunError::Backend(e.to_string())));
            }
            return;
        }
    };
    let mut batch = batch;
    if let Err(e) = drive_chunk(ctx, &mut batch, &mut runs, configs, precision, opts, outcomes) {
        // The device itself failed: every point still running fails with it; the finished
        // ones keep their outcomes.
        for (k, _) in &runs {
            if outcomes[*k].is_none() {
                outcomes[*k] = Some(Err(RunError::Backend(e.to_string())));
            }
        }
    }
}

fn drive_chunk(
    ctx: &GpuContext,
    batch: &mut GpuBatch,
    runs: &mut [(usize, Running)],
    configs: &[Config],
    precision: Precision,
    opts: &RunOptions,
    outcomes: &mut Outcomes,
) -> Result<(), RunError> {
    let quiet = opts.report == Report::Quiet;
    let adapter = ctx.describe();
    let particles: usize = runs.iter().map(|(_, r)| r.sim.len()).sum();
    if !quiet {
        eprintln!(
            "batch of {} runs, {particles} particles, on {adapter} ({})",
            runs.len(),
            precision.name()
        );
    }
    let label = format!("gpu ({} batch of {}): {adapter}", precision.name(), runs.len());
    for (_, r) in runs.iter_mut() {
        r.backend_label = Some(label.clone());
    }
    let interval = runs
        .iter()
        .map(|(_, r)| r.config.output.checkpoint_interval)
        .fold(f64::INFINITY, f64::min);
    let mut active = vec![true; runs.len()];
    let mut last_checkpoint = Instant::now();
    let mut last_poll = Instant::now();
    let mut last_report = Instant::now();
    let t0 = Instant::now();
    let mut steps = 0u64;
    let fail = |outcomes: &mut Outcomes, k: usize, e: RunError| {
        if !quiet {
            eprintln!("{}: failed: {e}", configs[k].output.path.display());
        }
        outcomes[k] = Some(Err(e));
    };
    loop {
        let t_step = Instant::now();
        // Decide this step for every live point.
        let mut record = false;
        let mut finishing = Vec::new();
        for (b, (k, run)) in runs.iter_mut().enumerate() {
            if !active[b] {
                continue;
            }
            let p = *batch.ensemble().params(b);
            let step = batch.ensemble().step_count(b);
            match shear(run).next_step(&p, step) {
                Ok(Some(r)) => record |= r,
                Ok(None) => finishing.push(b),
                Err(e) => {
                    active[b] = false;
                    let _ = batch.retire(b);
                    fail(outcomes, *k, e.into());
                }
            }
        }
        if !finishing.is_empty() {
            // Read finished points back from a sound device state: retire any system in
            // trouble first.
            retire_failures(batch, &mut active, |b, e| fail(outcomes, runs[b].0, e))?;
            for b in finishing {
                if !active[b] {
                    continue;
                }
                active[b] = false;
                let (k, run) = &mut runs[b];
                let done = batch
                    .retire(b)
                    .map_err(|e| RunError::Backend(e.to_string()))
                    .and_then(|_| pull(batch, b, run))
                    .and_then(|_| write_results(run));
                match done {
                    Ok(()) => {
                        let _ = std::fs::remove_file(checkpoint_path(run.writer.path()));
                        if !quiet {
                            eprintln!("finished: {}", run.writer.path().display());
                        }
                        outcomes[*k] = Some(Ok(Outcome::Finished));
                    }
                    Err(e) => fail(outcomes, *k, e),
                }
            }
        }
        if !active.iter().any(|&a| a) {
            return Ok(());
        }
        batch.step(record);
        steps += 1;
        if record {
            // A system in trouble is retired with its error; the others go on.
            retire_failures(batch, &mut active, |b, e| fail(outcomes, runs[b].0, e))?;
        }
        for (b, (k, run)) in runs.iter_mut().enumerate() {
            if !active[b] {
                continue;
            }
            let r = match &mut run.protocol {
                ProtocolState::Shear(r) => r.after_step(&mut batch.view(b), &mut run.writer),
                ProtocolState::Compress(_) => unreachable!("batches hold shear runs"),
            };
            run.timed_steps += 1;
            if let Err(e) = r {
                active[b] = false;
                let _ = batch.retire(b);
                fail(outcomes, *k, e.into());
            }
        }
        let dt = t_step.elapsed().as_secs_f64();
        for (b, (_, run)) in runs.iter_mut().enumerate() {
            if active[b] {
                run.wall_seconds += dt;
            }
        }
        // Signals and the checkpoint clock, as often as the CPU driver looks at them.
        if last_poll.elapsed().as_secs_f64() < 0.05 {
            continue;
        }
        last_poll = Instant::now();
        if opts.poll.as_ref().is_some_and(|p| p()) {
            opts.stop.store(true, Ordering::SeqCst);
        }
        let stop = opts.stop.load(Ordering::SeqCst);
        if stop || last_checkpoint.elapsed().as_secs_f64() >= interval {
            retire_failures(batch, &mut active, |b, e| fail(outcomes, runs[b].0, e))?;
            for (b, (_, run)) in runs.iter_mut().enumerate() {
                if active[b] {
                    pull(batch, b, run)?;
                    checkpoint(run)?;
                }
            }
            last_checkpoint = Instant::now();
        }
        if stop {
            for (b, (k, _)) in runs.iter().enumerate() {
                if active[b] {
                    outcomes[*k] = Some(Ok(Outcome::Interrupted));
                }
            }
            if !quiet {
                eprintln!("interrupted: checkpoints written; run the sweep again to continue");
            }
            return Ok(());
        }
        if opts.report == Report::Lines && last_report.elapsed().as_secs_f64() >= 10.0 {
            last_report = Instant::now();
            let rate = steps as f64 * particles as f64 / t0.elapsed().as_secs_f64();
            if let Some(b) = active.iter().position(|&a| a) {
                // The point's own figures: its CPU mirror is only refreshed for checkpoints.
                let (k, run) = &mut runs[b];
                let r = shear(run);
                let last = r.samples.last().and_then(|s| s.get("shear_stress")).unwrap_or(f64::NAN);
                eprintln!(
                    "batch step {steps}: {} running, {rate:.3e} particle-steps/s; {}: strain {:.3}  samples {}  shear stress {last:.4e}",
                    active.iter().filter(|&&a| a).count(),
                    configs[*k].output.path.display(),
                    batch.ensemble().strain(b),
                    r.samples.len(),
                );
            }
        }
    }
}
