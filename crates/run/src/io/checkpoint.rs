//! Checkpoints: everything needed to continue a run bit for bit, in one HDF5 file beside the
//! run file (`run.h5.checkpoint`), replaced atomically (written to a temporary file, synced,
//! then renamed over the old one), so that a kill at any moment leaves the last good
//! checkpoint in place.
//!
//! Layout: `/simulation/<array>` datasets with the raw bits of every per-particle and per-pair
//! array of [`SimulationCheckpoint`]; `/simulation/scalars` and `/protocol_state` as
//! MessagePack blobs (exact for every f64, infinities included); `/config` (TOML text, the
//! identity of the run: a checkpoint is only resumed into a run file that stores the same
//! configuration); `/run_file`, the bytes of the run file as it stood at this checkpoint, from
//! which `resume` rebuilds a run file that a crash or a full disk damaged; attributes
//! `protocol`, `samples`, `stages`, `snapshots`, `wall_seconds`, `timed_steps`, `step`; and
//! `sha256`, the digest of every one of these (names and bytes), checked before anything is
//! read into a run: a damaged checkpoint is refused, never resumed. The run's RNG is only used
//! by the preparation, before the first checkpoint, so no RNG state is needed to continue.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use hdf5::{File, Group, H5Type};
use sha2::{Digest, Sha256};
use ndarray::ArrayView2;
use serde::{Deserialize, Serialize};
use spherocyl_core::protocol::{CompressRun, ShearRun};
use spherocyl_core::{SimParams, SimulationCheckpoint};

use super::element::{attr_f64, attr_i64, attr_str, read_text, text_dataset};
use super::{Ctx, IoError, IoResult};
use crate::config::ProtocolKind;

/// Where a protocol stands.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum ProtocolState {
    /// Shear or pressure-controlled shear.
    Shear(ShearRun),
    /// Compression-decompression cycle.
    Compress(CompressRun),
}

/// A whole run at one step.
#[derive(Debug, Clone, PartialEq)]
pub struct RunCheckpoint {
    /// The protocol.
    pub kind: ProtocolKind,
    /// Effective configuration, TOML: the identity of the run.
    pub config_toml: String,
    /// The simulation.
    pub sim: SimulationCheckpoint,
    /// The protocol's position and records.
    pub protocol: ProtocolState,
    /// Rows in the run file at this point.
    pub samples: usize,
    /// Compression stages in the run file.
    pub stages: usize,
    /// Snapshots in the run file.
    pub snapshots: usize,
    /// Wall-clock seconds spent stepping so far (all sessions).
    pub wall_seconds: f64,
    /// Steps timed in `wall_seconds`.
    pub timed_steps: u64,
    /// The bytes of the run file as it stood (flushed) at this point.
    pub run_file: Vec<u8>,
}

#[derive(Serialize, Deserialize)]
struct Scalars {
    params: SimParams,
    step: u64,
    time: f64,
    strain: f64,
    lengths: [f64; 3],
    offset: f64,
    strain_path: f64,
    pending_scale: [f64; 3],
    mass: f64,
    reference_strain_path: f64,
    slack: f64,
    range: f64,
    builds: u64,
    /// Whole turns of the Lees-Edwards offset (absent, so 0, in checkpoints of earlier
    /// versions).
    #[serde(default)]
    offset_turns: i64,
}

/// The digest of a checkpoint: SHA-256 over its entries (name and bytes) in name order, so
/// that writing and reading may visit them in any order.
#[derive(Default)]
struct Digests(BTreeMap<String, [u8; 32]>);

impl Digests {
    fn add(&mut self, name: &str, bytes: &[u8]) {
        self.0.insert(name.to_string(), Sha256::digest(bytes).into());
    }

    fn hex(&self) -> String {
        let mut h = Sha256::new();
        for (name, d) in &self.0 {
            h.update((name.len() as u64).to_le_bytes());
            h.update(name.as_bytes());
            h.update(d);
        }
        h.finalize().iter().map(|b| format!("{b:02x}")).collect()
    }
}

