//! What an ensemble holds on the device: the step buffers as the plan lays them out (checked
//! against the device's limits first), and for each kernel its pipeline and a bind group of
//! exactly the buffers it uses (naga's reflection of the module, [`crate::reflect`]).

use std::collections::HashMap;

use super::pack::{Particles, Systems, contents};
use crate::context::{GpuContext, Precision};
use crate::device::{bind_group, layout, module, pipeline, storage, uniform, zeroed};
use crate::error::{GpuError, Result};
use crate::layout::{Buf, BufferPlan, Control, Ctl, DeviceLimits, Extent};
use crate::reflect::entry_uses;
use crate::shader::{Kernel, step_source};

/// The plan of extent `e` on `ctx`, or [`GpuError::TooLarge`] saying what does not fit.
pub(super) fn plan(ctx: &GpuContext, e: &Extent, p: Precision) -> Result<BufferPlan> {
    BufferPlan::new(e, p, &DeviceLimits::of(ctx)).map_err(|(what, needed, limit)| GpuError::TooLarge {
        particles: e.particles as usize,
        what,
        needed,
        limit,
        max_particles: max_particles(&DeviceLimits::of(ctx), p, e.ku as u32),
    })
}

/// The extent of one system of `n` particles with rows of `k` slots (and, generously, two
/// cells per particle).
fn one_system(n: u64, k: u32) -> Extent {
    Extent { particles: n, systems: 1, cells: 2 * n, ku: k as u64, kl: k as u64, largest: n }
}

/// Particles of the largest single system whose ensemble the plan fits on a device with
/// `limits`, in precision `p` with rows of `row_capacity` slots (0 when none does).
pub fn max_particles(limits: &DeviceLimits, p: Precision, row_capacity: u32) -> usize {
    let fits = |n: u64| BufferPlan::new(&one_system(n, row_capacity), p, limits).is_ok();
    if !fits(1) {
        return 0;
    }
    let (mut lo, mut hi) = (1u64, 2u64);
    while fits(hi) {
        lo = hi;
        hi *= 2;
        if hi > 1 << 34 {
            return lo as usize;
        }
    }
    while hi - lo > 1 {
        let mid = lo + (hi - lo) / 2;
        if fits(mid) { lo = mid } else { hi = mid }
    }
    lo as usize
}

/// Particles of one system whose every buffer fits one binding on a device with `limits`
/// (nothing split).
pub fn max_unsplit_particles(limits: &DeviceLimits, p: Precision, row_capacity: u32) -> usize {
    let one = one_system(1, row_capacity);
    let by_bytes = Buf::ALL
        .iter()
        .map(|b| b.bytes(&one, p))
        .filter(|&per_particle| per_particle > 0)
        .map(|per_particle| limits.binding_bytes / per_particle)
        .min()
        .unwrap_or(u64::MAX);
    (by_bytes as usize).min(max_particles(limits, p, row_capacity))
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

/// The step buffers, by binding and part.
pub(super) struct Buffers {
    step: Vec<Vec<wgpu::Buffer>>,
    control: Vec<wgpu::Buffer>,
}

impl Buffers {
    /// Every step buffer as `plan` lays it out, filled from the packed systems or zeroed, and
    /// the controls.
    pub fn new(d: &wgpu::Device, plan: &BufferPlan, s: &Systems, a: &Particles) -> Self {
        let (e, p) = (&plan.extent, plan.precision);
        let step = Buf::ALL
            .iter()
            .map(|&b| {
                let name = b.def().name;
                // The rebuild kernels' grids are read from their buffer.
                let extra = if b == Buf::DispatchArgs { wgpu::BufferUsages::INDIRECT } else { wgpu::BufferUsages::empty() };
                let size = b.def().ty.bytes(p);
                let bytes = contents(b, s, a, p);
                if let Some(bytes) = &bytes {
                    debug_assert_eq!(bytes.len() as u64, b.bytes(e, p), "{name}");
                }
                plan.pieces(b, 0, b.elements(e))
                    .into_iter()
                    .map(|(_, _, count)| count)
                    .scan(0u64, |at, count| {
                        let first = *at;
                        *at += count;
                        Some((first, count))
                    })
                    .map(|(first, count)| match &bytes {
                        Some(bytes) => storage(d, name, &bytes[(first * size) as usize..((first + count) * size) as usize], extra),
                        None => zeroed(d, name, count * size, extra),
                    })
                    .collect::<Vec<_>>()
            })
            .map(|parts| if parts.is_empty() { vec![zeroed(d, "empty", 16, wgpu::BufferUsages::empty())] } else { parts })
            .collect();
        let name = Ctl::Control.def().name;
        let control = CONTROLS.iter().map(|c| uniform(d, name, bytemuck::bytes_of(c))).collect();
        Buffers { step, control }
    }

    /// Part `part` of the buffer of a binding.
    pub fn get(&self, b: Buf, part: u32) -> &wgpu::Buffer {
        &self.step[b as usize][part as usize]
    }

    /// Bytes of the step buffers.
    pub fn bytes(&self) -> u64 {
        self.step.iter().flatten().map(|b| b.size()).sum()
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
    /// Compiles the step module laid out as `plan` says and binds to each kernel the buffers
    /// (every part of them) it uses.
    pub fn new(ctx: &GpuContext, plan: &BufferPlan, buffers: &Buffers) -> Result<Self> {
        let d = &ctx.device;
        let source = step_source(plan);
        let m = module(d, "step", &source)?;
        let uses = entry_uses(&source)?;
        let control_layout = layout(d, "control", &[], &[Ctl::Control.def().binding]);
        let by_name: HashMap<String, (Buf, u32)> =
            plan.bindings().into_iter().map(|(b, part, def)| (def.var_name(), (b, part))).collect();
        let mut kernels = HashMap::new();
        for &k in Kernel::ALL {
            let parts: Vec<(Buf, u32)> =
                uses[k.entry()].iter().filter(|u| u.group == 0).map(|u| by_name[&u.name]).collect();
            debug_assert_eq!(parts.len(), plan.kernel_bindings(k), "{}", k.entry());
            let entries: Vec<(u32, bool)> =
                parts.iter().map(|&(b, part)| (plan.binding(b, part), b.def().read_only())).collect();
            let l0 = layout(d, k.entry(), &entries, &[]);
            let pl = d.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
                label: Some(k.entry()),
                bind_group_layouts: &[Some(&l0), Some(&control_layout)],
                immediate_size: 0,
            });
            let refs: Vec<(u32, &wgpu::Buffer)> =
                parts.iter().map(|&(b, part)| (plan.binding(b, part), buffers.get(b, part))).collect();
            kernels.insert(
                k,
                Compiled {
                    pipeline: pipeline(d, &pl, &m, k.entry())?,
                    group: bind_group(d, k.entry(), &l0, &refs),
                    bindings: parts.len(),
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
