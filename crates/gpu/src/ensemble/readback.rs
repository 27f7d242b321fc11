//! Reading back: the trouble flags, the observations (finished by the core's own functions),
//! whole systems as core simulations and checkpoints, the touching pairs.

use nalgebra::Matrix3;
use spherocyl_core::observables::{
    ContactStats, Energies, Observation, PressureTensor, beta_xy_density, fabric_tensor_from_sum,
    nematic_tensor_from_sum, s2_and_director,
};
use spherocyl_core::protocol::BETA_BINS;
use spherocyl_core::{Simulation, SimulationCheckpoint};

use super::{GpuEnsemble, GpuObservation};
use crate::context::Precision;
use crate::device::read_ranges;
use crate::error::{GpuError, Result};
use crate::layout::{Buf, SystemDyn, decode_reals, flag, obs, row};

/// Reals read back as a real-valued host struct.
fn decode_struct<T: bytemuck::Pod>(b: &[u8], p: Precision) -> T {
    bytemuck::pod_read_unaligned(bytemuck::cast_slice(&decode_reals(b, p)))
}

fn words(b: &[u8]) -> Vec<u32> {
    bytemuck::pod_collect_to_vec(b)
}

/// Rows of `n` vec4 reals as 3-vectors.
fn vec3s(r: &[f64]) -> Vec<[f64; 3]> {
    r.chunks_exact(4).map(|c| [c[0], c[1], c[2]]).collect()
}

impl GpuEnsemble {
    /// `count` elements of buffer `b` from element `first`: (buffer, byte offset, bytes), for
    /// a range within one part (the per-system records, never split).
    pub(super) fn span(&self, b: Buf, first: u64, count: u64) -> (&wgpu::Buffer, u64, u64) {
        let bytes = b.def().ty.bytes(self.options.precision);
        let pieces = self.plan.pieces(b, first, count);
        debug_assert!(pieces.len() <= 1, "{b:?}: a span across parts");
        let (part, at) = pieces.first().map(|p| (p.0, p.1)).unwrap_or((0, first));
        (self.buffers.get(b, part), at * bytes, count * bytes)
    }

    /// Reads back the elements `spans` (buffer, first element, count), each whatever parts
    /// it spans, in one submission (after the encoded steps).
    pub(super) fn read(&mut self, spans: &[(Buf, u64, u64)]) -> Result<Vec<Vec<u8>>> {
        self.flush();
        let p = self.options.precision;
        let (mut ranges, mut owners) = (Vec::new(), Vec::new());
        for (k, &(b, first, count)) in spans.iter().enumerate() {
            let size = b.def().ty.bytes(p);
            for (part, at, n) in self.plan.pieces(b, first, count) {
                ranges.push((self.buffers.get(b, part), at * size, n * size));
                owners.push(k);
            }
        }
        let pieces = read_ranges(&self.device, &self.queue, &ranges)?;
        let mut out = vec![Vec::new(); spans.len()];
        for (k, piece) in owners.into_iter().zip(pieces) {
            out[k].extend(piece);
        }
        Ok(out)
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
        let nb = self.systems.len() as u64;
        let f = words(&self.read(&[(Buf::Flags, 0, flag::LEN as u64 * nb)])?[0]);
        for (b, s) in self.systems.iter().enumerate() {
            if !s.active || only.is_some_and(|o| o != b) {
                // A retired system keeps whatever it met; it no longer advances.
                continue;
            }
            let g = &f[flag::LEN * b..flag::LEN * (b + 1)];
            if g[flag::BAD] != u32::MAX {
                return Err(GpuError::Unstable {
                    system: b,
                    step: s.step0 + g[flag::BAD] as u64,
                    reason: "a position or orientation is not finite".into(),
                });
            }
            if g[flag::OVERFLOW] > 0 {
                return Err(GpuError::RowOverflow {
                    system: b,
                    needed: g[flag::OVERFLOW],
                    capacity: self.ku,
                });
            }
            if g[flag::ASYM] > 0 {
                return Err(GpuError::Unstable {
                    system: b,
                    step: s.step0 + g[flag::STEPS] as u64,
                    reason: format!("{} pairs were listed from one side only", g[flag::ASYM]),
                });
            }
        }
        Ok(())
    }

    /// The Lees-Edwards offset of system `b` as the device uses it (in the ensemble's
    /// precision; [`GpuEnsemble::download`] gives the host's exact one in f32).
    pub fn device_offset(&mut self, b: usize) -> Result<f64> {
        let bytes = self.read(&[(Buf::DynR, b as u64, 1)])?;
        Ok(decode_struct::<SystemDyn>(&bytes[0], self.options.precision).offset)
    }

