//! Kinetic and elastic energies, in `k_n D_s^2`.

use serde::{Deserialize, Serialize};

use crate::contact::Contact;
use crate::domain::LeesEdwardsBox;
use crate::params::SimParams;
use crate::state::ParticleState;

/// Energies of one state.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Energies {
    /// `sum_i m |v_i|^2 / 2` with lab-frame velocities.
    pub translational: f64,
    /// `sum_i m |v'_i|^2 / 2` with peculiar velocities (the shear profile removed).
    pub translational_peculiar: f64,
    /// `sum_i J_i . w_i / 2`.
    pub rotational: f64,
    /// Normal springs `sum k_n delta^2 / 2`.
    pub elastic_normal: f64,
    /// Tangential springs `sum k_t |xi|^2 / 2`.
    pub elastic_tangential: f64,
}

impl Energies {
    /// Lab-frame kinetic plus elastic energy (conserved without damping, friction or shear).
    pub fn total(&self) -> f64 {
        self.translational + self.rotational + self.elastic_normal + self.elastic_tangential
    }
}

/// Energies of a state given its contacts from the last force evaluation.
pub fn energies(
    state: &ParticleState,
    bx: &LeesEdwardsBox,
    contacts: &[Contact],
    params: &SimParams,
) -> Energies {
    let m = state.mass;
    let mut e = Energies {
        translational: 0.0,
        translational_peculiar: 0.0,
        rotational: 0.0,
        elastic_normal: 0.0,
        elastic_tangential: 0.0,
    };
    for i in 0..state.len() {
        let v = state.velocity[i];
        e.translational += 0.5 * m * v.norm_squared();
        let vpx = v.x - bx.streaming_velocity(state.position[i].y);
        e.translational_peculiar += 0.5 * m * (vpx * vpx + v.y * v.y + v.z * v.z);
        e.rotational += 0.5 * state.angular_momentum[i].dot(&state.angular_velocity[i]);
    }
    for c in contacts {
        e.elastic_normal += 0.5 * params.k_n * c.overlap * c.overlap;
        e.elastic_tangential += 0.5 * params.k_t() * c.history.norm_squared();
    }
    e
}
