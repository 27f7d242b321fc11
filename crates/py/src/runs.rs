//! Runs, sweeps and the run schema, for the Python package: thin calls into `spherocyl-run`, the
//! same layer as the command line.

use std::path::PathBuf;

use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};
use spherocyl_run::config::{Config, ProtocolKind};
use spherocyl_run::progress::{ProgressSink, Silent};
use spherocyl_run::schema as run_schema;
use spherocyl_run::sweep::{self, Cell, PointStatus, SweepPoint};
use spherocyl_run::{Outcome, RunOptions};

use crate::convert::{backend_of, invalid, run_err};
use crate::interrupt::PythonInterrupt;

fn protocol_kind(py: Python<'_>, name: &str) -> PyResult<ProtocolKind> {
    ProtocolKind::from_name(name).ok_or_else(|| {
        invalid(
            py,
            format!("`protocol` = {name:?}: allowed: \"shear\", \"pressure-shear\", \"compress\""),
        )
    })
}

fn row_capacity_of(py: Python<'_>, v: Option<&Bound<'_, PyAny>>) -> PyResult<Option<u32>> {
    Ok(crate::convert::count(py, v, "row_capacity", None, 1, u32::MAX as u64)?.map(|k| k as u32))
}

fn config_of(py: Python<'_>, text: &str, origin: &str) -> PyResult<Config> {
    Config::from_toml(text, origin).map_err(|e| invalid(py, e.to_string()))
}

/// Nothing when `quiet`, else what `Simulation.run(progress=True)` shows: the engine's bar on a
/// terminal, `spherocyl.progress.reporter()` in a notebook or a pipe.
fn sink_of(py: Python<'_>, quiet: bool) -> PyResult<Box<dyn ProgressSink + Send>> {
    if quiet { Ok(Box::new(Silent)) } else { crate::simulation::progress_sink(py, None) }
}

/// KeyboardInterrupt after an interrupted run (its checkpoints written).
fn interrupted(poll: &PythonInterrupt, what: String) -> PyErr {
    let _ = poll.take();
    pyo3::exceptions::PyKeyboardInterrupt::new_err(what)
}

/// Runs a protocol (`shear`, `pressure-shear`, `compress`) with a configuration given as TOML
/// text, writing its H5MD file (the same as the command line). The GIL is released; Ctrl-C
/// writes a checkpoint and raises KeyboardInterrupt. Returns the run file's path.
#[pyfunction]
#[pyo3(signature = (protocol, config_toml, quiet=true, backend="cpu", precision="f64", row_capacity=None, overwrite=false))]
#[allow(clippy::too_many_arguments)]
pub fn run_protocol(
    py: Python<'_>,
    protocol: &str,
    config_toml: &str,
    quiet: bool,
    backend: &str,
    precision: &str,
    row_capacity: Option<&Bound<'_, PyAny>>,
    overwrite: bool,
) -> PyResult<String> {
    let row_capacity = row_capacity_of(py, row_capacity)?;
    let kind = protocol_kind(py, protocol)?;
    let backend = backend_of(py, backend, precision)?;
    let config = config_of(py, config_toml, "configuration")?;
    config.validate(kind).map_err(|e| invalid(py, e.to_string()))?;
    let (poll, interrupt) = PythonInterrupt::new();
    let opts = RunOptions {
        interrupt,
        backend,
        row_capacity,
        overwrite,
    };
    let path = config.output.path.display().to_string();
    let mut sink = sink_of(py, quiet)?;
    match py.detach(|| spherocyl_run::start(&config, kind, &opts, sink.as_mut())) {
        Ok(Outcome::Interrupted) => Err(interrupted(
            &poll,
            format!("interrupted; checkpoint written, continue with spherocyl.resume({path:?})"),
        )),
        Ok(_) => Ok(path),
        // Ctrl-C during the preparation: nothing was written; the handler's own exception.
        Err(spherocyl_run::RunError::Interrupted { during }) => Err(poll.take().unwrap_or_else(|| {
            pyo3::exceptions::PyKeyboardInterrupt::new_err(format!("interrupted {during}; nothing was written"))
        })),
        Err(e) => Err(run_err(py, e)),
    }
}

