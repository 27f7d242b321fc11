//! The force passes: the packed geometry, the closest points and the contact law of the listed
//! pairs that may touch (the others sleep), and the per-particle sums, serial or on the rayon pool, on the simulation's
//! instruction-set path ([`crate::simd`]); the same bits every way.

use super::*;
use crate::contact::{ContactForce, LawGeometry, LawLanes, PairLanes, closest_separation, contact_forces_lanes, contact_geometry_lanes};
use crate::lanes::{F, V3};
use crate::neighbor::{TOUCHING, asleep};
use crate::simd::{LANES_AVX2, LANES_AVX512, LANES_BASELINE, SimdPath};

/// The most lanes of any path.
const LANES_MAX: usize = LANES_AVX512;

/// What the force passes need of one particle, in four rows of four values, each row one
/// 32-byte load: [`ROW_POSITION`] the position and the radius, [`ROW_AXIS`] the spine axis and
/// the half-length (the overlap test reads these two, one cache line), [`ROW_VELOCITY`] the
/// velocity and the radius again, and [`ROW_SPIN`] the angular velocity (with a zero), which
/// the law reads besides (the second line). The passes gather a row of `W` particles and
/// transpose it into lanes ([`gather_row`]).
#[derive(Debug, Clone, Copy, Default)]
#[repr(C, align(64))]
pub(super) struct PackedGeometry {
    rows: [[f64; 4]; 4],
}

/// The row of [`PackedGeometry`] with the position (and the radius `D/2`).
const ROW_POSITION: usize = 0;
/// The row with the spine axis (and the half-length `L/2`).
const ROW_AXIS: usize = 1;
/// The row with the velocity (and the radius `D/2`, for the law).
const ROW_VELOCITY: usize = 2;
/// The row with the angular velocity (space frame).
const ROW_SPIN: usize = 3;

impl PackedGeometry {
    /// The copy of the particle at `position` with spine `axis`, spine `length`, `diameter`,
    /// `velocity` and `angular_velocity`: [`PackedGeometry::columns`] with one lane.
    #[inline(always)]
    pub(super) fn of(
        position: &Vector3<f64>,
        axis: &Vector3<f64>,
        length: f64,
        diameter: f64,
        velocity: &Vector3<f64>,
        angular_velocity: &Vector3<f64>,
    ) -> Self {
        let columns = Self::columns::<1>(
            &V3::from(*position),
            &V3::from(*axis),
            F([length]),
            F([diameter]),
            &V3::from(*velocity),
            &V3::from(*angular_velocity),
        );
        PackedGeometry {
            rows: columns.map(|(v, c)| [v.x.0[0], v.y.0[0], v.z.0[0], c.0[0]]),
        }
    }

    /// The rows of the copies of `L` particles, in lanes: each row's vector and fourth value
    /// (the layout of the type, written once: [`ROW_POSITION`] and the radius, [`ROW_AXIS`]
    /// and the half-length, [`ROW_VELOCITY`] and the radius, [`ROW_SPIN`] and a zero). A
    /// sphere's axis row is zero (its length is), which the passes of spheres never read.
    #[inline(always)]
    pub(super) fn columns<const L: usize>(
        position: &V3<L>,
        axis: &V3<L>,
        length: F<L>,
        diameter: F<L>,
        velocity: &V3<L>,
        angular_velocity: &V3<L>,
    ) -> [(V3<L>, F<L>); 4] {
        let radius = 0.5 * diameter;
        let mut rows = [(V3::zeros(), F::splat(0.0)); 4];
        rows[ROW_POSITION] = (*position, radius);
        rows[ROW_AXIS] = (*axis, 0.5 * length);
        rows[ROW_VELOCITY] = (*velocity, radius);
        rows[ROW_SPIN] = (*angular_velocity, F::splat(0.0));
        rows
    }

    /// Stores the copies of `L` particles given by their [`PackedGeometry::columns`] into
    /// `out` (of length `L`), by streaming stores if `stream`
    /// ([`PackedGeometry::store_streaming`]). On the AVX2 path (four lanes) each row type's
    /// four rows are transposed from the lanes in registers and stored whole.
    #[inline(always)]
    #[allow(unsafe_code)]
    pub(super) fn store_lanes<const L: usize>(out: &mut [PackedGeometry], columns: &[(V3<L>, F<L>); 4], stream: bool) {
        assert!(out.len() == L);
        #[cfg(target_arch = "x86_64")]
        if L == LANES_AVX2 {
            // SAFETY: four lanes are the AVX2 path's width, which a `Simulation` takes only
            // where its CPU runs AVX2 (`SimdPath::is_available`); `out` holds four copies.
            return unsafe { store_packed_avx(out, columns, stream) };
        }
        for (l, g) in out.iter_mut().enumerate() {
            let value = PackedGeometry {
                rows: columns.map(|(v, c)| [v.x.0[l], v.y.0[l], v.z.0[l], c.0[l]]),
            };
            if stream {
                g.store_streaming(&value);
            } else {
                *g = value;
            }
        }
    }

    /// Stores `value` here by stores that bypass the caches (x86-64; elsewhere a plain
    /// store): for a copy too large for the caches, whose lines an ordinary store would first
    /// read from memory. The same values; the caller issues [`stream_fence`] before any other
    /// thread reads them.
    #[inline(always)]
    #[allow(unsafe_code)]
    pub(super) fn store_streaming(&mut self, value: &PackedGeometry) {
        #[cfg(target_arch = "x86_64")]
        {
            use std::arch::x86_64::{_mm_set_pd, _mm_stream_pd};
            let dst = self.rows.as_mut_ptr().cast::<f64>();
            for (r, row) in value.rows.iter().enumerate() {
                for h in 0..2 {
                    // SAFETY: SSE2 is part of x86-64; the copy is 64-byte aligned, so each pair
                    // of values of a row is a 16-byte aligned place inside it.
                    unsafe { _mm_stream_pd(dst.add(4 * r + 2 * h), _mm_set_pd(row[2 * h + 1], row[2 * h])) };
                }
            }
        }
        #[cfg(not(target_arch = "x86_64"))]
        {
            *self = *value;
        }
    }

    /// The spine half-length `L/2`.
    #[inline(always)]
    fn half_length(&self) -> f64 {
        self.rows[ROW_AXIS][3]
    }
}

/// Orders the streaming stores made so far ([`PackedGeometry::store_streaming`]) before every
/// later store, so that a thread that synchronises with this one afterwards reads them.
#[inline(always)]
#[allow(unsafe_code)]
pub(super) fn stream_fence() {
    #[cfg(target_arch = "x86_64")]
    // SAFETY: SSE is part of x86-64.
    unsafe {
        std::arch::x86_64::_mm_sfence()
    };
}

/// The fewest particles whose packed copy the drift writes by streaming stores, which do not
/// first read the lines they fill from memory: from 131072, whose copy (16 MB) and working set
/// (about 100 MB) are past the caches. Below, the force pass right after would read the copy
/// from the cache, which the streaming stores bypass: at N = 1e4 they cost a third of the rate
/// (0.72x on one thread of the 2-core EPYC VM, 32 MB of L3); at 1e6 they give 1.02-1.03x, at
/// 1e5 0.99-1.04x.
pub(super) const STREAM_MIN_PARTICLES: usize = 128 * FORCE_BLOCK;

/// The partner's half of a cross pair's result ([`NeighborList::ensure_incidence`]): the
/// force on the owner (the partner takes its negative) and the torque on the partner.
#[derive(Debug, Clone, Copy, Default)]
pub(super) struct PartnerTerm {
    force: Vector3<f64>,
    torque_j: Vector3<f64>,
}

/// The most particles in a block of the force pass. A system of at most this many particles
/// is one block and has no cross pairs.
pub(super) const FORCE_BLOCK: usize = 1024;

/// Particles per block of the force pass (and per chunk of the drift) for a system of `n`:
/// the size that cuts it into the fewest blocks of at most [`FORCE_BLOCK`], every block but
/// the last of this size and the last short by less than one particle per block. It depends
/// on `n` only, not on the thread count, so the sums and the trajectory do not either. Blocks
/// of nearly one size keep the threads' shares equal: N = 1e4 in blocks of 1024 leaves a last
/// block of 784, and one thread of two 5% less to do than the other; in blocks of 1000 none.
pub(super) fn block_size(n: usize) -> usize {
    n.div_ceil(n.div_ceil(FORCE_BLOCK).max(1)).max(1)
}

