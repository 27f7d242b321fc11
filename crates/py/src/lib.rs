//! Python bindings of spherocyl: conversions, errors and classes only; the physics lives in
//! `spherocyl-core`, the runs in the `spherocyl` crate. Built by maturin as `spherocyl._core`.

mod convert;

use std::collections::BTreeMap;
use std::sync::Arc;
use std::sync::atomic::AtomicBool;

use nalgebra::Vector3;
use numpy::IntoPyArray;
use pyo3::prelude::*;
use pyo3::types::PyDict;
use spherocyl::config::{Config, ProtocolKind};
use spherocyl::protocol::{SCALAR_NAMES, Sample, TENSOR_NAMES};
use spherocyl::observables::Observation;
use spherocyl::protocol::{BETA_BINS, Engine};
use spherocyl::run::{Backend, Outcome, Report, RunOptions};
use spherocyl_gpu::{ContextOptions, EnsembleOptions, GpuContext, GpuSimulation};
use spherocyl::{LeesEdwardsBox, ParticleState, PrepareParams, SimParams};

use convert::{
    array1, axes, core_err, invalid, matrix, raise, rows, rows_array, tensors, vec3_array, vector,
};

/// Particles in a Lees-Edwards box, before a simulation runs them.
#[pyclass(name = "System", module = "spherocyl._core", frozen)]
#[derive(Clone)]
struct PySystem {
    state: ParticleState,
    domain: LeesEdwardsBox,
}

#[pymethods]
impl PySystem {
    /// A seeded random state of `n` bidisperse spherocylinders at volume fraction `phi`
    /// (random insertion, then frictionless damped compression), at rest.
    #[staticmethod]
    #[pyo3(signature = (n=1000, ar=1.0, phi=0.58, seed=1, size_ratio=1.4, big_fraction=0.5))]
    fn random(
        py: Python<'_>,
        n: usize,
        ar: f64,
        phi: f64,
        seed: u64,
        size_ratio: f64,
        big_fraction: f64,
    ) -> PyResult<Self> {
        let p = PrepareParams {
            n,
            aspect_ratio: ar,
            phi,
            seed,
            size_ratio,
            big_fraction,
            ..PrepareParams::default()
        };
        let (state, domain) = py
            .detach(|| spherocyl::prepare_random(&p))
            .map_err(|e| core_err(py, e))?;
        Ok(PySystem { state, domain })
    }

