//! The `spherocyl` command line. `spherocyl shear` with no flags runs the paper's AR = 1,
//! mu = 1 system (N = 1000, phi = 0.58, shear rate 1e-3) and writes `run.h5`.

use std::path::PathBuf;
use std::process::ExitCode;
use std::sync::Arc;
use std::sync::atomic::AtomicBool;

use clap::{Args, Parser, Subcommand, ValueEnum};
use spherocyl_run::info::read_info;
use spherocyl_run::io::lammps::export_lammps_file;
use spherocyl_run::io::xyz::export_xyz_file;
use spherocyl_run::progress::{self, Lines, ProgressSink, Silent};
use spherocyl_run::sweep::{PointStatus, planned_particle_steps, run_sweep, sweep_points};
use spherocyl_run::{
    Backend, Config, Interrupt, Outcome, ProtocolKind, RunOptions, resume, start,
};

/// Discrete-element simulation of dense sheared spherocylinders (frictional capsules under
/// Lees-Edwards shear), writing H5MD files.
#[derive(Debug, Parser)]
#[command(version, about)]
struct Cli {
    /// What to do; with none, `shear` with the built-in defaults.
    #[command(subcommand)]
    command: Option<Command>,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Steady shear at fixed volume fraction.
    Shear(RunArgs),
    /// Steady shear at fixed pressure (the box height follows the pressure).
    PressureShear(RunArgs),
    /// Isotropic compression-decompression cycle and the jamming density.
    Compress(RunArgs),
    /// Runs every point of a sweep file (see examples/sweep.toml).
    Sweep {
        /// The sweep file.
        file: PathBuf,
        /// Directory of the run files and summary (default: the file's sweep.out_dir).
        #[arg(long)]
        out_dir: Option<PathBuf>,
        /// Lists the points and their cost in particle-steps, runs nothing.
        #[arg(long)]
        plan: bool,
        /// No progress output.
        #[arg(long)]
        quiet: bool,
        #[command(flatten)]
        backend: BackendArgs,
    },
    /// Continues an interrupted run from its checkpoint.
    Resume {
        /// The run file.
        file: PathBuf,
        #[command(flatten)]
        backend: BackendArgs,
        /// No progress output.
        #[arg(long)]
        quiet: bool,
        /// One line per sample instead of a progress bar.
        #[arg(long)]
        lines: bool,
    },
    /// Prints a run's parameters, progress and results.
    Info {
        /// The run file.
        file: PathBuf,
        /// Results as JSON on stdout.
        #[arg(long)]
        json: bool,
    },
    /// Prints the full effective configuration (TOML) for the given file and flags.
    ShowConfig(RunArgs),
    /// Writes a run's snapshots in another format.
    Export {
        /// The run file.
        file: PathBuf,
        /// Output format.
        #[arg(long, value_enum, default_value_t = Format::Xyz)]
        format: Format,
        /// Output file (default: the run file with the format's extension).
        #[arg(long)]
        out: Option<PathBuf>,
        /// Replace an output that holds an HDF5 file, a checkpoint or a lock.
        #[arg(long)]
        force: bool,
    },
}

#[derive(Debug, Clone, Copy, ValueEnum)]
enum Format {
    /// Extended XYZ for OVITO (orientations and spherocylinder shapes).
    Xyz,
    /// LAMMPS dump (custom, text) with quaternions and shapes, for OVITO and LAMMPS tools.
    Lammps,
}

/// Which engine runs: not part of the physics, so not a configuration key.
#[derive(Debug, Default, Args)]
struct BackendArgs {
    /// `cpu`, or `gpu` (wgpu compute shaders on Vulkan: shear at fixed volume; a sweep runs
    /// its points as one batched ensemble).
    #[arg(long, default_value = "cpu")]
    backend: String,
    /// Precision of the GPU backend: `f64` or `f32`.
    #[arg(long, default_value = "f64")]
    precision: String,
    /// GPU backend: slots of each neighbour row (default: sized from the initial lists); a run
    /// stopped by a row overflow continues with `resume --backend gpu --row-capacity N`.
    #[arg(long)]
    row_capacity: Option<u32>,
}

