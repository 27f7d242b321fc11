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