    /// A state from arrays: positions (N, 3), unit quaternions [w, x, y, z] (N, 4) rotating
    /// the body z axis onto the spine, diameters and spine lengths (N,), optional velocities
    /// and space-frame angular velocities (N, 3), the box lengths and Lees-Edwards offset.
    #[staticmethod]
    #[pyo3(signature = (positions, quaternions, diameters, lengths, velocities=None, angular_velocities=None, r#box=(10.0, 10.0, 10.0), offset=0.0, mass=1.0))]
    #[allow(clippy::too_many_arguments)]
    fn from_arrays(
        py: Python<'_>,
        positions: &Bound<'_, PyAny>,
        quaternions: &Bound<'_, PyAny>,
        diameters: &Bound<'_, PyAny>,
        lengths: &Bound<'_, PyAny>,
        velocities: Option<&Bound<'_, PyAny>>,
        angular_velocities: Option<&Bound<'_, PyAny>>,
        r#box: (f64, f64, f64),
        offset: f64,
        mass: f64,
    ) -> PyResult<Self> {
        let pos = rows::<3>(py, positions, "positions")?;
        let q = rows::<4>(py, quaternions, "quaternions")?;
        let d = vector(py, diameters, "diameters")?;
        let l = vector(py, lengths, "lengths")?;
        let v = velocities
            .map(|v| rows::<3>(py, v, "velocities"))
            .transpose()?;
        let w = angular_velocities
            .map(|w| rows::<3>(py, w, "angular_velocities"))
            .transpose()?;
        let state = ParticleState::from_arrays(&pos, &q, &d, &l, v.as_deref(), w.as_deref(), mass)
            .map_err(|e| core_err(py, e))?;
        if !offset.is_finite() {
            return Err(invalid(
                py,
                format!("`offset` must be finite, got {offset}"),
            ));
        }
        let domain = LeesEdwardsBox::new([r#box.0, r#box.1, r#box.2], 0.0)
            .map_err(|e| core_err(py, e))?
            .with_offset(offset);
        Ok(PySystem { state, domain })
    }

    /// Number of particles.
    #[getter]
    fn n(&self) -> usize {
        self.state.len()
    }
    /// Box lengths (Lx, Ly, Lz).
    #[getter]
    fn r#box(&self) -> (f64, f64, f64) {
        let l = self.domain.lengths();
        (l[0], l[1], l[2])
    }
    /// Volume fraction.
    #[getter]
    fn phi(&self) -> f64 {
        self.state.particle_volume() / self.domain.volume()
    }
    /// Positions (N, 3), a copy.
    #[getter]
    fn positions<'py>(&self, py: Python<'py>) -> Bound<'py, numpy::PyArray2<f64>> {
        vec3_array(py, self.state.positions())
    }
    /// Quaternions [w, x, y, z] (N, 4), a copy.
    #[getter]
    fn quaternions<'py>(&self, py: Python<'py>) -> Bound<'py, numpy::PyArray2<f64>> {
        rows_array(py, &self.state.quaternion_arrays())
    }
    /// Diameters (N,).
    #[getter]
    fn diameters<'py>(&self, py: Python<'py>) -> Bound<'py, numpy::PyArray1<f64>> {
        array1(py, self.state.diameters().to_vec())
    }
    /// Spine lengths (N,).
    #[getter]
    fn lengths<'py>(&self, py: Python<'py>) -> Bound<'py, numpy::PyArray1<f64>> {
        array1(py, self.state.lengths().to_vec())
    }
    fn __repr__(&self) -> String {
        let l = self.domain.lengths();
        format!(
            "System(n={}, box=({:.4}, {:.4}, {:.4}), phi={:.4})",
            self.n(),
            l[0],
            l[1],
            l[2],
            self.phi()
        )
    }
}

/// A running simulation (see `spherocyl.Simulation`).
#[pyclass(name = "Simulation", module = "spherocyl._core")]
struct PySimulation {
    /// The state; with the GPU backend, a mirror refreshed after each `run`.
    sim: spherocyl::Simulation,
    gpu: Option<Box<GpuSimulation>>,
    /// The device's observation of the last recorded step (GPU backend).
    gpu_obs: Option<Observation>,
}

/// The drivers' poll between chunks of steps: true (stop, writing checkpoints) once Python has
/// a pending signal (Ctrl-C), which is then remembered in `flag` so that the caller raises
/// KeyboardInterrupt after the checkpoints.
fn interrupt_poll(flag: Arc<AtomicBool>) -> Arc<dyn Fn() -> bool + Send + Sync> {
    Arc::new(move || {
        let hit = Python::attach(|py| py.check_signals().is_err());
        if hit {
            flag.store(true, std::sync::atomic::Ordering::SeqCst);
        }
        hit
    })
}

/// The backend named by `backend` and `precision`, or InvalidParameterError.
fn backend_of(py: Python<'_>, backend: &str, precision: &str) -> PyResult<Backend> {
    Backend::parse(backend, precision).map_err(|e| invalid(py, e.to_string()))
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
        if let Some(g) = &mut self.gpu {
            self.gpu_obs = g.last_observation().ok();
            self.sim = g.simulation().map_err(|e| core_err(py, e))?.clone();
        }
        Ok(())
    }

    /// The observables of the last recorded step.
    fn observation(&self, py: Python<'_>) -> PyResult<Observation> {
        if let (Some(_), Some(o)) = (&self.gpu, self.gpu_obs) {
            return Ok(o);
        }
        // The CPU state, or the GPU backend's mirror before its first run (set up on the CPU).
        self.sim.observe().map_err(|e| core_err(py, e))
    }
}

