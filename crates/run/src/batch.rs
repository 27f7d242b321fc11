//! A sweep's shear points as one batched ensemble on the GPU: every point keeps its own run
//! file, checkpoint and protocol, and all of them advance in the same dispatches, driven by the
//! one run driver ([`crate::driver::drive`]) as a [`Job`].
//!
//! Each point is started (preparation, velocity profile, sample 0, snapshot 0) or resumed from
//! its checkpoint on the CPU, then copied to the device. At each step every point's protocol
//! says whether it needs a recorded step; the batch records when any does, and each protocol
//! then takes its sample, snapshot or end from the same read-back. A finished point is
//! retired from the batch and its results written; a point that fails (unstable, a neighbour
//! row overflow) is retired with its error while the others go on. Checkpoints of every live
//! point are written on the wall-clock interval and on an interrupt; a resumed batch gives the
//! trajectories an uninterrupted one gives (the systems of a batch are independent).

use std::time::Instant;

use spherocyl_core::Simulation;
use spherocyl_gpu::{EnsembleOptions, GpuBatch, GpuContext, GpuError};

use crate::backend::{Backend, Precision, gpu_context};
use crate::config::{Config, ProtocolKind};
use crate::driver::{Job, Outcome, drive};
use crate::engine::RunEngine;
use crate::error::RunError;
use crate::io::{read_checkpoint, results_complete};
use crate::lock::RunLock;
use crate::progress::{Progress, ProgressSink, Silent};
use crate::run::{RunOptions, Running};
use crate::schema::checkpoint_path;
use crate::sweep::PointStatus;

/// Opens (resuming from its checkpoint) or starts one point on the CPU, up to its sample 0.
/// Returns the run and whether it was resumed.
fn open_point(config: &Config, opts: &RunOptions) -> Result<(Running, bool), RunError> {
    let kind = ProtocolKind::Shear;
    let path = &config.output.path;
    let cpu = RunOptions {
        backend: Backend::Cpu,
        row_capacity: None,
        ..opts.clone()
    };
    if checkpoint_path(path).exists() {
        let lock = RunLock::acquire(path)?;
        let c = read_checkpoint(&checkpoint_path(path))?;
        let mut run = Running::restore(path, c, &cpu, lock, &mut Silent)?;
        run.config = config.clone();
        return Ok((run, true));
    }
    let mut run = Running::create(config, kind, &cpu, None, &mut Silent)?;
    let Running {
        sim,
        protocol,
        writer,
        ..
    } = &mut run;
    match protocol {
        crate::io::ProtocolState::Shear(r) => r.start(sim.engine(), writer)?,
        crate::io::ProtocolState::Compress(_) => {
            return Err(RunError::Unsupported {
                protocol: ProtocolKind::Compress,
            });
        }
    }
    Ok((run, false))
}

