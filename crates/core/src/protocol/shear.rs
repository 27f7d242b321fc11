//! Steady shear at fixed volume fraction, or at fixed pressure with a box-height feedback.
//!
//! A [`ShearRun`] is data: its parameters, where it stands and what it has measured. It drives
//! a [`Simulation`] in bounded chunks ([`ShearRun::advance`]), so that a caller can checkpoint
//! between any two chunks; the trajectory does not depend on how the run is chunked.
//!
//! Schedule, in protocol steps `k` counted from the start (`dgamma = |gd| dt` per step): the
//! linear velocity profile is added at `k = 0`; a sample is taken every `sample_interval /
//! dgamma` steps; samples with strain at most `transient` are kept in the time series but left
//! out of the averages; the run ends after `(transient + strain) / dgamma` steps. Snapshots are
//! written at `k = 0`, every `snapshot_interval` strain, and at the end.
//!
//! Pressure control (MODEL.md leaves it to the protocol): every `feedback_every` steps the
//! instantaneous pressure `p = tr P / 3` is measured and the box height and y coordinates are
//! scaled affinely by `exp(c)`, `c = gain * dgamma_fb * (p - p0) / p0`, clamped to
//! `|c| <= max_step`, with `dgamma_fb` the strain between updates. The box dilates when the
//! pressure is too high, so `phi` drifts to the value where the mean pressure is `p0`; the
//! reported `phi` is the average over the measured samples. This is the usual relaxation of a
//! barostat on one box length, as in pressure-controlled sheared jamming studies.

use nalgebra::Matrix3;
use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};
use crate::params::SimParams;
use crate::protocol::Engine;
use crate::protocol::sample::{RunSink, SCALAR_NAMES, Sample, block_average};

/// Number of bins of the time-averaged `P(beta_xy)` histogram over (-90, 90] degrees.
pub const BETA_BINS: usize = 36;

/// Parameters of a steady shear run.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ShearParams {
    /// Strain discarded before measuring. Default 1.
    pub transient: f64,
    /// Strain measured after the transient. Default 3.
    pub strain: f64,
    /// Strain between samples. Default 0.01.
    pub sample_interval: f64,
    /// Strain between snapshots of the particles; 0 writes only the first and last. Default 0.5.
    pub snapshot_interval: f64,
    /// Blocks for the error bars of the averages. Default 10.
    pub blocks: usize,
    /// A contact deeper than this fraction of its smaller diameter stops the run as unstable.
    /// Default 0.3.
    pub max_overlap: f64,
}

impl Default for ShearParams {
    fn default() -> Self {
        ShearParams {
            transient: 1.0,
            strain: 3.0,
            sample_interval: 0.01,
            snapshot_interval: 0.5,
            blocks: 10,
            max_overlap: 0.3,
        }
    }
}

/// Pressure control of [`ShearRun`] (a `pressure-shear` run).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PressureControl {
    /// Target pressure `p0 > 0`, in `k_n / D_s`. Default 1e-3.
    pub pressure: f64,
    /// Relaxation gain per unit strain. Default 1.
    pub gain: f64,
    /// Steps between two feedback updates. Default 10.
    pub feedback_every: u64,
    /// Largest change of `ln Ly` per update. Default 1e-3 (ten times the relative error
    /// that the default gain and interval give; a tighter clamp biases the mean pressure low,
    /// since only fluctuations above the target can be clipped).
    pub max_step: f64,
}

impl Default for PressureControl {
    fn default() -> Self {
        PressureControl {
            pressure: 1e-3,
            gain: 1.0,
            feedback_every: 10,
            max_step: 1e-3,
        }
    }
}

impl PressureControl {
    /// Checks every field.
    pub fn validate(&self) -> Result<()> {
        if !(self.pressure.is_finite() && self.pressure > 0.0) {
            return Err(Error::invalid(
                "pressure_shear.pressure",
                self.pressure,
                "a finite number > 0",
            ));
        }
        if !(self.gain.is_finite() && self.gain > 0.0) {
            return Err(Error::invalid(
                "pressure_shear.gain",
                self.gain,
                "a finite number > 0",
            ));
        }
        if self.feedback_every == 0 {
            return Err(Error::invalid(
                "pressure_shear.feedback_every",
                0,
                "at least 1 step",
            ));
        }
        if !(self.max_step > 0.0 && self.max_step <= 0.01) {
            return Err(Error::invalid(
                "pressure_shear.max_step",
                self.max_step,
                "0 < max_step <= 0.01",
            ));
        }
        Ok(())
    }
}