impl Simulation {
    /// Whether this step's passes run on the rayon pool.
    #[inline]
    pub(super) fn parallel(&self) -> bool {
        self.state.len() >= PARALLEL_MIN_PARTICLES && rayon::current_num_threads() > 1
    }

    /// The forces and torques of the current state (packing it first unless this step's drift
    /// did), recording the contacts if asked.
    ///
    /// The particles are cut into blocks of [`block_size`] consecutive ones (the engine's
    /// Morton order keeps most pairs inside one block), and the pairs go by the block of
    /// their owner. A block's pass sums each touching pair's terms straight into its own
    /// particles, in pair order, and keeps only the partner's half of a cross pair (a partner
    /// in a later block); each particle with cross pairs then adds the sum of those, taken in
    /// pair order from zero, to its block's sum. The blocks run one after the other on this
    /// thread or side by side on the pool, with the same arithmetic: the same bits either way.
    /// Unless the contacts are recorded, the cross sums are left to the next pass over the
    /// particles (the kick's or the next drift's).
    pub(super) fn compute_forces(&mut self, record: bool) {
        if !self.packed_fresh {
            pack_particles(&mut self.packed, &self.state);
        }
        self.packed_fresh = false;
        let n = self.state.len();
        self.neighbors.ensure_incidence(n, block_size(n));
        crate::buffers::resize_snug(&mut self.cross_out, self.neighbors.cross_count(), PartnerTerm::default());
        let room = self.contacts.capacity();
        if record {
            self.contacts.clear();
        }
        if self.spheres {
            self.block_passes::<true>(record);
        } else {
            self.block_passes::<false>(record);
        }
        if record {
            self.contacts_to_user_order();
            // A record that outgrew the last one grew by doubling (the pass does not know
            // ahead how many pairs touch): trim it to its use and a sixty-fourth more, so that
            // it is kept between recordings near the largest it has been, not up to twice
            // that; one that fit is left as it is (no copy).
            let len = self.contacts.len();
            if self.contacts.capacity() > room {
                self.contacts.shrink_to(len + len / 64);
            }
        }
    }

    /// The pass of every block; then the cross sums if recording (the contacts' observers read
    /// the forces), else they are left to the next pass over the particles.
    fn block_passes<const SPHERES: bool>(&mut self, record: bool) {
        let parallel = !record && self.parallel();
        let simd = self.simd;
        let input = PassInput {
            bx: &self.domain,
            packed: &self.packed,
            law: &self.law,
            prefetch: self.packed.len() >= PREFETCH_MIN_PARTICLES,
            budget: if self.sleep { self.neighbors.sleep_budget(&self.domain) } else { f64::NAN },
            skin: self.neighbors.skin,
        };
        let nl = &mut self.neighbors;
        let s = &mut self.state;
        let blocks = blocks_of(
            nl,
            &mut s.force,
            &mut s.torque,
            &mut self.cross_out,
        );
        // A system of one block has no cross pairs: its pass does not test for them.
        let one = blocks.len() == 1;
        if !record {
            if parallel {
                blocks
                    .into_par_iter()
                    .for_each(|b| b.run::<SPHERES, true, _>(simd, &input, |sums| sums));
            } else {
                for b in blocks {
                    if one {
                        b.run::<SPHERES, false, _>(simd, &input, |sums| sums);
                    } else {
                        b.run::<SPHERES, true, _>(simd, &input, |sums| sums);
                    }
                }
            }
            self.sums_pending = true;
            return;
        }
        let (contacts, packed) = (&mut self.contacts, &self.packed[..]);
        for b in blocks {
            b.run::<SPHERES, true, _>(simd, &input, |sums| Recording {
                sums,
                contacts: &mut *contacts,
                packed,
            });
        }
        PairSums::new(&self.cross_out, &nl.cross_start, &nl.cross_pairs, &nl.cross_particles).add_range(0, &mut s.force, &mut s.torque);
        self.sums_pending = false;
    }
}

/// The cross pairs' partner terms with each particle's list of them: what a particle adds to
/// its block's sum.
#[derive(Clone, Copy)]
pub(super) struct PairSums<'a> {
    cross: &'a [PartnerTerm],
    cross_start: &'a [u32],
    cross_pairs: &'a [u32],
    particles: &'a [u32],
}

impl<'a> PairSums<'a> {
    /// The sums of the terms `cross` (per cross slot) over the lists of
    /// [`NeighborList::ensure_incidence`]: `cross_start`, `cross_pairs`, `cross_particles`.
    pub(super) fn new(
        cross: &'a [PartnerTerm],
        cross_start: &'a [u32],
        cross_pairs: &'a [u32],
        cross_particles: &'a [u32],
    ) -> Self {
        PairSums {
            cross,
            cross_start,
            cross_pairs,
            particles: cross_particles,
        }
    }

    /// Adds to the block's sums `force` and `torque` of particle `p` the sum of its cross
    /// pairs' terms, taken in pair order from zero.
    #[inline(always)]
    fn add_to(&self, p: usize, force: &mut Vector3<f64>, torque: &mut Vector3<f64>) {
        let range = self.cross_start[p] as usize..self.cross_start[p + 1] as usize;
        let mut fs = Vector3::zeros();
        let mut ts = Vector3::zeros();
        for &c in &self.cross_pairs[range] {
            let o = &self.cross[c as usize];
            fs += -o.force;
            ts += o.torque_j;
        }
        *force += fs;
        *torque += ts;
    }

    /// [`PairSums::add_to`] for every particle of `first..first + force.len()` with cross pairs
    /// (the others have nothing to add, not even a zero), `force` and `torque` being theirs.
    #[inline(always)]
    pub(super) fn add_range(&self, first: usize, force: &mut [Vector3<f64>], torque: &mut [Vector3<f64>]) {
        let end = first + force.len();
        let from = self.particles.partition_point(|&p| (p as usize) < first);
        for &p in &self.particles[from..] {
            let p = p as usize;
            if p >= end {
                break;
            }
            self.add_to(p, &mut force[p - first], &mut torque[p - first]);
        }
    }
}

/// The scratch of a block's pass: the indices within the run of the pairs awake (those the
/// pass tests, see [`NeighborList::sleep_budget`]). One per
/// thread, reused by every block the thread runs and sized to the longest run it met, instead
/// of per listed pair of the whole system.
#[derive(Default)]
struct PassScratch {
    awake: Vec<u32>,
}

thread_local! {
    static SCRATCH: std::cell::RefCell<PassScratch> = std::cell::RefCell::default();
}

/// Bytes of the force pass's scratch that one thread holds for the blocks of `nl` (its
/// incidence built): the longest block's run of pairs and [`LANES_MAX`] places more, 4 bytes
/// each (see [`PassScratch`]).
pub(super) fn scratch_bytes(nl: &NeighborList) -> usize {
    let n = nl.run_start.len().saturating_sub(1);
    let longest = (0..n.div_ceil(nl.block.max(1)))
        .map(|b| nl.run_start[((b + 1) * nl.block).min(n)] - nl.run_start[b * nl.block])
        .max()
        .unwrap_or(0) as usize;
    (longest + LANES_MAX) * std::mem::size_of::<u32>()
}

/// One block of the force pass: its particles' sums, its owners' pairs with their histories,
/// and its cross pairs' slots.
struct Block<'a> {
    /// The block's first particle and one past its last.
    first: usize,
    end: usize,
    force: &'a mut [Vector3<f64>],
    torque: &'a mut [Vector3<f64>],
    pairs: PairRun<'a>,
    cross_slot: &'a [u32],
    /// The cross terms of the block's pairs, from slot `cross_base`.
    cross: &'a mut [PartnerTerm],
    cross_base: u32,
}

