//! The records of the step: named slots of the per-system `flags`, the per-particle and
//! per-system observation records, the per-particle row record `rown`, the per-pair outputs
//! `pout`, the rebuild kernels' `dispatch_args` (and the probe's records), each declared once
//! with [`slots!`]. The host indexes with the Rust constants (`flag::BAD`, `obs::KIN`, ...), the shaders with the WGSL
//! constants emitted from the same table (`FLAG_BAD`, `OBS_KIN`, ...).

/// How a slot of the observation record is reduced over a system's particles.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Reduce {
    /// The sum, in a fixed order.
    Sum,
    /// The maximum (of non-negative values).
    Max,
}

/// A run of `width` slots of a record.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Slot<X: 'static> {
    /// Name, without the table's prefix.
    pub name: &'static str,
    /// First slot.
    pub at: usize,
    /// Number of slots (9 for a row-major 3x3 tensor).
    pub width: usize,
    /// What it holds.
    pub doc: &'static str,
    /// What the table attaches to each slot (its reduction, its initial value).
    pub meta: X,
}

/// A record of named slots.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct SlotTable<X: 'static> {
    /// WGSL name of the record's length.
    pub len_name: &'static str,
    /// Prefix of the slots' WGSL names.
    pub prefix: &'static str,
    /// Slots per record.
    pub len: usize,
    /// The slots, in order.
    pub slots: &'static [Slot<X>],
    /// What the record holds.
    pub doc: &'static str,
}

impl<X: Copy> SlotTable<X> {
    /// WGSL constants: the record's length and each slot's first index.
    pub fn wgsl(&self) -> String {
        let mut s = format!("// {}\nconst {}: u32 = {}u;\n", self.doc.trim(), self.len_name, self.len);
        for slot in self.slots {
            s += &format!(
                "const {}{}: u32 = {}u; // {}\n",
                self.prefix,
                slot.name,
                slot.at,
                slot.doc.trim()
            );
        }
        s
    }

    /// The WGSL name of a slot.
    pub fn wgsl_name(&self, slot: &Slot<X>) -> String {
        format!("{}{}", self.prefix, slot.name)
    }

    /// One record with each slot set to `value(meta)`.
    pub fn record<T: Copy>(&self, value: impl Fn(X) -> T, fill: T) -> Vec<T> {
        let mut r = vec![fill; self.len];
        for s in self.slots {
            r[s.at..s.at + s.width].fill(value(s.meta));
        }
        r
    }
}

impl SlotTable<Reduce> {
    /// A WGSL function telling whether slot `c` is reduced by its maximum.
    pub fn wgsl_reduction(&self, function: &str) -> String {
        let tests: Vec<String> = self
            .slots
            .iter()
            .filter(|s| s.meta == Reduce::Max)
            .map(|s| {
                let name = self.wgsl_name(s);
                if s.width == 1 {
                    format!("c == {name}")
                } else {
                    format!("(c >= {name} && c < {name} + {}u)", s.width)
                }
            })
            .collect();
        let test = if tests.is_empty() { "false".to_string() } else { tests.join(" || ") };
        format!("fn {function}(c: u32) -> bool {{ return {test}; }}\n")
    }
}

