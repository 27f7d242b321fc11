//! The host's record of each system and the arrays the device buffers start from, packed from
//! the systems' checkpoints.

use spherocyl_core::{LeesEdwardsBox, SimParams, SimulationCheckpoint};

use super::EnsembleOptions;
use crate::context::{GpuContext, Precision};
use crate::error::{GpuError, Result};
use crate::layout::{
    Buf, Extent, NO_SLOT, SystemDyn, SystemIndex, SystemReal, cell_dims, encode_reals, flag, reals_of, row,
};

/// What the host keeps of each system.
#[derive(Debug, Clone)]
pub(super) struct HostSystem {
    pub params: SimParams,
    pub first: usize,
    pub n: usize,
    pub lengths: [f64; 3],
    pub range: f64,
    pub mass: f64,
    pub diameter: Vec<f64>,
    pub length: Vec<f64>,
    pub inv_inertia: Vec<[f64; 2]>,
    /// The user's index of each particle (the core's engine order, which the device keeps).
    pub order: Vec<u32>,
    pub step0: u64,
    pub step: u64,
    pub time: f64,
    pub strain: f64,
    /// Strain path `sum |gd| dt` of the box, kept here in f64 as `LeesEdwardsBox::advance`
    /// keeps it (the device only needs the part since its last list build).
    pub strain_path: f64,
    /// The box advanced by the core's own `LeesEdwardsBox::advance`: the exact offset, from
    /// which the f32 device counts its steps.
    pub domain: LeesEdwardsBox,
    pub builds0: u64,
    pub active: bool,
    pub index: SystemIndex,
}

/// Refuses options the device cannot run and systems it cannot continue.
pub(super) fn validate(ctx: &GpuContext, checkpoints: &[SimulationCheckpoint], options: &EnsembleOptions) -> Result<()> {
    if checkpoints.is_empty() {
        return Err(GpuError::invalid("systems", 0, "at least one system"));
    }
    if options.precision == Precision::F64 && !ctx.has_f64() {
        return Err(GpuError::invalid(
            "precision",
            "f64",
            format!("this device ({}) was opened without f64: use f32", ctx.describe()),
        ));
    }
    if options.steps_per_submit == 0 {
        return Err(GpuError::invalid("steps_per_submit", 0, "at least 1"));
    }
    for (b, c) in checkpoints.iter().enumerate() {
        if c.pending_scale != [1.0; 3] {
            return Err(GpuError::invalid(
                format!("systems[{b}].pending_scale"),
                format!("{:?}", c.pending_scale),
                "no pending box scaling (the GPU backend runs at fixed box)",
            ));
        }
    }
    Ok(())
}

/// Slots of each row: as asked, at least the longest initial row; or 1.5 times the longest
/// initial row plus 8, at least 16, a multiple of 8.
pub(super) fn row_capacity(checkpoints: &[SimulationCheckpoint], asked: Option<u32>) -> Result<u32> {
    let mut longest = 0usize;
    for c in checkpoints {
        let n = c.position.len();
        let mut up = vec![0usize; n];
        let mut lo = vec![0usize; n];
        for (&i, &j) in c.pair_owner.iter().zip(&c.pair_partner) {
            up[i as usize] += 1;
            lo[j as usize] += 1;
        }
        longest = longest.max(up.into_iter().chain(lo).max().unwrap_or(0));
    }
    match asked {
        Some(k) if (k as usize) < longest || k == 0 => Err(GpuError::invalid(
            "row_capacity",
            k,
            format!("at least the longest initial row, {longest}"),
        )),
        Some(k) => Ok(k),
        None => Ok((longest * 3 / 2 + 8).max(16).next_multiple_of(8) as u32),
    }
}

/// The per-system records, host and device side.
pub(super) struct Systems {
    pub host: Vec<HostSystem>,
    pub real: Vec<SystemReal>,
    pub index: Vec<SystemIndex>,
    pub dynamic: Vec<SystemDyn>,
    pub flags: Vec<u32>,
    pub particles: usize,
    pub cells: usize,
}

