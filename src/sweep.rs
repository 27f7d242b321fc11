//! Sweeps: the Cartesian product of lists of parameters, one run file per point plus one
//! summary table, run in parallel over cores; finished points are skipped on restart and
//! interrupted ones resumed from their checkpoints.
//!
//! A sweep file is a configuration (the base of every point) plus a `[sweep]` table:
//! ```toml
//! [shear]
//! strain = 2.0
//! [sweep]
//! protocol = "shear"          # or "pressure-shear", "compress"
//! aspect_ratio = [0.5, 1.0]   # system.aspect_ratio
//! mu = [0.0, 1.0]             # dynamics.mu
//! phi = [0.55]                # system.phi
//! shear_rate = [1e-3, 1e-4]   # dynamics.shear_rate
//! seed = [1]                  # system.seed
//! out_dir = "sweep"
//! jobs = 0                    # runs at once, 0 for every core
//! ```
//!
//! A sweep whose parts need different lists (say, frictional and frictionless flow curves at
//! their own volume fractions) lists them as `[[sweep.grid]]` tables. Each grid is a Cartesian
//! product of its own lists, falling back to the `[sweep]` lists and then to the base; `set`
//! overrides any other key of that grid's points. The points are the union of the grids, in
//! order; a point that two grids both produce with the same configuration is run once.
//! ```toml
//! [sweep]
//! aspect_ratio = [1.0]
//! shear_rate = [1e-3, 1e-4]
//! [[sweep.grid]]
//! mu = [0.0]
//! phi = [0.66, 0.70]
//! [[sweep.grid]]
//! mu = [1.0]
//! phi = [0.56, 0.58]
//! set = { "shear.strain" = 4.0 }
//! ```

use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::atomic::Ordering;

use rayon::prelude::*;
use serde::Deserialize;

use crate::config::{Config, ConfigError, ProtocolKind};
use crate::info::read_info;
use crate::io::{IoError, checkpoint_path};
use crate::run::{
    Backend, Outcome, Report, RunError, RunOptions, read_run_config, results_complete, resume,
    start,
};

/// The `[sweep]` table.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SweepSpec {
    /// Protocol of every point. Default shear.
    #[serde(default = "default_protocol")]
    pub protocol: ProtocolKind,
    /// Aspect ratios (default: the base's).
    pub aspect_ratio: Option<Vec<f64>>,
    /// Friction coefficients.
    pub mu: Option<Vec<f64>>,
    /// Volume fractions.
    pub phi: Option<Vec<f64>>,
    /// Shear rates.
    pub shear_rate: Option<Vec<f64>>,
    /// Seeds.
    pub seed: Option<Vec<u64>>,
    /// Directory of the run files and `summary.csv`. Default `sweep`.
    #[serde(default = "default_dir")]
    pub out_dir: PathBuf,
    /// Runs at once; 0 for every core. Default 0.
    #[serde(default)]
    pub jobs: usize,
    /// Parts of the sweep with their own lists; empty for one grid of the lists above.
    #[serde(default)]
    pub grid: Vec<GridSpec>,
}

/// One `[[sweep.grid]]` table: lists that replace the `[sweep]` ones for this part, and
/// overrides (`"table.key" = value`) of the base configuration.
#[derive(Debug, Clone, PartialEq, Deserialize, Default)]
#[serde(deny_unknown_fields)]
pub struct GridSpec {
    /// Aspect ratios.
    pub aspect_ratio: Option<Vec<f64>>,
    /// Friction coefficients.
    pub mu: Option<Vec<f64>>,
    /// Volume fractions.
    pub phi: Option<Vec<f64>>,
    /// Shear rates.
    pub shear_rate: Option<Vec<f64>>,
    /// Seeds.
    pub seed: Option<Vec<u64>>,
    /// Other keys of the configuration, by dotted name (as `--set`).
    #[serde(default)]
    pub set: toml::Table,
}

fn default_protocol() -> ProtocolKind {
    ProtocolKind::Shear
}

fn default_dir() -> PathBuf {
    PathBuf::from("sweep")
}

/// One point of a sweep.
#[derive(Debug, Clone)]
pub struct SweepPoint {
    /// Its configuration (output path inside the sweep directory).
    pub config: Config,
}

