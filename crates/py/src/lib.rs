//! Python bindings of spherocyl: conversions, errors and classes only; the physics lives in
//! `spherocyl-core`, the runs and their files in `spherocyl-run`. Built by maturin as
//! `spherocyl._core`.

mod convert;
mod functions;
mod interrupt;
mod runs;
mod simulation;
mod system;

use pyo3::prelude::*;

/// Names of the sampled scalars and tensors, the particle elements of a snapshot and the
/// fields of a compression stage, in file order (from the run schema, `schema()`).
#[pyfunction]
fn series_names() -> std::collections::BTreeMap<&'static str, Vec<&'static str>> {
    use spherocyl_run::schema;
    let names = |q: &[schema::Quantity]| q.iter().map(|x| x.name).collect::<Vec<_>>();
    std::collections::BTreeMap::from([
        ("scalars", names(&schema::SCALARS)),
        ("tensors", names(&schema::TENSORS)),
        ("particles", names(&schema::PARTICLE_ELEMENTS)),
        ("stages", names(&schema::STAGE_FIELDS)),
    ])
}

/// Whether this build has the GPU backend (the `gpu` cargo feature).
#[pyfunction]
fn has_gpu_backend() -> bool {
    cfg!(feature = "gpu")
}

/// The instruction-set paths of the CPU force passes that this CPU runs, narrowest first.
#[pyfunction]
fn simd_paths() -> Vec<&'static str> {
    spherocyl_core::SimdPath::available()
        .into_iter()
        .map(|p| p.name())
        .collect()
}

/// Every path's name, for messages.
pub(crate) fn simd_path_names() -> String {
    spherocyl_core::SimdPath::ALL
        .iter()
        .map(|p| format!("{:?}", p.name()))
        .collect::<Vec<_>>()
        .join(", ")
}

#[pymodule]
fn _core(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<system::PySystem>()?;
    m.add_class::<simulation::PySimulation>()?;
    m.add_function(wrap_pyfunction!(functions::nematic_tensor, m)?)?;
    m.add_function(wrap_pyfunction!(functions::s2, m)?)?;
    m.add_function(wrap_pyfunction!(functions::local_alignment, m)?)?;
    m.add_function(wrap_pyfunction!(functions::beta_xy, m)?)?;
    m.add_function(wrap_pyfunction!(functions::beta_xy_histogram, m)?)?;
    m.add_function(wrap_pyfunction!(functions::s2_and_director, m)?)?;
    m.add_function(wrap_pyfunction!(functions::side_end_ratio, m)?)?;
    m.add_function(wrap_pyfunction!(functions::jamming_density, m)?)?;
    m.add_function(wrap_pyfunction!(functions::contact_classes, m)?)?;
    m.add_function(wrap_pyfunction!(functions::triclinic_cell, m)?)?;
    m.add_function(wrap_pyfunction!(functions::unwrap_positions, m)?)?;
    m.add_function(wrap_pyfunction!(functions::fabric_tensor, m)?)?;
    m.add_function(wrap_pyfunction!(runs::run_protocol, m)?)?;
    m.add_function(wrap_pyfunction!(runs::resume, m)?)?;
    m.add_function(wrap_pyfunction!(runs::run_point, m)?)?;
    m.add_function(wrap_pyfunction!(runs::run_batch, m)?)?;
    m.add_function(wrap_pyfunction!(runs::in_use, m)?)?;
    m.add_function(wrap_pyfunction!(runs::export_xyz, m)?)?;
    m.add_function(wrap_pyfunction!(runs::export_lammps, m)?)?;
    m.add_function(wrap_pyfunction!(runs::check_run, m)?)?;
    m.add_function(wrap_pyfunction!(runs::default_config, m)?)?;
    m.add_function(wrap_pyfunction!(runs::check_config, m)?)?;
    m.add_function(wrap_pyfunction!(runs::config_difference, m)?)?;
    m.add_function(wrap_pyfunction!(runs::sweep_points, m)?)?;
    m.add_function(wrap_pyfunction!(runs::summary_table, m)?)?;
    m.add_function(wrap_pyfunction!(runs::schema, m)?)?;
    m.add_function(wrap_pyfunction!(series_names, m)?)?;
    m.add_function(wrap_pyfunction!(has_gpu_backend, m)?)?;
    m.add_function(wrap_pyfunction!(simd_paths, m)?)?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    Ok(())
}
