//! The device layout, declared once in Rust: the host structs ([`structs`]), the records and
//! their slots ([`slots`]) and the bindings ([`bindings`]). The host builds, binds and reads
//! its buffers through these definitions, and the shaders' prelude declares the same
//! structs, constants and `var`s from them ([`step_declarations`], [`probe_declarations`]):
//! the hand-written shaders only use the names.

pub mod bindings;
pub mod plan;
pub mod slots;
pub mod structs;

pub use bindings::{Access, BindingDef, Buf, Ctl, Extent, ProbeBuf, STEP_STORAGE_BUFFERS, Ty};
pub use plan::{BufferPlan, DeviceLimits, Parts};
pub use slots::{Reduce, Slot, SlotTable, args, flag, obs, pair_out, probe_in, probe_out, row};
pub use structs::{
    Control, HostStruct, STRUCTS, Scalar, StructDef, SystemDyn, SystemIndex, SystemReal, cell_dims, real_field,
};

use crate::context::Precision;

/// An empty slot of a lower row (`lo_ref`), `NO_SLOT` in WGSL.
pub const NO_SLOT: u32 = u32::MAX;

/// Name of the WGSL function that tells the observation slots reduced by their maximum.
pub const OBS_REDUCED_BY_MAX: &str = "obs_reduced_by_max";

/// WGSL declarations of the step module laid out as `plan` says: the host structs, the slot
/// constants, the bindings and the accessors of the splittable buffers.
pub fn step_declarations(plan: &BufferPlan) -> String {
    let mut s = String::new();
    s += &format!("const NO_SLOT: u32 = {NO_SLOT:#x}u;\n");
    for d in STRUCTS {
        s += &d.wgsl();
    }
    s += &flag::TABLE.wgsl();
    s += &obs::TABLE.wgsl();
    s += &obs::TABLE.wgsl_reduction(OBS_REDUCED_BY_MAX);
    s += &row::TABLE.wgsl();
    s += &pair_out::TABLE.wgsl();
    s += &args::TABLE.wgsl();
    s += &plan.wgsl();
    s += &Ctl::Control.def().wgsl();
    s
}

/// WGSL declarations of the probe module: its records and bindings.
pub fn probe_declarations() -> String {
    let mut s = probe_in::TABLE.wgsl() + &probe_out::TABLE.wgsl();
    for b in ProbeBuf::ALL {
        s += &b.def().wgsl();
    }
    s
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
pub fn reals_of<T: bytemuck::Pod>(v: &[T]) -> &[f64] {
    bytemuck::cast_slice(v)
}
