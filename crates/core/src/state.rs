//! The particles, as a structure of arrays.
//!
//! Positions are in the box `[0, Lx) x [0, Ly) x [0, Lz)`; orientations are unit quaternions
//! `q` rotating the body z axis onto the spine axis `u = q e_z q*`; angular momenta `J` are in
//! the space frame. Velocities are lab-frame (they include the imposed shear profile).

use nalgebra::{Quaternion, Vector3};

use crate::error::{Error, Result};
use crate::geometry::{spherocylinder_inertia, spherocylinder_volume};
use crate::integrate::{axis_of, omega_from_angular_momentum};
use crate::units::{DIAMETER_BIG, DIAMETER_SMALL};

/// Per-particle arrays. Every vector has one entry per particle.
#[derive(Debug, Clone, PartialEq)]
pub struct ParticleState {
    pub(crate) position: Vec<Vector3<f64>>,
    pub(crate) orientation: Vec<Quaternion<f64>>,
    pub(crate) velocity: Vec<Vector3<f64>>,
    pub(crate) angular_momentum: Vec<Vector3<f64>>,
    pub(crate) angular_velocity: Vec<Vector3<f64>>,
    pub(crate) axis: Vec<Vector3<f64>>,
    pub(crate) force: Vec<Vector3<f64>>,
    pub(crate) torque: Vec<Vector3<f64>>,
    pub(crate) diameter: Vec<f64>,
    pub(crate) length: Vec<f64>,
    /// `(1/I_par, 1/I_perp)` of each particle.
    pub(crate) inv_inertia: Vec<[f64; 2]>,
    pub(crate) mass: f64,
    /// Periodic image of each particle: box crossings counted per axis since the start, the x
    /// count such that [`crate::domain::unwrap_position`] with the box's total offset gives
    /// the particle's position in the infinite sheared lattice
    /// ([`crate::domain::LeesEdwardsBox::count_crossings`]).
    pub(crate) image: Vec<[i32; 3]>,
}

/// Diameters of the 50:50 bidisperse mixture: the first half small (`D = 1`), the second big
/// (`D = 1.4`); with an odd `n` the extra particle is small.
pub fn bidisperse_diameters(n: usize) -> Vec<f64> {
    (0..n)
        .map(|i| {
            if i < n.div_ceil(2) {
                DIAMETER_SMALL
            } else {
                DIAMETER_BIG
            }
        })
        .collect()
}

/// Refuses an array of 3-vectors with a non-finite entry, naming the array and the entry.
pub(crate) fn check_finite3(field: &'static str, a: &[[f64; 3]]) -> Result<()> {
    match a.iter().position(|x| !x.iter().all(|c| c.is_finite())) {
        None => Ok(()),
        Some(i) => Err(Error::InvalidArray {
            field,
            reason: format!("entry {i} is not finite"),
        }),
    }
}

