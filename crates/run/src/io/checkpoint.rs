//! Checkpoints: everything needed to continue a run bit for bit, in one HDF5 file beside the
//! run file (`run.h5.checkpoint`), replaced atomically (written to a temporary file, synced,
//! then renamed over the old one), so that a kill at any moment leaves the last good
//! checkpoint in place.
//!
//! Layout: `/simulation/<array>` datasets with the raw bits of every per-particle and per-pair
//! array of [`SimulationCheckpoint`]; `/simulation/scalars` and `/protocol_state` as
//! MessagePack blobs (exact for every f64, infinities included); `/config` (TOML text) and
//! attributes `protocol`, `samples`, `stages`, `snapshots`, `wall_seconds`, `timed_steps`.
//! The run's RNG is only used by the preparation, before the first checkpoint, so no RNG
//! state is needed to continue.

use std::path::{Path, PathBuf};


use hdf5::{File, Group, H5Type};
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
    /// Effective configuration, TOML.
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
}

fn put<T: H5Type, const K: usize>(g: &Group, name: &str, v: &[[T; K]]) -> hdf5::Result<()> {
    let a = ArrayView2::from_shape((v.len(), K), v.as_flattened()).map_err(|e| e.to_string())?;
    g.new_dataset_builder().with_data(a).create(name)?;
    Ok(())
}

fn get<T: H5Type + Copy + Default, const K: usize>(
    g: &Group,
    name: &str,
) -> hdf5::Result<Vec<[T; K]>> {
    let d = g.dataset(name)?;
    let shape = d.shape();
    if shape.len() != 2 || shape[1] != K {
        return Err(format!("`{name}` has shape {shape:?}, expected (n, {K})").into());
    }
    let raw: Vec<T> = d.as_reader().no_convert().read_raw()?;
    Ok(raw
        .chunks_exact(K)
        .map(|c| {
            let mut a = [T::default(); K];
            a.copy_from_slice(c);
            a
        })
        .collect())
}

fn put1<T: H5Type>(g: &Group, name: &str, v: &[T]) -> hdf5::Result<()> {
    g.new_dataset_builder().with_data(v).create(name)?;
    Ok(())
}

fn get1<T: H5Type>(g: &Group, name: &str) -> hdf5::Result<Vec<T>> {
    g.dataset(name)?.as_reader().no_convert().read_raw()
}

fn blob(g: &Group, name: &str, bytes: &[u8]) -> hdf5::Result<()> {
    put1(g, name, bytes)
}

/// Writes a checkpoint atomically to `path`.
pub fn write_checkpoint(path: &Path, c: &RunCheckpoint) -> IoResult<()> {
    let mut tmp = path.as_os_str().to_owned();
    tmp.push(".tmp");
    let tmp = PathBuf::from(tmp);
    let result = (|| -> IoResult<()> {
        let file = File::create(&tmp).ctx(&tmp, "cannot create the checkpoint")?;
        let s = &c.sim;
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
        };
        (|| -> hdf5::Result<()> {
            let g = file.create_group("simulation")?;
            put(&g, "position", &s.position)?;
            put(&g, "orientation", &s.orientation)?;
            put(&g, "velocity", &s.velocity)?;
            put(&g, "angular_momentum", &s.angular_momentum)?;
            put(&g, "angular_velocity", &s.angular_velocity)?;
            put(&g, "axis", &s.axis)?;
            put(&g, "force", &s.force)?;
            put(&g, "torque", &s.torque)?;
            put1(&g, "diameter", &s.diameter)?;
            put1(&g, "length", &s.length)?;
            put(&g, "inv_inertia", &s.inv_inertia)?;
            put(&g, "image", &s.image)?;
            put1(&g, "pair_owner", &s.pair_owner)?;
            put1(&g, "pair_partner", &s.pair_partner)?;
            put(&g, "pair_history", &s.pair_history)?;
            put(&g, "displacement", &s.displacement)?;
            put(&g, "reference_axis", &s.reference_axis)?;
            blob(&g, "scalars", &encode(&scalars))?;
            blob(&file, "protocol_state", &encode(&c.protocol))?;
            text_dataset(&file, "config", &c.config_toml)?;
            attr_str(&file, "protocol", c.kind.name())?;
            attr_i64(&file, "samples", c.samples as i64)?;
            attr_i64(&file, "stages", c.stages as i64)?;
            attr_i64(&file, "snapshots", c.snapshots as i64)?;
            attr_f64(&file, "wall_seconds", c.wall_seconds)?;
            attr_i64(&file, "timed_steps", c.timed_steps as i64)?;
            attr_i64(&file, "step", s.step as i64)?;
            file.flush()?;
            Ok(())
        })()
        .ctx(&tmp, "cannot write the checkpoint")?;
        file.close().ctx(&tmp, "cannot close the checkpoint")?;
        let f = std::fs::File::open(&tmp).map_err(|source| IoError::Fs {
            path: tmp.clone(),
            action: "cannot reopen the checkpoint to sync it".into(),
            source,
        })?;
        f.sync_all().map_err(|source| IoError::Fs {
            path: tmp.clone(),
            action: "cannot sync the checkpoint (disk full?)".into(),
            source,
        })?;
        std::fs::rename(&tmp, path).map_err(|source| IoError::Fs {
            path: path.to_path_buf(),
            action: "cannot move the new checkpoint into place".into(),
            source,
        })
    })();
    if result.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    result
}

