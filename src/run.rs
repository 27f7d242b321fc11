//! Driving a run from start (or from a checkpoint) to its end: preparation, the protocol in
//! chunks, checkpoints on a wall-clock interval and on signals, progress, and the results.

use std::io::IsTerminal;
use std::path::Path;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Instant;

use indicatif::{ProgressBar, ProgressStyle};
use spherocyl_core::protocol::{CompressRun, Engine, SCALAR_NAMES, ShearRun};
use spherocyl_core::{SimParams, Simulation, prepare_random};
use spherocyl_gpu::{ContextOptions, EnsembleOptions, GpuContext, GpuSimulation, Precision};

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
    /// The backend could not run this (no GPU adapter, an unsupported protocol).
    #[error("backend: {0}")]
    Backend(String),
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

/// Which engine advances the particles.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Backend {
    /// The core's rayon-parallel CPU engine.
    #[default]
    Cpu,
    /// The wgpu compute-shader engine (shear at fixed volume only), in the given precision.
    Gpu(Precision),
}

impl Backend {
    /// Parses `"cpu"` or `"gpu"` with a precision `"f64"` or `"f32"` (ignored for the CPU).
    pub fn parse(name: &str, precision: &str) -> Result<Backend, ConfigError> {
        let bad = |field: &str, value: &str, allowed: &str| ConfigError::Parse {
            origin: field.to_string(),
            message: format!("{value:?}: allowed: {allowed}"),
        };
        let p = match precision {
            "f64" => Precision::F64,
            "f32" => Precision::F32,
            _ => return Err(bad("precision", precision, "\"f64\", \"f32\"")),
        };
        match name {
            "cpu" => Ok(Backend::Cpu),
            "gpu" => Ok(Backend::Gpu(p)),
            _ => Err(bad("backend", name, "\"cpu\", \"gpu\"")),
        }
    }

    /// Name as written to the results: `cpu`, `gpu-f64`, `gpu-f32`.
    pub fn name(&self) -> String {
        match self {
            Backend::Cpu => "cpu".into(),
            Backend::Gpu(p) => format!("gpu-{}", p.name()),
        }
    }
}

/// The engine of one run.
pub(crate) enum RunEngine {
    Cpu(Simulation),
    Gpu(Box<GpuSimulation>, String),
}

impl RunEngine {
    /// `sim` on `backend`; a GPU device is opened here (a clear error when there is none).
    pub(crate) fn new(
        sim: Simulation,
        backend: Backend,
        kind: ProtocolKind,
        row_capacity: Option<u32>,
    ) -> Result<Self, RunError> {
        match backend {
            Backend::Cpu => Ok(RunEngine::Cpu(sim)),
            Backend::Gpu(precision) => {
                if kind != ProtocolKind::Shear {
                    return Err(RunError::Backend(format!(
                        "the `{}` protocol changes the box and runs on the CPU backend; the GPU backend runs `shear`",
                        kind.name()
                    )));
                }
                let ctx = gpu_context(precision)?;
                let adapter = ctx.describe();
                let options = EnsembleOptions {
                    precision,
                    row_capacity,
                    ..Default::default()
                };
                let g = GpuSimulation::new(ctx, sim, options).map_err(|e| RunError::Backend(e.to_string()))?;
                Ok(RunEngine::Gpu(Box::new(g), adapter))
            }
        }
    }

    pub(crate) fn engine(&mut self) -> &mut dyn Engine {
        match self {
            RunEngine::Cpu(s) => s,
            RunEngine::Gpu(g, _) => g.as_mut(),
        }
    }

    pub(crate) fn cpu(&mut self) -> Option<&mut Simulation> {
        match self {
            RunEngine::Cpu(s) => Some(s),
            RunEngine::Gpu(..) => None,
        }
    }

    pub(crate) fn len(&self) -> usize {
        match self {
            RunEngine::Cpu(s) => s.state().len(),
            RunEngine::Gpu(g, _) => g.len(),
        }
    }

    pub(crate) fn step_count(&self) -> u64 {
        match self {
            RunEngine::Cpu(s) => s.step_count(),
            RunEngine::Gpu(g, _) => g.step_count(),
        }
    }

    pub(crate) fn strain(&self) -> f64 {
        match self {
            RunEngine::Cpu(s) => s.strain(),
            RunEngine::Gpu(g, _) => g.strain(),
        }
    }

    pub(crate) fn volume_fraction(&self) -> f64 {
        match self {
            RunEngine::Cpu(s) => s.volume_fraction(),
            RunEngine::Gpu(g, _) => g.volume_fraction(),
        }
    }

    pub(crate) fn params(&self) -> SimParams {
        match self {
            RunEngine::Cpu(s) => *s.params(),
            RunEngine::Gpu(g, _) => *Engine::params(g.as_ref()),
        }
    }

    /// Which backend and device, for the results.
    pub(crate) fn describe(&self) -> String {
        match self {
            RunEngine::Cpu(_) => "cpu".into(),
            RunEngine::Gpu(_, adapter) => format!("gpu: {adapter}"),
        }
    }
}