/// Continues an interrupted run file from its checkpoint. Returns its path.
#[pyfunction]
#[pyo3(signature = (path, quiet=true, backend="cpu", precision="f64", row_capacity=None))]
pub fn resume(
    py: Python<'_>,
    path: &str,
    quiet: bool,
    backend: &str,
    precision: &str,
    row_capacity: Option<&Bound<'_, PyAny>>,
) -> PyResult<String> {
    let row_capacity = row_capacity_of(py, row_capacity)?;
    let (poll, interrupt) = PythonInterrupt::new();
    let opts = RunOptions {
        interrupt,
        backend: backend_of(py, backend, precision)?,
        row_capacity,
        overwrite: false,
    };
    let p = PathBuf::from(path);
    let mut sink = sink_of(py, quiet)?;
    match py.detach(|| spherocyl_run::resume(&p, &opts, sink.as_mut())) {
        Ok(Outcome::Interrupted) => Err(interrupted(
            &poll,
            format!("interrupted; checkpoint written, continue with spherocyl.resume({path:?})"),
        )),
        Ok(_) => Ok(path.to_string()),
        Err(e) => Err(run_err(py, e)),
    }
}

/// Runs one sweep point on the CPU, as `spherocyl sweep` does: "failed: <reason>" when its run
/// file holds another configuration, "skipped" when finished, "resumed" from its checkpoint,
/// else "ran" (or "failed: <reason>"). Ctrl-C writes a checkpoint and raises
/// KeyboardInterrupt.
#[pyfunction]
pub fn run_point(py: Python<'_>, protocol: &str, config_toml: &str) -> PyResult<String> {
    let kind = protocol_kind(py, protocol)?;
    let config = config_of(py, config_toml, "configuration")?;
    let (poll, interrupt) = PythonInterrupt::new();
    let opts = RunOptions {
        interrupt,
        ..Default::default()
    };
    let status = py.detach(|| sweep::run_point(&config, kind, &opts));
    if status == PointStatus::Interrupted && opts.interrupt.stopped() {
        return Err(interrupted(
            &poll,
            "interrupted; checkpoint written, run the sweep again to continue".into(),
        ));
    }
    Ok(status.name())
}

/// Runs sweep points of `protocol`, given as configuration TOML texts, as batched ensembles on
/// the GPU (each point keeps its own run file and checkpoint; only `shear` runs there). Returns
/// each point's status, as `run_point` does.
#[pyfunction]
#[pyo3(signature = (protocol, config_tomls, precision="f64", quiet=true, row_capacity=None))]
pub fn run_batch(
    py: Python<'_>,
    protocol: &str,
    config_tomls: Vec<String>,
    precision: &str,
    quiet: bool,
    row_capacity: Option<&Bound<'_, PyAny>>,
) -> PyResult<Vec<String>> {
    let row_capacity = row_capacity_of(py, row_capacity)?;
    let kind = protocol_kind(py, protocol)?;
    let backend = backend_of(py, "gpu", precision)?;
    let mut configs = Vec::with_capacity(config_tomls.len());
    for (k, text) in config_tomls.iter().enumerate() {
        let c = config_of(py, text, &format!("configuration {k}"))?;
        c.validate(kind).map_err(|e| invalid(py, e.to_string()))?;
        configs.push(c);
    }
    #[cfg(feature = "gpu")]
    {
        let spherocyl_run::Backend::Gpu(precision) = backend else {
            unreachable!("\"gpu\" parses to the GPU backend")
        };
        let (poll, interrupt) = PythonInterrupt::new();
        let opts = RunOptions {
            interrupt,
            backend,
            row_capacity,
            overwrite: false,
        };
        let mut sink: Box<dyn ProgressSink + Send> = if quiet {
            Box::new(Silent)
        } else {
            Box::new(spherocyl_run::progress::Lines::every_unit())
        };
        let statuses = py
            .detach(|| sweep::run_batched(&configs, kind, precision, &opts, sink.as_mut()))
            .map_err(|e| run_err(py, e))?;
        if opts.interrupt.stopped() {
            return Err(interrupted(
                &poll,
                "interrupted; checkpoints written, run the sweep again to continue".into(),
            ));
        }
        Ok(statuses.iter().map(PointStatus::name).collect())
    }
    #[cfg(not(feature = "gpu"))]
    {
        let _ = (backend, configs, quiet, row_capacity);
        unreachable!("backend_of refuses \"gpu\" in a build without it")
    }
}

