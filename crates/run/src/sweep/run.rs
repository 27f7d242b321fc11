//! Running a sweep: one point ([`run_point`], what the command line's pool and Python's
//! executors call), all points of a file ([`run_sweep`], on the CPU in parallel or on the GPU
//! as batched ensembles), and the summary table that both the command line (`summary.csv`)
//! and Python (a pandas table) get from [`summary_table`].

use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::Mutex;

use rayon::prelude::*;

use super::spec::{SweepPoint, SweepSpec, existing_differs, expand, read_sweep};
use crate::backend::Backend;
use crate::config::{Config, ConfigError, ProtocolKind};
use crate::driver::Outcome;
use crate::error::RunError;
use crate::info::read_info;
use crate::io::{IoError, results_complete};
use crate::progress::{ProgressSink, Silent};
use crate::run::{RunOptions, resume, start};
use crate::schema::{SWEPT, checkpoint_path, summary_columns};

/// What became of one point.
#[derive(Debug, Clone, PartialEq)]
pub enum PointStatus {
    /// Run now from the start and finished.
    Ran,
    /// Continued from its checkpoint and finished.
    Resumed,
    /// Already finished before.
    Skipped,
    /// Stopped by an interrupt (checkpoint written).
    Interrupted,
    /// Failed with this message.
    Failed(String),
}

impl PointStatus {
    /// The status as written to the summary: `ran`, `resumed`, `skipped`, `interrupted` or
    /// `failed: <message>`.
    pub fn name(&self) -> String {
        match self {
            PointStatus::Ran => "ran".into(),
            PointStatus::Resumed => "resumed".into(),
            PointStatus::Skipped => "skipped".into(),
            PointStatus::Interrupted => "interrupted".into(),
            PointStatus::Failed(m) => format!("failed: {m}"),
        }
    }

    /// The status of a [`PointStatus::name`].
    pub fn from_name(name: &str) -> PointStatus {
        match name {
            "ran" => PointStatus::Ran,
            "resumed" => PointStatus::Resumed,
            "skipped" => PointStatus::Skipped,
            "interrupted" => PointStatus::Interrupted,
            other => PointStatus::Failed(other.strip_prefix("failed: ").unwrap_or(other).into()),
        }
    }

    /// The status of a point whose run ended with `r`.
    pub fn of(r: Result<Outcome, RunError>, resumed: bool) -> PointStatus {
        match r {
            Ok(Outcome::Finished) if resumed => PointStatus::Resumed,
            Ok(Outcome::Finished) => PointStatus::Ran,
            Ok(Outcome::AlreadyFinished) => PointStatus::Skipped,
            Ok(Outcome::Interrupted) | Err(RunError::Interrupted { .. }) => PointStatus::Interrupted,
            Err(e) => PointStatus::Failed(e.to_string()),
        }
    }
}

/// What to do with a point before running it: `Some(status)` when it must not run (its file
/// holds another configuration, it is finished, or a stop was asked for).
pub fn point_verdict(config: &Config, protocol: ProtocolKind, opts: &RunOptions) -> Option<PointStatus> {
    if let Some(m) = existing_differs(config, protocol) {
        Some(PointStatus::Failed(m))
    } else if results_complete(&config.output.path) {
        Some(PointStatus::Skipped)
    } else if opts.interrupt.stopped() {
        Some(PointStatus::Interrupted)
    } else {
        None
    }
}

/// Runs one point of `protocol` with `config` on the CPU or a single GPU system: refused when
/// its run file holds another configuration, skipped when finished, resumed from its
/// checkpoint, else started. Nothing is shown.
pub fn run_point(config: &Config, protocol: ProtocolKind, opts: &RunOptions) -> PointStatus {
    if let Some(s) = point_verdict(config, protocol, opts) {
        return s;
    }
    let out = &config.output.path;
    let resumed = checkpoint_path(out).exists();
    let r = if resumed {
        resume(out, opts, &mut Silent)
    } else {
        start(config, protocol, opts, &mut Silent)
    };
    PointStatus::of(r, resumed)
}

