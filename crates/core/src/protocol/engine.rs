//! What a protocol needs of the engine that advances a system: the CPU [`Simulation`], or a
//! device-backed system (the GPU backend) that keeps its state elsewhere and hands out a core
//! [`Simulation`] only when a snapshot or a checkpoint needs one.

use crate::error::Result;
use crate::observables::beta_xy_histogram;
use crate::params::SimParams;
use crate::protocol::sample::{Sample, check_stability};
use crate::simulation::Simulation;

/// A system that a protocol can drive step by step.
pub trait Engine {
    /// Parameters of the run.
    fn params(&self) -> &SimParams;
    /// Steps done.
    fn step_count(&self) -> u64;
    /// Adds the linear shear profile to the velocities and re-evaluates the forces, recording
    /// the contacts (the start of a shear run).
    fn add_shear_profile(&mut self) -> Result<()>;
    /// Advances one step.
    fn step(&mut self) -> Result<()>;
    /// Advances one step, recording what [`Engine::sample`] reads.
    fn step_recording(&mut self) -> Result<()>;
    /// Advances `steps` steps (nothing for 0), recording the last if `record_last`: the same
    /// trajectory as that many [`Engine::step`]s (the last one [`Engine::step_recording`]),
    /// which is what it does unless the engine has a faster way.
    fn run(&mut self, steps: u64, record_last: bool) -> Result<()> {
        for k in 0..steps {
            if k + 1 == steps && record_last {
                self.step_recording()?;
            } else {
                self.step()?;
            }
        }
        Ok(())
    }
    /// The sample of the current recorded step and its `P(beta_xy)` over `bins` bins, after
    /// checking that the state is finite and no overlap is deeper than `max_overlap` times the
    /// smaller diameter of its pair.
    fn sample(&mut self, max_overlap: f64, bins: usize) -> Result<(Sample, Vec<f64>)>;
    /// Pressure `tr P / 3` of the current recorded step.
    fn pressure(&mut self) -> Result<f64>;
    /// Scales the box axes during the next step ([`Simulation::scale_box_axes`]).
    fn scale_box_axes(&mut self, factors: [f64; 3]) -> Result<()>;
    /// The current state as a core simulation (for snapshots and checkpoints).
    fn simulation(&mut self) -> Result<&Simulation>;
}

impl Engine for Simulation {
    fn params(&self) -> &SimParams {
        Simulation::params(self)
    }
    fn step_count(&self) -> u64 {
        Simulation::step_count(self)
    }
    fn add_shear_profile(&mut self) -> Result<()> {
        Simulation::add_shear_profile(self);
        Ok(())
    }
    fn step(&mut self) -> Result<()> {
        Simulation::step(self)
    }
    fn step_recording(&mut self) -> Result<()> {
        Simulation::step_recording(self)
    }
    /// [`Simulation::run`]: each step's second half kick deferred to the next one's pass.
    fn run(&mut self, steps: u64, record_last: bool) -> Result<()> {
        Simulation::run_steps(self, steps, record_last, None)
    }
    fn sample(&mut self, max_overlap: f64, bins: usize) -> Result<(Sample, Vec<f64>)> {
        check_stability(self, max_overlap)?;
        let (s, _) = Sample::of(self)?;
        Ok((s, beta_xy_histogram(&self.state.axis, bins)))
    }
    fn pressure(&mut self) -> Result<f64> {
        Ok(
            crate::observables::pressure_tensor(&self.state, self.domain(), self.contacts()?)
                .pressure(),
        )
    }
    fn scale_box_axes(&mut self, factors: [f64; 3]) -> Result<()> {
        Simulation::scale_box_axes(self, factors)
    }
    fn simulation(&mut self) -> Result<&Simulation> {
        Ok(self)
    }
}
