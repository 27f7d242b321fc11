//! Isotropic compression-decompression cycle without shear, and the jamming density.
//!
//! The volume fraction goes from `phi_min` up to `phi_max` and back in steps of `phi_step`
//! (the last step up and down shortened to land on the ends). At each stage the box and every
//! position are scaled affinely to the new `phi` in one step, then the system relaxes, with the
//! contact law of the shear runs, until it is at rest and in force balance: the kinetic energy
//! per particle below `relax_kinetic_energy`, and the largest net force on a particle below
//! `relax_force_ratio` times the mean normal contact force (true without contacts); with
//! `fire`, times `jammed_pressure D_s^2` where that is larger (the forces of a network below
//! the jamming threshold: FIRE leaves an unjammed stage with overlaps of 1e-30 or so, whose
//! forces no relative test balances). Kinetic energy alone is not enough: a state that starts at rest with unbalanced
//! overlaps has almost none at first. Torques are not part of the test: the overlap of two
//! spherocylinders side by side has a kink at parallel spines (tilting either way brings an end
//! closer), so a packing at rest with such a contact carries a one-sided torque of about
//! `k_n delta L / 2` that no relaxation removes. After `max_relax_steps` steps the stage is
//! reported as not converged. Each stage records the pressure, the coordination number with and
//! without rattlers, side and end contacts.
//!
//! Two relaxations ([`Relaxation`]), both protocol devices that are not part of the shear
//! physics:
//! - `damped` (the default, and what every run file without the key did): a velocity damping
//!   `v, J *= exp(-damping dt)` per step on top of the contact dissipation, as in the
//!   preparation. Near jamming its slowest modes relax in far more steps than any cap allows.
//! - `fire`: FIRE ([`crate::protocol::fire`]) on the translations, each stage started at rest
//!   with the run's `dt`, the time step growing up to `fire_dt_max` times it while the motion
//!   goes downhill; each particle's rotation is mixed towards its torque with the same weight
//!   and stopped on its own where the torque opposes it, so that a particle rocking across the
//!   kink of a side-by-side contact does not stop the whole system. The run's `dt` is restored
//!   at the end of every stage.
//!
//! Jamming density: on the decompression branch the pressure of the linear contacts vanishes
//! linearly at `phi_c`. Among the stages with `p > jammed_pressure`, the two of lowest `phi`
//! are extrapolated linearly to `p = 0`; the result is kept inside the interval between the
//! lowest jammed stage and the highest unjammed one below it (the midpoint of that interval
//! when only one jammed stage exists). No estimate is given if the branch never unjams.

use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};
use crate::observables::{contact_stats, coordination_without_rattlers};
use crate::params::SimParams;
use crate::protocol::PHI_MAX;
use crate::protocol::fire::FireState;
use crate::protocol::sample::RunSink;
use crate::simulation::Simulation;

/// Most stages of one branch of a cycle (`(phi_max - phi_min) / phi_step`).
pub const MAX_STAGES_PER_BRANCH: usize = 100_000;

/// How a stage relaxes (see the module doc).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Relaxation {
    /// Velocity damping at rate `damping`.
    #[default]
    Damped,
    /// FIRE with the time step up to `fire_dt_max` times the run's.
    Fire,
}

impl Relaxation {
    /// Every relaxation.
    pub const ALL: [Relaxation; 2] = [Relaxation::Damped, Relaxation::Fire];

    /// Its name, as configurations spell it.
    pub fn name(self) -> &'static str {
        match self {
            Relaxation::Damped => "damped",
            Relaxation::Fire => "fire",
        }
    }

    /// The relaxation named `name`, if any.
    pub fn from_name(name: &str) -> Option<Relaxation> {
        Relaxation::ALL.into_iter().find(|r| r.name() == name)
    }
}

