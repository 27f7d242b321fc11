//! FIRE, the fast inertial relaxation engine (Bitzek et al., PRL 97, 170201, 2006), with the
//! refinements of FIRE 2.0 (Guenole et al., Comput. Mater. Sci. 175, 109584, 2020): a
//! relaxation to mechanical equilibrium that runs the equations of motion, steers the motion
//! towards the forces, stops it whenever it goes uphill and lengthens the time step while it
//! goes downhill.
//!
//! After every step of the integrator (velocity Verlet, the engine's own), with the power
//! `P = sum_i F_i . v_i` of the new forces on the new velocities:
//! - `P > 0`: the velocities are mixed towards the forces, `v <- (1 - alpha) v + alpha |v| F / |F|`
//!   (norms of the 3N-vectors of the whole system). After more than `DELAY` such steps in a
//!   row, `dt <- min(F_INC dt, dt_max)` and `alpha <- F_ALPHA alpha`.
//! - `P <= 0`: every velocity is set to zero, `alpha <- ALPHA_START`, and, once the first
//!   `DELAY` steps of the relaxation are past (FIRE 2.0's initial delay),
//!   `dt <- max(F_DEC dt, dt_min)`.
//!
//! Rotations are steered particle by particle ([`mix_each_towards`]): a particle's angular
//! momentum is mixed towards its torque with the same `alpha`, or set to zero where its torque
//! opposes its rotation. A global test would let one particle rocking across the kink of a
//! side-by-side spherocylinder contact (where the torque changes sign with the tilt) stop every
//! rotation in the system, again and again.
//!
//! Where this differs from FIRE 2.0 (Guenole et al., algorithm 2), on purpose:
//! - the mixing follows the step, with `alpha` from before the update (the order of Bitzek et
//!   al.), rather than sitting inside the integrator between its kicks;
//! - `dt` is clamped to `dt_min` rather than left alone when `F_DEC dt` would fall below it;
//! - no half step back of the positions on `P <= 0`: positions move only by the integrator,
//!   so that the Verlet list's bookkeeping of displacements stays the engine's;
//! - no stop after a number of uphill steps in a row: the protocol's step cap is the limit.
//!
//! The constants are those of FIRE 2.0 (its table 1). The contact law is the engine's,
//! dissipation and friction included: with a tangential history spring the relaxation is a
//! damped dynamics towards a force-balanced state, not the minimisation of an energy.
//!
//! The rule ([`FireState::after_step`]) and the mixing ([`mix_towards`], [`mix_each_towards`])
//! are pure functions; [`step`] applies them to a simulation, for the compression cycles
//! ([`crate::protocol::CompressRun`]) and the preparation ([`crate::protocol::prepare_random`]).

use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

use crate::error::Result;
use crate::simulation::Simulation;

/// Steps with `P > 0` in a row before the time step may grow; also the initial delay.
pub const DELAY: u64 = 20;
/// Growth factor of the time step.
pub const F_INC: f64 = 1.1;
/// Shrink factor of the time step on `P <= 0`.
pub const F_DEC: f64 = 0.5;
/// Mixing parameter at the start and after each stop.
pub const ALPHA_START: f64 = 0.25;
/// Decay factor of the mixing parameter.
pub const F_ALPHA: f64 = 0.99;
/// Smallest time step, as a multiple of the base time step.
pub const DT_MIN_FACTOR: f64 = 0.02;
/// Largest time step, as a multiple of the base time step, unless a protocol says otherwise
/// (`compress.fire_dt_max`).
pub const DEFAULT_DT_MAX_FACTOR: f64 = 10.0;

/// Where a FIRE relaxation stands: its time step, mixing parameter and counters. Part of a
/// checkpoint (a resumed relaxation goes on exactly).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, Default)]
pub struct FireState {
    /// The time step the relaxation started from (the run's `dt`), in `t`; 0 before the start.
    pub base_dt: f64,
    /// The current time step, in `t`.
    pub dt: f64,
    /// The current mixing parameter.
    pub alpha: f64,
    /// Steps with `P > 0` since the last stop.
    pub downhill: u64,
    /// Steps since the start of this relaxation.
    pub steps: u64,
}

/// What the step after [`FireState::after_step`] must do to the motion.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum FireAction {
    /// Mix the motion towards the forces with this `alpha`.
    Mix(f64),
    /// Stop every particle.
    Stop,
}

impl FireState {
    /// A relaxation starting at time step `base_dt` (in `t`).
    pub fn start(base_dt: f64) -> Self {
        FireState {
            base_dt,
            dt: base_dt,
            alpha: ALPHA_START,
            downhill: 0,
            steps: 0,
        }
    }

