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

impl PressureTensor {
    /// Both parts from their sums: `velocity_dyads = sum_i v'_i v'_i^T` over the particles (of
    /// equal mass `mass`) and `contact_dyads = sum_contacts d_ij f_ij^T`, in a box of volume
    /// `volume`. Every path (the CPU's sums and the GPU's reductions) ends here.
    pub fn from_sums(
        velocity_dyads: &Matrix3<f64>,
        contact_dyads: &Matrix3<f64>,
        mass: f64,
        volume: f64,
    ) -> PressureTensor {
        PressureTensor {
            kinetic: velocity_dyads * (mass / volume),
            contact: contact_dyads / volume,
        }
    }
}

/// Bagnold viscosity `eta_B = sigma / gd^2`, in `m / D_s` (the stress of inertial flow of
/// hard particles scales as `gd^2`).
pub fn bagnold_viscosity(shear_stress: f64, shear_rate: f64) -> f64 {
    shear_stress / shear_rate.powi(2)
}

/// `sum_i v'_i v'_i^T` with peculiar velocities.
fn velocity_dyads(state: &ParticleState, bx: &LeesEdwardsBox) -> Matrix3<f64> {
    let mut p = Matrix3::zeros();
    for (r, v) in state.position.iter().zip(&state.velocity) {
        let mut vp = *v;
        vp.x -= bx.streaming_velocity(r.y);
        p += vp * vp.transpose();
    }
    p
}

/// `sum_contacts d_ij f_ij^T`.
fn contact_dyads(contacts: &[Contact]) -> Matrix3<f64> {
    let mut p = Matrix3::zeros();
    for c in contacts {
        p += c.branch * c.force().transpose();
    }
    p
}

/// Kinetic part `(1/V) sum_i m v'_i v'_i^T` with peculiar velocities.
pub fn kinetic_pressure_tensor(state: &ParticleState, bx: &LeesEdwardsBox) -> Matrix3<f64> {
    PressureTensor::from_sums(&velocity_dyads(state, bx), &Matrix3::zeros(), state.mass, bx.volume())
        .kinetic
}

/// Contact part `(1/V) sum_contacts d_ij f_ij^T`.
pub fn contact_pressure_tensor(contacts: &[Contact], volume: f64) -> Matrix3<f64> {
    PressureTensor::from_sums(&Matrix3::zeros(), &contact_dyads(contacts), 1.0, volume).contact
}

/// Both parts of the pressure tensor.
pub fn pressure_tensor(
    state: &ParticleState,
    bx: &LeesEdwardsBox,
    contacts: &[Contact],
) -> PressureTensor {
    PressureTensor::from_sums(
        &velocity_dyads(state, bx),
        &contact_dyads(contacts),
        state.mass,
        bx.volume(),
    )
}