/// The blocks of `nl` (its incidence built) over the particles' `force` and `torque` and the
/// cross terms, in block order.
fn blocks_of<'a>(
    nl: &'a mut NeighborList,
    mut force: &'a mut [Vector3<f64>],
    mut torque: &'a mut [Vector3<f64>],
    mut cross: &'a mut [PartnerTerm],
) -> Vec<Block<'a>> {
    let n = force.len();
    let block = nl.block;
    let mut history = &mut nl.history[..];
    let mut wake = &mut nl.wake[..];
    let (owner, partner, cross_slot) = (&nl.owner[..], &nl.partner[..], &nl.cross_slot[..]);
    let mut out = Vec::with_capacity(n.div_ceil(block));
    let mut first = 0;
    while first < n {
        let end = (first + block).min(n);
        let b = first / block;
        let (k0, k1) = (nl.run_start[first] as usize, nl.run_start[end] as usize);
        let (c0, c1) = (nl.block_cross[b], nl.block_cross[b + 1]);
        let (f, f_rest) = std::mem::take(&mut force).split_at_mut(end - first);
        let (t, t_rest) = std::mem::take(&mut torque).split_at_mut(end - first);
        let (h, h_rest) = std::mem::take(&mut history).split_at_mut(k1 - k0);
        let (wk, wk_rest) = std::mem::take(&mut wake).split_at_mut(k1 - k0);
        let (x, x_rest) = std::mem::take(&mut cross).split_at_mut((c1 - c0) as usize);
        (force, torque, history, wake, cross) = (f_rest, t_rest, h_rest, wk_rest, x_rest);
        out.push(Block {
            first,
            end,
            force: f,
            torque: t,
            pairs: PairRun {
                owner: &owner[k0..k1],
                partner: &partner[k0..k1],
                history: h,
                wake: wk,
            },
            cross_slot: &cross_slot[k0..k1],
            cross: x,
            cross_base: c0,
        });
        first = end;
    }
    out
}

impl Block<'_> {
    /// The block's pass on `simd`, its sums from zero, the pairs' terms going to the sink
    /// that `sink` makes of the block's [`BlockSums`].
    fn run<'s, const SPHERES: bool, const CROSS: bool, E: PairSink>(
        self,
        simd: SimdPath,
        input: &PassInput,
        sink: impl FnOnce(BlockSums<'s, CROSS>) -> E,
    ) where
        Self: 's,
    {
        let Block {
            first,
            end,
            force,
            torque,
            pairs,
            cross_slot,
            cross,
            cross_base,
        } = self;
        debug_assert!(CROSS || (first == 0 && cross.is_empty()), "one block, no cross pairs");
        force.iter_mut().for_each(|f| *f = Vector3::zeros());
        torque.iter_mut().for_each(|t| *t = Vector3::zeros());
        cross.iter_mut().for_each(|c| *c = PartnerTerm::default());
        let sums = BlockSums {
            first,
            end,
            cross_slot,
            force,
            torque,
            cross,
            cross_base,
            held: 0,
            held_force: Vector3::zeros(),
            held_torque: Vector3::zeros(),
        };
        let len = pairs.owner.len();
        SCRATCH.with_borrow_mut(|scratch| {
            scratch.awake.resize(len + LANES_MAX, 0);
            let pairs = PairSlice {
                owner: pairs.owner,
                partner: pairs.partner,
                history: pairs.history,
                wake: pairs.wake,
                awake: &mut scratch.awake[..len + LANES_MAX],
            };
            dispatch_pass::<SPHERES, _>(simd, input, pairs, sink(sums));
        });
    }
}

/// Packs every particle of `state` for the force passes (the drift packs as it goes; this is
/// for a state changed since, or never drifted).
fn pack_particles(packed: &mut Vec<PackedGeometry>, state: &ParticleState) {
    packed.resize(state.len(), PackedGeometry::default());
    for (i, g) in packed.iter_mut().enumerate() {
        *g = PackedGeometry::of(
            &state.position[i],
            &state.axis[i],
            state.length[i],
            state.diameter[i],
            &state.velocity[i],
            &state.angular_velocity[i],
        );
    }
}

/// What every pair pass reads: the box, the packed particles and the law; and whether to
/// prefetch the particles of the pairs ahead ([`PREFETCH_MIN_PARTICLES`]).
struct PassInput<'a> {
    bx: &'a LeesEdwardsBox,
    packed: &'a [PackedGeometry],
    law: &'a ContactLaw,
    prefetch: bool,
    /// The list's [`NeighborList::sleep_budget`] now (NaN: every pair is tested).
    budget: f64,
    /// The list's skin (the largest gap a pair sleeps on).
    skin: f64,
}

/// A run of listed pairs (one block's) with their histories.
struct PairRun<'a> {
    owner: &'a [u32],
    partner: &'a [u32],
    history: &'a mut [Vector3<f64>],
    /// [`NeighborList::wake`] of the run.
    wake: &'a mut [f32],
}

/// A [`PairRun`] with the scratch of its pass: `awake`, as long as the run and
/// [`LANES_MAX`] places more (for the repeats of a short last batch).
struct PairSlice<'a> {
    owner: &'a [u32],
    partner: &'a [u32],
    history: &'a mut [Vector3<f64>],
    /// [`NeighborList::wake`] of the run.
    wake: &'a mut [f32],
    /// Scratch: the pairs the pass tests.
    awake: &'a mut [u32],
}

/// A batch of a pass between the two halves of its law: its `m` pairs (of `W` lanes), their
/// owners and partners, which overlap (bits), their wake marks if apart, their branch vectors
/// and the law's first half (with their histories rotated and loaded).
struct HeldBatch<const W: usize> {
    m: usize,
    ka: [usize; W],
    ia: [usize; W],
    ja: [usize; W],
    overlaps: u32,
    next: F<W>,
    branch: V3<W>,
    geometry: LawGeometry<W>,
}

/// What a pass gives for one touching pair (the callers use what they need; the rest is
/// never computed once inlined).
struct PairResult {
    force: Vector3<f64>,
    torque_i: Vector3<f64>,
    torque_j: Vector3<f64>,
    branch: Vector3<f64>,
    contact: ContactForce,
    /// The pair's history after this step.
    history: Vector3<f64>,
}

/// Where a pass puts the result of each touching pair (a trait rather than a closure, so
/// that it is inlined into each instruction-set variant of the pass).
trait PairSink {
    /// Takes pair `k` of the run, of owner `i` and partner `j` (pairs come in pair order).
    fn take(&mut self, k: usize, i: usize, j: usize, r: &PairResult);

    /// Whether [`PairSink::take`] reads the result's `contact` and `branch` (otherwise they are
    /// left at zero, not taken from the lanes: a lane read by a variable index keeps the law's
    /// whole output in memory, every field of it stored).
    const RECORDS: bool = false;

    /// Told that the run's last pair has been taken.
    #[inline(always)]
    fn finish(&mut self) {}
}

/// The sums of one block's pass, in pair order.
///
/// The list is sorted by owner and every partner comes after its owner (`j > i`), so the force
/// and torque of the current owner are held in registers over its run of pairs: loaded when
/// its first pair comes, stored when the next owner's does. Each particle gets its pairs'
/// terms inside the block added one by one in pair order, onto what the earlier pairs (as
/// partner) left; a partner in a later block gets its term written to the pair's cross slot
/// instead ([`PairSums`] adds those). `CROSS = false` is the pass of a system of one block,
/// which has none.
struct BlockSums<'a, const CROSS: bool> {
    first: usize,
    end: usize,
    cross_slot: &'a [u32],
    force: &'a mut [Vector3<f64>],
    torque: &'a mut [Vector3<f64>],
    cross: &'a mut [PartnerTerm],
    cross_base: u32,
    /// The owner (within the block) whose sums are held. Before the first pair the block's
    /// first particle, with the zero sums it has then: it is no pair's partner (`j > i`
    /// within the block), so nothing is added to its place while it is held.
    held: usize,
    held_force: Vector3<f64>,
    held_torque: Vector3<f64>,
}

impl<const CROSS: bool> BlockSums<'_, CROSS> {
    /// Stores the held owner's sums.
    #[inline(always)]
    fn store_held(&mut self) {
        self.force[self.held] = self.held_force;
        self.torque[self.held] = self.held_torque;
    }
}

