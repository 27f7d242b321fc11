//! `spherocyl.Simulation`: a state that runs, on the CPU or on the GPU, with its observables.

use nalgebra::Vector3;
use numpy::IntoPyArray;
use pyo3::prelude::*;
use pyo3::types::PyDict;
use spherocyl_core::observables::Observation;
use spherocyl_core::protocol::{Engine, SCALAR_NAMES, Sample, TENSOR_NAMES};
use spherocyl_core::{ParticleState, SimParams, Simulation};
#[cfg(feature = "gpu")]
use spherocyl_run::gpu::GpuSimulation;
use spherocyl_run::progress::{Bar, ProgressSink, Silent};
use spherocyl_run::sampling::{Sampling, steps_of};
use spherocyl_run::{Backend, Outcome, RunError, drive};

use crate::convert::{
    array1, backend_of, core_err, count, matrix, raise, rows_array, run_err, tensors, vec3_array,
};
use crate::interrupt::PythonInterrupt;
use crate::system::PySystem;

/// A system advancing in time under Lees-Edwards shear: velocity Verlet with quaternion
/// rotations, linear spring-dashpot contacts with a tangential history spring and Coulomb
/// friction (MODEL.md).
///
/// Parameters (reduced units: lengths in small diameters D_s, masses in particle masses m,
/// times in sqrt(m / k_n)):
///
/// - system: a `spherocyl.System` (positions, orientations, sizes, box, offset).
/// - mu: Coulomb friction coefficient, >= 0 (0 is frictionless). Default 1.
/// - shear_rate: the Lees-Edwards shear rate, in 1 / time; 0 is an unsheared periodic box.
///   Default 1e-3.
/// - dt: time step. Default 0.01.
/// - restitution: normal coefficient of restitution of a head-on collision, in (0, 1]; sets
///   the normal damping. Default 0.7.
/// - k_n: normal spring constant (the unit of force per length). Default 1.
/// - kt_over_kn: tangential over normal spring constant; None is the model's 2/7.
/// - c_t: tangential damping, in mass / time. Default 0.
/// - mass: mass of every particle. Default 1.
/// - skin: Verlet-list skin, in D_s (results do not depend on it). Default 0.1.
/// - backend: "cpu", or "gpu" (the wgpu backend, where built and a device is present).
/// - shear_profile: add the linear streaming profile to the system's velocities. Default True.
/// - precision: "f64", or "f32" on the GPU backend.
/// - row_capacity: GPU neighbour-row capacity per particle; None sizes it from the state.
///
/// Bad values raise `spherocyl.InvalidParameterError` naming the parameter and its range.
/// `run(steps=..., strain=...)` advances and returns the sampled series; the state is read
/// through properties (`positions`, `quaternions`, `velocities`, `axes`, `box`, `offset`, ...)
/// and `contacts()`, `stress()`, `pressure_tensor()`, `energies()`.
#[pyclass(name = "Simulation", module = "spherocyl._core")]
pub struct PySimulation {
    /// The state; with the GPU backend, a mirror refreshed after each `run`.
    sim: Simulation,
    #[cfg(feature = "gpu")]
    gpu: Option<Box<GpuSimulation>>,
    /// The device's observation of the last recorded step (GPU backend).
    gpu_obs: Option<Observation>,
}

fn series_dict<'py>(py: Python<'py>, samples: &[Sample]) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item(
        "step",
        array1(py, samples.iter().map(|s| s.step as i64).collect()),
    )?;
    d.set_item("time", array1(py, samples.iter().map(|s| s.time).collect()))?;
    d.set_item(
        "strain",
        array1(py, samples.iter().map(|s| s.strain).collect()),
    )?;
    for (k, name) in SCALAR_NAMES.iter().enumerate() {
        d.set_item(
            *name,
            array1(py, samples.iter().map(|s| s.scalars[k]).collect()),
        )?;
    }
    for (k, name) in TENSOR_NAMES.iter().enumerate() {
        let t: Vec<[f64; 9]> = samples.iter().map(|s| s.tensors[k]).collect();
        d.set_item(*name, tensors(py, &t))?;
    }
    Ok(d)
}

