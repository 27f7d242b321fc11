//! The run file: HDF5 in the H5MD 1.1 layout, written through hdf5-metno.
//!
//! ```text
//! /h5md                     version = [1, 1]; author (name), creator (name, version)
//! /particles/all/box        dimension = 3, boundary = periodic x3;
//!     edges/{step,time,value (n, 3)}, lees_edwards_offset/{step,time,value (n,)}
//! /particles/all/{position, image, velocity, orientation, angular_velocity, species,
//!     diameter, length}/{step, time, value}   one row per snapshot; orientation [w, x, y, z]
//! /observables/<name>/{step, time, value}   one row per sample (names: SCALAR_NAMES,
//!     TENSOR_NAMES as (n, 3, 3), strain); compression stages under /observables/stages/
//! /parameters               config (TOML text), protocol, code_version; one group per table
//!                           with one attribute per key
//! /results                  written when the run ends (attribute complete = 1)
//! ```
//! Every dataset that grows is chunked and extendable; the file is flushed after every
//! sample and snapshot, so a killed run leaves every row written before the kill. Lengths are
//! in `D_s`, times in `sqrt(m / k_n)` (reduced units, so no `unit` attributes).

use std::path::{Path, PathBuf};
use std::str::FromStr;

use hdf5::types::VarLenUnicode;
use hdf5::{Dataset, File, Group, H5Type};
use ndarray::{ArrayView1, ArrayView2, s};
use spherocyl_core::Simulation;
use spherocyl_core::protocol::{RunSink, SCALAR_NAMES, Sample, Stage, TENSOR_NAMES};

/// Errors of reading and writing run files and checkpoints.
#[derive(Debug, thiserror::Error)]
pub enum IoError {
    /// An HDF5 call failed.
    #[error("{path}: {action}: {source}")]
    Hdf5 {
        /// The file.
        path: PathBuf,
        /// What was being done.
        action: String,
        /// The library's message.
        source: hdf5::Error,
    },
    /// The file is readable but not what was expected.
    #[error("{path}: {message}")]
    Format {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        message: String,
    },
    /// A filesystem operation failed.
    #[error("{path}: {action}: {source}")]
    Fs {
        /// The file.
        path: PathBuf,
        /// What was being done.
        action: String,
        /// The OS error.
        source: std::io::Error,
    },
}

/// Result of this module.
pub type IoResult<T> = Result<T, IoError>;

pub(crate) trait Ctx<T> {
    fn ctx(self, path: &Path, action: &str) -> IoResult<T>;
}

impl<T> Ctx<T> for hdf5::Result<T> {
    fn ctx(self, path: &Path, action: &str) -> IoResult<T> {
        self.map_err(|source| IoError::Hdf5 {
            path: path.to_path_buf(),
            action: action.to_string(),
            source,
        })
    }
}

pub(crate) fn vstr(s: &str) -> VarLenUnicode {
    VarLenUnicode::from_str(s).unwrap_or_else(|_| VarLenUnicode::from_str("?").expect("ascii"))
}

pub(crate) fn attr_str(g: &hdf5::Location, name: &str, value: &str) -> hdf5::Result<()> {
    if g.attr(name).is_ok() {
        g.delete_attr(name)?;
    }
    g.new_attr::<VarLenUnicode>()
        .shape(())
        .create(name)?
        .write_scalar(&vstr(value))
}

pub(crate) fn attr_f64(g: &hdf5::Location, name: &str, value: f64) -> hdf5::Result<()> {
    if g.attr(name).is_ok() {
        g.delete_attr(name)?;
    }
    g.new_attr::<f64>().create(name)?.write_scalar(&value)
}

pub(crate) fn attr_i64(g: &hdf5::Location, name: &str, value: i64) -> hdf5::Result<()> {
    if g.attr(name).is_ok() {
        g.delete_attr(name)?;
    }
    g.new_attr::<i64>().create(name)?.write_scalar(&value)
}

/// A scalar text dataset (for long text: attributes are meant to be small).
pub(crate) fn text_dataset(g: &Group, name: &str, value: &str) -> hdf5::Result<()> {
    if g.link_exists(name) {
        g.unlink(name)?;
    }
    g.new_dataset::<VarLenUnicode>()
        .shape(())
        .create(name)?
        .write_scalar(&vstr(value))
}