#[pymethods]
impl PySimulation {
    #[new]
    #[pyo3(signature = (system, mu=1.0, shear_rate=1e-3, dt=0.01, restitution=0.7, k_n=1.0, kt_over_kn=2.0/7.0, c_t=0.0, mass=1.0, skin=0.1, backend="cpu", shear_profile=true, precision="f64", row_capacity=None))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        py: Python<'_>,
        system: &PySystem,
        mu: f64,
        shear_rate: f64,
        dt: f64,
        restitution: f64,
        k_n: f64,
        kt_over_kn: f64,
        c_t: f64,
        mass: f64,
        skin: f64,
        backend: &str,
        shear_profile: bool,
        precision: &str,
        row_capacity: Option<u32>,
    ) -> PyResult<Self> {
        let backend = backend_of(py, backend, precision)?;
        let params = SimParams {
            dt,
            k_n,
            kt_over_kn,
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
        let mut sim = spherocyl::Simulation::with_box(state, system.domain, params)
            .map_err(|e| core_err(py, e))?;
        if shear_profile && shear_rate != 0.0 {
            sim.add_shear_profile();
        }
        let gpu = match backend {
            Backend::Cpu => None,
            Backend::Gpu(precision) => {
                let ctx = GpuContext::new(&ContextOptions {
                    precision,
                    ..Default::default()
                })
                .map_err(|e| raise(py, "SimulationError", e.to_string()))?;
                let options = EnsembleOptions {
                    precision,
                    row_capacity,
                    ..Default::default()
                };
                let g = GpuSimulation::new(Arc::new(ctx), sim.clone(), options)
                    .map_err(|e| raise(py, "SimulationError", e.to_string()))?;
                Some(Box::new(g))
            }
        };
        Ok(PySimulation {
            sim,
            gpu,
            gpu_obs: None,
        })
    }

    /// Advances `steps` steps, or `strain` strain units, sampling every `sample_every` steps
    /// (default: 100 samples). The GIL is released while stepping; Ctrl-C raises
    /// KeyboardInterrupt between two chunks of steps, with the state intact. Returns the
    /// samples as a dict of numpy arrays.
    #[pyo3(signature = (steps=None, strain=None, sample_every=None, progress=true))]
    fn run<'py>(
        &mut self,
        py: Python<'py>,
        steps: Option<u64>,
        strain: Option<f64>,
        sample_every: Option<u64>,
        progress: bool,
    ) -> PyResult<Bound<'py, PyDict>> {
        let p = *self.sim.params();
        let total = match (steps, strain) {
            (Some(s), None) => s,
            (None, Some(g)) => {
                let dg = p.shear_rate.abs() * p.dt;
                if !(g.is_finite() && g > 0.0) || dg == 0.0 {
                    return Err(invalid(
                        py,
                        format!(
                            "`strain` = {g}: allowed: a finite strain > 0 with a shear rate != 0"
                        ),
                    ));
                }
                (g / dg).round() as u64
            }
            _ => {
                return Err(invalid(
                    py,
                    "give exactly one of `steps` and `strain`".into(),
                ));
            }
        };
        let every = sample_every.unwrap_or((total / 100).max(1));
        if every == 0 {
            return Err(invalid(py, "`sample_every` must be at least 1 step".into()));
        }
        let n = self.sim.state().len() as u64;
        let chunk = (200_000 / n.max(1)).max(1);
        let bar = progress.then(|| {
            let b = indicatif::ProgressBar::new(total);
            b.set_style(
                indicatif::ProgressStyle::with_template(
                    "{elapsed_precise} [{bar:30}] {percent:>3}% ETA {eta} {msg}",
                )
                .expect("valid template")
                .progress_chars("=> "),
            );
            b
        });
        let mut samples = Vec::new();
        let mut done = 0;
        while done < total {
            let todo = chunk.min(total - done);
            let engine: &mut (dyn Engine + Send) = match &mut self.gpu {
                Some(g) => g.as_mut(),
                None => &mut self.sim,
            };
            let start = done;
            let result: spherocyl::Result<Vec<Sample>> = py.detach(|| {
                let mut out = Vec::new();
                for k in start..start + todo {
                    if (k + 1) % every == 0 || k + 1 == total {
                        engine.step_recording()?;
                        out.push(engine.sample(f64::INFINITY, BETA_BINS)?.0);
                    } else {
                        engine.step()?;
                    }
                }
                Ok(out)
            });
            match result {
                Ok(s) => samples.extend(s),
                Err(e) => {
                    // Leave the state readable where the device stopped (best effort).
                    let _ = self.sync_mirror(py);
                    return Err(core_err(py, e));
                }
            }
            done += todo;
            if let Some(b) = &bar {
                b.set_position(done);
                b.set_message(format!("strain {:.4}", samples.last().map_or(f64::NAN, |s| s.strain)));
            }
            if let Err(e) = py.check_signals() {
                if let Some(b) = &bar {
                    b.abandon();
                }
                self.sync_mirror(py)?;
                return Err(e);
            }
        }
        self.sync_mirror(py)?;
        if let Some(b) = &bar {
            b.finish_and_clear();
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
        numpy::ndarray::Array2::from_shape_vec((self.sim.state().len(), 3), flat)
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
        if self.gpu.is_some() {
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
            self.sim.state().len(),
            self.sim.step_count(),
            self.sim.strain(),
            self.sim.volume_fraction(),
            self.sim.params().mu,
            self.sim.params().shear_rate
        )
    }
}

