//! Time integration: velocity Verlet for translation, quaternions for rotation.
//!
//! One step of [`crate::Simulation`] is, per particle: half kick of `v` and `J` with the old
//! forces and torques; drift `r += dt v`; rotation of `q` at fixed `J`
//! ([`rotate_richardson`]); Lees-Edwards wrap; new forces and torques; second half kick.

mod rotation;

pub use rotation::{
    axis_of, omega_from_angular_momentum, rotate_richardson, rotate_richardson_batch,
};