impl ParticleState {
    /// A state from explicit arrays. `quaternions` are `[w, x, y, z]` and are normalised; missing
    /// velocities and angular velocities are zero. Angular velocities are space-frame.
    pub fn from_arrays(
        positions: &[[f64; 3]],
        quaternions: &[[f64; 4]],
        diameters: &[f64],
        lengths: &[f64],
        velocities: Option<&[[f64; 3]]>,
        angular_velocities: Option<&[[f64; 3]]>,
        mass: f64,
    ) -> Result<Self> {
        let n = positions.len();
        if n < 2 {
            return Err(Error::invalid("positions", format!("{n} rows"), "at least 2 particles (rows)"));
        }
        let check_len = |field: &'static str, len: usize| {
            if len == n {
                Ok(())
            } else {
                Err(Error::InvalidArray {
                    field,
                    reason: format!("has {len} entries, positions has {n}"),
                })
            }
        };
        check_len("quaternions", quaternions.len())?;
        check_len("diameters", diameters.len())?;
        check_len("lengths", lengths.len())?;
        if let Some(v) = velocities {
            check_len("velocities", v.len())?;
        }
        if let Some(w) = angular_velocities {
            check_len("angular_velocities", w.len())?;
        }
        if !(mass.is_finite() && mass > 0.0) {
            return Err(Error::invalid("mass", mass, "a finite number > 0"));
        }
        let finite3 = check_finite3;
        finite3("positions", positions)?;
        if let Some(v) = velocities {
            finite3("velocities", v)?;
        }
        if let Some(w) = angular_velocities {
            finite3("angular_velocities", w)?;
        }
        for (i, &d) in diameters.iter().enumerate() {
            if !(d.is_finite() && d > 0.0) {
                return Err(Error::InvalidArray {
                    field: "diameters",
                    reason: format!("entry {i} = {d}, must be > 0"),
                });
            }
        }
        for (i, &l) in lengths.iter().enumerate() {
            if !(l.is_finite() && l >= 0.0) {
                return Err(Error::InvalidArray {
                    field: "lengths",
                    reason: format!("entry {i} = {l}, must be >= 0"),
                });
            }
        }
        let mut orientation = Vec::with_capacity(n);
        for (i, q) in quaternions.iter().enumerate() {
            let q = Quaternion::new(q[0], q[1], q[2], q[3]);
            let norm = q.norm();
            if !(norm.is_finite() && norm > 1e-12) {
                return Err(Error::InvalidArray {
                    field: "quaternions",
                    reason: format!("entry {i} has norm {norm}"),
                });
            }
            orientation.push(q / norm);
        }
        let inv_inertia: Vec<[f64; 2]> = diameters
            .iter()
            .zip(lengths)
            .map(|(&d, &l)| {
                let (ip, it) = spherocylinder_inertia(mass, d, l);
                [1.0 / ip, 1.0 / it]
            })
            .collect();
        let axis: Vec<Vector3<f64>> = orientation.iter().map(axis_of).collect();
        let to_v = |a: &[[f64; 3]]| {
            a.iter()
                .map(|x| Vector3::new(x[0], x[1], x[2]))
                .collect::<Vec<_>>()
        };
        let zero = vec![Vector3::zeros(); n];
        let velocity = velocities.map(to_v).unwrap_or_else(|| zero.clone());
        let angular_velocity = angular_velocities.map(to_v).unwrap_or_else(|| zero.clone());
        // J = A diag(I) A^T w.
        let angular_momentum = angular_velocity
            .iter()
            .zip(&axis)
            .zip(&inv_inertia)
            .map(|((w, u), ii)| {
                let (ip, it) = (1.0 / ii[0], 1.0 / ii[1]);
                it * w + (ip - it) * u.dot(w) * u
            })
            .collect();
        let mut s = ParticleState {
            position: to_v(positions),
            orientation,
            velocity,
            angular_momentum,
            angular_velocity,
            axis,
            force: zero.clone(),
            torque: zero,
            diameter: diameters.to_vec(),
            length: lengths.to_vec(),
            inv_inertia,
            mass,
            image: vec![[0; 3]; n],
        };
        s.update_angular_velocities();
        Ok(s)
    }

    /// Number of particles.
    #[inline]
    pub fn len(&self) -> usize {
        self.position.len()
    }

    /// Whether there are no particles (never true for a valid state).
    #[inline]
    pub fn is_empty(&self) -> bool {
        self.position.is_empty()
    }

    /// Recomputes the spine axes and space-frame angular velocities from `q` and `J`.
    pub(crate) fn update_angular_velocities(&mut self) {
        for i in 0..self.len() {
            let u = axis_of(&self.orientation[i]);
            self.axis[i] = u;
            self.angular_velocity[i] =
                omega_from_angular_momentum(&self.angular_momentum[i], &u, self.inv_inertia[i]);
        }
    }

    /// Positions, in the box.
    pub fn positions(&self) -> &[Vector3<f64>] {
        &self.position
    }
    /// Unit quaternions (nalgebra stores `[x, y, z, w]`; `.w` is the scalar part).
    pub fn orientations(&self) -> &[Quaternion<f64>] {
        &self.orientation
    }
    /// Spine axes `u_i`.
    pub fn axes(&self) -> &[Vector3<f64>] {
        &self.axis
    }
    /// Lab-frame velocities.
    pub fn velocities(&self) -> &[Vector3<f64>] {
        &self.velocity
    }
    /// Space-frame angular momenta `J_i`.
    pub fn angular_momenta(&self) -> &[Vector3<f64>] {
        &self.angular_momentum
    }
    /// Space-frame angular velocities `w_i`.
    pub fn angular_velocities(&self) -> &[Vector3<f64>] {
        &self.angular_velocity
    }
    /// Total contact force on each particle from the last force evaluation.
    pub fn forces(&self) -> &[Vector3<f64>] {
        &self.force
    }
    /// Total contact torque on each particle from the last force evaluation.
    pub fn torques(&self) -> &[Vector3<f64>] {
        &self.torque
    }
    /// Cap diameters `D_i`.
    pub fn diameters(&self) -> &[f64] {
        &self.diameter
    }
    /// Spine lengths `L_i`.
    pub fn lengths(&self) -> &[f64] {
        &self.length
    }
    /// Mass of every particle.
    pub fn mass(&self) -> f64 {
        self.mass
    }
    /// Principal moments `(I_par, I_perp)` of particle `i`.
    pub fn inertia(&self, i: usize) -> (f64, f64) {
        (1.0 / self.inv_inertia[i][0], 1.0 / self.inv_inertia[i][1])
    }

    /// The same particles at rest with every mass `mass` (the inertia follows).
    pub fn with_mass(&self, mass: f64) -> Result<ParticleState> {
        ParticleState::from_arrays(
            &self.position_arrays(),
            &self.quaternion_arrays(),
            &self.diameter,
            &self.length,
            None,
            None,
            mass,
        )
    }

    /// The same particles, positions and orientations at rest: zero velocities, angular
    /// momenta, forces and torques.
    pub fn at_rest(&self) -> ParticleState {
        let zero = vec![Vector3::zeros(); self.len()];
        ParticleState {
            velocity: zero.clone(),
            angular_momentum: zero.clone(),
            angular_velocity: zero.clone(),
            force: zero.clone(),
            torque: zero,
            ..self.clone()
        }
    }

    /// The same particles in another order: entry `k` of the result is particle `from[k]` of
    /// this state. `from` must be a permutation of `0..len()` (checked in debug builds).
    pub(crate) fn permuted(&self, from: &[u32]) -> ParticleState {
        debug_assert_eq!(from.len(), self.len());
        fn pick<T: Copy>(v: &[T], from: &[u32]) -> Vec<T> {
            from.iter().map(|&k| v[k as usize]).collect()
        }
        ParticleState {
            position: pick(&self.position, from),
            orientation: pick(&self.orientation, from),
            velocity: pick(&self.velocity, from),
            angular_momentum: pick(&self.angular_momentum, from),
            angular_velocity: pick(&self.angular_velocity, from),
            axis: pick(&self.axis, from),
            force: pick(&self.force, from),
            torque: pick(&self.torque, from),
            diameter: pick(&self.diameter, from),
            length: pick(&self.length, from),
            inv_inertia: pick(&self.inv_inertia, from),
            mass: self.mass,
            image: pick(&self.image, from),
        }
    }

    /// Periodic image counters (see the field's doc).
    pub fn images(&self) -> &[[i32; 3]] {
        &self.image
    }

    /// Unwrapped positions in the box `bx` this state lives in
    /// ([`crate::domain::unwrap_position`]).
    pub fn unwrapped_positions(&self, bx: &crate::domain::LeesEdwardsBox) -> Vec<[f64; 3]> {
        let (d, l) = (bx.total_offset(), bx.lengths());
        self.position
            .iter()
            .zip(&self.image)
            .map(|(r, &k)| crate::domain::unwrap_position([r.x, r.y, r.z], k, d, l))
            .collect()
    }

    /// Positions as plain arrays `[x, y, z]` (the layout [`ParticleState::from_arrays`] takes).
    pub fn position_arrays(&self) -> Vec<[f64; 3]> {
        self.position.iter().map(|r| [r.x, r.y, r.z]).collect()
    }

    /// Orientations as plain arrays `[w, x, y, z]` (the layout [`ParticleState::from_arrays`]
    /// takes).
    pub fn quaternion_arrays(&self) -> Vec<[f64; 4]> {
        self.orientation
            .iter()
            .map(|q| [q.w, q.i, q.j, q.k])
            .collect()
    }

    /// Total particle volume `sum_i v_i`.
    pub fn particle_volume(&self) -> f64 {
        self.diameter
            .iter()
            .zip(&self.length)
            .map(|(&d, &l)| spherocylinder_volume(d, l))
            .sum()
    }

    /// Largest spine half-length and largest radius.
    pub(crate) fn max_half_length_and_radius(&self) -> (f64, f64) {
        let h = self.length.iter().fold(0.0_f64, |m, &l| m.max(0.5 * l));
        let r = self.diameter.iter().fold(0.0_f64, |m, &d| m.max(0.5 * d));
        (h, r)
    }
}
