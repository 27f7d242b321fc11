//! A touching pair as seen after a force evaluation: the input of contact observables.

use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

use super::force_law::{
    ContactForce, is_side_contact, lever_j_of, normal_force_vector, torque_i_of, torque_j_of,
};

/// One contact, with `i < j`. Vectors are lab-frame; forces act on i (j receives the opposite).
///
/// The record keeps what the observables and the contact table read, each once: 152 bytes
/// (the normal force as its magnitude along the normal, the law's spine parameters reduced
/// to the side flags, the three flags in one word). Lengths in `D_s`, forces in `k_n D_s`.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Contact {
    /// Index of the first particle.
    pub i: u32,
    /// Index of the second particle.
    pub j: u32,
    /// Minimum-image branch vector `d_ij = r_i - r_j`.
    pub branch: Vector3<f64>,
    /// Unit normal from j to i.
    pub normal: Vector3<f64>,
    /// Lever arm `a_i = c - r_i` (the contact point relative to i's centre); j's is
    /// `a_j = a_i + d_ij` ([`Contact::lever_j`]).
    pub lever_i: Vector3<f64>,
    /// Tangential force on i.
    pub f_t: Vector3<f64>,
    /// Tangential history spring `xi` after this step's update.
    pub history: Vector3<f64>,
    /// Overlap `delta > 0`.
    pub overlap: f64,
    /// Normal force on i along `normal` ([`ContactForce::normal_force`]); the vector is
    /// [`Contact::f_n`].
    pub normal_force: f64,
    /// Whether the Coulomb limit truncated the spring this step.
    pub sliding: bool,
    /// Whether the contact lies on i's cylindrical side (otherwise on a cap).
    pub side_i: bool,
    /// Whether the contact lies on j's cylindrical side.
    pub side_j: bool,
}

impl Contact {
    /// Normal force on i, `normal_force n`: the bits of the vector the law added.
    #[inline]
    pub fn f_n(&self) -> Vector3<f64> {
        normal_force_vector(&self.normal, self.normal_force)
    }

    /// Total force on i, `f_n + f_t`.
    #[inline]
    pub fn force(&self) -> Vector3<f64> {
        self.f_n() + self.f_t
    }

    /// Lever arm `a_j = a_i + d_ij` of j's minimum image.
    #[inline]
    pub fn lever_j(&self) -> Vector3<f64> {
        lever_j_of(&self.lever_i, &self.branch)
    }

    /// Torque on i, `a_i x f` (as the law's [`ContactForce::torque_i`]).
    pub fn torque_i(&self) -> Vector3<f64> {
        torque_i_of(&self.lever_i, &self.force())
    }

    /// Torque on j, `a_j x (-f)` (as the law's [`ContactForce::torque_j`]).
    pub fn torque_j(&self) -> Vector3<f64> {
        torque_j_of(&self.lever_j(), &self.force())
    }

    /// The same contact seen from j: the particles exchanged and every quantity of i's side
    /// turned to j's (the branch `d_ji = -d_ij`, the normal from i to j, the forces on j, the
    /// spring `-xi`, j's lever arm), so that forces and torques on each particle are unchanged
    /// (the normal force's magnitude stays: it is along the normal).
    pub fn swapped(&self) -> Contact {
        Contact {
            i: self.j,
            j: self.i,
            branch: -self.branch,
            normal: -self.normal,
            lever_i: self.lever_j(),
            f_t: -self.f_t,
            history: -self.history,
            overlap: self.overlap,
            normal_force: self.normal_force,
            sliding: self.sliding,
            side_i: self.side_j,
            side_j: self.side_i,
        }
    }

    /// Builds the record of a touching pair from the law's output, with spine half-lengths
    /// `h_i`, `h_j` (for the side flags).
    #[inline]
    pub fn new(
        i: u32,
        j: u32,
        branch: Vector3<f64>,
        force: &ContactForce,
        history: Vector3<f64>,
        h_i: f64,
        h_j: f64,
    ) -> Self {
        Contact {
            i,
            j,
            branch,
            normal: force.normal,
            lever_i: force.lever_i,
            f_t: force.f_t,
            history,
            overlap: force.overlap,
            normal_force: force.normal_force,
            sliding: force.sliding,
            side_i: is_side_contact(force.s_i, h_i),
            side_j: is_side_contact(force.s_j, h_j),
        }
    }
}

/// The per-contact quantities of a contact network, in the order of [`contact_columns`]: the
/// names of `Simulation.contacts()` in Python and of the run file's contact table, each with
/// its unit and meaning.
pub const CONTACT_FIELDS: [crate::protocol::Quantity; 12] = {
    use crate::protocol::Quantity as Q;
    [
        Q::new("i", "1", "index of the first particle (i < j)"),
        Q::new("j", "1", "index of the second particle"),
        Q::new("point", "D_s", "contact point r_i + a_i: i's centre in the box plus its lever arm (may lie outside the box)"),
        Q::new("normal", "1", "unit normal from j to i"),
        Q::new("overlap", "D_s", "overlap delta > 0"),
        Q::new("normal_force", "k_n D_s", "normal force on i (j receives the opposite)"),
        Q::new("tangential_force", "k_n D_s", "tangential (friction) force on i"),
        Q::new("history", "D_s", "tangential history spring xi after the step's update (as stored, for a state re-evaluated without a step: Simulation::current_contacts)"),
        Q::new("branch", "D_s", "minimum-image branch vector r_i - r_j' (Lees-Edwards images included)"),
        Q::new("side_i", "1", "1: the contact lies on i's cylindrical side, 0: on a cap"),
        Q::new("side_j", "1", "1: the contact lies on j's cylindrical side, 0: on a cap"),
        Q::new("sliding", "1", "1: the Coulomb limit truncated the spring this step"),
    ]
};

