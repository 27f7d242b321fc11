//! The run file: HDF5 in the H5MD 1.1 layout of [`crate::schema`], written through
//! hdf5-metno.
//!
//! Every dataset that grows is chunked and extendable; the file is flushed after every
//! sample and snapshot, so a killed run leaves every row written before the kill. Lengths are
//! in `D_s`, times in `sqrt(m / k_n)` (reduced units, so no `unit` attributes; the schema
//! states each quantity's unit).

use std::path::{Path, PathBuf};

use hdf5::types::VarLenUnicode;
use hdf5::{File, Group, H5Type};
use ndarray::s;
use spherocyl_core::Simulation;
use spherocyl_core::protocol::{RunSink, SCALAR_NAMES, Sample, Stage, TENSOR_NAMES};

use super::contacts::ContactTable;
use super::element::{Element, attr_f64, attr_i64, attr_str, read_text, text_dataset, vstr};
use super::{Ctx, IoError, IoResult};
use crate::config::ProtocolKind;
use crate::schema::{PARTICLE_ELEMENTS, Quantity, STAGE_FIELDS, h5, join};

/// Names of the particle elements, in the order they are written.
const PARTICLE_NAMES: [&str; 8] = Quantity::names(&PARTICLE_ELEMENTS);

/// Names of the stage fields, in the order they are written.
const STAGE_NAMES: [&str; 11] = Quantity::names(&STAGE_FIELDS);

/// The values of a stage in the order of [`STAGE_FIELDS`].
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
    /// The total offset (absent in files of earlier versions, which are continued without it).
    total_offset: Option<Element>,
    /// The contact network of each snapshot (absent in files of earlier versions).
    contacts: Option<ContactTable>,
    /// Sample series (shear runs), empty otherwise.
    scalars: Vec<Element>,
    tensors: Vec<Element>,
    strain: Option<Element>,
    /// Stage series (compression runs), empty otherwise.
    stages: Vec<Element>,
    n: usize,
    /// Device and inode of the file this writer opened, to tell whether `path` still names it.
    inode: Option<(u64, u64)>,
}

