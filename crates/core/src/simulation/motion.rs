//! The kicks and the drift of the velocity-Verlet step, with the rotation and the wrap.

use super::*;
use crate::simd::{LANES_AVX2, LANES_AVX512, LANES_BASELINE};
use crate::lanes::{F, LaneMemory, Portable, V3};
use super::forces::{prefetch_line, stream_fence};

impl Simulation {
    /// First half kick, drift, rotation and wrap; then the packing of the force passes and the
    /// probe of the rebuild criterion: one pass over the particles, in chunks on the rayon pool
    /// when the step is parallel (each particle's arithmetic is the same either way). What the
    /// last step deferred (its per-particle force sums, its second half kick) is made first, in
    /// the same pass.
    ///
    /// Spheres (AR = 0) carry angular momentum and angular velocity but their orientation is
    /// not integrated (as in LAMMPS' sphere style): nothing depends on it.
    ///
    /// A box scaling pending ([`Simulation::scale_box_axes`]) is made in the same pass: each
    /// particle's position, once wrapped, is scaled and wrapped into the scaled box. A
    /// deferred second half kick is followed by the velocity damping
    /// ([`Simulation::set_velocity_damping`]), as [`Simulation::kick`] does.
    pub(super) fn kick_drift(&mut self, dt: f64) {
        let serial = !self.parallel();
        let n = self.state.len();
        let scale = self.take_scale();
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
                .then(|| PairSums::new(&self.cross_out, &nl.cross_start, &nl.cross_pairs, &nl.cross_particles)),
            second_kick: self.kick_pending,
            damping: self.velocity_damping,
            scale,
            simd: self.simd,
            stream: n >= self.stream_from,
            prefetch: n >= self.prefetch_from,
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
        let merge = DriftProbe::merge;
        // Chunk by chunk on one thread too: each loop of a chunk then re-reads what the one
        // before wrote from the cache, where one pass over a large system would stream every
        // array from memory once per loop (the same arithmetic per particle, and the largest
        // of the chunks' largest displacements is the largest: the same bits).
        let chunks = all.split(super::forces::block_size(n));
        let probe = if serial {
            chunks.into_iter().map(|c| c.run(&step)).fold(DriftProbe::default(), merge)
        } else {
            chunks
                .into_par_iter()
                .map(|c| c.run(&step))
                .reduce(DriftProbe::default, merge)
        };
        self.rebuild_probe = (probe.end2, probe.bad);
        self.neighbors.add_travel(probe.shift2.sqrt() + probe.turn2.sqrt());
        self.packed_fresh = true;
        self.sums_pending = false;
        self.kick_pending = false;
        if let Some(scaling) = &scale {
            self.finish_scale(scaling);
        }
    }

    /// Second half kick (after the per-particle force sums, if pending), then the velocity
    /// damping ([`Simulation::set_velocity_damping`]).
    pub(super) fn kick(&mut self, dt: f64) {
        let parallel = self.parallel();
        let half = 0.5 * dt;
        let inv_m = 1.0 / self.state.mass;
        let damping = self.velocity_damping;
        let s = &mut self.state;
        if self.sums_pending {
            let nl = &self.neighbors;
            let sums = PairSums::new(&self.cross_out, &nl.cross_start, &nl.cross_pairs, &nl.cross_particles);
            if parallel {
                const CHUNK: usize = 4096;
                s.force
                    .par_chunks_mut(CHUNK)
                    .zip(s.torque.par_chunks_mut(CHUNK))
                    .enumerate()
                    .for_each(|(c, (f, t))| sums.add_range(c * CHUNK, f, t));
            } else {
                sums.add_range(0, &mut s.force, &mut s.torque);
            }
        }
        let kernel = |v: &mut Vector3<f64>,
                      j: &mut Vector3<f64>,
                      w: &mut Vector3<f64>,
                      u: &Vector3<f64>,
                      f: &Vector3<f64>,
                      tau: &Vector3<f64>,
                      ii: &[f64; 2]| {
            *v += *f * (half * inv_m);
            *j += *tau * half;
            *w = omega_from_angular_momentum(j, u, *ii);
            if damping != 1.0 {
                *v *= damping;
                *j *= damping;
                *w *= damping;
            }
        };
        if !parallel {
            for i in 0..s.len() {
                kernel(
                    &mut s.velocity[i],
                    &mut s.angular_momentum[i],
                    &mut s.angular_velocity[i],
                    &s.axis[i],
                    &s.force[i],
                    &s.torque[i],
                    &s.inv_inertia[i],
                );
            }
        } else {
            (
                &mut s.velocity,
                &mut s.angular_momentum,
                &mut s.angular_velocity,
                &s.axis,
                &s.force,
                &s.torque,
                &s.inv_inertia,
            )
                .into_par_iter()
                .with_min_len(256)
                .for_each(|(v, j, w, u, f, tau, ii)| kernel(v, j, w, u, f, tau, ii));
        }
        self.sums_pending = false;
        self.kick_pending = false;
    }
}