/// Reads a scalar text dataset.
pub fn read_text(g: &Group, name: &str) -> hdf5::Result<String> {
    let v: VarLenUnicode = g.dataset(name)?.read_scalar()?;
    Ok(v.as_str().to_string())
}

/// An H5MD time-dependent element: `step`, `time` and `value` growing along the first axis.
#[derive(Debug)]
pub struct Element {
    step: Dataset,
    time: Dataset,
    value: Dataset,
    tail: Vec<usize>,
}

impl Element {
    /// Creates the element `name` in `group` with rows of shape `tail`.
    pub fn create<T: H5Type>(group: &Group, name: &str, tail: &[usize]) -> hdf5::Result<Self> {
        let g = group.create_group(name)?;
        let rows = if tail.iter().product::<usize>() > 4096 {
            1
        } else {
            64
        };
        let step = g.new_dataset::<i64>().chunk(64).shape(0..).create("step")?;
        let time = g.new_dataset::<f64>().chunk(64).shape(0..).create("time")?;
        let value = match tail.len() {
            0 => g
                .new_dataset::<T>()
                .chunk(rows)
                .shape(0..)
                .create("value")?,
            1 => g
                .new_dataset::<T>()
                .chunk((rows, tail[0].max(1)))
                .shape((0.., tail[0]))
                .create("value")?,
            2 => g
                .new_dataset::<T>()
                .chunk((rows, tail[0].max(1), tail[1].max(1)))
                .shape((0.., tail[0], tail[1]))
                .create("value")?,
            _ => unreachable!("elements have at most 2 trailing dimensions"),
        };
        Ok(Element {
            step,
            time,
            value,
            tail: tail.to_vec(),
        })
    }

    /// Opens an existing element.
    pub fn open(group: &Group, name: &str) -> hdf5::Result<Self> {
        let g = group.group(name)?;
        let value = g.dataset("value")?;
        let tail = value.shape()[1..].to_vec();
        Ok(Element {
            step: g.dataset("step")?,
            time: g.dataset("time")?,
            value,
            tail,
        })
    }

    /// Rows written.
    pub fn len(&self) -> usize {
        self.step.shape()[0]
    }

    /// Whether no row is written.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Writes row `k` (the current length or below, overwriting), `data` flattened row-major.
    pub fn write<T: H5Type>(&self, k: usize, step: u64, time: f64, data: &[T]) -> hdf5::Result<()> {
        let n = (k + 1).max(self.len());
        let mut shape = vec![n];
        shape.extend(&self.tail);
        self.value.resize(shape)?;
        match self.tail.len() {
            0 => self.value.write_slice(&data[..1], s![k..k + 1])?,
            1 => {
                let v = ArrayView1::from_shape(self.tail[0], data).map_err(|e| e.to_string())?;
                self.value.write_slice(v, s![k, ..])?
            }
            _ => {
                let v = ArrayView2::from_shape((self.tail[0], self.tail[1]), data)
                    .map_err(|e| e.to_string())?;
                self.value.write_slice(v, s![k, .., ..])?
            }
        }
        self.step.resize(n)?;
        self.step.write_slice(&[step as i64], s![k..k + 1])?;
        self.time.resize(n)?;
        self.time.write_slice(&[time], s![k..k + 1])?;
        Ok(())
    }

    /// Appends a row.
    pub fn push<T: H5Type>(&self, step: u64, time: f64, data: &[T]) -> hdf5::Result<()> {
        self.write(self.len(), step, time, data)
    }

    /// Drops the rows from `rows` on.
    pub fn truncate(&self, rows: usize) -> hdf5::Result<()> {
        if rows >= self.len() {
            return Ok(());
        }
        let mut shape = vec![rows];
        shape.extend(&self.tail);
        self.value.resize(shape)?;
        self.step.resize(rows)?;
        self.time.resize(rows)
    }

    /// The `value` dataset.
    pub fn value(&self) -> &Dataset {
        &self.value
    }
}

/// Names of the particle elements, in the order they are written.
pub const PARTICLE_ELEMENTS: [&str; 8] = [
    "position",
    "image",
    "velocity",
    "orientation",
    "angular_velocity",
    "species",
    "diameter",
    "length",
];