/// The points of the sweep file `path` with their run files in `out_dir` (when given, else the
/// file's `sweep.out_dir`).
pub fn sweep_points(path: &Path, out_dir: Option<&Path>) -> Result<(SweepSpec, Vec<SweepPoint>), RunError> {
    let (base, mut spec) = read_sweep(path)?;
    if let Some(d) = out_dir {
        spec.out_dir = d.to_path_buf();
    }
    let points = expand(&base, &spec)?;
    Ok((spec, points))
}

/// Runs every point not yet finished, then writes `summary.csv` in the sweep directory. On the
/// CPU, `sweep.jobs` points run at once (each on one thread); on the GPU, the shear points run
/// as batched ensembles. `sink` hears of each point as it ends. Returns each point's status and
/// the summary's path.
pub fn run_sweep(
    spec: &SweepSpec,
    points: &[SweepPoint],
    opts: &RunOptions,
    sink: &mut (dyn ProgressSink + Send),
) -> Result<(Vec<PointStatus>, PathBuf), RunError> {
    std::fs::create_dir_all(&spec.out_dir).map_err(|source| IoError::Fs {
        path: spec.out_dir.clone(),
        action: "cannot create the sweep directory".into(),
        source,
    })?;
    let statuses = match opts.backend {
        Backend::Cpu => run_on_cpu(spec, points, opts, sink)?,
        #[cfg(feature = "gpu")]
        Backend::Gpu(precision) => {
            let configs: Vec<Config> = points.iter().map(|p| p.config.clone()).collect();
            run_batched(&configs, spec.protocol, precision, opts, sink)?
        }
    };
    let summary = spec.out_dir.join("summary.csv");
    write_summary(&summary, points, &statuses)?;
    Ok((statuses, summary))
}

fn run_on_cpu(
    spec: &SweepSpec,
    points: &[SweepPoint],
    opts: &RunOptions,
    sink: &mut (dyn ProgressSink + Send),
) -> Result<Vec<PointStatus>, RunError> {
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
    let total = points.len();
    let sink = Mutex::new(sink);
    Ok(pool.install(|| {
        points
            .par_iter()
            .with_max_len(1)
            .map(|p| {
                let status = run_point(&p.config, spec.protocol, opts);
                let line = format!(
                    "[sweep of {total}] {}: {}",
                    p.config.output.path.display(),
                    status.name()
                );
                sink.lock().expect("a sink").note(&line);
                status
            })
            .collect()
    }))
}

/// The shear points `points` as batched GPU ensembles, each keeping its own run file: refused
/// for protocols that change the box; a point whose file holds another configuration fails
/// alone.
#[cfg(feature = "gpu")]
pub fn run_batched(
    points: &[Config],
    protocol: ProtocolKind,
    precision: crate::backend::Precision,
    opts: &RunOptions,
    sink: &mut dyn ProgressSink,
) -> Result<Vec<PointStatus>, RunError> {
    Backend::Gpu(precision).check(protocol)?;
    let mut statuses: Vec<Option<PointStatus>> = points
        .iter()
        .map(|c| existing_differs(c, protocol).map(PointStatus::Failed))
        .collect();
    let todo: Vec<usize> = (0..points.len()).filter(|&k| statuses[k].is_none()).collect();
    let configs: Vec<Config> = todo.iter().map(|&k| points[k].clone()).collect();
    let done = crate::batch::run_batch(&configs, precision, opts, sink)?;
    for (&k, s) in todo.iter().zip(done) {
        statuses[k] = Some(s);
    }
    Ok(statuses.into_iter().map(|s| s.expect("decided")).collect())
}

/// One cell of the summary table.
#[derive(Debug, Clone, PartialEq)]
pub enum Cell {
    /// Text (the file name, the status, a text value).
    Text(String),
    /// A real number.
    Real(f64),
    /// An integer (a seed, a count).
    Integer(i64),
    /// No value (a result the run does not have, or an unfinished run).
    Missing,
}

