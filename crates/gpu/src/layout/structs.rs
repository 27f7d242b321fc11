//! Host structs with the layouts of the shaders' structs, each declared once (with
//! [`host_struct!`]) as a `#[repr(C)]` Pod type and the field list its WGSL declaration is
//! emitted from.
//!
//! Real-valued structs are kept in f64 on the host and written to the device in the ensemble's
//! precision ([`super::encode_reals`]): every field is a `real`, so the WGSL layout is the
//! plain sequence of fields in either precision.

use bytemuck::{Pod, Zeroable};
use spherocyl_core::{ContactLaw, SimulationCheckpoint};

use crate::context::Precision;

/// The scalar type of every field of a host struct.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Scalar {
    /// `real` in WGSL (f64 or f32), f64 on the host.
    Real,
    /// `u32` on both sides.
    U32,
}

impl Scalar {
    /// WGSL spelling.
    pub fn wgsl(self) -> &'static str {
        match self {
            Scalar::Real => "real",
            Scalar::U32 => "u32",
        }
    }

    /// Bytes of one field on the device.
    pub fn device_bytes(self, p: Precision) -> usize {
        match self {
            Scalar::Real => p.bytes(),
            Scalar::U32 => 4,
        }
    }

    /// Bytes of one field on the host.
    pub fn host_bytes(self) -> usize {
        match self {
            Scalar::Real => std::mem::size_of::<f64>(),
            Scalar::U32 => std::mem::size_of::<u32>(),
        }
    }
}

/// The WGSL side of a host struct: its name, scalar type and fields in order.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct StructDef {
    /// WGSL name.
    pub name: &'static str,
    /// Every field's type.
    pub scalar: Scalar,
    /// Field names, in memory order.
    pub fields: &'static [&'static str],
    /// What the struct holds.
    pub doc: &'static str,
}

impl StructDef {
    /// Bytes of one struct on the device.
    pub fn device_bytes(&self, p: Precision) -> usize {
        self.fields.len() * self.scalar.device_bytes(p)
    }

    /// The WGSL declaration.
    pub fn wgsl(&self) -> String {
        let ty = self.scalar.wgsl();
        let fields: Vec<String> = self.fields.iter().map(|f| format!("    {f}: {ty},\n")).collect();
        format!("// {}\nstruct {} {{\n{}}}\n", self.doc.trim(), self.name, fields.concat())
    }
}

/// A Pod host struct declared with [`host_struct!`].
pub trait HostStruct: Pod {
    /// Its WGSL definition.
    const DEF: StructDef;
}