impl BackendArgs {
    fn backend(&self) -> Result<Backend, Box<dyn std::error::Error>> {
        Ok(Backend::parse(&self.backend, &self.precision)?)
    }
}

/// Flags shared by the run commands; each overrides its configuration key.
#[derive(Debug, Default, Args)]
struct RunArgs {
    #[command(flatten)]
    engine: BackendArgs,
    /// Configuration file (TOML); missing keys take the defaults.
    #[arg(long)]
    config: Option<PathBuf>,
    /// Sets any key, e.g. `--set shear.sample_interval=0.02` (repeatable).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    set: Vec<String>,
    /// system.n: number of particles.
    #[arg(long, allow_hyphen_values = true)]
    n: Option<usize>,
    /// system.aspect_ratio: L/D.
    #[arg(long, allow_hyphen_values = true)]
    ar: Option<f64>,
    /// dynamics.mu: friction coefficient.
    #[arg(long, allow_hyphen_values = true)]
    mu: Option<f64>,
    /// system.phi: volume fraction (the initial one for pressure-shear).
    #[arg(long, allow_hyphen_values = true)]
    phi: Option<f64>,
    /// dynamics.shear_rate.
    #[arg(long, allow_hyphen_values = true)]
    rate: Option<f64>,
    /// shear.strain: measured strain.
    #[arg(long, allow_hyphen_values = true)]
    strain: Option<f64>,
    /// shear.transient: strain discarded first.
    #[arg(long, allow_hyphen_values = true)]
    transient: Option<f64>,
    /// pressure_shear.pressure: target pressure.
    #[arg(long, allow_hyphen_values = true)]
    pressure: Option<f64>,
    /// compress.phi_min.
    #[arg(long, allow_hyphen_values = true)]
    phi_min: Option<f64>,
    /// compress.phi_max.
    #[arg(long, allow_hyphen_values = true)]
    phi_max: Option<f64>,
    /// system.seed.
    #[arg(long, allow_hyphen_values = true)]
    seed: Option<u64>,
    /// output.threads (0: every core).
    #[arg(long, allow_hyphen_values = true)]
    threads: Option<usize>,
    /// output.path: the run file.
    #[arg(long)]
    out: Option<PathBuf>,
    /// output.checkpoint_interval, in wall-clock seconds.
    #[arg(long, allow_hyphen_values = true)]
    checkpoint_interval: Option<f64>,
    /// No progress output.
    #[arg(long)]
    quiet: bool,
    /// One line per sample instead of a progress bar.
    #[arg(long)]
    lines: bool,
    /// Replace an output file that holds a finished or an interrupted run.
    #[arg(long)]
    force: bool,
    /// Check the configuration and print what the run would do (its box, steps and memory);
    /// run nothing and touch no file.
    #[arg(long)]
    check: bool,
}

impl RunArgs {
    fn config(&self) -> Result<Config, Box<dyn std::error::Error>> {
        let mut c = match &self.config {
            Some(p) => Config::from_file(p)?,
            None => Config::default(),
        };
        for kv in &self.set {
            let (k, v) = kv
                .split_once('=')
                .ok_or_else(|| format!("--set `{kv}`: expected KEY=VALUE"))?;
            c.set(k.trim(), v.trim())?;
        }
        macro_rules! over {
            ($flag:expr, $field:expr) => {
                if let Some(v) = $flag.clone() {
                    $field = v;
                }
            };
        }
        over!(self.n, c.system.n);
        over!(self.ar, c.system.aspect_ratio);
        over!(self.mu, c.dynamics.mu);
        over!(self.phi, c.system.phi);
        over!(self.rate, c.dynamics.shear_rate);
        over!(self.strain, c.shear.strain);
        over!(self.transient, c.shear.transient);
        over!(self.pressure, c.pressure_shear.pressure);
        over!(self.phi_min, c.compress.phi_min);
        over!(self.phi_max, c.compress.phi_max);
        over!(self.seed, c.system.seed);
        over!(self.threads, c.output.threads);
        over!(self.out, c.output.path);
        over!(self.checkpoint_interval, c.output.checkpoint_interval);
        Ok(c)
    }

    fn sink(&self) -> Box<dyn ProgressSink + Send> {
        sink(self.quiet, self.lines)
    }
}