impl ShearParams {
    /// Checks every field.
    pub fn validate(&self) -> Result<()> {
        if !(self.transient.is_finite() && self.transient >= 0.0) {
            return Err(Error::invalid(
                "shear.transient",
                self.transient,
                "a finite strain >= 0",
            ));
        }
        if !(self.strain.is_finite() && self.strain > 0.0) {
            return Err(Error::invalid(
                "shear.strain",
                self.strain,
                "a finite strain > 0",
            ));
        }
        if !(self.sample_interval.is_finite()
            && self.sample_interval > 0.0
            && self.sample_interval <= self.strain)
        {
            return Err(Error::invalid(
                "shear.sample_interval",
                self.sample_interval,
                format!("0 < interval <= `shear.strain` = {}", self.strain),
            ));
        }
        let snap = self.snapshot_interval;
        if !(snap.is_finite() && (snap == 0.0 || snap >= self.sample_interval)) {
            return Err(Error::invalid(
                "shear.snapshot_interval",
                snap,
                format!(
                    "0 (first and last only) or a strain >= `shear.sample_interval` = {}",
                    self.sample_interval
                ),
            ));
        }
        if self.blocks < 2 {
            return Err(Error::invalid("shear.blocks", self.blocks, "at least 2"));
        }
        if !(self.max_overlap > 0.0 && self.max_overlap <= 1.0) {
            return Err(Error::invalid(
                "shear.max_overlap",
                self.max_overlap,
                "0 < fraction <= 1",
            ));
        }
        Ok(())
    }
}

/// Averages of a finished (or partial) shear run over its measured samples.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ShearResults {
    /// Number of samples averaged.
    pub samples: usize,
    /// Mean of every scalar of [`SCALAR_NAMES`], in that order; for `side_end_ratio` the
    /// ratio of the mean side and end contacts.
    pub mean: Vec<f64>,
    /// Block-averaged standard error of each mean (NaN with too few samples).
    pub error: Vec<f64>,
    /// Time-averaged nematic tensor (row-major).
    pub nematic_tensor: [f64; 9],
    /// `S2`: largest eigenvalue of the time-averaged nematic tensor.
    pub s2: f64,
    /// Block error of `S2` (spread of the blocks' S2).
    pub s2_error: f64,
    /// Director: eigenvector of `S2`, sign chosen with a non-negative x component.
    pub director: [f64; 3],
    /// Time-averaged `P(beta_xy)`, a probability density per degree over [`BETA_BINS`] bins
    /// covering (-90, 90].
    pub beta_xy_histogram: Vec<f64>,
    /// Mean fabric tensor `<n n^T>` (row-major) over the measured samples.
    pub fabric_tensor: [f64; 9],
    /// Block error of each entry of `fabric_tensor`.
    pub fabric_tensor_error: [f64; 9],
}

impl ShearResults {
    /// Mean and error of a named scalar.
    pub fn get(&self, name: &str) -> Option<(f64, f64)> {
        crate::protocol::sample::scalar_index(name).map(|k| (self.mean[k], self.error[k]))
    }
}

/// `mean(a) / mean(b)` and its block error (the spread of the blocks' ratios).
fn ratio_of_means(a: &[f64], b: &[f64], blocks: usize) -> (f64, f64) {
    let ratio = |a: &[f64], b: &[f64]| {
        let (sa, sb) = (a.iter().sum::<f64>(), b.iter().sum::<f64>());
        if sb > 0.0 {
            sa / sb
        } else if sa > 0.0 {
            f64::INFINITY
        } else {
            0.0
        }
    };
    let n = a.len();
    if n == 0 {
        return (f64::NAN, f64::NAN);
    }
    let value = ratio(a, b);
    let nb = blocks.min(n);
    if nb < 2 {
        return (value, f64::NAN);
    }
    let size = n / nb;
    let r: Vec<f64> = (0..nb)
        .map(|k| ratio(&a[k * size..(k + 1) * size], &b[k * size..(k + 1) * size]))
        .collect();
    let rm = r.iter().sum::<f64>() / nb as f64;
    let var = r.iter().map(|v| (v - rm).powi(2)).sum::<f64>() / (nb - 1) as f64;
    (value, (var / nb as f64).sqrt())
}

