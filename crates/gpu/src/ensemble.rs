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

use nalgebra::{Matrix3, Vector3};
use spherocyl_core::observables::{
    ContactStats, Energies, Observation, PressureTensor, s2_and_director,
};
use spherocyl_core::{LeesEdwardsBox, SimParams, Simulation, SimulationCheckpoint};

use crate::context::{GpuContext, Precision};
use crate::device::{bind_group, layout, module, pipeline, read_ranges, storage, uniform, zeroed};
use crate::error::{GpuError, Result};
use crate::layout::{
    Control, SystemDyn, SystemIndex, SystemReal, cell_dims, decode_reals, encode_reals, reals_of,
};
use crate::shader::{OBS, RED_WG, SCAN_WG, STEP_ENTRIES, WG, obs, step_source};
use spherocyl_core::protocol::BETA_BINS;

/// Slots per system of the `flags` buffer (`common.wgsl`).
const FLAGS: usize = 8;
const FLAG_BAD: usize = 2;
const FLAG_OVERFLOW: usize = 3;
const FLAG_STEPS: usize = 4;
const FLAG_BUILDS: usize = 5;
const FLAG_ASYM: usize = 6;
const FLAG_BASE_STEPS: usize = 7;
/// Reals per upper slot of the pair outputs.
const PAIR_OUT: usize = 10;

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

/// What the host keeps of each system.
#[derive(Debug, Clone)]
struct HostSystem {
    params: SimParams,
    first: usize,
    n: usize,
    lengths: [f64; 3],
    range: f64,
    mass: f64,
    diameter: Vec<f64>,
    length: Vec<f64>,
    inv_inertia: Vec<[f64; 2]>,
    step0: u64,
    step: u64,
    time: f64,
    strain: f64,
    /// Strain path `sum |gd| dt` of the box, kept here in f64 as `LeesEdwardsBox::advance`
    /// keeps it (the device only needs the part since its last list build).
    strain_path: f64,
    /// The box advanced by the core's own `LeesEdwardsBox::advance`: the exact offset, from
    /// which the f32 device counts its steps.
    domain: LeesEdwardsBox,
    builds0: u64,
    active: bool,
    index: SystemIndex,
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

struct Pipelines {
    list: Vec<wgpu::ComputePipeline>,
}

impl Pipelines {
    fn get(&self, name: &str) -> &wgpu::ComputePipeline {
        let k = STEP_ENTRIES
            .iter()
            .position(|&e| e == name)
            .expect("a step entry point");
        &self.list[k]
    }
}

/// Buffers of the step, by their binding in `common.wgsl`.
struct Buffers {
    by_binding: Vec<(u32, wgpu::Buffer)>,
    control: [wgpu::Buffer; 3],
}

impl Buffers {
    fn get(&self, binding: u32) -> &wgpu::Buffer {
        &self
            .by_binding
            .iter()
            .find(|(b, _)| *b == binding)
            .expect("a bound buffer")
            .1
    }
}

// Bindings (common.wgsl).
const B_SYS: u32 = 0;
const B_SYSI: u32 = 1;
const B_DYNR: u32 = 2;
const B_FLAGS: u32 = 3;
const B_PSYS: u32 = 4;
const B_SHAPE: u32 = 5;
const B_POS: u32 = 6;
const B_VEL: u32 = 7;
const B_ANGM: u32 = 8;
const B_ANGV: u32 = 9;
const B_QUAT: u32 = 10;
const B_AXIS: u32 = 11;
const B_FORCE: u32 = 12;
const B_TORQUE: u32 = 13;
const B_DISP: u32 = 14;
const B_REFAX: u32 = 15;
const B_IMAGE: u32 = 16;
const B_UP_J: u32 = 17;
const B_ROWN: u32 = 18;
const B_HIST: u32 = 19;
const B_POUT: u32 = 20;
const B_LO_REF: u32 = 21;
const B_NEW_J: u32 = 23;
const B_NEW_HIST: u32 = 25;
const B_CELL_COUNT: u32 = 27;
const B_CELL_START: u32 = 28;
const B_SCAN_SUMS: u32 = 29;
const B_CELL_ITEMS: u32 = 30;
const B_OBS_PART: u32 = 31;
const B_OBS_SYS: u32 = 32;
const B_BETA: u32 = 33;
const READ_ONLY: [u32; 4] = [B_SYS, B_SYSI, B_PSYS, B_SHAPE];

/// B systems advanced together on one device.
pub struct GpuEnsemble {
    device: wgpu::Device,
    queue: wgpu::Queue,
    options: EnsembleOptions,
    ku: u32,
    kl: u32,
    n_total: usize,
    n_cells: usize,
    systems: Vec<HostSystem>,
    buffers: Buffers,
    group: wgpu::BindGroup,
    control: [wgpu::BindGroup; 3],
    pipelines: Pipelines,
    encoder: Option<wgpu::CommandEncoder>,
    pending: u32,
    last_submission: Option<wgpu::SubmissionIndex>,
    /// Whether the last step encoded was recorded.
    recorded: bool,
    adapter: String,
}

impl std::fmt::Debug for GpuEnsemble {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("GpuEnsemble")
            .field("adapter", &self.adapter)
            .field("systems", &self.systems.len())
            .field("particles", &self.n_total)
            .field("precision", &self.options.precision)
            .field("row_capacity", &self.ku)
            .finish()
    }
}

