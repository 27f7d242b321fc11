//! How an ensemble's buffers are laid out on a device: each buffer in one binding, or, for the
//! buffers that grow with the rows or the records ([`Buf::splittable`]), in as many bindings
//! (parts) of at most the device's binding size as it needs. The shaders reach a split
//! buffer through accessors generated from the plan (`pout_ld(e)`, `pout_st(e, v)`), which
//! pick the part of element `e`; a buffer in one part is read and written as one array.
//!
//! The plan is checked against the device's limits ([`DeviceLimits`]) before anything is
//! allocated: a buffer that cannot be split beyond a binding, a kernel binding more storage
//! buffers than a stage may, an element index beyond u32, a dispatch beyond the workgroup
//! limit, rows beyond the workgroup memory.

use std::collections::HashMap;
use std::sync::OnceLock;

use super::bindings::{BindingDef, Buf, Extent};
use crate::context::{GpuContext, Precision};
use crate::error::DeviceLimit;
use crate::shader::{Dispatch, Kernel, REBUILD_WG, WG};

/// The limits of a device that bound an ensemble.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct DeviceLimits {
    /// Bytes of one storage binding (and of one buffer).
    pub binding_bytes: u64,
    /// Storage buffers one kernel may bind.
    pub storage_buffers: u64,
    /// Workgroups along one dimension of a dispatch.
    pub workgroups: u64,
    /// Bytes of workgroup memory.
    pub workgroup_storage: u64,
}

impl DeviceLimits {
    /// What wgpu 30 allows on an NVIDIA GPU under NVIDIA's Vulkan driver: bindings capped at
    /// 2 GiB - 1 by wgpu (`MAX_I32_BINDING_SIZE`), the storage buffers and workgroup counts
    /// the driver reports for its data-centre GPUs (gpuinfo.org; 65535 workgroups along y and
    /// z, which bounds the minimum that wgpu takes), 48 KiB of workgroup memory. Not read from
    /// a device: for planning on a machine without one.
    pub const NVIDIA_VULKAN: DeviceLimits = DeviceLimits {
        binding_bytes: (1 << 31) - 1,
        storage_buffers: u32::MAX as u64 / 2,
        workgroups: 65535,
        workgroup_storage: 49152,
    };

    /// The limits of the opened device (the binding size as [`GpuContext::max_binding_bytes`]
    /// tells it, which an option may lower).
    pub fn of(ctx: &GpuContext) -> DeviceLimits {
        let l = ctx.device.limits();
        DeviceLimits {
            binding_bytes: ctx.max_binding_bytes().min(l.max_buffer_size),
            storage_buffers: l.max_storage_buffers_per_shader_stage as u64,
            workgroups: l.max_compute_workgroups_per_dimension as u64,
            workgroup_storage: l.max_compute_workgroup_storage_size as u64,
        }
    }
}

/// One buffer's parts.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Parts {
    /// How many.
    pub count: u32,
    /// Elements in each part but the last (which holds the rest).
    pub elements: u64,
}

/// The parts and bindings of every step buffer of an ensemble.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct BufferPlan {
    /// The buffer lengths it was made for.
    pub extent: Extent,
    /// Precision.
    pub precision: Precision,
    parts: Vec<Parts>,
    /// The binding of part 1, 2, ... of each buffer (part 0 keeps the buffer's own binding).
    extra: Vec<Vec<u32>>,
}

/// Why a plan does not fit a device: the limit, what the ensemble needs and what it allows.
pub type Refusal = (DeviceLimit, u64, u64);

/// Elements a WGSL `u32` index reaches.
const INDEX_LIMIT: u64 = 1 << 32;

impl BufferPlan {
    /// The plan of extent `e` in precision `p` on a device with `limits`, or why it does not
    /// fit.
    pub fn new(e: &Extent, p: Precision, limits: &DeviceLimits) -> Result<BufferPlan, Refusal> {
        let mut parts = Vec::with_capacity(Buf::ALL.len());
        for &b in Buf::ALL {
            let elements = b.elements(e);
            let size = b.def().ty.bytes(p);
            if elements > INDEX_LIMIT {
                return Err((DeviceLimit::Elements { buffer: b.def().name }, elements, INDEX_LIMIT));
            }
            let bytes = elements * size;
            if bytes <= limits.binding_bytes {
                parts.push(Parts { count: 1, elements: elements.max(1) });
                continue;
            }
            if !b.splittable() {
                return Err((DeviceLimit::BindingBytes { buffer: b.def().name }, bytes, limits.binding_bytes));
            }
            // Whole records (a part boundary never splits one), in blocks of 64 where a part
            // holds that many.
            let records = limits.binding_bytes / size / b.record();
            if records == 0 {
                return Err((DeviceLimit::BindingBytes { buffer: b.def().name }, b.record() * size, limits.binding_bytes));
            }
            let per_part = if records >= 64 { records / 64 * 64 } else { records } * b.record();
            parts.push(Parts { count: elements.div_ceil(per_part) as u32, elements: per_part });
        }
        let mut next = Buf::ALL.len() as u32;
        let extra = parts
            .iter()
            .map(|p| {
                (1..p.count)
                    .map(|_| {
                        next += 1;
                        next - 1
                    })
                    .collect()
            })
            .collect();
        let plan = BufferPlan { extent: *e, precision: p, parts, extra };
        for &k in Kernel::ALL {
            let needed = plan.kernel_bindings(k) as u64;
            if needed > limits.storage_buffers {
                return Err((DeviceLimit::StorageBuffers { kernel: k.entry() }, needed, limits.storage_buffers));
            }
            let groups = workgroups(k.dispatch(), e).into_iter().max().unwrap_or(1);
            if groups > limits.workgroups {
                return Err((DeviceLimit::Workgroups { kernel: k.entry() }, groups, limits.workgroups));
            }
        }
        let rows = build_rows_storage(e.ku.max(e.kl) as u32);
        if rows > limits.workgroup_storage {
            let kernel = Kernel::BuildRows.entry();
            return Err((DeviceLimit::WorkgroupStorage { kernel }, rows, limits.workgroup_storage));
        }
        Ok(plan)
    }