/// Silent with `--quiet`, a line per sample with `--lines`, else a bar on a terminal.
fn sink(quiet: bool, lines: bool) -> Box<dyn ProgressSink + Send> {
    if quiet {
        Box::new(Silent)
    } else if lines {
        Box::new(Lines::every_unit())
    } else {
        progress::auto()
    }
}

/// SIGINT and SIGTERM ask for a checkpoint and a clean stop.
fn signals() -> Result<Interrupt, Box<dyn std::error::Error>> {
    let stop = Arc::new(AtomicBool::new(false));
    for sig in [signal_hook::consts::SIGINT, signal_hook::consts::SIGTERM] {
        // A second signal while the first is being handled ends the process at once.
        signal_hook::flag::register_conditional_shutdown(sig, 130, stop.clone())?;
        signal_hook::flag::register(sig, stop.clone())?;
    }
    Ok(Interrupt { stop, poll: None })
}

fn threads(n: usize) -> Result<(), Box<dyn std::error::Error>> {
    if n > 0 {
        rayon::ThreadPoolBuilder::new()
            .num_threads(n)
            .build_global()?;
    }
    Ok(())
}

fn outcome_code(o: Outcome) -> ExitCode {
    match o {
        Outcome::Finished => ExitCode::SUCCESS,
        Outcome::AlreadyFinished => {
            eprintln!("the run is already finished");
            ExitCode::SUCCESS
        }
        Outcome::Interrupted => ExitCode::from(130),
    }
}

fn main_inner(cli: Cli) -> Result<ExitCode, Box<dyn std::error::Error>> {
    let run =
        |args: &RunArgs, kind: ProtocolKind| -> Result<ExitCode, Box<dyn std::error::Error>> {
            let config = args.config()?;
            let backend = args.engine.backend()?;
            let plan = spherocyl_run::preflight::check(&config, kind, backend)?;
            if args.check {
                print!("{}", describe_plan(&config, kind, &plan));
                return Ok(ExitCode::SUCCESS);
            }
            threads(config.output.threads)?;
            let opts = RunOptions {
                interrupt: signals()?,
                backend,
                row_capacity: args.engine.row_capacity,
                overwrite: args.force,
            };
            Ok(outcome_code(start(&config, kind, &opts, args.sink().as_mut())?))
        };
    match cli
        .command
        .unwrap_or_else(|| Command::Shear(RunArgs::default()))
    {
        Command::Shear(a) => run(&a, ProtocolKind::Shear),
        Command::PressureShear(a) => run(&a, ProtocolKind::PressureShear),
        Command::Compress(a) => run(&a, ProtocolKind::Compress),
        Command::ShowConfig(a) => {
            let config = a.config()?;
            print!("{}", config.to_toml());
            // The configuration as it is, valid or not; but say what a run would refuse.
            for kind in [ProtocolKind::Shear, ProtocolKind::PressureShear, ProtocolKind::Compress] {
                if let Err(e) = config.validate(kind) {
                    eprintln!("warning: `spherocyl {}` would refuse this configuration: {e}", kind.name());
                }
            }
            Ok(ExitCode::SUCCESS)
        }
        Command::Resume {
            file,
            quiet,
            lines,
            backend,
        } => {
            // The stored thread count when the file can be read now; `resume` itself says why
            // it cannot (a run in progress, a damaged file it rebuilds).
            let stored = spherocyl_run::run::stored_config(&file).map(|(_, c)| c.output.threads);
            threads(stored.unwrap_or(0))?;
            let opts = RunOptions {
                interrupt: signals()?,
                backend: backend.backend()?,
                row_capacity: backend.row_capacity,
                overwrite: false,
            };
            Ok(outcome_code(resume(&file, &opts, sink(quiet, lines).as_mut())?))
        }
        Command::Sweep {
            file,
            out_dir,
            plan: true,
            ..
        } => {
            let (spec, points) = sweep_points(&file, out_dir.as_deref())?;
            print!("{}", plan(&spec, &points)?);
            Ok(ExitCode::SUCCESS)
        }
        Command::Sweep {
            file,
            out_dir,
            quiet,
            backend,
            ..
        } => {
            let opts = RunOptions {
                interrupt: signals()?,
                backend: backend.backend()?,
                row_capacity: backend.row_capacity,
                overwrite: false,
            };
            let (spec, points) = sweep_points(&file, out_dir.as_deref())?;
            let mut sink = sink(quiet, true);
            let (statuses, summary) = run_sweep(&spec, &points, &opts, sink.as_mut())?;
            let failed = statuses
                .iter()
                .filter(|s| matches!(s, PointStatus::Failed(_)))
                .count();
            let interrupted = statuses.contains(&PointStatus::Interrupted);
            sink.note(&format!("summary: {}", summary.display()));
            Ok(if failed > 0 {
                eprintln!("{failed} of {} runs failed (see the summary)", points.len());
                ExitCode::FAILURE
            } else if interrupted {
                ExitCode::from(130)
            } else {
                ExitCode::SUCCESS
            })
        }
        Command::Info { file, json } => {
            let info = read_info(&file)?;
            if json {
                println!("{}", serde_json::to_string_pretty(&info.to_json())?);
            } else {
                print!("{}", info.to_text());
            }
            Ok(ExitCode::SUCCESS)
        }
        Command::Export {
            file,
            format,
            out,
            force,
        } => {
            let (extension, export): (_, fn(&std::path::Path, &std::path::Path, bool) -> _) = match format {
                Format::Xyz => ("xyz", export_xyz_file),
                Format::Lammps => ("dump", export_lammps_file),
            };
            let out = out.unwrap_or_else(|| file.with_extension(extension));
            let frames = export(&file, &out, force).map_err(|e| spherocyl_run::info::unreadable(&file, e))?;
            eprintln!("{frames} frames written to {}", out.display());
            Ok(ExitCode::SUCCESS)
        }
    }
}