fn put<T: H5Type + bytemuck::Pod, const K: usize>(
    d: &mut Digests,
    g: &Group,
    name: &str,
    v: &[[T; K]],
) -> hdf5::Result<()> {
    let flat = v.as_flattened();
    let a = ArrayView2::from_shape((v.len(), K), flat).map_err(|e| e.to_string())?;
    g.new_dataset_builder().with_data(a).create(name)?;
    d.add(name, bytemuck::cast_slice(flat));
    Ok(())
}

fn get<T: H5Type + bytemuck::Pod + Default, const K: usize>(
    d: &mut Digests,
    g: &Group,
    name: &str,
) -> hdf5::Result<Vec<[T; K]>> {
    let ds = g.dataset(name)?;
    let shape = ds.shape();
    if shape.len() != 2 || shape[1] != K {
        return Err(format!("`{name}` has shape {shape:?}, expected (n, {K})").into());
    }
    let raw: Vec<T> = ds.as_reader().no_convert().read_raw()?;
    d.add(name, bytemuck::cast_slice(&raw));
    Ok(raw
        .chunks_exact(K)
        .map(|c| {
            let mut a = [T::default(); K];
            a.copy_from_slice(c);
            a
        })
        .collect())
}

fn put1<T: H5Type + bytemuck::Pod>(d: &mut Digests, g: &Group, name: &str, v: &[T]) -> hdf5::Result<()> {
    g.new_dataset_builder().with_data(v).create(name)?;
    d.add(name, bytemuck::cast_slice(v));
    Ok(())
}

fn get1<T: H5Type + bytemuck::Pod>(d: &mut Digests, g: &Group, name: &str) -> hdf5::Result<Vec<T>> {
    let v: Vec<T> = g.dataset(name)?.as_reader().no_convert().read_raw()?;
    d.add(name, bytemuck::cast_slice(&v));
    Ok(v)
}