/// S2 and director of a nematic tensor given row-major.
fn s2_of(t: &[f64; 9]) -> (f64, [f64; 3]) {
    let (s2, d) = crate::observables::s2_and_director(&Matrix3::from_row_slice(t));
    (s2, [d.x, d.y, d.z])
}

/// Strain per step `|gd| dt` of a run with parameters `p`; an error for a rate of 0 (a shear
/// run, or a run given in strain, needs a rate).
pub fn strain_per_step(p: &SimParams) -> Result<f64> {
    let d = p.shear_rate.abs() * p.dt;
    if d > 0.0 {
        Ok(d)
    } else {
        Err(Error::invalid(
            "shear_rate",
            p.shear_rate,
            "a rate != 0 (a run given in strain needs a shear rate)",
        ))
    }
}

/// Steps that cover `strain` at `dgamma` = [`strain_per_step`] per step, the nearest whole
/// number. The one rule of every schedule, plan and strain-given run.
pub fn steps_for_strain(strain: f64, dgamma: f64) -> u64 {
    (strain / dgamma).round() as u64
}

/// A steady shear run (fixed volume, or fixed pressure with [`PressureControl`]).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ShearRun {
    /// Parameters.
    pub params: ShearParams,
    /// Pressure control, for a `pressure-shear` run.
    pub control: Option<PressureControl>,
    /// Step of the simulation at which the protocol started (profile added).
    pub start_step: Option<u64>,
    /// Every sample so far, transient included.
    pub samples: Vec<Sample>,
    /// Sum of the `P(beta_xy)` histograms of the measured samples.
    pub beta_sum: Vec<f64>,
    /// Strain per step `|gd| dt` of the run (set at the start).
    pub dgamma_recorded: f64,
    /// Pressure control: `ln` of the box height over its height at the start.
    #[serde(default)]
    pub ln_height_change: f64,
}

/// Largest change of the box height (either way) that pressure control may make: beyond it the
/// target pressure is out of reach of this system (a box growing without bound, or collapsing).
pub const MAX_HEIGHT_CHANGE: f64 = 100.0;

impl ShearRun {
    /// A run not yet started.
    pub fn new(params: ShearParams, control: Option<PressureControl>) -> Result<Self> {
        params.validate()?;
        if let Some(c) = &control {
            c.validate()?;
        }
        Ok(ShearRun {
            params,
            control,
            start_step: None,
            samples: Vec::new(),
            beta_sum: vec![0.0; BETA_BINS],
            dgamma_recorded: f64::NAN,
            ln_height_change: 0.0,
        })
    }

    fn dgamma(p: &SimParams) -> Result<f64> {
        strain_per_step(p)
    }

    fn steps_for(strain: f64, dgamma: f64) -> u64 {
        steps_for_strain(strain, dgamma)
    }

    /// `(steps between samples, transient steps, total steps, steps between snapshots)`.
    pub fn schedule<E: Engine + ?Sized>(&self, sim: &E) -> Result<(u64, u64, u64, u64)> {
        self.schedule_for(sim.params())
    }

    /// [`ShearRun::schedule`] for a run with parameters `p`.
    pub fn schedule_for(&self, p: &SimParams) -> Result<(u64, u64, u64, u64)> {
        let dg = Self::dgamma(p)?;
        let p = &self.params;
        let every = Self::steps_for(p.sample_interval, dg).max(1);
        let transient = Self::steps_for(p.transient, dg);
        let total = Self::steps_for(p.transient + p.strain, dg).max(1);
        let snap = if p.snapshot_interval > 0.0 {
            Self::steps_for(p.snapshot_interval, dg).max(1)
        } else {
            u64::MAX
        };
        Ok((every, transient, total, snap))
    }

    /// Protocol steps done and total.
    pub fn progress<E: Engine + ?Sized>(&self, sim: &E) -> Result<(u64, u64)> {
        let (_, _, total, _) = self.schedule(sim)?;
        let done = self.start_step.map_or(0, |s| sim.step_count() - s);
        Ok((done, total))
    }

