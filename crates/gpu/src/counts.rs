//! The counted cost of a step, for sizing work on hardware this crate was not timed on:
//! dispatches per step (on a step that rebuilds no list and on one that does), the bytes an
//! ensemble holds per particle and the bytes its kernels load and store per particle-step.
//!
//! Bytes moved are a model, not a measurement: for each kernel ([`Kernel`]), the elements of
//! each buffer its threads load and store per unit of work ([`Per`]), counted by hand from the
//! shader; a test holds each kernel's list to the buffers naga finds it binds, reading and
//! writing ([`crate::reflect`]). Loads of a system's constants (the same element for every
//! thread of the system) are counted once per system; workgroup memory is not counted. The
//! workload ([`Workload`]: listed and touching pairs, rebuild and record rates) comes from a
//! run.

use crate::context::Precision;
use crate::layout::{Buf, Extent};
use crate::shader::{Kernel, step_kernels};

/// A unit of work, counted per particle-step by [`Workload::per_particle_step`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Per {
    /// Every particle.
    Particle,
    /// Every system (loads of its constants by all its threads, counted once).
    System,
    /// Once per dispatch.
    Dispatch,
    /// Every listed partner of an upper row.
    UpperSlot,
    /// Every touching partner of an upper row.
    UpperTouching,
    /// Every listed partner of a lower row.
    LowerSlot,
    /// Every touching partner of a lower row.
    LowerTouching,
    /// Every system that rebuilds its list.
    RebuiltSystem,
    /// Every particle of a system that rebuilds its list.
    RebuiltParticle,
    /// Every candidate partner a rebuilt particle tests (the particles of 27 cells).
    RebuiltCandidate,
    /// Every candidate within the system's interaction range (tested beyond its position).
    RebuiltNear,
    /// Every listed partner of an upper row being rebuilt.
    RebuiltUpperSlot,
    /// Every listed partner of a lower row being rebuilt.
    RebuiltLowerSlot,
    /// Every cell of a system that rebuilds its list.
    RebuiltCell,
    /// Every particle, on a recorded step only.
    RecordedParticle,
    /// Every system, on a recorded step only.
    RecordedSystem,
}

/// Elements of one buffer a kernel loads and stores per unit of work.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Touch {
    /// The buffer.
    pub buf: Buf,
    /// The unit of work.
    pub per: Per,
    /// Elements loaded.
    pub reads: f64,
    /// Elements stored.
    pub writes: f64,
}

const fn t(buf: Buf, per: Per, reads: f64, writes: f64) -> Touch {
    Touch { buf, per, reads, writes }
}

/// The pairs, rebuilds and records of a run, per particle-step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Workload {
    /// Listed partners of a particle's upper row (its lower row lists as many on average).
    pub listed: f64,
    /// Touching pairs per particle (counted once, by the lower index).
    pub touching: f64,
    /// Fraction of particle-steps in a system that rebuilds its list.
    pub rebuild_rate: f64,
    /// Candidate partners a rebuilt particle tests.
    pub candidates: f64,
    /// Of those, the ones within the system's interaction range.
    pub near: f64,
    /// Cells per particle.
    pub cells_per_particle: f64,
    /// Systems per particle.
    pub systems_per_particle: f64,
    /// Particles of the ensemble.
    pub particles: f64,
    /// Fraction of steps recorded (each ends with `gather_kick`; the one after starts with
    /// `kick_drift`; every other step starts with `gather_kick_drift`).
    pub record_rate: f64,
}