impl Systems {
    /// The records of `checkpoints`, their particles and cells one after the other.
    pub fn of(checkpoints: &[SimulationCheckpoint]) -> Result<Self> {
        let mut s = Systems {
            host: Vec::with_capacity(checkpoints.len()),
            real: vec![],
            index: vec![],
            dynamic: vec![],
            flags: vec![],
            particles: 0,
            cells: 0,
        };
        let flags0 = flag::TABLE.record(|init| init, 0);
        for c in checkpoints {
            let n = c.position.len();
            let dims = cell_dims(c.lengths, c.range, n);
            let index = SystemIndex {
                first: s.particles as u32,
                count: n as u32,
                cell_first: s.cells as u32,
                nx: dims[0],
                ny: dims[1],
                nz: dims[2],
                spheres: c.length.iter().all(|&l| l == 0.0) as u32,
                running: 1,
            };
            s.real.push(SystemReal::of(c, dims));
            s.index.push(index);
            s.dynamic.push(SystemDyn {
                offset: c.offset,
                offset_base: c.offset,
                since_build: c.strain_path - c.reference_strain_path,
                slack: c.slack,
                turns: c.offset_turns as f64,
                turns_base: c.offset_turns as f64,
            });
            s.flags.extend_from_slice(&flags0);
            s.host.push(host_system(c, s.particles, index)?);
            s.particles += n;
            s.cells += dims.iter().map(|&d| d as usize).product::<usize>();
        }
        Ok(s)
    }

    /// The buffer lengths of these systems with rows of `ku` and `kl` slots.
    pub fn extent(&self, ku: u32, kl: u32) -> Extent {
        Extent {
            particles: self.particles as u64,
            systems: self.host.len() as u64,
            cells: self.cells as u64,
            ku: ku as u64,
            kl: kl as u64,
            largest: self.host.iter().map(|h| h.n as u64).max().unwrap_or(0),
        }
    }

    /// The start of each system's first cell (its first particle) and one past the last cell
    /// (all particles): the entries of `cell_start` that a system's prefix sum never writes.
    pub fn cell_start(&self) -> Vec<u32> {
        let mut starts = vec![0u32; self.cells + 1];
        for h in &self.host {
            starts[h.index.cell_first as usize] = h.first as u32;
        }
        starts[self.cells] = self.particles as u32;
        starts
    }
}

fn host_system(c: &SimulationCheckpoint, first: usize, index: SystemIndex) -> Result<HostSystem> {
    Ok(HostSystem {
        params: c.params,
        first,
        n: c.position.len(),
        lengths: c.lengths,
        range: c.range,
        mass: c.mass,
        diameter: c.diameter.clone(),
        length: c.length.clone(),
        inv_inertia: c.inv_inertia.clone(),
        order: c.order.clone(),
        step0: c.step,
        step: c.step,
        time: c.time,
        strain: c.strain,
        strain_path: c.strain_path,
        domain: LeesEdwardsBox::new(c.lengths, c.params.shear_rate)?
            .with_offset(c.offset)
            .with_turns(c.offset_turns),
        builds0: c.builds,
        active: true,
        index,
    })
}

/// The per-particle arrays of the step buffers, in device order (vec4 per vector; rows
/// slot-major).
pub(super) struct Particles {
    shape: Vec<f64>,
    pos: Vec<f64>,
    vel: Vec<f64>,
    angm: Vec<f64>,
    angv: Vec<f64>,
    quat: Vec<f64>,
    axis: Vec<f64>,
    force: Vec<f64>,
    torque: Vec<f64>,
    disp: Vec<f64>,
    refax: Vec<f64>,
    image: Vec<i32>,
    up_j: Vec<u32>,
    rown: Vec<u32>,
    hist: Vec<f64>,
    touch: Vec<u32>,
    lo_ref: Vec<u32>,
}

fn vec4s(v: &[[f64; 3]]) -> Vec<f64> {
    v.iter().flat_map(|x| [x[0], x[1], x[2], 0.0]).collect()
}

impl Particles {
    /// The particles of `checkpoints` (placed as `systems` says), their lists as rows of
    /// `e.ku` upper and `e.kl` lower slots.
    pub fn of(checkpoints: &[SimulationCheckpoint], systems: &Systems, e: &Extent) -> Self {
        let n_total = systems.particles;
        let (kus, kls) = (e.ku as usize, e.kl as usize);
        let mut p = Particles {
            shape: Vec::with_capacity(4 * n_total),
            pos: vec![],
            vel: vec![],
            angm: vec![],
            angv: vec![],
            quat: vec![],
            axis: vec![],
            force: vec![],
            torque: vec![],
            disp: vec![],
            refax: vec![],
            image: vec![],
            up_j: vec![0; n_total * kus],
            rown: vec![0; row::LEN * n_total],
            hist: vec![0.0; 3 * n_total * kus],
            touch: vec![0; e.touch_words() as usize * n_total],
            lo_ref: vec![NO_SLOT; n_total * kls],
        };
        for (c, h) in checkpoints.iter().zip(&systems.host) {
            p.push_system(c);
            p.push_rows(c, h.first, n_total);
        }
        p
    }