    /// Whether every step is done.
    pub fn finished<E: Engine + ?Sized>(&self, sim: &E) -> Result<bool> {
        let (done, total) = self.progress(sim)?;
        Ok(self.start_step.is_some() && done >= total)
    }

    /// Starts the run if it has not started: adds the velocity profile and takes sample 0 and
    /// snapshot 0 of the initial state.
    pub fn start<E: Engine + ?Sized>(&mut self, sim: &mut E, sink: &mut dyn RunSink) -> Result<()> {
        if self.start_step.is_some() {
            return Ok(());
        }
        sim.add_shear_profile()?;
        self.dgamma_recorded = Self::dgamma(sim.params())?;
        let s = sim.step_count();
        self.start_step = Some(s);
        // The initial state is sample 0 (never averaged) and snapshot 0, so that every
        // snapshot has a sample at the same index (as MDAnalysis assumes).
        let (first, _) = sim.sample(f64::INFINITY, BETA_BINS)?;
        sink.sample(&first).map_err(|m| Error::Output {
            step: s,
            message: m,
        })?;
        self.samples.push(first);
        sink.snapshot(sim.simulation()?).map_err(|m| Error::Output {
            step: s,
            message: m,
        })?;
        Ok(())
    }

    /// What the next step of a started run is: `None` when the run is over, else whether the
    /// step must be recorded (a sample, a snapshot with its contacts or a pressure update
    /// follows it).
    pub fn next_step(&self, p: &SimParams, step_count: u64) -> Result<Option<bool>> {
        Ok(self
            .steps_to_record(p, step_count)?
            .map(|steps| steps == 1))
    }

    /// How many steps a started run has to go to its next recorded step, that step included
    /// (`None` when the run is over): nothing is due after the steps before it.
    pub fn steps_to_record(&self, p: &SimParams, step_count: u64) -> Result<Option<u64>> {
        let (every, _, total, snap) = self.schedule_for(p)?;
        let start = self.start_step.ok_or_else(|| Error::invalid("shear run", "not started", "call start first"))?;
        let fb_every = self.control.map_or(u64::MAX, |c| c.feedback_every);
        Ok(steps_to_record(step_count - start, total, [every, fb_every, snap]))
    }

    /// Everything due after a step: the pressure update, the sample, the snapshot.
    pub fn after_step<E: Engine + ?Sized>(&mut self, sim: &mut E, sink: &mut dyn RunSink) -> Result<()> {
        let (every, transient, total, snap) = self.schedule(sim)?;
        let start = self.start_step.expect("a started run");
        let k = sim.step_count() - start;
        let fb_every = self.control.map_or(u64::MAX, |c| c.feedback_every);
        if k % fb_every == 0 {
            self.feedback(sim, fb_every)?;
        }
        if k % every == 0 || k == total {
            let (s, h) = sim.sample(self.params.max_overlap, BETA_BINS)?;
            if k > transient {
                for (acc, v) in self.beta_sum.iter_mut().zip(h) {
                    *acc += v;
                }
            }
            let step = sim.step_count();
            sink.sample(&s)
                .map_err(|m| Error::Output { step, message: m })?;
            self.samples.push(s);
        }
        if k % snap == 0 || k == total {
            let step = sim.step_count();
            let view = sim.simulation()?;
            sink.snapshot(view)
                .map_err(|m| Error::Output { step, message: m })?;
        }
        Ok(())
    }

    /// Advances at most `max_steps` steps (fewer at the end), sampling and writing snapshots
    /// as scheduled. Returns whether the run is finished.
    pub fn advance<E: Engine + ?Sized>(
        &mut self,
        sim: &mut E,
        max_steps: u64,
        sink: &mut dyn RunSink,
    ) -> Result<bool> {
        self.start(sim, sink)?;
        let mut left = max_steps;
        while left > 0 {
            let Some(to_record) = self.steps_to_record(&sim.params().clone(), sim.step_count())? else {
                break;
            };
            // The steps up to the next recorded one in one go (the engine's fastest way):
            // nothing is due after the others. A batch that `max_steps` ends early records
            // nothing.
            let batch = to_record.min(left);
            sim.run(batch, batch == to_record)?;
            left -= batch;
            self.after_step(sim, sink)?;
        }
        self.finished(sim)
    }