/// The names and values of the checkpoint's attributes (all in the digest).
fn counts(c: &RunCheckpoint) -> [(&'static str, i64); 6] {
    [
        ("samples", c.samples as i64),
        ("stages", c.stages as i64),
        ("snapshots", c.snapshots as i64),
        ("timed_steps", c.timed_steps as i64),
        ("step", c.sim.step as i64),
        ("format", FORMAT),
    ]
}

/// Version of the checkpoint layout; a checkpoint of another version is refused.
const FORMAT: i64 = 3;

/// Writes the `/simulation` group of `s` into `file`, adding its entries to the digest.
fn put_simulation(d: &mut Digests, file: &File, s: &SimulationCheckpoint) -> hdf5::Result<()> {
    let scalars = Scalars {
        params: s.params,
        step: s.step,
        time: s.time,
        strain: s.strain,
        lengths: s.lengths,
        offset: s.offset,
        strain_path: s.strain_path,
        pending_scale: s.pending_scale,
        mass: s.mass,
        reference_strain_path: s.reference_strain_path,
        slack: s.slack,
        range: s.range,
        builds: s.builds,
        offset_turns: s.offset_turns,
    };
    let g = file.create_group("simulation")?;
    put(d, &g, "position", &s.position)?;
    put(d, &g, "orientation", &s.orientation)?;
    put(d, &g, "velocity", &s.velocity)?;
    put(d, &g, "angular_momentum", &s.angular_momentum)?;
    put(d, &g, "angular_velocity", &s.angular_velocity)?;
    put(d, &g, "axis", &s.axis)?;
    put(d, &g, "force", &s.force)?;
    put(d, &g, "torque", &s.torque)?;
    put1(d, &g, "diameter", &s.diameter)?;
    put1(d, &g, "length", &s.length)?;
    put(d, &g, "inv_inertia", &s.inv_inertia)?;
    put(d, &g, "image", &s.image)?;
    put1(d, &g, "pair_owner", &s.pair_owner)?;
    put1(d, &g, "pair_partner", &s.pair_partner)?;
    put(d, &g, "pair_history", &s.pair_history)?;
    put(d, &g, "displacement", &s.displacement)?;
    put(d, &g, "reference_axis", &s.reference_axis)?;
    put1(d, &g, "order", &s.order)?;
    put1(d, &g, "scalars", &encode(&scalars))
}

/// Reads the `/simulation` group of `file`, adding its entries to the digest; the scalars
/// come back undecoded (decode them only once the digest vouches for them).
fn get_simulation(d: &mut Digests, file: &File) -> hdf5::Result<(Vec<u8>, SimulationCheckpoint)> {
    let g = file.group("simulation")?;
    let scalars_bytes = get1::<u8>(d, &g, "scalars")?;
    let sim = SimulationCheckpoint {
        params: SimParams::default(),
        step: 0,
        time: 0.0,
        strain: 0.0,
        lengths: [0.0; 3],
        offset: 0.0,
        offset_turns: 0,
        strain_path: 0.0,
        pending_scale: [1.0; 3],
        mass: 0.0,
        position: get(d, &g, "position")?,
        orientation: get(d, &g, "orientation")?,
        velocity: get(d, &g, "velocity")?,
        angular_momentum: get(d, &g, "angular_momentum")?,
        angular_velocity: get(d, &g, "angular_velocity")?,
        axis: get(d, &g, "axis")?,
        force: get(d, &g, "force")?,
        torque: get(d, &g, "torque")?,
        diameter: get1(d, &g, "diameter")?,
        length: get1(d, &g, "length")?,
        inv_inertia: get(d, &g, "inv_inertia")?,
        image: get(d, &g, "image")?,
        pair_owner: get1(d, &g, "pair_owner")?,
        pair_partner: get1(d, &g, "pair_partner")?,
        pair_history: get(d, &g, "pair_history")?,
        displacement: get(d, &g, "displacement")?,
        reference_axis: get(d, &g, "reference_axis")?,
        order: get1(d, &g, "order")?,
        reference_strain_path: 0.0,
        slack: 0.0,
        range: 0.0,
        builds: 0,
    };
    Ok((scalars_bytes, sim))
}

/// Fills the scalars of `sim` from their decoded record.
fn with_scalars(sim: SimulationCheckpoint, s: Scalars) -> SimulationCheckpoint {
    SimulationCheckpoint {
        params: s.params,
        step: s.step,
        time: s.time,
        strain: s.strain,
        lengths: s.lengths,
        offset: s.offset,
        offset_turns: s.offset_turns,
        strain_path: s.strain_path,
        pending_scale: s.pending_scale,
        mass: s.mass,
        reference_strain_path: s.reference_strain_path,
        slack: s.slack,
        range: s.range,
        builds: s.builds,
        ..sim
    }
}

/// Writes a checkpoint atomically to `path`: a temporary file beside it, synced, renamed over
/// the old one, and the directory synced, so that a kill at any moment leaves either the old
/// checkpoint or the new one.
pub fn write_checkpoint(path: &Path, c: &RunCheckpoint) -> IoResult<()> {
    let mut tmp = path.as_os_str().to_owned();
    tmp.push(".tmp");
    let tmp = PathBuf::from(tmp);
    let result = (|| -> IoResult<()> {
        crate::faults::point("checkpoint.write").map_err(|source| IoError::Fs {
            path: tmp.clone(),
            action: "cannot write the checkpoint".into(),
            source,
        })?;
        let file = File::create(&tmp).ctx(&tmp, "cannot create the checkpoint")?;
        (|| -> hdf5::Result<()> {
            let mut d = Digests::default();
            put_simulation(&mut d, &file, &c.sim)?;
            put1(&mut d, &file, "protocol_state", &encode(&c.protocol))?;
            put1(&mut d, &file, "run_file", &c.run_file)?;
            text_dataset(&file, "config", &c.config_toml)?;
            d.add("config", c.config_toml.as_bytes());
            attr_str(&file, "protocol", c.kind.name())?;
            d.add("protocol", c.kind.name().as_bytes());
            for (name, v) in counts(c) {
                attr_i64(&file, name, v)?;
                d.add(name, &v.to_le_bytes());
            }
            attr_f64(&file, "wall_seconds", c.wall_seconds)?;
            d.add("wall_seconds", &c.wall_seconds.to_le_bytes());
            attr_str(&file, "sha256", &d.hex())?;
            file.flush()?;
            Ok(())
        })()
        .ctx(&tmp, "cannot write the checkpoint")?;
        file.close().ctx(&tmp, "cannot close the checkpoint")?;
        crate::faults::point("checkpoint.written").map_err(|source| IoError::Fs {
            path: tmp.clone(),
            action: "cannot write the checkpoint".into(),
            source,
        })?;
        super::replace_atomically(&tmp, path, "checkpoint")?;
        let _ = crate::faults::point("checkpoint.renamed");
        Ok(())
    })();
    if result.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    result
}

fn encode<T: Serialize>(v: &T) -> Vec<u8> {
    rmp_serde::to_vec_named(v).expect("plain data serialises")
}

/// Reads a checkpoint. A damaged checkpoint (one whose content does not match its digest, or
/// that cannot be read) or one of another format is an error naming it; nothing of it is used.
pub fn read_checkpoint(path: &Path) -> IoResult<RunCheckpoint> {
    let bad = |message: String| IoError::Format {
        path: path.to_path_buf(),
        message,
    };
    let damaged = |why: String| {
        bad(format!(
            "damaged checkpoint ({why}): it is left as it is and nothing of it is used; remove it to start the run over"
        ))
    };
    let file = File::open(path).map_err(|e| damaged(format!("cannot open it: {e}")))?;
    enum Verdict {
        Sound(Box<RunCheckpoint>),
        Mismatch,
        Format(i64),
    }
    let read = || -> hdf5::Result<Verdict> {
        let mut d = Digests::default();
        let decode_err = |e: rmp_serde::decode::Error| -> hdf5::Error { e.to_string().into() };
        if file.attr("format").is_err() {
            return Ok(Verdict::Format(1));
        }
        let (scalars_bytes, sim) = get_simulation(&mut d, &file)?;
        let protocol_bytes = get1::<u8>(&mut d, &file, "protocol_state")?;
        let kind_text: hdf5::types::VarLenUnicode = file.attr("protocol")?.read_scalar()?;
        d.add("protocol", kind_text.as_bytes());
        let config_toml = read_text(&file, "config")?;
        d.add("config", config_toml.as_bytes());
        let mut count = |name: &str| -> hdf5::Result<i64> {
            let v: i64 = file.attr(name)?.read_scalar()?;
            d.add(name, &v.to_le_bytes());
            Ok(v)
        };
        let (samples, stages, snapshots) = (count("samples")?, count("stages")?, count("snapshots")?);
        let (timed_steps, _step, format) = (count("timed_steps")?, count("step")?, count("format")?);
        let wall_seconds: f64 = file.attr("wall_seconds")?.read_scalar()?;
        d.add("wall_seconds", &wall_seconds.to_le_bytes());
        let run_file = get1::<u8>(&mut d, &file, "run_file")?;
        let stored: hdf5::types::VarLenUnicode = file.attr("sha256")?.read_scalar()?;
        let digest = d.hex();
        // Decode only what the digest vouches for.
        if format != FORMAT {
            return Ok(Verdict::Format(format));
        }
        if digest != stored.as_str() {
            return Ok(Verdict::Mismatch);
        }
        let scalars: Scalars = rmp_serde::from_slice(&scalars_bytes).map_err(decode_err)?;
        let protocol: ProtocolState = rmp_serde::from_slice(&protocol_bytes).map_err(decode_err)?;
        let kind = ProtocolKind::from_name(kind_text.as_str())
            .ok_or_else(|| format!("unknown protocol `{}`", kind_text.as_str()))?;
        let usize_of = |name: &str, v: i64| -> hdf5::Result<usize> {
            usize::try_from(v).map_err(|_| format!("negative `{name}`").into())
        };
        let sim = with_scalars(sim, scalars);
        Ok(Verdict::Sound(Box::new(RunCheckpoint {
            kind,
            config_toml,
            sim,
            protocol,
            samples: usize_of("samples", samples)?,
            stages: usize_of("stages", stages)?,
            snapshots: usize_of("snapshots", snapshots)?,
            wall_seconds,
            timed_steps: timed_steps as u64,
            run_file,
        })))
    };
    match read() {
        Ok(Verdict::Sound(c)) => Ok(*c),
        Ok(Verdict::Format(format)) => Err(bad(format!(
            "a checkpoint of another version of spherocyl (format {format}, this one reads {FORMAT}): finish that run with that version, or remove the checkpoint to start over"
        ))),
        Ok(Verdict::Mismatch) => Err(damaged("its content does not match its SHA-256 digest".into())),
        Err(e) => Err(damaged(e.to_string())),
    }
}

/// The value of the `kind` attribute of a saved simulation state ([`write_state`]).
const STATE_KIND: &str = "spherocyl simulation state";

/// Saves one simulation's state (a [`SimulationCheckpoint`], no protocol, no run file) to
/// `path` atomically, in the layout of a checkpoint's `/simulation` group with its digest:
/// what `Simulation.save` writes, from which [`read_state`] continues bit for bit.
pub fn write_state(path: &Path, sim: &SimulationCheckpoint) -> IoResult<()> {
    let mut tmp = path.as_os_str().to_owned();
    tmp.push(".tmp");
    let tmp = PathBuf::from(tmp);
    let result = (|| -> IoResult<()> {
        let file = File::create(&tmp).ctx(&tmp, "cannot create the state file")?;
        (|| -> hdf5::Result<()> {
            let mut d = Digests::default();
            put_simulation(&mut d, &file, sim)?;
            attr_str(&file, "kind", STATE_KIND)?;
            d.add("kind", STATE_KIND.as_bytes());
            attr_i64(&file, "format", FORMAT)?;
            d.add("format", &FORMAT.to_le_bytes());
            attr_str(&file, "sha256", &d.hex())?;
            file.flush()
        })()
        .ctx(&tmp, "cannot write the state file")?;
        file.close().ctx(&tmp, "cannot close the state file")?;
        super::replace_atomically(&tmp, path, "state file")
    })();
    if result.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    result
}

/// Reads a state saved by [`write_state`]; a damaged file (its digest does not match), a file
/// of another format or anything else is an error naming it.
pub fn read_state(path: &Path) -> IoResult<SimulationCheckpoint> {
    let bad = |message: String| IoError::Format {
        path: path.to_path_buf(),
        message,
    };
    let file = File::open(path).map_err(|e| bad(format!("cannot open it as a saved simulation state: {e}")))?;
    let kind: Option<hdf5::types::VarLenUnicode> = file.attr("kind").and_then(|a| a.read_scalar()).ok();
    if kind.as_ref().map(|k| k.as_str()) != Some(STATE_KIND) {
        return Err(bad(if file.attr("protocol").is_ok() {
            "this is the checkpoint of a run, not a saved simulation state: continue it with `spherocyl resume`".into()
        } else {
            "not a saved simulation state (no `kind` attribute naming one)".into()
        }));
    }
    let read = || -> hdf5::Result<Result<SimulationCheckpoint, String>> {
        let format: i64 = file.attr("format")?.read_scalar()?;
        if format != FORMAT {
            return Ok(Err(format!(
                "a state saved by another version of spherocyl (format {format}, this one reads {FORMAT})"
            )));
        }
        let mut d = Digests::default();
        let (scalars_bytes, sim) = get_simulation(&mut d, &file)?;
        d.add("kind", STATE_KIND.as_bytes());
        d.add("format", &format.to_le_bytes());
        let stored: hdf5::types::VarLenUnicode = file.attr("sha256")?.read_scalar()?;
        if d.hex() != stored.as_str() {
            return Ok(Err("damaged: its content does not match its SHA-256 digest".into()));
        }
        let scalars: Scalars = rmp_serde::from_slice(&scalars_bytes).map_err(|e| -> hdf5::Error { e.to_string().into() })?;
        Ok(Ok(with_scalars(sim, scalars)))
    };
    match read() {
        Ok(Ok(s)) => Ok(s),
        Ok(Err(m)) => Err(bad(m)),
        Err(e) => Err(bad(format!("damaged: {e}"))),
    }
}