fn contact_dict<'py>(
    py: Python<'py>,
    cs: &[spherocyl::Contact],
    positions: &[Vector3<f64>],
) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("i", array1(py, cs.iter().map(|c| c.i as i64).collect()))?;
    d.set_item("j", array1(py, cs.iter().map(|c| c.j as i64).collect()))?;
    let pts: Vec<Vector3<f64>> = cs
        .iter()
        .map(|c| positions[c.i as usize] + c.force.lever_i)
        .collect();
    d.set_item("point", vec3_array(py, &pts))?;
    let v = |f: &dyn Fn(&spherocyl::Contact) -> Vector3<f64>| cs.iter().map(f).collect::<Vec<_>>();
    d.set_item("normal", vec3_array(py, &v(&|c| c.force.normal)))?;
    d.set_item(
        "overlap",
        array1(py, cs.iter().map(|c| c.force.overlap).collect()),
    )?;
    d.set_item("normal_force", vec3_array(py, &v(&|c| c.force.f_n)))?;
    d.set_item("tangential_force", vec3_array(py, &v(&|c| c.force.f_t)))?;
    d.set_item("history", vec3_array(py, &v(&|c| c.history)))?;
    d.set_item("branch", vec3_array(py, &v(&|c| c.branch)))?;
    d.set_item("side_i", array1(py, cs.iter().map(|c| c.side_i).collect()))?;
    d.set_item("side_j", array1(py, cs.iter().map(|c| c.side_j).collect()))?;
    d.set_item(
        "sliding",
        array1(py, cs.iter().map(|c| c.force.sliding).collect()),
    )?;
    Ok(d)
}

/// Nematic tensor `(3/(2N)) sum (u u^T - I/3)` of unit axes u (N, 3).
#[pyfunction]
fn nematic_tensor<'py>(
    py: Python<'py>,
    u: &Bound<'_, PyAny>,
) -> PyResult<Bound<'py, numpy::PyArray2<f64>>> {
    Ok(matrix(
        py,
        &spherocyl::observables::nematic_tensor(&axes(py, u, "u")?),
    ))
}

