//! The pressure tensor and the stresses derived from it.
//!
//! `P = (1/V) [ sum_i m v'_i v'_i^T + sum_contacts d_ij f_ij^T ]` with the peculiar velocity
//! `v'_i = v_i - gd (y_i - Ly/2) e_x`, the minimum-image branch vector `d_ij = r_i - r_j` and
//! the force `f_ij` on i. Under the flow `v_x = gd y` the shear stress is `sigma = -P_xy > 0`.

use nalgebra::Matrix3;
use serde::{Deserialize, Serialize};

use crate::contact::Contact;
use crate::domain::LeesEdwardsBox;
use crate::state::ParticleState;

/// Kinetic and contact parts of the pressure tensor, in `k_n / D_s`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PressureTensor {
    /// `(1/V) sum_i m v'_i v'_i^T`.
    pub kinetic: Matrix3<f64>,
    /// `(1/V) sum_contacts d_ij f_ij^T`.
    pub contact: Matrix3<f64>,
}

impl PressureTensor {
    /// Kinetic plus contact parts.
    pub fn total(&self) -> Matrix3<f64> {
        self.kinetic + self.contact
    }
    /// Shear stress `sigma = -P_xy` of the total tensor.
    pub fn shear_stress(&self) -> f64 {
        -self.total()[(0, 1)]
    }
    /// Pressure `tr(P) / 3`.
    pub fn pressure(&self) -> f64 {
        self.total().trace() / 3.0
    }
    /// First normal-stress difference `N1 = sigma_xx - sigma_yy = P_yy - P_xx` (stress
    /// `sigma = -P`).
    pub fn first_normal_difference(&self) -> f64 {
        let t = self.total();
        t[(1, 1)] - t[(0, 0)]
    }
    /// Second normal-stress difference `N2 = sigma_yy - sigma_zz = P_zz - P_yy`.
    pub fn second_normal_difference(&self) -> f64 {
        let t = self.total();
        t[(2, 2)] - t[(1, 1)]
    }
}

/// Kinetic part `(1/V) sum_i m v'_i v'_i^T` with peculiar velocities.
pub fn kinetic_pressure_tensor(state: &ParticleState, bx: &LeesEdwardsBox) -> Matrix3<f64> {
    let mut p = Matrix3::zeros();
    for (r, v) in state.position.iter().zip(&state.velocity) {
        let mut vp = *v;
        vp.x -= bx.streaming_velocity(r.y);
        p += vp * vp.transpose();
    }
    p * (state.mass / bx.volume())
}

/// Contact part `(1/V) sum_contacts d_ij f_ij^T`.
pub fn contact_pressure_tensor(contacts: &[Contact], volume: f64) -> Matrix3<f64> {
    let mut p = Matrix3::zeros();
    for c in contacts {
        p += c.branch * c.force.force().transpose();
    }
    p / volume
}

/// Both parts of the pressure tensor.
pub fn pressure_tensor(
    state: &ParticleState,
    bx: &LeesEdwardsBox,
    contacts: &[Contact],
) -> PressureTensor {
    PressureTensor {
        kinetic: kinetic_pressure_tensor(state, bx),
        contact: contact_pressure_tensor(contacts, bx.volume()),
    }
}