/// Declares a module of slot constants and its [`SlotTable`]: each slot's index is the sum of
/// the widths before it.
macro_rules! slots {
    (
        $(#[doc = $doc:literal])*
        pub mod $m:ident: $meta:ty, $len_name:literal, $prefix:literal {
            $($(#[doc = $sdoc:literal])* $name:ident[$w:literal] = $x:expr),* $(,)?
        }
    ) => {
        $(#[doc = $doc])*
        pub mod $m {
            #[allow(unused_imports)]
            use super::*;
            slots!(@at 0usize; $($(#[doc = $sdoc])* $name[$w],)*);
            /// Slots per record.
            pub const LEN: usize = 0 $(+ $w)*;
            /// The table the shaders' constants are emitted from.
            pub const TABLE: SlotTable<$meta> = SlotTable {
                len_name: $len_name,
                prefix: $prefix,
                len: LEN,
                slots: &[$(Slot { name: stringify!($name), at: $name, width: $w, doc: concat!($($sdoc),*), meta: $x }),*],
                doc: concat!($($doc),*),
            };
        }
    };
    (@at $at:expr;) => {};
    (@at $at:expr; $(#[doc = $sdoc:literal])* $name:ident[$w:literal], $($rest:tt)*) => {
        $(#[doc = $sdoc])*
        pub const $name: usize = $at;
        slots!(@at $at + $w; $($rest)*);
    };
}

slots! {
    /// Slots of `flags`, per system (atomic u32), with their initial values.
    pub mod flag: u32, "FLAGS", "FLAG_" {
        /// f32 bits of the largest squared displacement (rounded up).
        MAX_E[1] = 0,
        /// 1 while this step rebuilds the list.
        REBUILD[1] = 0,
        /// Step of the first non-finite position, u32::MAX when none.
        BAD[1] = u32::MAX,
        /// Largest neighbour row length met beyond the capacity.
        OVERFLOW[1] = 0,
        /// Steps advanced on the device.
        STEPS[1] = 0,
        /// List builds on the device.
        BUILDS[1] = 0,
        /// Pairs listed from one side only (must stay 0).
        ASYM[1] = 0,
        /// f32: steps since the host wrote offset_base.
        BASE_STEPS[1] = 0,
    }
}

slots! {
    /// Slots of an observation record (`obs_part` per particle, `obs_sys` per system), with
    /// the reduction that takes one to the other. Tensors are row-major; pair quantities are
    /// counted by the pair's lower-index particle.
    pub mod obs: Reduce, "OBS", "OBS_" {
        /// Peculiar velocity dyad v' v'^T.
        KIN[9] = Reduce::Sum,
        /// Contact dyads d f^T of the pairs.
        CONTACT[9] = Reduce::Sum,
        /// Axis dyad u u^T.
        NEMATIC[9] = Reduce::Sum,
        /// Touching pairs.
        CONTACTS[1] = Reduce::Sum,
        /// Side contacts (each pair counts for both particles).
        SIDE[1] = Reduce::Sum,
        /// End contacts (each pair counts for both particles).
        END[1] = Reduce::Sum,
        /// Sliding contacts.
        SLIDING[1] = Reduce::Sum,
        /// 1 for a particle with fewer than 2 contacts.
        UNDER[1] = Reduce::Sum,
        /// Translational kinetic energy.
        E_TRANS[1] = Reduce::Sum,
        /// Its peculiar part.
        E_PEC[1] = Reduce::Sum,
        /// Rotational kinetic energy.
        E_ROT[1] = Reduce::Sum,
        /// Elastic energy of the normal springs.
        E_NORMAL[1] = Reduce::Sum,
        /// Elastic energy of the tangential springs.
        E_TANG[1] = Reduce::Sum,
        /// Deepest overlap over the smaller diameter of its pair.
        MAX_OVERLAP[1] = Reduce::Max,
        /// 1 when a position, velocity or angular momentum is not finite.
        BAD[1] = Reduce::Max,
        /// Normal dyads n n^T of the touching pairs.
        FABRIC[9] = Reduce::Sum,
    }
}

slots! {
    /// Slots of `rown`, per particle (u32).
    pub mod row: (), "ROW_SLOTS", "ROW_" {
        /// Length of the upper row.
        UP[1] = (),
        /// Length of the lower row.
        LO[1] = (),
        /// Cell of the particle at the last build.
        CELL[1] = (),
    }
}

slots! {
    /// Slots of `pout`, per upper-row slot (real): what a touching pair (i, j), i < j, gives
    /// its partner j, valid where its touching bit is set (i sums its own share over its row in
    /// `pair_forces`).
    pub mod pair_out: (), "PAIR_OUT", "POUT_" {
        /// Force on the owner i (j gets its opposite).
        FORCE[3] = (),
        /// Torque on j, a_j x (-f).
        TORQUE_J[3] = (),
    }
}

slots! {
    /// Slots of `dispatch_args` (u32), written by `decide`: the workgroups of the rebuild
    /// kernels, as `dispatch_workgroups_indirect` reads them (zero when no system rebuilds).
    pub mod args: (), "DISPATCH_ARGS", "ARGS_" {
        /// Per-particle rebuild kernels: workgroups per system (of the largest rebuilding one).
        PARTICLES_X[1] = (),
        /// Per-particle rebuild kernels: rebuilding systems.
        PARTICLES_Y[1] = (),
        /// Per-particle rebuild kernels: 1.
        PARTICLES_Z[1] = (),
        /// Per-system rebuild kernels: rebuilding systems.
        SYSTEMS_X[1] = (),
        /// Per-system rebuild kernels: 1.
        SYSTEMS_Y[1] = (),
        /// Per-system rebuild kernels: 1.
        SYSTEMS_Z[1] = (),
    }
}

slots! {
    /// Input of the probe kernel, per pair (real).
    pub mod probe_in: (), "PROBE_IN", "PROBE_IN_" {
        /// Branch vector r_i - r_j.
        BRANCH[3] = (),
        /// Relative velocity v_i - v_j.
        DV[3] = (),
        /// Axis of i.
        U_I[3] = (),
        /// Axis of j.
        U_J[3] = (),
        /// Angular velocity of i.
        W_I[3] = (),
        /// Angular velocity of j.
        W_J[3] = (),
        /// Half spine length of i.
        H_I[1] = (),
        /// Half spine length of j.
        H_J[1] = (),
        /// Radius of i.
        RAD_I[1] = (),
        /// Radius of j.
        RAD_J[1] = (),
        /// History spring before the step.
        XI[3] = (),
        /// Law: k_n.
        K_N[1] = (),
        /// Law: c_n.
        C_N[1] = (),
        /// Law: k_t.
        K_T[1] = (),
        /// Law: c_t.
        C_T[1] = (),
        /// Law: mu.
        MU[1] = (),
        /// Law: dt.
        DT[1] = (),
    }
}

slots! {
    /// Output of the probe kernel, per pair (real).
    pub mod probe_out: (), "PROBE_OUT", "PROBE_OUT_" {
        /// Spine parameter of the closest point on i.
        S[1] = (),
        /// Spine parameter of the closest point on j.
        T[1] = (),
        /// 1 when the pair touches.
        TOUCHING[1] = (),
        /// 1 when the Coulomb limit truncated the spring.
        SLIDING[1] = (),
        /// Overlap.
        OVERLAP[1] = (),
        /// Unit normal from j to i.
        NORMAL[3] = (),
        /// Lever arm of i.
        LEVER_I[3] = (),
        /// Normal force on i.
        F_N[3] = (),
        /// Tangential force on i.
        F_T[3] = (),
        /// History spring after the step.
        XI[3] = (),
        /// 1 when the branch vector passes the step's blow-up test (`is_finite3`).
        FINITE[1] = (),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn slots_follow_each_other() {
        // The slots the device wrote before the fabric keep their places.
        assert_eq!((obs::KIN, obs::CONTACT, obs::NEMATIC, obs::CONTACTS), (0, 9, 18, 27));
        assert_eq!((obs::E_TRANS, obs::MAX_OVERLAP, obs::BAD, obs::FABRIC), (32, 37, 38, 39));
        assert_eq!((obs::LEN, flag::LEN, row::LEN, pair_out::LEN, args::LEN), (48, 8, 3, 6, 6));
        assert_eq!((args::PARTICLES_X, args::SYSTEMS_X), (0, 3));
        assert_eq!((probe_in::LEN, probe_out::LEN), (31, 21));
        assert_eq!(flag::TABLE.record(|x| x, 0)[flag::BAD], u32::MAX);
        let f = obs::TABLE.wgsl_reduction("f");
        assert!(f.contains("c == OBS_MAX_OVERLAP || c == OBS_BAD"), "{f}");
        for t in [&row::TABLE, &pair_out::TABLE, &args::TABLE] {
            let mut at = 0;
            for s in t.slots {
                assert_eq!(s.at, at);
                at += s.width;
            }
            assert_eq!(at, t.len);
        }
    }
}
