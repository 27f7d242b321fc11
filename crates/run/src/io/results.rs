//! The results group of a run file: written once when a run ends, read back by `info`, the
//! sweep summary and Python. Names, kinds and order come from [`crate::schema`].

use std::collections::BTreeMap;
use std::path::Path;

use hdf5::{File, Group};
use ndarray::ArrayView2;
use serde_json::{Value, json};
use spherocyl_core::observables::bagnold_viscosity;
use spherocyl_core::protocol::{CompressRun, SCALAR_NAMES, ShearResults};

use super::element::{attr_f64, attr_i64, attr_str};
use super::{Ctx, IoResult};
use crate::schema::{h5, scalar_result_name};

/// What every finished run records about itself beside its physics.
#[derive(Debug, Clone, PartialEq)]
pub struct RunStats {
    /// Particles.
    pub particles: usize,
    /// Steps done at the end.
    pub steps: u64,
    /// Wall-clock seconds spent stepping (every session).
    pub wall_seconds: f64,
    /// Steps timed in `wall_seconds`.
    pub timed_steps: u64,
    /// The protocol's name.
    pub protocol: &'static str,
    /// The engine that ran it.
    pub backend: String,
}

impl RunStats {
    /// Particle-steps per wall-clock second of stepping, or `none` before any timed step.
    pub fn rate_or(&self, none: f64) -> f64 {
        if self.wall_seconds > 0.0 {
            self.timed_steps as f64 * self.particles as f64 / self.wall_seconds
        } else {
            none
        }
    }
}

/// What a run's protocol concluded.
pub enum Conclusion<'a> {
    /// Averages of a shear run at `shear_rate`.
    Shear {
        /// The averages.
        results: &'a ShearResults,
        /// The run's shear rate (for the Bagnold viscosity).
        shear_rate: f64,
    },
    /// A compression cycle.
    Compress(&'a CompressRun),
}

fn pair(g: &Group, name: &str, m: f64, e: f64) -> hdf5::Result<()> {
    let d = g.new_dataset_builder().with_data(&[m, e]).create(name)?;
    attr_str(&d, h5::COLUMNS, h5::MEAN_ERROR)
}

fn data(g: &Group, name: &str, v: &[f64]) -> hdf5::Result<()> {
    g.new_dataset_builder().with_data(v).create(name)?;
    Ok(())
}

fn matrix(g: &Group, name: &str, v: &[f64; 9]) -> hdf5::Result<()> {
    let a = ArrayView2::from_shape((3, 3), v).map_err(|e| e.to_string())?;
    g.new_dataset_builder().with_data(a).create(name)?;
    Ok(())
}

fn write_shear(g: &Group, res: &ShearResults, shear_rate: f64) -> hdf5::Result<()> {
    for (k, name) in SCALAR_NAMES.iter().enumerate() {
        pair(g, scalar_result_name(name), res.mean[k], res.error[k])?;
    }
    pair(g, "s2", res.s2, res.s2_error)?;
    data(g, "director", &res.director)?;
    matrix(g, "nematic_tensor", &res.nematic_tensor)?;
    let bins = res.beta_xy_histogram.len();
    let centres: Vec<f64> = (0..bins)
        .map(|k| -90.0 + (k as f64 + 0.5) * 180.0 / bins as f64)
        .collect();
    data(g, "beta_xy_histogram", &res.beta_xy_histogram)?;
    data(g, "beta_xy_bin_centres", &centres)?;
    let sigma = res.get("shear_stress").expect("a recorded scalar").0;
    data(g, "bagnold_viscosity", &[bagnold_viscosity(sigma, shear_rate)])?;
    matrix(g, "fabric_tensor", &res.fabric_tensor)?;
    matrix(g, "fabric_tensor_error", &res.fabric_tensor_error)?;
    // Row-major (0, 1): the shear component.
    pair(g, "fabric_xy", res.fabric_tensor[1], res.fabric_tensor_error[1])?;
    attr_i64(g, "samples", res.samples as i64)
}