/// Opens the GPU device for `precision`.
pub(crate) fn gpu_context(precision: Precision) -> Result<Arc<GpuContext>, RunError> {
    GpuContext::new(&ContextOptions {
        precision,
        ..Default::default()
    })
    .map(Arc::new)
    .map_err(|e| RunError::Backend(e.to_string()))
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
    /// The engine (the results do not depend on it beyond rounding; see docs/gpu.md).
    pub backend: Backend,
    /// GPU backend: slots of each neighbour row (`None`: sized from the initial lists). A run
    /// stopped by a row overflow continues from its checkpoint with a larger value.
    pub row_capacity: Option<u32>,
}

impl std::fmt::Debug for RunOptions {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("RunOptions")
            .field("report", &self.report)
            .field("stop", &self.stop)
            .field("poll", &self.poll.is_some())
            .field("backend", &self.backend)
            .finish()
    }
}

impl Default for RunOptions {
    fn default() -> Self {
        RunOptions {
            report: Report::Auto,
            stop: Arc::new(AtomicBool::new(false)),
            poll: None,
            backend: Backend::Cpu,
            row_capacity: None,
        }
    }
}

pub(crate) struct Running {
    pub(crate) kind: ProtocolKind,
    pub(crate) config: Config,
    pub(crate) config_toml: String,
    pub(crate) sim: RunEngine,
    pub(crate) protocol: ProtocolState,
    pub(crate) writer: H5mdWriter,
    pub(crate) wall_seconds: f64,
    pub(crate) timed_steps: u64,
    /// What ran it, when not `sim`'s own backend (a batched GPU ensemble keeps CPU mirrors).
    pub(crate) backend_label: Option<String>,
}

/// Starts a run of `kind` with `config` (already validated or not), writing
/// `config.output.path` and its checkpoint.
pub fn start(config: &Config, kind: ProtocolKind, opts: &RunOptions) -> Result<Outcome, RunError> {
    config.validate(kind)?;
    if opts.backend != Backend::Cpu && kind != ProtocolKind::Shear {
        return Err(RunError::Backend(format!(
            "the `{}` protocol changes the box and runs on the CPU backend; the GPU backend runs `shear`",
            kind.name()
        )));
    }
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
    let sim = RunEngine::new(
        Simulation::with_box(state, bx, dynamics)?,
        opts.backend,
        kind,
        opts.row_capacity,
    )?;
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
        backend_label: None,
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
    let sim = RunEngine::new(
        Simulation::restore(c.sim)?,
        opts.backend,
        kind,
        opts.row_capacity,
    )?;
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
        backend_label: None,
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

pub(crate) fn checkpoint(run: &mut Running) -> Result<(), RunError> {
    let sim = run.sim.engine().simulation()?.checkpoint();
    let c = RunCheckpoint {
        kind: run.kind,
        config_toml: run.config_toml.clone(),
        sim,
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

pub(crate) fn progress_of(run: &mut Running) -> Result<(u64, u64), RunError> {
    Ok(match &run.protocol {
        ProtocolState::Shear(r) => r.progress(run.sim.engine())?,
        ProtocolState::Compress(r) => {
            let (d, t) = r.progress();
            (d as u64, t as u64)
        }
    })
}

pub(crate) fn describe(run: &Running) -> String {
    let rate = if run.wall_seconds > 0.0 {
        run.timed_steps as f64 * run.sim.len() as f64 / run.wall_seconds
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
    let n = run.sim.len() as u64;
    // About 0.05 s of work per chunk: signals and the checkpoint clock are checked between
    // chunks, and the trajectory does not depend on the chunking.
    let chunk = (200_000 / n.max(1)).clamp(1, 10_000);
    let interval = run.config.output.checkpoint_interval;
    let report = match opts.report {
        Report::Auto if std::io::stderr().is_terminal() => Report::Auto,
        Report::Auto => Report::Lines,
        r => r,
    };
    let (done0, total) = progress_of(&mut run)?;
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
            ProtocolState::Shear(r) => r.advance(run.sim.engine(), chunk, &mut run.writer)?,
            ProtocolState::Compress(r) => {
                let sim = run.sim.cpu().ok_or_else(|| {
                    RunError::Backend("compression runs on the CPU backend".into())
                })?;
                r.advance(sim, chunk, &mut run.writer)?
            }
        };
        run.wall_seconds += t0.elapsed().as_secs_f64();
        run.timed_steps += run.sim.step_count() - s0;
        let (done, _) = progress_of(&mut run)?;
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
            checkpoint(&mut run)?;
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
            checkpoint(&mut run)?;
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

pub(crate) fn write_results(run: &Running) -> Result<(), RunError> {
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
            run.timed_steps as f64 * run.sim.len() as f64 / run.wall_seconds
        } else {
            f64::NAN
        };
        attr_f64(&g, "particle_steps_per_second", rate)?;
        attr_f64(&g, "wall_seconds", run.wall_seconds)?;
        attr_i64(&g, "steps", run.sim.step_count() as i64)?;
        attr_str(&g, "protocol", run.kind.name())?;
        let backend = run.backend_label.clone().unwrap_or_else(|| run.sim.describe());
        attr_str(&g, "backend", &backend)?;
        attr_i64(&g, "complete", 1)?;
        file.flush()
    })()
    .ctx(&path, "cannot write the results")?;
    Ok(())
}