/// Parameters of [`CompressRun`].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct CompressParams {
    /// Lowest volume fraction (the start and end of the cycle). Default 0.64.
    pub phi_min: f64,
    /// Highest volume fraction. Default 0.74.
    pub phi_max: f64,
    /// Increment of phi between stages. Default 0.005.
    pub phi_step: f64,
    /// A stage is relaxed when the kinetic energy per particle is below this, in `k_n D_s^2`.
    /// Default 1e-12.
    pub relax_kinetic_energy: f64,
    /// A stage is in force balance when the largest net force on a particle is below this
    /// fraction of the mean normal contact force. Default 1e-3.
    pub relax_force_ratio: f64,
    /// Step cap per stage. Default 200000.
    pub max_relax_steps: u64,
    /// How each stage relaxes: `damped` or `fire`. Default `damped`.
    pub relaxation: Relaxation,
    /// Velocity damping rate of the `damped` relaxation, in `1/t`. Default 0.1.
    pub damping: f64,
    /// Largest time step of the `fire` relaxation, as a multiple of the run's `dt` (at most a
    /// twentieth of the contact time in all, the limit of `dt`). Default 10.
    pub fire_dt_max: f64,
    /// Steps between two kinetic-energy checks. Default 100.
    pub check_every: u64,
    /// A stage is jammed when its pressure exceeds this, in `k_n / D_s`. Default 1e-6.
    pub jammed_pressure: f64,
    /// Particles with fewer contacts than this (iteratively) are rattlers. Default 4 (d + 1).
    pub rattler_contacts: u32,
}

impl Default for CompressParams {
    fn default() -> Self {
        CompressParams {
            phi_min: 0.64,
            phi_max: 0.74,
            phi_step: 0.005,
            relax_kinetic_energy: 1e-12,
            relax_force_ratio: 1e-3,
            max_relax_steps: 200_000,
            relaxation: Relaxation::Damped,
            damping: 0.1,
            fire_dt_max: crate::protocol::fire::DEFAULT_DT_MAX_FACTOR,
            check_every: 100,
            jammed_pressure: 1e-6,
            rattler_contacts: 4,
        }
    }
}

impl CompressParams {
    /// Checks every field.
    pub fn validate(&self) -> Result<()> {
        if !(self.phi_min > 0.0 && self.phi_min < self.phi_max) {
            return Err(Error::invalid(
                "compress.phi_min",
                self.phi_min,
                format!(
                    "0 < phi_min < `compress.phi_max` = {}",
                    crate::error::compact(self.phi_max)
                ),
            ));
        }
        if self.phi_max.is_nan() || self.phi_max > PHI_MAX {
            return Err(Error::invalid(
                "compress.phi_max",
                self.phi_max,
                format!("phi_min < phi_max <= {PHI_MAX}"),
            ));
        }
        let span = self.phi_max - self.phi_min;
        if !(self.phi_step > 0.0
            && self.phi_step <= span
            && span / self.phi_step <= MAX_STAGES_PER_BRANCH as f64)
        {
            return Err(Error::invalid(
                "compress.phi_step",
                self.phi_step,
                format!(
                    "(`compress.phi_max` - `compress.phi_min`) / {MAX_STAGES_PER_BRANCH} <= phi_step <= phi_max - phi_min = {}",
                    crate::error::compact(span)
                ),
            ));
        }
        if !(self.relax_kinetic_energy.is_finite() && self.relax_kinetic_energy > 0.0) {
            return Err(Error::invalid(
                "compress.relax_kinetic_energy",
                self.relax_kinetic_energy,
                "a finite number > 0",
            ));
        }
        if !(self.relax_force_ratio.is_finite() && self.relax_force_ratio > 0.0) {
            return Err(Error::invalid(
                "compress.relax_force_ratio",
                self.relax_force_ratio,
                "a finite number > 0",
            ));
        }
        if self.max_relax_steps == 0 {
            return Err(Error::invalid("compress.max_relax_steps", 0, "at least 1 step"));
        }
        if self.check_every == 0 {
            return Err(Error::invalid("compress.check_every", 0, "at least 1 step"));
        }
        if !(self.damping.is_finite() && self.damping >= 0.0) {
            return Err(Error::invalid(
                "compress.damping",
                self.damping,
                "a finite rate >= 0",
            ));
        }
        if !(self.fire_dt_max.is_finite() && self.fire_dt_max >= 1.0) {
            return Err(Error::invalid(
                "compress.fire_dt_max",
                self.fire_dt_max,
                "a finite multiple >= 1 of `dt`",
            ));
        }
        if !(self.jammed_pressure.is_finite() && self.jammed_pressure > 0.0) {
            return Err(Error::invalid(
                "compress.jammed_pressure",
                self.jammed_pressure,
                "a finite number > 0",
            ));
        }
        Ok(())
    }

