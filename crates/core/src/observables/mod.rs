//! Read-only computations over a state and its contacts (MODEL.md, "Observables").

mod alignment;
mod contacts;
mod energy;
mod fabric;
mod nematic;
mod stress;

pub use alignment::{beta_xy, beta_xy_density, beta_xy_histogram};
pub use contacts::{
    ContactStats, contact_stats, coordination_without_rattlers, side_end_counts, side_end_ratio,
};
pub use energy::{Energies, energies};
pub use fabric::{fabric_tensor, fabric_tensor_from_sum, fabric_tensor_of_normals};
pub use nematic::{
    DIRECTOR_SIGN_TOLERANCE, local_alignment, nematic_tensor, nematic_tensor_from_sum, s2_and_director,
};
pub use stress::{
    PressureTensor, bagnold_viscosity, contact_pressure_tensor, kinetic_pressure_tensor, pressure_tensor,
};

use nalgebra::{Matrix3, Vector3};
use serde::{Deserialize, Serialize};

/// Every single-state observable at one instant.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Observation {
    /// Step number.
    pub step: u64,
    /// Time, in `sqrt(m/k_n)`.
    pub time: f64,
    /// Accumulated shear strain `gd t`.
    pub strain: f64,
    /// Pressure tensor, kinetic and contact parts.
    pub pressure_tensor: PressureTensor,
    /// Nematic tensor of this state (instantaneous; MODEL.md's S2 is the largest eigenvalue of
    /// its time average, which the protocols accumulate).
    pub nematic: Matrix3<f64>,
    /// Largest eigenvalue of this state's `nematic`.
    pub s2: f64,
    /// Its eigenvector.
    pub director: Vector3<f64>,
    /// Contact counts.
    pub contacts: ContactStats,
    /// Contact fabric tensor `<n n^T>` over the touching pairs ([`fabric_tensor`]).
    pub fabric: Matrix3<f64>,
    /// Energies.
    pub energies: Energies,
}

impl Observation {
    /// Shear stress `-P_xy`.
    pub fn shear_stress(&self) -> f64 {
        self.pressure_tensor.shear_stress()
    }
    /// Pressure `tr P / 3`.
    pub fn pressure(&self) -> f64 {
        self.pressure_tensor.pressure()
    }
}