impl PySimulation {
    /// With the GPU backend: the mirror from the device, and the last observation.
    fn sync_mirror(&mut self, py: Python<'_>) -> PyResult<()> {
        #[cfg(feature = "gpu")]
        if let Some(g) = &mut self.gpu {
            self.gpu_obs = g.last_observation().ok();
            self.sim = g.simulation().map_err(|e| core_err(py, e))?.clone();
        }
        let _ = py;
        Ok(())
    }

    /// Whether the state lives on the GPU.
    fn on_gpu(&self) -> bool {
        #[cfg(feature = "gpu")]
        return self.gpu.is_some();
        #[cfg(not(feature = "gpu"))]
        false
    }

    /// The engine that advances the state.
    fn engine(&mut self) -> &mut (dyn Engine + Send) {
        #[cfg(feature = "gpu")]
        if let Some(g) = &mut self.gpu {
            return g.as_mut();
        }
        &mut self.sim
    }

    /// The observables of the last recorded step.
    fn observation(&self, py: Python<'_>) -> PyResult<Observation> {
        if let (true, Some(o)) = (self.on_gpu(), self.gpu_obs) {
            return Ok(o);
        }
        // The CPU state, or the GPU backend's mirror before its first run (set up on the CPU).
        self.sim.observe().map_err(|e| core_err(py, e))
    }
}

impl PySimulation {
    /// `sim` advanced by `backend`: the CPU, or a device copy of it (with `row_capacity`
    /// partners per neighbour row) whose mirror `sim` stays.
    fn on_backend(py: Python<'_>, sim: Simulation, backend: Backend, row_capacity: Option<u32>) -> PyResult<Self> {
        let _ = (py, row_capacity);
        #[cfg(feature = "gpu")]
        let gpu = match backend {
            Backend::Cpu => None,
            Backend::Gpu(precision) => {
                let ctx = spherocyl_run::backend::gpu_context(precision).map_err(|e| run_err(py, e))?;
                let options = spherocyl_run::gpu::EnsembleOptions {
                    precision,
                    row_capacity,
                    ..Default::default()
                };
                let g = GpuSimulation::new(ctx, sim.clone(), options).map_err(|e| run_err(py, e.into()))?;
                Some(Box::new(g))
            }
        };
        #[cfg(not(feature = "gpu"))]
        let Backend::Cpu = backend;
        Ok(PySimulation {
            sim,
            #[cfg(feature = "gpu")]
            gpu,
            gpu_obs: None,
        })
    }
}

#[pymethods]
impl PySimulation {
    #[new]
    #[pyo3(signature = (system, mu=1.0, shear_rate=1e-3, dt=0.01, restitution=0.7, k_n=1.0, kt_over_kn=None, c_t=0.0, mass=1.0, skin=0.1, backend="cpu", shear_profile=true, precision="f64", row_capacity=None))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        py: Python<'_>,
        system: &PySystem,
        mu: f64,
        shear_rate: f64,
        dt: f64,
        restitution: f64,
        k_n: f64,
        kt_over_kn: Option<f64>,
        c_t: f64,
        mass: f64,
        skin: f64,
        backend: &str,
        shear_profile: bool,
        precision: &str,
        row_capacity: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<Self> {
        let backend = backend_of(py, backend, precision)?;
        let row_capacity = count(py, row_capacity, "row_capacity", None, 1, u32::MAX as u64)?.map(|k| k as u32);
        let params = SimParams {
            dt,
            k_n,
            kt_over_kn: kt_over_kn.unwrap_or(SimParams::default().kt_over_kn),
            restitution,
            c_t,
            mu,
            mass,
            shear_rate,
            skin,
        };
        let mut state = system.state.clone();
        if (state.mass() - mass).abs() > 0.0 {
            // The system's mass is a property of its arrays; rebuild it with the requested one.
            state = ParticleState::from_arrays(
                &state.position_arrays(),
                &state.quaternion_arrays(),
                state.diameters(),
                state.lengths(),
                None,
                None,
                mass,
            )
            .map_err(|e| core_err(py, e))?;
        }
        let mut sim =
            Simulation::with_box(state, system.domain, params).map_err(|e| core_err(py, e))?;
        if shear_profile && shear_rate != 0.0 {
            sim.add_shear_profile();
        }
        PySimulation::on_backend(py, sim, backend, row_capacity)
    }