/// Runs the shear points `configs` on the GPU in `precision`, as few batched ensembles as the
/// device's buffers allow (each point keeps its own run file and checkpoint). Returns each
/// point's status, in order; an error only when no device could be opened.
pub fn run_batch(
    configs: &[Config],
    precision: Precision,
    opts: &RunOptions,
    sink: &mut dyn ProgressSink,
) -> Result<Vec<PointStatus>, RunError> {
    let ctx = gpu_context(precision)?;
    let mut statuses: Vec<Option<PointStatus>> = vec![None; configs.len()];
    let mut pending = Vec::new();
    for (k, c) in configs.iter().enumerate() {
        let path = &c.output.path;
        if results_complete(path) {
            // A kill between the results and the removal of the checkpoint leaves a stale one:
            // removed (under the lock) if it is this run's, kept and reported if another's.
            let stale = (|| -> Result<(), RunError> {
                if checkpoint_path(path).exists() {
                    let _lock = RunLock::acquire(path)?;
                    let ckpt = read_checkpoint(&checkpoint_path(path))?;
                    crate::run::remove_stale_checkpoint(path, &ckpt)?;
                }
                Ok(())
            })();
            statuses[k] = Some(match stale {
                Ok(()) => PointStatus::Skipped,
                Err(e) => PointStatus::Failed(e.to_string()),
            });
        } else {
            pending.push(k);
        }
    }
    let budget = spherocyl_gpu::particle_budget(&ctx, precision, opts.row_capacity);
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
        run_chunk(&ctx, configs, &chunk, precision, opts, sink, &mut statuses);
    }
    Ok(statuses
        .into_iter()
        .map(|s| s.unwrap_or(PointStatus::Interrupted))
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
    sink: &mut dyn ProgressSink,
    statuses: &mut [Option<PointStatus>],
) {
    use rayon::prelude::*;
    if opts.interrupt.stopped() {
        return;
    }
    type Opened = (usize, Result<(Running, bool), RunError>);
    let opened: Vec<Opened> = chunk
        .par_iter()
        .map(|&k| (k, open_point(&configs[k], opts)))
        .collect();
    let mut points = Vec::new();
    for (k, r) in opened {
        match r {
            Ok((run, resumed)) => points.push(Point { k, run, resumed }),
            Err(e) => statuses[k] = Some(PointStatus::of(Err(e), false)),
        }
    }
    if points.is_empty() {
        return;
    }
    let sims: Vec<Simulation> = points
        .iter_mut()
        .map(|p| p.run.sim.cpu().expect("opened on the CPU").clone())
        .collect();
    let options = EnsembleOptions {
        precision,
        row_capacity: opts.row_capacity,
        ..Default::default()
    };
    let batch = match GpuBatch::new(ctx, sims, options) {
        Ok(b) => b,
        Err(GpuError::TooLarge { .. }) if points.len() > 1 => {
            // Too big for the device: two halves (their points reopen from their files).
            let keys: Vec<usize> = points.iter().map(|p| p.k).collect();
            drop(points);
            let (a, b) = keys.split_at(keys.len() / 2);
            run_chunk(ctx, configs, a, precision, opts, sink, statuses);
            run_chunk(ctx, configs, b, precision, opts, sink, statuses);
            return;
        }
        Err(e) => {
            for p in &points {
                statuses[p.k] = Some(PointStatus::Failed(e.to_string()));
            }
            return;
        }
    };
    let adapter = ctx.describe();
    let particles: usize = points.iter().map(|p| p.run.sim.len()).sum();
    sink.note(&format!(
        "batch of {} runs, {particles} particles, on {adapter} ({})",
        points.len(),
        precision.name()
    ));
    let label = format!("gpu ({} batch of {}): {adapter}", precision.name(), points.len());
    for p in &mut points {
        p.run.backend_label = Some(label.clone());
    }
    let mut job = BatchJob {
        active: vec![true; points.len()],
        batch,
        points,
        statuses,
        particles,
        steps: 0,
        t0: Instant::now(),
        notes: Vec::new(),
    };
    let result = drive(&mut job, &opts.interrupt, sink);
    match result {
        Ok(Outcome::Interrupted) => {
            for (b, p) in job.points.iter().enumerate() {
                if job.active[b] {
                    job.statuses[p.k] = Some(PointStatus::Interrupted);
                }
            }
            sink.note("interrupted: checkpoints written; run the sweep again to continue");
        }
        Ok(_) => {}
        Err(e) => {
            // The device itself failed: every point still running fails with it; the finished
            // ones keep their statuses.
            for p in &job.points {
                if job.statuses[p.k].is_none() {
                    job.statuses[p.k] = Some(PointStatus::Failed(e.to_string()));
                }
            }
        }
    }
}

/// One point of a batch: its index among the configurations, its run, whether it resumed.
struct Point {
    k: usize,
    run: Running,
    resumed: bool,
}

/// The points of one ensemble, as the driver's job.
struct BatchJob<'a> {
    batch: GpuBatch,
    points: Vec<Point>,
    active: Vec<bool>,
    statuses: &'a mut [Option<PointStatus>],
    particles: usize,
    steps: u64,
    t0: Instant,
    notes: Vec<String>,
}