/// What a run of `protocol` with the configuration TOML would do, checked as a run checks
/// before it touches any file: a dict of the final box side, the preparation's compression
/// steps, the protocol's steps (an upper bound for compression cycles) and the memory it needs
/// in bytes. Raises InvalidParameterError naming the key when the run would be refused.
#[pyfunction]
#[pyo3(signature = (protocol, config_toml, backend="cpu", precision="f64"))]
pub fn check_run<'py>(
    py: Python<'py>,
    protocol: &str,
    config_toml: &str,
    backend: &str,
    precision: &str,
) -> PyResult<Bound<'py, PyDict>> {
    let kind = protocol_kind(py, protocol)?;
    let backend = backend_of(py, backend, precision)?;
    let config = config_of(py, config_toml, "configuration")?;
    let plan = spherocyl_run::preflight::check(&config, kind, backend).map_err(|e| run_err(py, e))?;
    let d = PyDict::new(py);
    d.set_item("box_side", plan.preparation.box_side)?;
    d.set_item("preparation_steps", plan.preparation.compression_steps)?;
    d.set_item("protocol_steps", plan.protocol_steps)?;
    d.set_item("memory_bytes", plan.memory_bytes)?;
    Ok(d)
}

/// Who holds the run file at `path` (a running spherocyl run: its process and machine), or
/// None when no run writes it.
#[pyfunction]
pub fn in_use(path: PathBuf) -> Option<String> {
    spherocyl_run::lock::holder(&path)
}

/// The full default configuration as TOML text.
#[pyfunction]
pub fn default_config() -> String {
    Config::default().to_toml()
}

/// Checks a TOML configuration for a protocol; raises InvalidParameterError naming the key.
/// Returns the configuration with every default filled in.
#[pyfunction]
pub fn check_config(py: Python<'_>, protocol: &str, config_toml: &str) -> PyResult<String> {
    let kind = protocol_kind(py, protocol)?;
    let c = config_of(py, config_toml, "configuration")?;
    c.validate(kind).map_err(|e| invalid(py, e.to_string()))?;
    Ok(c.to_toml())
}

/// How a stored run (protocol and configuration TOML) differs from the one asked for: "" when
/// it is the same run, else the protocols or the first differing key. `output.*` is not
/// compared. The rule by which sweeps refuse to reuse a run file.
#[pyfunction]
pub fn config_difference(
    py: Python<'_>,
    stored_protocol: &str,
    stored_toml: &str,
    protocol: &str,
    config_toml: &str,
) -> PyResult<String> {
    let stored = match Config::from_toml(stored_toml, "stored configuration") {
        Ok(c) => c,
        Err(e) => return Ok(format!("its stored configuration is not valid now: {e}")),
    };
    let wanted = config_of(py, config_toml, "configuration")?;
    Ok(sweep::config_difference(
        protocol_kind(py, stored_protocol)?,
        &stored,
        protocol_kind(py, protocol)?,
        &wanted,
    )
    .unwrap_or_default())
}

fn py_of_toml<'py>(py: Python<'py>, v: &toml::Value) -> PyResult<Bound<'py, PyAny>> {
    Ok(match v {
        toml::Value::Float(x) => x.into_pyobject(py)?.into_any(),
        toml::Value::Integer(k) => k.into_pyobject(py)?.into_any(),
        toml::Value::Boolean(b) => pyo3::types::PyBool::new(py, *b).to_owned().into_any(),
        toml::Value::String(s) => s.into_pyobject(py)?.into_any(),
        other => other.to_string().into_pyobject(py)?.into_any(),
    })
}