    /// Saves everything the next steps depend on (particles, forces of the last evaluation,
    /// box and offset, the neighbour list with every tangential history spring) to `path`
    /// (HDF5 with a SHA-256 digest, replaced atomically); `Simulation.load(path)` continues
    /// bit for bit as this simulation would. An existing file is refused unless `overwrite`.
    #[pyo3(signature = (path, overwrite=false))]
    fn save(&mut self, py: Python<'_>, path: std::path::PathBuf, overwrite: bool) -> PyResult<()> {
        if path.exists() && !overwrite {
            return Err(crate::convert::invalid(
                py,
                format!("{} exists: pass overwrite=True to replace it", path.display()),
            ));
        }
        self.sync_mirror(py)?;
        let c = self.sim.checkpoint();
        py.detach(|| spherocyl_run::io::write_state(&path, &c))
            .map_err(|e| run_err(py, e.into()))
    }

    /// The simulation saved at `path` by `Simulation.save`, on `backend` ("cpu" or "gpu", in
    /// `precision` "f64" or "f32"): its next steps are those the saved one would have taken.
    #[staticmethod]
    #[pyo3(signature = (path, backend="cpu", precision="f64", row_capacity=None))]
    fn load(
        py: Python<'_>,
        path: std::path::PathBuf,
        backend: &str,
        precision: &str,
        row_capacity: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<Self> {
        let backend = backend_of(py, backend, precision)?;
        let row_capacity = count(py, row_capacity, "row_capacity", None, 1, u32::MAX as u64)?.map(|k| k as u32);
        let c = py
            .detach(|| spherocyl_run::io::read_state(&path))
            .map_err(|e| run_err(py, e.into()))?;
        let sim = Simulation::restore(c).map_err(|e| core_err(py, e))?;
        PySimulation::on_backend(py, sim, backend, row_capacity)
    }

    /// Advances `steps` steps, or `strain` strain units, sampling every `sample_every` steps
    /// (default: 100 samples). The GIL is released while stepping; Ctrl-C raises
    /// KeyboardInterrupt between two chunks of steps, with the state intact. Returns the
    /// samples as a dict of numpy arrays. `progress`: None or True shows the engine's bar on a
    /// terminal and, in a notebook or a pipe, a tqdm bar (a line per few seconds without
    /// tqdm; `spherocyl.progress`); False shows nothing; an object with `start`, `update`,
    /// `note` and `close` receives the reports.
    #[pyo3(signature = (steps=None, strain=None, sample_every=None, progress=None))]
    fn run<'py>(
        &mut self,
        py: Python<'py>,
        steps: Option<&Bound<'_, PyAny>>,
        strain: Option<f64>,
        sample_every: Option<&Bound<'_, PyAny>>,
        progress: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<Bound<'py, PyDict>> {
        let steps = count(py, steps, "steps", None, 1, u64::MAX)?;
        let sample_every = count(py, sample_every, "sample_every", None, 1, u64::MAX)?;
        let p = *self.sim.params();
        let total = steps_of(steps, strain, &p).map_err(|e| run_err(py, e))?;
        let every = sample_every.unwrap_or((total / 100).max(1));
        let n = self.sim.particle_count();
        let (poll, interrupt) = PythonInterrupt::new();
        let mut sink: Box<dyn ProgressSink + Send> = progress_sink(py, progress)?;
        let engine = self.engine();
        let result = py.detach(|| -> Result<(Outcome, Vec<Sample>), RunError> {
            let mut job = Sampling::new(engine, n, total, every)?;
            let outcome = drive(&mut job, &interrupt, sink.as_mut())?;
            Ok((outcome, job.samples))
        });
        // Leave the state readable where it stopped (best effort after an error).
        let synced = self.sync_mirror(py);
        let (outcome, samples) = result.map_err(|e| run_err(py, e))?;
        synced?;
        if outcome == Outcome::Interrupted {
            return Err(poll.take().unwrap_or_else(|| {
                pyo3::exceptions::PyKeyboardInterrupt::new_err("interrupted")
            }));
        }
        series_dict(py, &samples)
    }

