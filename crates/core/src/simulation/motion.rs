//! The kicks and the drift of the velocity-Verlet step, with the rotation and the wrap.

use super::*;
use crate::simd::{LANES_AVX2, LANES_AVX512, LANES_BASELINE};

impl Simulation {
    /// First half kick, drift, rotation and wrap; then the packing of the force passes and the
    /// probe of the rebuild criterion: one pass over the particles, in chunks on the rayon pool
    /// when the step is parallel (each particle's arithmetic is the same either way). What the
    /// last step deferred (its per-particle force sums, its second half kick) is made first, in
    /// the same pass.
    ///
    /// Spheres (AR = 0) carry angular momentum and angular velocity but their orientation is
    /// not integrated (as in LAMMPS' sphere style): nothing depends on it.
    pub(super) fn kick_drift(&mut self, dt: f64) {
        let serial = !self.parallel();
        let n = self.state.len();
        self.packed.resize(n, PackedGeometry::default());
        let s = &mut self.state;
        let nl = &mut self.neighbors;
        let step = DriftStep {
            dt,
            inv_m: 1.0 / s.mass,
            bx: self.domain,
            spheres: self.spheres,
            sums: self
                .sums_pending
                .then(|| PairSums::new(&self.chunk_output, &self.pair_slot, &nl.run_start, &nl.partner_start, &nl.partner_pairs)),
            second_kick: self.kick_pending,
            simd: self.simd,
        };
        let all = DriftChunk {
            first: 0,
            position: &mut s.position,
            velocity: &mut s.velocity,
            angular_momentum: &mut s.angular_momentum,
            angular_velocity: &mut s.angular_velocity,
            orientation: &mut s.orientation,
            axis: &mut s.axis,
            image: &mut s.image,
            displacement: &mut nl.displacement,
            packed: &mut self.packed,
            force: &mut s.force,
            torque: &mut s.torque,
            inv_inertia: &s.inv_inertia,
            length: &s.length,
            diameter: &s.diameter,
            reference_axis: &nl.reference_axis,
        };
        self.rebuild_probe = if serial {
            all.run(&step)
        } else {
            all.split(DRIFT_CHUNK)
                .into_par_iter()
                .map(|c| c.run(&step))
                .reduce(|| (0.0, false), |a, b| (a.0.max(b.0), a.1 | b.1))
        };
        self.packed_fresh = true;
        self.sums_pending = false;
        self.kick_pending = false;
    }

    /// Second half kick (after the per-particle force sums, if pending).
    pub(super) fn kick(&mut self, dt: f64) {
        let parallel = self.parallel();
        let half = 0.5 * dt;
        let inv_m = 1.0 / self.state.mass;
        let s = &mut self.state;
        let sums = self
            .sums_pending
            .then(|| {
                let nl = &self.neighbors;
                PairSums::new(&self.chunk_output, &self.pair_slot, &nl.run_start, &nl.partner_start, &nl.partner_pairs)
            });
        let kernel = |p: usize,
                      v: &mut Vector3<f64>,
                      j: &mut Vector3<f64>,
                      w: &mut Vector3<f64>,
                      u: &Vector3<f64>,
                      f: &mut Vector3<f64>,
                      tau: &mut Vector3<f64>,
                      ii: &[f64; 2]| {
            if let Some(sums) = &sums {
                (*f, *tau) = sums.of(p);
            }
            *v += *f * (half * inv_m);
            *j += *tau * half;
            *w = omega_from_angular_momentum(j, u, *ii);
        };
        if !parallel {
            for i in 0..s.len() {
                kernel(
                    i,
                    &mut s.velocity[i],
                    &mut s.angular_momentum[i],
                    &mut s.angular_velocity[i],
                    &s.axis[i],
                    &mut s.force[i],
                    &mut s.torque[i],
                    &s.inv_inertia[i],
                );
            }
        } else {
            (
                &mut s.velocity,
                &mut s.angular_momentum,
                &mut s.angular_velocity,
                &s.axis,
                &mut s.force,
                &mut s.torque,
                &s.inv_inertia,
            )
                .into_par_iter()
                .enumerate()
                .with_min_len(256)
                .for_each(|(p, (v, j, w, u, f, tau, ii))| kernel(p, v, j, w, u, f, tau, ii));
        }
        self.sums_pending = false;
        self.kick_pending = false;
    }
}

