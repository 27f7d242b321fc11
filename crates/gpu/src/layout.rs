//! Host structs with the layouts of the WGSL ones (`common.wgsl`), built from core types.
//!
//! Real-valued structs are kept in f64 on the host and written to the device in the
//! ensemble's precision ([`encode_reals`]): every field is a `real`, so the WGSL layout is the
//! plain sequence of fields in either precision. Fields are documented in `common.wgsl`.

#![allow(missing_docs)]

use bytemuck::{Pod, Zeroable};
use spherocyl_core::{ContactLaw, SimulationCheckpoint};

use crate::context::Precision;

/// `System` of `common.wgsl`: the constants of one system.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq, Pod, Zeroable)]
pub struct SystemReal {
    pub lx: f64,
    pub ly: f64,
    pub lz: f64,
    pub inv_lx: f64,
    pub inv_ly: f64,
    pub inv_lz: f64,
    pub shear_rate: f64,
    pub shift_per_step: f64,
    pub dgamma_abs: f64,
    pub dt: f64,
    pub mass: f64,
    pub inv_mass: f64,
    pub k_n: f64,
    pub c_n: f64,
    pub k_t: f64,
    pub c_t: f64,
    pub mu: f64,
    pub skin: f64,
    pub range: f64,
    pub cell_wx: f64,
    pub cell_wy: f64,
    pub cell_wz: f64,
    pub volume: f64,
    pub pad0: f64,
}

/// `SystemIndex` of `common.wgsl`.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Pod, Zeroable)]
pub struct SystemIndex {
    pub first: u32,
    pub count: u32,
    pub cell_first: u32,
    pub nx: u32,
    pub ny: u32,
    pub nz: u32,
    pub spheres: u32,
    pub running: u32,
}

/// `SystemDyn` of `common.wgsl`: what the step changes in the box.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq, Pod, Zeroable)]
pub struct SystemDyn {
    pub offset: f64,
    pub offset_base: f64,
    pub since_build: f64,
    pub slack: f64,
}

/// `Control` of `common.wgsl`.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Pod, Zeroable)]
pub struct Control {
    pub history_on: u32,
    pub record: u32,
    pub pad0: u32,
    pub pad1: u32,
}

/// Cells per axis of a system's cell list: as many as fit cells at least `range` wide
/// (`neighbor::CellList::build`).
pub fn cell_dims(lengths: [f64; 3], range: f64) -> [u32; 3] {
    lengths.map(|l| ((l / range).floor() as u32).max(1))
}

impl SystemReal {
    /// The constants of a checkpointed system with cell dims `dims`.
    pub fn of(c: &SimulationCheckpoint, dims: [u32; 3]) -> Self {
        let law = ContactLaw::from(&c.params);
        let p = &c.params;
        let [lx, ly, lz] = c.lengths;
        SystemReal {
            lx,
            ly,
            lz,
            inv_lx: 1.0 / lx,
            inv_ly: 1.0 / ly,
            inv_lz: 1.0 / lz,
            shear_rate: p.shear_rate,
            // The same expressions as LeesEdwardsBox::advance.
            shift_per_step: p.shear_rate * ly * p.dt,
            dgamma_abs: (p.shear_rate * p.dt).abs(),
            dt: p.dt,
            mass: c.mass,
            inv_mass: 1.0 / c.mass,
            k_n: law.k_n,
            c_n: law.c_n,
            k_t: law.k_t,
            c_t: law.c_t,
            mu: law.mu,
            skin: p.skin,
            range: c.range,
            cell_wx: lx / dims[0] as f64,
            cell_wy: ly / dims[1] as f64,
            cell_wz: lz / dims[2] as f64,
            volume: c.lengths.iter().product(),
            pad0: 0.0,
        }
    }
}

/// Reals as bytes of the given precision.
pub fn encode_reals(v: &[f64], p: Precision) -> Vec<u8> {
    match p {
        Precision::F64 => bytemuck::cast_slice(v).to_vec(),
        Precision::F32 => {
            let w: Vec<f32> = v.iter().map(|&x| x as f32).collect();
            bytemuck::cast_slice(&w).to_vec()
        }
    }
}

/// Bytes of the given precision as f64.
pub fn decode_reals(b: &[u8], p: Precision) -> Vec<f64> {
    match p {
        Precision::F64 => bytemuck::pod_collect_to_vec::<u8, f64>(b),
        Precision::F32 => bytemuck::pod_collect_to_vec::<u8, f32>(b)
            .into_iter()
            .map(f64::from)
            .collect(),
    }
}

/// The reals of a slice of Pod structs of f64 fields.
pub fn reals_of<T: Pod>(v: &[T]) -> &[f64] {
    bytemuck::cast_slice(v)
}
