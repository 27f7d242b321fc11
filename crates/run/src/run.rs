//! Protocol runs: a run file from a configuration (or from its checkpoint), driven to its end
//! by [`crate::driver::drive`]: the preparation, the protocol in chunks, checkpoints on the
//! wall-clock interval and on an interrupt, and the results.

use std::path::Path;
use std::time::Instant;

use spherocyl_core::protocol::{CompressRun, ShearRun};
use spherocyl_core::{Simulation, prepare_random};

use crate::backend::Backend;
use crate::config::{Config, ProtocolKind};
use crate::driver::{Interrupt, Job, Outcome, drive};
use crate::engine::RunEngine;
use crate::error::RunError;
use crate::io::{
    Conclusion, H5mdWriter, IoError, ProtocolState, RunCheckpoint, RunStats, checkpoint_path,
    read_checkpoint, read_run_config, results_complete, write_checkpoint, write_results,
};
use crate::progress::{Progress, ProgressSink};

/// Options of a run that are not part of its physics.
#[derive(Debug, Clone, Default)]
pub struct RunOptions {
    /// What asks the run to checkpoint and stop.
    pub interrupt: Interrupt,
    /// The engine (the results do not depend on it beyond rounding; see docs/gpu.md).
    pub backend: Backend,
    /// GPU backend: slots of each neighbour row (`None`: sized from the initial lists). A run
    /// stopped by a row overflow continues from its checkpoint with a larger value.
    pub row_capacity: Option<u32>,
}

/// A run in progress: its configuration, engine, protocol state and run file.
pub struct Running {
    /// The protocol.
    pub kind: ProtocolKind,
    /// Its configuration.
    pub config: Config,
    /// The configuration as stored in the run file.
    pub config_toml: String,
    /// The engine.
    pub sim: RunEngine,
    /// Where the protocol stands.
    pub protocol: ProtocolState,
    /// The run file.
    pub writer: H5mdWriter,
    /// Wall-clock seconds spent stepping (every session).
    pub wall_seconds: f64,
    /// Steps timed in `wall_seconds`.
    pub timed_steps: u64,
    /// What ran it, when not `sim`'s own backend (a batched GPU ensemble keeps CPU mirrors).
    pub backend_label: Option<String>,
}

impl Running {
    /// A new run of `kind` with `config`: the run file is created, the system prepared and put
    /// on `backend`; the protocol has not started.
    pub fn create(
        config: &Config,
        kind: ProtocolKind,
        backend: Backend,
        row_capacity: Option<u32>,
        sink: &mut dyn ProgressSink,
    ) -> Result<Running, RunError> {
        config.validate(kind)?;
        backend.check(kind)?;
        let path = config.output.path.clone();
        let _ = std::fs::remove_file(checkpoint_path(&path));
        let mut system = config.system;
        let mut dynamics = config.dynamics;
        if kind == ProtocolKind::Compress {
            system.phi = config.compress.phi_min;
            dynamics.shear_rate = 0.0;
        }
        let config_toml = config.to_toml();
        // Create the file first: an unwritable path fails before the preparation.
        let writer = H5mdWriter::create(
            &path,
            &config_toml,
            kind.name(),
            system.n,
            kind != ProtocolKind::Compress,
        )?;
        sink.note(&format!(
            "preparing {} particles, AR = {}, phi = {} (seed {})",
            system.n, system.aspect_ratio, system.phi, system.seed
        ));
        let (state, bx) = prepare_random(&system)?;
        let sim = RunEngine::new(
            Simulation::with_box(state, bx, dynamics)?,
            backend,
            kind,
            row_capacity,
        )?;
        let protocol = match kind {
            ProtocolKind::Shear => ProtocolState::Shear(ShearRun::new(config.shear, None)?),
            ProtocolKind::PressureShear => {
                ProtocolState::Shear(ShearRun::new(config.shear, Some(config.pressure_shear))?)
            }
            ProtocolKind::Compress => ProtocolState::Compress(CompressRun::new(config.compress)?),
        };
        Ok(Running {
            kind,
            config: config.clone(),
            config_toml,
            sim,
            protocol,
            writer,
            wall_seconds: 0.0,
            timed_steps: 0,
            backend_label: None,
        })
    }