/// Fields of a compression stage, written under `/observables/stages/`.
pub const STAGE_FIELDS: [&str; 11] = [
    "phi",
    "compressing",
    "pressure",
    "coordination_number",
    "coordination_number_no_rattlers",
    "rattlers",
    "side_contacts_per_particle",
    "end_contacts_per_particle",
    "kinetic_energy",
    "relax_steps",
    "converged",
];

fn stage_values(s: &Stage) -> [f64; 11] {
    [
        s.phi,
        s.compressing as u8 as f64,
        s.pressure,
        s.coordination,
        s.coordination_no_rattlers,
        s.rattlers as f64,
        s.side_per_particle,
        s.end_per_particle,
        s.kinetic_energy,
        s.relax_steps as f64,
        s.converged as u8 as f64,
    ]
}

/// Writer of one run file.
#[derive(Debug)]
pub struct H5mdWriter {
    path: PathBuf,
    file: File,
    particles: Vec<Element>,
    edges: Element,
    offset: Element,
    /// Sample series (shear runs), empty otherwise.
    scalars: Vec<Element>,
    tensors: Vec<Element>,
    strain: Option<Element>,
    /// Stage series (compression runs), empty otherwise.
    stages: Vec<Element>,
    n: usize,
}

fn flat3(v: &[nalgebra::Vector3<f64>]) -> Vec<f64> {
    v.iter().flat_map(|x| [x.x, x.y, x.z]).collect()
}

impl H5mdWriter {
    /// Creates (truncating) the run file of a run with configuration text `config_toml`.
    ///
    /// Only the series a protocol produces are created: samples (`with_samples`) or stages.
    /// MDAnalysis reads row k of every observable with snapshot k, so each series has at
    /// least as many rows as there are snapshots.
    pub fn create(
        path: &Path,
        config_toml: &str,
        protocol: &str,
        n: usize,
        with_samples: bool,
    ) -> IoResult<H5mdWriter> {
        let file = File::create(path).ctx(path, "cannot create the run file")?;
        let w = (|| -> hdf5::Result<H5mdWriter> {
            let h5md = file.create_group("h5md")?;
            h5md.new_attr_builder()
                .with_data(&[1i32, 1])
                .create("version")?;
            let author = h5md.create_group("author")?;
            let user = std::env::var("USER").unwrap_or_else(|_| "unknown".into());
            attr_str(&author, "name", &user)?;
            let creator = h5md.create_group("creator")?;
            attr_str(&creator, "name", "spherocyl")?;
            attr_str(&creator, "version", env!("CARGO_PKG_VERSION"))?;

            let all = file.create_group("particles/all")?;
            let bx = all.create_group("box")?;
            bx.new_attr::<i32>().create("dimension")?.write_scalar(&3)?;
            let periodic: Vec<VarLenUnicode> = (0..3).map(|_| vstr("periodic")).collect();
            bx.new_attr_builder()
                .with_data(&periodic)
                .create("boundary")?;
            attr_str(
                &bx,
                "lees_edwards",
                "y is the gradient direction: the image above is shifted by +offset in x",
            )?;
            let edges = Element::create::<f64>(&bx, "edges", &[3])?;
            let offset = Element::create::<f64>(&bx, "lees_edwards_offset", &[])?;
            let mut particles = Vec::new();
            for name in PARTICLE_ELEMENTS {
                let e = match name {
                    "image" => Element::create::<i32>(&all, name, &[n, 3])?,
                    "species" => Element::create::<i32>(&all, name, &[n])?,
                    "orientation" => Element::create::<f64>(&all, name, &[n, 4])?,
                    "diameter" | "length" => Element::create::<f64>(&all, name, &[n])?,
                    _ => Element::create::<f64>(&all, name, &[n, 3])?,
                };
                particles.push(e);
            }
            let og = all.group("orientation")?;
            attr_str(
                &og,
                "convention",
                "unit quaternion [w, x, y, z] rotating the body z axis onto the spine axis",
            )?;
            let sg = all.group("species")?;
            attr_str(&sg, "convention", "0: small (D = 1), 1: big")?;
            let obs = file.create_group("observables")?;
            let (mut scalars, mut tensors, mut strain, mut stages) = (vec![], vec![], None, vec![]);
            if with_samples {
                for name in SCALAR_NAMES {
                    scalars.push(Element::create::<f64>(&obs, name, &[])?);
                }
                for name in TENSOR_NAMES {
                    tensors.push(Element::create::<f64>(&obs, name, &[3, 3])?);
                }
                strain = Some(Element::create::<f64>(&obs, "strain", &[])?);
            } else {
                let st = obs.create_group("stages")?;
                for name in STAGE_FIELDS {
                    stages.push(Element::create::<f64>(&st, name, &[])?);
                }
            }

            let params = file.create_group("parameters")?;
            text_dataset(&params, "config", config_toml)?;
            attr_str(&params, "protocol", protocol)?;
            attr_str(&params, "code_version", env!("CARGO_PKG_VERSION"))?;
            if let Ok(table) = toml::from_str::<toml::Table>(config_toml) {
                for (section, v) in &table {
                    let Some(t) = v.as_table() else { continue };
                    let g = params.create_group(section)?;
                    for (k, v) in t {
                        match v {
                            toml::Value::Float(x) => attr_f64(&g, k, *x)?,
                            toml::Value::Integer(x) => attr_i64(&g, k, *x)?,
                            toml::Value::Boolean(x) => attr_i64(&g, k, *x as i64)?,
                            other => attr_str(&g, k, other.to_string().trim_matches('"'))?,
                        }
                    }
                }
            }
            file.flush()?;
            Ok(H5mdWriter {
                path: path.to_path_buf(),
                file: file.clone(),
                particles,
                edges,
                offset,
                scalars,
                tensors,
                strain,
                stages,
                n,
            })
        })()
        .ctx(path, "cannot lay out the run file")?;
        Ok(w)
    }