    fn feedback<E: Engine + ?Sized>(&mut self, sim: &mut E, every: u64) -> Result<()> {
        let c = self.control.expect("feedback only under pressure control");
        let p = sim.pressure()?;
        let dg = Self::dgamma(sim.params())? * every as f64;
        let x = (c.gain * dg * (p - c.pressure) / c.pressure).clamp(-c.max_step, c.max_step);
        if !x.is_finite() {
            return Err(Error::Unstable {
                step: sim.step_count(),
                reason: format!("pressure {p} is not finite"),
            });
        }
        self.ln_height_change += x;
        if self.ln_height_change.abs() > MAX_HEIGHT_CHANGE.ln() {
            return Err(Error::Unstable {
                step: sim.step_count(),
                reason: format!(
                    "pressure control changed the box height {MAX_HEIGHT_CHANGE}-fold chasing the target pressure {} (the pressure is {}): the target is out of reach of this system",
                    crate::error::compact(c.pressure),
                    crate::error::compact(p)
                ),
            });
        }
        sim.scale_box_axes([1.0, x.exp(), 1.0])
    }

    /// The measured samples: strain beyond the transient.
    pub fn measured(&self) -> impl Iterator<Item = &Sample> {
        let start = self.start_step.unwrap_or(0);
        let (transient, dgamma) = (self.params.transient, self.dgamma_recorded);
        self.samples.iter().filter(move |s| {
            // The same integer rule as the schedule: measured when past the transient steps.
            s.step - start > steps_for_strain(transient, dgamma)
        })
    }

    /// Averages over the measured samples so far.
    pub fn results(&self) -> ShearResults {
        let m: Vec<&Sample> = self.measured().collect();
        let blocks = self.params.blocks;
        let mut mean = Vec::with_capacity(SCALAR_NAMES.len());
        let mut error = Vec::with_capacity(SCALAR_NAMES.len());
        let column = |name: &str| -> Vec<f64> {
            let k = crate::protocol::sample::scalar_index(name).expect("a recorded scalar");
            m.iter().map(|s| s.scalars[k]).collect()
        };
        for name in SCALAR_NAMES {
            let (a, e) = if name == "side_end_ratio" {
                // R_con is a ratio of averages: the mean of per-sample ratios is infinite as
                // soon as one sample has no end contact.
                ratio_of_means(
                    &column("side_contacts_per_particle"),
                    &column("end_contacts_per_particle"),
                    blocks,
                )
            } else {
                block_average(&column(name), blocks)
            };
            mean.push(a);
            error.push(e);
        }
        let nem = crate::protocol::sample::TENSOR_NAMES
            .iter()
            .position(|&n| n == "nematic_tensor")
            .expect("nematic tensor is recorded");
        let avg = |ss: &[&Sample]| {
            let mut t = [0.0; 9];
            for s in ss {
                for (a, v) in t.iter_mut().zip(&s.tensors[nem]) {
                    *a += v;
                }
            }
            t.map(|a| a / ss.len().max(1) as f64)
        };
        let tensor = avg(&m);
        let (s2, director) = if m.is_empty() {
            (f64::NAN, [f64::NAN; 3])
        } else {
            s2_of(&tensor)
        };
        let b = blocks.min(m.len());
        let s2_error = if b >= 2 {
            let size = m.len() / b;
            let s: Vec<f64> = (0..b)
                .map(|k| s2_of(&avg(&m[k * size..(k + 1) * size])).0)
                .collect();
            let sm = s.iter().sum::<f64>() / b as f64;
            (s.iter().map(|v| (v - sm).powi(2)).sum::<f64>() / ((b - 1) * b) as f64).sqrt()
        } else {
            f64::NAN
        };
        let fab = crate::protocol::sample::TENSOR_NAMES
            .iter()
            .position(|&n| n == "fabric_tensor")
            .expect("the fabric tensor is recorded");
        let (mut fabric_tensor, mut fabric_tensor_error) = ([0.0; 9], [0.0; 9]);
        for k in 0..9 {
            let x: Vec<f64> = m.iter().map(|s| s.tensors[fab][k]).collect();
            (fabric_tensor[k], fabric_tensor_error[k]) = block_average(&x, blocks);
        }
        let n = m.len().max(1) as f64;
        ShearResults {
            samples: m.len(),
            mean,
            error,
            nematic_tensor: tensor,
            s2,
            s2_error,
            director,
            beta_xy_histogram: self.beta_sum.iter().map(|v| v / n).collect(),
            fabric_tensor,
            fabric_tensor_error,
        }
    }
}