impl Workload {
    /// How many units `per` one particle-step does.
    pub fn per_particle_step(&self, per: Per) -> f64 {
        match per {
            Per::Particle => 1.0,
            Per::System => self.systems_per_particle,
            Per::Dispatch => 1.0 / self.particles.max(1.0),
            Per::UpperSlot | Per::LowerSlot => self.listed,
            Per::UpperTouching | Per::LowerTouching => self.touching,
            Per::RebuiltSystem => self.rebuild_rate * self.systems_per_particle,
            Per::RebuiltParticle => self.rebuild_rate,
            Per::RebuiltCandidate => self.rebuild_rate * self.candidates,
            Per::RebuiltNear => self.rebuild_rate * self.near,
            Per::RebuiltUpperSlot | Per::RebuiltLowerSlot => self.rebuild_rate * self.listed,
            Per::RebuiltCell => self.rebuild_rate * self.cells_per_particle,
            Per::RecordedParticle => self.record_rate,
            Per::RecordedSystem => self.record_rate * self.systems_per_particle,
        }
    }

    /// The same run on a step that rebuilds (`true`) or does not rebuild any list.
    pub fn rebuilding(&self, rebuild: bool) -> Workload {
        Workload { rebuild_rate: if rebuild { 1.0 } else { 0.0 }, ..*self }
    }

    /// The fraction of steps that run kernel `k`.
    pub fn runs(&self, k: Kernel) -> f64 {
        match k {
            Kernel::GatherKickDrift => 1.0 - self.record_rate,
            Kernel::KickDrift | Kernel::GatherKick | Kernel::ReduceObservations => self.record_rate,
            _ => 1.0,
        }
    }
}

/// The counted traffic of one kernel.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct KernelTraffic {
    /// The kernel.
    pub kernel: Kernel,
    /// What its threads load and store each time it runs.
    pub touches: &'static [Touch],
}

use Buf::*;
use Per::*;

/// A word of touching bits changes when one of its pairs starts or stops touching: at the
/// paper's rates, a few steps in a hundred.
const TOUCH_WORD_CHANGES: f64 = 0.02;