/// The points of a sweep file's text (`origin` names it in errors), with the run files in
/// `out_dir` when given (else the file's `sweep.out_dir`): the protocol name and, in sweep
/// order, `(run file path, configuration TOML, particle-steps, exact, values)`, `values` the
/// swept keys of the point by summary column. The cost is an upper bound (`exact` false) for
/// compression cycles. The expansion and file names of `spherocyl sweep`.
#[pyfunction]
#[pyo3(signature = (text, origin = "sweep file", out_dir = None))]
#[allow(clippy::type_complexity)]
pub fn sweep_points<'py>(
    py: Python<'py>,
    text: &str,
    origin: &str,
    out_dir: Option<PathBuf>,
) -> PyResult<(String, Vec<(String, String, f64, bool, Bound<'py, PyDict>)>)> {
    let (base, mut spec) = sweep::parse_sweep(text, origin).map_err(|e| invalid(py, e.to_string()))?;
    if let Some(d) = out_dir {
        spec.out_dir = d;
    }
    let points = sweep::expand(&base, &spec).map_err(|e| invalid(py, e.to_string()))?;
    let mut out = Vec::with_capacity(points.len());
    for p in points {
        let (cost, exact) = sweep::planned_particle_steps(&p.config, spec.protocol)
            .map_err(|e| invalid(py, e.to_string()))?;
        let values = PyDict::new(py);
        for (k, v) in &p.values {
            values.set_item(k, py_of_toml(py, v)?)?;
        }
        out.push((
            p.config.output.path.display().to_string(),
            p.config.to_toml(),
            cost,
            exact,
            values,
        ));
    }
    Ok((spec.protocol.name().to_string(), out))
}

/// The summary table of sweep points given as `(configuration TOML, status)`, whose sweep also
/// varied the dotted keys `vary`: `(columns, rows)`, the table of `summary.csv` (file name,
/// swept values, status, results of the finished runs; None where there is no value). With
/// `csv`, also writes it there (replacing the file atomically).
#[pyfunction]
#[pyo3(signature = (points, vary = Vec::new(), csv = None))]
#[allow(clippy::type_complexity)]
pub fn summary_table<'py>(
    py: Python<'py>,
    points: Vec<(String, String)>,
    vary: Vec<String>,
    csv: Option<PathBuf>,
) -> PyResult<(Vec<String>, Vec<Bound<'py, PyList>>)> {
    let mut pts = Vec::with_capacity(points.len());
    let mut statuses = Vec::with_capacity(points.len());
    for (k, (text, status)) in points.iter().enumerate() {
        let c = config_of(py, text, &format!("configuration {k}"))?;
        pts.push(SweepPoint::of_config(c, &vary).map_err(|e| invalid(py, e.to_string()))?);
        statuses.push(PointStatus::from_name(status));
    }
    if let Some(path) = csv {
        sweep::write_summary(&path, &pts, &statuses).map_err(|e| run_err(py, e))?;
    }
    let (columns, rows) = sweep::summary_table(&pts, &statuses);
    let mut out = Vec::with_capacity(rows.len());
    for row in rows {
        let cells = PyList::empty(py);
        for c in row {
            match c {
                Cell::Text(s) => cells.append(s)?,
                Cell::Real(x) => cells.append(x)?,
                Cell::Integer(k) => cells.append(k)?,
                Cell::Missing => cells.append(py.None())?,
            }
        }
        out.push(cells);
    }
    Ok((columns, out))
}

fn quantities<'py>(py: Python<'py>, list: &[run_schema::Quantity]) -> PyResult<Bound<'py, PyList>> {
    let out = PyList::empty(py);
    for q in list {
        let d = PyDict::new(py);
        d.set_item("name", q.name)?;
        d.set_item("unit", q.unit)?;
        d.set_item("meaning", q.meaning)?;
        out.append(d)?;
    }
    Ok(out)
}