    /// The rule of the module doc after one step whose new forces have power `power` on the
    /// new motion; `dt_max` is the largest time step allowed, in `t`. Updates the time step
    /// and `alpha` and says what to do to the motion (mixing uses `alpha` from before the
    /// update, as in the original algorithm).
    pub fn after_step(&mut self, power: f64, dt_max: f64) -> FireAction {
        self.steps += 1;
        if power > 0.0 {
            let action = FireAction::Mix(self.alpha);
            self.downhill += 1;
            if self.downhill > DELAY {
                self.dt = (self.dt * F_INC).min(dt_max);
                self.alpha *= F_ALPHA;
            }
            action
        } else {
            self.downhill = 0;
            self.alpha = ALPHA_START;
            if self.steps > DELAY {
                self.dt = (self.dt * F_DEC).max(DT_MIN_FACTOR * self.base_dt);
            }
            FireAction::Stop
        }
    }
}

/// One step of a FIRE relaxation of `sim`: the engine's step (its contacts recorded when
/// `recording`), then the rule ([`FireState::after_step`]) on the power of the new forces and
/// the steering ([`Simulation::steer`]), and the time step of the next step set. The largest
/// time step is `dt_max_factor` times `fire.base_dt`, and at most a twentieth of the contact
/// time (the limit of `dt`). Returns, when `recording`, the kinetic energy per particle of the
/// step before the steering (whose stops zero the velocities).
pub fn step(
    sim: &mut Simulation,
    fire: &mut FireState,
    dt_max_factor: f64,
    recording: bool,
) -> Result<Option<f64>> {
    if recording {
        sim.step_recording()?;
    } else {
        sim.step()?;
    }
    let ke = recording.then(|| sim.kinetic_energy_per_particle());
    // The product may round one ulp above the limit of `dt`.
    let dt_max = (dt_max_factor * fire.base_dt).min(sim.params().contact_time() / 20.0);
    // Rotations are mixed with the weight the translations are, before the update.
    let alpha = fire.alpha;
    let action = fire.after_step(sim.power(), dt_max);
    sim.steer(action, alpha);
    if sim.params().dt != fire.dt {
        sim.set_time_step(fire.dt)?;
    }
    Ok(ke)
}

/// `x <- (1 - alpha) x + alpha |x| g / |g|`, the norms over the whole slices; `x` is left as it
/// is where `g` is zero everywhere (nothing to steer towards).
pub fn mix_towards(x: &mut [Vector3<f64>], g: &[Vector3<f64>], alpha: f64) {
    let norm = |a: &[Vector3<f64>]| a.iter().map(|v| v.norm_squared()).sum::<f64>().sqrt();
    let (nx, ng) = (norm(x), norm(g));
    if ng == 0.0 {
        return;
    }
    let scale = alpha * nx / ng;
    for (xi, gi) in x.iter_mut().zip(g) {
        *xi = *xi * (1.0 - alpha) + *gi * scale;
    }
}

/// For each particle on its own: `x_i <- 0` where `g_i . w_i <= 0` (the torque opposes the
/// rotation), otherwise `x_i <- (1 - alpha) x_i + alpha |x_i| g_i / |g_i|`; `x` is the angular
/// momentum, `g` the torque and `w` the angular velocity.
pub fn mix_each_towards(x: &mut [Vector3<f64>], g: &[Vector3<f64>], w: &[Vector3<f64>], alpha: f64) {
    for ((xi, gi), wi) in x.iter_mut().zip(g).zip(w) {
        if gi.dot(wi) <= 0.0 {
            *xi = Vector3::zeros();
        } else {
            // g_i != 0 here.
            *xi = *xi * (1.0 - alpha) + *gi * (alpha * xi.norm() / gi.norm());
        }
    }
}

