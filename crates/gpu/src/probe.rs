//! The closest points and the contact law of single pairs on the device, for testing the
//! shaders against their CPU twins (`contact::contact_force`).

use nalgebra::Vector3;
use spherocyl_core::ContactLaw;
use spherocyl_core::contact::PairKinematics;

use crate::context::{GpuContext, Precision};
use crate::device::{bind_group, layout, module, pipeline, read_ranges, storage, zeroed};
use crate::error::Result;
use crate::layout::{decode_reals, encode_reals};
use crate::shader::probe_source;

const PROBE_IN: usize = 31;
const PROBE_OUT: usize = 23;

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
}

/// Runs the probe kernel on `pairs` (kinematics, history before the step, law).
pub fn probe_pairs(
    ctx: &GpuContext,
    precision: Precision,
    pairs: &[(PairKinematics, Vector3<f64>, ContactLaw)],
) -> Result<Vec<ProbeOutput>> {
    let mut input = Vec::with_capacity(PROBE_IN * pairs.len());
    for (k, xi, law) in pairs {
        for v in [k.branch, k.dv, k.u_i, k.u_j, k.w_i, k.w_j] {
            input.extend_from_slice(v.as_slice());
        }
        input.extend_from_slice(&[k.h_i, k.h_j, k.rad_i, k.rad_j]);
        input.extend_from_slice(xi.as_slice());
        input.extend_from_slice(&[law.k_n, law.c_n, law.k_t, law.c_t, law.mu, law.dt]);
    }
    let d = &ctx.device;
    let inb = storage(d, "probe_in", &encode_reals(&input, precision));
    let out_bytes = (PROBE_OUT * pairs.len() * precision.bytes()) as u64;
    let outb = zeroed(d, "probe_out", out_bytes);
    let bgl = layout(d, "probe", &[(0, true), (1, false)], &[]);
    let pl = d.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
        label: Some("probe"),
        bind_group_layouts: &[Some(&bgl)],
        immediate_size: 0,
    });
    let m = module(d, "probe", &probe_source(precision))?;
    let p = pipeline(d, &pl, &m, "probe_pairs")?;
    let bg = bind_group(d, "probe", &bgl, &[(0, &inb), (1, &outb)]);
    let mut enc = d.create_command_encoder(&wgpu::CommandEncoderDescriptor { label: None });
    {
        let mut pass = enc.begin_compute_pass(&wgpu::ComputePassDescriptor {
            label: Some("probe"),
            timestamp_writes: None,
        });
        pass.set_pipeline(&p);
        pass.set_bind_group(0, &bg, &[]);
        pass.dispatch_workgroups((pairs.len() as u32).div_ceil(64).max(1), 1, 1);
    }
    ctx.queue.submit([enc.finish()]);
    let bytes = read_ranges(d, &ctx.queue, &[(&outb, 0, out_bytes)])?;
    let o = decode_reals(&bytes[0], precision);
    let v = |a: &[f64]| Vector3::new(a[0], a[1], a[2]);
    Ok(o.chunks_exact(PROBE_OUT)
        .map(|c| ProbeOutput {
            s: c[0],
            t: c[1],
            touching: c[2] != 0.0,
            sliding: c[3] != 0.0,
            overlap: c[4],
            normal: v(&c[5..8]),
            lever_i: v(&c[8..11]),
            f_n: v(&c[11..14]),
            f_t: v(&c[14..17]),
            xi: v(&c[17..20]),
        })
        .collect())
}