    /// The parts of buffer `b`.
    pub fn parts(&self, b: Buf) -> Parts {
        self.parts[b as usize]
    }

    /// Whether some buffer is split.
    pub fn is_split(&self) -> bool {
        self.parts.iter().any(|p| p.count > 1)
    }

    /// The binding of part `part` of buffer `b`.
    pub fn binding(&self, b: Buf, part: u32) -> u32 {
        if part == 0 { b.def().binding } else { self.extra[b as usize][part as usize - 1] }
    }

    /// Every binding of the step: (buffer, part, its definition).
    pub fn bindings(&self) -> Vec<(Buf, u32, BindingDef)> {
        let mut out = Vec::new();
        for &b in Buf::ALL {
            for part in 0..self.parts(b).count {
                out.push((b, part, self.part_def(b, part)));
            }
        }
        out.sort_by_key(|x| x.2.binding);
        out
    }

    /// The definition of part `part` of buffer `b`: a splittable buffer's parts are named
    /// `name_0`, `name_1`, ...; any other keeps its name.
    pub fn part_def(&self, b: Buf, part: u32) -> BindingDef {
        let mut d = b.def();
        d.binding = self.binding(b, part);
        if b.splittable() {
            d.part = Some(part);
        }
        d
    }

    /// Elements `[first, first + count)` of buffer `b` as (part, first element in it, count)
    /// pieces.
    pub fn pieces(&self, b: Buf, first: u64, count: u64) -> Vec<(u32, u64, u64)> {
        let per = self.parts(b).elements;
        let mut out = Vec::new();
        let (mut at, end) = (first, first + count);
        while at < end {
            let part = (at / per) as u32;
            let stop = end.min((part as u64 + 1) * per);
            out.push((part, at - part as u64 * per, stop - at));
            at = stop;
        }
        out
    }

    /// Storage buffers kernel `k` binds: every part of every buffer it uses.
    pub fn kernel_bindings(&self, k: Kernel) -> usize {
        kernel_buffers(k).iter().map(|&b| self.parts(b).count as usize).sum()
    }

    /// Bytes of all parts of every buffer.
    pub fn bytes(&self) -> u64 {
        Buf::ALL.iter().map(|b| b.bytes(&self.extent, self.precision)).sum()
    }

    /// WGSL declarations of every binding of group 0 and the accessors of the splittable
    /// buffers.
    pub fn wgsl(&self) -> String {
        let mut s = String::new();
        for (_, _, d) in self.bindings() {
            s += &d.wgsl();
        }
        for &b in Buf::ALL.iter().filter(|b| b.splittable()) {
            s += &self.accessors(b);
        }
        s
    }

    /// `name_ld(e)` and `name_st(e, v)` of splittable buffer `b`.
    fn accessors(&self, b: Buf) -> String {
        let d = b.def();
        let (name, ty) = (d.name, d.ty.wgsl());
        let parts = self.parts(b);
        if parts.count == 1 {
            let p0 = part_name(b, 0);
            let p0 = p0.as_str();
            return format!(
                "fn {name}_ld(e: u32) -> {ty} {{ return {p0}[e]; }}\n\
                 fn {name}_st(e: u32, v: {ty}) {{ {p0}[e] = v; }}\n"
            );
        }
        let per = parts.elements;
        let cases = |body: &dyn Fn(&str) -> String| -> String {
            (0..parts.count)
                .map(|k| {
                    let label = if k + 1 == parts.count { "default".to_string() } else { format!("case {k}u") };
                    format!("        {label}: {{ {} }}\n", body(&part_name(b, k)))
                })
                .collect()
        };
        format!(
            "// {name} in {count} parts of {per} elements.\n\
             fn {name}_ld(e: u32) -> {ty} {{\n    let p = e / {per}u;\n    let l = e - p * {per}u;\n    switch p {{\n{ld}    }}\n}}\n\
             fn {name}_st(e: u32, v: {ty}) {{\n    let p = e / {per}u;\n    let l = e - p * {per}u;\n    switch p {{\n{st}    }}\n}}\n",
            count = parts.count,
            ld = cases(&|n| format!("return {n}[l];")),
            st = cases(&|n| format!("{n}[l] = v;")),
        )
    }
}

