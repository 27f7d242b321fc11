//! Driving a run from start (or from a checkpoint) to its end: preparation, the protocol in
//! chunks, checkpoints on a wall-clock interval and on signals, progress, and the results.

use std::io::IsTerminal;
use std::path::Path;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Instant;

use indicatif::{ProgressBar, ProgressStyle};
use spherocyl_core::protocol::{CompressRun, SCALAR_NAMES, ShearRun};
use spherocyl_core::{Simulation, prepare_random};

use crate::config::{Config, ConfigError, ProtocolKind};
use crate::io::h5md::{Ctx, attr_f64, attr_i64, attr_str};
use crate::io::{
    H5mdWriter, IoError, ProtocolState, RunCheckpoint, checkpoint_path, read_checkpoint,
    write_checkpoint,
};

/// Everything that stops a run.
#[derive(Debug, thiserror::Error)]
pub enum RunError {
    /// Bad configuration.
    #[error(transparent)]
    Config(#[from] ConfigError),
    /// The engine refused or the state blew up.
    #[error(transparent)]
    Core(#[from] spherocyl_core::Error),
    /// A file could not be read or written.
    #[error(transparent)]
    Io(#[from] IoError),
}

/// How progress is shown.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Report {
    /// A progress bar on a terminal, else one line per sample (or stage) on stderr.
    Auto,
    /// One line per sample on stderr.
    Lines,
    /// Nothing.
    Quiet,
}

/// How a run ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Outcome {
    /// Every step done; results written.
    Finished,
    /// Stopped by a signal after writing a checkpoint.
    Interrupted,
    /// The file already held a finished run.
    AlreadyFinished,
}

/// Options of a run that are not part of its physics.
#[derive(Clone)]
pub struct RunOptions {
    /// Progress display.
    pub report: Report,
    /// Set by a signal handler to ask for a checkpoint and a clean stop.
    pub stop: Arc<AtomicBool>,
    /// Called between chunks (about every 0.05 s); returning true asks for the same clean
    /// stop (the Python bindings check for KeyboardInterrupt here).
    pub poll: Option<Arc<dyn Fn() -> bool + Send + Sync>>,
}

impl std::fmt::Debug for RunOptions {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("RunOptions")
            .field("report", &self.report)
            .field("stop", &self.stop)
            .field("poll", &self.poll.is_some())
            .finish()
    }
}

impl Default for RunOptions {
    fn default() -> Self {
        RunOptions {
            report: Report::Auto,
            stop: Arc::new(AtomicBool::new(false)),
            poll: None,
        }
    }
}

struct Running {
    kind: ProtocolKind,
    config: Config,
    config_toml: String,
    sim: Simulation,
    protocol: ProtocolState,
    writer: H5mdWriter,
    wall_seconds: f64,
    timed_steps: u64,
}

/// Starts a run of `kind` with `config` (already validated or not), writing
/// `config.output.path` and its checkpoint.
pub fn start(config: &Config, kind: ProtocolKind, opts: &RunOptions) -> Result<Outcome, RunError> {
    config.validate(kind)?;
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
    if opts.report != Report::Quiet {
        eprintln!(
            "preparing {} particles, AR = {}, phi = {} (seed {})",
            system.n, system.aspect_ratio, system.phi, system.seed
        );
    }
    let (state, bx) = prepare_random(&system)?;
    let sim = Simulation::with_box(state, bx, dynamics)?;
    let protocol = match kind {
        ProtocolKind::Shear => ProtocolState::Shear(ShearRun::new(config.shear, None)?),
        ProtocolKind::PressureShear => {
            ProtocolState::Shear(ShearRun::new(config.shear, Some(config.pressure_shear))?)
        }
        ProtocolKind::Compress => ProtocolState::Compress(CompressRun::new(config.compress)?),
    };
    let run = Running {
        kind,
        config: config.clone(),
        config_toml,
        sim,
        protocol,
        writer,
        wall_seconds: 0.0,
        timed_steps: 0,
    };
    drive(run, opts)
}

/// Continues the run in `path` from its checkpoint, or starts it over (with the same
/// configuration, hence the same trajectory) if it stopped before its first checkpoint.
pub fn resume(path: &Path, opts: &RunOptions) -> Result<Outcome, RunError> {
    let (kind, config_toml) = read_run_config(path)?;
    if results_complete(path) {
        // A kill between the results and the removal of the checkpoint leaves a stale one.
        let _ = std::fs::remove_file(checkpoint_path(path));
        return Ok(Outcome::AlreadyFinished);
    }
    let mut config = Config::from_toml(&config_toml, &path.display().to_string())?;
    config.output.path = path.to_path_buf();
    let ckpt = checkpoint_path(path);
    if !ckpt.exists() {
        if opts.report != Report::Quiet {
            eprintln!(
                "{}: no checkpoint yet, starting the run over",
                path.display()
            );
        }
        return start(&config, kind, opts);
    }
    let c = read_checkpoint(&ckpt)?;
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
    let writer = H5mdWriter::reopen(path, c.samples, c.stages, c.snapshots)?;
    let sim = Simulation::restore(c.sim)?;
    if opts.report != Report::Quiet {
        eprintln!("{}: resuming at step {}", path.display(), sim.step_count());
    }
    let run = Running {
        kind,
        config,
        config_toml: c.config_toml,
        sim,
        protocol: c.protocol,
        writer,
        wall_seconds: c.wall_seconds,
        timed_steps: c.timed_steps,
    };
    drive(run, opts)
}

