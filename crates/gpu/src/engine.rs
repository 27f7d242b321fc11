//! A single device-backed system that the core protocols drive ([`Engine`]), and the views of
//! the systems of a batched ensemble that let many protocols share one set of dispatches.

use std::sync::Arc;

use spherocyl_core::protocol::{BETA_BINS, Engine, Sample};
use spherocyl_core::{Error, SimParams, Simulation};

use crate::context::GpuContext;
use crate::ensemble::{EnsembleOptions, GpuEnsemble, GpuObservation};
use crate::error::GpuError;

impl From<GpuError> for Error {
    fn from(e: GpuError) -> Self {
        match e {
            GpuError::Core(c) => c,
            GpuError::Unstable { step, reason, .. } => Error::Unstable { step, reason },
            other => Error::Backend {
                backend: "gpu",
                message: other.to_string(),
            },
        }
    }
}

/// Turns a device observation into a sample, after the stability checks of
/// `protocol::sample::check_stability`.
fn checked_sample(
    o: &GpuObservation,
    max_overlap: f64,
    bins: usize,
    volume_fraction: f64,
    box_ly: f64,
) -> spherocyl_core::Result<(Sample, Vec<f64>)> {
    let step = o.observation.step;
    if o.nonfinite {
        return Err(Error::Unstable {
            step,
            reason: "a particle has a non-finite position, velocity or angular momentum".into(),
        });
    }
    if o.max_overlap_ratio > max_overlap {
        return Err(Error::Unstable {
            step,
            reason: format!(
                "an overlap of {:.4} of the smaller diameter of its pair (more than {max_overlap}): lower the shear rate or dt",
                o.max_overlap_ratio
            ),
        });
    }
    if bins != BETA_BINS {
        return Err(Error::invalid(
            "bins",
            bins,
            format!("{BETA_BINS} (the device histogram's bins)"),
        ));
    }
    Ok((
        Sample::from_observation(&o.observation, volume_fraction, box_ly),
        o.beta_xy_histogram.clone(),
    ))
}

fn fixed_box() -> Error {
    Error::invalid(
        "backend",
        "gpu",
        "a fixed box: pressure-controlled shear and compression run on the CPU backend",
    )
}

/// One system on the device, driven by the core protocols through [`Engine`]. It keeps a core
/// [`Simulation`] as a mirror, refreshed from the device only when a snapshot or a checkpoint
/// asks for it.
pub struct GpuSimulation {
    ctx: Arc<GpuContext>,
    options: EnsembleOptions,
    ensemble: GpuEnsemble,
    mirror: Simulation,
    /// Whether the mirror holds the device's current state.
    mirror_current: bool,
    /// Whether the mirror's contacts are those of the current step (after a set-up on the CPU).
    mirror_recorded: bool,
    last: Option<GpuObservation>,
    volume_fraction: f64,
}

impl std::fmt::Debug for GpuSimulation {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("GpuSimulation")
            .field("ensemble", &self.ensemble)
            .field("step", &self.ensemble.step_count(0))
            .finish()
    }
}

impl GpuSimulation {
    /// Copies `sim` to the device.
    pub fn new(ctx: Arc<GpuContext>, sim: Simulation, options: EnsembleOptions) -> crate::Result<Self> {
        let ensemble = GpuEnsemble::new(&ctx, &[&sim], options)?;
        Ok(GpuSimulation {
            ctx,
            options,
            ensemble,
            volume_fraction: sim.volume_fraction(),
            mirror_recorded: sim.contacts().is_ok(),
            mirror: sim,
            mirror_current: true,
            last: None,
        })
    }

    /// The ensemble of one system underneath.
    pub fn ensemble(&mut self) -> &mut GpuEnsemble {
        &mut self.ensemble
    }

    /// Accumulated strain.
    pub fn strain(&self) -> f64 {
        self.ensemble.strain(0)
    }

    /// Volume fraction (the box is fixed on the device).
    pub fn volume_fraction(&self) -> f64 {
        self.volume_fraction
    }

    /// Number of particles.
    pub fn len(&self) -> usize {
        self.ensemble.system_len(0)
    }

    /// Whether there is no particle (never).
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    fn stepped(&mut self) {
        self.mirror_current = false;
        self.mirror_recorded = false;
        self.last = None;
    }

    /// The observables of the last step, which must have been recorded.
    pub fn last_observation(&mut self) -> spherocyl_core::Result<spherocyl_core::Observation> {
        Ok(self.observation()?.observation)
    }

    fn observation(&mut self) -> spherocyl_core::Result<&GpuObservation> {
        if self.last.is_none() {
            let o = self.ensemble.observe()?.swap_remove(0);
            self.last = Some(o);
        }
        Ok(self.last.as_ref().expect("set above"))
    }
}

