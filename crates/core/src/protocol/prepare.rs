//! A seeded random initial state at a target volume fraction.
//!
//! Particles are inserted at random positions and orientations without overlap (random
//! sequential addition) in a cubic box at a low volume fraction `phi_insert`, then the box is
//! compressed affinely and slowly to the target `phi` while frictionless, damped dynamics
//! relaxes the overlaps; finally the system relaxes until its kinetic energy per particle falls
//! below a threshold, by the same damped dynamics (`relaxation = "damped"`, the default) or by
//! FIRE ([`crate::protocol::fire`], `relaxation = "fire"`), which reaches rest in a few hundred
//! steps where the damping takes thousands. Velocities of the returned state are zero.
//!
//! The number of steps does not depend on `n`: `ln(phi / phi_insert) / (compression_rate dt)`
//! of compression (5324 with the defaults) and the relaxation (about 2000 damped, 200 to 300
//! by FIRE at phi 0.58). For large systems, `compression_rate = 0.1` with `relaxation = "fire"`
//! prepares in about a sixth of the default's steps (docs/performance.md).

use std::f64::consts::PI;

use nalgebra::{Quaternion, Vector3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::domain::LeesEdwardsBox;
use crate::error::{Error, Result};
use crate::geometry::{distance_segment_segment_rel, spherocylinder_volume};
use crate::integrate::axis_of;
use crate::params::SimParams;
use crate::protocol::Relaxation;
use crate::protocol::fire::{self, FireState};
use crate::simulation::Simulation;
use crate::state::{ParticleState, bidisperse_diameters};

/// Largest volume fraction [`prepare_random`] accepts (beyond it overlaps become deep).
pub const PHI_MAX: f64 = 0.76;

/// Parameters of [`prepare_random`].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PrepareParams {
    /// Number of particles, at least 2. Default 1000.
    pub n: usize,
    /// Aspect ratio `AR = L/D >= 0` of every particle. Default 1.
    pub aspect_ratio: f64,
    /// Target volume fraction, in `(0, PHI_MAX]`. Default 0.58.
    pub phi: f64,
    /// Seed of the random insertion. Default 1.
    pub seed: u64,
    /// Volume fraction of the random insertion (the target if lower). Default 0.2.
    pub phi_insert: f64,
    /// Compression rate `d ln(phi) / dt`, in `1/t`. Default 0.02.
    pub compression_rate: f64,
    /// Velocity damping rate during preparation, in `1/t`. Default 0.5.
    pub damping: f64,
    /// Final relaxation stops when the kinetic energy per particle is below this. Default 1e-10.
    pub relax_kinetic_energy: f64,
    /// Diameter of the big particles over the small ones (`D_s = 1`). Default 1.4.
    pub size_ratio: f64,
    /// Number fraction of big particles, in [0, 1]. Default 0.5.
    pub big_fraction: f64,
    /// Cap on final relaxation steps. Default 5000 (jammed states creep for much longer; their
    /// remaining motion is far slower than any shear run's).
    pub max_relax_steps: u64,
    /// How the compressed state relaxes: `damped` (the default, what every run file without
    /// the key did: the damping of the compression goes on) or `fire` (FIRE from rest, the
    /// time step growing up to [`crate::protocol::fire::DEFAULT_DT_MAX_FACTOR`] times `dt`).
    pub relaxation: Relaxation,
}

impl Default for PrepareParams {
    fn default() -> Self {
        PrepareParams {
            n: 1000,
            aspect_ratio: 1.0,
            phi: 0.58,
            seed: 1,
            phi_insert: 0.2,
            compression_rate: 0.02,
            damping: 0.5,
            relax_kinetic_energy: 1e-10,
            max_relax_steps: 5_000,
            relaxation: Relaxation::Damped,
            size_ratio: crate::units::DIAMETER_BIG,
            big_fraction: 0.5,
        }
    }
}

/// Largest aspect ratio `L/D` (the paper's go up to 2; beyond 1e4 a particle is a line).
pub const MAX_ASPECT_RATIO: f64 = 1e4;

/// Most particles of a system: their indices are 32-bit.
pub const MAX_PARTICLES: usize = u32::MAX as usize;