/// What the drift of one step needs besides the particles.
struct DriftStep<'a> {
    dt: f64,
    inv_m: f64,
    bx: LeesEdwardsBox,
    spheres: bool,
    /// The last force pass's cross-pair sums, if still to be added.
    sums: Option<PairSums<'a>>,
    /// Whether the last step's second half kick is still to be made.
    second_kick: bool,
    /// The velocity damping that follows that kick (1: none).
    damping: f64,
    /// The box scaling of this step, made right after each particle's wrap.
    scale: Option<BoxScaling>,
    /// The instruction-set path the pass is compiled for.
    simd: SimdPath,
    /// Whether the packed copies are written by streaming stores.
    stream: bool,
    /// Whether the kicks and the drift ask for their lines ahead ([`DRIFT_PREFETCH_AHEAD`]).
    prefetch: bool,
}

/// What a drift measured of the particles' motion, for the neighbour list: the largest
/// squared peculiar displacement of a spine end since the list's build (`end2`) and whether one
/// was not finite; in this step, the largest squared peculiar displacement of a centre
/// (`shift2`) and of a spine end by the rotation (`turn2`).
#[derive(Debug, Clone, Copy, Default)]
struct DriftProbe {
    end2: f64,
    bad: bool,
    shift2: f64,
    turn2: f64,
}

impl DriftProbe {
    /// Of two runs of particles, the largest of each (the same whatever the runs).
    fn merge(a: Self, b: Self) -> Self {
        DriftProbe {
            end2: a.end2.max(b.end2),
            bad: a.bad | b.bad,
            shift2: a.shift2.max(b.shift2),
            turn2: a.turn2.max(b.turn2),
        }
    }
}

/// A box scaling made by a drift: the factors of the positions per axis and the scaled box.
#[derive(Debug, Clone, Copy)]
pub(super) struct BoxScaling {
    pub(super) factors: Vector3<f64>,
    pub(super) bx: LeesEdwardsBox,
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
    /// returns what the run measured of the motion.
    #[allow(unsafe_code)]
    fn run(self, st: &DriftStep) -> DriftProbe {
        match st.simd {
            #[cfg(target_arch = "x86_64")]
            // SAFETY: a `Simulation` takes only a path its CPU runs (`SimdPath::is_available`).
            SimdPath::Avx512 => unsafe { drift_avx512(self, st) },
            #[cfg(target_arch = "x86_64")]
            // SAFETY: as above.
            SimdPath::Avx2 => unsafe { drift_avx2(self, st) },
            _ => self.run_lanes::<LANES_BASELINE>(st, Portable),
        }
    }

