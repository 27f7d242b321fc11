//! `spherocyl.System`: particles in a Lees-Edwards box, before a simulation runs them.

use pyo3::prelude::*;
use spherocyl_core::{LeesEdwardsBox, ParticleState, PrepareParams};

use crate::convert::{
    array1, core_err, count, invalid, rows, rows_array, run_err, vec3_array, vector,
};
use crate::interrupt::PythonInterrupt;

/// Particles in a Lees-Edwards box, before a simulation runs them.
#[pyclass(name = "System", module = "spherocyl._core", frozen)]
#[derive(Clone)]
pub struct PySystem {
    pub(crate) state: ParticleState,
    pub(crate) domain: LeesEdwardsBox,
}

#[pymethods]
impl PySystem {
    /// A seeded random state of `n` bidisperse spherocylinders at volume fraction `phi`
    /// (random insertion, then frictionless damped compression at `compression_rate`, then a
    /// relaxation, `"damped"` or `"fire"`), at rest. For large systems,
    /// `compression_rate=0.1, relaxation="fire"` takes about a sixth of the default's steps.
    #[staticmethod]
    #[pyo3(
        signature = (n=None, ar=1.0, phi=0.58, seed=None, size_ratio=1.4, big_fraction=0.5, compression_rate=0.02, relaxation="damped"),
        text_signature = "(n=1000, ar=1.0, phi=0.58, seed=1, size_ratio=1.4, big_fraction=0.5, compression_rate=0.02, relaxation='damped')"
    )]
    #[allow(clippy::too_many_arguments)]
    fn random(
        py: Python<'_>,
        n: Option<&Bound<'_, PyAny>>,
        ar: f64,
        phi: f64,
        seed: Option<&Bound<'_, PyAny>>,
        size_ratio: f64,
        big_fraction: f64,
        compression_rate: f64,
        relaxation: &str,
    ) -> PyResult<Self> {
        use spherocyl_core::protocol::Relaxation;
        let relaxation = Relaxation::from_name(relaxation).ok_or_else(|| {
            let names: Vec<String> =
                Relaxation::ALL.iter().map(|r| format!("{:?}", r.name())).collect();
            invalid(
                py,
                format!("relaxation = {relaxation:?}: allowed are {}", names.join(" and ")),
            )
        })?;
        let max_n = spherocyl_core::protocol::MAX_PARTICLES as u64;
        let n = count(py, n, "n", Some(1000), 2, max_n)?.unwrap_or(1000) as usize;
        let seed = count(py, seed, "seed", Some(1), 0, u64::MAX)?.unwrap_or(1);
        let p = PrepareParams {
            n,
            aspect_ratio: ar,
            phi,
            seed,
            size_ratio,
            big_fraction,
            compression_rate,
            relaxation,
            ..PrepareParams::default()
        };
        spherocyl_run::preflight::check_preparation(&p).map_err(|e| run_err(py, e))?;
        let (poll, interrupt) = PythonInterrupt::new();
        let prepared = py.detach(|| {
            spherocyl_core::protocol::prepare_random_until(&p, &|| interrupt.requested())
        });
        match prepared {
            Ok((state, domain)) => Ok(PySystem { state, domain }),
            Err(spherocyl_core::Error::Interrupted { during }) => Err(poll.take().unwrap_or_else(|| {
                pyo3::exceptions::PyKeyboardInterrupt::new_err(format!("interrupted {during}"))
            })),
            Err(e) => Err(core_err(py, e)),
        }
    }

    /// A state from arrays: positions (N, 3), unit quaternions [w, x, y, z] (N, 4) rotating
    /// the body z axis onto the spine, diameters and spine lengths (N,), optional velocities
    /// and space-frame angular velocities (N, 3), the box lengths and Lees-Edwards offset.
    #[staticmethod]
    #[pyo3(signature = (positions, quaternions, diameters, lengths, velocities=None, angular_velocities=None, r#box=(10.0, 10.0, 10.0), offset=0.0, mass=1.0))]
    #[allow(clippy::too_many_arguments)]
    pub(crate) fn from_arrays(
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