/// Reads a sweep file: the base configuration and the sweep table.
pub fn read_sweep(path: &Path) -> Result<(Config, SweepSpec), ConfigError> {
    let text = std::fs::read_to_string(path).map_err(|source| ConfigError::Read {
        path: path.to_path_buf(),
        source,
    })?;
    parse_sweep(&text, &path.display().to_string())
}

/// Parses the text of a sweep file; `origin` names it in errors.
pub fn parse_sweep(text: &str, origin: &str) -> Result<(Config, SweepSpec), ConfigError> {
    let origin = origin.to_string();
    let mut table: toml::Table = toml::from_str(text).map_err(|e| ConfigError::Parse {
        origin: origin.clone(),
        message: e.to_string(),
    })?;
    let spec = table.remove("sweep").ok_or_else(|| ConfigError::Parse {
        origin: origin.clone(),
        message: "missing the [sweep] table".into(),
    })?;
    let spec: SweepSpec = spec
        .try_into()
        .map_err(|e: toml::de::Error| ConfigError::Parse {
            origin: format!("{origin} [sweep]"),
            message: e.to_string(),
        })?;
    let base: Config = toml::Value::Table(table)
        .try_into()
        .map_err(|e: toml::de::Error| ConfigError::Parse {
            origin: origin.clone(),
            message: e.to_string(),
        })?;
    Ok((base, spec))
}

/// The points of the sweep: the Cartesian product of each grid (seed fastest), grid after
/// grid; a point produced twice with the same configuration appears once.
pub fn expand(base: &Config, spec: &SweepSpec) -> Result<Vec<SweepPoint>, ConfigError> {
    let whole = GridSpec::default();
    let grids: Vec<(String, &GridSpec)> = if spec.grid.is_empty() {
        vec![("sweep".to_string(), &whole)]
    } else {
        spec.grid
            .iter()
            .enumerate()
            .map(|(k, g)| (format!("sweep.grid[{k}]"), g))
            .collect()
    };
    let mut points: Vec<SweepPoint> = Vec::new();
    for (label, grid) in grids {
        let mut base = base.clone();
        for (key, value) in &grid.set {
            check_override(&label, key, value)?;
            base.set(key, &value.to_string())?;
        }
        let pick = |own: &Option<Vec<f64>>, top: &Option<Vec<f64>>, d: f64| {
            own.clone()
                .or_else(|| top.clone())
                .unwrap_or_else(|| vec![d])
        };
        let ars = pick(
            &grid.aspect_ratio,
            &spec.aspect_ratio,
            base.system.aspect_ratio,
        );
        let mus = pick(&grid.mu, &spec.mu, base.dynamics.mu);
        let phis = pick(&grid.phi, &spec.phi, base.system.phi);
        let rates = pick(&grid.shear_rate, &spec.shear_rate, base.dynamics.shear_rate);
        let seeds = grid
            .seed
            .clone()
            .or_else(|| spec.seed.clone())
            .unwrap_or_else(|| vec![base.system.seed]);
        for (name, len) in [
            ("aspect_ratio", ars.len()),
            ("mu", mus.len()),
            ("phi", phis.len()),
            ("shear_rate", rates.len()),
            ("seed", seeds.len()),
        ] {
            if len == 0 {
                return Err(ConfigError::OutOfRange {
                    key: format!("{label}.{name}"),
                    value: "[]".into(),
                    allowed: "a non-empty list".into(),
                });
            }
        }
        for &ar in &ars {
            for &mu in &mus {
                for &phi in &phis {
                    for &rate in &rates {
                        for &seed in &seeds {
                            let mut c = base.clone();
                            c.system.aspect_ratio = ar;
                            c.dynamics.mu = mu;
                            c.system.phi = phi;
                            c.dynamics.shear_rate = rate;
                            c.system.seed = seed;
                            c.output.threads = 1;
                            c.output.path = spec.out_dir.join(point_file_name(spec.protocol, &c));
                            c.validate(spec.protocol)?;
                            match points
                                .iter()
                                .find(|p| p.config.output.path == c.output.path)
                            {
                                Some(p) if p.config == c => {}
                                Some(_) => {
                                    return Err(ConfigError::OutOfRange {
                                        key: format!("{label}.set"),
                                        value: c.output.path.display().to_string(),
                                        allowed: "overrides that do not give one file name two \
                                                  different configurations (vary them in a \
                                                  separate sweep)"
                                            .into(),
                                    });
                                }
                                None => points.push(SweepPoint { config: c }),
                            }
                        }
                    }
                }
            }
        }
    }
    Ok(points)
}