impl PrepareParams {
    /// Checks every field.
    pub fn validate(&self) -> Result<()> {
        if !(2..=MAX_PARTICLES).contains(&self.n) {
            return Err(Error::invalid(
                "n",
                self.n,
                format!("at least 2 and at most {MAX_PARTICLES} particles"),
            ));
        }
        if !(self.aspect_ratio >= 0.0 && self.aspect_ratio <= MAX_ASPECT_RATIO) {
            return Err(Error::invalid(
                "aspect_ratio",
                self.aspect_ratio,
                format!("a number >= 0 and <= {MAX_ASPECT_RATIO:e}"),
            ));
        }
        if !(self.phi > 0.0 && self.phi <= PHI_MAX) {
            return Err(Error::invalid(
                "phi",
                self.phi,
                format!("0 < phi <= {PHI_MAX}"),
            ));
        }
        if !(self.phi_insert > 0.0 && self.phi_insert <= 0.3) {
            return Err(Error::invalid(
                "phi_insert",
                self.phi_insert,
                "0 < phi_insert <= 0.3",
            ));
        }
        if !(self.compression_rate.is_finite()
            && self.compression_rate > 0.0
            && self.compression_rate <= 1.0)
        {
            return Err(Error::invalid(
                "compression_rate",
                self.compression_rate,
                "0 < rate <= 1 per time unit",
            ));
        }
        if !(self.damping.is_finite() && self.damping > 0.0) {
            return Err(Error::invalid(
                "damping",
                self.damping,
                "a finite number > 0",
            ));
        }
        if !(self.size_ratio.is_finite() && (1.0..=5.0).contains(&self.size_ratio)) {
            return Err(Error::invalid(
                "size_ratio",
                self.size_ratio,
                "1 <= ratio <= 5",
            ));
        }
        if !(0.0..=1.0).contains(&self.big_fraction) {
            return Err(Error::invalid(
                "big_fraction",
                self.big_fraction,
                "0 <= fraction <= 1",
            ));
        }
        if !(self.relax_kinetic_energy.is_finite() && self.relax_kinetic_energy > 0.0) {
            return Err(Error::invalid(
                "relax_kinetic_energy",
                self.relax_kinetic_energy,
                "a finite number > 0",
            ));
        }
        Ok(())
    }
}

/// A uniformly random unit quaternion (Shoemake's method).
pub fn random_quaternion(rng: &mut impl Rng) -> Quaternion<f64> {
    let (u1, u2, u3): (f64, f64, f64) = (rng.random(), rng.random(), rng.random());
    let (a, b) = ((1.0 - u1).sqrt(), u1.sqrt());
    Quaternion::new(
        b * (2.0 * PI * u3).cos(),
        a * (2.0 * PI * u2).sin(),
        a * (2.0 * PI * u2).cos(),
        b * (2.0 * PI * u3).sin(),
    )
}

/// Most attempts to place one particle before the insertion gives up (the box is too full for
/// random addition at `phi_insert`).
const MAX_TRIES_PER_PARTICLE: u64 = 1_000_000;

/// A particle placed by [`insert_random`]: what the overlap test reads, and the next (older)
/// particle of its grid cell.
struct Placed {
    position: Vector3<f64>,
    axis: Vector3<f64>,
    half_length: f64,
    diameter: f64,
    next: u32,
}

/// The end of a cell's chain of [`Placed`] particles.
const NO_PLACED: u32 = u32::MAX;