/// Declares a `#[repr(C)]` host struct whose fields are all of one scalar type, and its WGSL
/// definition from the same field list.
macro_rules! host_struct {
    (
        $(#[doc = $doc:literal])*
        #[derive($($derive:ident),*)]
        pub struct $name:ident as $wgsl:literal of $scalar:ident($ty:ty) {
            $($(#[doc = $fdoc:literal])* $field:ident),* $(,)?
        }
    ) => {
        $(#[doc = $doc])*
        #[repr(C)]
        #[derive($($derive),*)]
        pub struct $name {
            $($(#[doc = $fdoc])* pub $field: $ty,)*
        }

        impl HostStruct for $name {
            const DEF: StructDef = StructDef {
                name: $wgsl,
                scalar: Scalar::$scalar,
                fields: &[$(stringify!($field)),*],
                doc: concat!($($doc),*),
            };
        }
    };
}

host_struct! {
    /// The constants of one system (`System` in WGSL).
    #[derive(Debug, Clone, Copy, Default, PartialEq, Pod, Zeroable)]
    pub struct SystemReal as "System" of Real(f64) {
        /// Box length along x (flow).
        lx,
        /// Box length along y (gradient).
        ly,
        /// Box length along z (vorticity).
        lz,
        /// 1 / lx.
        inv_lx,
        /// 1 / ly.
        inv_ly,
        /// 1 / lz.
        inv_lz,
        /// Shear rate gd.
        shear_rate,
        /// The offset increment gd Ly dt of one step.
        shift_per_step,
        /// |gd| dt.
        dgamma_abs,
        /// Time step.
        dt,
        /// Particle mass m.
        mass,
        /// 1/m.
        inv_mass,
        /// Normal stiffness (`contact::ContactLaw`).
        k_n,
        /// Normal damping.
        c_n,
        /// Tangential stiffness.
        k_t,
        /// Tangential damping.
        c_t,
        /// Friction coefficient.
        mu,
        /// Verlet skin.
        skin,
        /// Interaction range 2 h_max + 2 r_max + skin.
        range,
        /// Cell width along x.
        cell_wx,
        /// Cell width along y.
        cell_wy,
        /// Cell width along z.
        cell_wz,
        /// Box volume.
        volume,
        /// Unused.
        pad0,
    }
}

host_struct! {
    /// The indices of one system (`SystemIndex` in WGSL).
    #[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Pod, Zeroable)]
    pub struct SystemIndex as "SystemIndex" of U32(u32) {
        /// Its first particle.
        first,
        /// Its particles.
        count,
        /// Its first cell.
        cell_first,
        /// Cells along x.
        nx,
        /// Cells along y.
        ny,
        /// Cells along z.
        nz,
        /// 1 when every spine of the system has zero length (AR = 0).
        spheres,
        /// 0 for a system that no longer advances (its run is over).
        running,
    }
}

host_struct! {
    /// The Lees-Edwards state of one system that the step changes (`SystemDyn` in WGSL): the
    /// offset; in f32, the exact offset at the start of the submission (written by the host,
    /// which keeps the offset in f64); the strain path since the last list build (the rebuild
    /// criterion's affine term: a difference of two absolute strain paths would stop growing
    /// in f32); the scaling slack.
    #[derive(Debug, Clone, Copy, Default, PartialEq, Pod, Zeroable)]
    pub struct SystemDyn as "SystemDyn" of Real(f64) {
        /// Lees-Edwards offset.
        offset,
        /// f32: the host's exact offset at the start of the submission.
        offset_base,
        /// Strain path since the last list build.
        since_build,
        /// Scaling slack of the list criterion.
        slack,
        /// Whole turns of the offset (`LeesEdwardsBox::turns`, a whole number).
        turns,
        /// f32: the host's turns at the start of the submission.
        turns_base,
    }
}

host_struct! {
    /// What one step's kernels are told (`Control` in WGSL, a uniform).
    #[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Pod, Zeroable)]
    pub struct Control as "Control" of U32(u32) {
        /// 1: the history spring integrates v_t dt; 0: set-up evaluation (law dt = 0).
        history_on,
        /// 1: this step's evaluation fills the observation records.
        record,
        /// Unused (a uniform is a multiple of 16 bytes).
        pad0,
        /// Unused.
        pad1,
    }
}

/// Every host struct, in the order the prelude declares them.
pub const STRUCTS: [StructDef; 4] = [SystemReal::DEF, SystemIndex::DEF, SystemDyn::DEF, Control::DEF];

/// Position of the real field at `byte_offset` of a real-valued host struct (all f64), which
/// is its position on the device in either precision.
pub const fn real_field(byte_offset: usize) -> usize {
    byte_offset / std::mem::size_of::<f64>()
}

/// Cells per axis of the cell list of a system of `n` particles: the core's grid
/// ([`spherocyl_core::neighbor::cell_dims`]: cells at least `range` wide, at most `2 n + 64`
/// of them, so a dilute box gets wider cells instead of a grid far larger than its particles).
pub fn cell_dims(lengths: [f64; 3], range: f64, n: usize) -> [u32; 3] {
    spherocyl_core::neighbor::cell_dims(lengths, range, n).map(|d| d as u32)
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

#[cfg(test)]
mod tests {
    use super::*;

    fn matches<T: HostStruct>() {
        let d = T::DEF;
        assert_eq!(
            std::mem::size_of::<T>(),
            d.fields.len() * d.scalar.host_bytes(),
            "{}: the Rust struct and its field list differ",
            d.name
        );
        for p in [Precision::F64, Precision::F32] {
            assert_eq!(d.device_bytes(p) % d.scalar.device_bytes(p), 0);
        }
    }

    #[test]
    fn every_host_struct_is_its_field_list() {
        matches::<SystemReal>();
        matches::<SystemIndex>();
        matches::<SystemDyn>();
        matches::<Control>();
        // A uniform is a multiple of 16 bytes.
        assert_eq!(Control::DEF.device_bytes(Precision::F32) % 16, 0);
        assert_eq!(real_field(std::mem::offset_of!(SystemDyn, offset_base)), 1);
        assert_eq!(SystemReal::DEF.fields[22], "volume");
    }
}