/// The run schema (`spherocyl_run::schema`): the HDF5 paths of the run file (`paths`), its
/// particle elements, sampled scalars and tensors and compression-stage fields with unit and
/// meaning, the results of each protocol (name, kind, unit, meaning), the swept keys and the
/// summary's results and columns.
#[pyfunction]
pub fn schema(py: Python<'_>) -> PyResult<Bound<'_, PyDict>> {
    use run_schema::h5;
    let d = PyDict::new(py);
    let paths = PyDict::new(py);
    for (k, v) in [
        ("h5md", h5::H5MD),
        ("particles", h5::PARTICLES),
        ("box", h5::BOX),
        ("edges", h5::EDGES),
        ("offset", h5::OFFSET),
        ("total_offset", h5::TOTAL_OFFSET),
        ("contacts", h5::CONTACTS),
        ("contact_count", h5::CONTACT_COUNT),
        ("observables", h5::OBSERVABLES),
        ("strain", h5::STRAIN),
        ("stages", h5::STAGES),
        ("parameters", h5::PARAMETERS),
        ("config", h5::CONFIG),
        ("protocol", h5::PROTOCOL),
        ("code_version", h5::CODE_VERSION),
        ("results", h5::RESULTS),
        ("complete", h5::COMPLETE),
        ("columns", h5::COLUMNS),
        ("step", h5::STEP),
        ("time", h5::TIME),
        ("value", h5::VALUE),
    ] {
        paths.set_item(k, v)?;
    }
    d.set_item("paths", paths)?;
    d.set_item("particles", quantities(py, &run_schema::PARTICLE_ELEMENTS)?)?;
    d.set_item("scalars", quantities(py, &run_schema::SCALARS)?)?;
    d.set_item("tensors", quantities(py, &run_schema::TENSORS)?)?;
    d.set_item("stages", quantities(py, &run_schema::STAGE_FIELDS)?)?;
    d.set_item("contacts", quantities(py, &run_schema::CONTACT_FIELDS)?)?;
    let results = PyDict::new(py);
    for kind in [ProtocolKind::Shear, ProtocolKind::PressureShear, ProtocolKind::Compress] {
        let list = PyList::empty(py);
        for r in run_schema::results(kind) {
            let e = PyDict::new(py);
            e.set_item("name", r.name)?;
            e.set_item("kind", r.kind.name())?;
            e.set_item("unit", r.unit)?;
            e.set_item("meaning", r.meaning)?;
            list.append(e)?;
        }
        results.set_item(kind.name(), list)?;
    }
    d.set_item("results", results)?;
    let swept = PyList::empty(py);
    for (column, key, tag) in run_schema::SWEPT {
        swept.append((column, key, tag))?;
    }
    d.set_item("swept", swept)?;
    d.set_item("summary_results", run_schema::SUMMARY_RESULTS.to_vec())?;
    d.set_item("summary_columns", run_schema::summary_columns(&[]))?;
    Ok(d)
}

/// Writes every snapshot of the run file `path` as extended XYZ to `out` (the command line's
/// `export`, replaced atomically; an HDF5 file, checkpoint or lock at `out` only with
/// `overwrite`). Returns the number of frames.
#[pyfunction]
#[pyo3(signature = (path, out, overwrite=false))]
pub fn export_xyz(py: Python<'_>, path: PathBuf, out: PathBuf, overwrite: bool) -> PyResult<usize> {
    py.detach(|| spherocyl_run::io::xyz::export_xyz_file(&path, &out, overwrite))
        .map_err(|e| run_err(py, spherocyl_run::info::unreadable(&path, e).into()))
}

/// Writes every snapshot of the run file `path` as a LAMMPS dump (custom, text) to `out`, as
/// `spherocyl export --format lammps` does: the tilted box, ids in the run's order, types 1
/// (small) and 2 (big), velocities, quaternions, shapes `(D, D, 2 L)` for OVITO's
/// spherocylinder, `diameter` and `length`; replaced atomically. Returns the number of frames.
#[pyfunction]
#[pyo3(signature = (path, out, overwrite=false))]
pub fn export_lammps(py: Python<'_>, path: PathBuf, out: PathBuf, overwrite: bool) -> PyResult<usize> {
    py.detach(|| spherocyl_run::io::lammps::export_lammps_file(&path, &out, overwrite))
        .map_err(|e| run_err(py, spherocyl_run::info::unreadable(&path, e).into()))
}