impl Cell {
    fn of_toml(v: &toml::Value) -> Cell {
        match v {
            toml::Value::Float(x) => Cell::Real(*x),
            toml::Value::Integer(k) => Cell::Integer(*k),
            toml::Value::Boolean(b) => Cell::Integer(*b as i64),
            toml::Value::String(s) => Cell::Text(s.clone()),
            other => Cell::Text(other.to_string()),
        }
    }

    fn csv(&self) -> String {
        match self {
            Cell::Text(s) if s.contains([',', '"', '\n']) => {
                format!("\"{}\"", s.replace('"', "'").replace('\n', " "))
            }
            Cell::Text(s) => s.clone(),
            Cell::Real(x) => x.to_string(),
            Cell::Integer(k) => k.to_string(),
            Cell::Missing => String::new(),
        }
    }
}

/// The summary of a sweep's points with their statuses: its columns ([`summary_columns`])
/// and one row per point, in order: the run file (as the sweep names it, `out_dir/name`), the
/// swept values, the status, then the results of a finished run (missing cells otherwise).
pub fn summary_table(points: &[SweepPoint], statuses: &[PointStatus]) -> (Vec<String>, Vec<Vec<Cell>>) {
    let vary: Vec<String> = points
        .first()
        .map(|p| p.values.iter().skip(SWEPT.len()).map(|(k, _)| k.clone()).collect())
        .unwrap_or_default();
    let columns = summary_columns(&vary);
    let rows = points
        .iter()
        .zip(statuses)
        .map(|(p, s)| summary_row(p, s, &columns))
        .collect();
    (columns, rows)
}

/// The cells of `columns` for point `p` with status `s`.
fn summary_row(p: &SweepPoint, s: &PointStatus, columns: &[String]) -> Vec<Cell> {
    let path = &p.config.output.path;
    let mut cells: Vec<(String, Cell)> =
        vec![("file".into(), Cell::Text(path.display().to_string()))];
    for (name, v) in &p.values {
        cells.push((name.clone(), Cell::of_toml(v)));
    }
    cells.push(("status".into(), Cell::Text(s.name())));
    if let Some(info) = read_info(path).ok().filter(|i| i.complete) {
        for (name, v) in &info.results {
            match v {
                serde_json::Value::Object(o) => {
                    let get = |k: &str| {
                        o.get(k)
                            .and_then(|x| x.as_f64())
                            .map_or(Cell::Missing, Cell::Real)
                    };
                    cells.push((name.clone(), get("mean")));
                    cells.push((format!("{name}_error"), get("error")));
                }
                serde_json::Value::Number(x) => {
                    cells.push((name.clone(), x.as_f64().map_or(Cell::Missing, Cell::Real)))
                }
                _ => {}
            }
        }
    }
    columns
        .iter()
        .map(|c| {
            cells
                .iter()
                .find(|(n, _)| n == c)
                .map_or(Cell::Missing, |(_, v)| v.clone())
        })
        .collect()
}

/// Writes the summary table as CSV at `path` (replaced atomically).
pub fn write_summary(
    path: &Path,
    points: &[SweepPoint],
    statuses: &[PointStatus],
) -> Result<(), RunError> {
    let (columns, rows) = summary_table(points, statuses);
    let fs = |source| IoError::Fs {
        path: path.to_path_buf(),
        action: "cannot write the sweep summary".into(),
        source,
    };
    let tmp = crate::io::temporary_beside(path, "tmp");
    let mut out = std::io::BufWriter::new(std::fs::File::create(&tmp).map_err(fs)?);
    writeln!(out, "{}", columns.join(",")).map_err(fs)?;
    for row in rows {
        let line: Vec<String> = row.iter().map(Cell::csv).collect();
        writeln!(out, "{}", line.join(",")).map_err(fs)?;
    }
    let written = out
        .into_inner()
        .map_err(|e| fs(e.into_error()))
        .and_then(|f| f.sync_all().map_err(fs))
        .and_then(|_| std::fs::rename(&tmp, path).map_err(fs));
    if written.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    Ok(written?)
}