    /// The run of file `path` (configuration `config`, protocol `kind`) as its checkpoint
    /// left it, on `backend`; rows of the run file written after the checkpoint are dropped.
    pub fn restore(
        path: &Path,
        config: Config,
        kind: ProtocolKind,
        backend: Backend,
        row_capacity: Option<u32>,
    ) -> Result<Running, RunError> {
        let ckpt = checkpoint_path(path);
        let c: RunCheckpoint = read_checkpoint(&ckpt)?;
        if c.kind != kind {
            return Err(IoError::Format {
                path: ckpt,
                message: format!(
                    "checkpoint of a `{}` run, the run file is `{}`",
                    c.kind.name(),
                    kind.name()
                ),
            }
            .into());
        }
        backend.check(kind)?;
        let writer = H5mdWriter::reopen(path, c.samples, c.stages, c.snapshots)?;
        let sim = RunEngine::new(Simulation::restore(c.sim)?, backend, kind, row_capacity)?;
        Ok(Running {
            kind,
            config,
            config_toml: c.config_toml,
            sim,
            protocol: c.protocol,
            writer,
            wall_seconds: c.wall_seconds,
            timed_steps: c.timed_steps,
            backend_label: None,
        })
    }

    /// The shear protocol (a batch holds shear runs only).
    pub fn shear(&mut self) -> Option<&mut ShearRun> {
        match &mut self.protocol {
            ProtocolState::Shear(r) => Some(r),
            ProtocolState::Compress(_) => None,
        }
    }

    /// Writes the checkpoint of the run as it stands.
    pub fn checkpoint(&mut self) -> Result<(), RunError> {
        let sim = self.sim.engine().simulation()?.checkpoint();
        let c = RunCheckpoint {
            kind: self.kind,
            config_toml: self.config_toml.clone(),
            sim,
            protocol: self.protocol.clone(),
            samples: self.writer.samples(),
            stages: self.writer.stages(),
            snapshots: self.writer.snapshots(),
            wall_seconds: self.wall_seconds,
            timed_steps: self.timed_steps,
        };
        write_checkpoint(&checkpoint_path(self.writer.path()), &c)?;
        Ok(())
    }

    /// Protocol steps (or stages) done and in all.
    pub fn steps_done(&mut self) -> Result<(u64, u64), RunError> {
        Ok(match &self.protocol {
            ProtocolState::Shear(r) => r.progress(self.sim.engine())?,
            ProtocolState::Compress(r) => {
                let (d, t) = r.progress();
                (d as u64, t as u64)
            }
        })
    }

    fn stats(&self) -> RunStats {
        RunStats {
            particles: self.sim.len(),
            steps: self.sim.step_count(),
            wall_seconds: self.wall_seconds,
            timed_steps: self.timed_steps,
            protocol: self.kind.name(),
            backend: self
                .backend_label
                .clone()
                .unwrap_or_else(|| self.sim.describe()),
        }
    }

    /// One line on where the run stands.
    pub fn describe(&self) -> String {
        let rate = self.stats().rate_or(0.0);
        match &self.protocol {
            ProtocolState::Shear(r) => {
                let last = r.samples.last();
                let get = |name| last.and_then(|s| s.get(name)).unwrap_or(f64::NAN);
                format!(
                    "strain {:.3}  samples {}  shear stress {:.4e}  pressure {:.4e}  phi {:.4}  {:.3e} particle-steps/s",
                    self.sim.strain(),
                    r.samples.len(),
                    get("shear_stress"),
                    get("pressure"),
                    self.sim.volume_fraction(),
                    rate
                )
            }
            ProtocolState::Compress(r) => {
                let last = r.done.last();
                format!(
                    "stage {}  phi {:.4}  pressure {:.4e}  Z {:.3}  {:.3e} particle-steps/s",
                    r.done.len(),
                    last.map_or(f64::NAN, |s| s.phi),
                    last.map_or(f64::NAN, |s| s.pressure),
                    last.map_or(f64::NAN, |s| s.coordination_no_rattlers),
                    rate
                )
            }
        }
    }

    fn units(&self) -> usize {
        match &self.protocol {
            ProtocolState::Shear(s) => s.samples.len(),
            ProtocolState::Compress(c) => c.done.len(),
        }
    }