    /// Checks every field, and the largest FIRE time step against the limit of `dt` for the
    /// run's `dynamics` (a twentieth of the contact time).
    pub fn validate_for(&self, dynamics: &SimParams) -> Result<()> {
        self.validate()?;
        if self.relaxation == Relaxation::Fire {
            let limit = dynamics.contact_time() / 20.0 / dynamics.dt;
            if self.fire_dt_max > limit {
                return Err(Error::invalid(
                    "compress.fire_dt_max",
                    self.fire_dt_max,
                    format!(
                        "1 <= fire_dt_max <= {} (a twentieth of the contact time over `dt` = {})",
                        crate::error::compact((limit * 100.0).floor() / 100.0),
                        crate::error::compact(dynamics.dt)
                    ),
                ));
            }
        }
        Ok(())
    }

    /// The volume fractions of the stages: up from `phi_min` to `phi_max`, then back down.
    pub fn stages(&self) -> Vec<f64> {
        let n = ((self.phi_max - self.phi_min) / self.phi_step - 1e-9).ceil() as usize;
        let up: Vec<f64> = (0..=n)
            .map(|k| (self.phi_min + k as f64 * self.phi_step).min(self.phi_max))
            .collect();
        let mut all = up.clone();
        all.extend(up.iter().rev().skip(1));
        all
    }
}

/// The relaxed state at one stage of the cycle.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Stage {
    /// Volume fraction.
    pub phi: f64,
    /// Whether phi was increasing (compression branch).
    pub compressing: bool,
    /// Pressure `tr P / 3`.
    pub pressure: f64,
    /// Mean coordination number, all particles.
    pub coordination: f64,
    /// Mean coordination number without rattlers.
    pub coordination_no_rattlers: f64,
    /// Number of rattlers.
    pub rattlers: usize,
    /// Side contacts per particle.
    pub side_per_particle: f64,
    /// End contacts per particle.
    pub end_per_particle: f64,
    /// Kinetic energy per particle at the end of relaxation (with `fire`, of the last step
    /// before its steering).
    pub kinetic_energy: f64,
    /// Relaxation steps taken.
    pub relax_steps: u64,
    /// Whether the stage came to rest in force balance (the module doc's test) before the step
    /// cap.
    pub converged: bool,
    /// Simulation step at the end of the stage.
    pub step: u64,
}

/// A compression-decompression cycle in progress.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CompressRun {
    /// Parameters.
    pub params: CompressParams,
    /// Index of the stage in progress.
    pub stage: usize,
    /// Relaxation steps done in it.
    pub relax_steps: u64,
    /// Whether its box scaling has been applied.
    pub scaled: bool,
    /// Finished stages.
    pub done: Vec<Stage>,
    /// The FIRE relaxation of the stage in progress (unused by `damped`; absent, so unused, in
    /// checkpoints of earlier versions, which knew only `damped`).
    #[serde(default)]
    pub fire: FireState,
}


/// Whether the largest net force on a particle is below `ratio` times the mean normal contact
/// force of the recorded contacts, or times `floor` where that is larger (true without
/// contacts: nothing pushes).
fn force_balanced(sim: &Simulation, ratio: f64, floor: f64) -> Result<bool> {
    let contacts = sim.contacts()?;
    if contacts.is_empty() {
        return Ok(true);
    }
    let mean = contacts.iter().map(|c| c.normal_force.abs()).sum::<f64>() / contacts.len() as f64;
    let max = sim
        .state
        .forces()
        .iter()
        .map(|f| f.norm())
        .fold(0.0_f64, f64::max);
    Ok(max <= ratio * mean.max(floor))
}

impl CompressRun {
    /// A cycle not yet started. The simulation it drives must start at `phi_min` with shear
    /// rate 0.
    pub fn new(params: CompressParams) -> Result<Self> {
        params.validate()?;
        Ok(CompressRun {
            params,
            stage: 0,
            relax_steps: 0,
            scaled: false,
            done: Vec::new(),
            fire: FireState::default(),
        })
    }

    /// Stages done and total.
    pub fn progress(&self) -> (usize, usize) {
        (self.done.len(), self.params.stages().len())
    }

    /// Whether every stage is done.
    pub fn finished(&self) -> bool {
        self.done.len() >= self.params.stages().len()
    }

