//! A batched ensemble: B independent systems in the same buffers, advanced by the same
//! dispatches. One system is an ensemble of one.
//!
//! Systems enter as core [`Simulation`]s (their state, box, Verlet list and tangential
//! histories are copied as they are, so the device continues the CPU trajectory) and leave as
//! core [`Simulation`]s ([`GpuEnsemble::download`]), so checkpoints, snapshots and the CPU
//! protocols stay the core's. Each step runs, per system: the Lees-Edwards offset, the first
//! half kick, drift, wrap and rotation, the list criterion, a rebuild of the Verlet list where
//! needed (cell list by counting sort and prefix sum, rows sorted by partner, histories carried
//! over), the contact law over every listed pair, the per-particle sums, the second half kick.
//! A recorded step also fills the observation records, reduced per system on the device.
//!
//! Results do not depend on how the steps are submitted: no float atomics are used, every sum
//! has a fixed order.

mod pack;
mod readback;
mod resources;
mod submit;

use nalgebra::Vector3;
use spherocyl_core::observables::Observation;
use spherocyl_core::{SimParams, Simulation, SimulationCheckpoint};

use crate::context::{GpuContext, Precision};
use crate::error::{GpuError, Result};
use crate::layout::{Buf, BufferPlan, DeviceLimits, Extent, SystemIndex};
use pack::{HostSystem, Particles, Systems};
use resources::{Buffers, Pipelines};
pub use submit::Encoded;

/// How an ensemble is laid out.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EnsembleOptions {
    /// Shader precision.
    pub precision: Precision,
    /// Slots of each upper (partners above) and lower (partners below) neighbour row; `None`
    /// sizes them from the initial lists (1.5 times the longest row plus 8, at least 16).
    pub row_capacity: Option<u32>,
    /// Steps encoded per queue submission.
    pub steps_per_submit: u32,
}

impl Default for EnsembleOptions {
    fn default() -> Self {
        EnsembleOptions {
            precision: Precision::F64,
            row_capacity: None,
            steps_per_submit: 200,
        }
    }
}

/// One system's observation of a recorded step, reduced on the device.
#[derive(Debug, Clone, PartialEq)]
pub struct GpuObservation {
    /// The core's observables of that step.
    pub observation: Observation,
    /// `P(beta_xy)` of that step, a density per degree over `BETA_BINS` bins (as
    /// `observables::beta_xy_histogram`; the angle is binned in f32).
    pub beta_xy_histogram: Vec<f64>,
    /// Deepest overlap over the smaller diameter of its pair.
    pub max_overlap_ratio: f64,
    /// Whether some position, velocity or angular momentum was not finite.
    pub nonfinite: bool,
}

/// B systems advanced together on one device.
pub struct GpuEnsemble {
    device: wgpu::Device,
    queue: wgpu::Queue,
    options: EnsembleOptions,
    ku: u32,
    extent: Extent,
    systems: Vec<HostSystem>,
    plan: BufferPlan,
    buffers: Buffers,
    pipelines: Pipelines,
    encoder: Option<wgpu::CommandEncoder>,
    /// Whether the last step's end (`gather_kick`) is still to be encoded.
    end_pending: bool,
    encoded: Encoded,
    pending: u32,
    last_submission: Option<wgpu::SubmissionIndex>,
    /// Whether the last step encoded was recorded.
    recorded: bool,
    /// Whether kernels can be timed.
    timestamps: bool,
    adapter: String,
}

impl std::fmt::Debug for GpuEnsemble {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("GpuEnsemble")
            .field("adapter", &self.adapter)
            .field("systems", &self.systems.len())
            .field("particles", &self.extent.particles)
            .field("precision", &self.options.precision)
            .field("row_capacity", &self.ku)
            .finish()
    }
}

impl GpuEnsemble {
    /// Copies `systems` to the device. Each keeps its own particles, box, shear rate, contact
    /// law and time step; they share nothing but the dispatches. An ensemble the device cannot
    /// hold is refused with [`GpuError::TooLarge`] before anything is allocated.
    pub fn new(ctx: &GpuContext, systems: &[&Simulation], options: EnsembleOptions) -> Result<Self> {
        let checkpoints: Vec<SimulationCheckpoint> = systems.iter().map(|s| s.checkpoint()).collect();
        pack::validate(ctx, &checkpoints, &options)?;
        let cap = pack::row_capacity(&checkpoints, options.row_capacity)?;
        let (ku, kl) = (cap, cap);
        let p = options.precision;
        let records = Systems::of(&checkpoints)?;
        let extent = records.extent(ku, kl);
        let plan = resources::plan(ctx, &extent, p)?;
        let particles = Particles::of(&checkpoints, &records, &extent);
        let buffers = Buffers::new(&ctx.device, &plan, &records, &particles);
        let pipelines = Pipelines::new(ctx, &plan, &buffers)?;
        Ok(GpuEnsemble {
            device: ctx.device.clone(),
            queue: ctx.queue.clone(),
            options,
            ku,
            extent,
            systems: records.host,
            plan,
            buffers,
            pipelines,
            encoder: None,
            end_pending: false,
            encoded: Encoded::default(),
            pending: 0,
            last_submission: None,
            recorded: false,
            timestamps: ctx.has_timestamps(),
            adapter: ctx.describe(),
        })
    }