/// Random sequential addition of `diameters.len()` spherocylinders into a cube of side `l`,
/// asking `stop` every 10 000 attempts.
fn insert_random(
    diameters: &[f64],
    lengths: &[f64],
    l: f64,
    rng: &mut impl Rng,
    stop: &dyn Fn() -> bool,
) -> Result<(Vec<[f64; 3]>, Vec<[f64; 4]>)> {
    let n = diameters.len();
    let bx = LeesEdwardsBox::new([l; 3], 0.0)?;
    let reach = lengths.iter().fold(0.0_f64, |m, &x| m.max(x))
        + diameters.iter().fold(0.0_f64, |m, &x| m.max(x));
    // A grid of at most about 2n + 64 cells (a dilute box gets wider cells, never a grid far
    // larger than its particles); the overlap test, not the grid, decides each insertion.
    let g = crate::neighbor::cell_dims([l; 3], reach, n)[0];
    let brute = g < 3;
    let w = l / g as f64;
    // Each cell's particles as a chain through the placed ones (newest first), and what the
    // overlap test reads of a placed particle in one place: a probe costs a cache line per
    // cell and per candidate, not a Vec per cell and five arrays per candidate.
    let mut head = vec![NO_PLACED; if brute { 0 } else { g * g * g }];
    let mut placed: Vec<Placed> = Vec::with_capacity(n);
    let cell =
        |r: &Vector3<f64>| -> [usize; 3] { [r.x, r.y, r.z].map(|c| ((c / w) as usize).min(g - 1)) };
    let mut quats = Vec::with_capacity(n);
    let max_attempts = 10_000 * n as u64;
    let mut attempts = 0u64;
    // Insert the big particles first: they are the hardest to place.
    let mut order: Vec<usize> = (0..n).collect();
    order.sort_by(|&a, &b| diameters[b].total_cmp(&diameters[a]));
    let mut slot = vec![usize::MAX; n];
    for &p in &order {
        let mut tries = 0u64;
        let half_length = 0.5 * lengths[p];
        loop {
            attempts += 1;
            tries += 1;
            if attempts > max_attempts || tries > MAX_TRIES_PER_PARTICLE {
                return Err(Error::Preparation(format!(
                    "random insertion placed only {} of {n} particles; lower phi_insert",
                    placed.len()
                )));
            }
            if attempts % 10_000 == 0 && stop() {
                return Err(Error::Interrupted {
                    during: "the preparation",
                });
            }
            let r = Vector3::new(
                rng.random::<f64>() * l,
                rng.random::<f64>() * l,
                rng.random::<f64>() * l,
            );
            let q = random_quaternion(rng);
            let u = axis_of(&q);
            let overlaps = |o: &Placed| {
                let (d, _) = bx.minimum_image(&(r - o.position));
                let cut = 0.5 * (diameters[p] + o.diameter);
                // The spines are at least |d| - h_p - h_o apart: centres farther apart than
                // that bound (by a margin far above the rounding of the full test) cannot
                // overlap, whatever the axes, and the full test would say so too.
                let bound = half_length + o.half_length + cut;
                if d.norm_squared() > bound * bound * (1.0 + 1e-9) {
                    return false;
                }
                distance_segment_segment_rel(&d, &u, half_length, &o.axis, o.half_length) < cut
            };
            let hit = if brute {
                placed.iter().any(overlaps)
            } else {
                let c = cell(&r);
                let mut hit = false;
                'search: for dx in [g - 1, 0, 1] {
                    for dy in [g - 1, 0, 1] {
                        for dz in [g - 1, 0, 1] {
                            let idx =
                                (((c[0] + dx) % g) * g + (c[1] + dy) % g) * g + (c[2] + dz) % g;
                            let mut k = head[idx];
                            while k != NO_PLACED {
                                let o = &placed[k as usize];
                                if overlaps(o) {
                                    hit = true;
                                    break 'search;
                                }
                                k = o.next;
                            }
                        }
                    }
                }
                hit
            };
            if !hit {
                slot[p] = placed.len();
                let mut next = NO_PLACED;
                if !brute {
                    let c = cell(&r);
                    let h = &mut head[(c[0] * g + c[1]) * g + c[2]];
                    next = *h;
                    *h = placed.len() as u32;
                }
                placed.push(Placed {
                    position: r,
                    axis: u,
                    half_length,
                    diameter: diameters[p],
                    next,
                });
                quats.push(q);
                break;
            }
        }
    }
    let positions = (0..n).map(|p| placed[slot[p]].position.into()).collect();
    let quaternions = (0..n)
        .map(|p| {
            let q = quats[slot[p]];
            [q.w, q.i, q.j, q.k]
        })
        .collect();
    Ok((positions, quaternions))
}

/// Whether `params` asks for the paper's mixture (half big particles of diameter 1.4).
fn paper_mixture(params: &PrepareParams) -> bool {
    params.size_ratio == crate::units::DIAMETER_BIG && params.big_fraction == 0.5
}

/// Number of big particles of `params` (the paper's mixture: `floor(n / 2)`, as
/// [`bidisperse_diameters`]; else `round(big_fraction n)`).
fn big_count(params: &PrepareParams) -> usize {
    if paper_mixture(params) {
        params.n / 2
    } else {
        (params.big_fraction * params.n as f64).round() as usize
    }
}

/// Diameters and spine lengths of the particles of `params` (bidisperse: the small ones
/// first).
fn shapes(params: &PrepareParams) -> (Vec<f64>, Vec<f64>) {
    let n = params.n;
    let diameters = if paper_mixture(params) {
        bidisperse_diameters(n)
    } else {
        let small = n - big_count(params);
        (0..n)
            .map(|i| {
                if i < small {
                    crate::units::DIAMETER_SMALL
                } else {
                    params.size_ratio
                }
            })
            .collect()
    };
    let lengths: Vec<f64> = diameters.iter().map(|d| params.aspect_ratio * d).collect();
    (diameters, lengths)
}