    /// [`DriftChunk::run`] with the rotation `W` particles at a time.
    #[inline(always)]
    fn run_lanes<const W: usize>(mut self, st: &DriftStep, mem: impl LaneMemory) -> DriftProbe {
        let (dt, half, bx) = (st.dt, 0.5 * st.dt, &st.bx);
        if let Some(sums) = &st.sums {
            sums.add_range(self.first, self.force, self.torque);
        }
        // The damped loop apart, so that the undamped one has no test of it.
        if st.second_kick && st.damping != 1.0 {
            for i in 0..self.position.len() {
                let (v, j) = (&mut self.velocity[i], &mut self.angular_momentum[i]);
                *v += self.force[i] * (half * st.inv_m);
                *j += self.torque[i] * half;
                // The angular velocity is not damped: the rotation below sets it anew.
                *v *= st.damping;
                *j *= st.damping;
            }
        }
        let kick = DriftKick {
            second: st.second_kick && st.damping == 1.0,
            velocity: half * st.inv_m,
            half,
            dt,
            spheres: st.spheres,
        };
        // Every array the loop reads cut to the run's length, so that the index is checked
        // once against it, not against each array's length in turn.
        let n = self.position.len();
        let mut arrays = DriftArrays {
            position: &mut self.position[..n],
            velocity: &mut self.velocity[..n],
            angular_momentum: &mut self.angular_momentum[..n],
            angular_velocity: &mut self.angular_velocity[..n],
            force: &self.force[..n],
            torque: &self.torque[..n],
            displacement: &mut self.displacement[..n],
            image: &mut self.image[..n],
            inv_inertia: &self.inv_inertia[..n],
        };
        // `W` particles at a time, then the rest one at a time: the same arithmetic per
        // particle. The largest of the lanes' largest is the largest (a NaN passed over: the
        // finite test of the probe catches it).
        let full = n - n % W;
        let mut lanes = F::<W>::splat(0.0);
        // Lines asked for ahead in a system past the caches (see `DRIFT_PREFETCH_AHEAD`);
        // the last ones of a run are not (the next run's are the hardware's to find).
        let ahead = if st.prefetch { n.saturating_sub(DRIFT_PREFETCH_AHEAD) } else { 0 };
        for i in (0..full).step_by(W) {
            if i < ahead {
                arrays.prefetch(i + DRIFT_PREFETCH_AHEAD);
            }
            let moved = arrays.kick_drift::<W>(mem, i, &kick, bx);
            lanes = F::select(moved.gt(lanes), moved, lanes);
        }
        let mut shift2 = lanes.0.into_iter().fold(0.0_f64, |a, b| if b > a { b } else { a });
        for i in full..n {
            let moved = arrays.kick_drift::<1>(Portable, i, &kick, bx).0[0];
            if moved > shift2 {
                shift2 = moved;
            }
        }
        if let Some(sc) = &st.scale {
            for i in 0..self.position.len() {
                let (r, v) = (&mut self.position[i], &mut self.velocity[i]);
                r.component_mul_assign(&sc.factors);
                let k = sc.bx.wrap_image(r, v);
                if k != [0; 3] {
                    sc.bx.count_crossings(k, &mut self.image[i]);
                }
            }
        }
        let turn2 = if st.spheres {
            0.0
        } else {
            rotate_richardson_batch::<W>(
                mem,
                self.orientation,
                self.angular_momentum,
                self.axis,
                self.angular_velocity,
                self.inv_inertia,
                self.length,
                dt,
            )
        };
        let (max_e2, bad) = if st.spheres {
            self.pack_and_probe::<true, W>(mem, st.stream)
        } else {
            self.pack_and_probe::<false, W>(mem, st.stream)
        };
        if st.stream {
            stream_fence();
        }
        DriftProbe {
            end2: max_e2,
            bad,
            shift2,
            turn2,
        }
    }