/// Steps from step `done` of a run of `total` steps to its next recorded one, that one
/// included: the next multiple of any of `periods` (`u64::MAX` for none) or the last step;
/// `None` once `done >= total`.
pub fn steps_to_record(done: u64, total: u64, periods: [u64; 3]) -> Option<u64> {
    if done >= total {
        return None;
    }
    let next = periods
        .iter()
        .map(|&e| (done / e).saturating_add(1).saturating_mul(e))
        .fold(total, u64::min);
    Some(next - done)
}

#[cfg(test)]
mod tests {
    #[test]
    fn steps_to_record_lands_on_every_recorded_step() {
        // Against the step-by-step rule: a step is recorded when it is a multiple of a period
        // or the last one.
        for (total, periods) in [
            (100, [7, u64::MAX, u64::MAX]),
            (97, [10, 25, 40]),
            (5, [1, u64::MAX, 3]),
            (64, [64, u64::MAX, 16]),
        ] {
            let recorded = |m: u64| m == total || periods.iter().any(|&e| m % e == 0);
            for done in 0..total {
                let expect = (done + 1..=total).find(|&m| recorded(m)).unwrap() - done;
                assert_eq!(super::steps_to_record(done, total, periods), Some(expect), "{done} {total} {periods:?}");
            }
            assert_eq!(super::steps_to_record(total, total, periods), None);
        }
    }

    /// A chunk of steps that ends between two recorded steps leaves nothing recorded (a
    /// recorded step's force pass runs on one thread), and the run then goes on to the same
    /// samples as a run in one go.
    #[test]
    fn a_chunk_ending_between_samples_records_nothing() {
        use crate::protocol::{NullSink, PrepareParams, prepare_random};
        use crate::{SimParams, Simulation};
        let (state, bx) = prepare_random(&PrepareParams {
            n: 200,
            phi: 0.5,
            seed: 4,
            ..Default::default()
        })
        .unwrap();
        let params = SimParams {
            shear_rate: 1e-2,
            ..SimParams::default()
        };
        // dgamma = 1e-4: a sample every 5 steps, 20 steps, no snapshot but the last.
        let shear = super::ShearParams {
            transient: 0.0,
            strain: 2e-3,
            sample_interval: 5e-4,
            snapshot_interval: 0.0,
            blocks: 2,
            ..Default::default()
        };
        let mut whole = Simulation::new(state.clone(), bx.lengths(), params).unwrap();
        let mut run = super::ShearRun::new(shear, None).unwrap();
        assert!(run.advance(&mut whole, u64::MAX, &mut NullSink).unwrap());
        let mut chunked = Simulation::new(state, bx.lengths(), params).unwrap();
        let mut again = super::ShearRun::new(shear, None).unwrap();
        // Samples every 5 steps: chunks of 3 end between them.
        let mut chunks = 0;
        while !again.advance(&mut chunked, 3, &mut NullSink).unwrap() {
            chunks += 1;
            let at_sample = (chunked.step_count() - again.start_step.unwrap()) % 5 == 0;
            assert_eq!(chunked.contacts().is_ok(), at_sample, "step {}", chunked.step_count());
        }
        assert!(chunks > 3);
        let bits = |r: &super::ShearRun| {
            r.samples
                .iter()
                .flat_map(|s| s.scalars.iter().map(|x| x.to_bits()))
                .collect::<Vec<_>>()
        };
        assert_eq!(bits(&run), bits(&again));
        assert_eq!(run.samples.len(), 5);
    }

    use super::ratio_of_means;

    #[test]
    fn side_end_ratio_is_a_ratio_of_means() {
        // One sample without end contacts would make the mean of ratios infinite.
        let side = [1.0, 2.0, 3.0, 2.0];
        let end = [0.0, 4.0, 6.0, 2.0];
        let (r, _) = ratio_of_means(&side, &end, 2);
        assert_eq!(r, 8.0 / 12.0);
        assert_eq!(ratio_of_means(&[0.0; 3], &[0.0; 3], 2).0, 0.0);
        assert_eq!(ratio_of_means(&[1.0; 3], &[0.0; 3], 2).0, f64::INFINITY);
    }
}