impl<const CROSS: bool> PairSink for BlockSums<'_, CROSS> {
    #[inline(always)]
    fn take(&mut self, k: usize, i: usize, j: usize, r: &PairResult) {
        debug_assert!(j > i, "the list holds each pair once, partner after owner");
        let i = i - self.first;
        if self.held != i {
            self.store_held();
            self.held = i;
            self.held_force = self.force[i];
            self.held_torque = self.torque[i];
        }
        self.held_force += r.force;
        self.held_torque += r.torque_i;
        if !CROSS || j < self.end {
            let j = j - self.first;
            // One bounds check for both sums (the torques cut to the forces' length).
            let torque = &mut self.torque[..self.force.len()];
            self.force[j] += -r.force;
            torque[j] += r.torque_j;
        } else {
            self.cross[(self.cross_slot[k] - self.cross_base) as usize] = PartnerTerm {
                force: r.force,
                torque_j: r.torque_j,
            };
        }
    }

    #[inline(always)]
    fn finish(&mut self) {
        // A block has particles (`blocks_of`); its first one's place is there to store to.
        if !self.force.is_empty() {
            self.store_held();
        }
    }
}

/// A block's sums that also record the contacts.
struct Recording<'a, 'c> {
    sums: BlockSums<'a, true>,
    contacts: &'c mut Vec<Contact>,
    packed: &'c [PackedGeometry],
}

impl PairSink for Recording<'_, '_> {
    const RECORDS: bool = true;

    #[inline(always)]
    fn finish(&mut self) {
        self.sums.finish();
    }

    #[inline(always)]
    fn take(&mut self, k: usize, i: usize, j: usize, r: &PairResult) {
        self.sums.take(k, i, j, r);
        self.contacts.push(Contact::new(
            i as u32,
            j as u32,
            r.branch,
            &r.contact,
            r.history,
            self.packed[i].half_length(),
            self.packed[j].half_length(),
        ));
    }
}

/// Row `row` of [`PackedGeometry`] of the particles `idx` in lanes: its vector and its fourth
/// value. Each particle's row is one load and the rows are transposed in registers (not stored
/// lane by lane and reloaded, which stalls on store forwarding).
#[inline(always)]
fn gather_row<const W: usize>(packed: &[PackedGeometry], idx: &[usize; W], row: usize) -> (V3<W>, F<W>) {
    transpose_rows(std::array::from_fn(|l| &packed[idx[l]].rows[row]))
}

/// `W` rows of four values in lanes: the first three as a vector, the fourth.
#[inline(always)]
#[allow(unsafe_code)]
fn transpose_rows<const W: usize>(rows: [&[f64; 4]; W]) -> (V3<W>, F<W>) {
    #[cfg(target_arch = "x86_64")]
    if W == LANES_AVX2 {
        // SAFETY: four lanes are the AVX2 path's width, and a `Simulation` takes that path only
        // where its CPU runs AVX2 (`SimdPath::is_available`).
        return unsafe { transpose_rows_avx(rows) };
    }
    transpose_rows_portable(rows)
}

/// [`transpose_rows`] for any width, as the compiler makes of it.
#[inline(always)]
fn transpose_rows_portable<const W: usize>(rows: [&[f64; 4]; W]) -> (V3<W>, F<W>) {
    let r: [[f64; 4]; W] = std::array::from_fn(|l| *rows[l]);
    let column = |c: usize| F(std::array::from_fn(|l| r[l][c]));
    (
        V3 {
            x: column(0),
            y: column(1),
            z: column(2),
        },
        column(3),
    )
}

/// [`transpose_rows`] of four rows by AVX: the halves of rows 0 and 2 (1 and 3) in one
/// register each, then a shuffle per column. `W` must be 4.
#[cfg(target_arch = "x86_64")]
#[inline(always)]
#[allow(unsafe_code)]
unsafe fn transpose_rows_avx<const W: usize>(rows: [&[f64; 4]; W]) -> (V3<W>, F<W>) {
    use std::arch::x86_64::*;
    assert!(W == 4);
    // SAFETY (every block below): the caller runs on a CPU with AVX; the loads read within a
    // row of four, the stores write four values into an array of W = 4.
    let half = |l: usize, h: usize| unsafe { _mm_loadu_pd(rows[l].as_ptr().add(2 * h)) };
    let two = |a: usize, b: usize, h: usize| unsafe { _mm256_insertf128_pd::<1>(_mm256_castpd128_pd256(half(a, h)), half(b, h)) };
    let (lo02, lo13) = (two(0, 2, 0), two(1, 3, 0));
    let (hi02, hi13) = (two(0, 2, 1), two(1, 3, 1));
    let column = |v: __m256d| {
        let mut f = [0.0; W];
        unsafe { _mm256_storeu_pd(f.as_mut_ptr(), v) };
        F(f)
    };
    unsafe {
        (
            V3 {
                x: column(_mm256_unpacklo_pd(lo02, lo13)),
                y: column(_mm256_unpackhi_pd(lo02, lo13)),
                z: column(_mm256_unpacklo_pd(hi02, hi13)),
            },
            column(_mm256_unpackhi_pd(hi02, hi13)),
        )
    }
}

/// [`PackedGeometry::store_lanes`] of four particles: each row's four lanes of x, y, z and
/// the fourth value transposed into the four particles' rows by four unpacks and four
/// 128-bit permutes, each row stored by one 32-byte store (streaming if `stream`: a row is a
/// 32-byte aligned place of a 64-byte aligned copy).
///
/// # Safety
/// The CPU runs AVX; `out` holds `L = 4` copies.
#[cfg(target_arch = "x86_64")]
#[inline(always)]
#[allow(unsafe_code)]
unsafe fn store_packed_avx<const L: usize>(out: &mut [PackedGeometry], columns: &[(V3<L>, F<L>); 4], stream: bool) {
    use std::arch::x86_64::*;
    assert!(L == 4 && out.len() == 4);
    // SAFETY (the block): the caller runs on a CPU with AVX; the loads read the four lanes of
    // a column, each store writes one row of one of the four copies, 32-byte aligned.
    unsafe {
        let lanes = |f: &F<L>| _mm256_loadu_pd(f.0.as_ptr());
        for (r, (v, c)) in columns.iter().enumerate() {
            let (x, y, z, w) = (lanes(&v.x), lanes(&v.y), lanes(&v.z), lanes(c));
            let (xy02, xy13) = (_mm256_unpacklo_pd(x, y), _mm256_unpackhi_pd(x, y));
            let (zw02, zw13) = (_mm256_unpacklo_pd(z, w), _mm256_unpackhi_pd(z, w));
            let rows = [
                _mm256_permute2f128_pd::<0x20>(xy02, zw02),
                _mm256_permute2f128_pd::<0x20>(xy13, zw13),
                _mm256_permute2f128_pd::<0x31>(xy02, zw02),
                _mm256_permute2f128_pd::<0x31>(xy13, zw13),
            ];
            for (g, row) in out.iter_mut().zip(rows) {
                let p = g.rows[r].as_mut_ptr();
                if stream {
                    _mm256_stream_pd(p, row);
                } else {
                    _mm256_storeu_pd(p, row);
                }
            }
        }
    }
}

/// Asks for the cache line of `row` of `g` (a hint: no effect on the results).
#[inline(always)]
fn prefetch(g: &PackedGeometry, row: usize) {
    prefetch_line(g.rows[row].as_ptr());
}

/// Asks for the cache line that holds address `at` into the first-level cache (a hint: no
/// effect on the results; a no-op off x86-64). Any address will do, also one past an array's
/// end: it is not dereferenced.
#[inline(always)]
#[allow(unsafe_code)]
pub(super) fn prefetch_line<T>(at: *const T) {
    #[cfg(target_arch = "x86_64")]
    // SAFETY: a prefetch reads nothing architecturally; SSE is part of x86-64.
    unsafe {
        use std::arch::x86_64::{_MM_HINT_T0, _mm_prefetch};
        _mm_prefetch::<_MM_HINT_T0>(at.cast());
    }
    #[cfg(not(target_arch = "x86_64"))]
    let _ = at;
}

/// Pairs ahead of the pass whose partners' two lines it asks for.
const PREFETCH_AHEAD: usize = 16;
/// The fewest particles for which the passes prefetch: below, the packed copy stays in cache
/// and the prefetches only cost instructions (0.97x at N = 1000, level at 1e4, 1.15x at 4e4,
/// 1.35x at 1e5 on one thread of the 2-core EPYC VM).
const PREFETCH_MIN_PARTICLES: usize = 16 * FORCE_BLOCK;