    /// Packs the run's particles for the force passes (by streaming stores if `stream`) and
    /// returns the largest squared peculiar displacement of a spine end since the list's build
    /// and whether one was not finite. For spheres (`SPHERES`, every length zero) the packed
    /// axis row is zero, which their passes never read, and a spine end's displacement is the
    /// centre's: the tip `(u - u_ref) L/2` of [`NeighborList::end_displacement2_of`] is zero,
    /// so the same bits without reading the axes, the reference axes and the lengths.
    #[inline(always)]
    fn pack_and_probe<const SPHERES: bool, const W: usize>(&mut self, mem: impl LaneMemory, stream: bool) -> (f64, bool) {
        let track = !self.reference_axis.is_empty();
        // The arrays cut to the run's length: one check of the index, as in the drift loop.
        let n = self.position.len();
        let (position, diameter, velocity, angular_velocity) =
            (&self.position[..n], &self.diameter[..n], &self.velocity[..n], &self.angular_velocity[..n]);
        let (packed, displacement) = (&mut self.packed[..n], &self.displacement[..n]);
        // Spheres read none of these; the reference axes are there only when tracked.
        let (axis, length) = if SPHERES { (&[][..], &[][..]) } else { (&self.axis[..n], &self.length[..n]) };
        let reference_axis = if SPHERES || !track { &[][..] } else { &self.reference_axis[..n] };
        // `L` particles from `i`: packed, and (spheres) their squared displacements.
        #[inline(always)]
        fn pack<const L: usize, const SPHERES: bool>(
            mem: impl LaneMemory,
            i: usize,
            arrays: (&[Vector3<f64>], &[f64], &[Vector3<f64>], &[Vector3<f64>], &[Vector3<f64>], &[f64]),
            (displacement, reference_axis): (&[Vector3<f64>], &[Vector3<f64>]),
            packed: &mut [PackedGeometry],
            stream: bool,
        ) -> F<L> {
            let (position, diameter, velocity, angular_velocity, axis, length) = arrays;
            let at = i..i + L;
            let lanes_of = |a: &[f64]| {
                let a = &a[at.clone()];
                F::<L>(std::array::from_fn(|l| a[l]))
            };
            let (u, h) = if SPHERES {
                (V3::zeros(), F::splat(0.0))
            } else {
                (mem.load_vectors::<L>(&axis[at.clone()]), lanes_of(length))
            };
            let columns = PackedGeometry::columns::<L>(
                &mem.load_vectors(&position[at.clone()]),
                &u,
                h,
                lanes_of(diameter),
                &mem.load_vectors(&velocity[at.clone()]),
                &mem.load_vectors(&angular_velocity[at.clone()]),
            );
            PackedGeometry::store_lanes(&mut packed[at.clone()], &columns, stream);
            if displacement.is_empty() {
                F::splat(0.0)
            } else if SPHERES {
                let d = mem.load_vectors::<L>(&displacement[at]);
                d.dot(&d)
            } else {
                let (d, reference) = (mem.load_vectors::<L>(&displacement[at.clone()]), mem.load_vectors::<L>(&reference_axis[at]));
                NeighborList::end_displacement2_lanes(&d, &u, &reference, h)
            }
        }
        let arrays = (position, diameter, velocity, angular_velocity, axis, length);
        let probe = if track { (displacement, reference_axis) } else { (&[][..], &[][..]) };
        let full = n - n % W;
        // A squared length is +0 or more, or NaN: one comparison each for "not finite" and
        // for the largest (a NaN never replaces it), where `is_finite` and `f64::max` take
        // three instructions each. The same value as `f64::max`, lane by lane or one by one.
        let (mut largest, mut bad_lanes) = (F::<W>::splat(0.0), crate::lanes::M::<W>::splat(false));
        for i in (0..full).step_by(W) {
            let e2 = pack::<W, SPHERES>(mem, i, arrays, probe, packed, stream);
            bad_lanes = bad_lanes | !e2.lt(F::splat(f64::INFINITY));
            largest = F::select(e2.gt(largest), e2, largest);
        }
        let mut max_e2 = largest.0.into_iter().fold(0.0_f64, |a, b| if b > a { b } else { a });
        let mut bad = bad_lanes.0.into_iter().any(|b| b);
        let mut take = |e2: f64| {
            bad |= !(e2 < f64::INFINITY);
            if e2 > max_e2 {
                max_e2 = e2;
            }
        };
        for i in full..n {
            take(pack::<1, SPHERES>(Portable, i, arrays, probe, packed, stream).0[0]);
        }
        (max_e2, bad)
    }
}

/// The constants of a drift's kicks: whether the last step's second half kick is made first
/// (undamped), the velocity's kick factor `dt/2m`, `dt/2`, `dt`, and whether every particle is
/// a sphere (whose angular velocity the drift sets; the rotation sets the others').
struct DriftKick {
    second: bool,
    velocity: f64,
    half: f64,
    dt: f64,
    spheres: bool,
}