    /// Advances at most `max_steps` steps. Returns whether the cycle is finished.
    pub fn advance(
        &mut self,
        sim: &mut Simulation,
        max_steps: u64,
        sink: &mut dyn RunSink,
    ) -> Result<bool> {
        if sim.params().shear_rate != 0.0 {
            return Err(Error::invalid(
                "shear_rate",
                sim.params().shear_rate,
                "0 for a compression cycle",
            ));
        }
        let p = self.params;
        let fire = p.relaxation == Relaxation::Fire;
        if fire && self.fire.base_dt == 0.0 {
            // Before the first stage, at the run's own time step (later, the stage's).
            p.validate_for(sim.params())?;
        }
        let before = sim.velocity_damping();
        if !fire {
            // Every step ends damped, in the step's own passes; set back when this call ends.
            sim.set_velocity_damping((-p.damping * sim.params().dt).exp())?;
        }
        let done = self.relax(sim, max_steps, sink, fire);
        sim.set_velocity_damping(before)?;
        done?;
        Ok(self.finished())
    }

    /// The stages' steps, at most `max_steps` (see [`CompressRun::advance`]).
    fn relax(
        &mut self,
        sim: &mut Simulation,
        max_steps: u64,
        sink: &mut dyn RunSink,
        fire: bool,
    ) -> Result<()> {
        let stages = self.params.stages();
        let p = self.params;
        let mut left = max_steps;
        while left > 0 && !self.finished() {
            let target = stages[self.stage];
            if !self.scaled {
                let phi = sim.volume_fraction();
                if (phi - target).abs() > 1e-12 * target {
                    sim.scale_box((phi / target).cbrt())?;
                }
                if fire {
                    // Every stage starts at rest, with the run's own time step.
                    let base = if self.fire.base_dt > 0.0 {
                        self.fire.base_dt
                    } else {
                        sim.params().dt
                    };
                    sim.damp_velocities(0.0);
                    sim.set_time_step(base)?;
                    self.fire = FireState::start(base);
                }
                self.scaled = true;
            }
            let check = (self.relax_steps + 1) % p.check_every == 0
                || self.relax_steps + 1 == p.max_relax_steps;
            // FIRE's stops zero velocities: its kinetic energy is that of the step, before them.
            let ke_of_step = if fire {
                crate::protocol::fire::step(sim, &mut self.fire, p.fire_dt_max, check)?
            } else {
                if check {
                    sim.step_recording()?;
                } else {
                    sim.step()?;
                }
                None
            };
            self.relax_steps += 1;
            left -= 1;
            if check {
                crate::protocol::sample::check_stability(sim, 0.5)?;
                let ke = ke_of_step.unwrap_or_else(|| sim.kinetic_energy_per_particle());
                // The floor is FIRE's: `damped` keeps the test its run files were made with.
                let floor = if fire { p.jammed_pressure } else { 0.0 };
                let converged =
                    ke < p.relax_kinetic_energy && force_balanced(sim, p.relax_force_ratio, floor)?;
                if converged || self.relax_steps >= p.max_relax_steps {
                    if fire {
                        sim.set_time_step(self.fire.base_dt)?;
                    }
                    self.finish_stage(sim, target, ke, converged)?;
                    let stage = *self.done.last().expect("just pushed");
                    let step = sim.step_count();
                    sink.stage(sim, &stage)
                        .and_then(|_| sink.snapshot(sim))
                        .map_err(|message| Error::Output { step, message })?;
                }
            }
        }
        Ok(())
    }

    fn finish_stage(&mut self, sim: &Simulation, phi: f64, ke: f64, converged: bool) -> Result<()> {
        let contacts = sim.contacts()?;
        let n = sim.particle_count();
        let stats = contact_stats(contacts, n);
        let (z, rattlers) =
            coordination_without_rattlers(contacts, n, self.params.rattler_contacts);
        let pressure =
            crate::observables::pressure_tensor(&sim.state, sim.domain(), contacts).pressure();
        let up = self.params.stages().len().div_ceil(2);
        self.done.push(Stage {
            phi,
            compressing: self.stage < up,
            pressure,
            coordination: stats.coordination,
            coordination_no_rattlers: z,
            rattlers,
            side_per_particle: stats.side_per_particle,
            end_per_particle: stats.end_per_particle,
            kinetic_energy: ke,
            relax_steps: self.relax_steps,
            converged,
            step: sim.step_count(),
        });
        self.stage += 1;
        self.relax_steps = 0;
        self.scaled = false;
        Ok(())
    }