    /// Neighbour-list builds of system `b` so far (the core's count plus the device's).
    pub fn builds(&mut self, b: usize) -> Result<u64> {
        let f = words(&self.read(&[(Buf::Flags, (flag::LEN * b) as u64, flag::LEN as u64)])?[0]);
        Ok(self.systems[b].builds0 + f[flag::BUILDS] as u64)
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
        let nb = self.systems.len() as u64;
        let bytes = self.read(&[
            (Buf::ObsSys, 0, obs::LEN as u64 * nb),
            (Buf::Beta, 0, BETA_BINS as u64 * nb),
        ])?;
        let o = decode_reals(&bytes[0], self.options.precision);
        let beta = words(&bytes[1]);
        Ok((0..self.systems.len())
            .map(|b| {
                let record = &o[obs::LEN * b..obs::LEN * (b + 1)];
                self.observation_of(b, record, &beta[BETA_BINS * b..BETA_BINS * (b + 1)])
            })
            .collect())
    }

    /// System `b`'s observation from its reduced record `o` and histogram counts `beta`,
    /// finished by the core's functions.
    fn observation_of(&self, b: usize, o: &[f64], beta: &[u32]) -> GpuObservation {
        let s = &self.systems[b];
        let tensor = |at: usize| Matrix3::from_row_slice(&o[at..at + 9]);
        // Counts are sums of ones, exact in either precision.
        let count = |at: usize| o[at].round() as usize;
        let contacts = count(obs::CONTACTS);
        let nematic = nematic_tensor_from_sum(&tensor(obs::NEMATIC), s.n);
        let (s2, director) = s2_and_director(&nematic);
        let counts: Vec<f64> = beta.iter().map(|&c| c as f64).collect();
        GpuObservation {
            observation: Observation {
                step: s.step,
                time: s.time,
                strain: s.strain,
                pressure_tensor: PressureTensor::from_sums(
                    &tensor(obs::KIN),
                    &tensor(obs::CONTACT),
                    s.mass,
                    s.domain.volume(),
                ),
                nematic,
                s2,
                director,
                contacts: ContactStats::from_counts(
                    contacts,
                    count(obs::SIDE),
                    count(obs::END),
                    count(obs::SLIDING),
                    count(obs::UNDER),
                    s.n,
                ),
                fabric: fabric_tensor_from_sum(&tensor(obs::FABRIC), contacts),
                energies: Energies {
                    translational: o[obs::E_TRANS],
                    translational_peculiar: o[obs::E_PEC],
                    rotational: o[obs::E_ROT],
                    elastic_normal: o[obs::E_NORMAL],
                    elastic_tangential: o[obs::E_TANG],
                },
            },
            beta_xy_histogram: beta_xy_density(&counts, s.n),
            max_overlap_ratio: o[obs::MAX_OVERLAP],
            nonfinite: o[obs::BAD] > 0.0,
        }
    }

    /// System `b` as a core simulation: its state, box, Verlet list and histories as they
    /// are on the device (in f32 mode, rounded to f32). Its contacts are not recorded.
    pub fn download(&mut self, b: usize) -> Result<Simulation> {
        Ok(Simulation::restore(self.download_checkpoint(b)?)?)
    }

    /// The slots of system `b`'s rows in buffer `buf` of `width` elements per slot, for
    /// `slots` slots per particle: one span per slot (rows are slot-major).
    fn row_spans(&self, b: usize, buf: Buf, width: u64, slots: u64) -> Vec<(Buf, u64, u64)> {
        let s = &self.systems[b];
        let (f, n, total) = (s.first as u64, s.n as u64, self.extent.particles);
        (0..slots).map(|k| (buf, width * (k * total + f), width * n)).collect()
    }