/// A `set` override must name one key (a dotted name in quotes: a bare `compress.phi_min`
/// is a nested TOML table, which would replace the whole table) and not one that the grid
/// sweeps or the sweep places (`output.*`).
fn check_override(label: &str, key: &str, value: &toml::Value) -> Result<(), ConfigError> {
    let bad = |allowed: &str| ConfigError::OutOfRange {
        key: format!("{label}.set.{key}"),
        value: value.to_string(),
        allowed: allowed.into(),
    };
    if value.is_table() {
        return Err(bad(
            "a single value: write the dotted key in quotes, e.g. \"compress.phi_min\" = 0.64",
        ));
    }
    const SWEPT: [&str; 5] = [
        "system.aspect_ratio",
        "dynamics.mu",
        "system.phi",
        "dynamics.shear_rate",
        "system.seed",
    ];
    if SWEPT.contains(&key) {
        return Err(bad(
            "a key the grid does not sweep (give it as the grid's list instead)",
        ));
    }
    if key.starts_with("output.") {
        return Err(bad(
            "a key outside [output] (the sweep sets each point's file and threads)",
        ));
    }
    Ok(())
}

/// The run file name of a sweep point: protocol and the five swept values.
pub fn point_file_name(protocol: ProtocolKind, c: &Config) -> String {
    format!(
        "{}_ar{}_mu{}_phi{}_rate{:e}_seed{}.h5",
        protocol.name(),
        c.system.aspect_ratio,
        c.dynamics.mu,
        c.system.phi,
        c.dynamics.shear_rate,
        c.system.seed
    )
}

/// When the run file of a point already exists with another protocol or configuration, the
/// reason (naming the first differing key): reusing it would give results of another run.
pub fn existing_differs(c: &Config, protocol: ProtocolKind) -> Option<String> {
    let path = &c.output.path;
    if !path.exists() {
        return None;
    }
    let (kind, text) = match read_run_config(path) {
        Ok(x) => x,
        Err(_) => return None, // unreadable: the run or resume reports it
    };
    let stored = match Config::from_toml(&text, "stored configuration") {
        Ok(s) => s,
        Err(e) => return Some(format!("{}: {e}", path.display())),
    };
    if kind != protocol {
        return Some(format!(
            "{} holds a {} run, not {}; remove it or use another out_dir",
            path.display(),
            kind.name(),
            protocol.name()
        ));
    }
    let mut a = stored;
    a.output.path = c.output.path.clone();
    a.output.threads = c.output.threads;
    a.output.checkpoint_interval = c.output.checkpoint_interval;
    if a == *c {
        return None;
    }
    let flat = |c: &Config| -> Vec<(String, String)> {
        let mut out = Vec::new();
        if let Ok(toml::Value::Table(t)) = toml::Value::try_from(c) {
            for (table, v) in t {
                if let toml::Value::Table(inner) = v {
                    for (k, x) in inner {
                        out.push((format!("{table}.{k}"), x.to_string()));
                    }
                }
            }
        }
        out
    };
    let (fa, fc) = (flat(&a), flat(c));
    let key = fa.iter().zip(&fc).find(|(x, y)| x != y).map_or_else(
        || "?".to_string(),
        |(x, y)| format!("{} = {} there, {} here", x.0, x.1, y.1),
    );
    Some(format!(
        "{} was run with another configuration ({key}); remove it or use another out_dir",
        path.display()
    ))
}