/// One column of a table of contacts ([`contact_columns`]).
#[derive(Debug, Clone, PartialEq)]
pub enum ContactColumn {
    /// Particle indices.
    Index(Vec<u32>),
    /// A number per contact.
    Real(Vec<f64>),
    /// A vector per contact.
    Vector(Vec<[f64; 3]>),
    /// A yes/no per contact.
    Flag(Vec<bool>),
}

impl ContactColumn {
    /// Rows.
    pub fn len(&self) -> usize {
        match self {
            ContactColumn::Index(v) => v.len(),
            ContactColumn::Real(v) => v.len(),
            ContactColumn::Vector(v) => v.len(),
            ContactColumn::Flag(v) => v.len(),
        }
    }

    /// Whether there is no row.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
}

/// The contacts as the columns of [`CONTACT_FIELDS`], in its order; `positions` are the
/// particles' positions in the box (for the contact points).
pub fn contact_columns(contacts: &[Contact], positions: &[Vector3<f64>]) -> [ContactColumn; 12] {
    let vec = |f: &dyn Fn(&Contact) -> Vector3<f64>| {
        ContactColumn::Vector(contacts.iter().map(|c| f(c).into()).collect())
    };
    [
        ContactColumn::Index(contacts.iter().map(|c| c.i).collect()),
        ContactColumn::Index(contacts.iter().map(|c| c.j).collect()),
        vec(&|c| positions[c.i as usize] + c.lever_i),
        vec(&|c| c.normal),
        ContactColumn::Real(contacts.iter().map(|c| c.overlap).collect()),
        vec(&|c| c.f_n()),
        vec(&|c| c.f_t),
        vec(&|c| c.history),
        vec(&|c| c.branch),
        ContactColumn::Flag(contacts.iter().map(|c| c.side_i).collect()),
        ContactColumn::Flag(contacts.iter().map(|c| c.side_j).collect()),
        ContactColumn::Flag(contacts.iter().map(|c| c.sliding).collect()),
    ]
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::contact::{ContactLaw, PairKinematics, contact_force};
    use crate::params::SimParams;

    /// A frictional pair of spherocylinders with crossed axes, spinning and sliding.
    fn pair() -> PairKinematics {
        PairKinematics {
            branch: Vector3::new(0.31, 0.92, -0.17),
            dv: Vector3::new(0.02, -0.011, 0.007),
            u_i: Vector3::new(1.0, 0.2, 0.1).normalize(),
            u_j: Vector3::new(-0.3, 0.1, 1.0).normalize(),
            h_i: 0.5,
            h_j: 0.7,
            rad_i: 0.5,
            rad_j: 0.7,
            w_i: Vector3::new(0.01, 0.0, -0.02),
            w_j: Vector3::new(0.0, 0.03, 0.01),
        }
    }

    /// The record's size is what `Simulation::memory_parts` and docs/performance.md count.
    #[test]
    fn a_contact_record_is_152_bytes() {
        assert_eq!(std::mem::size_of::<Contact>(), 152);
    }

    #[test]
    fn a_swapped_contact_is_the_law_seen_from_j() {
        let law = ContactLaw::from(&SimParams { mu: 1.0, ..SimParams::default() });
        let k = pair();
        let xi0 = Vector3::new(1e-3, -2e-3, 5e-4);
        let mut xi = xi0;
        let f = contact_force(&k, &law, &mut xi).expect("the pair overlaps");
        let c = Contact::new(3, 8, k.branch, &f, xi, k.h_i, k.h_j);
        // The law evaluated with the roles exchanged, from the negated spring.
        let back = PairKinematics {
            branch: -k.branch,
            dv: -k.dv,
            u_i: k.u_j,
            u_j: k.u_i,
            h_i: k.h_j,
            h_j: k.h_i,
            rad_i: k.rad_j,
            rad_j: k.rad_i,
            w_i: k.w_j,
            w_j: k.w_i,
        };
        let mut xj = -xi0;
        let g = contact_force(&back, &law, &mut xj).unwrap();
        let want = Contact::new(8, 3, back.branch, &g, xj, k.h_j, k.h_i);
        let got = c.swapped();
        assert_eq!((got.i, got.j, got.side_i, got.side_j), (want.i, want.j, want.side_i, want.side_j));
        let close = |a: Vector3<f64>, b: Vector3<f64>, what: &str| {
            assert!((a - b).norm() <= 1e-12 * (1.0 + b.norm()), "{what}: {a} vs {b}");
        };
        close(got.branch, want.branch, "branch");
        close(got.history, want.history, "history");
        close(got.normal, want.normal, "normal");
        close(got.f_n(), want.f_n(), "f_n");
        close(got.f_t, want.f_t, "f_t");
        close(got.lever_i, want.lever_i, "lever");
        close(got.torque_i(), c.torque_j(), "torque on the new i");
        close(got.torque_j(), c.torque_i(), "torque on the new j");
        assert!((got.overlap - want.overlap).abs() <= 1e-12 && got.sliding == want.sliding);
        assert!(f.f_t.norm() > 0.0, "the test exercises the spring");
    }
}