fn encode<T: Serialize>(v: &T) -> Vec<u8> {
    rmp_serde::to_vec_named(v).expect("plain data serialises")
}

/// Reads a checkpoint; a damaged or foreign file gives an error naming it.
pub fn read_checkpoint(path: &Path) -> IoResult<RunCheckpoint> {
    let corrupt = |message: String| IoError::Format {
        path: path.to_path_buf(),
        message: format!("corrupt checkpoint: {message}"),
    };
    let file = File::open(path).ctx(path, "cannot open the checkpoint")?;
    let read = || -> hdf5::Result<(RunCheckpoint, ())> {
        let g = file.group("simulation")?;
        let decode_err = |e: rmp_serde::decode::Error| -> hdf5::Error { e.to_string().into() };
        let scalars: Scalars =
            rmp_serde::from_slice(&get1::<u8>(&g, "scalars")?).map_err(decode_err)?;
        let protocol: ProtocolState =
            rmp_serde::from_slice(&get1::<u8>(&file, "protocol_state")?).map_err(decode_err)?;
        let kind_text: hdf5::types::VarLenUnicode = file.attr("protocol")?.read_scalar()?;
        let kind = ProtocolKind::from_name(kind_text.as_str())
            .ok_or_else(|| format!("unknown protocol `{}`", kind_text.as_str()))?;
        let count = |name: &str| -> hdf5::Result<usize> {
            let v: i64 = file.attr(name)?.read_scalar()?;
            usize::try_from(v).map_err(|_| format!("negative `{name}`").into())
        };
        let sim = SimulationCheckpoint {
            params: scalars.params,
            step: scalars.step,
            time: scalars.time,
            strain: scalars.strain,
            lengths: scalars.lengths,
            offset: scalars.offset,
            strain_path: scalars.strain_path,
            pending_scale: scalars.pending_scale,
            mass: scalars.mass,
            position: get(&g, "position")?,
            orientation: get(&g, "orientation")?,
            velocity: get(&g, "velocity")?,
            angular_momentum: get(&g, "angular_momentum")?,
            angular_velocity: get(&g, "angular_velocity")?,
            axis: get(&g, "axis")?,
            force: get(&g, "force")?,
            torque: get(&g, "torque")?,
            diameter: get1(&g, "diameter")?,
            length: get1(&g, "length")?,
            inv_inertia: get(&g, "inv_inertia")?,
            image: get(&g, "image")?,
            pair_owner: get1(&g, "pair_owner")?,
            pair_partner: get1(&g, "pair_partner")?,
            pair_history: get(&g, "pair_history")?,
            displacement: get(&g, "displacement")?,
            reference_axis: get(&g, "reference_axis")?,
            reference_strain_path: scalars.reference_strain_path,
            slack: scalars.slack,
            range: scalars.range,
            builds: scalars.builds,
        };
        Ok((
            RunCheckpoint {
                kind,
                config_toml: read_text(&file, "config")?,
                sim,
                protocol,
                samples: count("samples")?,
                stages: count("stages")?,
                snapshots: count("snapshots")?,
                wall_seconds: file.attr("wall_seconds")?.read_scalar()?,
                timed_steps: count("timed_steps")? as u64,
            },
            (),
        ))
    };
    read().map(|(c, _)| c).map_err(|e| corrupt(e.to_string()))
}