/// Particle-steps a point costs: exact for shear runs (N times the steps of transient +
/// strain), an upper bound for compression cycles (every stage at its relaxation cap). The
/// flag tells which.
pub fn planned_particle_steps(c: &Config, protocol: ProtocolKind) -> (f64, bool) {
    let n = c.system.n as f64;
    match protocol {
        ProtocolKind::Compress => {
            let p = &c.compress;
            (
                n * p.stages().len() as f64 * p.max_relax_steps as f64,
                false,
            )
        }
        _ => {
            let strain = c.shear.transient + c.shear.strain;
            (
                n * (strain / (c.dynamics.shear_rate * c.dynamics.dt)).round(),
                true,
            )
        }
    }
}

/// Status of one point after [`run_sweep`].
#[derive(Debug, Clone, PartialEq)]
pub enum PointStatus {
    /// Run now and finished.
    Ran,
    /// Already finished before.
    Skipped,
    /// Stopped by a signal (checkpoint written).
    Interrupted,
    /// Failed with this message.
    Failed(String),
}

/// Runs every point not yet finished, then writes `summary.csv` in the sweep directory
/// (`out_dir` when given, else the file's `sweep.out_dir`). Returns each point's status and
/// the summary path.
pub fn run_sweep(
    path: &Path,
    out_dir: Option<&Path>,
    opts: &RunOptions,
) -> Result<(Vec<(SweepPoint, PointStatus)>, PathBuf), RunError> {
    let (base, mut spec) = read_sweep(path)?;
    if let Some(d) = out_dir {
        spec.out_dir = d.to_path_buf();
    }
    let points = expand(&base, &spec)?;
    std::fs::create_dir_all(&spec.out_dir).map_err(|source| IoError::Fs {
        path: spec.out_dir.clone(),
        action: "cannot create the sweep directory".into(),
        source,
    })?;
    let jobs = if spec.jobs == 0 {
        std::thread::available_parallelism().map_or(1, |n| n.get())
    } else {
        spec.jobs
    };
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(jobs)
        .build()
        .map_err(|e| ConfigError::Parse {
            origin: "sweep.jobs".into(),
            message: e.to_string(),
        })?;
    let quiet = opts.report == Report::Quiet;
    let total = points.len();
    if let Backend::Gpu(precision) = opts.backend {
        let statuses = run_sweep_batched(&points, spec.protocol, precision, opts)?;
        let summary = spec.out_dir.join("summary.csv");
        write_summary(&summary, &points, &statuses)?;
        return Ok((points.into_iter().zip(statuses).collect(), summary));
    }
    let inner = RunOptions {
        report: Report::Quiet,
        stop: opts.stop.clone(),
        poll: opts.poll.clone(),
        backend: opts.backend,
        row_capacity: opts.row_capacity,
    };
    let statuses: Vec<PointStatus> = pool.install(|| {
        points
            .par_iter()
            .with_max_len(1)
            .map(|p| {
                let out = &p.config.output.path;
                let status = if let Some(m) = existing_differs(&p.config, spec.protocol) {
                    PointStatus::Failed(m)
                } else if results_complete(out) {
                    PointStatus::Skipped
                } else if opts.stop.load(Ordering::SeqCst) {
                    PointStatus::Interrupted
                } else {
                    let r = if checkpoint_path(out).exists() {
                        resume(out, &inner)
                    } else {
                        start(&p.config, spec.protocol, &inner)
                    };
                    match r {
                        Ok(Outcome::Finished) => PointStatus::Ran,
                        Ok(Outcome::AlreadyFinished) => PointStatus::Skipped,
                        Ok(Outcome::Interrupted) => PointStatus::Interrupted,
                        Err(e) => PointStatus::Failed(e.to_string()),
                    }
                };
                if !quiet {
                    eprintln!("[sweep of {total}] {}: {status:?}", out.display());
                }
                status
            })
            .collect()
    });
    let summary = spec.out_dir.join("summary.csv");
    write_summary(&summary, &points, &statuses)?;
    Ok((points.into_iter().zip(statuses).collect(), summary))
}

