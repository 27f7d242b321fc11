//! The observables of the core as functions on arrays (any snapshot, not only a live
//! simulation): the same definitions the engine samples.

use pyo3::prelude::*;
use pyo3::types::PyDict;
use spherocyl_core::{SimParams, Simulation};

use crate::convert::{array1, axes, core_err, count, invalid, matrix, rows, some_axes, vector};
use crate::simulation::contact_dict;
use crate::system::PySystem;

/// Nematic tensor `(3/(2N)) sum (u u^T - I/3)` of unit axes u (N, 3).
#[pyfunction]
pub fn nematic_tensor<'py>(
    py: Python<'py>,
    u: &Bound<'_, PyAny>,
) -> PyResult<Bound<'py, numpy::PyArray2<f64>>> {
    Ok(matrix(
        py,
        &spherocyl_core::observables::nematic_tensor(&some_axes(py, u, "u")?),
    ))
}

/// `(S2, director)` of the axes u (N, 3): the largest eigenvalue of their nematic tensor.
#[pyfunction]
pub fn s2<'py>(
    py: Python<'py>,
    u: &Bound<'_, PyAny>,
) -> PyResult<(f64, Bound<'py, numpy::PyArray1<f64>>)> {
    let t = spherocyl_core::observables::nematic_tensor(&some_axes(py, u, "u")?);
    let (s, d) = spherocyl_core::observables::s2_and_director(&t);
    Ok((s, array1(py, vec![d.x, d.y, d.z])))
}

/// `f` of each axis of `u` (N, 3).
fn per_axis<'py>(
    py: Python<'py>,
    u: &Bound<'_, PyAny>,
    f: fn(&nalgebra::Vector3<f64>) -> f64,
) -> PyResult<Bound<'py, numpy::PyArray1<f64>>> {
    Ok(array1(py, axes(py, u, "u")?.iter().map(f).collect()))
}

/// Local alignment `s_i = (3 u_x^2 - 1) / 2` of each axis.
#[pyfunction]
pub fn local_alignment<'py>(
    py: Python<'py>,
    u: &Bound<'_, PyAny>,
) -> PyResult<Bound<'py, numpy::PyArray1<f64>>> {
    per_axis(py, u, spherocyl_core::observables::local_alignment)
}

/// Alignment angle `beta_xy` in degrees, in (-90, 90], of each axis.
#[pyfunction]
pub fn beta_xy<'py>(
    py: Python<'py>,
    u: &Bound<'_, PyAny>,
) -> PyResult<Bound<'py, numpy::PyArray1<f64>>> {
    per_axis(py, u, spherocyl_core::observables::beta_xy)
}

/// `P(beta_xy)` of the axes u (N, 3) over `bins` equal bins covering (-90, 90], each bin
/// closed on its upper edge, as a density per degree (the engine's histogram).
#[pyfunction]
#[pyo3(signature = (u, bins=None))]
pub fn beta_xy_histogram<'py>(
    py: Python<'py>,
    u: &Bound<'_, PyAny>,
    bins: Option<&Bound<'_, PyAny>>,
) -> PyResult<Bound<'py, numpy::PyArray1<f64>>> {
    let default = spherocyl_core::protocol::BETA_BINS as u64;
    let bins = count(py, bins, "bins", Some(default), 1, 1_000_000)?.unwrap_or(default) as usize;
    let u = axes(py, u, "u")?;
    Ok(array1(py, spherocyl_core::observables::beta_xy_histogram(&u, bins)))
}

/// `(S2, director)` of a nematic tensor t (3, 3): its largest eigenvalue after symmetrising,
/// and the eigenvector, signed so that its first component above 1e-12 in magnitude is
/// positive.
#[pyfunction]
pub fn s2_and_director<'py>(
    py: Python<'py>,
    t: &Bound<'_, PyAny>,
) -> PyResult<(f64, Bound<'py, numpy::PyArray1<f64>>)> {
    let rows = rows::<3>(py, t, "t")?;
    if rows.len() != 3 {
        return Err(invalid(py, format!("`t` must have shape (3, 3), got ({}, 3)", rows.len())));
    }
    let m = nalgebra::Matrix3::from_fn(|r, c| rows[r][c]);
    let (s, d) = spherocyl_core::observables::s2_and_director(&m);
    Ok((s, array1(py, vec![d.x, d.y, d.z])))
}

/// `R_con = side / end` of two contact counts: infinite for side > 0 and end = 0, 0 when both
/// are 0.
#[pyfunction]
pub fn side_end_ratio(side: f64, end: f64) -> f64 {
    spherocyl_core::observables::side_end_ratio(side, end)
}

/// Jamming density of a compression-decompression cycle from its stages in run order (the
/// engine's rule, `CompressRun::jamming_density`); NaN when the decompression branch never
/// unjams or is unjammed at its top.
#[pyfunction]
#[pyo3(signature = (phi, pressure, compressing, jammed_pressure=1e-6))]
pub fn jamming_density(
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
    Ok(spherocyl_core::protocol::jamming_density(&phi, &p, &c, jammed_pressure).unwrap_or(f64::NAN))
}

