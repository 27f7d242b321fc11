//! Encoding steps and submitting them: each step is one compute pass of the kernels of
//! [`step_kernels`], many steps one submission. A step that is not recorded leaves its end
//! (`gather_kick`) to the first kernel of the next one; [`GpuEnsemble::flush`] encodes it
//! before anything is read or changed.

use std::mem::offset_of;

use super::GpuEnsemble;
use super::resources::{CONTROL_NORMAL, CONTROL_RECORD};
use crate::layout::plan::workgroups;
use crate::context::Precision;
use crate::layout::{Buf, SystemDyn, args, encode_reals, flag, real_field};
use crate::shader::{Kernel, STEP_END, step_kernels};

/// Dispatches encoded so far, by kind.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Encoded {
    /// Steps.
    pub steps: u64,
    /// Dispatches with a grid set by the host.
    pub direct: u64,
    /// Dispatches with a grid set by the device (the rebuild kernels: none when no system
    /// rebuilds).
    pub indirect: u64,
}

impl GpuEnsemble {
    /// Advances every active system by one step (encoded; submitted in batches).
    pub fn step(&mut self) {
        self.encode_step(false);
    }

    /// Advances one step and records its observations ([`GpuEnsemble::observe`]).
    pub fn step_recording(&mut self) {
        self.encode_step(true);
    }

    /// Advances `steps` steps, recording the last, and checks every system for trouble.
    pub fn run(&mut self, steps: u64) -> crate::Result<()> {
        for k in 0..steps {
            self.encode_step(k + 1 == steps);
        }
        self.check()
    }

    /// Dispatches encoded so far.
    pub fn encoded(&self) -> Encoded {
        self.encoded
    }

    /// f32: a new submission's steps count from the host's exact offsets.
    fn write_offset_bases(&self) {
        let p = Precision::F32;
        let base_at = real_field(offset_of!(SystemDyn, offset_base)) as u64 * p.bytes() as u64;
        let turns_at = real_field(offset_of!(SystemDyn, turns_base)) as u64 * p.bytes() as u64;
        for (b, s) in self.systems.iter().enumerate() {
            let base = encode_reals(&[s.domain.offset()], p);
            let (dynr, at, _) = self.span(Buf::DynR, b as u64, 1);
            self.queue.write_buffer(dynr, at + base_at, &base);
            let turns = encode_reals(&[s.domain.turns() as f64], p);
            self.queue.write_buffer(dynr, at + turns_at, &turns);
            let (flags, at, _) = self.span(Buf::Flags, (flag::LEN * b + flag::BASE_STEPS) as u64, 1);
            self.queue.write_buffer(flags, at, bytemuck::bytes_of(&0u32));
        }
    }

    fn encoder(&mut self) -> &mut wgpu::CommandEncoder {
        if self.encoder.is_none() && self.options.precision == Precision::F32 {
            self.write_offset_bases();
        }
        self.encoder.get_or_insert_with(|| {
            self.device
                .create_command_encoder(&wgpu::CommandEncoderDescriptor { label: Some("steps") })
        })
    }

    /// Encodes `kernels` as one compute pass with control `ctl` (timed into queries `at` and
    /// `at + 1` of `timed`).
    fn encode_pass(&mut self, kernels: &[Kernel], ctl: usize, timed: Option<(&wgpu::QuerySet, u32)>) {
        let extent = self.extent;
        let mut encoder = self.encoder.take().expect("an encoder");
        {
            let mut pass = encoder.begin_compute_pass(&wgpu::ComputePassDescriptor {
                label: Some("step"),
                timestamp_writes: timed.map(|(query_set, at)| wgpu::ComputePassTimestampWrites {
                    query_set,
                    beginning_of_pass_write_index: Some(at),
                    end_of_pass_write_index: Some(at + 1),
                }),
            });
            pass.set_bind_group(1, &self.pipelines.control[ctl], &[]);
            for &k in kernels {
                let (pipeline, group) = self.pipelines.kernel(k);
                pass.set_pipeline(pipeline);
                pass.set_bind_group(0, group, &[]);
                match k.dispatch().indirect_slot() {
                    Some(at) => {
                        let offset = (at * std::mem::size_of::<u32>()) as u64;
                        pass.dispatch_workgroups_indirect(self.buffers.get(Buf::DispatchArgs, 0), offset);
                        self.encoded.indirect += 1;
                    }
                    None => {
                        let [x, y] = workgroups(k.dispatch(), &extent);
                        pass.dispatch_workgroups(x as u32, y as u32, 1);
                        self.encoded.direct += 1;
                    }
                }
            }
        }
        self.encoder = Some(encoder);
    }