    /// Writes the results of the finished run and removes its checkpoint.
    pub fn finish(&mut self) -> Result<(), RunError> {
        let stats = self.stats();
        let shear_rate = self.sim.params().shear_rate;
        let path = self.writer.path().to_path_buf();
        match &self.protocol {
            ProtocolState::Shear(r) => write_results(
                self.writer.file(),
                &path,
                &Conclusion::Shear {
                    results: &r.results(),
                    shear_rate,
                },
                &stats,
            )?,
            ProtocolState::Compress(r) => {
                write_results(self.writer.file(), &path, &Conclusion::Compress(r), &stats)?
            }
        }
        let _ = std::fs::remove_file(checkpoint_path(&path));
        Ok(())
    }
}

impl Job for Running {
    fn particles(&self) -> usize {
        self.sim.len()
    }

    fn advance(&mut self, steps: u64) -> Result<bool, RunError> {
        let t0 = Instant::now();
        let s0 = self.sim.step_count();
        let finished = match &mut self.protocol {
            ProtocolState::Shear(r) => r.advance(self.sim.engine(), steps, &mut self.writer)?,
            ProtocolState::Compress(r) => {
                let sim = self.sim.cpu().ok_or(RunError::Unsupported {
                    protocol: ProtocolKind::Compress,
                })?;
                r.advance(sim, steps, &mut self.writer)?
            }
        };
        self.wall_seconds += t0.elapsed().as_secs_f64();
        self.timed_steps += self.sim.step_count() - s0;
        Ok(finished)
    }

    fn progress(&mut self) -> Result<Progress, RunError> {
        let (done, total) = self.steps_done()?;
        Ok(Progress::new(done, total, self.units(), self.describe()))
    }

    fn checkpoint_interval(&self) -> f64 {
        self.config.output.checkpoint_interval
    }

    fn checkpoint(&mut self) -> Result<(), RunError> {
        Running::checkpoint(self)
    }
}

/// Drives `run` to its end (or an interrupt) and writes its results.
fn drive_run(
    mut run: Running,
    opts: &RunOptions,
    sink: &mut dyn ProgressSink,
) -> Result<Outcome, RunError> {
    let outcome = drive(&mut run, &opts.interrupt, sink)?;
    match outcome {
        Outcome::Finished => {
            run.finish()?;
            sink.note(&format!("finished: {}", run.writer.path().display()));
        }
        Outcome::Interrupted => sink.note(&format!(
            "interrupted at step {}: checkpoint written; continue with `spherocyl resume {}`",
            run.sim.step_count(),
            run.writer.path().display()
        )),
        Outcome::AlreadyFinished => {}
    }
    Ok(outcome)
}

/// Starts a run of `kind` with `config` (validated here), writing `config.output.path` and its
/// checkpoint.
pub fn start(
    config: &Config,
    kind: ProtocolKind,
    opts: &RunOptions,
    sink: &mut dyn ProgressSink,
) -> Result<Outcome, RunError> {
    let run = Running::create(config, kind, opts.backend, opts.row_capacity, sink)?;
    drive_run(run, opts, sink)
}

/// The protocol and configuration of the run file at `path`.
pub fn stored_config(path: &Path) -> Result<(ProtocolKind, Config), RunError> {
    let (kind, text) = read_run_config(path)?;
    let mut config = Config::from_toml(&text, &path.display().to_string())?;
    config.output.path = path.to_path_buf();
    Ok((kind, config))
}

/// Continues the run in `path` from its checkpoint, or starts it over (with the same
/// configuration, hence the same trajectory) if it stopped before its first checkpoint.
pub fn resume(
    path: &Path,
    opts: &RunOptions,
    sink: &mut dyn ProgressSink,
) -> Result<Outcome, RunError> {
    let (kind, config) = stored_config(path)?;
    if results_complete(path) {
        // A kill between the results and the removal of the checkpoint leaves a stale one.
        let _ = std::fs::remove_file(checkpoint_path(path));
        return Ok(Outcome::AlreadyFinished);
    }
    if !checkpoint_path(path).exists() {
        sink.note(&format!(
            "{}: no checkpoint yet, starting the run over",
            path.display()
        ));
        return start(&config, kind, opts, sink);
    }
    let run = Running::restore(path, config, kind, opts.backend, opts.row_capacity)?;
    sink.note(&format!(
        "{}: resuming at step {}",
        path.display(),
        run.sim.step_count()
    ));
    drive_run(run, opts, sink)
}