/// What each kernel loads and stores, in [`Kernel::ALL`] order. A buffer a kernel only
/// queries for its length, or touches only on a rare event (a box crossing, an overflow, a
/// pair that stops touching), is listed with zero elements.
pub const TRAFFIC: [KernelTraffic; 10] = [
    KernelTraffic {
        kernel: Kernel::GatherKickDrift,
        touches: &[
            t(Sys, System, 1.0, 0.0),
            t(SysI, System, 1.0, 0.0),
            t(DynR, System, 1.0, 0.0),
            t(Flags, System, 1.0, 0.0),
            t(Flags, Particle, 1.0 / 64.0, 1.0 / 64.0),
            t(RowN, Particle, 2.0, 0.0),
            t(Touch, Particle, 1.0, 0.0),
            t(LoRef, LowerSlot, 1.0, 0.0),
            t(Touch, LowerSlot, 1.0, 0.0),
            t(POut, LowerTouching, 6.0, 0.0),
            t(Force, Particle, 1.0, 0.0),
            t(Torque, Particle, 1.0, 0.0),
            t(Shape, Particle, 1.0, 0.0),
            t(Pos, Particle, 1.0, 1.0),
            t(Vel, Particle, 1.0, 1.0),
            t(AngM, Particle, 1.0, 1.0),
            t(AngV, Particle, 0.0, 1.0),
            t(Quat, Particle, 1.0, 1.0),
            t(Axis, Particle, 1.0, 1.0),
            t(Disp, Particle, 1.0, 1.0),
            t(RefAx, Particle, 1.0, 0.0),
            t(Image, Particle, 0.0, 0.0),
        ],
    },
    KernelTraffic {
        kernel: Kernel::KickDrift,
        touches: &[
            t(Sys, System, 1.0, 0.0),
            t(SysI, System, 1.0, 0.0),
            t(DynR, System, 1.0, 0.0),
            t(Flags, System, 1.0, 0.0),
            t(Flags, Particle, 1.0 / 64.0, 1.0 / 64.0),
            t(Shape, Particle, 1.0, 0.0),
            t(Pos, Particle, 1.0, 1.0),
            t(Vel, Particle, 1.0, 1.0),
            t(AngM, Particle, 1.0, 1.0),
            t(AngV, Particle, 0.0, 1.0),
            t(Quat, Particle, 1.0, 1.0),
            t(Axis, Particle, 1.0, 1.0),
            t(Force, Particle, 1.0, 0.0),
            t(Torque, Particle, 1.0, 0.0),
            t(Disp, Particle, 1.0, 1.0),
            t(RefAx, Particle, 1.0, 0.0),
            t(Image, Particle, 0.0, 0.0),
        ],
    },
    KernelTraffic {
        kernel: Kernel::Decide,
        touches: &[
            t(Sys, System, 1.0, 0.0),
            t(SysI, System, 1.0, 0.0),
            t(DynR, System, 1.0, 1.0),
            t(Flags, System, 4.0, 4.0),
            t(Beta, RecordedSystem, 0.0, 36.0),
            t(RebuildList, RebuiltSystem, 0.0, 1.0),
            t(DispatchArgs, Dispatch, 0.0, 6.0),
        ],
    },
    KernelTraffic {
        kernel: Kernel::CellCount,
        touches: &[
            t(Sys, RebuiltSystem, 1.0, 0.0),
            t(SysI, RebuiltSystem, 1.0, 0.0),
            t(RebuildList, RebuiltSystem, 1.0, 0.0),
            t(Pos, RebuiltParticle, 1.0, 0.0),
            t(RowN, RebuiltParticle, 0.0, 1.0),
            t(CellCount, RebuiltParticle, 1.0, 1.0),
        ],
    },
    KernelTraffic {
        kernel: Kernel::ScanCells,
        touches: &[
            t(SysI, RebuiltSystem, 1.0, 0.0),
            t(RebuildList, RebuiltSystem, 1.0, 0.0),
            t(CellCount, RebuiltCell, 1.0, 0.0),
            t(CellStart, RebuiltCell, 0.0, 1.0),
        ],
    },
    KernelTraffic {
        kernel: Kernel::CellScatter,
        touches: &[
            t(SysI, RebuiltSystem, 1.0, 0.0),
            t(RebuildList, RebuiltSystem, 1.0, 0.0),
            t(RowN, RebuiltParticle, 1.0, 0.0),
            t(CellCount, RebuiltParticle, 1.0, 1.0),
            t(CellStart, RebuiltParticle, 1.0, 0.0),
            t(CellItems, RebuiltParticle, 0.0, 1.0),
        ],
    },
    KernelTraffic {
        kernel: Kernel::BuildRows,
        touches: &[
            t(Sys, RebuiltSystem, 1.0, 0.0),
            t(SysI, RebuiltSystem, 1.0, 0.0),
            t(DynR, RebuiltSystem, 1.0, 0.0),
            t(RebuildList, RebuiltSystem, 1.0, 0.0),
            t(Flags, RebuiltParticle, 0.0, 0.0),
            t(Shape, RebuiltParticle, 1.0, 0.0),
            t(Pos, RebuiltParticle, 1.0, 0.0),
            t(Axis, RebuiltParticle, 2.0, 0.0),
            t(RowN, RebuiltParticle, 1.0, 2.0),
            t(CellStart, RebuiltParticle, 54.0, 0.0),
            t(Touch, RebuiltParticle, 1.0, 1.0),
            t(Disp, RebuiltParticle, 0.0, 1.0),
            t(RefAx, RebuiltParticle, 0.0, 1.0),
            t(CellItems, RebuiltCandidate, 1.0, 0.0),
            t(Pos, RebuiltCandidate, 1.0, 0.0),
            t(Shape, RebuiltNear, 1.0, 0.0),
            t(Axis, RebuiltNear, 1.0, 0.0),
            t(UpJ, RebuiltUpperSlot, 1.0, 1.0),
            t(Hist, RebuiltUpperSlot, 3.0, 3.0),
            t(LoRef, RebuiltLowerSlot, 0.0, 1.0),
        ],
    },
    KernelTraffic {
        kernel: Kernel::PairForces,
        touches: &[
            t(Sys, System, 1.0, 0.0),
            t(SysI, System, 1.0, 0.0),
            t(DynR, System, 1.0, 0.0),
            t(Flags, System, 1.0, 0.0),
            t(RowN, Particle, 1.0, 0.0),
            t(Shape, Particle, 1.0, 0.0),
            t(Pos, Particle, 1.0, 0.0),
            t(Vel, Particle, 1.0, 0.0),
            t(Axis, Particle, 1.0, 0.0),
            t(AngV, Particle, 1.0, 0.0),
            t(Touch, Particle, 1.0, TOUCH_WORD_CHANGES),
            t(UpJ, UpperSlot, 1.0, 0.0),
            t(Shape, UpperSlot, 1.0, 0.0),
            t(Pos, UpperSlot, 1.0, 0.0),
            t(Axis, UpperSlot, 1.0, 0.0),
            t(Vel, UpperTouching, 1.0, 0.0),
            t(AngV, UpperTouching, 1.0, 0.0),
            t(Hist, UpperTouching, 3.0, 3.0),
            t(POut, UpperTouching, 0.0, 6.0),
            t(Force, Particle, 0.0, 1.0),
            t(Torque, Particle, 0.0, 1.0),
            t(RowN, RebuiltParticle, 1.0, 0.0),
            t(LoRef, RebuiltLowerSlot, 1.0, 1.0),
            t(RowN, RebuiltLowerSlot, 2.0, 0.0),
            t(UpJ, RebuiltLowerSlot, 3.0, 0.0),
            t(ObsPart, RecordedParticle, 0.0, 25.0),
        ],
    },
    KernelTraffic {
        kernel: Kernel::GatherKick,
        touches: &[
            t(Sys, System, 1.0, 0.0),
            t(SysI, System, 1.0, 0.0),
            t(RowN, Particle, 2.0, 0.0),
            t(Touch, Particle, 1.0, 0.0),
            t(LoRef, LowerSlot, 1.0, 0.0),
            t(Touch, LowerSlot, 1.0, 0.0),
            t(POut, LowerTouching, 6.0, 0.0),
            t(Shape, Particle, 1.0, 0.0),
            t(Force, Particle, 1.0, 1.0),
            t(Torque, Particle, 1.0, 1.0),
            t(Vel, Particle, 2.0, 1.0),
            t(AngM, Particle, 2.0, 1.0),
            t(Axis, Particle, 2.0, 0.0),
            t(AngV, Particle, 1.0, 1.0),
            t(Pos, Particle, 1.0, 0.0),
            t(ObsPart, Particle, 0.0, 23.0),
            t(Beta, Particle, 1.0, 1.0),
        ],
    },
    KernelTraffic {
        kernel: Kernel::ReduceObservations,
        touches: &[
            t(SysI, System, 1.0, 0.0),
            t(ObsPart, Particle, 48.0, 0.0),
            t(ObsSys, System, 0.0, 48.0),
        ],
    },
];