    /// Reopens a run file to continue it, dropping every sample, stage and snapshot beyond
    /// the given counts (rows written after the checkpoint being resumed).
    pub fn reopen(
        path: &Path,
        samples: usize,
        stages: usize,
        snapshots: usize,
    ) -> IoResult<H5mdWriter> {
        let file = File::open_rw(path).ctx(path, "cannot open the run file for writing")?;
        (|| -> hdf5::Result<H5mdWriter> {
            let all = file.group("particles/all")?;
            let bx = all.group("box")?;
            let obs = file.group("observables")?;
            let particles = PARTICLE_ELEMENTS
                .iter()
                .map(|n| Element::open(&all, n))
                .collect::<hdf5::Result<Vec<_>>>()?;
            let n = particles[0].value().shape()[1];
            let with_samples = obs.link_exists("strain");
            let open_all = |g: &Group, names: &[&str]| {
                names
                    .iter()
                    .map(|n| Element::open(g, n))
                    .collect::<hdf5::Result<Vec<_>>>()
            };
            let w = H5mdWriter {
                path: path.to_path_buf(),
                particles,
                edges: Element::open(&bx, "edges")?,
                offset: Element::open(&bx, "lees_edwards_offset")?,
                scalars: if with_samples {
                    open_all(&obs, &SCALAR_NAMES)?
                } else {
                    vec![]
                },
                tensors: if with_samples {
                    open_all(&obs, &TENSOR_NAMES)?
                } else {
                    vec![]
                },
                strain: if with_samples {
                    Some(Element::open(&obs, "strain")?)
                } else {
                    None
                },
                stages: if with_samples {
                    vec![]
                } else {
                    open_all(&obs.group("stages")?, &STAGE_FIELDS)?
                },
                n,
                file: file.clone(),
            };
            for e in w.scalars.iter().chain(&w.tensors).chain(&w.strain) {
                e.truncate(samples)?;
            }
            for e in &w.stages {
                e.truncate(stages)?;
            }
            for e in w.particles.iter().chain([&w.edges, &w.offset]) {
                e.truncate(snapshots)?;
            }
            if file.link_exists("results") {
                file.unlink("results")?;
            }
            file.flush()?;
            Ok(w)
        })()
        .ctx(
            path,
            "cannot reopen the run file (written by another version, or damaged)",
        )
    }

    /// Snapshots written.
    pub fn snapshots(&self) -> usize {
        self.particles[0].len()
    }

    /// Samples written.
    pub fn samples(&self) -> usize {
        self.strain.as_ref().map_or(0, Element::len)
    }

