//! A run without files: advance an engine a number of steps (or a strain), keeping a sample
//! every so many steps in memory. What Python's `Simulation.run` drives through
//! [`crate::driver::drive`].

use spherocyl_core::SimParams;
use spherocyl_core::protocol::{BETA_BINS, Engine, Sample, steps_for_strain, strain_per_step};

use crate::driver::Job;
use crate::error::RunError;
use crate::progress::Progress;

/// Steps of a run given as `steps` or as `strain` (exactly one), by the schedules' own rule
/// ([`steps_for_strain`] at `|gd| dt` per step). At least one step.
pub fn steps_of(steps: Option<u64>, strain: Option<f64>, p: &SimParams) -> Result<u64, RunError> {
    let bad = |field: &'static str, value: String, allowed: &str| {
        RunError::Core(spherocyl_core::Error::invalid(field, value, allowed))
    };
    let total = match (steps, strain) {
        (Some(s), None) => s,
        (None, Some(g)) => {
            if !(g.is_finite() && g > 0.0) {
                return Err(bad("strain", g.to_string(), "a finite strain > 0"));
            }
            let dg = strain_per_step(p).map_err(|_| {
                bad(
                    "strain",
                    g.to_string(),
                    "a run given in strain needs a shear rate != 0; give `steps`",
                )
            })?;
            let needed = (g / dg).round();
            if !(needed < u64::MAX as f64) {
                return Err(bad(
                    "strain",
                    spherocyl_core::compact(g),
                    &format!(
                        "a strain of fewer than 2^64 steps at |shear_rate| dt = {} (this one needs {})",
                        spherocyl_core::compact(dg),
                        spherocyl_core::compact(needed)
                    ),
                ));
            }
            steps_for_strain(g, dg)
        }
        _ => {
            return Err(bad(
                "steps",
                "both or neither of steps and strain".into(),
                "exactly one of `steps` and `strain`",
            ));
        }
    };
    if total == 0 {
        return Err(match strain {
            Some(g) => bad(
                "strain",
                g.to_string(),
                &format!(
                    "at least one step, |shear_rate| dt = {}",
                    p.shear_rate.abs() * p.dt
                ),
            ),
            None => bad("steps", "0".into(), "at least 1"),
        });
    }
    Ok(total)
}

/// `total` steps of `engine`, sampled after every `every`-th step and after the last.
pub struct Sampling<'a> {
    engine: &'a mut (dyn Engine + Send),
    particles: usize,
    total: u64,
    every: u64,
    done: u64,
    /// The samples taken so far.
    pub samples: Vec<Sample>,
}

impl<'a> Sampling<'a> {
    /// A run of `total` steps of `engine` (of `particles` particles), sampled every `every`
    /// steps (at least 1).
    pub fn new(
        engine: &'a mut (dyn Engine + Send),
        particles: usize,
        total: u64,
        every: u64,
    ) -> Result<Self, RunError> {
        if every == 0 {
            return Err(RunError::Core(spherocyl_core::Error::invalid(
                "sample_every",
                0,
                "at least 1 step",
            )));
        }
        Ok(Sampling {
            engine,
            particles,
            total,
            every,
            done: 0,
            samples: Vec::new(),
        })
    }
}

impl Job for Sampling<'_> {
    fn particles(&self) -> usize {
        self.particles
    }

    fn advance(&mut self, steps: u64) -> Result<bool, RunError> {
        let todo = steps.min(self.total - self.done);
        for k in self.done..self.done + todo {
            if (k + 1) % self.every == 0 || k + 1 == self.total {
                self.engine.step_recording()?;
                self.samples
                    .push(self.engine.sample(f64::INFINITY, BETA_BINS)?.0);
            } else {
                self.engine.step()?;
            }
        }
        self.done += todo;
        Ok(self.done >= self.total)
    }

    fn progress(&mut self) -> Result<Progress, RunError> {
        let strain = self.samples.last().map_or(f64::NAN, |s| s.strain);
        Ok(Progress::new(
            self.done,
            self.total,
            self.samples.len(),
            format!("strain {strain:.4}"),
        ))
    }
}