    fn push_system(&mut self, c: &SimulationCheckpoint) {
        for i in 0..c.position.len() {
            self.shape.extend_from_slice(&[
                0.5 * c.length[i],
                0.5 * c.diameter[i],
                c.inv_inertia[i][0],
                c.inv_inertia[i][1],
            ]);
            let q = c.orientation[i];
            self.quat.extend_from_slice(&[q[1], q[2], q[3], q[0]]);
            self.image.extend_from_slice(&[c.image[i][0], c.image[i][1], c.image[i][2], 0]);
        }
        self.pos.extend(vec4s(&c.position));
        self.vel.extend(vec4s(&c.velocity));
        self.angm.extend(vec4s(&c.angular_momentum));
        self.angv.extend(vec4s(&c.angular_velocity));
        self.axis.extend(vec4s(&c.axis));
        self.force.extend(vec4s(&c.force));
        self.torque.extend(vec4s(&c.torque));
        self.disp.extend(vec4s(&c.displacement));
        self.refax.extend(vec4s(&c.reference_axis));
    }

    /// The Verlet list of one system (whose first particle is `first`, of `total`) as
    /// slot-major rows. A pair's touching bit starts set where its history is not zero (the
    /// bit says that the history may need forgetting; the first force evaluation sets every
    /// bit anew).
    fn push_rows(&mut self, c: &SimulationCheckpoint, first: usize, total: usize) {
        for (k, (&i, &j)) in c.pair_owner.iter().zip(&c.pair_partner).enumerate() {
            let (gi, gj) = (first + i as usize, first + j as usize);
            let up = row::LEN * gi + row::UP;
            let ku = self.rown[up] as usize;
            let q = ku * total + gi;
            self.up_j[q] = gj as u32;
            self.hist[3 * q..3 * q + 3].copy_from_slice(&c.pair_history[k]);
            if c.pair_history[k] != [0.0; 3] {
                self.touch[(ku / 32) * total + gi] |= 1 << (ku % 32);
            }
            self.rown[up] += 1;
            let lo = row::LEN * gj + row::LO;
            self.lo_ref[self.rown[lo] as usize * total + gj] = q as u32;
            self.rown[lo] += 1;
        }
    }
}

/// The bytes a step buffer starts from, in precision `p`; `None` for one that starts zeroed.
pub(super) fn contents(buf: Buf, s: &Systems, a: &Particles, p: Precision) -> Option<Vec<u8>> {
    let reals = |v: &[f64]| Some(encode_reals(v, p));
    let words = |v: &[u32]| Some(bytemuck::cast_slice(v).to_vec());
    match buf {
        Buf::Sys => reals(reals_of(&s.real)),
        Buf::SysI => Some(bytemuck::cast_slice(&s.index).to_vec()),
        Buf::DynR => reals(reals_of(&s.dynamic)),
        Buf::Flags => words(&s.flags),
        Buf::Shape => reals(&a.shape),
        Buf::Pos => reals(&a.pos),
        Buf::Vel => reals(&a.vel),
        Buf::AngM => reals(&a.angm),
        Buf::AngV => reals(&a.angv),
        Buf::Quat => reals(&a.quat),
        Buf::Axis => reals(&a.axis),
        Buf::Force => reals(&a.force),
        Buf::Torque => reals(&a.torque),
        Buf::Disp => reals(&a.disp),
        Buf::RefAx => reals(&a.refax),
        Buf::Image => Some(bytemuck::cast_slice(&a.image).to_vec()),
        Buf::UpJ => words(&a.up_j),
        Buf::RowN => words(&a.rown),
        Buf::Hist => reals(&a.hist),
        Buf::Touch => words(&a.touch),
        Buf::LoRef => words(&a.lo_ref),
        Buf::CellStart => words(&s.cell_start()),
        Buf::POut
        | Buf::CellCount
        | Buf::CellItems
        | Buf::ObsPart
        | Buf::ObsSys
        | Buf::Beta
        | Buf::DispatchArgs
        | Buf::RebuildList => None,
    }
}
