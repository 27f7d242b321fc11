//! A touching pair as seen after a force evaluation: the input of contact observables.

use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

use super::force_law::{ContactForce, is_side_contact};

/// One contact, with `i < j`. Vectors are lab-frame; forces act on i (j receives the opposite).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Contact {
    /// Index of the first particle.
    pub i: u32,
    /// Index of the second particle.
    pub j: u32,
    /// Minimum-image branch vector `d_ij = r_i - r_j`.
    pub branch: Vector3<f64>,
    /// The force-law output.
    pub force: ContactForce,
    /// Tangential history spring `xi` after this step's update.
    pub history: Vector3<f64>,
    /// Whether the contact lies on i's cylindrical side (otherwise on a cap).
    pub side_i: bool,
    /// Whether the contact lies on j's cylindrical side.
    pub side_j: bool,
}

impl Contact {
    /// Torque on i.
    pub fn torque_i(&self) -> Vector3<f64> {
        self.force.torque_i()
    }

    /// Torque on j.
    pub fn torque_j(&self) -> Vector3<f64> {
        self.force.torque_j(&self.branch)
    }

    /// Builds the record of a touching pair with spine half-lengths `h_i`, `h_j`.
    #[inline]
    pub fn new(
        i: u32,
        j: u32,
        branch: Vector3<f64>,
        force: ContactForce,
        history: Vector3<f64>,
        h_i: f64,
        h_j: f64,
    ) -> Self {
        Contact {
            i,
            j,
            branch,
            force,
            history,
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
        vec(&|c| positions[c.i as usize] + c.force.lever_i),
        vec(&|c| c.force.normal),
        ContactColumn::Real(contacts.iter().map(|c| c.force.overlap).collect()),
        vec(&|c| c.force.f_n),
        vec(&|c| c.force.f_t),
        vec(&|c| c.history),
        vec(&|c| c.branch),
        ContactColumn::Flag(contacts.iter().map(|c| c.side_i).collect()),
        ContactColumn::Flag(contacts.iter().map(|c| c.side_j).collect()),
        ContactColumn::Flag(contacts.iter().map(|c| c.force.sliding).collect()),
    ]
}