/// `(S2, director)` of the axes u (N, 3): the largest eigenvalue of their nematic tensor.
#[pyfunction]
fn s2<'py>(
    py: Python<'py>,
    u: &Bound<'_, PyAny>,
) -> PyResult<(f64, Bound<'py, numpy::PyArray1<f64>>)> {
    let t = spherocyl::observables::nematic_tensor(&axes(py, u, "u")?);
    let (s, d) = spherocyl::observables::s2_and_director(&t);
    Ok((s, array1(py, vec![d.x, d.y, d.z])))
}

/// Local alignment `s_i = (3 u_x^2 - 1) / 2` of each axis.
#[pyfunction]
fn local_alignment<'py>(
    py: Python<'py>,
    u: &Bound<'_, PyAny>,
) -> PyResult<Bound<'py, numpy::PyArray1<f64>>> {
    let u = axes(py, u, "u")?;
    Ok(array1(
        py,
        u.iter()
            .map(spherocyl::observables::local_alignment)
            .collect(),
    ))
}

/// Alignment angle `beta_xy` in degrees, in (-90, 90], of each axis.
#[pyfunction]
fn beta_xy<'py>(
    py: Python<'py>,
    u: &Bound<'_, PyAny>,
) -> PyResult<Bound<'py, numpy::PyArray1<f64>>> {
    let u = axes(py, u, "u")?;
    Ok(array1(
        py,
        u.iter().map(spherocyl::observables::beta_xy).collect(),
    ))
}

/// `P(beta_xy)` of the axes u (N, 3) over `bins` equal bins covering (-90, 90], each bin
/// closed on its upper edge, as a density per degree (the engine's histogram).
#[pyfunction]
#[pyo3(signature = (u, bins=spherocyl::protocol::BETA_BINS))]
fn beta_xy_histogram<'py>(
    py: Python<'py>,
    u: &Bound<'_, PyAny>,
    bins: usize,
) -> PyResult<Bound<'py, numpy::PyArray1<f64>>> {
    if bins == 0 {
        return Err(invalid(py, "`bins` = 0: allowed: at least 1".into()));
    }
    let u = axes(py, u, "u")?;
    Ok(array1(py, spherocyl::observables::beta_xy_histogram(&u, bins)))
}

/// `(S2, director)` of a nematic tensor t (3, 3): its largest eigenvalue after symmetrising,
/// and the eigenvector, signed so that its first component above 1e-12 in magnitude is
/// positive.
#[pyfunction]
fn s2_and_director<'py>(
    py: Python<'py>,
    t: &Bound<'_, PyAny>,
) -> PyResult<(f64, Bound<'py, numpy::PyArray1<f64>>)> {
    let rows = rows::<3>(py, t, "t")?;
    if rows.len() != 3 {
        return Err(invalid(py, format!("`t` must have shape (3, 3), got ({}, 3)", rows.len())));
    }
    let m = nalgebra::Matrix3::from_fn(|r, c| rows[r][c]);
    let (s, d) = spherocyl::observables::s2_and_director(&m);
    Ok((s, array1(py, vec![d.x, d.y, d.z])))
}

/// `R_con = side / end` of two contact counts: infinite for side > 0 and end = 0, 0 when both
/// are 0.
#[pyfunction]
fn side_end_ratio(side: f64, end: f64) -> f64 {
    spherocyl::observables::side_end_ratio(side, end)
}

/// Jamming density of a compression-decompression cycle from its stages in run order (the
/// engine's rule, `CompressRun::jamming_density`); NaN when the decompression branch never
/// unjams or is unjammed at its top.
#[pyfunction]
#[pyo3(signature = (phi, pressure, compressing, jammed_pressure=1e-6))]
fn jamming_density(
    py: Python<'_>,
    phi: &Bound<'_, PyAny>,
    pressure: &Bound<'_, PyAny>,
    compressing: &Bound<'_, PyAny>,
    jammed_pressure: f64,
) -> PyResult<f64> {
    let phi = vector(py, phi, "phi")?;
    let p = vector(py, pressure, "pressure")?;
    let c: Vec<bool> = vector(py, compressing, "compressing")?.iter().map(|&x| x != 0.0).collect();
    if p.len() != phi.len() || c.len() != phi.len() {
        return Err(invalid(
            py,
            format!(
                "`phi`, `pressure` and `compressing` need one entry per stage, got {}, {} and {}",
                phi.len(),
                p.len(),
                c.len()
            ),
        ));
    }
    Ok(spherocyl::protocol::jamming_density(&phi, &p, &c, jammed_pressure).unwrap_or(f64::NAN))
}

