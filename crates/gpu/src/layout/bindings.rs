//! The buffers the shaders bind, each declared once (with [`bindings!`]): its binding (its
//! place in the list), WGSL name, element type, access and length. The host creates, binds and
//! reads buffers by these enums; the shaders' `var` declarations are emitted from them.

use spherocyl_core::protocol::BETA_BINS;

use super::slots::{args, flag, obs, pair_out, probe_in, probe_out, row};
use super::structs::{Control, HostStruct, StructDef, SystemDyn, SystemIndex, SystemReal};
use crate::context::Precision;

/// Element type of a bound array (or the type of a uniform).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Ty {
    /// `real`.
    Real,
    /// `u32`.
    U32,
    /// `atomic<u32>`.
    AtomicU32,
    /// `vec4<real>`.
    Vec4Real,
    /// `vec4<i32>`.
    Vec4I32,
    /// A host struct.
    Struct(StructDef),
}

impl Ty {
    /// WGSL spelling.
    pub fn wgsl(&self) -> &'static str {
        match self {
            Ty::Real => "real",
            Ty::U32 => "u32",
            Ty::AtomicU32 => "atomic<u32>",
            Ty::Vec4Real => "vec4<real>",
            Ty::Vec4I32 => "vec4<i32>",
            Ty::Struct(s) => s.name,
        }
    }

    /// Bytes of one element on the device.
    pub fn bytes(&self, p: Precision) -> u64 {
        (match self {
            Ty::Real => p.bytes(),
            Ty::U32 | Ty::AtomicU32 => 4,
            Ty::Vec4Real => 4 * p.bytes(),
            Ty::Vec4I32 => 16,
            Ty::Struct(s) => s.device_bytes(p),
        }) as u64
    }
}

/// How the shaders may use a binding.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Access {
    /// `var<storage, read>`.
    Read,
    /// `var<storage, read_write>`.
    ReadWrite,
    /// `var<uniform>`.
    Uniform,
}

/// One binding.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct BindingDef {
    /// Bind group.
    pub group: u32,
    /// Binding within the group.
    pub binding: u32,
    /// WGSL name.
    pub name: &'static str,
    /// Element type.
    pub ty: Ty,
    /// Access.
    pub access: Access,
    /// What it holds.
    pub doc: &'static str,
    /// For a part of a split buffer, which (its variable is `name_part`).
    pub part: Option<u32>,
}

impl BindingDef {
    /// The name of its WGSL variable.
    pub fn var_name(&self) -> String {
        match self.part {
            None => self.name.to_string(),
            Some(k) => format!("{}_{k}", self.name),
        }
    }

    /// The WGSL declaration.
    pub fn wgsl(&self) -> String {
        let (g, b, ty) = (self.group, self.binding, self.ty.wgsl());
        let name = self.var_name();
        let decl = match self.access {
            Access::Read => format!("var<storage, read> {name}: array<{ty}>"),
            Access::ReadWrite => format!("var<storage, read_write> {name}: array<{ty}>"),
            Access::Uniform => format!("var<uniform> {name}: {ty}"),
        };
        format!("// {}\n@group({g}) @binding({b}) {decl};\n", self.doc.trim())
    }

    /// Whether the shaders only read it.
    pub fn read_only(&self) -> bool {
        self.access == Access::Read
    }
}

/// How many elements of each step buffer an ensemble needs.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Extent {
    /// Particles of all systems.
    pub particles: u64,
    /// Systems.
    pub systems: u64,
    /// Cells of all systems.
    pub cells: u64,
    /// Slots of an upper row.
    pub ku: u64,
    /// Slots of a lower row.
    pub kl: u64,
    /// Particles of the largest system (the per-particle grids are this wide per system).
    pub largest: u64,
}

impl Extent {
    /// Words of touching bits per particle (one bit per upper slot).
    pub fn touch_words(&self) -> u64 {
        self.ku.div_ceil(32).max(1)
    }
}

