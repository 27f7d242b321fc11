//! The closest points and the contact law of single pairs on the device, for testing the
//! shaders against their CPU twins (`contact::contact_force`).

use nalgebra::Vector3;
use spherocyl_core::ContactLaw;
use spherocyl_core::contact::PairKinematics;

use crate::context::{GpuContext, Precision};
use crate::device::{bind_group, layout, module, pipeline, read_ranges, storage, zeroed};
use crate::error::Result;
use crate::layout::{ProbeBuf, decode_reals, encode_reals, probe_in, probe_out};
use crate::shader::{WG, probe_source};

/// What the device computed for one pair.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ProbeOutput {
    /// Spine parameter of the closest point on i.
    pub s: f64,
    /// Spine parameter of the closest point on j.
    pub t: f64,
    /// Whether the pair touches.
    pub touching: bool,
    /// Whether the Coulomb limit truncated the spring.
    pub sliding: bool,
    /// Overlap.
    pub overlap: f64,
    /// Unit normal from j to i.
    pub normal: Vector3<f64>,
    /// Lever arm of i.
    pub lever_i: Vector3<f64>,
    /// Normal force on i.
    pub f_n: Vector3<f64>,
    /// Tangential force on i.
    pub f_t: Vector3<f64>,
    /// History spring after the update.
    pub xi: Vector3<f64>,
    /// Whether the branch vector passed the step's blow-up test (every component finite, and
    /// within f32's range, by its exponent bits).
    pub finite: bool,
}

/// Runs the probe kernel on `pairs` (kinematics, history before the step, law).
pub fn probe_pairs(
    ctx: &GpuContext,
    precision: Precision,
    pairs: &[(PairKinematics, Vector3<f64>, ContactLaw)],
) -> Result<Vec<ProbeOutput>> {
    let mut input = Vec::with_capacity(probe_in::LEN * pairs.len());
    for (k, xi, law) in pairs {
        let mut r = vec![0.0; probe_in::LEN];
        let mut put = |at: usize, v: &[f64]| r[at..at + v.len()].copy_from_slice(v);
        put(probe_in::BRANCH, k.branch.as_slice());
        put(probe_in::DV, k.dv.as_slice());
        put(probe_in::U_I, k.u_i.as_slice());
        put(probe_in::U_J, k.u_j.as_slice());
        put(probe_in::W_I, k.w_i.as_slice());
        put(probe_in::W_J, k.w_j.as_slice());
        put(probe_in::H_I, &[k.h_i]);
        put(probe_in::H_J, &[k.h_j]);
        put(probe_in::RAD_I, &[k.rad_i]);
        put(probe_in::RAD_J, &[k.rad_j]);
        put(probe_in::XI, xi.as_slice());
        put(probe_in::K_N, &[law.k_n]);
        put(probe_in::C_N, &[law.c_n]);
        put(probe_in::K_T, &[law.k_t]);
        put(probe_in::C_T, &[law.c_t]);
        put(probe_in::MU, &[law.mu]);
        put(probe_in::DT, &[law.dt]);
        input.extend(r);
    }
    let d = &ctx.device;
    let n = pairs.len() as u64;
    let inb = storage(d, ProbeBuf::In.def().name, &encode_reals(&input, precision), wgpu::BufferUsages::empty());
    let out_bytes = ProbeBuf::Out.bytes(&n, precision);
    let outb = zeroed(d, ProbeBuf::Out.def().name, out_bytes, wgpu::BufferUsages::empty());
    let entries: Vec<(u32, bool)> = ProbeBuf::ALL.iter().map(|b| (b.def().binding, b.def().read_only())).collect();
    let bgl = layout(d, "probe", &entries, &[]);
    let pl = d.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
        label: Some("probe"),
        bind_group_layouts: &[Some(&bgl)],
        immediate_size: 0,
    });
    let m = module(d, "probe", &probe_source(precision))?;
    let p = pipeline(d, &pl, &m, "probe_pairs")?;
    let bg = bind_group(
        d,
        "probe",
        &bgl,
        &[(ProbeBuf::In.def().binding, &inb), (ProbeBuf::Out.def().binding, &outb)],
    );
    let mut enc = d.create_command_encoder(&wgpu::CommandEncoderDescriptor { label: None });
    {
        let mut pass = enc.begin_compute_pass(&wgpu::ComputePassDescriptor {
            label: Some("probe"),
            timestamp_writes: None,
        });
        pass.set_pipeline(&p);
        pass.set_bind_group(0, &bg, &[]);
        pass.dispatch_workgroups((pairs.len() as u32).div_ceil(WG).max(1), 1, 1);
    }
    ctx.queue.submit([enc.finish()]);
    let bytes = read_ranges(d, &ctx.queue, &[(&outb, 0, out_bytes)])?;
    let o = decode_reals(&bytes[0], precision);
    let v = |c: &[f64], at: usize| Vector3::new(c[at], c[at + 1], c[at + 2]);
    Ok(o.chunks_exact(probe_out::LEN)
        .map(|c| ProbeOutput {
            s: c[probe_out::S],
            t: c[probe_out::T],
            touching: c[probe_out::TOUCHING] != 0.0,
            sliding: c[probe_out::SLIDING] != 0.0,
            overlap: c[probe_out::OVERLAP],
            normal: v(c, probe_out::NORMAL),
            lever_i: v(c, probe_out::LEVER_I),
            f_n: v(c, probe_out::F_N),
            f_t: v(c, probe_out::F_T),
            xi: v(c, probe_out::XI),
            finite: c[probe_out::FINITE] != 0.0,
        })
        .collect())
}