/// The protocol and configuration text stored in a run file.
pub fn read_run_config(path: &Path) -> Result<(ProtocolKind, String), RunError> {
    let file = hdf5::File::open(path).ctx(path, "cannot open the run file")?;
    let g = file
        .group("parameters")
        .ctx(path, "not a spherocyl run file (no /parameters)")?;
    let kind: hdf5::types::VarLenUnicode = g
        .attr("protocol")
        .and_then(|a| a.read_scalar())
        .ctx(path, "no protocol attribute")?;
    let kind = ProtocolKind::from_name(kind.as_str()).ok_or_else(|| IoError::Format {
        path: path.to_path_buf(),
        message: format!("unknown protocol `{}`", kind.as_str()),
    })?;
    let text = crate::io::h5md::read_text(&g, "config").ctx(path, "no stored configuration")?;
    Ok((kind, text))
}

/// Whether the run file holds the results of a finished run.
pub fn results_complete(path: &Path) -> bool {
    (|| -> hdf5::Result<bool> {
        let f = hdf5::File::open(path)?;
        let v: i64 = f.group("results")?.attr("complete")?.read_scalar()?;
        Ok(v == 1)
    })()
    .unwrap_or(false)
}

fn checkpoint(run: &Running) -> Result<(), RunError> {
    let c = RunCheckpoint {
        kind: run.kind,
        config_toml: run.config_toml.clone(),
        sim: run.sim.checkpoint(),
        protocol: run.protocol.clone(),
        samples: run.writer.samples(),
        stages: run.writer.stages(),
        snapshots: run.writer.snapshots(),
        wall_seconds: run.wall_seconds,
        timed_steps: run.timed_steps,
    };
    write_checkpoint(&checkpoint_path(run.writer.path()), &c)?;
    Ok(())
}

fn progress_of(run: &Running) -> Result<(u64, u64), RunError> {
    Ok(match &run.protocol {
        ProtocolState::Shear(r) => r.progress(&run.sim)?,
        ProtocolState::Compress(r) => {
            let (d, t) = r.progress();
            (d as u64, t as u64)
        }
    })
}