/// [`pair_pass`] compiled for `path` (which the caller has checked this CPU runs).
#[inline(always)]
#[allow(unsafe_code)]
fn dispatch_pass<const SPHERES: bool, E>(
    path: SimdPath,
    input: &PassInput,
    pairs: PairSlice,
    emit: E,
) where
    E: PairSink,
{
    match path {
        #[cfg(target_arch = "x86_64")]
        SimdPath::Avx512 => {
            // SAFETY: a `Simulation` takes only a path its CPU runs (`SimdPath::is_available`).
            unsafe { pair_pass_avx512::<SPHERES, E>(input, pairs, emit) }
        }
        #[cfg(target_arch = "x86_64")]
        SimdPath::Avx2 => {
            // SAFETY: as above.
            unsafe { pair_pass_avx2::<SPHERES, E>(input, pairs, emit) }
        }
        _ => pair_pass::<LANES_BASELINE, SPHERES, E>(input, pairs, emit),
    }
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
fn pair_pass_avx2<const SPHERES: bool, E>(input: &PassInput, pairs: PairSlice, emit: E)
where
    E: PairSink,
{
    pair_pass::<LANES_AVX2, SPHERES, E>(input, pairs, emit)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f,avx512vl,avx512dq,avx2,fma")]
fn pair_pass_avx512<const SPHERES: bool, E>(input: &PassInput, pairs: PairSlice, emit: E)
where
    E: PairSink,
{
    pair_pass::<LANES_AVX512, SPHERES, E>(input, pairs, emit)
}

/// The pass over a run of pairs: first the indices of the pairs that may touch (those whose
/// wake budget the pass's [`NeighborList::sleep_budget`] has reached, every pair for a NaN
/// budget; the others cannot touch and are left as they are, their histories zero), then
/// those pairs `W` at a time, in pair order: the minimum image and the closest points of the
/// spines (none for spheres), the overlap test, and the contact law, whose result counts for
/// the pairs that overlap (in batches of `W`, two or three batches begun before they are
/// finished: see the loop). `emit` takes each pair `k` (within the run) that touches, in pair
/// order. The pass sets the wake budget of each pair it tests ([`TOUCHING`] for one that
/// overlaps) and clears the history of a pair that no longer touches.
///
/// Once the pairs apart sleep, almost every pair tested touches, so the law runs on the
/// overlap test's lanes directly (one gather of each particle, no scratch between a geometry
/// pass and the law); the pairs that do not touch have their law computed and not used.
#[inline(always)]
fn pair_pass<const W: usize, const SPHERES: bool, E>(input: &PassInput, pairs: PairSlice, emit: E)
where
    E: PairSink,
{
    // A local copy, not the argument's memory: a sink passed by value reaches the compiled
    // instruction-set variant as a pointer to the caller's copy, whose fields (the held owner
    // sums) the loop would then read and write through memory, one pair after the other, and
    // the first of an owner's pairs would load a sum stored piece by piece a moment before
    // (a stall on store forwarding). A local the compiler splits into registers: 1.03-1.12x
    // the N = 1000 rate, the same bits.
    let mut emit = emit;
    let PairSlice {
        owner,
        partner,
        history,
        wake,
        awake,
    } = pairs;
    let PassInput {
        bx,
        packed,
        law,
        prefetch: prefetch_ahead,
        budget,
        skin,
    } = *input;
    // The histories cut to the wake marks' length: one bounds check for both per pair.
    let history = &mut history[..wake.len()];
    let n = awake_pairs::<W>(budget, wake, awake);
    // A short last batch repeats its last pair in the spare lanes (computed, not used): the
    // places after the last pair awake hold it, so that every batch reads `W` places.
    if n > 0 {
        let last = awake[n - 1];
        awake[n..n + W - 1].fill(last);
    }
    let jump = bx.velocity_jump();
    let z = F::splat(0.0);
    // The law's second half of a batch begun (`begin!`) and the taking of its lanes. Written
    // once, expanded in each branch of the loop below (a closure is not always inlined).
    macro_rules! finish {
        ($held:expr) => {{
            let HeldBatch {
                m,
                ka,
                ia,
                ja,
                overlaps,
                next,
                branch: d,
                geometry,
            } = $held;
            let mut xi = V3::zeros();
            let out: LawLanes<W> = contact_forces_lanes::<W>(&geometry, law, &mut xi);
            // The fields every sink reads (by a variable lane index: in memory, each on its own).
            let (force, torque_i, torque_j) = (out.force, out.torque_i, out.torque_j);
            let touching = out.geometry.touching.bits();
            for l in 0..m {
                let k = ka[l];
                if overlaps >> l & 1 != 0 {
                    // The law's history: zero if its own test finds the pair apart.
                    history[k] = xi.at(l);
                    wake[k] = TOUCHING;
                    if touching >> l & 1 != 0 {
                        emit.take(
                            k,
                            ia[l],
                            ja[l],
                            &PairResult {
                                force: force.at(l),
                                torque_i: torque_i.at(l),
                                torque_j: torque_j.at(l),
                                branch: if E::RECORDS { d.at(l) } else { Vector3::zeros() },
                                contact: if E::RECORDS { out.contact(l) } else { ContactForce::default() },
                                history: xi.at(l),
                            },
                        );
                    }
                } else {
                    // A contact ends rarely: a branch that is almost never taken.
                    if wake[k] < 0.0 {
                        history[k] = Vector3::zeros();
                    }
                    wake[k] = next.at(l) as f32;
                }
            }
        }};
    }
    // The batch of the pairs awake from place `$start`: gathered, its minimum images, closest
    // points and overlap test, and the law's first half ([`HeldBatch`]).
    macro_rules! begin {
        ($start:expr) => {{
            let start = $start;
            let m = W.min(n - start);
            if prefetch_ahead && start + PREFETCH_AHEAD + W <= n {
                for l in 0..W {
                    let j = &packed[partner[awake[start + PREFETCH_AHEAD + l] as usize] as usize];
                    prefetch(j, ROW_POSITION);
                    prefetch(j, ROW_VELOCITY);
                }
            }
            let batch: &[u32; W] = awake[start..start + W].try_into().expect("W places");
            let ka: [usize; W] = std::array::from_fn(|l| batch[l] as usize);
            let ia: [usize; W] = std::array::from_fn(|l| owner[ka[l]] as usize);
            let ja: [usize; W] = std::array::from_fn(|l| partner[ka[l]] as usize);
            let (r_i, rad_i) = gather_row(packed, &ia, ROW_POSITION);
            let (r_j, rad_j) = gather_row(packed, &ja, ROW_POSITION);
            let mut d = r_i - r_j;
            let reach = rad_i + rad_j;
            let (u_i, u_j, h_i, h_j) = if SPHERES {
                (V3::zeros(), V3::zeros(), z, z)
            } else {
                let (u_i, h_i) = gather_row(packed, &ia, ROW_AXIS);
                let (u_j, h_j) = gather_row(packed, &ja, ROW_AXIS);
                (u_i, u_j, h_i, h_j)
            };
            let shift = bx.minimum_image_lanes::<W>(&mut d);
            let (s, t) = if SPHERES {
                (z, z)
            } else {
                closest_points_segment_segment_lanes::<W>(&d, &u_i, h_i, &u_j, h_j)
            };
            // The overlap test on the law's own separation (for spheres the branch vector
            // itself), so that the law's distance is this one, not computed again.
            let sep = closest_separation::<W, SPHERES>(&d, &u_i, h_i, s, &u_j, h_j, t).1;
            let sep2 = sep.dot(&sep);
            let overlaps = sep2.lt(reach * reach);
            let next = wake_at(budget, skin, sep2.sqrt(), reach);
            let (v_i, _) = gather_row(packed, &ia, ROW_VELOCITY);
            let (v_j, _) = gather_row(packed, &ja, ROW_VELOCITY);
            let mut dv = v_i - v_j;
            // The velocity of j's image: the Lees-Edwards jump along x.
            dv.x = dv.x - shift * jump;
            let p = PairLanes::<W> {
                branch: d,
                dv,
                u_i,
                u_j,
                h_i,
                h_j,
                rad_i,
                rad_j,
                w_i: gather_row(packed, &ia, ROW_SPIN).0,
                w_j: gather_row(packed, &ja, ROW_SPIN).0,
                s,
                t,
            };
            let xi = V3 {
                x: F(std::array::from_fn(|l| history[ka[l]].x)),
                y: F(std::array::from_fn(|l| history[ka[l]].y)),
                z: F(std::array::from_fn(|l| history[ka[l]].z)),
            };
            let geometry = contact_geometry_lanes::<W, SPHERES>(&p, law, &xi);
            HeldBatch {
                m,
                ka,
                ia,
                ja,
                overlaps: overlaps.bits(),
                next,
                branch: d,
                geometry,
            }
        }};
    }
    let mut start = 0;
    // Several batches at a time: their first halves, then their second halves, so that one
    // batch's chain of roots and divisions overlaps the others' (the law of one batch is one
    // long chain, longer than the processor looks ahead through). The batches still finish,
    // and their pairs are taken, in pair order: the same bits as one batch at a time. Three
    // batches for spheres, two for spherocylinders (whose first half, with the closest
    // points, is longer and keeps more values: three were 0.96x there). With the law cut
    // after the spring's rotation (a root and a division in each half): 1.07-1.12x the rate
    // at AR = 1 and 2, 1.0-1.1x at AR = 0 and a further 1.0-1.08x with three (N = 1000,
    // AVX2, concurrent pairs on the 2-core EPYC VM), the first batches' values kept on the
    // stack meanwhile. The last batches one at a time.
    if SPHERES {
        while start + 3 * W <= n {
            let first = begin!(start);
            let second = begin!(start + W);
            let third = begin!(start + 2 * W);
            start += 3 * W;
            finish!(first);
            finish!(second);
            finish!(third);
        }
    } else {
        while start + 2 * W <= n {
            let first = begin!(start);
            let second = begin!(start + W);
            start += 2 * W;
            finish!(first);
            finish!(second);
        }
    }
    while start < n {
        let one = begin!(start);
        start += one.m;
        finish!(one);
    }
    emit.finish();
}

/// Writes to the front of `awake` the indices of the pairs of `wake` (their wake marks) that
/// the budget `budget` has reached (those not [`asleep`]; every pair for a NaN budget), in
/// order, and gives their count. `awake` is at least as long as `wake`. The passes of four
/// lanes and more take four marks at a time ([`awake_pairs_avx2`]), the baseline one at a
/// time; the same indices either way.
#[inline(always)]
#[allow(unsafe_code)]
fn awake_pairs<const W: usize>(budget: f64, wake: &[f32], awake: &mut [u32]) -> usize {
    assert!(awake.len() >= wake.len(), "room for every pair");
    #[cfg(target_arch = "x86_64")]
    if W >= LANES_AVX2 {
        // SAFETY: the AVX2 and AVX-512 paths (four lanes and more) run only where the CPU has
        // AVX2 (`SimdPath::is_available`); `awake` is as long as `wake`.
        return unsafe { awake_pairs_avx2(budget, wake, awake) };
    }
    awake_pairs_from(budget, wake, awake, 0, 0)
}

/// [`awake_pairs`] from pair `k0` on, `n0` pairs found awake before it, one pair at a time
/// (no branch per pair: each index is written, and the count moves past it if awake).
#[inline(always)]
fn awake_pairs_from(budget: f64, wake: &[f32], awake: &mut [u32], k0: usize, n0: usize) -> usize {
    let mut n = n0;
    for (k, &w) in wake.iter().enumerate().skip(k0) {
        awake[n] = k as u32;
        n += !asleep(budget, w) as usize;
    }
    n
}

/// For each set of four marks awake (a four-bit mask, lane `l` at bit `l`), the lanes set,
/// packed to the front (the rest zero).
#[cfg(target_arch = "x86_64")]
const LEFT_PACK: [[u32; 4]; 16] = {
    let mut table = [[0u32; 4]; 16];
    let mut mask = 0;
    while mask < 16 {
        let (mut lane, mut n) = (0, 0);
        while lane < 4 {
            if mask & (1 << lane) != 0 {
                table[mask][n] = lane as u32;
                n += 1;
            }
            lane += 1;
        }
        mask += 1;
    }
    table
};

/// The number of bits set in each four-bit mask `m`, four bits a mask: `(POP4 >> 4 m) & 15`.
#[cfg(target_arch = "x86_64")]
const POP4: u64 = 0x4332_3221_3221_2110;

/// [`awake_pairs`] by AVX2, four marks at a time: the marks widened to f64 (exactly) and
/// compared with the budget as [`asleep`] does (`budget < wake` asleep, a NaN on either side
/// awake), the lanes awake packed to the front by [`LEFT_PACK`] and stored as four indices at
/// the count, which then moves on by the number awake. The store of four at count `n` writes
/// within `awake`: `n` is at most the index of the first of the four marks, which lie inside
/// `wake`.
///
/// # Safety
/// The CPU runs AVX2, and `awake.len() >= wake.len()`.
#[cfg(target_arch = "x86_64")]
#[inline(always)]
#[allow(unsafe_code)]
unsafe fn awake_pairs_avx2(budget: f64, wake: &[f32], awake: &mut [u32]) -> usize {
    use std::arch::x86_64::*;
    let quads = wake.len() / 4;
    let mut n = 0;
    // SAFETY: the caller runs on a CPU with AVX2; the load reads the marks 4q..4q + 4 of
    // `wake`, the table row is four values, and the store writes awake[n..n + 4] with
    // n <= 4q and 4q + 4 <= wake.len() <= awake.len().
    unsafe {
        let b = _mm256_set1_pd(budget);
        for q in 0..quads {
            let w = _mm256_cvtps_pd(_mm_loadu_ps(wake.as_ptr().add(4 * q)));
            let mask = _mm256_movemask_pd(_mm256_cmp_pd::<_CMP_NLT_UQ>(b, w)) as usize & 15;
            let lanes = _mm_loadu_si128(LEFT_PACK[mask].as_ptr().cast());
            let idx = _mm_add_epi32(lanes, _mm_set1_epi32((4 * q) as i32));
            _mm_storeu_si128(awake.as_mut_ptr().add(n).cast(), idx);
            n += ((POP4 >> (4 * mask)) & 15) as usize;
        }
    }
    awake_pairs_from(budget, wake, awake, 4 * quads, n)
}

/// The [`NeighborList::wake`] of a pair found apart with spine distance `distance` and reach
/// `reach` (the sum of the radii) when the budget is `budget`: `budget + min(gap, skin)`,
/// less `1e-9` and a relative `1e-6` for the rounding of the distances, the budget and the
/// single precision (a value that is not above the exact one). At most 0 (tested next
/// time) for a gap under `1e-9`, 0 for a NaN budget (never negative: that marks a pair that
/// touches, [`TOUCHING`]).
#[inline(always)]
fn wake_at<const W: usize>(budget: f64, skin: f64, distance: F<W>, reach: F<W>) -> F<W> {
    let gap = (distance - reach).min(F::splat(skin));
    ((F::splat(budget) + gap - F::splat(1e-9)) * F::splat(1.0 - 1e-6)).max(F::splat(0.0))
}


#[cfg(test)]
mod tests {
    use super::*;
    use crate::protocol::{PrepareParams, prepare_random, replicate};

    /// A listed pair that does not touch has a zero history after every step, though the pass
    /// only clears the history of a pair that has just stopped touching: checked against an
    /// independent distance test over a sheared frictional run with openings, closings and
    /// list builds.
    #[test]
    fn a_listed_pair_apart_has_no_history_after_any_step() {
        use crate::geometry::distance_segment_segment_rel;
        let (state, bx) = prepare_random(&PrepareParams {
            n: 300,
            aspect_ratio: 1.0,
            phi: 0.55,
            seed: 5,
            ..Default::default()
        })
        .unwrap();
        let params = SimParams {
            mu: 1.0,
            shear_rate: 2e-2,
            ..SimParams::default()
        };
        let mut sim = Simulation::with_box(state, bx, params).unwrap();
        sim.add_shear_profile();
        let b0 = sim.neighbors.builds();
        let (mut apart, mut opened) = (0usize, 0usize);
        let mut springs_before: Vec<(u32, u32)> = Vec::new();
        for _ in 0..400 {
            sim.step().unwrap();
            let (s, nl) = (&sim.state, &sim.neighbors);
            let mut springs = Vec::new();
            for k in 0..nl.owner.len() {
                let (i, j) = (nl.owner[k] as usize, nl.partner[k] as usize);
                let (d, _) = sim.domain.minimum_image(&(s.position[i] - s.position[j]));
                let dist = distance_segment_segment_rel(&d, &s.axis[i], 0.5 * s.length[i], &s.axis[j], 0.5 * s.length[j]);
                let reach = 0.5 * (s.diameter[i] + s.diameter[j]);
                let xi = nl.history[k];
                if xi != Vector3::zeros() {
                    springs.push((i as u32, j as u32));
                }
                if dist > reach * (1.0 + 1e-9) {
                    apart += 1;
                    assert_eq!(xi, Vector3::zeros(), "pair ({i}, {j}) is apart by {} but keeps a spring", dist - reach);
                    opened += springs_before.binary_search(&(i as u32, j as u32)).is_ok() as usize;
                }
            }
            springs_before = springs;
        }
        assert!(sim.neighbors.builds() > b0 + 2, "too few list builds to test them");
        assert!(apart > 0 && opened > 20, "too few contacts opened ({opened}) to test the clearing");
    }

    /// The blocks are the fewest of at most `FORCE_BLOCK` particles, of one size but the last,
    /// which is short by less than one particle per block; one block up to `FORCE_BLOCK`.
    #[test]
    fn blocks_are_the_fewest_of_nearly_one_size() {
        for n in (1..5000).chain([9999, 10_000, 10_001, 100_000, 1_000_000]) {
            let b = block_size(n);
            let blocks = n.div_ceil(b);
            assert!(b <= FORCE_BLOCK, "n {n}: blocks of {b}");
            assert_eq!(blocks, n.div_ceil(FORCE_BLOCK), "n {n}: {blocks} blocks of {b}");
            let last = n - (blocks - 1) * b;
            assert!(last >= 1 && b - last < blocks, "n {n}: blocks of {b}, the last of {last}");
        }
        assert_eq!(block_size(1000), 1000);
        assert_eq!(block_size(10_000), 1000);
    }

    /// Every bit of a simulation's evolving state.
    fn state_bits(sim: &Simulation) -> Vec<u64> {
        let s = &sim.state;
        let mut out = Vec::new();
        for v in [&s.position, &s.velocity, &s.angular_momentum, &s.force, &s.torque] {
            out.extend(v.iter().flat_map(|x| x.iter().map(|c| c.to_bits())));
        }
        out.extend(s.orientation.iter().flat_map(|q| q.coords.iter().map(|c| c.to_bits())));
        out.extend(sim.neighbors.history.iter().flat_map(|x| x.iter().map(|c| c.to_bits())));
        out
    }

    /// A dense frictional system of `300 * copies` particles at `aspect_ratio`, sheared fast.
    fn sheared(aspect_ratio: f64, copies: [usize; 3]) -> Simulation {
        let (state, bx) = prepare_random(&PrepareParams {
            n: 300,
            aspect_ratio,
            phi: 0.55,
            seed: 7,
            ..Default::default()
        })
        .unwrap();
        let (state, bx) = replicate(&state, &bx, copies).unwrap();
        let params = SimParams {
            mu: 1.0,
            shear_rate: 2e-2,
            ..SimParams::default()
        };
        let mut sim = Simulation::with_box(state, bx, params).unwrap();
        sim.add_shear_profile();
        sim
    }

    /// Steps of shear, of a compression (box scaling in the drift, with its slack), at a
    /// larger time step, and recording ones.
    fn protocol(sim: &mut Simulation, mut check: impl FnMut(&Simulation)) {
        for k in 0..300 {
            if k % 100 == 50 {
                sim.step_recording().unwrap();
            } else {
                sim.step().unwrap();
            }
            check(sim);
        }
        for _ in 0..60 {
            sim.scale_box(0.9995).unwrap();
            sim.step().unwrap();
            check(sim);
        }
        sim.set_time_step(2.0 * sim.params.dt).unwrap();
        sim.run(50).unwrap();
        check(sim);
        for _ in 0..100 {
            sim.step().unwrap();
            check(sim);
        }
    }

    /// The invariant that lets a pair sleep: after every step, each listed pair whose wake
    /// budget is above the list's budget is apart, by at least the difference (its gap now
    /// cannot have shrunk by more than the budget grew since it was tested), by an independent
    /// scalar distance test; and most pairs apart do sleep.
    #[test]
    fn a_sleeping_pair_is_apart_by_at_least_its_remaining_budget() {
        use crate::geometry::distance_segment_segment_rel;
        for ar in [0.0, 1.0] {
            let mut sim = sheared(ar, [1, 1, 1]);
            let b0 = sim.neighbors.builds();
            let (mut asleep, mut apart) = (0usize, 0usize);
            protocol(&mut sim, |sim| {
                let (s, nl) = (&sim.state, &sim.neighbors);
                let budget = nl.sleep_budget(&sim.domain);
                for k in 0..nl.owner.len() {
                    let (i, j) = (nl.owner[k] as usize, nl.partner[k] as usize);
                    let (d, _) = sim.domain.minimum_image(&(s.position[i] - s.position[j]));
                    let dist =
                        distance_segment_segment_rel(&d, &s.axis[i], 0.5 * s.length[i], &s.axis[j], 0.5 * s.length[j]);
                    let gap = dist - 0.5 * (s.diameter[i] + s.diameter[j]);
                    let left = f64::from(nl.wake[k]) - budget;
                    apart += (gap > 0.0) as usize;
                    if left > 0.0 {
                        asleep += 1;
                        assert!(gap >= left, "AR {ar}: pair ({i}, {j}) sleeps for {left:e} more but is apart by {gap:e}");
                    }
                }
            });
            assert!(sim.neighbors.builds() > b0 + 2, "AR {ar}: too few list builds to test them");
            assert!(asleep > apart / 2, "AR {ar}: {asleep} of {apart} pairs apart slept");
        }
        // Rods that only spin (no shear, no velocity at first): their spine ends sweep the
        // gaps, which only the rotation's part of the travel accounts for.
        let (mut state, bx) = prepare_random(&PrepareParams {
            n: 200,
            aspect_ratio: 2.0,
            phi: 0.3,
            seed: 2,
            ..Default::default()
        })
        .unwrap();
        for (k, (v, j)) in state.velocity.iter_mut().zip(&mut state.angular_momentum).enumerate() {
            *v = Vector3::zeros();
            let a = k as f64;
            *j = Vector3::new(a.sin(), (1.7 * a).cos(), (2.3 * a).sin()) * 0.5;
        }
        let params = SimParams {
            mu: 0.0,
            shear_rate: 0.0,
            ..SimParams::default()
        };
        let mut sim = Simulation::with_box(state, bx, params).unwrap();
        let mut asleep = 0usize;
        for _ in 0..300 {
            sim.step().unwrap();
            let (s, nl) = (&sim.state, &sim.neighbors);
            let budget = nl.sleep_budget(&sim.domain);
            for k in 0..nl.owner.len() {
                let (i, j) = (nl.owner[k] as usize, nl.partner[k] as usize);
                let (d, _) = sim.domain.minimum_image(&(s.position[i] - s.position[j]));
                let dist = distance_segment_segment_rel(&d, &s.axis[i], 0.5 * s.length[i], &s.axis[j], 0.5 * s.length[j]);
                let gap = dist - 0.5 * (s.diameter[i] + s.diameter[j]);
                let left = f64::from(nl.wake[k]) - budget;
                if left > 0.0 {
                    asleep += 1;
                    assert!(gap >= left, "spinning: pair ({i}, {j}) sleeps for {left:e} more but is apart by {gap:e}");
                }
            }
        }
        assert!(asleep > 0 && sim.neighbors.builds() > 2, "spinning: {asleep} sleeping pairs");
    }

    /// Leaving out the sleeping pairs changes no bit of a trajectory, on every instruction-set
    /// path, serial and on two threads (spheres and spherocylinders).
    #[test]
    fn sleeping_pairs_give_the_bits_of_testing_every_pair() {
        for ar in [0.0, 1.0] {
            for (copies, threads) in [([1, 1, 1], 1), ([2, 2, 1], 2)] {
                let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
                pool.install(|| {
                    for path in SimdPath::available() {
                        let mut start = sheared(ar, copies);
                        start.set_simd_path(path).unwrap();
                        let mut awake = start.clone();
                        awake.sleep = false;
                        protocol(&mut start, |_| {});
                        protocol(&mut awake, |_| {});
                        assert!(
                            state_bits(&start) == state_bits(&awake),
                            "AR {ar}, {copies:?}, {threads} threads, {path:?}"
                        );
                    }
                });
            }
        }
    }

    /// The AVX transposition of four rows puts every value in the lane and column the portable
    /// one does, for each row and for repeated indices (a short batch repeats its last pair).
    #[test]
    fn awake_pairs_by_four_equal_those_one_at_a_time() {
        use rand::{Rng, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
        for len in 0..40 {
            let wake: Vec<f32> = (0..len)
                .map(|_| match rng.random_range(0..4) {
                    0 => TOUCHING,
                    1 => 0.0,
                    _ => rng.random_range(0.0..0.2f32),
                })
                .collect();
            let first = f64::from(wake.first().copied().unwrap_or(0.0));
            for budget in [f64::NAN, 0.0, 0.05, 0.1, 1.0, first] {
                let expect: Vec<u32> = (0..len as u32).filter(|&k| !asleep(budget, wake[k as usize])).collect();
                for path in SimdPath::available() {
                    let mut awake = vec![u32::MAX; len];
                    let n = match path {
                        SimdPath::Baseline => awake_pairs::<LANES_BASELINE>(budget, &wake, &mut awake),
                        SimdPath::Avx2 => awake_pairs::<LANES_AVX2>(budget, &wake, &mut awake),
                        SimdPath::Avx512 => awake_pairs::<LANES_AVX512>(budget, &wake, &mut awake),
                    };
                    assert_eq!(&awake[..n], &expect[..], "{path}: {len} marks, budget {budget}");
                }
            }
        }
    }

    /// Four copies packed from lanes (by AVX on the AVX2 path, plain and streaming stores)
    /// are the copies of `PackedGeometry::of`, row by row and bit by bit; so are two.
    #[test]
    fn copies_packed_from_lanes_are_those_packed_one_at_a_time() {
        let v = |i: usize, k: usize| Vector3::new((100 * i + 10 * k) as f64 + 0.25, -(i as f64) - 0.5 * k as f64, 1e-3 * (i * k) as f64);
        let (length, diameter) = (|i: usize| 0.3 * i as f64, |i: usize| 1.0 + 0.4 * i as f64);
        let want: Vec<PackedGeometry> = (0..4).map(|i| PackedGeometry::of(&v(i, 0), &v(i, 1), length(i), diameter(i), &v(i, 2), &v(i, 3))).collect();
        fn lanes<const L: usize>(f: impl Fn(usize) -> Vector3<f64>) -> V3<L> {
            let mut out = V3::zeros();
            for l in 0..L {
                out.set(l, &f(l));
            }
            out
        }
        fn check<const L: usize>(want: &[PackedGeometry], columns: &[(V3<L>, F<L>); 4]) {
            for stream in [false, true] {
                let mut got = vec![PackedGeometry::default(); L];
                PackedGeometry::store_lanes(&mut got, columns, stream);
                stream_fence();
                for l in 0..L {
                    for r in 0..4 {
                        let bits = |g: &PackedGeometry| g.rows[r].map(f64::to_bits);
                        assert_eq!(bits(&got[l]), bits(&want[l]), "{L} lanes, lane {l}, row {r}, stream {stream}");
                    }
                }
            }
        }
        fn columns<const L: usize>(
            v: impl Fn(usize, usize) -> Vector3<f64>,
            length: impl Fn(usize) -> f64,
            diameter: impl Fn(usize) -> f64,
        ) -> [(V3<L>, F<L>); 4] {
            PackedGeometry::columns::<L>(
                &lanes(|l| v(l, 0)),
                &lanes(|l| v(l, 1)),
                F(std::array::from_fn(length)),
                F(std::array::from_fn(diameter)),
                &lanes(|l| v(l, 2)),
                &lanes(|l| v(l, 3)),
            )
        }
        #[cfg(target_arch = "x86_64")]
        if std::is_x86_feature_detected!("avx2") {
            check::<4>(&want, &columns::<4>(v, length, diameter));
        }
        check::<2>(&want[..2], &columns::<2>(v, length, diameter));
        // A sphere's copy: its axis row zero, its radius beside the position and velocity.
        let sphere = PackedGeometry::of(&v(1, 0), &Vector3::zeros(), 0.0, 1.4, &v(1, 2), &v(1, 3));
        assert_eq!(sphere.rows[ROW_AXIS], [0.0; 4]);
        assert_eq!(sphere.rows[ROW_POSITION], [v(1, 0).x, v(1, 0).y, v(1, 0).z, 0.7]);
        assert_eq!((sphere.rows[ROW_VELOCITY][3], sphere.rows[ROW_SPIN][3]), (0.7, 0.0));
    }

    #[cfg(target_arch = "x86_64")]
    #[test]
    #[allow(unsafe_code)]
    fn avx_row_gather_equals_the_portable_one() {
        if !std::is_x86_feature_detected!("avx2") {
            return;
        }
        let packed: Vec<PackedGeometry> = (0..9)
            .map(|i| {
                let v = |k: usize| Vector3::new((100 * i + 10 * k) as f64 + 0.25, -(i as f64) - 0.5 * k as f64, 1e-3 * (i * k) as f64);
                PackedGeometry::of(&v(0), &v(1), 0.1 * i as f64, 1.0 + i as f64, &v(2), &v(3))
            })
            .collect();
        for idx in [[0, 1, 2, 3], [8, 3, 5, 1], [4, 4, 4, 4], [2, 7, 7, 7]] {
            for row in [ROW_POSITION, ROW_AXIS, ROW_VELOCITY, ROW_SPIN] {
                // SAFETY: the CPU runs AVX2 (checked above).
                let rows: [&[f64; 4]; 4] = std::array::from_fn(|l| &packed[idx[l]].rows[row]);
                let (v, f) = unsafe { transpose_rows_avx(rows) };
                let (pv, pf) = transpose_rows_portable(rows);
                for l in 0..4 {
                    assert_eq!(v.at(l), pv.at(l), "row {row}, lane {l} of {idx:?}");
                    assert_eq!(f.at(l), pf.at(l), "row {row}, lane {l} of {idx:?}");
                    let r = packed[idx[l]].rows[row];
                    assert_eq!((v.at(l), f.at(l)), (Vector3::new(r[0], r[1], r[2]), r[3]));
                }
            }
        }
    }

    /// A recorded step of a sheared frictional system of several blocks: each particle's force
    /// and torque (its block's sum plus its cross pairs') equal a plain sum over the recorded
    /// contacts, and the blocks do have cross pairs.
    #[test]
    fn block_and_cross_sums_equal_the_sum_over_the_contacts() {
        for ar in [0.0, 1.0] {
            let (state, bx) = prepare_random(&PrepareParams {
                n: 400,
                aspect_ratio: ar,
                phi: 0.58,
                seed: 2,
                ..Default::default()
            })
            .unwrap();
            let (state, bx) = replicate(&state, &bx, [2, 2, 2]).unwrap();
            let params = SimParams {
                mu: 1.0,
                shear_rate: 1e-2,
                ..SimParams::default()
            };
            let mut sim = Simulation::with_box(state, bx, params).unwrap();
            sim.add_shear_profile();
            sim.run(300).unwrap();
            let n = sim.particle_count();
            assert!(n > 2 * FORCE_BLOCK);
            assert!(sim.neighbors.cross_count() > 0, "no cross pairs: the test misses them");
            let state = sim.state().into_owned();
            let mut f = vec![Vector3::zeros(); n];
            let mut t = vec![Vector3::zeros(); n];
            for c in sim.contacts().unwrap() {
                let fi = c.force();
                let (i, j) = (c.i as usize, c.j as usize);
                f[i] += fi;
                f[j] -= fi;
                t[i] += c.torque_i();
                t[j] += c.torque_j();
            }
            let scale = f.iter().map(|x| x.norm()).fold(0.0, f64::max);
            assert!(scale > 0.0);
            for p in 0..n {
                assert!((state.force[p] - f[p]).norm() <= 1e-12 * scale, "AR {ar}, force on {p}");
                assert!((state.torque[p] - t[p]).norm() <= 1e-12 * scale * 3.0, "AR {ar}, torque on {p}");
            }
        }
    }
}