/// Bytes loaded and stored per particle-step.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Bytes {
    /// Loaded.
    pub read: f64,
    /// Stored.
    pub written: f64,
}

impl Bytes {
    /// Loaded and stored.
    pub fn total(&self) -> f64 {
        self.read + self.written
    }
}

/// Bytes the kernels of a step move per particle-step under `w`, in precision `p`, each
/// kernel weighted by the fraction of steps that run it.
pub fn bytes_moved(p: Precision, w: &Workload) -> Bytes {
    let mut b = Bytes::default();
    for k in &TRAFFIC {
        let runs = w.runs(k.kernel);
        for x in k.touches {
            let units = runs * w.per_particle_step(x.per);
            let size = x.buf.def().ty.bytes(p) as f64;
            b.read += units * x.reads * size;
            b.written += units * x.writes * size;
        }
    }
    b
}

/// Bytes an ensemble of extent `e` holds per particle, in precision `p`.
pub fn bytes_held_per_particle(e: &Extent, p: Precision) -> f64 {
    Buf::ALL.iter().map(|b| b.bytes(e, p)).sum::<u64>() as f64 / e.particles.max(1) as f64
}

/// Dispatches of one step.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct StepDispatches {
    /// Encoded on a step that is not recorded, after one that was not either.
    pub encoded: usize,
    /// Of those, launching workgroups when no system rebuilds its list.
    pub working_idle: usize,
    /// Of those, launching workgroups when some system rebuilds its list.
    pub working_rebuilding: usize,
    /// Encoded on a recorded step.
    pub encoded_recorded: usize,
}

