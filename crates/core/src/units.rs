//! The internal unit system (MODEL.md).
//!
//! - length: the diameter of the small particles, `D_s = 1`;
//! - mass: the particle mass, `m = 1` for every particle whatever its size;
//! - time: `sqrt(m / k_n)` with `k_n = 1`.
//!
//! Derived units follow: velocities in `D_s / t`, forces in `k_n D_s`, stresses and pressures in
//! `k_n / D_s` (a force `k_n D_s` per area `D_s^2`), shear
//! rates in `1 / t`. Angles in observables are reported in degrees where stated, radians otherwise.

/// Diameter of the small species, the length unit.
pub const DIAMETER_SMALL: f64 = 1.0;
/// Diameter of the big species (ratio 1.4 to the small one).
pub const DIAMETER_BIG: f64 = 1.4;