fn describe(run: &Running) -> String {
    let rate = if run.wall_seconds > 0.0 {
        run.timed_steps as f64 * run.sim.state().len() as f64 / run.wall_seconds
    } else {
        0.0
    };
    match &run.protocol {
        ProtocolState::Shear(r) => {
            let last = r.samples.last();
            let get = |name| last.and_then(|s| s.get(name)).unwrap_or(f64::NAN);
            format!(
                "strain {:.3}  samples {}  shear stress {:.4e}  pressure {:.4e}  phi {:.4}  {:.3e} particle-steps/s",
                run.sim.strain(),
                r.samples.len(),
                get("shear_stress"),
                get("pressure"),
                run.sim.volume_fraction(),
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

fn drive(mut run: Running, opts: &RunOptions) -> Result<Outcome, RunError> {
    let n = run.sim.state().len() as u64;
    // About 0.05 s of work per chunk: signals and the checkpoint clock are checked between
    // chunks, and the trajectory does not depend on the chunking.
    let chunk = (200_000 / n.max(1)).clamp(1, 10_000);
    let interval = run.config.output.checkpoint_interval;
    let report = match opts.report {
        Report::Auto if std::io::stderr().is_terminal() => Report::Auto,
        Report::Auto => Report::Lines,
        r => r,
    };
    let (done0, total) = progress_of(&run)?;
    let bar = (report == Report::Auto).then(|| {
        let b = ProgressBar::new(total);
        b.set_style(
            ProgressStyle::with_template(
                "{elapsed_precise} [{bar:30}] {percent:>3}% ETA {eta}  {msg}",
            )
            .expect("valid template")
            .progress_chars("=> "),
        );
        b.set_position(done0);
        b
    });
    let unit = |r: &Running| match &r.protocol {
        ProtocolState::Shear(s) => s.samples.len(),
        ProtocolState::Compress(c) => c.done.len(),
    };
    let mut last_reported = unit(&run);
    let mut last_checkpoint = Instant::now();
    loop {
        let t0 = Instant::now();
        let s0 = run.sim.step_count();
        let finished = match &mut run.protocol {
            ProtocolState::Shear(r) => r.advance(&mut run.sim, chunk, &mut run.writer)?,
            ProtocolState::Compress(r) => r.advance(&mut run.sim, chunk, &mut run.writer)?,
        };
        run.wall_seconds += t0.elapsed().as_secs_f64();
        run.timed_steps += run.sim.step_count() - s0;
        let (done, _) = progress_of(&run)?;
        if let Some(b) = &bar {
            b.set_position(done);
            b.set_message(describe(&run));
        } else if report == Report::Lines && unit(&run) != last_reported {
            eprintln!("{}", describe(&run));
        }
        last_reported = unit(&run);
        if finished {
            break;
        }
        if opts.poll.as_ref().is_some_and(|p| p()) {
            opts.stop.store(true, Ordering::SeqCst);
        }
        if opts.stop.load(Ordering::SeqCst) {
            checkpoint(&run)?;
            if let Some(b) = &bar {
                b.abandon();
            }
            if report != Report::Quiet {
                eprintln!(
                    "interrupted at step {}: checkpoint written; continue with `spherocyl resume {}`",
                    run.sim.step_count(),
                    run.writer.path().display()
                );
            }
            return Ok(Outcome::Interrupted);
        }
        if last_checkpoint.elapsed().as_secs_f64() >= interval {
            checkpoint(&run)?;
            last_checkpoint = Instant::now();
        }
    }
    if let Some(b) = &bar {
        b.finish();
    }
    write_results(&run)?;
    let _ = std::fs::remove_file(checkpoint_path(run.writer.path()));
    if report != Report::Quiet {
        eprintln!("finished: {}", run.writer.path().display());
    }
    Ok(Outcome::Finished)
}

fn write_results(run: &Running) -> Result<(), RunError> {
    let path = run.writer.path().to_path_buf();
    let file = run.writer.file();
    (|| -> hdf5::Result<()> {
        let g = file.create_group("results")?;
        let pair = |name: &str, m: f64, e: f64| -> hdf5::Result<()> {
            let d = g.new_dataset_builder().with_data(&[m, e]).create(name)?;
            attr_str(&d, "columns", "mean, standard error (block average)")
        };
        match &run.protocol {
            ProtocolState::Shear(r) => {
                let res = r.results();
                for (k, name) in SCALAR_NAMES.iter().enumerate() {
                    if *name == "s2" {
                        // The instantaneous mean; S2 proper is that of the averaged tensor.
                        pair("s2_instantaneous", res.mean[k], res.error[k])?;
                    } else {
                        pair(name, res.mean[k], res.error[k])?;
                    }
                }
                pair("s2", res.s2, res.s2_error)?;
                g.new_dataset_builder()
                    .with_data(&res.director)
                    .create("director")?;
                g.new_dataset_builder()
                    .with_data(
                        ndarray::ArrayView2::from_shape((3, 3), &res.nematic_tensor).expect("3x3"),
                    )
                    .create("nematic_tensor")?;
                let bins = res.beta_xy_histogram.len();
                let centres: Vec<f64> = (0..bins)
                    .map(|k| -90.0 + (k as f64 + 0.5) * 180.0 / bins as f64)
                    .collect();
                g.new_dataset_builder()
                    .with_data(&res.beta_xy_histogram)
                    .create("beta_xy_histogram")?;
                g.new_dataset_builder()
                    .with_data(&centres)
                    .create("beta_xy_bin_centres")?;
                let bagnold = res.mean[0] / run.sim.params().shear_rate.powi(2);
                g.new_dataset_builder()
                    .with_data(&[bagnold])
                    .create("bagnold_viscosity")?;
                attr_i64(&g, "samples", res.samples as i64)?;
            }
            ProtocolState::Compress(r) => {
                let phic = r.jamming_density().unwrap_or(f64::NAN);
                g.new_dataset_builder()
                    .with_data(&[phic])
                    .create("jamming_density")?;
                let converged = r.done.iter().filter(|s| s.converged).count();
                attr_i64(&g, "stages", r.done.len() as i64)?;
                attr_i64(&g, "stages_converged", converged as i64)?;
                attr_str(
                    &g,
                    "jamming_density_method",
                    "linear extrapolation of p(phi) on the decompression branch to p = 0",
                )?;
            }
        }
        let rate = if run.wall_seconds > 0.0 {
            run.timed_steps as f64 * run.sim.state().len() as f64 / run.wall_seconds
        } else {
            f64::NAN
        };
        attr_f64(&g, "particle_steps_per_second", rate)?;
        attr_f64(&g, "wall_seconds", run.wall_seconds)?;
        attr_i64(&g, "steps", run.sim.step_count() as i64)?;
        attr_str(&g, "protocol", run.kind.name())?;
        attr_i64(&g, "complete", 1)?;
        file.flush()
    })()
    .ctx(&path, "cannot write the results")?;
    Ok(())
}