/// The arrays of a run of particles that the kicks and the drift read and write, each cut to
/// the run's length.
struct DriftArrays<'a> {
    position: &'a mut [Vector3<f64>],
    velocity: &'a mut [Vector3<f64>],
    angular_momentum: &'a mut [Vector3<f64>],
    angular_velocity: &'a mut [Vector3<f64>],
    force: &'a [Vector3<f64>],
    torque: &'a [Vector3<f64>],
    displacement: &'a mut [Vector3<f64>],
    image: &'a mut [[i32; 3]],
    inv_inertia: &'a [[f64; 2]],
}

/// How many particles ahead of the kicks and the drift the lines of their six streamed arrays
/// (position, velocity, angular momentum, force, torque, displacement) are asked for, in a
/// system of [`DRIFT_PREFETCH_MIN_PARTICLES`] or more: the hardware's prefetcher follows
/// fewer streams than the loop reads at once. N = 1e6, AR = 0, one thread of the 2-core EPYC
/// VM (500 steps, runs alternating with the previous code): 64 ahead 1.07-1.14x (five pairs),
/// 32 ahead 1.02-1.10x, 128 ahead 1.03-1.05x (two pairs each); N = 1e5 1.00-1.04x (three).
/// The angular velocities are written, not read; asking for the inverse inertia (16 bytes a
/// particle) too gave nothing more.
const DRIFT_PREFETCH_AHEAD: usize = 64;

/// The fewest particles for which the drift asks for its lines ahead ([`DRIFT_PREFETCH_AHEAD`]).
pub(super) const DRIFT_PREFETCH_MIN_PARTICLES: usize = 64 * super::forces::FORCE_BLOCK;

