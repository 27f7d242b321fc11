//! What an ensemble holds on the device: the step buffers (checked against the device's
//! limits first), and for each kernel its pipeline and a bind group of exactly the buffers it
//! uses (naga's reflection of the module, [`crate::reflect`]).

use std::collections::HashMap;

use super::pack::{Particles, Systems, contents};
use crate::context::{GpuContext, Precision};
use crate::device::{bind_group, layout, module, pipeline, storage, uniform, zeroed};
use crate::error::{DeviceLimit, GpuError, Result};
use crate::layout::{Buf, Control, Ctl, Extent};
use crate::reflect::entry_uses;
use crate::shader::{Dispatch, Kernel, REBUILD_WG, WG, step_source};

/// Workgroups (x, y) of a kernel dispatched directly as `d` over `e`; an indirect dispatch
/// gets at most these (its `decide`-set grid is never larger).
pub(super) fn workgroups(d: Dispatch, e: &Extent) -> [u64; 2] {
    let per_system = |size: u32| e.largest.div_ceil(size as u64).max(1);
    match d {
        Dispatch::PerParticle => [per_system(WG), e.systems],
        Dispatch::RebuiltParticles => [per_system(REBUILD_WG), e.systems],
        Dispatch::RebuiltSystems => [e.systems, 1],
        Dispatch::GroupPerSystem => [e.systems, 1],
        Dispatch::Single => [1, 1],
    }
}

/// Largest buffer one binding may hold on `ctx`.
fn binding_limit(ctx: &GpuContext) -> u64 {
    ctx.max_binding_bytes().min(ctx.device.limits().max_buffer_size)
}

fn max_workgroups(ctx: &GpuContext) -> u64 {
    ctx.device.limits().max_compute_workgroups_per_dimension as u64
}

/// Bytes of workgroup memory `build_rows` keeps its rows in, for rows of `k` slots.
pub(super) fn build_rows_storage(k: u32) -> u64 {
    REBUILD_WG as u64 * 2 * k as u64 * 4
}

/// Particles one ensemble can hold on `ctx` in precision `p` with rows of `row_capacity`
/// slots: every buffer that grows with the particles fits one binding, and the per-particle
/// kernels of one system fit one dispatch.
pub(super) fn max_particles(ctx: &GpuContext, p: Precision, row_capacity: u32) -> usize {
    let k = row_capacity as u64;
    let one = Extent { particles: 1, systems: 0, cells: 0, ku: k, kl: k, largest: 1 };
    let limit = binding_limit(ctx);
    let by_bytes = Buf::ALL
        .iter()
        .map(|b| b.bytes(&one, p))
        .filter(|&per_particle| per_particle > 0)
        .map(|per_particle| limit / per_particle)
        .min()
        .unwrap_or(u64::MAX);
    let by_groups = max_workgroups(ctx) * REBUILD_WG.min(WG) as u64;
    by_bytes.min(by_groups) as usize
}

/// Refuses an ensemble of extent `e` that the device cannot hold: a buffer beyond one
/// binding, a dispatch beyond the workgroup limit, rows beyond the workgroup memory.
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
    for &k in Kernel::ALL {
        let needed = workgroups(k.dispatch(), e).into_iter().max().unwrap_or(1);
        if needed > limit {
            return Err(too_large(DeviceLimit::Workgroups { kernel: k.entry() }, needed, limit));
        }
    }
    let limit = ctx.device.limits().max_compute_workgroup_storage_size as u64;
    let needed = build_rows_storage(e.ku.max(e.kl) as u32);
    if needed > limit {
        return Err(too_large(DeviceLimit::WorkgroupStorage { kernel: Kernel::BuildRows.entry() }, needed, limit));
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
                // The rebuild kernels' grids are read from their buffer.
                let extra = if b == Buf::DispatchArgs { wgpu::BufferUsages::INDIRECT } else { wgpu::BufferUsages::empty() };
                match contents(b, s, a, p) {
                    Some(bytes) => {
                        debug_assert_eq!(bytes.len() as u64, b.bytes(e, p), "{name}");
                        storage(d, name, &bytes, extra)
                    }
                    None => zeroed(d, name, b.bytes(e, p), extra),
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

/// One kernel on the device: its pipeline and the bind group of its buffers.
struct Compiled {
    pipeline: wgpu::ComputePipeline,
    group: wgpu::BindGroup,
    /// Storage buffers it binds.
    bindings: usize,
}

/// The step kernels and the bind groups of the controls.
pub(super) struct Pipelines {
    kernels: HashMap<Kernel, Compiled>,
    pub control: Vec<wgpu::BindGroup>,
}

impl Pipelines {
    /// Compiles the step module for rows of `ku` and `kl` slots and `e.particles` particles,
    /// and binds to each kernel the buffers it uses.
    pub fn new(ctx: &GpuContext, p: Precision, e: &Extent, buffers: &Buffers) -> Result<Self> {
        let d = &ctx.device;
        let source = step_source(p, e.ku as u32, e.kl as u32, e.particles as u32);
        let m = module(d, "step", &source)?;
        let uses = entry_uses(&source)?;
        let control_layout = layout(d, "control", &[], &[Ctl::Control.def().binding]);
        let by_name: HashMap<&str, Buf> = Buf::ALL.iter().map(|&b| (b.def().name, b)).collect();
        let max_storage = d.limits().max_storage_buffers_per_shader_stage as u64;
        let mut kernels = HashMap::new();
        for &k in Kernel::ALL {
            let bufs: Vec<Buf> = uses[k.entry()]
                .iter()
                .filter(|u| u.group == 0)
                .map(|u| by_name[u.name.as_str()])
                .collect();
            if bufs.len() as u64 > max_storage {
                return Err(GpuError::TooLarge {
                    particles: e.particles as usize,
                    what: DeviceLimit::StorageBuffers { kernel: k.entry() },
                    needed: bufs.len() as u64,
                    limit: max_storage,
                    max_particles: max_particles(ctx, p, e.ku as u32),
                });
            }
            let entries: Vec<(u32, bool)> = bufs.iter().map(|b| (b.def().binding, b.def().read_only())).collect();
            let l0 = layout(d, k.entry(), &entries, &[]);
            let pl = d.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
                label: Some(k.entry()),
                bind_group_layouts: &[Some(&l0), Some(&control_layout)],
                immediate_size: 0,
            });
            let refs: Vec<(u32, &wgpu::Buffer)> = bufs.iter().map(|&b| (b.def().binding, buffers.get(b))).collect();
            kernels.insert(
                k,
                Compiled {
                    pipeline: pipeline(d, &pl, &m, k.entry())?,
                    group: bind_group(d, k.entry(), &l0, &refs),
                    bindings: bufs.len(),
                },
            );
        }
        let control = buffers
            .control
            .iter()
            .map(|c| bind_group(d, "control", &control_layout, &[(Ctl::Control.def().binding, c)]))
            .collect();
        Ok(Pipelines { kernels, control })
    }

    /// The pipeline and bind group of kernel `k`.
    pub fn kernel(&self, k: Kernel) -> (&wgpu::ComputePipeline, &wgpu::BindGroup) {
        let c = &self.kernels[&k];
        (&c.pipeline, &c.group)
    }

    /// Storage buffers kernel `k` binds.
    pub fn bindings(&self, k: Kernel) -> usize {
        self.kernels[&k].bindings
    }
}