fn vec4s(v: &[[f64; 3]]) -> Vec<f64> {
    v.iter().flat_map(|x| [x[0], x[1], x[2], 0.0]).collect()
}

const CONTROL_NORMAL: usize = 0;
const CONTROL_RECORD: usize = 1;

impl GpuEnsemble {
    /// Copies `systems` to the device. Each keeps its own particles, box, shear rate, contact
    /// law and time step; they share nothing but the dispatches.
    pub fn new(ctx: &GpuContext, systems: &[&Simulation], options: EnsembleOptions) -> Result<Self> {
        if systems.is_empty() {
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
        let checkpoints: Vec<SimulationCheckpoint> = systems.iter().map(|s| s.checkpoint()).collect();
        for (b, c) in checkpoints.iter().enumerate() {
            if c.pending_scale != [1.0; 3] {
                return Err(GpuError::invalid(
                    format!("systems[{b}].pending_scale"),
                    format!("{:?}", c.pending_scale),
                    "no pending box scaling (the GPU backend runs at fixed box)",
                ));
            }
        }
        // Row capacity from the longest initial rows.
        let mut longest = 0usize;
        for c in &checkpoints {
            let n = c.position.len();
            let mut up = vec![0usize; n];
            let mut lo = vec![0usize; n];
            for (&i, &j) in c.pair_owner.iter().zip(&c.pair_partner) {
                up[i as usize] += 1;
                lo[j as usize] += 1;
            }
            longest = longest.max(up.into_iter().chain(lo).max().unwrap_or(0));
        }
        let cap = match options.row_capacity {
            Some(k) => {
                if (k as usize) < longest || k == 0 {
                    return Err(GpuError::invalid(
                        "row_capacity",
                        k,
                        format!("at least the longest initial row, {longest}"),
                    ));
                }
                k
            }
            None => ((longest * 3 / 2 + 8).max(16).next_multiple_of(8)) as u32,
        };
        let (ku, kl) = (cap, cap);
        let p = options.precision;

        // Host records and per-system structs.
        let mut host = Vec::with_capacity(checkpoints.len());
        let mut sys_real = Vec::new();
        let mut sys_index = Vec::new();
        let mut sys_dyn = Vec::new();
        let mut flags = Vec::new();
        let (mut first, mut cells) = (0usize, 0usize);
        for c in &checkpoints {
            let n = c.position.len();
            let dims = cell_dims(c.lengths, c.range);
            let ncell = dims.iter().map(|&d| d as usize).product::<usize>();
            let index = SystemIndex {
                first: first as u32,
                count: n as u32,
                cell_first: cells as u32,
                nx: dims[0],
                ny: dims[1],
                nz: dims[2],
                spheres: c.length.iter().all(|&l| l == 0.0) as u32,
                running: 1,
            };
            sys_real.push(SystemReal::of(c, dims));
            sys_index.push(index);
            sys_dyn.push(SystemDyn {
                offset: c.offset,
                offset_base: c.offset,
                since_build: c.strain_path - c.reference_strain_path,
                slack: c.slack,
            });
            flags.extend_from_slice(&[0, 0, u32::MAX, 0, 0, 0, 0, 0]);
            host.push(HostSystem {
                params: c.params,
                first,
                n,
                lengths: c.lengths,
                range: c.range,
                mass: c.mass,
                diameter: c.diameter.clone(),
                length: c.length.clone(),
                inv_inertia: c.inv_inertia.clone(),
                step0: c.step,
                step: c.step,
                time: c.time,
                strain: c.strain,
                strain_path: c.strain_path,
                domain: LeesEdwardsBox::new(c.lengths, c.params.shear_rate)?.with_offset(c.offset),
                builds0: c.builds,
                active: true,
                index,
            });
            first += n;
            cells += ncell;
        }
        let n_total = first;
        let (kus, kls) = (ku as usize, kl as usize);
        let rb = p.bytes() as u64;
        let pout_bytes = (n_total * kus * PAIR_OUT) as u64 * rb;
        let limit = ctx.max_binding_bytes();
        if pout_bytes > limit {
            return Err(GpuError::invalid(
                "particles",
                n_total,
                format!(
                    "the pair outputs need {pout_bytes} bytes in one binding, this device allows {limit}: fewer particles, f32, or a smaller row_capacity"
                ),
            ));
        }

        let groups = n_total.div_ceil(WG as usize).max(cells.div_ceil(SCAN_WG as usize));
        let max_groups = ctx.device.limits().max_compute_workgroups_per_dimension as usize;
        if groups > max_groups {
            return Err(GpuError::invalid(
                "particles",
                n_total,
                format!(
                    "at most {} particles (and cells) per ensemble on this device ({max_groups} workgroups of {WG})",
                    max_groups * WG as usize
                ),
            ));
        }
        // Particle arrays.
        let mut psys = Vec::with_capacity(n_total);
        let mut shape = Vec::with_capacity(4 * n_total);
        let (mut pos, mut vel, mut angm, mut angv) = (vec![], vec![], vec![], vec![]);
        let (mut quat, mut axis, mut force, mut torque) = (vec![], vec![], vec![], vec![]);
        let (mut disp, mut refax, mut image) = (vec![], vec![], vec![]);
        let mut up_j = vec![0u32; n_total * kus];
        let mut rown = vec![0u32; 4 * n_total];
        let mut hist = vec![0.0f64; 3 * n_total * kus];
        let mut lo_ref = vec![u32::MAX; n_total * kls];
        for (b, (c, h)) in checkpoints.iter().zip(&host).enumerate() {
            let f = h.first;
            for i in 0..h.n {
                psys.push(b as u32);
                shape.extend_from_slice(&[
                    0.5 * c.length[i],
                    0.5 * c.diameter[i],
                    c.inv_inertia[i][0],
                    c.inv_inertia[i][1],
                ]);
                let q = c.orientation[i];
                quat.extend_from_slice(&[q[1], q[2], q[3], q[0]]);
                image.extend_from_slice(&[c.image[i][0], c.image[i][1], c.image[i][2], 0]);
            }
            pos.extend(vec4s(&c.position));
            vel.extend(vec4s(&c.velocity));
            angm.extend(vec4s(&c.angular_momentum));
            angv.extend(vec4s(&c.angular_velocity));
            axis.extend(vec4s(&c.axis));
            force.extend(vec4s(&c.force));
            torque.extend(vec4s(&c.torque));
            disp.extend(vec4s(&c.displacement));
            refax.extend(vec4s(&c.reference_axis));
            for (k, (&i, &j)) in c.pair_owner.iter().zip(&c.pair_partner).enumerate() {
                let (gi, gj) = (f + i as usize, f + j as usize);
                let s = rown[4 * gi] as usize;
                up_j[gi * kus + s] = gj as u32;
                hist[3 * (gi * kus + s)..3 * (gi * kus + s) + 3].copy_from_slice(&c.pair_history[k]);
                rown[4 * gi] += 1;
                let l = rown[4 * gj + 1] as usize;
                lo_ref[gj * kls + l] = (gi * kus + s) as u32;
                rown[4 * gj + 1] += 1;
            }
        }

        let d = &ctx.device;
        let rs = |label: &str, v: &[f64]| storage(d, label, &encode_reals(v, p));
        let us = |label: &str, v: &[u32]| storage(d, label, bytemuck::cast_slice(v));
        let scan_blocks = cells.div_ceil(SCAN_WG as usize);
        let by_binding = vec![
            (B_SYS, rs("sys", reals_of(&sys_real))),
            (B_SYSI, us("sysi", bytemuck::cast_slice(&sys_index))),
            (B_DYNR, rs("dynr", reals_of(&sys_dyn))),
            (B_FLAGS, us("flags", &flags)),
            (B_PSYS, us("psys", &psys)),
            (B_SHAPE, rs("shape", &shape)),
            (B_POS, rs("pos", &pos)),
            (B_VEL, rs("vel", &vel)),
            (B_ANGM, rs("angm", &angm)),
            (B_ANGV, rs("angv", &angv)),
            (B_QUAT, rs("quat", &quat)),
            (B_AXIS, rs("axis", &axis)),
            (B_FORCE, rs("force", &force)),
            (B_TORQUE, rs("torque", &torque)),
            (B_DISP, rs("disp", &disp)),
            (B_REFAX, rs("refax", &refax)),
            (B_IMAGE, storage(d, "image", bytemuck::cast_slice(&image))),
            (B_UP_J, us("up_j", &up_j)),
            (B_ROWN, us("rown", &rown)),
            (B_HIST, rs("hist", &hist)),
            (B_POUT, zeroed(d, "pout", pout_bytes)),
            (B_LO_REF, us("lo_ref", &lo_ref)),
            (B_NEW_J, zeroed(d, "new_j", (n_total * (kus + kls) * 4) as u64)),
            (B_NEW_HIST, zeroed(d, "new_hist", (3 * n_total * kus) as u64 * rb)),
            (B_CELL_COUNT, zeroed(d, "cell_count", (cells * 4) as u64)),
            (B_CELL_START, zeroed(d, "cell_start", ((cells + 1) * 4) as u64)),
            (B_SCAN_SUMS, zeroed(d, "scan_sums", (scan_blocks * 4) as u64)),
            (B_CELL_ITEMS, zeroed(d, "cell_items", (n_total * 4) as u64)),
            (B_OBS_PART, zeroed(d, "obs_part", (n_total * OBS) as u64 * rb)),
            (B_OBS_SYS, zeroed(d, "obs_sys", (host.len() * OBS) as u64 * rb)),
            (B_BETA, zeroed(d, "beta", (host.len() * BETA_BINS * 4) as u64)),
        ];
        let ctl = |history_on, record| {
            uniform(
                d,
                "control",
                bytemuck::bytes_of(&Control {
                    history_on,
                    record,
                    pad0: 0,
                    pad1: 0,
                }),
            )
        };
        let buffers = Buffers {
            by_binding,
            control: [ctl(1, 0), ctl(1, 1), ctl(0, 1)],
        };
        let storage_entries: Vec<(u32, bool)> = buffers
            .by_binding
            .iter()
            .map(|(b, _)| (*b, READ_ONLY.contains(b)))
            .collect();
        let layout0 = layout(d, "step", &storage_entries, &[]);
        let layout1 = layout(d, "control", &[], &[0]);
        let pl = d.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: Some("step"),
            bind_group_layouts: &[Some(&layout0), Some(&layout1)],
            immediate_size: 0,
        });
        let source = step_source(p, ku, kl);
        let m = module(d, "step", &source)?;
        let list = STEP_ENTRIES
            .iter()
            .map(|e| pipeline(d, &pl, &m, e))
            .collect::<Result<Vec<_>>>()?;
        let refs: Vec<(u32, &wgpu::Buffer)> = buffers.by_binding.iter().map(|(b, x)| (*b, x)).collect();
        let group = bind_group(d, "step", &layout0, &refs);
        let control = [0, 1, 2].map(|k| bind_group(d, "control", &layout1, &[(0, &buffers.control[k])]));
        Ok(GpuEnsemble {
            device: ctx.device.clone(),
            queue: ctx.queue.clone(),
            options,
            ku,
            kl,
            n_total,
            n_cells: cells,
            systems: host,
            buffers,
            group,
            control,
            pipelines: Pipelines { list },
            encoder: None,
            pending: 0,
            last_submission: None,
            recorded: false,
            adapter: ctx.describe(),
        })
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
        self.n_total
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
        let offset = (b * std::mem::size_of::<SystemIndex>()) as u64;
        self.queue.write_buffer(
            self.buffers.get(B_SYSI),
            offset,
            bytemuck::bytes_of(&s.index),
        );
        Ok(())
    }

    fn encode_step(&mut self, record: bool) {
        if self.encoder.is_none() && self.options.precision == Precision::F32 {
            // A new submission: its steps count from the host's exact offsets.
            let rb = Precision::F32.bytes() as u64;
            for (b, s) in self.systems.iter().enumerate() {
                let base = encode_reals(&[s.domain.offset()], Precision::F32);
                self.queue
                    .write_buffer(self.buffers.get(B_DYNR), (4 * b as u64 + 1) * rb, &base);
                self.queue.write_buffer(
                    self.buffers.get(B_FLAGS),
                    ((FLAGS * b + FLAG_BASE_STEPS) * 4) as u64,
                    bytemuck::bytes_of(&0u32),
                );
            }
        }
        let n = self.n_total as u32;
        let b = self.systems.len() as u32;
        let cells = self.n_cells as u32;
        let enc = self.encoder.get_or_insert_with(|| {
            self.device
                .create_command_encoder(&wgpu::CommandEncoderDescriptor { label: Some("steps") })
        });
        let mut pass = enc.begin_compute_pass(&wgpu::ComputePassDescriptor {
            label: Some("step"),
            timestamp_writes: None,
        });
        pass.set_bind_group(0, &self.group, &[]);
        let ctl = if record { CONTROL_RECORD } else { CONTROL_NORMAL };
        pass.set_bind_group(1, &self.control[ctl], &[]);
        let p = &self.pipelines;
        let per_particle = n.div_ceil(WG).max(1);
        let per_system = b.div_ceil(64).max(1);
        let per_cell = cells.div_ceil(SCAN_WG).max(1);
        let mut run = |name: &str, groups: u32| {
            pass.set_pipeline(p.get(name));
            pass.dispatch_workgroups(groups, 1, 1);
        };
        run("advance_box", per_system);
        run("kick_drift", per_particle);
        run("decide", per_system);
        run("cell_count_kernel", per_particle);
        run("scan_local", per_cell);
        run("scan_blocks", 1);
        run("scan_add", per_cell);
        run("cell_scatter", per_particle);
        run("build_rows", per_particle);
        run("commit_rows", per_particle);
        run("lower_rows", per_particle);
        run("pair_forces", per_particle);
        run("gather_kick", per_particle);
        if record {
            run("reduce_observations", b);
        }
        drop(pass);
        let _ = RED_WG;
        for s in self.systems.iter_mut().filter(|s| s.active) {
            let dt = s.params.dt;
            s.step += 1;
            s.time += dt;
            s.strain += s.params.shear_rate * dt;
            s.strain_path += (s.params.shear_rate * dt).abs();
            s.domain.advance(dt);
        }
        self.recorded = record;
        self.pending += 1;
        if self.pending >= self.options.steps_per_submit {
            self.submit();
        }
    }

    /// Submits the encoded steps, keeping at most two submissions in flight.
    fn submit(&mut self) {
        if let Some(enc) = self.encoder.take() {
            let idx = self.queue.submit([enc.finish()]);
            if let Some(prev) = self.last_submission.replace(idx) {
                let _ = self.device.poll(wgpu::PollType::Wait {
                    submission_index: Some(prev),
                    timeout: None,
                });
            }
        }
        self.pending = 0;
    }

    fn flush(&mut self) {
        self.submit();
    }

    /// Advances every active system by one step (encoded; submitted in batches).
    pub fn step(&mut self) {
        self.encode_step(false);
    }

    /// Advances one step and records its observations ([`GpuEnsemble::observe`]).
    pub fn step_recording(&mut self) {
        self.encode_step(true);
    }

    /// Advances `steps` steps, recording the last, and checks every system for trouble.
    pub fn run(&mut self, steps: u64) -> Result<()> {
        for k in 0..steps {
            self.encode_step(k + 1 == steps);
        }
        self.check()
    }

    /// Waits for the device and reports the first system that became unstable, outgrew its
    /// neighbour rows, or lost list symmetry.
    pub fn check(&mut self) -> Result<()> {
        self.check_systems(None)
    }

    /// [`GpuEnsemble::check`] of system `b` alone (another system's trouble is not its own).
    pub fn check_system(&mut self, b: usize) -> Result<()> {
        self.check_systems(Some(b))
    }

    fn check_systems(&mut self, only: Option<usize>) -> Result<()> {
        self.flush();
        let bytes = read_ranges(
            &self.device,
            &self.queue,
            &[(self.buffers.get(B_FLAGS), 0, (self.systems.len() * FLAGS * 4) as u64)],
        )?;
        let f: Vec<u32> = bytemuck::pod_collect_to_vec(&bytes[0]);
        for (b, s) in self.systems.iter().enumerate() {
            if !s.active || only.is_some_and(|o| o != b) {
                // A retired system keeps whatever it met; it no longer advances.
                continue;
            }
            let g = &f[FLAGS * b..FLAGS * (b + 1)];
            if g[FLAG_BAD] != u32::MAX {
                return Err(GpuError::Unstable {
                    system: b,
                    step: s.step0 + g[FLAG_BAD] as u64,
                    reason: "a position or orientation is not finite".into(),
                });
            }
            if g[FLAG_OVERFLOW] > 0 {
                return Err(GpuError::RowOverflow {
                    system: b,
                    needed: g[FLAG_OVERFLOW],
                    capacity: self.ku,
                });
            }
            if g[FLAG_ASYM] > 0 {
                return Err(GpuError::Unstable {
                    system: b,
                    step: s.step0 + g[FLAG_STEPS] as u64,
                    reason: format!("{} pairs were listed from one side only", g[FLAG_ASYM]),
                });
            }
        }
        Ok(())
    }

    /// The Lees-Edwards offset of system `b` as the device uses it (in the ensemble's
    /// precision; [`GpuEnsemble::download`] gives the host's exact one in f32).
    pub fn device_offset(&mut self, b: usize) -> Result<f64> {
        self.flush();
        let rb = self.options.precision.bytes() as u64;
        let bytes = read_ranges(
            &self.device,
            &self.queue,
            &[(self.buffers.get(B_DYNR), 4 * b as u64 * rb, rb)],
        )?;
        Ok(decode_reals(&bytes[0], self.options.precision)[0])
    }

    /// Neighbour-list builds of system `b` so far (the core's count plus the device's).
    pub fn builds(&mut self, b: usize) -> Result<u64> {
        self.flush();
        let bytes = read_ranges(
            &self.device,
            &self.queue,
            &[(self.buffers.get(B_FLAGS), (b * FLAGS * 4) as u64, (FLAGS * 4) as u64)],
        )?;
        let f: Vec<u32> = bytemuck::pod_collect_to_vec(&bytes[0]);
        Ok(self.systems[b].builds0 + f[FLAG_BUILDS] as u64)
    }

    /// Observations of every system at the last step, which must have been recorded.
    pub fn observe(&mut self) -> Result<Vec<GpuObservation>> {
        if !self.recorded {
            return Err(GpuError::invalid(
                "observe",
                "the last step",
                "a recorded step (step_recording, or the end of run)",
            ));
        }
        self.check()?;
        let p = self.options.precision;
        let nb = self.systems.len();
        let bytes = read_ranges(
            &self.device,
            &self.queue,
            &[
                (self.buffers.get(B_OBS_SYS), 0, (nb * OBS * p.bytes()) as u64),
                (self.buffers.get(B_BETA), 0, (nb * BETA_BINS * 4) as u64),
            ],
        )?;
        let o = decode_reals(&bytes[0], p);
        let beta: Vec<u32> = bytemuck::pod_collect_to_vec(&bytes[1]);
        Ok((0..nb)
            .map(|b| self.observation_of(b, &o[OBS * b..OBS * (b + 1)], &beta[BETA_BINS * b..BETA_BINS * (b + 1)]))
            .collect())
    }

    fn observation_of(&self, b: usize, o: &[f64], beta: &[u32]) -> GpuObservation {
        let s = &self.systems[b];
        let volume: f64 = s.lengths.iter().product();
        let tensor = |at: usize| Matrix3::from_row_slice(&o[at..at + 9]);
        let n = s.n as f64;
        let nematic = (tensor(obs::NEMATIC) / n - Matrix3::identity() / 3.0) * 1.5;
        let (s2, director) = s2_and_director(&nematic);
        let contacts = o[obs::CONTACTS];
        let (side, end) = (o[obs::SIDE], o[obs::END]);
        let ratio = if end > 0.0 {
            side / end
        } else if side > 0.0 {
            f64::INFINITY
        } else {
            0.0
        };
        let w = 180.0 / BETA_BINS as f64;
        GpuObservation {
            observation: Observation {
                step: s.step,
                time: s.time,
                strain: s.strain,
                pressure_tensor: PressureTensor {
                    kinetic: tensor(obs::KIN) * (s.mass / volume),
                    contact: tensor(obs::CONTACT) / volume,
                },
                nematic,
                s2,
                director,
                contacts: ContactStats {
                    contacts: contacts.round() as usize,
                    coordination: 2.0 * contacts / n,
                    side_per_particle: side / n,
                    end_per_particle: end / n,
                    side_end_ratio: ratio,
                    sliding_fraction: if contacts > 0.0 {
                        o[obs::SLIDING] / contacts
                    } else {
                        0.0
                    },
                    underconnected: o[obs::UNDER].round() as usize,
                },
                // Not yet reduced on the device.
                fabric: Matrix3::zeros(),
                energies: Energies {
                    translational: o[obs::E_TRANS],
                    translational_peculiar: o[obs::E_PEC],
                    rotational: o[obs::E_ROT],
                    elastic_normal: o[obs::E_NORMAL],
                    elastic_tangential: o[obs::E_TANG],
                },
            },
            beta_xy_histogram: beta.iter().map(|&c| c as f64 / (n * w)).collect(),
            max_overlap_ratio: o[obs::MAX_OVERLAP],
            nonfinite: o[obs::BAD] > 0.0,
        }
    }

    /// System `b` as a core simulation: its state, box, Verlet list and histories as they
    /// are on the device (in f32 mode, rounded to f32). Its contacts are not recorded.
    pub fn download(&mut self, b: usize) -> Result<Simulation> {
        Ok(Simulation::restore(self.download_checkpoint(b)?)?)
    }

    /// [`GpuEnsemble::download`] as a checkpoint. Checks the ensemble first, so that no
    /// snapshot or checkpoint is ever taken of a state that went wrong since the last check.
    pub fn download_checkpoint(&mut self, b: usize) -> Result<SimulationCheckpoint> {
        if b >= self.systems.len() {
            return Err(GpuError::invalid("system", b, format!("0..{}", self.systems.len())));
        }
        self.check_system(b)?;
        let p = self.options.precision;
        let rb = p.bytes() as u64;
        let s = self.systems[b].clone();
        let (f, n) = (s.first as u64, s.n as u64);
        let (ku, _kl) = (self.ku as u64, self.kl as u64);
        let v4 = |binding| (self.buffers.get(binding), 4 * f * rb, 4 * n * rb);
        let ranges = [
            v4(B_POS),
            v4(B_VEL),
            v4(B_ANGM),
            v4(B_ANGV),
            v4(B_QUAT),
            v4(B_AXIS),
            v4(B_FORCE),
            v4(B_TORQUE),
            v4(B_DISP),
            v4(B_REFAX),
            (self.buffers.get(B_IMAGE), 16 * f, 16 * n),
            (self.buffers.get(B_UP_J), 4 * f * ku, 4 * n * ku),
            (self.buffers.get(B_ROWN), 16 * f, 16 * n),
            (self.buffers.get(B_HIST), 3 * f * ku * rb, 3 * n * ku * rb),
            (self.buffers.get(B_DYNR), (4 * b) as u64 * rb, 4 * rb),
            (self.buffers.get(B_FLAGS), (b * FLAGS * 4) as u64, (FLAGS * 4) as u64),
        ];
        let bytes = read_ranges(&self.device, &self.queue, &ranges)?;
        let r = |k: usize| decode_reals(&bytes[k], p);
        let v3 = |k: usize| -> Vec<[f64; 3]> {
            r(k).chunks_exact(4).map(|c| [c[0], c[1], c[2]]).collect()
        };
        let quat: Vec<[f64; 4]> = r(4).chunks_exact(4).map(|c| [c[3], c[0], c[1], c[2]]).collect();
        let image: Vec<[i32; 3]> = bytemuck::pod_collect_to_vec::<u8, i32>(&bytes[10])
            .chunks_exact(4)
            .map(|c| [c[0], c[1], c[2]])
            .collect();
        let up_j: Vec<u32> = bytemuck::pod_collect_to_vec(&bytes[11]);
        let rown: Vec<u32> = bytemuck::pod_collect_to_vec(&bytes[12]);
        let hist = r(13);
        let dynr = r(14);
        let flags: Vec<u32> = bytemuck::pod_collect_to_vec(&bytes[15]);
        let (mut owner, mut partner, mut history) = (vec![], vec![], vec![]);
        let kus = ku as usize;
        for i in 0..s.n {
            for k in 0..rown[4 * i] as usize {
                owner.push(i as u32);
                partner.push(up_j[i * kus + k] - s.first as u32);
                let h = &hist[3 * (i * kus + k)..3 * (i * kus + k) + 3];
                history.push([h[0], h[1], h[2]]);
            }
        }
        Ok(SimulationCheckpoint {
            params: s.params,
            step: s.step,
            time: s.time,
            strain: s.strain,
            lengths: s.lengths,
            // f64: the device's offset, the core's arithmetic to the bit; f32: the host's exact one.
            offset: match p {
                Precision::F64 => dynr[0],
                Precision::F32 => s.domain.offset(),
            },
            strain_path: s.strain_path,
            pending_scale: [1.0; 3],
            mass: s.mass,
            position: v3(0),
            orientation: quat,
            velocity: v3(1),
            angular_momentum: v3(2),
            angular_velocity: v3(3),
            axis: v3(5),
            force: v3(6),
            torque: v3(7),
            diameter: s.diameter.clone(),
            length: s.length.clone(),
            inv_inertia: s.inv_inertia.clone(),
            image,
            pair_owner: owner,
            pair_partner: partner,
            pair_history: history,
            displacement: v3(8),
            reference_axis: v3(9),
            reference_strain_path: s.strain_path - dynr[2],
            slack: dynr[3],
            range: s.range,
            builds: s.builds0 + flags[FLAG_BUILDS] as u64,
        })
    }

    /// Pairs `(i, j)`, `i < j`, of system `b` that touched at the last force evaluation, in
    /// list order (the core's `Simulation::contacts` order).
    pub fn touching_pairs(&mut self, b: usize) -> Result<Vec<(u32, u32)>> {
        self.flush();
        let p = self.options.precision;
        let rb = p.bytes() as u64;
        let s = &self.systems[b];
        let (f, n, ku) = (s.first as u64, s.n as u64, self.ku as u64);
        let bytes = read_ranges(
            &self.device,
            &self.queue,
            &[
                (self.buffers.get(B_UP_J), 4 * f * ku, 4 * n * ku),
                (self.buffers.get(B_ROWN), 16 * f, 16 * n),
                (self.buffers.get(B_POUT), PAIR_OUT as u64 * f * ku * rb, PAIR_OUT as u64 * n * ku * rb),
            ],
        )?;
        let up_j: Vec<u32> = bytemuck::pod_collect_to_vec(&bytes[0]);
        let rown: Vec<u32> = bytemuck::pod_collect_to_vec(&bytes[1]);
        let pout = decode_reals(&bytes[2], p);
        let kus = ku as usize;
        let mut out = Vec::new();
        for i in 0..s.n {
            for k in 0..rown[4 * i] as usize {
                let q = i * kus + k;
                if pout[PAIR_OUT * q + 9] != 0.0 {
                    out.push((i as u32, up_j[q] - s.first as u32));
                }
            }
        }
        Ok(out)
    }

    /// Bytes held on the device.
    pub fn device_bytes(&self) -> u64 {
        self.buffers.by_binding.iter().map(|(_, b)| b.size()).sum()
    }
}

/// Largest absolute difference of two lists of vectors, over the largest magnitude (for tests
/// and the f32 error report).
pub fn relative_difference(a: &[Vector3<f64>], b: &[Vector3<f64>]) -> f64 {
    let scale = a.iter().map(|v| v.norm()).fold(0.0, f64::max).max(1e-300);
    a.iter().zip(b).map(|(x, y)| (x - y).norm()).fold(0.0, f64::max) / scale
}