/// Contacts of a snapshot, found geometrically: positions (N, 3), quaternions (N, 4) [w, x, y,
/// z], diameters, lengths (N,), box and Lees-Edwards offset. Returns the contact arrays of
/// `Simulation.contacts` (forces of the snapshot at rest) plus per-particle `side` and `end`
/// counts (each contact counts once for each of its particles).
#[pyfunction]
#[pyo3(signature = (positions, quaternions, diameters, lengths, r#box, offset=0.0))]
fn contact_classes<'py>(
    py: Python<'py>,
    positions: &Bound<'_, PyAny>,
    quaternions: &Bound<'_, PyAny>,
    diameters: &Bound<'_, PyAny>,
    lengths: &Bound<'_, PyAny>,
    r#box: (f64, f64, f64),
    offset: f64,
) -> PyResult<Bound<'py, PyDict>> {
    let system = PySystem::from_arrays(
        py,
        positions,
        quaternions,
        diameters,
        lengths,
        None,
        None,
        r#box,
        offset,
        1.0,
    )?;
    let params = SimParams {
        shear_rate: 0.0,
        mu: 0.0,
        ..SimParams::default()
    };
    let sim = spherocyl::Simulation::with_box(system.state, system.domain, params)
        .map_err(|e| core_err(py, e))?;
    let cs = sim.contacts().map_err(|e| core_err(py, e))?;
    let d = contact_dict(py, cs, sim.state().positions())?;
    let n = sim.state().len();
    let (mut side, mut end) = (vec![0i64; n], vec![0i64; n]);
    for c in cs {
        for (p, s) in [(c.i, c.side_i), (c.j, c.side_j)] {
            if s {
                side[p as usize] += 1
            } else {
                end[p as usize] += 1
            }
        }
    }
    d.set_item("side", array1(py, side))?;
    d.set_item("end", array1(py, end))?;
    Ok(d)
}

fn protocol_kind(py: Python<'_>, name: &str) -> PyResult<ProtocolKind> {
    ProtocolKind::from_name(name).ok_or_else(|| {
        invalid(
            py,
            format!("`protocol` = {name:?}: allowed: \"shear\", \"pressure-shear\", \"compress\""),
        )
    })
}

/// Runs a protocol (`shear`, `pressure-shear`, `compress`) with a configuration given as TOML
/// text, writing its H5MD file (the same as the command line). The GIL is released; Ctrl-C
/// writes a checkpoint and raises KeyboardInterrupt. Returns the run file's path.
#[pyfunction]
#[pyo3(signature = (protocol, config_toml, quiet=true, backend="cpu", precision="f64", row_capacity=None))]
fn run_protocol(
    py: Python<'_>,
    protocol: &str,
    config_toml: &str,
    quiet: bool,
    backend: &str,
    precision: &str,
    row_capacity: Option<u32>,
) -> PyResult<String> {
    let kind = protocol_kind(py, protocol)?;
    let backend = backend_of(py, backend, precision)?;
    let config =
        Config::from_toml(config_toml, "configuration").map_err(|e| invalid(py, e.to_string()))?;
    config
        .validate(kind)
        .map_err(|e| invalid(py, e.to_string()))?;
    let interrupted = Arc::new(AtomicBool::new(false));
    let opts = RunOptions {
        report: if quiet { Report::Quiet } else { Report::Auto },
        stop: Arc::new(AtomicBool::new(false)),
        poll: Some(interrupt_poll(interrupted.clone())),
        backend,
        row_capacity,
    };
    let path = config.output.path.display().to_string();
    let outcome = py.detach(|| spherocyl::run::start(&config, kind, &opts));
    match outcome {
        Ok(Outcome::Interrupted) => Err(pyo3::exceptions::PyKeyboardInterrupt::new_err(format!(
            "interrupted; checkpoint written, continue with spherocyl.resume({path:?})"
        ))),
        Ok(_) => Ok(path),
        Err(spherocyl::run::RunError::Config(e)) => Err(invalid(py, e.to_string())),
        Err(e) => Err(raise(py, "SimulationError", e.to_string())),
    }
}