/// What [`prepare_random`] will make of `params`, known before it runs: the side of the final
/// cubic box and the steps of its compression (without the final relaxation, capped at
/// `max_relax_steps`). An error when the box would be too small for the particles (the
/// interaction range must be below half the box, as [`Simulation::new`] requires).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PreparationPlan {
    /// Side of the final cubic box, in `D_s`.
    pub box_side: f64,
    /// Steps of the compression from `phi_insert` to `phi`.
    pub compression_steps: f64,
}

/// The [`PreparationPlan`] of `params` (validated first), without allocating per particle.
pub fn plan_preparation(params: &PrepareParams) -> Result<PreparationPlan> {
    params.validate()?;
    let (d_small, d_big) = (crate::units::DIAMETER_SMALL, params.size_ratio);
    let big = big_count(params) as f64;
    let small = params.n as f64 - big;
    let volume = small * spherocylinder_volume(d_small, params.aspect_ratio * d_small)
        + big * spherocylinder_volume(d_big, params.aspect_ratio * d_big);
    let box_side = (volume / params.phi).cbrt();
    // The insertion box, the largest of the preparation.
    let insert_side = (volume / params.phi_insert.min(params.phi)).cbrt();
    for (field, value, side) in [("phi", params.phi, box_side), ("phi_insert", params.phi_insert, insert_side)] {
        if !(side <= crate::domain::MAX_BOX_LENGTH) {
            return Err(Error::invalid(
                field,
                value,
                format!(
                    "a volume fraction whose box is at most {:e} diameters long (this one gives {}: positions would no longer resolve the contacts)",
                    crate::domain::MAX_BOX_LENGTH,
                    crate::error::compact(side)
                ),
            ));
        }
    }
    let d_max = if big > 0.0 { d_big.max(d_small) } else { d_small };
    // The interaction range of the neighbour list: spine length plus diameter plus skin.
    let range = params.aspect_ratio * d_max + d_max + SimParams::default().skin;
    if !(box_side.is_finite() && range < 0.5 * box_side) {
        return Err(Error::BoxTooSmall {
            range,
            lengths: [box_side; 3],
        });
    }
    let phi0 = params.phi_insert.min(params.phi);
    let compression_steps =
        (params.phi / phi0).ln() / (params.compression_rate * SimParams::default().dt);
    Ok(PreparationPlan {
        box_side,
        compression_steps,
    })
}

/// A random state of `params.n` bidisperse spherocylinders at volume fraction `params.phi`, in a
/// cubic box, with zero velocities. The same parameters give the same state.
pub fn prepare_random(params: &PrepareParams) -> Result<(ParticleState, LeesEdwardsBox)> {
    prepare_random_until(params, &|| false)
}