/// Particles per chunk of the parallel drift (whatever the thread count).
const DRIFT_CHUNK: usize = 1024;

/// What the drift of one step needs besides the particles.
struct DriftStep<'a> {
    dt: f64,
    inv_m: f64,
    bx: LeesEdwardsBox,
    spheres: bool,
    /// The last parallel force pass's sums, if still to be made.
    sums: Option<PairSums<'a>>,
    /// Whether the last step's second half kick is still to be made.
    second_kick: bool,
    /// The instruction-set path the pass is compiled for.
    simd: SimdPath,
}

/// A run of consecutive particles for the drift, from particle `first`: their arrays, the
/// list's displacement and reference axes, and their packed copies.
struct DriftChunk<'a> {
    first: usize,
    position: &'a mut [Vector3<f64>],
    velocity: &'a mut [Vector3<f64>],
    angular_momentum: &'a mut [Vector3<f64>],
    angular_velocity: &'a mut [Vector3<f64>],
    orientation: &'a mut [nalgebra::Quaternion<f64>],
    axis: &'a mut [Vector3<f64>],
    image: &'a mut [[i32; 3]],
    displacement: &'a mut [Vector3<f64>],
    packed: &'a mut [PackedGeometry],
    force: &'a mut [Vector3<f64>],
    torque: &'a mut [Vector3<f64>],
    inv_inertia: &'a [[f64; 2]],
    length: &'a [f64],
    diameter: &'a [f64],
    reference_axis: &'a [Vector3<f64>],
}