    /// Particles of the largest system one ensemble can hold on `ctx` in `precision` with rows
    /// of `row_capacity` slots: its rows and records split across as many bindings as they
    /// need, every other buffer within one binding, every kernel within the storage buffers a
    /// stage may bind, every dispatch within the workgroup limit, every index within u32.
    /// Larger ensembles are refused with [`GpuError::TooLarge`].
    pub fn max_particles(ctx: &GpuContext, precision: Precision, row_capacity: u32) -> usize {
        resources::max_particles(&DeviceLimits::of(ctx), precision, row_capacity)
    }

    /// Number of systems.
    pub fn len(&self) -> usize {
        self.systems.len()
    }

    /// Whether there is no system (never: an ensemble has at least one).
    pub fn is_empty(&self) -> bool {
        self.systems.is_empty()
    }

    /// Total particles.
    pub fn particles(&self) -> usize {
        self.extent.particles as usize
    }

    /// The buffer lengths of this ensemble.
    pub fn extent(&self) -> Extent {
        self.extent
    }

    /// Storage buffers kernel `k` binds (those it uses).
    pub fn bindings(&self, k: crate::shader::Kernel) -> usize {
        self.pipelines.bindings(k)
    }

    /// Precision of the shaders.
    pub fn precision(&self) -> Precision {
        self.options.precision
    }

    /// Slots of each neighbour row (upper and lower).
    pub fn row_capacity(&self) -> u32 {
        self.ku
    }

    /// Steps done by system `b` (counted as the core counts them).
    pub fn step_count(&self, b: usize) -> u64 {
        self.systems[b].step
    }

    /// Time of system `b`.
    pub fn time(&self, b: usize) -> f64 {
        self.systems[b].time
    }

    /// Accumulated strain of system `b`.
    pub fn strain(&self, b: usize) -> f64 {
        self.systems[b].strain
    }

    /// Parameters of system `b`.
    pub fn params(&self, b: usize) -> &SimParams {
        &self.systems[b].params
    }

    /// Number of particles of system `b`.
    pub fn system_len(&self, b: usize) -> usize {
        self.systems[b].n
    }

    /// Whether system `b` advances with the others.
    pub fn is_active(&self, b: usize) -> bool {
        self.systems[b].active
    }

    /// Stops (or resumes) advancing system `b`: a system whose run is over keeps its state
    /// while the others go on.
    pub fn set_active(&mut self, b: usize, active: bool) -> Result<()> {
        if b >= self.systems.len() {
            return Err(GpuError::invalid("system", b, format!("0..{}", self.systems.len())));
        }
        self.flush();
        let s = &mut self.systems[b];
        s.active = active;
        s.index.running = active as u32;
        let index: SystemIndex = s.index;
        let (buffer, at, _) = self.span(Buf::SysI, b as u64, 1);
        self.queue.write_buffer(buffer, at, bytemuck::bytes_of(&index));
        Ok(())
    }
}

/// Row capacity [`particle_budget`] assumes when the rows will be sized from the initial lists
/// (`EnsembleOptions::row_capacity = None`): the paper's dense systems list 24 to 32 partners.
pub const ASSUMED_ROW_CAPACITY: u32 = 40;

/// What a batch driver packs into one ensemble on `ctx` in `precision` with rows of
/// `row_capacity` slots, or of [`ASSUMED_ROW_CAPACITY`] when they will be sized from the lists
/// (at least 1): the particles whose every buffer fits one binding, so that a batch of many
/// small systems is never split across bindings (a single larger system still gets its own
/// ensemble, split as it needs). An ensemble whose rows come out longer may be split, or
/// refused with [`GpuError::TooLarge`] beyond [`GpuEnsemble::max_particles`].
pub fn particle_budget(ctx: &GpuContext, precision: Precision, row_capacity: Option<u32>) -> usize {
    let k = row_capacity.unwrap_or(ASSUMED_ROW_CAPACITY);
    resources::max_unsplit_particles(&DeviceLimits::of(ctx), precision, k).max(1)
}

/// Particles of the largest system one ensemble can hold on a device with `limits` (for
/// planning without the device, e.g. with [`DeviceLimits::NVIDIA_VULKAN`]).
pub fn max_particles_on(limits: &DeviceLimits, precision: Precision, row_capacity: u32) -> usize {
    resources::max_particles(limits, precision, row_capacity)
}

/// Largest absolute difference of two lists of vectors, over the largest magnitude (for tests
/// and the f32 error report).
pub fn relative_difference(a: &[Vector3<f64>], b: &[Vector3<f64>]) -> f64 {
    let scale = a.iter().map(|v| v.norm()).fold(0.0, f64::max).max(1e-300);
    a.iter().zip(b).map(|(x, y)| (x - y).norm()).fold(0.0, f64::max) / scale
}