fn inode_of(path: &Path) -> Option<(u64, u64)> {
    use std::os::unix::fs::MetadataExt;
    std::fs::metadata(path).ok().map(|m| (m.dev(), m.ino()))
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
            let h5md = file.create_group(h5::H5MD)?;
            h5md.new_attr_builder()
                .with_data(&[1i32, 1])
                .create("version")?;
            let author = h5md.create_group("author")?;
            let user = std::env::var("USER").unwrap_or_else(|_| "unknown".into());
            attr_str(&author, "name", &user)?;
            let creator = h5md.create_group("creator")?;
            attr_str(&creator, "name", "spherocyl")?;
            attr_str(&creator, "version", env!("CARGO_PKG_VERSION"))?;

            let all = file.create_group(h5::PARTICLES)?;
            let bx = all.create_group(h5::BOX)?;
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
            // The standard triclinic cell (rows are the edge vectors), as H5MD allows for a
            // triclinic box: readers that know nothing of Lees-Edwards see the right lattice.
            let edges = Element::create::<f64>(&bx, h5::EDGES, &[3, 3])?;
            let offset = Element::create::<f64>(&bx, h5::OFFSET, &[])?;
            let total_offset = Some(Element::create::<f64>(&bx, h5::TOTAL_OFFSET, &[])?);
            let mut particles = Vec::new();
            for name in PARTICLE_NAMES {
                let e = match name {
                    "image" => Element::create::<i32>(&all, name, &[n, 3])?,
                    "species" => Element::create::<i32>(&all, name, &[n])?,
                    "orientation" => Element::create::<f64>(&all, name, &[n, 4])?,
                    "diameter" | "length" => Element::create::<f64>(&all, name, &[n])?,
                    _ => Element::create::<f64>(&all, name, &[n, 3])?,
                };
                particles.push(e);
            }
            for e in PARTICLE_ELEMENTS.iter().filter(|e| matches!(e.name, "orientation" | "species")) {
                let g = all.group(e.name)?;
                attr_str(&g, "convention", e.meaning)?;
            }
            let contacts = Some(ContactTable::create(&file)?);
            let obs = file.create_group(h5::OBSERVABLES)?;
            let (mut scalars, mut tensors, mut strain, mut stages) = (vec![], vec![], None, vec![]);
            if with_samples {
                for name in SCALAR_NAMES {
                    scalars.push(Element::create::<f64>(&obs, name, &[])?);
                }
                for name in TENSOR_NAMES {
                    tensors.push(Element::create::<f64>(&obs, name, &[3, 3])?);
                }
                strain = Some(Element::create::<f64>(&obs, h5::STRAIN, &[])?);
            } else {
                let st = obs.create_group(h5::STAGES)?;
                for name in STAGE_NAMES {
                    stages.push(Element::create::<f64>(&st, name, &[])?);
                }
            }

            let params = file.create_group(h5::PARAMETERS)?;
            text_dataset(&params, h5::CONFIG, config_toml)?;
            attr_str(&params, h5::PROTOCOL, protocol)?;
            attr_str(&params, h5::CODE_VERSION, env!("CARGO_PKG_VERSION"))?;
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
                total_offset,
                contacts,
                scalars,
                tensors,
                strain,
                stages,
                n,
                inode: inode_of(path),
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
            let all = file.group(h5::PARTICLES)?;
            let bx = all.group(h5::BOX)?;
            let obs = file.group(h5::OBSERVABLES)?;
            let particles = PARTICLE_NAMES
                .iter()
                .map(|n| Element::open(&all, n))
                .collect::<hdf5::Result<Vec<_>>>()?;
            let n = particles[0].value().shape()[1];
            let with_samples = obs.link_exists(h5::STRAIN);
            let open_all = |g: &Group, names: &[&str]| {
                names
                    .iter()
                    .map(|n| Element::open(g, n))
                    .collect::<hdf5::Result<Vec<_>>>()
            };
            let mut w = H5mdWriter {
                contacts: ContactTable::open(&file)?,
                path: path.to_path_buf(),
                particles,
                edges: Element::open(&bx, h5::EDGES)?,
                offset: Element::open(&bx, h5::OFFSET)?,
                total_offset: if bx.link_exists(h5::TOTAL_OFFSET) {
                    Some(Element::open(&bx, h5::TOTAL_OFFSET)?)
                } else {
                    None
                },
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
                    Some(Element::open(&obs, h5::STRAIN)?)
                } else {
                    None
                },
                stages: if with_samples {
                    vec![]
                } else {
                    open_all(&obs.group(h5::STAGES)?, &STAGE_NAMES)?
                },
                n,
                file: file.clone(),
                inode: inode_of(path),
            };
            // Every series must hold at least the rows the checkpoint counts (fewer: the file
            // lost rows it had, and must be rebuilt), then loses those written after it.
            let groups: [(&str, Vec<&Element>, usize); 3] = [
                ("samples", w.scalars.iter().chain(&w.tensors).chain(&w.strain).collect(), samples),
                ("stages", w.stages.iter().collect(), stages),
                (
                    "snapshots",
                    w.particles.iter().chain([&w.edges, &w.offset]).chain(&w.total_offset).collect(),
                    snapshots,
                ),
            ];
            for (what, elements, rows) in groups {
                for e in elements {
                    if e.len() < rows {
                        return Err(format!(
                            "it holds {} {what} where its checkpoint counts {rows}",
                            e.len()
                        )
                        .into());
                    }
                    e.truncate(rows)?;
                }
            }
            if let Some(t) = &mut w.contacts {
                if t.len() < snapshots {
                    return Err(format!(
                        "it holds the contacts of {} snapshots where its checkpoint counts {snapshots}",
                        t.len()
                    )
                    .into());
                }
                t.truncate(snapshots)?;
            }
            if file.link_exists(h5::RESULTS) {
                file.unlink(h5::RESULTS)?;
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

    /// Names the file by `path` from now on (after it was renamed there).
    pub(crate) fn set_path(&mut self, path: &Path) {
        self.path = path.to_path_buf();
    }

    /// Whether the writer's path still names the file it writes (no other program replaced or
    /// removed it).
    pub fn still_at_its_path(&self) -> bool {
        self.inode.is_some() && inode_of(&self.path) == self.inode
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
        for (name, e) in PARTICLE_NAMES.iter().zip(&self.particles) {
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
        // Files of earlier versions hold the lengths only: their rows keep that shape.
        if self.edges.tail() == [3] {
            self.edges.write(k, step, time, &bx.lengths())?;
        } else {
            self.edges.write(k, step, time, bx.cell().as_flattened())?;
        }
        self.offset.write(k, step, time, &[bx.offset()])?;
        if let Some(e) = &self.total_offset {
            e.write(k, step, time, &[bx.total_offset()])?;
        }
        if let Some(t) = &mut self.contacts {
            t.write(k, sim)?;
        }
        crate::faults::point("snapshot.written").map_err(|e| e.to_string())?;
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
        crate::faults::point("sample.written").map_err(|e| e.to_string())?;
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
    let d = file.dataset(&join(&join(h5::PARTICLES, element), h5::VALUE))?;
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

/// The protocol and configuration text stored in a run file.
pub fn read_run_config(path: &Path) -> IoResult<(ProtocolKind, String)> {
    let file = File::open(path).ctx(path, "cannot open the run file")?;
    let g = file
        .group(h5::PARAMETERS)
        .ctx(path, "not a spherocyl run file (no /parameters)")?;
    let kind: VarLenUnicode = g
        .attr(h5::PROTOCOL)
        .and_then(|a| a.read_scalar())
        .ctx(path, "no protocol attribute")?;
    let kind = ProtocolKind::from_name(kind.as_str()).ok_or_else(|| IoError::Format {
        path: path.to_path_buf(),
        message: format!("unknown protocol `{}`", kind.as_str()),
    })?;
    let text = read_text(&g, h5::CONFIG).ctx(path, "no stored configuration")?;
    Ok((kind, text))
}