    pub(super) fn encode_step(&mut self, record: bool) {
        self.encoder();
        let kernels = step_kernels(self.end_pending, record);
        self.encode_pass(&kernels, if record { CONTROL_RECORD } else { CONTROL_NORMAL }, None);
        self.stepped(record);
    }

    /// The host's part of a step just encoded.
    fn stepped(&mut self, record: bool) {
        self.end_pending = !record;
        self.encoded.steps += 1;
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
    pub(super) fn submit(&mut self) {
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

    /// Ends the last step if its end was left open, and submits everything encoded: before
    /// the host reads or changes anything on the device.
    pub(super) fn flush(&mut self) {
        if self.end_pending {
            self.encoder();
            self.encode_pass(&[STEP_END], CONTROL_NORMAL, None);
            self.end_pending = false;
        }
        self.submit();
    }

    /// Advances one step (not recorded, as a step in a run of many) with each kernel in a
    /// pass of its own, timed: the nanoseconds of each kernel, in order, or `None` where the
    /// device has no timestamps. The results are those of [`GpuEnsemble::step`].
    pub fn profile_step(&mut self) -> crate::Result<Option<Vec<(Kernel, f64)>>> {
        if !self.timestamps {
            return Ok(None);
        }
        // A step first, so that the timed one starts as a step of a run does.
        self.step();
        let kernels = step_kernels(true, false);
        let n = 2 * kernels.len() as u32;
        let queries = self.device.create_query_set(&wgpu::QuerySetDescriptor {
            label: Some("kernels"),
            ty: wgpu::QueryType::Timestamp,
            count: n,
        });
        let resolved = self.device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("kernel times"),
            size: 8 * n as u64,
            usage: wgpu::BufferUsages::QUERY_RESOLVE | wgpu::BufferUsages::COPY_SRC,
            mapped_at_creation: false,
        });
        self.encoder();
        for (at, &k) in kernels.iter().enumerate() {
            self.encode_pass(&[k], CONTROL_NORMAL, Some((&queries, 2 * at as u32)));
        }
        self.stepped(false);
        self.encoder().resolve_query_set(&queries, 0..n, &resolved, 0);
        self.flush();
        let ticks: Vec<u64> =
            bytemuck::pod_collect_to_vec(&crate::device::read_ranges(&self.device, &self.queue, &[(&resolved, 0, 8 * n as u64)])?[0]);
        let period = self.queue.get_timestamp_period() as f64;
        Ok(Some(
            kernels
                .iter()
                .enumerate()
                .map(|(at, &k)| (k, ticks[2 * at + 1].saturating_sub(ticks[2 * at]) as f64 * period))
                .collect(),
        ))
    }

    /// The grids `decide` set for the rebuild kernels of the last step: (workgroups per
    /// system, rebuilding systems) of the per-particle ones. Zero when no system rebuilt.
    pub fn rebuild_grid(&mut self) -> crate::Result<[u32; 2]> {
        let bytes = self.read(&[(Buf::DispatchArgs, 0, args::LEN as u64)])?;
        let a: Vec<u32> = bytemuck::pod_collect_to_vec(&bytes[0]);
        Ok([a[args::PARTICLES_X], a[args::PARTICLES_Y]])
    }
}