impl Engine for GpuSimulation {
    fn params(&self) -> &SimParams {
        self.ensemble.params(0)
    }
    fn step_count(&self) -> u64 {
        self.ensemble.step_count(0)
    }
    fn add_shear_profile(&mut self) -> spherocyl_core::Result<()> {
        // On the host: the profile and the set-up force evaluation are the core's.
        let mut sim = self.simulation()?.clone();
        sim.add_shear_profile();
        self.ensemble = GpuEnsemble::new(&self.ctx, &[&sim], self.options)?;
        self.mirror = sim;
        self.mirror_current = true;
        self.mirror_recorded = true;
        self.last = None;
        Ok(())
    }
    fn step(&mut self) -> spherocyl_core::Result<()> {
        self.ensemble.step();
        self.stepped();
        Ok(())
    }
    fn step_recording(&mut self) -> spherocyl_core::Result<()> {
        self.ensemble.step_recording();
        self.stepped();
        Ok(())
    }
    fn sample(&mut self, max_overlap: f64, bins: usize) -> spherocyl_core::Result<(Sample, Vec<f64>)> {
        if self.mirror_recorded {
            return self.mirror.sample(max_overlap, bins);
        }
        let (phi, ly) = (self.volume_fraction, self.mirror.domain().lengths()[1]);
        let o = self.observation()?;
        checked_sample(o, max_overlap, bins, phi, ly)
    }
    fn pressure(&mut self) -> spherocyl_core::Result<f64> {
        if self.mirror_recorded {
            return self.mirror.pressure();
        }
        Ok(self.observation()?.observation.pressure())
    }
    fn scale_box_axes(&mut self, _factors: [f64; 3]) -> spherocyl_core::Result<()> {
        Err(fixed_box())
    }
    fn simulation(&mut self) -> spherocyl_core::Result<&Simulation> {
        if !self.mirror_current {
            self.mirror = self.ensemble.download(0)?;
            self.mirror_current = true;
        }
        Ok(&self.mirror)
    }
}

/// A batched ensemble whose systems are driven by protocols of their own, each through a
/// [`SystemView`]. Observations of a recorded step are read back once for all systems.
pub struct GpuBatch {
    ensemble: GpuEnsemble,
    mirrors: Vec<Simulation>,
    mirror_current: Vec<bool>,
    last: Option<Vec<GpuObservation>>,
    volume_fraction: Vec<f64>,
    box_ly: Vec<f64>,
}

impl std::fmt::Debug for GpuBatch {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("GpuBatch").field("ensemble", &self.ensemble).finish()
    }
}

impl GpuBatch {
    /// Copies `systems` to the device as one ensemble.
    pub fn new(ctx: &GpuContext, systems: Vec<Simulation>, options: EnsembleOptions) -> crate::Result<Self> {
        let refs: Vec<&Simulation> = systems.iter().collect();
        let ensemble = GpuEnsemble::new(ctx, &refs, options)?;
        Ok(GpuBatch {
            ensemble,
            mirror_current: vec![true; systems.len()],
            volume_fraction: systems.iter().map(|s| s.volume_fraction()).collect(),
            box_ly: systems.iter().map(|s| s.domain().lengths()[1]).collect(),
            mirrors: systems,
            last: None,
        })
    }

    /// Number of systems.
    pub fn len(&self) -> usize {
        self.mirrors.len()
    }

    /// Whether there is none (never).
    pub fn is_empty(&self) -> bool {
        self.mirrors.is_empty()
    }

    /// The ensemble underneath.
    pub fn ensemble(&mut self) -> &mut GpuEnsemble {
        &mut self.ensemble
    }

    /// Advances every active system by one step, recorded or not.
    pub fn step(&mut self, record: bool) {
        if record {
            self.ensemble.step_recording();
        } else {
            self.ensemble.step();
        }
        self.last = None;
        for (c, b) in self.mirror_current.iter_mut().zip(0..) {
            if self.ensemble.is_active(b) {
                *c = false;
            }
        }
    }

    /// Stops advancing system `b` (its run is over).
    pub fn retire(&mut self, b: usize) -> crate::Result<()> {
        self.ensemble.set_active(b, false)
    }

    /// The engine view of system `b`.
    pub fn view(&mut self, b: usize) -> SystemView<'_> {
        SystemView { batch: self, b }
    }

    fn observations(&mut self) -> spherocyl_core::Result<&[GpuObservation]> {
        if self.last.is_none() {
            self.last = Some(self.ensemble.observe()?);
        }
        Ok(self.last.as_deref().expect("set above"))
    }
}

/// System `b` of a [`GpuBatch`] as an [`Engine`]. Stepping through a view is refused: the
/// batch steps all its systems together ([`GpuBatch::step`]).
pub struct SystemView<'a> {
    batch: &'a mut GpuBatch,
    b: usize,
}

impl Engine for SystemView<'_> {
    fn params(&self) -> &SimParams {
        self.batch.ensemble.params(self.b)
    }
    fn step_count(&self) -> u64 {
        self.batch.ensemble.step_count(self.b)
    }
    fn add_shear_profile(&mut self) -> spherocyl_core::Result<()> {
        Err(Error::invalid(
            "add_shear_profile",
            "a batched system",
            "start each shear run on its CPU simulation before batching",
        ))
    }
    fn step(&mut self) -> spherocyl_core::Result<()> {
        Err(Error::invalid("step", "a batched system", "GpuBatch::step"))
    }
    fn step_recording(&mut self) -> spherocyl_core::Result<()> {
        self.step()
    }
    fn sample(&mut self, max_overlap: f64, bins: usize) -> spherocyl_core::Result<(Sample, Vec<f64>)> {
        let b = self.b;
        let (phi, ly) = (self.batch.volume_fraction[b], self.batch.box_ly[b]);
        let o = &self.batch.observations()?[b];
        checked_sample(o, max_overlap, bins, phi, ly)
    }
    fn pressure(&mut self) -> spherocyl_core::Result<f64> {
        let b = self.b;
        Ok(self.batch.observations()?[b].observation.pressure())
    }
    fn scale_box_axes(&mut self, _factors: [f64; 3]) -> spherocyl_core::Result<()> {
        Err(fixed_box())
    }
    fn simulation(&mut self) -> spherocyl_core::Result<&Simulation> {
        let b = self.b;
        if !self.batch.mirror_current[b] {
            self.batch.mirrors[b] = self.batch.ensemble.download(b)?;
            self.batch.mirror_current[b] = true;
        }
        Ok(&self.batch.mirrors[b])
    }
}