/// [`prepare_random`] that asks `stop` every 100 steps and ends with [`Error::Interrupted`]
/// when it says yes.
pub fn prepare_random_until(
    params: &PrepareParams,
    stop: &dyn Fn() -> bool,
) -> Result<(ParticleState, LeesEdwardsBox)> {
    params.validate()?;
    let n = params.n;
    let (diameters, lengths) = shapes(params);
    let volume: f64 = diameters
        .iter()
        .zip(&lengths)
        .map(|(&d, &l)| spherocylinder_volume(d, l))
        .sum();
    let phi0 = params.phi_insert.min(params.phi);
    let l0 = (volume / phi0).cbrt();
    let mut rng = ChaCha8Rng::seed_from_u64(params.seed);
    let (positions, quaternions) = insert_random(&diameters, &lengths, l0, &mut rng, stop)?;
    let dyn_params = SimParams {
        mu: 0.0,
        shear_rate: 0.0,
        ..SimParams::default()
    };
    let state = ParticleState::from_arrays(
        &positions,
        &quaternions,
        &diameters,
        &lengths,
        None,
        None,
        dyn_params.mass,
    )?;
    let mut sim = Simulation::new(state, [l0; 3], dyn_params)?;
    // Every step ends damped (in the step's own passes over the particles).
    sim.set_velocity_damping((-params.damping * dyn_params.dt).exp())?;
    // Compress: each step scales lengths by (1 + rate dt)^(-1/3).
    let per_step = (params.compression_rate * dyn_params.dt).exp();
    let mut phi = phi0;
    let interrupted = || Error::Interrupted {
        during: "the preparation",
    };
    let mut factors = Vec::with_capacity(100);
    while phi < params.phi {
        // The next 100 steps' scale factors, run in one go.
        factors.clear();
        while phi < params.phi && factors.len() < 100 {
            let next = (phi * per_step).min(params.phi);
            factors.push((phi / next).cbrt());
            phi = next;
        }
        sim.run_scaling(&factors)?;
        if phi < params.phi && stop() {
            return Err(interrupted());
        }
    }
    let mut relax = 0;
    match params.relaxation {
        Relaxation::Damped => {
            while relax < params.max_relax_steps {
                if stop() {
                    return Err(interrupted());
                }
                // 100 steps, the last one recorded for the kinetic energy.
                sim.run(100)?;
                relax += 100;
                let e = sim.observe()?.energies;
                if (e.translational + e.rotational) / (n as f64) < params.relax_kinetic_energy {
                    break;
                }
            }
        }
        Relaxation::Fire => {
            // From rest at the run's time step, restored at the end.
            sim.set_velocity_damping(1.0)?;
            sim.damp_velocities(0.0);
            let base = dyn_params.dt;
            let mut state = FireState::start(base);
            while relax < params.max_relax_steps {
                if relax % 100 == 0 && stop() {
                    return Err(interrupted());
                }
                // The kinetic energy of every 100th step (before FIRE's stops).
                let check = (relax + 1) % 100 == 0;
                let ke = fire::step(&mut sim, &mut state, fire::DEFAULT_DT_MAX_FACTOR, check)?;
                relax += 1;
                if ke.is_some_and(|ke| ke < params.relax_kinetic_energy) {
                    break;
                }
            }
            sim.set_time_step(base)?;
        }
    }
    let state = sim.state().at_rest();
    let bx = LeesEdwardsBox::new(sim.domain().lengths(), 0.0)?;
    Ok((state, bx))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Random sequential addition written plainly: the same draws, every placed particle
    /// tested by the full distance, in insertion order; no grid, no bound.
    fn insert_plainly(diameters: &[f64], lengths: &[f64], l: f64, rng: &mut impl Rng) -> (Vec<[f64; 3]>, Vec<[f64; 4]>) {
        let n = diameters.len();
        let bx = LeesEdwardsBox::new([l; 3], 0.0).unwrap();
        let mut order: Vec<usize> = (0..n).collect();
        order.sort_by(|&a, &b| diameters[b].total_cmp(&diameters[a]));
        let mut pos = vec![[0.0; 3]; n];
        let mut quat = vec![[0.0; 4]; n];
        let mut done: Vec<(usize, Vector3<f64>, Vector3<f64>)> = Vec::new();
        for &p in &order {
            loop {
                let r = Vector3::new(rng.random::<f64>() * l, rng.random::<f64>() * l, rng.random::<f64>() * l);
                let q = random_quaternion(rng);
                let u = axis_of(&q);
                let hit = done.iter().any(|(k, rk, uk)| {
                    let (d, _) = bx.minimum_image(&(r - rk));
                    distance_segment_segment_rel(&d, &u, 0.5 * lengths[p], uk, 0.5 * lengths[*k]) < 0.5 * (diameters[p] + diameters[*k])
                });
                if !hit {
                    done.push((p, r, u));
                    pos[p] = r.into();
                    quat[p] = [q.w, q.i, q.j, q.k];
                    break;
                }
            }
        }
        (pos, quat)
    }

    /// The grid insertion (cells of chained particles, the centre-distance bound) places every
    /// particle where the plain addition with the same draws does, bit for bit, for spheres and
    /// spherocylinders of two sizes, on a grid of several cells per axis.
    #[test]
    fn grid_insertion_places_what_plain_sequential_addition_places() {
        for ar in [0.0, 1.0, 2.5] {
            let n = 700;
            let diameters: Vec<f64> = (0..n).map(|i| if i % 2 == 0 { 1.0 } else { 1.4 }).collect();
            let lengths: Vec<f64> = diameters.iter().map(|d| ar * d).collect();
            let volume: f64 = diameters
                .iter()
                .zip(&lengths)
                .map(|(d, len)| PI * d * d * (len / 4.0 + d / 6.0))
                .sum();
            let l = (volume / 0.3).cbrt();
            let reach = 1.4 * ar + 1.4;
            assert!(crate::neighbor::cell_dims([l; 3], reach, n)[0] >= 3, "AR {ar}: the grid path is not taken");
            let mut a = ChaCha8Rng::seed_from_u64(11);
            let (pos, quat) = insert_random(&diameters, &lengths, l, &mut a, &|| false).unwrap();
            let mut b = ChaCha8Rng::seed_from_u64(11);
            let (pos_plain, quat_plain) = insert_plainly(&diameters, &lengths, l, &mut b);
            assert_eq!(pos, pos_plain, "AR {ar}: positions");
            assert_eq!(quat, quat_plain, "AR {ar}: orientations");
        }
    }
}