    /// Positions (N, 3) in the box, a copy.
    #[getter]
    fn positions<'py>(&self, py: Python<'py>) -> Bound<'py, numpy::PyArray2<f64>> {
        vec3_array(py, self.sim.state().positions())
    }
    /// Unit quaternions [w, x, y, z] (N, 4).
    #[getter]
    fn quaternions<'py>(&self, py: Python<'py>) -> Bound<'py, numpy::PyArray2<f64>> {
        rows_array(py, &self.sim.state().quaternion_arrays())
    }
    /// The instruction-set path of the CPU force passes: "baseline", "avx2" or "avx512"
    /// (every path gives the same bits; `spherocyl.simd_paths()` lists those this CPU runs).
    #[getter]
    fn simd_path(&self) -> &'static str {
        self.sim.simd_path().name()
    }
    #[setter]
    fn set_simd_path(&mut self, py: Python<'_>, name: &str) -> PyResult<()> {
        if self.on_gpu() {
            return Err(crate::convert::invalid(
                py,
                "invalid value for `simd_path`: this simulation runs on the GPU (allowed: a \
                 simulation with backend=\"cpu\")"
                    .into(),
            ));
        }
        let path = spherocyl_core::SimdPath::from_name(name).ok_or_else(|| {
            crate::convert::invalid(
                py,
                format!(
                    "invalid value for `simd_path`: {name:?} (allowed: one of {})",
                    crate::simd_path_names()
                ),
            )
        })?;
        self.sim
            .set_simd_path(path)
            .map_err(|e| crate::convert::core_err(py, e))
    }
    /// Spine axes u (N, 3).
    #[getter]
    fn axes<'py>(&self, py: Python<'py>) -> Bound<'py, numpy::PyArray2<f64>> {
        vec3_array(py, self.sim.state().axes())
    }
    /// Lab-frame velocities (N, 3), shear profile included.
    #[getter]
    fn velocities<'py>(&self, py: Python<'py>) -> Bound<'py, numpy::PyArray2<f64>> {
        vec3_array(py, self.sim.state().velocities())
    }
    /// Space-frame angular velocities (N, 3).
    #[getter]
    fn angular_velocities<'py>(&self, py: Python<'py>) -> Bound<'py, numpy::PyArray2<f64>> {
        vec3_array(py, self.sim.state().angular_velocities())
    }
    /// Forces of the last evaluation (N, 3).
    #[getter]
    fn forces<'py>(&self, py: Python<'py>) -> Bound<'py, numpy::PyArray2<f64>> {
        vec3_array(py, self.sim.state().forces())
    }
    /// Torques of the last evaluation (N, 3).
    #[getter]
    fn torques<'py>(&self, py: Python<'py>) -> Bound<'py, numpy::PyArray2<f64>> {
        vec3_array(py, self.sim.state().torques())
    }
    /// Diameters (N,).
    #[getter]
    fn diameters<'py>(&self, py: Python<'py>) -> Bound<'py, numpy::PyArray1<f64>> {
        array1(py, self.sim.state().diameters().to_vec())
    }
    /// Spine lengths (N,).
    #[getter]
    fn lengths<'py>(&self, py: Python<'py>) -> Bound<'py, numpy::PyArray1<f64>> {
        array1(py, self.sim.state().lengths().to_vec())
    }
    /// Periodic image counters (N, 3).
    #[getter]
    fn images<'py>(&self, py: Python<'py>) -> Bound<'py, numpy::PyArray2<i32>> {
        let flat: Vec<i32> = self
            .sim
            .state()
            .images()
            .iter()
            .flatten()
            .copied()
            .collect();
        numpy::ndarray::Array2::from_shape_vec((self.sim.particle_count(), 3), flat)
            .expect("n x 3")
            .into_pyarray(py)
    }
    /// Box lengths (Lx, Ly, Lz).
    #[getter]
    fn r#box(&self) -> (f64, f64, f64) {
        let l = self.sim.domain().lengths();
        (l[0], l[1], l[2])
    }
    /// Lees-Edwards offset of the image above, in x.
    #[getter]
    fn offset(&self) -> f64 {
        self.sim.domain().offset()
    }
    /// Total x shift D of the image above since the box was made (the offset plus its whole
    /// turns of Lx): the unwrapped position is r + (n_x Lx + n_y D, n_y Ly, n_z Lz).
    #[getter]
    fn total_offset(&self) -> f64 {
        self.sim.domain().total_offset()
    }
    /// Unwrapped positions (N, 3): each particle's position in the infinite lattice of
    /// sheared images, continuous in time across every boundary crossing.
    #[getter]
    fn unwrapped_positions<'py>(&self, py: Python<'py>) -> Bound<'py, numpy::PyArray2<f64>> {
        rows_array(py, &self.sim.state().unwrapped_positions(self.sim.domain()))
    }
    /// Steps done.
    #[getter]
    fn step(&self) -> u64 {
        self.sim.step_count()
    }
    /// Time.
    #[getter]
    fn time(&self) -> f64 {
        self.sim.time()
    }
    /// Accumulated strain.
    #[getter]
    fn strain(&self) -> f64 {
        self.sim.strain()
    }
    /// Volume fraction.
    #[getter]
    fn phi(&self) -> f64 {
        self.sim.volume_fraction()
    }
    /// Parameters as a dict.
    #[getter]
    fn params<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let p = self.sim.params();
        let d = PyDict::new(py);
        for (k, v) in [
            ("dt", p.dt),
            ("k_n", p.k_n),
            ("kt_over_kn", p.kt_over_kn),
            ("restitution", p.restitution),
            ("c_t", p.c_t),
            ("mu", p.mu),
            ("mass", p.mass),
            ("shear_rate", p.shear_rate),
            ("skin", p.skin),
            ("c_n", p.c_n()),
            ("k_t", p.k_t()),
            ("contact_time", p.contact_time()),
        ] {
            d.set_item(k, v)?;
        }
        Ok(d)
    }

    /// Contacts of the last step, as arrays: i, j, point (contact point), normal (j to i),
    /// overlap, normal_force and tangential_force (on i), history (the tangential spring),
    /// branch (r_i - r_j, minimum image), side_i, side_j, sliding.
    fn contacts<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        if self.on_gpu() {
            return Err(raise(
                py,
                "SimulationError",
                "per-contact arrays are not kept by the GPU backend (its contact statistics are in the samples): use backend=\"cpu\"".into(),
            ));
        }
        let cs = self.sim.contacts().map_err(|e| core_err(py, e))?;
        contact_dict(py, cs, self.sim.state().positions())
    }

    /// Pressure tensor of the last step: dict with total, kinetic and contact (3, 3).
    fn pressure_tensor<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let o = self.observation(py)?;
        let d = PyDict::new(py);
        d.set_item("total", matrix(py, &o.pressure_tensor.total()))?;
        d.set_item("kinetic", matrix(py, &o.pressure_tensor.kinetic))?;
        d.set_item("contact", matrix(py, &o.pressure_tensor.contact))?;
        Ok(d)
    }

    /// Stresses of the last step: shear_stress (-P_xy), pressure (tr P / 3), the normal-stress
    /// differences n1 = P_xx - P_yy and n2 = P_yy - P_zz (of P; sign conventions of MODEL.md).
    fn stress<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let o = self.observation(py)?;
        let d = PyDict::new(py);
        d.set_item("shear_stress", o.shear_stress())?;
        d.set_item("pressure", o.pressure())?;
        d.set_item("n1", o.pressure_tensor.first_normal_difference())?;
        d.set_item("n2", o.pressure_tensor.second_normal_difference())?;
        Ok(d)
    }

    /// Energies of the last step (kinetic translational, peculiar, rotational; elastic normal
    /// and tangential), in k_n D_s^2.
    fn energies<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let e = self.observation(py)?.energies;
        let d = PyDict::new(py);
        d.set_item("translational", e.translational)?;
        d.set_item("translational_peculiar", e.translational_peculiar)?;
        d.set_item("rotational", e.rotational)?;
        d.set_item("elastic_normal", e.elastic_normal)?;
        d.set_item("elastic_tangential", e.elastic_tangential)?;
        d.set_item("total", e.total())?;
        Ok(d)
    }

    fn __repr__(&self) -> String {
        format!(
            "Simulation(n={}, step={}, strain={:.4}, phi={:.4}, mu={}, shear_rate={})",
            self.sim.particle_count(),
            self.sim.step_count(),
            self.sim.strain(),
            self.sim.volume_fraction(),
            self.sim.params().mu,
            self.sim.params().shear_rate
        )
    }
}