/// Continues an interrupted run file from its checkpoint. Returns its path.
#[pyfunction]
#[pyo3(signature = (path, quiet=true, backend="cpu", precision="f64", row_capacity=None))]
fn resume(
    py: Python<'_>,
    path: &str,
    quiet: bool,
    backend: &str,
    precision: &str,
    row_capacity: Option<u32>,
) -> PyResult<String> {
    let opts = RunOptions {
        report: if quiet { Report::Quiet } else { Report::Auto },
        backend: backend_of(py, backend, precision)?,
        row_capacity,
        ..RunOptions::default()
    };
    let p = std::path::PathBuf::from(path);
    py.detach(|| spherocyl::run::resume(&p, &opts))
        .map_err(|e| raise(py, "SimulationError", e.to_string()))?;
    Ok(path.to_string())
}

/// Runs shear points, given as configuration TOML texts, as one batched ensemble on the GPU
/// (each point keeps its own run file and checkpoint). Returns each point's status: "ran",
/// "skipped" (already finished), "interrupted" (Ctrl-C: checkpoints written) or
/// "failed: <reason>". Raises InvalidParameterError for a bad configuration.
#[pyfunction]
#[pyo3(signature = (config_tomls, precision="f64", quiet=true, row_capacity=None))]
fn run_batch(
    py: Python<'_>,
    config_tomls: Vec<String>,
    precision: &str,
    quiet: bool,
    row_capacity: Option<u32>,
) -> PyResult<Vec<String>> {
    let Backend::Gpu(precision) = backend_of(py, "gpu", precision)? else {
        unreachable!("gpu parses to a GPU backend")
    };
    let mut configs = Vec::with_capacity(config_tomls.len());
    for (k, text) in config_tomls.iter().enumerate() {
        let c = Config::from_toml(text, &format!("configuration {k}"))
            .map_err(|e| invalid(py, e.to_string()))?;
        c.validate(ProtocolKind::Shear)
            .map_err(|e| invalid(py, e.to_string()))?;
        configs.push(c);
    }
    let interrupted = Arc::new(AtomicBool::new(false));
    let opts = RunOptions {
        report: if quiet { Report::Quiet } else { Report::Lines },
        stop: Arc::new(AtomicBool::new(false)),
        poll: Some(interrupt_poll(interrupted.clone())),
        backend: Backend::Gpu(precision),
        row_capacity,
    };
    let outcomes = py
        .detach(|| spherocyl::batch::run_batch(&configs, precision, &opts))
        .map_err(|e| raise(py, "SimulationError", e.to_string()))?;
    if interrupted.load(std::sync::atomic::Ordering::SeqCst) {
        return Err(pyo3::exceptions::PyKeyboardInterrupt::new_err(
            "interrupted; checkpoints written, run the sweep again to continue",
        ));
    }
    Ok(outcomes
        .into_iter()
        .map(|o| match o {
            Ok(Outcome::Finished) => "ran".to_string(),
            Ok(Outcome::AlreadyFinished) => "skipped".to_string(),
            Ok(Outcome::Interrupted) => "interrupted".to_string(),
            Err(e) => format!("failed: {e}"),
        })
        .collect())
}

/// The full default configuration as TOML text.
#[pyfunction]
fn default_config() -> String {
    Config::default().to_toml()
}