/// The dispatches of a step ([`step_kernels`]).
pub fn step_dispatches() -> StepDispatches {
    let plain = step_kernels(true, false);
    let idle = plain.iter().filter(|k| !k.dispatch().is_indirect()).count();
    StepDispatches {
        encoded: plain.len(),
        working_idle: idle,
        working_rebuilding: plain.len(),
        encoded_recorded: step_kernels(true, true).len(),
    }
}

impl Workload {
    /// Runs `ens` for `steps` steps, recording every `record_every`-th, and measures its
    /// workload: listed and touching pairs at the end, list builds during the run, cells.
    pub fn measure(ens: &mut crate::GpuEnsemble, steps: u64, record_every: u64) -> crate::Result<Workload> {
        let nb = ens.len();
        let builds0: Vec<u64> = (0..nb).map(|b| ens.builds(b)).collect::<crate::Result<_>>()?;
        let every = record_every.max(1);
        for k in 1..=steps {
            if k % every == 0 {
                ens.step_recording();
            } else {
                ens.step();
            }
        }
        ens.check()?;
        Workload::after(ens, &builds0, steps, record_every)
    }

    /// The workload of `ens` after `steps` steps recorded every `record_every`-th, which
    /// began with `builds0` list builds of each system: listed and touching pairs now, list
    /// builds during the steps, cells.
    pub fn after(ens: &mut crate::GpuEnsemble, builds0: &[u64], steps: u64, record_every: u64) -> crate::Result<Workload> {
        let (nb, every) = (ens.len(), record_every.max(1));
        let (mut particles, mut listed, mut touching, mut rebuilt, mut cells) = (0.0, 0.0, 0.0, 0.0, 0.0);
        let (mut candidates, mut near) = (0.0, 0.0);
        for (b, &built0) in builds0.iter().enumerate() {
            let c = ens.download_checkpoint(b)?;
            let n = c.position.len() as f64;
            let dims = crate::layout::cell_dims(c.lengths, c.range, c.position.len());
            let ncells = dims.iter().map(|&d| d as f64).product::<f64>();
            // Cells visited per particle: three along each axis that has three, else all.
            let visited: f64 = dims.iter().map(|&d| (d.min(3)) as f64).product();
            particles += n;
            listed += c.pair_owner.len() as f64;
            touching += ens.touching_pairs(b)?.len() as f64;
            rebuilt += (ens.builds(b)? - built0) as f64 * n;
            cells += ncells;
            candidates += n * (visited * n / ncells - 1.0);
            // Estimated from the density: the particles within a sphere of the range.
            let density = n / c.lengths.iter().product::<f64>();
            near += n * (4.0 / 3.0 * std::f64::consts::PI * c.range.powi(3) * density).min(visited * n / ncells - 1.0);
        }
        Ok(Workload {
            listed: listed / particles,
            touching: touching / particles,
            rebuild_rate: rebuilt / (particles * steps.max(1) as f64),
            candidates: candidates / particles,
            near: near / particles,
            cells_per_particle: cells / particles,
            systems_per_particle: nb as f64 / particles,
            particles,
            record_rate: 1.0 / every as f64,
        })
    }
}