/// Reports of a run to a Python object with the methods of `spherocyl.progress.LineProgress`
/// (`start`, `update`, `note`, `close`), called with the GIL taken again; at most one update
/// every 0.2 s reaches Python. A failing call is printed and dropped (a broken reporter never
/// stops a run), except a KeyboardInterrupt: Ctrl-C pressed while Python ran the reporter is
/// raised there, so it is re-armed for the run's own interrupt poll.
struct PyProgress {
    target: Py<PyAny>,
    last: Option<std::time::Instant>,
}

impl PyProgress {
    fn call(&self, method: &str, args: impl for<'py> pyo3::call::PyCallArgs<'py>) {
        Python::attach(|py| {
            if let Err(e) = self.target.call_method1(py, method, args) {
                if e.is_instance_of::<pyo3::exceptions::PyKeyboardInterrupt>(py) {
                    // SAFETY: called with the GIL held; only sets CPython's pending-signal flag.
                    unsafe { pyo3::ffi::PyErr_SetInterrupt() };
                } else {
                    e.print(py);
                }
            }
        });
    }
}

impl ProgressSink for PyProgress {
    fn note(&mut self, text: &str) {
        self.call("note", (text.to_string(),));
    }
    fn start(&mut self, p: &spherocyl_run::progress::Progress) {
        self.call("start", (p.total,));
    }
    fn update(&mut self, p: &spherocyl_run::progress::Progress) {
        for n in &p.notes {
            self.note(n);
        }
        let now = std::time::Instant::now();
        if p.done < p.total && self.last.is_some_and(|t| now.duration_since(t).as_secs_f64() < 0.2) {
            return;
        }
        self.last = Some(now);
        self.call("update", (p.done, p.total, p.message.clone()));
    }
    fn end(&mut self, finished: bool) {
        self.call("close", (finished,));
    }
}