/// The points of a sweep with their cost in particle-steps, and whether each is done or
/// refused, then the total.
fn plan(
    spec: &spherocyl_run::sweep::SweepSpec,
    points: &[spherocyl_run::sweep::SweepPoint],
) -> Result<String, Box<dyn std::error::Error>> {
    let mut out = String::new();
    let mut total = 0.0;
    let mut bound = false;
    for p in points {
        let (cost, exact) = planned_particle_steps(&p.config, spec.protocol)?;
        total += cost;
        bound |= !exact;
        let done = if let Some(why) = spherocyl_run::sweep::existing_differs(&p.config, spec.protocol) {
            format!("  (refused: {why})")
        } else if spherocyl_run::io::results_complete(&p.config.output.path) {
            "  (done)".to_string()
        } else {
            String::new()
        };
        out.push_str(&format!(
            "{}  {cost:.3e}{}{done}\n",
            p.config.output.path.display(),
            if exact { "" } else { " at most" }
        ));
    }
    out.push_str(&format!(
        "{} points, {total:.3e} particle-steps{}\n",
        points.len(),
        if bound {
            " at most (compression stages counted at their relaxation cap)"
        } else {
            ""
        }
    ));
    Ok(out)
}

/// What `--check` prints: the run's box, steps and memory, and the CPU's instruction-set path.
fn describe_plan(config: &Config, kind: ProtocolKind, plan: &spherocyl_run::preflight::RunPlan) -> String {
    format!(
        "{} run of {} particles (AR = {}): a box of side {:.4}; {:.3e} preparation steps and {:.3e} protocol steps{}; about {} of memory; output {}\n",
        kind.name(),
        config.system.n,
        config.system.aspect_ratio,
        plan.preparation.box_side,
        plan.preparation.compression_steps,
        plan.protocol_steps,
        if kind == ProtocolKind::Compress { " at most" } else { "" },
        spherocyl_run::preflight::bytes(plan.memory_bytes),
        config.output.path.display()
    ) + &match plan.cpu_path {
        Some(path) => format!("CPU force passes: the {path} instruction-set path\n"),
        None => String::new(),
    }
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    match main_inner(cli) {
        Ok(code) => code,
        Err(e) => {
            eprintln!("error: {e}");
            // Stopped by a signal before anything was written: the signal's exit code.
            let interrupted = e
                .downcast_ref::<spherocyl_run::RunError>()
                .is_some_and(|e| matches!(e, spherocyl_run::RunError::Interrupted { .. }));
            if interrupted { ExitCode::from(130) } else { ExitCode::FAILURE }
        }
    }
}