    /// Stages written.
    pub fn stages(&self) -> usize {
        self.stages.first().map_or(0, Element::len)
    }

    /// The file's path.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// The open file (for the results group).
    pub fn file(&self) -> &File {
        &self.file
    }

    fn write_snapshot(&mut self, sim: &Simulation) -> hdf5::Result<()> {
        let s = sim.state();
        if s.len() != self.n {
            return Err(format!(
                "the run file holds {} particles, the state {}",
                self.n,
                s.len()
            )
            .into());
        }
        let (step, time) = (sim.step_count(), sim.time());
        let k = self.snapshots();
        let d_small = s.diameters().iter().copied().fold(f64::INFINITY, f64::min);
        for (name, e) in PARTICLE_ELEMENTS.iter().zip(&self.particles) {
            match *name {
                "position" => e.write(k, step, time, &flat3(s.positions()))?,
                "velocity" => e.write(k, step, time, &flat3(s.velocities()))?,
                "angular_velocity" => e.write(k, step, time, &flat3(s.angular_velocities()))?,
                "image" => {
                    let v: Vec<i32> = s.images().iter().flatten().copied().collect();
                    e.write(k, step, time, &v)?
                }
                "orientation" => {
                    let v: Vec<f64> = s
                        .orientations()
                        .iter()
                        .flat_map(|q| [q.w, q.i, q.j, q.k])
                        .collect();
                    e.write(k, step, time, &v)?
                }
                "species" => {
                    let v: Vec<i32> = s
                        .diameters()
                        .iter()
                        .map(|&d| (d > d_small) as i32)
                        .collect();
                    e.write(k, step, time, &v)?
                }
                "diameter" => e.write(k, step, time, s.diameters())?,
                "length" => e.write(k, step, time, s.lengths())?,
                _ => unreachable!(),
            }
        }
        let bx = sim.domain();
        self.edges.write(k, step, time, &bx.lengths())?;
        self.offset.write(k, step, time, &[bx.offset()])?;
        self.file.flush()
    }

    fn write_sample(&mut self, sample: &Sample) -> hdf5::Result<()> {
        let k = self.samples();
        let (step, time) = (sample.step, sample.time);
        for (e, v) in self.scalars.iter().zip(&sample.scalars) {
            e.write(k, step, time, &[*v])?;
        }
        for (e, t) in self.tensors.iter().zip(&sample.tensors) {
            e.write(k, step, time, &t[..])?;
        }
        // The strain last: its length is the sample count.
        let strain = self
            .strain
            .as_ref()
            .ok_or("this run file has no sample series")?;
        strain.write(k, step, time, &[sample.strain])?;
        self.file.flush()
    }

    fn write_stage(&mut self, sim: &Simulation, stage: &Stage) -> hdf5::Result<()> {
        let k = self.stages();
        for (e, v) in self.stages.iter().zip(stage_values(stage)) {
            e.write(k, stage.step, sim.time(), &[v])?;
        }
        self.file.flush()
    }
}

impl RunSink for H5mdWriter {
    fn sample(&mut self, sample: &Sample) -> Result<(), String> {
        self.write_sample(sample)
            .map_err(|e| format!("{}: cannot write a sample: {e}", self.path.display()))
    }
    fn snapshot(&mut self, sim: &Simulation) -> Result<(), String> {
        self.write_snapshot(sim)
            .map_err(|e| format!("{}: cannot write a snapshot: {e}", self.path.display()))
    }
    fn stage(&mut self, sim: &Simulation, stage: &Stage) -> Result<(), String> {
        self.write_stage(sim, stage)
            .map_err(|e| format!("{}: cannot write a stage: {e}", self.path.display()))
    }
}

/// Reads row `k` of a particle element as flat values (any numeric type converts).
pub fn read_row<T: H5Type + Copy>(file: &File, element: &str, k: usize) -> hdf5::Result<Vec<T>> {
    let d = file.dataset(&format!("particles/all/{element}/value"))?;
    Ok(match d.shape().len() {
        2 => d.read_slice::<T, _, ndarray::Ix1>(s![k, ..])?.to_vec(),
        3 => d
            .read_slice::<T, _, ndarray::Ix2>(s![k, .., ..])?
            .iter()
            .copied()
            .collect(),
        _ => return Err("unexpected rank of a particle element".into()),
    })
}