/// Checks a TOML configuration for a protocol; raises InvalidParameterError naming the key.
#[pyfunction]
fn check_config(py: Python<'_>, protocol: &str, config_toml: &str) -> PyResult<String> {
    let kind = protocol_kind(py, protocol)?;
    let c =
        Config::from_toml(config_toml, "configuration").map_err(|e| invalid(py, e.to_string()))?;
    c.validate(kind).map_err(|e| invalid(py, e.to_string()))?;
    Ok(c.to_toml())
}

/// The points of a sweep file's text (`origin` names it in errors), with the run files in
/// `out_dir` when given (else the file's `sweep.out_dir`): the protocol name and a list of
/// `(run file path, configuration TOML, particle-steps, exact)`, in sweep order; the cost is an
/// upper bound (`exact` false) for compression cycles. The same
/// expansion and file names as `spherocyl sweep`.
#[pyfunction]
#[pyo3(signature = (text, origin = "sweep file", out_dir = None))]
fn sweep_points(
    py: Python<'_>,
    text: &str,
    origin: &str,
    out_dir: Option<std::path::PathBuf>,
) -> PyResult<(String, Vec<(String, String, f64, bool)>)> {
    let (base, mut spec) =
        spherocyl::sweep::parse_sweep(text, origin).map_err(|e| invalid(py, e.to_string()))?;
    if let Some(d) = out_dir {
        spec.out_dir = d;
    }
    let points = spherocyl::sweep::expand(&base, &spec).map_err(|e| invalid(py, e.to_string()))?;
    Ok((
        spec.protocol.name().to_string(),
        points
            .into_iter()
            .map(|p| {
                let (cost, exact) =
                    spherocyl::sweep::planned_particle_steps(&p.config, spec.protocol);
                (
                    p.config.output.path.display().to_string(),
                    p.config.to_toml(),
                    cost,
                    exact,
                )
            })
            .collect(),
    ))
}

/// Names of the sampled scalars and tensors, the particle elements of a snapshot and the
/// fields of a compression stage, in file order.
#[pyfunction]
fn series_names() -> BTreeMap<&'static str, Vec<&'static str>> {
    use spherocyl::io::h5md::{PARTICLE_ELEMENTS, STAGE_FIELDS};
    BTreeMap::from([
        ("scalars", SCALAR_NAMES.to_vec()),
        ("tensors", TENSOR_NAMES.to_vec()),
        ("particles", PARTICLE_ELEMENTS.to_vec()),
        ("stages", STAGE_FIELDS.to_vec()),
    ])
}

#[pymodule]
fn _core(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PySystem>()?;
    m.add_class::<PySimulation>()?;
    m.add_function(wrap_pyfunction!(nematic_tensor, m)?)?;
    m.add_function(wrap_pyfunction!(s2, m)?)?;
    m.add_function(wrap_pyfunction!(local_alignment, m)?)?;
    m.add_function(wrap_pyfunction!(beta_xy, m)?)?;
    m.add_function(wrap_pyfunction!(contact_classes, m)?)?;
    m.add_function(wrap_pyfunction!(beta_xy_histogram, m)?)?;
    m.add_function(wrap_pyfunction!(s2_and_director, m)?)?;
    m.add_function(wrap_pyfunction!(side_end_ratio, m)?)?;
    m.add_function(wrap_pyfunction!(jamming_density, m)?)?;
    m.add_function(wrap_pyfunction!(run_protocol, m)?)?;
    m.add_function(wrap_pyfunction!(resume, m)?)?;
    m.add_function(wrap_pyfunction!(run_batch, m)?)?;
    m.add_function(wrap_pyfunction!(default_config, m)?)?;
    m.add_function(wrap_pyfunction!(check_config, m)?)?;
    m.add_function(wrap_pyfunction!(series_names, m)?)?;
    m.add_function(wrap_pyfunction!(sweep_points, m)?)?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    Ok(())
}