    /// [`GpuEnsemble::download`] as a checkpoint. Checks the ensemble first, so that no
    /// snapshot or checkpoint is ever taken of a state that went wrong since the last check.
    pub fn download_checkpoint(&mut self, b: usize) -> Result<SimulationCheckpoint> {
        if b >= self.systems.len() {
            return Err(GpuError::invalid("system", b, format!("0..{}", self.systems.len())));
        }
        self.check_system(b)?;
        let p = self.options.precision;
        let s = self.systems[b].clone();
        let (f, n, ku) = (s.first as u64, s.n as u64, self.extent.ku);
        let rl = row::LEN as u64;
        let vectors = [
            Buf::Pos,
            Buf::Vel,
            Buf::AngM,
            Buf::AngV,
            Buf::Quat,
            Buf::Axis,
            Buf::Force,
            Buf::Torque,
            Buf::Disp,
            Buf::RefAx,
        ];
        let mut spans: Vec<(Buf, u64, u64)> = vectors.iter().map(|&v| (v, f, n)).collect();
        spans.extend([
            (Buf::Image, f, n),
            (Buf::RowN, rl * f, rl * n),
            (Buf::DynR, b as u64, 1),
            (Buf::Flags, (flag::LEN * b) as u64, flag::LEN as u64),
        ]);
        spans.extend(self.row_spans(b, Buf::UpJ, 1, ku));
        spans.extend(self.row_spans(b, Buf::Hist, 3, ku));
        let mut bytes = self.read(&spans)?.into_iter();
        let mut next = || bytes.next().expect("one range per span");
        let [pos, vel, angm, angv, quat, axis, force, torque, disp, refax, image, rown, dynr, flags] =
            std::array::from_fn(|_| next());
        let up_j: Vec<Vec<u32>> = (0..ku).map(|_| words(&next())).collect();
        let hist: Vec<Vec<f64>> = (0..ku).map(|_| decode_reals(&next(), p)).collect();
        let v3 = |b: &[u8]| vec3s(&decode_reals(b, p));
        let orientation: Vec<[f64; 4]> =
            decode_reals(&quat, p).chunks_exact(4).map(|c| [c[3], c[0], c[1], c[2]]).collect();
        let image: Vec<[i32; 3]> = bytemuck::pod_collect_to_vec::<u8, i32>(&image)
            .chunks_exact(4)
            .map(|c| [c[0], c[1], c[2]])
            .collect();
        let rown = words(&rown);
        let dynr: SystemDyn = decode_struct(&dynr, p);
        let flags = words(&flags);
        let (mut owner, mut partner, mut history) = (vec![], vec![], vec![]);
        for i in 0..s.n {
            for k in 0..rown[row::LEN * i + row::UP] as usize {
                owner.push(i as u32);
                partner.push(up_j[k][i] - s.first as u32);
                history.push([hist[k][3 * i], hist[k][3 * i + 1], hist[k][3 * i + 2]]);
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
                Precision::F64 => dynr.offset,
                Precision::F32 => s.domain.offset(),
            },
            // The host's box follows the device's offset step by step, turns included.
            offset_turns: s.domain.turns(),
            strain_path: s.strain_path,
            pending_scale: [1.0; 3],
            mass: s.mass,
            position: v3(&pos),
            orientation,
            velocity: v3(&vel),
            angular_momentum: v3(&angm),
            angular_velocity: v3(&angv),
            axis: v3(&axis),
            force: v3(&force),
            torque: v3(&torque),
            diameter: s.diameter.clone(),
            length: s.length.clone(),
            inv_inertia: s.inv_inertia.clone(),
            order: s.order.clone(),
            image,
            pair_owner: owner,
            pair_partner: partner,
            pair_history: history,
            displacement: v3(&disp),
            reference_axis: v3(&refax),
            reference_strain_path: s.strain_path - dynr.since_build,
            slack: dynr.slack,
            range: s.range,
            builds: s.builds0 + flags[flag::BUILDS] as u64,
        })
    }

    /// Pairs `(i, j)`, `i < j`, of system `b` that touched at the last force evaluation, in the
    /// user's particle indices and sorted (the core's `Simulation::contacts` order).
    pub fn touching_pairs(&mut self, b: usize) -> Result<Vec<(u32, u32)>> {
        let (ku, words_per) = (self.extent.ku, self.extent.touch_words());
        let rl = row::LEN as u64;
        let s = &self.systems[b];
        let mut spans = vec![(Buf::RowN, rl * s.first as u64, rl * s.n as u64)];
        spans.extend(self.row_spans(b, Buf::UpJ, 1, ku));
        spans.extend(self.row_spans(b, Buf::Touch, 1, words_per));
        let bytes = self.read(&spans)?;
        let rown = words(&bytes[0]);
        let up_j: Vec<Vec<u32>> = bytes[1..1 + ku as usize].iter().map(|b| words(b)).collect();
        let touch: Vec<Vec<u32>> = bytes[1 + ku as usize..].iter().map(|b| words(b)).collect();
        let s = &self.systems[b];
        // The user's index of each particle (the device keeps the order it was given).
        let user = |i: u32| s.order.get(i as usize).copied().unwrap_or(i);
        let mut out = Vec::new();
        for i in 0..s.n {
            for k in 0..rown[row::LEN * i + row::UP] as usize {
                if (touch[k / 32][i] >> (k % 32)) & 1 != 0 {
                    let (a, c) = (user(i as u32), user(up_j[k][i] - s.first as u32));
                    out.push((a.min(c), a.max(c)));
                }
            }
        }
        out.sort_unstable();
        Ok(out)
    }

    /// Bytes held on the device.
    pub fn device_bytes(&self) -> u64 {
        self.buffers.bytes()
    }

    /// How the buffers are laid out on the device (which are split, in how many parts).
    pub fn plan(&self) -> &crate::layout::BufferPlan {
        &self.plan
    }
}