fn write_compress(g: &Group, r: &CompressRun) -> hdf5::Result<()> {
    let phic = r.jamming_density().unwrap_or(f64::NAN);
    data(g, "jamming_density", &[phic])?;
    let converged = r.done.iter().filter(|s| s.converged).count();
    attr_i64(g, "stages", r.done.len() as i64)?;
    attr_i64(g, "stages_converged", converged as i64)?;
    attr_str(
        g,
        "jamming_density_method",
        "linear extrapolation of p(phi) on the decompression branch to p = 0",
    )
}

/// Writes the results group of a finished run to `file` (at `path`, for errors), the
/// attribute `complete` last, and flushes.
pub fn write_results(
    file: &File,
    path: &Path,
    conclusion: &Conclusion<'_>,
    stats: &RunStats,
) -> IoResult<()> {
    (|| -> hdf5::Result<()> {
        let g = file.create_group(h5::RESULTS)?;
        match conclusion {
            Conclusion::Shear {
                results,
                shear_rate,
            } => write_shear(&g, results, *shear_rate)?,
            Conclusion::Compress(r) => write_compress(&g, r)?,
        }
        attr_f64(&g, "particle_steps_per_second", stats.rate_or(f64::NAN))?;
        attr_f64(&g, "wall_seconds", stats.wall_seconds)?;
        attr_i64(&g, "steps", stats.steps as i64)?;
        attr_str(&g, "protocol", stats.protocol)?;
        attr_str(&g, "backend", &stats.backend)?;
        crate::faults::point("results.written").map_err(|e| e.to_string())?;
        attr_i64(&g, h5::COMPLETE, 1)?;
        file.flush()
    })()
    .ctx(path, "cannot write the results")
}

/// Whether the run file holds the results of a finished run.
pub fn results_complete(path: &Path) -> bool {
    (|| -> hdf5::Result<bool> {
        let f = File::open(path)?;
        let v: i64 = f.group(h5::RESULTS)?.attr(h5::COMPLETE)?.read_scalar()?;
        Ok(v == 1)
    })()
    .unwrap_or(false)
}

fn num(x: f64) -> Value {
    serde_json::Number::from_f64(x).map_or(Value::Null, Value::Number)
}

/// The results group of `file` as JSON values: `[mean, error]` datasets as objects with `mean`
/// and `error`, one-number datasets as numbers, others as arrays (flattened), attributes as
/// numbers or strings; and whether the run is complete. Empty when there is no results group.
pub fn read_results(file: &File, path: &Path) -> IoResult<(BTreeMap<String, Value>, bool)> {
    let mut results = BTreeMap::new();
    let mut complete = false;
    let Ok(g) = file.group(h5::RESULTS) else {
        return Ok((results, false));
    };
    for name in g.member_names().ctx(path, "cannot list the results")? {
        let d = g.dataset(&name).ctx(path, "cannot open a result")?;
        let v: Vec<f64> = d.read_raw().ctx(path, "cannot read a result")?;
        let is_pair = d.attr(h5::COLUMNS).is_ok() && v.len() == 2;
        let value = if is_pair {
            json!({"mean": num(v[0]), "error": num(v[1])})
        } else if v.len() == 1 {
            num(v[0])
        } else {
            Value::Array(v.into_iter().map(num).collect())
        };
        results.insert(name, value);
    }
    for name in g
        .attr_names()
        .ctx(path, "cannot list the result attributes")?
    {
        let a = g.attr(&name).ctx(path, "cannot open a result attribute")?;
        let value = match a.read_scalar::<f64>() {
            Ok(x) => num(x),
            Err(_) => a
                .read_scalar::<hdf5::types::VarLenUnicode>()
                .map(|s| Value::String(s.as_str().to_string()))
                .unwrap_or(Value::Null),
        };
        if name == h5::COMPLETE {
            complete = value == json!(1.0);
        }
        results.insert(name, value);
    }
    Ok((results, complete))
}