/// The power `sum_i g_i . x_i` of a force (or torque) on a velocity (or angular velocity),
/// summed in slice order.
pub fn power(g: &[Vector3<f64>], x: &[Vector3<f64>]) -> f64 {
    g.iter().zip(x).map(|(g, x)| g.dot(x)).sum()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn downhill_grows_the_step_after_the_delay_up_to_the_cap() {
        let mut s = FireState::start(0.01);
        for k in 1..=DELAY {
            assert_eq!(s.after_step(1.0, 0.1), FireAction::Mix(ALPHA_START), "step {k}");
            assert_eq!(s.dt, 0.01);
        }
        assert_eq!(s.after_step(1.0, 0.1), FireAction::Mix(ALPHA_START));
        assert!((s.dt - 0.011).abs() < 1e-15 && (s.alpha - ALPHA_START * F_ALPHA).abs() < 1e-15);
        for _ in 0..200 {
            s.after_step(1.0, 0.1);
        }
        assert_eq!(s.dt, 0.1);
        assert!(s.alpha < 0.25 * 0.99f64.powi(200));
    }

    #[test]
    fn uphill_stops_and_shrinks_the_step_only_after_the_initial_delay() {
        let mut s = FireState::start(0.01);
        // Inside the initial delay: a stop, alpha reset, the step kept.
        assert_eq!(s.after_step(-1.0, 0.1), FireAction::Stop);
        assert_eq!((s.dt, s.alpha, s.downhill), (0.01, ALPHA_START, 0));
        for _ in 0..100 {
            s.after_step(1.0, 0.1);
        }
        let before = s.dt;
        // P = 0 counts as uphill.
        assert_eq!(s.after_step(0.0, 0.1), FireAction::Stop);
        assert_eq!(s.dt, before * F_DEC);
        assert_eq!(s.alpha, ALPHA_START);
        for _ in 0..100 {
            s.after_step(-1.0, 0.1);
        }
        assert_eq!(s.dt, DT_MIN_FACTOR * 0.01);
    }

    #[test]
    fn mixing_keeps_the_norm_when_aligned_and_turns_towards_the_force() {
        let mut x = vec![Vector3::new(3.0, 0.0, 0.0), Vector3::new(0.0, 4.0, 0.0)];
        let g = vec![Vector3::new(0.0, 0.0, 2.0), Vector3::zeros()];
        mix_towards(&mut x, &g, 0.5);
        // |x| = 5: x/2 + 0.5 * 5 * (0, 0, 1) on the first particle.
        assert!((x[0] - Vector3::new(1.5, 0.0, 2.5)).norm() < 1e-15);
        assert!((x[1] - Vector3::new(0.0, 2.0, 0.0)).norm() < 1e-15);
        // alpha = 1: the motion is the force direction with the old speed.
        let mut y = vec![Vector3::new(1.0, 0.0, 0.0)];
        mix_towards(&mut y, &[Vector3::new(0.0, -7.0, 0.0)], 1.0);
        assert!((y[0] - Vector3::new(0.0, -1.0, 0.0)).norm() < 1e-15);
        // No force: nothing changes.
        let mut z = vec![Vector3::new(1.0, 2.0, 3.0)];
        mix_towards(&mut z, &[Vector3::zeros()], 0.5);
        assert_eq!(z[0], Vector3::new(1.0, 2.0, 3.0));
    }

    #[test]
    fn rotations_are_steered_particle_by_particle() {
        let mut j = vec![
            Vector3::new(2.0, 0.0, 0.0),
            Vector3::new(0.0, 1.0, 0.0),
            Vector3::new(0.0, 0.0, 3.0),
        ];
        let tau = [Vector3::new(0.0, 4.0, 0.0), Vector3::new(0.0, -1.0, 0.0), Vector3::zeros()];
        // Angular velocities along J: the first torque is at right angles to it (power 0:
        // stopped), the second opposes it (stopped), the third is zero (stopped).
        let w: Vec<_> = j.iter().map(|x| *x * 0.5).collect();
        mix_each_towards(&mut j, &tau, &w, 0.5);
        assert!(j.iter().all(|x| *x == Vector3::zeros()), "{j:?}");
        // A torque with a component along the rotation: mixed, the norm kept when aligned.
        let mut j = vec![Vector3::new(3.0, 0.0, 0.0)];
        let tau = [Vector3::new(1.0, 1.0, 0.0)];
        mix_each_towards(&mut j, &tau, &[Vector3::new(1.0, 0.0, 0.0)], 0.5);
        let want = Vector3::new(1.5, 0.0, 0.0) + Vector3::new(1.0, 1.0, 0.0) * (1.5 / 2f64.sqrt());
        assert!((j[0] - want).norm() < 1e-15, "{j:?}");
    }

    #[test]
    fn power_is_the_sum_of_dot_products() {
        let f = [Vector3::new(1.0, 2.0, 0.0), Vector3::new(0.0, 0.0, 2.0)];
        let v = [Vector3::new(3.0, -1.0, 5.0), Vector3::new(9.0, 0.0, 1.5)];
        // (3 - 2 + 0) + (0 + 0 + 3).
        assert_eq!(power(&f, &v), 4.0);
    }
}