impl<'a> DriftChunk<'a> {
    /// Splits into runs of `size` particles (the last shorter).
    fn split(self, size: usize) -> Vec<DriftChunk<'a>> {
        let mut out = Vec::with_capacity(self.position.len().div_ceil(size));
        let mut rest = self;
        while rest.position.len() > size {
            let (a, b) = rest.split_at(size);
            out.push(a);
            rest = b;
        }
        out.push(rest);
        out
    }

    fn split_at(self, k: usize) -> (DriftChunk<'a>, DriftChunk<'a>) {
        let (p0, p1) = self.position.split_at_mut(k);
        let (v0, v1) = self.velocity.split_at_mut(k);
        let (j0, j1) = self.angular_momentum.split_at_mut(k);
        let (w0, w1) = self.angular_velocity.split_at_mut(k);
        let (q0, q1) = self.orientation.split_at_mut(k);
        let (u0, u1) = self.axis.split_at_mut(k);
        let (i0, i1) = self.image.split_at_mut(k);
        let (d0, d1) = self.displacement.split_at_mut(k);
        let (g0, g1) = self.packed.split_at_mut(k);
        let (f0, f1) = self.force.split_at_mut(k);
        let (t0, t1) = self.torque.split_at_mut(k);
        let (ii0, ii1) = self.inv_inertia.split_at(k);
        let (l0, l1) = self.length.split_at(k);
        let (dd0, dd1) = self.diameter.split_at(k);
        let (r0, r1) = self.reference_axis.split_at(k);
        (
            DriftChunk {
                first: self.first,
                position: p0,
                velocity: v0,
                angular_momentum: j0,
                angular_velocity: w0,
                orientation: q0,
                axis: u0,
                image: i0,
                displacement: d0,
                packed: g0,
                force: f0,
                torque: t0,
                inv_inertia: ii0,
                length: l0,
                diameter: dd0,
                reference_axis: r0,
            },
            DriftChunk {
                first: self.first + k,
                position: p1,
                velocity: v1,
                angular_momentum: j1,
                angular_velocity: w1,
                orientation: q1,
                axis: u1,
                image: i1,
                displacement: d1,
                packed: g1,
                force: f1,
                torque: t1,
                inv_inertia: ii1,
                length: l1,
                diameter: dd1,
                reference_axis: r1,
            },
        )
    }

    /// The deferred force sums and second half kick of the last step if any (the angular
    /// velocity of that kick is not needed: the drift sets it anew), then half kick, drift and
    /// wrap of each particle, the rotation of the run (spherocylinders), then its packing;
    /// returns the run's largest squared peculiar displacement of a spine end since the list's
    /// build and whether one was not finite.
    #[allow(unsafe_code)]
    fn run(self, st: &DriftStep) -> (f64, bool) {
        match st.simd {
            #[cfg(target_arch = "x86_64")]
            // SAFETY: a `Simulation` takes only a path its CPU runs (`SimdPath::is_available`).
            SimdPath::Avx512 => unsafe { drift_avx512(self, st) },
            #[cfg(target_arch = "x86_64")]
            // SAFETY: as above.
            SimdPath::Avx2 => unsafe { drift_avx2(self, st) },
            _ => self.run_lanes::<LANES_BASELINE>(st),
        }
    }

    /// [`DriftChunk::run`] with the rotation `W` particles at a time.
    #[inline(always)]
    fn run_lanes<const W: usize>(self, st: &DriftStep) -> (f64, bool) {
        let (dt, half, bx) = (st.dt, 0.5 * st.dt, &st.bx);
        for i in 0..self.position.len() {
            if let Some(sums) = &st.sums {
                (self.force[i], self.torque[i]) = sums.of(self.first + i);
            }
            let (r, v) = (&mut self.position[i], &mut self.velocity[i]);
            let j = &mut self.angular_momentum[i];
            if st.second_kick {
                *v += self.force[i] * (half * st.inv_m);
                *j += self.torque[i] * half;
            }
            *v += self.force[i] * (half * st.inv_m);
            *j += self.torque[i] * half;
            let dr = *v * dt;
            let mut peculiar = dr;
            peculiar.x -= bx.streaming_velocity(r.y) * dt;
            *r += dr;
            self.displacement[i] += peculiar;
            let k = bx.wrap_image(r, v);
            // Crossings are rare: leave the counter's cache line clean otherwise.
            if k != [0; 3] {
                bx.count_crossings(k, &mut self.image[i]);
            }
            if st.spheres {
                self.angular_velocity[i] = *j * self.inv_inertia[i][1];
            }
        }
        if !st.spheres {
            rotate_richardson_batch::<W>(
                self.orientation,
                self.angular_momentum,
                self.axis,
                self.angular_velocity,
                self.inv_inertia,
                dt,
            );
        }
        let mut max_e2 = 0.0_f64;
        let mut bad = false;
        let track = !self.reference_axis.is_empty();
        for i in 0..self.position.len() {
            let (u, l) = (&self.axis[i], self.length[i]);
            self.packed[i].set(
                &self.position[i],
                u,
                l,
                self.diameter[i],
                &self.velocity[i],
                &self.angular_velocity[i],
            );
            if track {
                let e2 = NeighborList::end_displacement2_of(&self.displacement[i], u, &self.reference_axis[i], l);
                bad |= !e2.is_finite();
                max_e2 = max_e2.max(e2);
            }
        }
        (max_e2, bad)
    }
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
fn drift_avx2(chunk: DriftChunk, st: &DriftStep) -> (f64, bool) {
    chunk.run_lanes::<LANES_AVX2>(st)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f,avx512vl,avx512dq,avx2,fma")]
fn drift_avx512(chunk: DriftChunk, st: &DriftStep) -> (f64, bool) {
    chunk.run_lanes::<LANES_AVX512>(st)
}