/// The points of a GPU sweep: the shear points as one batched ensemble.
fn run_sweep_batched(
    points: &[SweepPoint],
    protocol: ProtocolKind,
    precision: spherocyl_gpu::Precision,
    opts: &RunOptions,
) -> Result<Vec<PointStatus>, RunError> {
    if protocol != ProtocolKind::Shear {
        return Err(RunError::Backend(format!(
            "a `{}` sweep changes the box and runs on the CPU backend; the GPU backend runs `shear`",
            protocol.name()
        )));
    }
    let mut statuses: Vec<Option<PointStatus>> = points
        .iter()
        .map(|p| existing_differs(&p.config, protocol).map(PointStatus::Failed))
        .collect();
    let todo: Vec<usize> = (0..points.len()).filter(|&k| statuses[k].is_none()).collect();
    let configs: Vec<Config> = todo.iter().map(|&k| points[k].config.clone()).collect();
    let outcomes = crate::batch::run_batch(&configs, precision, opts)?;
    for (&k, o) in todo.iter().zip(outcomes) {
        statuses[k] = Some(match o {
            Ok(Outcome::Finished) => PointStatus::Ran,
            Ok(Outcome::AlreadyFinished) => PointStatus::Skipped,
            Ok(Outcome::Interrupted) => PointStatus::Interrupted,
            Err(e) => PointStatus::Failed(e.to_string()),
        });
    }
    Ok(statuses.into_iter().map(|s| s.expect("decided")).collect())
}

/// Columns of the summary taken from each run's results (mean and error for pairs).
const SUMMARY_RESULTS: [&str; 11] = [
    "shear_stress",
    "pressure",
    "s2",
    "coordination_number",
    "side_contacts_per_particle",
    "end_contacts_per_particle",
    "side_end_ratio",
    "sliding_fraction",
    "volume_fraction",
    "bagnold_viscosity",
    "jamming_density",
];

fn write_summary(
    path: &Path,
    points: &[SweepPoint],
    statuses: &[PointStatus],
) -> Result<(), RunError> {
    let fs = |source| IoError::Fs {
        path: path.to_path_buf(),
        action: "cannot write the sweep summary".into(),
        source,
    };
    let mut out = std::io::BufWriter::new(std::fs::File::create(path).map_err(fs)?);
    let mut header = vec![
        "file",
        "aspect_ratio",
        "mu",
        "phi",
        "shear_rate",
        "seed",
        "status",
    ]
    .into_iter()
    .map(String::from)
    .collect::<Vec<_>>();
    for r in SUMMARY_RESULTS {
        header.push(r.into());
        header.push(format!("{r}_error"));
    }
    header.push("particle_steps_per_second".into());
    writeln!(out, "{}", header.join(",")).map_err(fs)?;
    for (p, s) in points.iter().zip(statuses) {
        let c = &p.config;
        let status = match s {
            PointStatus::Ran | PointStatus::Skipped => "done".to_string(),
            PointStatus::Interrupted => "interrupted".to_string(),
            PointStatus::Failed(m) => format!("\"failed: {}\"", m.replace('"', "'")),
        };
        let mut row = vec![
            c.output
                .path
                .file_name()
                .map_or(String::new(), |f| f.to_string_lossy().into_owned()),
            c.system.aspect_ratio.to_string(),
            c.dynamics.mu.to_string(),
            c.system.phi.to_string(),
            c.dynamics.shear_rate.to_string(),
            c.system.seed.to_string(),
            status,
        ];
        let info = read_info(&c.output.path).ok().filter(|i| i.complete);
        for r in SUMMARY_RESULTS {
            let v = info.as_ref().and_then(|i| i.results.get(r));
            let (m, e) = match v {
                Some(serde_json::Value::Object(o)) => {
                    (o.get("mean").cloned(), o.get("error").cloned())
                }
                Some(x) => (Some(x.clone()), None),
                None => (None, None),
            };
            let show = |x: Option<serde_json::Value>| {
                x.and_then(|v| v.as_f64())
                    .map_or(String::new(), |f| f.to_string())
            };
            row.push(show(m));
            row.push(show(e));
        }
        let rate = info
            .as_ref()
            .and_then(|i| i.results.get("particle_steps_per_second"))
            .and_then(|v| v.as_f64())
            .map_or(String::new(), |f| format!("{f:.4e}"));
        row.push(rate);
        writeln!(out, "{}", row.join(",")).map_err(fs)?;
    }
    out.flush().map_err(fs)?;
    Ok(())
}
