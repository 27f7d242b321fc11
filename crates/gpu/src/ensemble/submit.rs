//! Encoding steps and submitting them: each step is one compute pass of the kernels of
//! [`STEP`], many steps one submission.

use std::mem::offset_of;

use super::GpuEnsemble;
use super::resources::{CONTROL_NORMAL, CONTROL_RECORD, workgroups};
use crate::context::Precision;
use crate::layout::{Buf, SystemDyn, encode_reals, flag, real_field};
use crate::shader::STEP;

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

    /// f32: a new submission's steps count from the host's exact offsets.
    fn write_offset_bases(&self) {
        let p = Precision::F32;
        let base_at = real_field(offset_of!(SystemDyn, offset_base)) as u64 * p.bytes() as u64;
        for (b, s) in self.systems.iter().enumerate() {
            let base = encode_reals(&[s.domain.offset()], p);
            let (dynr, at, _) = self.span(Buf::DynR, b as u64, 1);
            self.queue.write_buffer(dynr, at + base_at, &base);
            let (flags, at, _) = self.span(Buf::Flags, (flag::LEN * b + flag::BASE_STEPS) as u64, 1);
            self.queue.write_buffer(flags, at, bytemuck::bytes_of(&0u32));
        }
    }

    pub(super) fn encode_step(&mut self, record: bool) {
        if self.encoder.is_none() && self.options.precision == Precision::F32 {
            self.write_offset_bases();
        }
        let enc = self.encoder.get_or_insert_with(|| {
            self.device
                .create_command_encoder(&wgpu::CommandEncoderDescriptor { label: Some("steps") })
        });
        let mut pass = enc.begin_compute_pass(&wgpu::ComputePassDescriptor {
            label: Some("step"),
            timestamp_writes: None,
        });
        pass.set_bind_group(0, &self.pipelines.group, &[]);
        let ctl = if record { CONTROL_RECORD } else { CONTROL_NORMAL };
        pass.set_bind_group(1, &self.pipelines.control[ctl], &[]);
        for (k, kernel) in STEP.iter().enumerate() {
            if kernel.recorded_only && !record {
                continue;
            }
            pass.set_pipeline(self.pipelines.kernel(k));
            pass.dispatch_workgroups(workgroups(kernel.dispatch, &self.extent) as u32, 1, 1);
        }
        drop(pass);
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

    pub(super) fn flush(&mut self) {
        self.submit();
    }
}