impl BatchJob<'_> {
    fn shear(&mut self, b: usize) -> &mut spherocyl_core::protocol::ShearRun {
        self.points[b].run.shear().expect("batches hold shear runs")
    }

    /// Retires system `b` with its error.
    fn fail(&mut self, b: usize, e: RunError) {
        self.active[b] = false;
        let _ = self.batch.retire(b);
        let p = &self.points[b];
        self.notes
            .push(format!("{}: failed: {e}", p.run.writer.path().display()));
        self.statuses[p.k] = Some(PointStatus::Failed(e.to_string()));
    }

    /// Retires, with its error, every live system that the device reports in trouble
    /// (unstable, a neighbour row outgrown); an error of the device itself stops the batch.
    fn retire_failures(&mut self) -> Result<(), RunError> {
        while let Err(e) = self.batch.ensemble().check() {
            let b = match &e {
                GpuError::Unstable { system, .. } | GpuError::RowOverflow { system, .. } => *system,
                _ => return Err(e.into()),
            };
            self.fail(b, e.into());
        }
        Ok(())
    }

    /// Refreshes point `b`'s CPU mirror from the device.
    fn pull(&mut self, b: usize) -> Result<(), RunError> {
        let sim = self.batch.ensemble().download(b)?;
        self.points[b].run.sim = RunEngine::Cpu(sim);
        Ok(())
    }

    /// Reads finished point `b` back and writes its results.
    fn finish(&mut self, b: usize) {
        self.active[b] = false;
        let done = self
            .batch
            .retire(b)
            .map_err(RunError::from)
            .and_then(|_| self.pull(b))
            .and_then(|_| self.points[b].run.finish());
        let p = &self.points[b];
        match done {
            Ok(()) => {
                self.notes
                    .push(format!("finished: {}", p.run.writer.path().display()));
                self.statuses[p.k] = Some(PointStatus::of(Ok(Outcome::Finished), p.resumed));
            }
            Err(e) => {
                self.notes
                    .push(format!("{}: failed: {e}", p.run.writer.path().display()));
                self.statuses[p.k] = Some(PointStatus::Failed(e.to_string()));
            }
        }
    }

    /// One step of every live point; returns whether none is left.
    fn step(&mut self) -> Result<bool, RunError> {
        let t_step = Instant::now();
        // Decide this step for every live point.
        let mut record = false;
        let mut finishing = Vec::new();
        for b in 0..self.points.len() {
            if !self.active[b] {
                continue;
            }
            let p = *self.batch.ensemble().params(b);
            let step = self.batch.ensemble().step_count(b);
            match self.shear(b).next_step(&p, step) {
                Ok(Some(r)) => record |= r,
                Ok(None) => finishing.push(b),
                Err(e) => self.fail(b, e.into()),
            }
        }
        if !finishing.is_empty() {
            // Read finished points back from a sound device state: retire any system in
            // trouble first.
            self.retire_failures()?;
            for b in finishing {
                if self.active[b] {
                    self.finish(b);
                }
            }
        }
        if !self.active.iter().any(|&a| a) {
            return Ok(true);
        }
        self.batch.step(record);
        self.steps += 1;
        if record {
            // A system in trouble is retired with its error; the others go on.
            self.retire_failures()?;
        }
        for b in 0..self.points.len() {
            if !self.active[b] {
                continue;
            }
            let point = &mut self.points[b].run;
            let r = match &mut point.protocol {
                crate::io::ProtocolState::Shear(r) => {
                    r.after_step(&mut self.batch.view(b), &mut point.writer)
                }
                crate::io::ProtocolState::Compress(_) => unreachable!("batches hold shear runs"),
            };
            point.timed_steps += 1;
            if let Err(e) = r {
                self.fail(b, e.into());
            }
        }
        let dt = t_step.elapsed().as_secs_f64();
        for (b, p) in self.points.iter_mut().enumerate() {
            if self.active[b] {
                p.run.wall_seconds += dt;
            }
        }
        Ok(false)
    }
}

/// Seconds between two lines of batch progress.
const REPORT_SECONDS: u64 = 10;

impl Job for BatchJob<'_> {
    fn particles(&self) -> usize {
        self.particles
    }

    fn advance(&mut self, steps: u64) -> Result<bool, RunError> {
        for _ in 0..steps {
            if self.step()? {
                return Ok(true);
            }
        }
        Ok(!self.active.iter().any(|&a| a))
    }

    fn progress(&mut self) -> Result<Progress, RunError> {
        let (mut done, mut total) = (0, 0);
        for p in &mut self.points {
            let (d, t) = p.run.steps_done().unwrap_or((0, 0));
            done += d;
            total += t;
        }
        let running = self.active.iter().filter(|&&a| a).count();
        let rate = self.steps as f64 * self.particles as f64 / self.t0.elapsed().as_secs_f64();
        let mut message = format!(
            "batch step {}: {running} running, {rate:.3e} particle-steps/s",
            self.steps
        );
        if let Some(b) = self.active.iter().position(|&a| a) {
            // The point's own figures: its CPU mirror is only refreshed for checkpoints.
            let strain = self.batch.ensemble().strain(b);
            let path = self.points[b].run.writer.path().display().to_string();
            let r = self.shear(b);
            let last = r
                .samples
                .last()
                .and_then(|s| s.get("shear_stress"))
                .unwrap_or(f64::NAN);
            message.push_str(&format!(
                "; {path}: strain {strain:.3}  samples {}  shear stress {last:.4e}",
                r.samples.len()
            ));
        }
        let units = (self.t0.elapsed().as_secs() / REPORT_SECONDS) as usize;
        let mut p = Progress::new(done, total, units, message);
        p.notes = std::mem::take(&mut self.notes);
        Ok(p)
    }

    fn checkpoint_interval(&self) -> f64 {
        self.points
            .iter()
            .map(|p| p.run.config.output.checkpoint_interval)
            .fold(f64::INFINITY, f64::min)
    }

    fn checkpoint(&mut self) -> Result<(), RunError> {
        self.retire_failures()?;
        for b in 0..self.points.len() {
            if self.active[b] {
                self.pull(b)?;
                self.points[b].run.checkpoint()?;
            }
        }
        Ok(())
    }
}
