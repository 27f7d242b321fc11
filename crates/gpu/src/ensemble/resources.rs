//! What an ensemble holds on the device: the step buffers (checked against the device's
//! limits first), the step pipelines and their bind groups.

use super::pack::{Particles, Systems, contents};
use crate::context::{GpuContext, Precision};
use crate::device::{bind_group, layout, module, pipeline, storage, uniform, zeroed};
use crate::error::{DeviceLimit, GpuError, Result};
use crate::layout::{Buf, Control, Ctl, Extent};
use crate::shader::{Dispatch, SCAN_WG, STEP, SYS_WG, WG, step_source};

/// Workgroups of a kernel dispatched as `d` over `e`.
pub(super) fn workgroups(d: Dispatch, e: &Extent) -> u64 {
    match d {
        Dispatch::PerSystem => e.systems.div_ceil(SYS_WG as u64).max(1),
        Dispatch::PerParticle => e.particles.div_ceil(WG as u64).max(1),
        Dispatch::PerCell => e.cells.div_ceil(SCAN_WG as u64).max(1),
        Dispatch::GroupPerSystem => e.systems,
        Dispatch::Single => 1,
    }
}

/// Largest buffer one binding may hold on `ctx`.
fn binding_limit(ctx: &GpuContext) -> u64 {
    ctx.max_binding_bytes().min(ctx.device.limits().max_buffer_size)
}

fn max_workgroups(ctx: &GpuContext) -> u64 {
    ctx.device.limits().max_compute_workgroups_per_dimension as u64
}

/// Particles one ensemble can hold on `ctx` in precision `p` with rows of `row_capacity`
/// slots: every buffer that grows with the particles fits one binding, and the per-particle
/// kernels fit one dispatch.
pub(super) fn max_particles(ctx: &GpuContext, p: Precision, row_capacity: u32) -> usize {
    let k = row_capacity as u64;
    let one = Extent { particles: 1, systems: 0, cells: 0, ku: k, kl: k };
    let limit = binding_limit(ctx);
    let by_bytes = Buf::ALL
        .iter()
        .map(|b| b.bytes(&one, p))
        .filter(|&per_particle| per_particle > 0)
        .map(|per_particle| limit / per_particle)
        .min()
        .unwrap_or(u64::MAX);
    let by_groups = max_workgroups(ctx) * WG as u64;
    by_bytes.min(by_groups) as usize
}

/// Refuses an ensemble of extent `e` that the device cannot hold: a buffer beyond one
/// binding, a dispatch beyond the workgroup limit.
pub(super) fn check_fits(ctx: &GpuContext, e: &Extent, p: Precision) -> Result<()> {
    let too_large = |what, needed, limit| GpuError::TooLarge {
        particles: e.particles as usize,
        what,
        needed,
        limit,
        max_particles: max_particles(ctx, p, e.ku as u32),
    };
    let limit = binding_limit(ctx);
    let largest = Buf::ALL.iter().max_by_key(|b| b.bytes(e, p)).expect("buffers");
    let needed = largest.bytes(e, p);
    if needed > limit {
        return Err(too_large(DeviceLimit::BindingBytes { buffer: largest.def().name }, needed, limit));
    }
    let limit = max_workgroups(ctx);
    for k in &STEP {
        let needed = workgroups(k.dispatch, e);
        if needed > limit {
            return Err(too_large(DeviceLimit::Workgroups { kernel: k.entry }, needed, limit));
        }
    }
    Ok(())
}

/// What each step kernel is told: normal steps, recorded steps, set-up evaluations.
const CONTROLS: [Control; 3] = [
    Control { history_on: 1, record: 0, pad0: 0, pad1: 0 },
    Control { history_on: 1, record: 1, pad0: 0, pad1: 0 },
    Control { history_on: 0, record: 1, pad0: 0, pad1: 0 },
];
/// The control of a step that is not recorded.
pub(super) const CONTROL_NORMAL: usize = 0;
/// The control of a recorded step.
pub(super) const CONTROL_RECORD: usize = 1;

/// The step buffers, by binding.
pub(super) struct Buffers {
    step: Vec<wgpu::Buffer>,
    control: Vec<wgpu::Buffer>,
}

impl Buffers {
    /// Every step buffer, filled from the packed systems or zeroed, and the controls.
    pub fn new(d: &wgpu::Device, e: &Extent, s: &Systems, a: &Particles, p: Precision) -> Self {
        let step = Buf::ALL
            .iter()
            .map(|&b| {
                let name = b.def().name;
                match contents(b, s, a, p) {
                    Some(bytes) => {
                        debug_assert_eq!(bytes.len() as u64, b.bytes(e, p), "{name}");
                        storage(d, name, &bytes)
                    }
                    None => zeroed(d, name, b.bytes(e, p)),
                }
            })
            .collect();
        let name = Ctl::Control.def().name;
        let control = CONTROLS.iter().map(|c| uniform(d, name, bytemuck::bytes_of(c))).collect();
        Buffers { step, control }
    }

    /// The buffer of a binding.
    pub fn get(&self, b: Buf) -> &wgpu::Buffer {
        &self.step[b as usize]
    }

    /// Bytes of the step buffers.
    pub fn bytes(&self) -> u64 {
        self.step.iter().map(|b| b.size()).sum()
    }
}

/// The step pipelines (in [`STEP`] order) and their bind groups.
pub(super) struct Pipelines {
    list: Vec<wgpu::ComputePipeline>,
    pub group: wgpu::BindGroup,
    pub control: Vec<wgpu::BindGroup>,
}

impl Pipelines {
    /// Compiles the step module for rows of `ku` and `kl` slots and binds `buffers`.
    pub fn new(d: &wgpu::Device, p: Precision, ku: u32, kl: u32, buffers: &Buffers) -> Result<Self> {
        let storage_entries: Vec<(u32, bool)> =
            Buf::ALL.iter().map(|b| (b.def().binding, b.def().read_only())).collect();
        let layout0 = layout(d, "step", &storage_entries, &[]);
        let layout1 = layout(d, "control", &[], &[Ctl::Control.def().binding]);
        let pl = d.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: Some("step"),
            bind_group_layouts: &[Some(&layout0), Some(&layout1)],
            immediate_size: 0,
        });
        let m = module(d, "step", &step_source(p, ku, kl))?;
        let list = STEP
            .iter()
            .map(|k| pipeline(d, &pl, &m, k.entry))
            .collect::<Result<Vec<_>>>()?;
        let refs: Vec<(u32, &wgpu::Buffer)> = Buf::ALL.iter().map(|&b| (b.def().binding, buffers.get(b))).collect();
        let group = bind_group(d, "step", &layout0, &refs);
        let control = buffers
            .control
            .iter()
            .map(|c| bind_group(d, "control", &layout1, &[(Ctl::Control.def().binding, c)]))
            .collect();
        Ok(Pipelines { list, group, control })
    }

    /// The pipeline of the `k`-th kernel of [`STEP`].
    pub fn kernel(&self, k: usize) -> &wgpu::ComputePipeline {
        &self.list[k]
    }
}