    /// Jamming density from the decompression branch (see the module doc), if it unjams.
    pub fn jamming_density(&self) -> Option<f64> {
        let phi: Vec<f64> = self.done.iter().map(|s| s.phi).collect();
        let pressure: Vec<f64> = self.done.iter().map(|s| s.pressure).collect();
        let compressing: Vec<bool> = self.done.iter().map(|s| s.compressing).collect();
        jamming_density(&phi, &pressure, &compressing, self.params.jammed_pressure)
    }
}

/// The jamming density of a compression-decompression cycle from its stages in the order they
/// ran (the rule of the module doc): the decompression branch is the top stage (the last one
/// compressing) followed by every decompressing stage; going down it, the first stage with
/// `pressure <= jammed_pressure` is `free` and the one before it `jam`. The two lowest jammed
/// stages are extrapolated linearly to `p = 0` and the estimate is clamped to
/// `[phi_free, phi_jam]`; with one jammed stage (or a degenerate extrapolation), the midpoint.
/// `None` when the branch never unjams or is unjammed at its top. The slices must have one
/// entry per stage.
pub fn jamming_density(
    phi: &[f64],
    pressure: &[f64],
    compressing: &[bool],
    jammed_pressure: f64,
) -> Option<f64> {
    let n = phi.len().min(pressure.len()).min(compressing.len());
    let mut down: Vec<usize> = (0..n).filter(|&k| !compressing[k]).collect();
    if let Some(top) = (0..n).rev().find(|&k| compressing[k]) {
        down.insert(0, top);
    }
    // Down the branch: find the first unjammed stage after a jammed one.
    let k = down.iter().position(|&s| pressure[s] <= jammed_pressure)?;
    if k == 0 {
        return None;
    }
    let (jam, free) = (down[k - 1], down[k]);
    let est = if k >= 2 {
        let (a, b) = (down[k - 2], down[k - 1]);
        phi[b] - pressure[b] * (phi[a] - phi[b]) / (pressure[a] - pressure[b])
    } else {
        f64::NAN
    };
    let (lo, hi) = (phi[free].min(phi[jam]), phi[free].max(phi[jam]));
    Some(if est.is_finite() {
        est.clamp(lo, hi)
    } else {
        0.5 * (phi[free] + phi[jam])
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn relaxation_names_are_the_configuration_names() {
        use serde::de::IntoDeserializer;
        for r in Relaxation::ALL {
            let de: serde::de::value::StrDeserializer<'_, serde::de::value::Error> =
                r.name().into_deserializer();
            assert_eq!(Relaxation::deserialize(de).unwrap(), r);
            assert_eq!(Relaxation::from_name(r.name()), Some(r));
        }
        assert_eq!(Relaxation::from_name("annealed"), None);
    }

    /// Frictionless particles of diameter 1 and spine `length` at rest in a cubic box of `side`,
    /// relaxed by `relaxation` through the first stage of a cycle that starts at their phi.
    fn first_stage(
        positions: &[[f64; 3]],
        quaternions: &[[f64; 4]],
        length: f64,
        side: f64,
        relaxation: Relaxation,
    ) -> (Stage, Simulation) {
        use crate::params::SimParams;
        use crate::state::ParticleState;
        let n = positions.len();
        let state = ParticleState::from_arrays(
            positions,
            quaternions,
            &vec![1.0; n],
            &vec![length; n],
            None,
            None,
            1.0,
        )
        .unwrap();
        let params = SimParams {
            mu: 0.0,
            shear_rate: 0.0,
            ..SimParams::default()
        };
        let mut sim = Simulation::new(state, [side; 3], params).unwrap();
        let phi = sim.volume_fraction();
        let mut run = CompressRun::new(CompressParams {
            phi_min: phi,
            phi_max: phi * 1.001,
            phi_step: phi * 0.0005,
            relaxation,
            ..Default::default()
        })
        .unwrap();
        while run.done.is_empty() {
            run.advance(&mut sim, 1000, &mut crate::protocol::NullSink).unwrap();
        }
        (run.done[0], sim)
    }

    /// Regression: a stage that starts at rest with a small unbalanced overlap has almost no
    /// kinetic energy at the first check and was reported relaxed, overlap and all.
    #[test]
    fn at_rest_start_with_an_overlap_is_not_relaxed() {
        let (first, _) = first_stage(
            &[[2.0, 2.5, 2.5], [3.0 - 1e-7, 2.5, 2.5]],
            &[[1.0, 0.0, 0.0, 0.0]; 2],
            0.0,
            5.0,
            Relaxation::Damped,
        );
        assert!(first.converged);
        assert!(
            first.relax_steps > 100,
            "relaxed after {} steps",
            first.relax_steps
        );
        // The overlap's pressure at the start is 1e-7 / (3 V) = 2.7e-10.
        assert!(
            first.pressure < 1e-14,
            "p = {} once relaxed",
            first.pressure
        );
    }

    /// Three tilted AR = 0.5 particles pressed together: FIRE brings them to rest and apart,
    /// in fewer steps than the damped relaxation, and hands the run's time step back. Their last
    /// overlaps are some 1e-31: below the force floor, which the test of force balance needs
    /// (relative to the mean contact force alone, it was never met).
    #[test]
    fn fire_relaxes_tilted_overlapping_particles() {
        use crate::params::SimParams;
        let tilt = |a: f64| {
            let h = 0.5 * a;
            [h.cos(), 0.0, h.sin(), 0.0]
        };
        let run = |relaxation| {
            let (stage, sim) = first_stage(
                &[[2.0, 2.5, 2.5], [2.8, 2.6, 2.5], [2.4, 3.3, 2.4]],
                &[tilt(0.3), tilt(1.1), tilt(-0.7)],
                0.5,
                6.0,
                relaxation,
            );
            let largest = sim.state.forces().iter().map(|f| f.norm()).fold(0.0, f64::max);
            (stage, sim.params().dt, largest)
        };
        let (fire, dt, force) = run(Relaxation::Fire);
        let (damped, _, _) = run(Relaxation::Damped);
        assert!(fire.converged && damped.converged, "{fire:?} {damped:?}");
        assert!(force < 1e-9, "largest net force {force}");
        assert!(fire.pressure < 1e-12 && fire.kinetic_energy < 1e-12, "{fire:?}");
        assert_eq!(dt, SimParams::default().dt, "the run's dt is restored");
        assert!(fire.relax_steps < damped.relax_steps, "{fire:?} {damped:?}");
    }

    #[test]
    fn fire_dt_max_beyond_the_limit_of_dt_is_refused() {
        use crate::params::SimParams;
        let p = CompressParams {
            relaxation: Relaxation::Fire,
            fire_dt_max: 12.0,
            ..Default::default()
        };
        let e = p.validate_for(&SimParams::default()).unwrap_err().to_string();
        assert!(e.contains("compress.fire_dt_max") && e.contains("11.17"), "{e}");
        assert!(CompressParams { fire_dt_max: 11.0, ..p }.validate_for(&SimParams::default()).is_ok());
        let e = CompressParams { fire_dt_max: 0.5, ..p }.validate().unwrap_err().to_string();
        assert!(e.contains("compress.fire_dt_max"), "{e}");
        // The damped relaxation does not use it.
        assert!(CompressParams { relaxation: Relaxation::Damped, ..p }.validate_for(&SimParams::default()).is_ok());
    }

    #[test]
    fn stages_go_up_and_back() {
        let p = CompressParams {
            phi_min: 0.6,
            phi_max: 0.62,
            phi_step: 0.008,
            ..Default::default()
        };
        let s = p.stages();
        let want = [0.6, 0.608, 0.616, 0.62, 0.616, 0.608, 0.6];
        assert_eq!(s.len(), want.len());
        for (a, b) in s.iter().zip(want) {
            assert!((a - b).abs() < 1e-12, "{s:?}");
        }
    }

    #[test]
    fn jamming_density_extrapolates_the_decompression_branch() {
        let stage = |phi: f64, compressing, pressure| Stage {
            phi,
            compressing,
            pressure,
            coordination: 0.0,
            coordination_no_rattlers: 0.0,
            rattlers: 0,
            side_per_particle: 0.0,
            end_per_particle: 0.0,
            kinetic_energy: 0.0,
            relax_steps: 0,
            converged: true,
            step: 0,
        };
        let mut run = CompressRun::new(CompressParams::default()).unwrap();
        // p = 0.5 (phi - 0.655) above phi_c = 0.655.
        let p = |phi: f64| (0.5 * (phi - 0.655)).max(0.0);
        for phi in [0.64, 0.65, 0.66, 0.67] {
            run.done.push(stage(phi, true, p(phi)));
        }
        for phi in [0.66, 0.65, 0.64] {
            run.done.push(stage(phi, false, p(phi)));
        }
        let phic = run.jamming_density().unwrap();
        assert!((phic - 0.655).abs() < 1e-12, "{phic}");
    }
}