/// The WGSL name of part `part` of splittable buffer `b`.
pub fn part_name(b: Buf, part: u32) -> String {
    format!("{}_{part}", b.def().name)
}

/// Workgroups (x, y) of a kernel dispatched directly as `d` over `e`; an indirect dispatch
/// gets at most these (its `decide`-set grid is never larger).
pub fn workgroups(d: Dispatch, e: &Extent) -> [u64; 2] {
    let per_system = |size: u32| e.largest.div_ceil(size as u64).max(1);
    match d {
        Dispatch::PerParticle => [per_system(WG), e.systems],
        Dispatch::RebuiltParticles => [per_system(REBUILD_WG), e.systems],
        Dispatch::RebuiltSystems | Dispatch::GroupPerSystem => [e.systems, 1],
        Dispatch::Single => [1, 1],
    }
}

/// Bytes of workgroup memory `build_rows` keeps its rows in, for rows of `k` slots.
pub fn build_rows_storage(k: u32) -> u64 {
    REBUILD_WG as u64 * 2 * k as u64 * 4
}

/// The buffers kernel `k` uses, whatever the plan (naga's reflection of the step module with
/// every buffer in one part).
pub fn kernel_buffers(k: Kernel) -> &'static [Buf] {
    static USES: OnceLock<HashMap<Kernel, Vec<Buf>>> = OnceLock::new();
    &USES.get_or_init(|| {
        let e = Extent { particles: 64, systems: 1, cells: 1, ku: 8, kl: 8, largest: 64 };
        let plan = BufferPlan::unsplit(&e, Precision::F64);
        let source = crate::shader::step_source(&plan);
        let uses = crate::reflect::entry_uses(&source).expect("the step module validates");
        let by_name: HashMap<String, Buf> =
            plan.bindings().into_iter().map(|(b, _, d)| (d.var_name(), b)).collect();
        Kernel::ALL
            .iter()
            .map(|&k| {
                let mut bufs: Vec<Buf> =
                    uses[k.entry()].iter().filter(|u| u.group == 0).map(|u| by_name[&u.name]).collect();
                bufs.dedup();
                (k, bufs)
            })
            .collect()
    })[&k]
}

impl BufferPlan {
    /// Every buffer in one part (the plan of a device without limits).
    pub fn unsplit(e: &Extent, p: Precision) -> BufferPlan {
        BufferPlan {
            extent: *e,
            precision: p,
            parts: Buf::ALL.iter().map(|b| Parts { count: 1, elements: b.elements(e).max(1) }).collect(),
            extra: vec![vec![]; Buf::ALL.len()],
        }
    }
}

impl Buf {
    /// Whether the buffer may be split across bindings: the rows and the per-particle
    /// observation records, the buffers that grow beyond a binding first.
    pub const fn splittable(self) -> bool {
        matches!(self, Buf::UpJ | Buf::Hist | Buf::POut | Buf::LoRef | Buf::ObsPart)
    }

    /// Elements of one record (a part boundary never splits one).
    pub const fn record(self) -> u64 {
        match self {
            Buf::Hist => 3,
            Buf::POut => super::slots::pair_out::LEN as u64,
            Buf::ObsPart => super::slots::obs::LEN as u64,
            _ => 1,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pieces_follow_the_parts() {
        let e = Extent { particles: 1000, systems: 1, cells: 100, ku: 40, kl: 40, largest: 1000 };
        let limits = DeviceLimits { binding_bytes: 200_000, ..DeviceLimits::NVIDIA_VULKAN };
        let plan = BufferPlan::new(&e, Precision::F64, &limits).unwrap();
        let pout = plan.parts(Buf::POut);
        // 240 000 reals of 8 bytes in parts of at most 200 000 bytes: whole records of 6, in
        // blocks of 64.
        assert_eq!(pout.elements, 24_960);
        assert_eq!(pout.count, 10);
        assert_eq!(plan.pieces(Buf::POut, 24_000, 1000), vec![(0, 24_000, 960), (1, 0, 40)]);
        assert_eq!(plan.binding(Buf::POut, 0), Buf::POut.def().binding);
        assert!(plan.binding(Buf::POut, 1) >= Buf::ALL.len() as u32);
        assert!(plan.wgsl().contains("fn pout_ld(e: u32) -> real {"));
        let unsplit = BufferPlan::unsplit(&e, Precision::F64);
        assert!(!unsplit.is_split() && plan.is_split());
        assert_eq!(unsplit.bindings().len(), Buf::ALL.len());
    }
}