/// Declares an enum of the bindings of one bind group, numbered in order, with their
/// definitions and lengths.
macro_rules! bindings {
    (
        $(#[doc = $doc:literal])*
        pub enum $e:ident in group $g:literal, sized by $x:ident: $ext:ty {
            $($(#[doc = $bdoc:literal])* $v:ident = $name:literal: $access:ident $ty:expr, $len:expr;)*
        }
    ) => {
        $(#[doc = $doc])*
        #[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
        pub enum $e {
            $($(#[doc = $bdoc])* $v,)*
        }

        impl $e {
            /// Every binding, in binding order.
            pub const ALL: &[$e] = &[$($e::$v),*];

            /// Its definition.
            pub const fn def(self) -> BindingDef {
                match self {
                    $($e::$v => BindingDef {
                        group: $g,
                        binding: self as u32,
                        name: $name,
                        ty: $ty,
                        access: Access::$access,
                        doc: concat!($($bdoc),*),
                        part: None,
                    },)*
                }
            }

            /// Its length in elements.
            pub fn elements(self, $x: &$ext) -> u64 {
                match self {
                    $($e::$v => $len,)*
                }
            }

            /// Its length in bytes.
            pub fn bytes(self, $x: &$ext, p: Precision) -> u64 {
                self.elements($x) * self.def().ty.bytes(p)
            }
        }
    };
}

bindings! {
    /// The storage buffers of the step (each kernel binds those it uses). Per-particle vectors
    /// are vec4 with the last lane unused, except `quat`, which holds a quaternion as
    /// (x, y, z, w) = (imaginary part, scalar part), as nalgebra stores it. Rows are slot-major:
    /// slot k of particle i is entry k * particles + i (times the record's length).
    pub enum Buf in group 0, sized by e: Extent {
        /// Per-system constants.
        Sys = "sys": Read Ty::Struct(SystemReal::DEF), e.systems;
        /// Per-system indices.
        SysI = "sysi": Read Ty::Struct(SystemIndex::DEF), e.systems;
        /// Per-system Lees-Edwards state.
        DynR = "dynr": ReadWrite Ty::Struct(SystemDyn::DEF), e.systems;
        /// FLAGS slots per system.
        Flags = "flags": ReadWrite Ty::AtomicU32, flag::LEN as u64 * e.systems;
        /// (h = L/2, radius = D/2, 1/I_par, 1/I_perp).
        Shape = "shape": Read Ty::Vec4Real, e.particles;
        /// Positions.
        Pos = "pos": ReadWrite Ty::Vec4Real, e.particles;
        /// Velocities.
        Vel = "vel": ReadWrite Ty::Vec4Real, e.particles;
        /// Angular momenta (space frame).
        AngM = "angm": ReadWrite Ty::Vec4Real, e.particles;
        /// Angular velocities.
        AngV = "angv": ReadWrite Ty::Vec4Real, e.particles;
        /// Orientations.
        Quat = "quat": ReadWrite Ty::Vec4Real, e.particles;
        /// Spine axes.
        Axis = "axis": ReadWrite Ty::Vec4Real, e.particles;
        /// Forces; from `pair_forces` to the sum, each particle's share of its upper row.
        Force = "force": ReadWrite Ty::Vec4Real, e.particles;
        /// Torques; from `pair_forces` to the sum, each particle's share of its upper row.
        Torque = "torque": ReadWrite Ty::Vec4Real, e.particles;
        /// Peculiar displacements since the last list build.
        Disp = "disp": ReadWrite Ty::Vec4Real, e.particles;
        /// Axes at the last list build.
        RefAx = "refax": ReadWrite Ty::Vec4Real, e.particles;
        /// Box crossings.
        Image = "image": ReadWrite Ty::Vec4I32, e.particles;
        /// Row lengths and the cell of each particle: ROW_SLOTS per particle.
        RowN = "rown": ReadWrite Ty::U32, row::LEN as u64 * e.particles;
        /// Upper rows: partners j > i of particle i, sorted, KU slots per particle.
        UpJ = "up_j": ReadWrite Ty::U32, e.particles * e.ku;
        /// Tangential history xi of each upper slot (3 reals).
        Hist = "hist": ReadWrite Ty::Real, 3 * e.particles * e.ku;
        /// What each touching upper slot gives the partner: PAIR_OUT reals.
        POut = "pout": ReadWrite Ty::Real, pair_out::LEN as u64 * e.particles * e.ku;
        /// Touching bits of the upper slots: bit k % 32 of word k / 32 (TOUCH_WORDS per particle).
        Touch = "touch": ReadWrite Ty::U32, e.touch_words() * e.particles;
        /// Lower rows: for each partner j < i, sorted, the upper slot of pair (j, i); KL per particle.
        LoRef = "lo_ref": ReadWrite Ty::U32, e.particles * e.kl;
        /// Cell list by counting sort: the count of each cell.
        CellCount = "cell_count": ReadWrite Ty::AtomicU32, e.cells;
        /// The first item of each cell (and one past the last).
        CellStart = "cell_start": ReadWrite Ty::U32, e.cells + 1;
        /// The particles, by cell.
        CellItems = "cell_items": ReadWrite Ty::U32, e.particles;
        /// Observation records: OBS values per particle.
        ObsPart = "obs_part": ReadWrite Ty::Real, obs::LEN as u64 * e.particles;
        /// Observation records reduced to OBS per system.
        ObsSys = "obs_sys": ReadWrite Ty::Real, obs::LEN as u64 * e.systems;
        /// P(beta_xy) counts, BETA_BINS per system.
        Beta = "beta": ReadWrite Ty::AtomicU32, BETA_BINS as u64 * e.systems;
        /// The workgroups of the rebuild kernels (DISPATCH_ARGS; also an indirect buffer).
        DispatchArgs = "dispatch_args": ReadWrite Ty::U32, args::LEN as u64;
        /// The systems that rebuild their list this step, in `dispatch_args`' count.
        RebuildList = "rebuild_list": ReadWrite Ty::U32, e.systems;
    }
}

bindings! {
    /// The uniform of the step, one of three bind groups chosen per step.
    pub enum Ctl in group 1, sized by _e: () {
        /// What this step's kernels are told.
        Control = "ctl": Uniform Ty::Struct(Control::DEF), 1;
    }
}

bindings! {
    /// The buffers of the pair probe.
    pub enum ProbeBuf in group 0, sized by pairs: u64 {
        /// PROBE_IN reals per pair.
        In = "probe_in": Read Ty::Real, probe_in::LEN as u64 * pairs;
        /// PROBE_OUT reals per pair.
        Out = "probe_out": ReadWrite Ty::Real, probe_out::LEN as u64 * pairs;
    }
}

/// Storage buffers of the step, each in one part (a kernel binds those it uses, every part of
/// a split one: [`super::BufferPlan::kernel_bindings`]).
pub const STEP_STORAGE_BUFFERS: u32 = Buf::ALL.len() as u32;

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bindings_are_numbered_in_order() {
        for (k, b) in Buf::ALL.iter().enumerate() {
            assert_eq!(b.def().binding, k as u32);
            assert_eq!(b.def().group, 0);
        }
        assert_eq!(Ctl::Control.def().group, 1);
        assert_eq!(
            Buf::Sys.def().wgsl().lines().last(),
            Some("@group(0) @binding(0) var<storage, read> sys: array<System>;")
        );
        let e = Extent { particles: 10, systems: 2, cells: 300, ku: 40, kl: 40, largest: 6 };
        assert_eq!(Buf::POut.bytes(&e, Precision::F64), 10 * 40 * 6 * 8);
        assert_eq!(Buf::Sys.bytes(&e, Precision::F32), 2 * 24 * 4);
        assert_eq!(Buf::Touch.elements(&e), 2 * 10);
    }
}