/// The sink of `progress`: None or True, the engine's bar on a terminal and
/// `spherocyl.progress.reporter()` elsewhere (notebooks, pipes); False, nothing; an object,
/// that object.
pub(crate) fn progress_sink(py: Python<'_>, progress: Option<&Bound<'_, PyAny>>) -> PyResult<Box<dyn ProgressSink + Send>> {
    let target = match progress {
        Some(p) if p.is_instance_of::<pyo3::types::PyBool>() && !p.extract::<bool>()? => return Ok(Box::new(Silent)),
        Some(p) if !p.is_none() && !p.is_instance_of::<pyo3::types::PyBool>() => {
            for m in ["start", "update", "note", "close"] {
                if !p.hasattr(m)? {
                    return Err(crate::convert::invalid(
                        py,
                        format!("`progress` has no method `{m}`: allowed: True, False, None or an object with start, update, note and close (spherocyl.progress.LineProgress)"),
                    ));
                }
            }
            p.clone().unbind()
        }
        _ => {
            let r = py.import("spherocyl.progress")?.call_method0("reporter")?;
            if r.is_none() {
                return Ok(Box::new(Bar::default()));
            }
            r.unbind()
        }
    };
    Ok(Box::new(PyProgress { target, last: None }))
}

pub(crate) fn contact_dict<'py>(
    py: Python<'py>,
    cs: &[spherocyl_core::Contact],
    positions: &[Vector3<f64>],
) -> PyResult<Bound<'py, PyDict>> {
    use spherocyl_core::contact::{CONTACT_FIELDS, ContactColumn, contact_columns};
    let d = PyDict::new(py);
    for (q, c) in CONTACT_FIELDS.iter().zip(contact_columns(cs, positions)) {
        match c {
            ContactColumn::Index(v) => d.set_item(q.name, array1(py, v.into_iter().map(i64::from).collect()))?,
            ContactColumn::Real(v) => d.set_item(q.name, array1(py, v))?,
            ContactColumn::Vector(v) => d.set_item(q.name, rows_array(py, &v))?,
            ContactColumn::Flag(v) => d.set_item(q.name, array1(py, v))?,
        }
    }
    Ok(d)
}