/// Contacts of a snapshot, found geometrically: positions (N, 3), quaternions (N, 4) [w, x, y,
/// z], diameters, lengths (N,), box and Lees-Edwards offset. Returns the contact arrays of
/// `Simulation.contacts` (forces of the snapshot at rest) plus per-particle `side` and `end`
/// counts (each contact counts once for each of its particles).
#[pyfunction]
#[pyo3(signature = (positions, quaternions, diameters, lengths, r#box, offset=0.0))]
pub fn contact_classes<'py>(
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
    let sim = Simulation::with_box(system.state, system.domain, params)
        .map_err(|e| core_err(py, e))?;
    let cs = sim.contacts().map_err(|e| core_err(py, e))?;
    let d = contact_dict(py, cs, sim.state().positions())?;
    let (side, end) = spherocyl_core::observables::side_end_counts(cs, sim.particle_count());
    d.set_item("side", array1(py, side.into_iter().map(i64::from).collect()))?;
    d.set_item("end", array1(py, end.into_iter().map(i64::from).collect()))?;
    Ok(d)
}


/// Fabric tensor `<n n^T>` (3, 3) of contact normals `normals` (M, 3), one per touching pair
/// (normalised; zero rows refused): the engine's `observables::fabric_tensor`, the zero matrix
/// for no contact.
#[pyfunction]
pub fn fabric_tensor<'py>(py: Python<'py>, normals: &Bound<'py, PyAny>) -> PyResult<Bound<'py, numpy::PyArray2<f64>>> {
    let n = axes(py, normals, "normals")?;
    Ok(matrix(py, &spherocyl_core::observables::fabric_tensor_of_normals(n)))
}

/// Unwrapped positions (N, 3) of particles at `positions` in the box of `box` lengths, with
/// image counters `images` (N, 3) and the box's total offset `total_offset` (the run file's
/// `box/lees_edwards_total_offset`): `r + (n_x Lx + n_y D, n_y Ly, n_z Lz)`.
#[pyfunction]
pub fn unwrap_positions<'py>(
    py: Python<'py>,
    positions: &Bound<'py, PyAny>,
    images: &Bound<'py, PyAny>,
    total_offset: f64,
    r#box: (f64, f64, f64),
) -> PyResult<Bound<'py, numpy::PyArray2<f64>>> {
    let r = rows::<3>(py, positions, "positions")?;
    let k = rows::<3>(py, images, "images")?;
    if k.len() != r.len() {
        return Err(invalid(
            py,
            format!("`images` has {} rows, `positions` {}: allowed: one row per particle", k.len(), r.len()),
        ));
    }
    let mut counts = Vec::with_capacity(k.len());
    for (i, row) in k.iter().enumerate() {
        if !row.iter().all(|c| c.fract() == 0.0 && c.abs() <= i32::MAX as f64) {
            return Err(invalid(py, format!("`images` row {i} = {row:?}: allowed: whole numbers (32-bit)")));
        }
        counts.push(row.map(|c| c as i32));
    }
    let lengths = [r#box.0, r#box.1, r#box.2];
    if !(total_offset.is_finite() && lengths.iter().all(|l| l.is_finite() && *l > 0.0)) {
        return Err(invalid(
            py,
            format!("`total_offset` = {total_offset}, `box` = {lengths:?}: allowed: finite, box lengths > 0"),
        ));
    }
    let out: Vec<[f64; 3]> = r
        .iter()
        .zip(&counts)
        .map(|(&p, &n)| spherocyl_core::domain::unwrap_position(p, n, total_offset, lengths))
        .collect();
    Ok(crate::convert::rows_array(py, &out))
}

/// The standard triclinic cell of a Lees-Edwards box of `box` lengths and `offset`, as the run
/// file's `box/edges` holds it: rows `a = (Lx, 0, 0)`, `b = (tilt, Ly, 0)`, `c = (0, 0, Lz)`,
/// the tilt being the offset brought into `[-Lx/2, Lx/2)`.
#[pyfunction]
#[pyo3(signature = (r#box, offset=0.0))]
pub fn triclinic_cell<'py>(
    py: Python<'py>,
    r#box: (f64, f64, f64),
    offset: f64,
) -> PyResult<Bound<'py, numpy::PyArray2<f64>>> {
    if !offset.is_finite() {
        return Err(invalid(py, format!("`offset` must be finite, got {offset}")));
    }
    let bx = spherocyl_core::LeesEdwardsBox::new([r#box.0, r#box.1, r#box.2], 0.0)
        .map_err(|e| core_err(py, e))?
        .with_offset(offset);
    let c = bx.cell();
    Ok(matrix(py, &nalgebra::Matrix3::from_fn(|r, k| c[r][k])))
}