impl DriftArrays<'_> {
    /// Asks for the cache lines of the streamed arrays' values of particles `p..p + 4` (96
    /// bytes of each array, on two lines at most: the line of the first value and the next).
    /// A hint: no effect on the results.
    #[inline(always)]
    fn prefetch(&self, p: usize) {
        let arrays: [&[Vector3<f64>]; 6] =
            [self.position, self.velocity, self.angular_momentum, self.force, self.torque, self.displacement];
        for a in arrays {
            let first: *const u8 = (&a[p] as *const Vector3<f64>).cast();
            prefetch_line(first);
            prefetch_line(first.wrapping_add(64));
        }
    }

    /// The half kicks, the drift and the wrap of particles `i..i + L`, in lanes: each
    /// particle's new position, velocity and angular momentum, its peculiar displacement added
    /// to the list's, and (spheres) its angular velocity; returns the squared peculiar
    /// displacements. `L = 1` is one particle, the same arithmetic. The wrap test runs on the
    /// new positions in registers (tested through the arrays, it would wait on their reload);
    /// only a particle outside the box is wrapped in the arrays and its crossings counted.
    #[inline(always)]
    fn kick_drift<const L: usize>(&mut self, mem: impl LaneMemory, i: usize, k: &DriftKick, bx: &LeesEdwardsBox) -> F<L> {
        let at = i..i + L;
        let (mut r, mut v, mut j) = (
            mem.load_vectors::<L>(&self.position[at.clone()]),
            mem.load_vectors::<L>(&self.velocity[at.clone()]),
            mem.load_vectors::<L>(&self.angular_momentum[at.clone()]),
        );
        let (f, t) = (mem.load_vectors::<L>(&self.force[at.clone()]), mem.load_vectors::<L>(&self.torque[at.clone()]));
        if k.second {
            v = v + f * k.velocity;
            j = j + t * k.half;
        }
        v = v + f * k.velocity;
        j = j + t * k.half;
        let dr = v * k.dt;
        let mut peculiar = dr;
        peculiar.x = peculiar.x - bx.streaming_velocity_lanes(r.y) * k.dt;
        r = r + dr;
        let displacement = mem.load_vectors::<L>(&self.displacement[at.clone()]) + peculiar;
        mem.store_vectors(&displacement, &mut self.displacement[at.clone()]);
        mem.store_vectors(&r, &mut self.position[at.clone()]);
        mem.store_vectors(&v, &mut self.velocity[at.clone()]);
        mem.store_vectors(&j, &mut self.angular_momentum[at.clone()]);
        // Crossings are rare: leave the counters' cache lines clean otherwise.
        let inside = bx.contains_lanes(&r);
        if !inside.all() {
            for l in 0..L {
                if !inside.0[l] {
                    let p = i + l;
                    let crossed = bx.wrap_image(&mut self.position[p], &mut self.velocity[p]);
                    bx.count_crossings(crossed, &mut self.image[p]);
                }
            }
        }
        if k.spheres {
            let inv = &self.inv_inertia[at.clone()];
            let w = j * F(std::array::from_fn(|l| inv[l][1]));
            mem.store_vectors(&w, &mut self.angular_velocity[at]);
        }
        peculiar.dot(&peculiar)
    }
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
#[allow(unsafe_code)]
fn drift_avx2(chunk: DriftChunk, st: &DriftStep) -> DriftProbe {
    // SAFETY: this path runs only where the CPU runs AVX2 (`SimdPath::is_available`).
    chunk.run_lanes::<LANES_AVX2>(st, unsafe { crate::lanes::Avx::new() })
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f,avx512vl,avx512dq,avx2,fma")]
fn drift_avx512(chunk: DriftChunk, st: &DriftStep) -> DriftProbe {
    chunk.run_lanes::<LANES_AVX512>(st, Portable)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::params::SimParams;
    use crate::protocol::{PrepareParams, prepare_random, replicate};

    /// The bits of every evolving array of `sim`'s state.
    fn bits(sim: &Simulation) -> Vec<u64> {
        let s = &sim.state;
        let mut out = Vec::new();
        for v in [&s.position, &s.velocity, &s.angular_momentum, &s.angular_velocity, &s.force, &s.torque] {
            out.extend(v.iter().flat_map(|x| x.iter().map(|c| c.to_bits())));
        }
        out.extend(s.orientation.iter().flat_map(|q| q.coords.iter().map(|c| c.to_bits())));
        out.extend(s.image.iter().flat_map(|k| k.iter().map(|&c| c as u64)));
        out.extend(sim.domain.lengths().map(f64::to_bits));
        out
    }

    /// A moving frictionless AR = 1 system of `600 * copies` particles (more than one block
    /// of the force pass, and on the parallel passes with two threads from eight copies).
    fn moving(copies: [usize; 3]) -> Simulation {
        let (state, bx) = prepare_random(&PrepareParams {
            n: 600,
            phi: 0.5,
            seed: 3,
            ..Default::default()
        })
        .unwrap();
        let (state, bx) = replicate(&state, &bx, copies).unwrap();
        let params = SimParams {
            mu: 0.0,
            shear_rate: 0.0,
            ..SimParams::default()
        };
        let mut sim = Simulation::with_box(state, bx, params).unwrap();
        // Motion from a compression without damping first.
        for _ in 0..50 {
            sim.scale_box(0.999).unwrap();
            sim.step().unwrap();
        }
        sim
    }

    /// Damping and box scaling made inside a step's passes (with and without the deferred
    /// kick of `run`) give the bits of the separate passes after each step, serial and on
    /// two threads.
    #[test]
    fn damping_and_scaling_inside_the_step_give_the_bits_of_separate_passes() {
        let c = (-0.5_f64 * 0.01).exp();
        for (copies, threads) in [([1, 1, 1], 1), ([2, 2, 2], 1), ([2, 2, 2], 2)] {
            let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
            pool.install(|| {
                let start = moving(copies);
                assert_eq!(start.parallel(), threads > 1 && copies != [1, 1, 1]);
                let factor = |k: u32| 1.0 - 1e-4 * (1.0 + f64::from(k % 3));
                // Separate passes.
                let mut a = start.clone();
                for k in 0..30 {
                    a.scale_box(factor(k)).unwrap();
                    a.step().unwrap();
                    a.damp_velocities(c);
                }
                for _ in 0..30 {
                    a.step().unwrap();
                    a.damp_velocities(c);
                }
                // Inside the steps, one at a time and then deferred.
                let mut b = start.clone();
                b.set_velocity_damping(c).unwrap();
                for k in 0..30 {
                    b.scale_box(factor(k)).unwrap();
                    b.step().unwrap();
                }
                let mut d = b.clone();
                for _ in 0..30 {
                    b.step().unwrap();
                }
                d.run(30).unwrap();
                // Scaled and unscaled runs with the deferred kick.
                let mut e = start.clone();
                e.set_velocity_damping(c).unwrap();
                e.run_scaling(&(0..30).map(factor).collect::<Vec<_>>()).unwrap();
                e.run(30).unwrap();
                assert!(bits(&a) == bits(&b), "{copies:?}, {threads} threads: step by step");
                assert!(bits(&a) == bits(&d), "{copies:?}, {threads} threads: run");
                assert!(bits(&a) == bits(&e), "{copies:?}, {threads} threads: run_scaling");
                assert!(a.neighbors().builds() > start.neighbors().builds());
            });
        }
    }

    /// The packed copies written by streaming stores and the drift's lines asked for ahead
    /// (as for a large system) give the bits of the plain stores without prefetching, serial
    /// and on two threads, over steps with list builds.
    #[test]
    fn streaming_stores_of_the_packed_copies_give_the_same_bits() {
        for (copies, threads) in [([1, 1, 1], 1), ([2, 2, 2], 2)] {
            let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
            pool.install(|| {
                let start = moving(copies);
                let mut plain = start.clone();
                let mut streamed = start.clone();
                // The drift's prefetching too (a hint, but its indices are checked).
                (streamed.stream_from, streamed.prefetch_from) = (0, 0);
                (plain.stream_from, plain.prefetch_from) = (usize::MAX, usize::MAX);
                plain.run(80).unwrap();
                streamed.run(80).unwrap();
                assert!(bits(&plain) == bits(&streamed), "{copies:?}, {threads} threads");
                assert!(streamed.neighbors().builds() > start.neighbors().builds());
            });
        }
    }

    /// The drift's rebuild probe (for spheres without reading the axes) is the largest end
    /// displacement of [`NeighborList::end_displacement2`] over the particles, bit for bit,
    /// after every step without a list build, for spheres and spherocylinders under shear.
    #[test]
    fn the_drifts_rebuild_probe_is_the_largest_end_displacement() {
        for ar in [0.0, 1.0] {
            let (state, bx) = prepare_random(&PrepareParams {
                n: 300,
                aspect_ratio: ar,
                phi: 0.5,
                seed: 5,
                ..Default::default()
            })
            .unwrap();
            let params = SimParams {
                mu: 1.0,
                shear_rate: 0.1,
                ..SimParams::default()
            };
            let mut sim = Simulation::with_box(state, bx, params).unwrap();
            sim.add_shear_profile();
            assert_eq!(sim.spheres, ar == 0.0);
            let mut checked = 0;
            for _ in 0..300 {
                let builds = sim.neighbors().builds();
                sim.step().unwrap();
                if sim.neighbors().builds() != builds {
                    continue;
                }
                let s = &sim.state;
                let want = (0..s.len())
                    .map(|i| sim.neighbors.end_displacement2(i, &s.axis[i], s.length[i]))
                    .fold(0.0, f64::max);
                assert!(want > 0.0);
                assert_eq!(sim.rebuild_probe.0.to_bits(), want.to_bits(), "AR {ar}");
                checked += 1;
            }
            assert!(checked > 200, "AR {ar}: {checked} steps without a build");
            assert!(sim.neighbors().builds() > 1, "AR {ar}: no build in the run");
        }
    }

    #[test]
    fn a_damping_factor_outside_zero_to_one_is_refused_naming_it() {
        let mut sim = moving([1, 1, 1]);
        for bad in [-0.1, 1.5, f64::NAN, f64::INFINITY] {
            let e = sim.set_velocity_damping(bad).unwrap_err().to_string();
            assert!(e.contains("velocity_damping") && e.contains("[0, 1]"), "{e}");
        }
        assert_eq!(sim.velocity_damping(), 1.0);
        sim.set_velocity_damping(0.0).unwrap();
        sim.step().unwrap();
        assert!(sim.state.velocity.iter().all(|v| *v == Vector3::zeros()));
    }
}
