//! The force passes: the packed geometry, the closest points of every listed pair, the contact
//! law and the per-particle sums, serial or on the rayon pool, on the simulation's
//! instruction-set path ([`crate::simd`]); the same bits every way.

use super::*;
use crate::contact::{ContactForce, LawLanes, PairLanes, contact_law_lanes};
use crate::lanes::{F, V3};
use crate::simd::{LANES_AVX2, LANES_AVX512, LANES_BASELINE, SimdPath};

/// What the force passes need of one particle: the geometry pass reads the first cache line,
/// the contact law both.
#[derive(Debug, Clone, Copy, Default)]
#[repr(C, align(64))]
pub(super) struct PackedGeometry {
    position: Vector3<f64>,
    axis: Vector3<f64>,
    half_length: f64,
    radius: f64,
    velocity: Vector3<f64>,
    angular_velocity: Vector3<f64>,
}

impl PackedGeometry {
    /// Sets this copy to the particle at `position` with spine `axis`, spine `length`,
    /// `diameter`, `velocity` and `angular_velocity`, field by field (a whole value built on
    /// the stack and copied over stalls on store forwarding).
    #[inline(always)]
    pub(super) fn set(
        &mut self,
        position: &Vector3<f64>,
        axis: &Vector3<f64>,
        length: f64,
        diameter: f64,
        velocity: &Vector3<f64>,
        angular_velocity: &Vector3<f64>,
    ) {
        self.position = *position;
        self.axis = *axis;
        self.half_length = 0.5 * length;
        self.radius = 0.5 * diameter;
        self.velocity = *velocity;
        self.angular_velocity = *angular_velocity;
    }
}

/// Result of the parallel force pass for one touching pair, summed per particle afterwards.
/// What the partner's sum reads (at random) is the first 48 bytes; the owner's reads are in
/// pair order.
#[derive(Debug, Clone, Copy, Default)]
pub(super) struct PairOutput {
    force: Vector3<f64>,
    torque_j: Vector3<f64>,
    torque_i: Vector3<f64>,
}

impl Simulation {
    /// Whether this step's passes run on the rayon pool.
    #[inline]
    pub(super) fn parallel(&self) -> bool {
        self.state.len() >= PARALLEL_MIN_PARTICLES && rayon::current_num_threads() > 1
    }

    /// The forces and torques of the current state (packing it first unless this step's drift
    /// did), recording the contacts if asked.
    pub(super) fn compute_forces(&mut self, record: bool) {
        if !self.packed_fresh {
            pack_particles(&mut self.packed, &self.state);
        }
        self.packed_fresh = false;
        if record || !self.parallel() {
            self.forces_serial(record);
            if record {
                self.contacts_to_user_order();
            }
        } else {
            self.forces_parallel();
        }
    }

    fn forces_serial(&mut self, record: bool) {
        if self.spheres {
            self.forces_serial_for::<true>(record)
        } else {
            self.forces_serial_for::<false>(record)
        }
    }

    /// The two passes over the whole list, on this thread, summing each touching pair's force
    /// and torques into its particles in pair order (and recording the contacts if asked).
    fn forces_serial_for<const SPHERES: bool>(&mut self, record: bool) {
        let s = &mut self.state;
        let nl = &mut self.neighbors;
        let npairs = nl.owner.len();
        self.touching.resize(npairs, 0);
        if !SPHERES {
            self.touching_params.resize(npairs, (0.0, 0.0));
        }
        s.force.iter_mut().for_each(|f| *f = Vector3::zeros());
        s.torque.iter_mut().for_each(|t| *t = Vector3::zeros());
        self.sums_pending = false;
        if record {
            self.contacts.clear();
        }
        let input = PassInput {
            bx: &self.domain,
            packed: &self.packed,
            law: &self.law,
        };
        let (owner, partner) = (&nl.owner, &nl.partner);
        let (force, torque, contacts) = (&mut s.force, &mut s.torque, &mut self.contacts);
        let pairs = PairSlice {
            owner,
            partner,
            history: &mut nl.history,
            touching: &mut self.touching,
            params: &mut self.touching_params,
        };
        let sums = SerialSums::new(owner, partner, force, torque, contacts, &self.packed);
        if record {
            dispatch_pass::<SPHERES, _>(self.simd, &input, pairs, Recording(sums));
        } else {
            dispatch_pass::<SPHERES, _>(self.simd, &input, pairs, sums);
        }
    }

    fn forces_parallel(&mut self) {
        if self.spheres {
            self.forces_parallel_for::<true>()
        } else {
            self.forces_parallel_for::<false>()
        }
    }

    /// Pairs in chunks of a fixed size (whatever the thread count), each chunk run as the
    /// serial two passes but keeping the outputs of its touching pairs; each particle sums its
    /// pairs' outputs in pair order afterwards ([`PairSums`], in the kick's pass over the
    /// particles), as the serial pass does. A pair that does not touch points at the chunk's
    /// zero output (slot 0), so the sum has no branch: adding +0 leaves every sum's bits as
    /// they are (a sum that starts at +0 is never -0).
    fn forces_parallel_for<const SPHERES: bool>(&mut self) {
        const CHUNK: usize = PAIR_CHUNK;
        const NO_OUTPUT: u32 = 0;
        self.neighbors.ensure_incidence(self.state.len());
        let nl = &mut self.neighbors;
        let input = PassInput {
            bx: &self.domain,
            packed: &self.packed,
            law: &self.law,
        };
        let simd = self.simd;
        let npairs = nl.owner.len();
        self.chunk_output
            .resize_with(npairs.div_ceil(CHUNK), Vec::new);
        self.pair_slot.resize(npairs, NO_OUTPUT);
        self.touching.resize(npairs, 0);
        self.touching_params.resize(npairs, (0.0, 0.0));
        (
            nl.owner.par_chunks(CHUNK),
            nl.partner.par_chunks(CHUNK),
            nl.history.par_chunks_mut(CHUNK),
            self.chunk_output.par_iter_mut(),
            self.pair_slot.par_chunks_mut(CHUNK),
            self.touching.par_chunks_mut(CHUNK),
            self.touching_params.par_chunks_mut(CHUNK),
        )
            .into_par_iter()
            .for_each(|(owner, partner, history, out, slot, touching, params)| {
                slot.iter_mut().for_each(|x| *x = NO_OUTPUT);
                out.clear();
                out.push(PairOutput::default());
                let pairs = PairSlice {
                    owner,
                    partner,
                    history,
                    touching,
                    params,
                };
                dispatch_pass::<SPHERES, _>(simd, &input, pairs, ChunkOutputs { slot, out });
            });
        self.sums_pending = true;
    }
}

/// Pairs per chunk of the parallel pass (whatever the thread count).
const PAIR_CHUNK: usize = 2048;

/// The outputs of a parallel pass's touching pairs, with each particle's incidence lists: what
/// it takes to sum the force and torque on a particle in pair order, as the serial pass does.
#[derive(Clone, Copy)]
pub(super) struct PairSums<'a> {
    out: &'a [Vec<PairOutput>],
    slot: &'a [u32],
    run_start: &'a [u32],
    partner_start: &'a [u32],
    partner_pairs: &'a [u32],
}

impl<'a> PairSums<'a> {
    /// The sums of the outputs `out` (per chunk) at `slot` (per pair) over the incidence lists
    /// of [`NeighborList::ensure_incidence`]: `run_start`, `partner_start`, `partner_pairs`.
    pub(super) fn new(
        out: &'a [Vec<PairOutput>],
        slot: &'a [u32],
        run_start: &'a [u32],
        partner_start: &'a [u32],
        partner_pairs: &'a [u32],
    ) -> Self {
        PairSums {
            out,
            slot,
            run_start,
            partner_start,
            partner_pairs,
        }
    }

    #[inline(always)]
    fn output(&self, k: usize) -> &PairOutput {
        &self.out[k / PAIR_CHUNK][self.slot[k] as usize]
    }

    /// The force and the torque on particle `p`, in pair order: first the pairs it is the
    /// partner of (their owners come first in the list), then its own run. A pair that does
    /// not touch points at its chunk's zero output, so neither loop has a branch on it.
    #[inline(always)]
    pub(super) fn of(&self, p: usize) -> (Vector3<f64>, Vector3<f64>) {
        let nl = self;
        let mut fs = Vector3::zeros();
        let mut ts = Vector3::zeros();
        let partners = nl.partner_start[p] as usize..nl.partner_start[p + 1] as usize;
        for &k in &nl.partner_pairs[partners] {
            let o = self.output(k as usize);
            fs += -o.force;
            ts += o.torque_j;
        }
        for k in nl.run_start[p] as usize..nl.run_start[p + 1] as usize {
            let o = self.output(k);
            fs += o.force;
            ts += o.torque_i;
        }
        (fs, ts)
    }
}

/// Packs every particle of `state` for the force passes (the drift packs as it goes; this is
/// for a state changed since, or never drifted).
fn pack_particles(packed: &mut Vec<PackedGeometry>, state: &ParticleState) {
    packed.resize(state.len(), PackedGeometry::default());
    for (i, g) in packed.iter_mut().enumerate() {
        g.set(
            &state.position[i],
            &state.axis[i],
            state.length[i],
            state.diameter[i],
            &state.velocity[i],
            &state.angular_velocity[i],
        );
    }
}

/// What every pair pass reads: the box, the packed particles and the law.
struct PassInput<'a> {
    bx: &'a LeesEdwardsBox,
    packed: &'a [PackedGeometry],
    law: &'a ContactLaw,
}

/// A run of listed pairs (the whole list, or one chunk of it) with their histories and the
/// scratch of the pass: `touching` and `params` at least as long as the run.
struct PairSlice<'a> {
    owner: &'a [u32],
    partner: &'a [u32],
    history: &'a mut [Vector3<f64>],
    touching: &'a mut [u32],
    params: &'a mut [(f64, f64)],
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
    /// Told how many pairs of the run touch, before the first [`PairSink::take`].
    #[inline(always)]
    fn expect(&mut self, _touching: usize) {}

    /// Takes pair `k` of the run (pairs come in pair order).
    fn take(&mut self, k: usize, r: &PairResult);

    /// Told that the run's last pair has been taken.
    #[inline(always)]
    fn finish(&mut self) {}
}

/// The serial pass: sums into the particles, in pair order.
///
/// The list is sorted by owner and every partner comes after its owner (`j > i`), so the force
/// and torque of the current owner are held in registers over its run of pairs: loaded when
/// its first pair comes, stored when the next owner's does. Each particle still gets its
/// pairs' terms added one by one in pair order, onto what the earlier pairs (as partner) left:
/// the same sums, bit for bit, with half the scattered read-modify-writes.
struct SerialSums<'a> {
    owner: &'a [u32],
    partner: &'a [u32],
    force: &'a mut [Vector3<f64>],
    torque: &'a mut [Vector3<f64>],
    contacts: &'a mut Vec<Contact>,
    packed: &'a [PackedGeometry],
    /// The owner whose sums are held (none before the first pair).
    held: Option<usize>,
    held_force: Vector3<f64>,
    held_torque: Vector3<f64>,
}

impl<'a> SerialSums<'a> {
    fn new(
        owner: &'a [u32],
        partner: &'a [u32],
        force: &'a mut [Vector3<f64>],
        torque: &'a mut [Vector3<f64>],
        contacts: &'a mut Vec<Contact>,
        packed: &'a [PackedGeometry],
    ) -> Self {
        SerialSums {
            owner,
            partner,
            force,
            torque,
            contacts,
            packed,
            held: None,
            held_force: Vector3::zeros(),
            held_torque: Vector3::zeros(),
        }
    }

    /// Stores the held owner's sums.
    #[inline(always)]
    fn store_held(&mut self) {
        if let Some(h) = self.held {
            self.force[h] = self.held_force;
            self.torque[h] = self.held_torque;
        }
    }
}

impl PairSink for SerialSums<'_> {
    #[inline(always)]
    fn take(&mut self, k: usize, r: &PairResult) {
        let (i, j) = (self.owner[k] as usize, self.partner[k] as usize);
        debug_assert!(j > i, "the list holds each pair once, partner after owner");
        if self.held != Some(i) {
            self.store_held();
            self.held = Some(i);
            self.held_force = self.force[i];
            self.held_torque = self.torque[i];
        }
        self.held_force += r.force;
        self.force[j] += -r.force;
        self.held_torque += r.torque_i;
        self.torque[j] += r.torque_j;
    }

    #[inline(always)]
    fn finish(&mut self) {
        self.store_held();
        self.held = None;
    }
}

/// The serial pass that also records the contacts.
struct Recording<'a>(SerialSums<'a>);

impl PairSink for Recording<'_> {
    fn expect(&mut self, touching: usize) {
        // At most this many contacts: no doubling of the record's capacity.
        self.0.contacts.reserve_exact(touching);
    }

    #[inline(always)]
    fn finish(&mut self) {
        self.0.finish();
    }

    #[inline(always)]
    fn take(&mut self, k: usize, r: &PairResult) {
        self.0.take(k, r);
        let s = &mut self.0;
        let (i, j) = (s.owner[k] as usize, s.partner[k] as usize);
        s.contacts.push(Contact::new(
            i as u32,
            j as u32,
            r.branch,
            r.contact,
            r.history,
            s.packed[i].half_length,
            s.packed[j].half_length,
        ));
    }
}

/// A chunk of the parallel pass: keeps each touching pair's output and where it is.
struct ChunkOutputs<'a> {
    slot: &'a mut [u32],
    out: &'a mut Vec<PairOutput>,
}

impl PairSink for ChunkOutputs<'_> {
    #[inline(always)]
    fn take(&mut self, k: usize, r: &PairResult) {
        self.slot[k] = self.out.len() as u32;
        self.out.push(PairOutput {
            force: r.force,
            torque_j: r.torque_j,
            torque_i: r.torque_i,
        });
    }
}

/// Lanes of `f` of the particles `idx`: a gather built in registers, not through memory.
#[inline(always)]
fn gather<const W: usize>(
    packed: &[PackedGeometry],
    idx: &[usize; W],
    f: impl Fn(&PackedGeometry) -> f64,
) -> F<W> {
    F(std::array::from_fn(|l| f(&packed[idx[l]])))
}

/// [`gather`] of a vector.
#[inline(always)]
fn gather3<const W: usize>(
    packed: &[PackedGeometry],
    idx: &[usize; W],
    f: impl Fn(&PackedGeometry) -> &Vector3<f64>,
) -> V3<W> {
    V3 {
        x: gather(packed, idx, |g| f(g).x),
        y: gather(packed, idx, |g| f(g).y),
        z: gather(packed, idx, |g| f(g).z),
    }
}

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

/// The two passes over a run of pairs, `W` pairs at a time: the geometry of every listed pair
/// (compacting the touching ones, clearing the history of the others), then the contact law
/// over the touching ones. `emit(k, result)` gets each pair `k` (within the run) that touches,
/// in pair order.
#[inline(always)]
fn pair_pass<const W: usize, const SPHERES: bool, E>(input: &PassInput, pairs: PairSlice, mut emit: E)
where
    E: PairSink,
{
    let PairSlice {
        owner,
        partner,
        history,
        touching,
        params,
    } = pairs;
    let PassInput { bx, packed, law } = *input;
    let count = geometry_pass::<W, SPHERES>(bx, packed, owner, partner, history, touching, params);
    emit.expect(count);
    let jump = bx.velocity_jump();
    let mut start = 0;
    while start < count {
        let m = W.min(count - start);
        // A short last batch repeats its last pair in the spare lanes (computed, not used).
        let ka: [usize; W] = std::array::from_fn(|l| touching[start + l.min(m - 1)] as usize);
        let ia: [usize; W] = std::array::from_fn(|l| owner[ka[l]] as usize);
        let ja: [usize; W] = std::array::from_fn(|l| partner[ka[l]] as usize);
        let mut xi = V3 {
            x: F(std::array::from_fn(|l| history[ka[l]].x)),
            y: F(std::array::from_fn(|l| history[ka[l]].y)),
            z: F(std::array::from_fn(|l| history[ka[l]].z)),
        };
        let mut dv = gather3(packed, &ia, |g| &g.velocity) - gather3(packed, &ja, |g| &g.velocity);
        let z = F::splat(0.0);
        let mut p = PairLanes::<W> {
            branch: gather3(packed, &ia, |g| &g.position) - gather3(packed, &ja, |g| &g.position),
            dv: V3::zeros(),
            u_i: gather3(packed, &ia, |g| &g.axis),
            u_j: gather3(packed, &ja, |g| &g.axis),
            h_i: gather(packed, &ia, |g| g.half_length),
            h_j: gather(packed, &ja, |g| g.half_length),
            rad_i: gather(packed, &ia, |g| g.radius),
            rad_j: gather(packed, &ja, |g| g.radius),
            w_i: gather3(packed, &ia, |g| &g.angular_velocity),
            w_j: gather3(packed, &ja, |g| &g.angular_velocity),
            s: if SPHERES { z } else { F(std::array::from_fn(|l| params[start + l.min(m - 1)].0)) },
            t: if SPHERES { z } else { F(std::array::from_fn(|l| params[start + l.min(m - 1)].1)) },
        };
        let shift = bx.minimum_image_lanes::<W>(&mut p.branch);
        // The velocity of j's image: the Lees-Edwards jump along x.
        dv.x = dv.x - shift * jump;
        p.dv = dv;
        let out: LawLanes<W> = contact_law_lanes::<W, SPHERES>(&p, law, &mut xi);
        for l in 0..m {
            let k = touching[start + l] as usize;
            let x = xi.at(l);
            history[k] = x;
            if out.touching.0[l] {
                emit.take(
                    k,
                    &PairResult {
                        force: out.force.at(l),
                        torque_i: out.torque_i.at(l),
                        torque_j: out.torque_j.at(l),
                        branch: p.branch.at(l),
                        contact: out.contact(l),
                        history: x,
                    },
                );
            }
        }
        start += m;
    }
    emit.finish();
}

/// The geometry of every pair of a run of the list, `W` at a time: writes the indices (within
/// the run) of the touching pairs to `touching` and, unless spheres, their spine parameters to
/// `params`; clears the history of the others. Returns how many touch. Spheres skip the
/// closest points.
#[inline(always)]
fn geometry_pass<const W: usize, const SPHERES: bool>(
    bx: &LeesEdwardsBox,
    packed: &[PackedGeometry],
    owner: &[u32],
    partner: &[u32],
    history: &mut [Vector3<f64>],
    touching: &mut [u32],
    params: &mut [(f64, f64)],
) -> usize {
    let mut count = 0;
    let n = owner.len();
    let mut start = 0;
    while start < n {
        let m = W.min(n - start);
        // A short last batch repeats its last pair in the spare lanes (computed, not used).
        let ia: [usize; W] = std::array::from_fn(|l| owner[start + l.min(m - 1)] as usize);
        let ja: [usize; W] = std::array::from_fn(|l| partner[start + l.min(m - 1)] as usize);
        let mut d = gather3(packed, &ia, |g| &g.position) - gather3(packed, &ja, |g| &g.position);
        let reach = gather(packed, &ia, |g| g.radius) + gather(packed, &ja, |g| g.radius);
        let (u1, u2, h1, h2) = if SPHERES {
            let z = F::splat(0.0);
            (V3::zeros(), V3::zeros(), z, z)
        } else {
            (
                gather3(packed, &ia, |g| &g.axis),
                gather3(packed, &ja, |g| &g.axis),
                gather(packed, &ia, |g| g.half_length),
                gather(packed, &ja, |g| g.half_length),
            )
        };
        bx.minimum_image_lanes::<W>(&mut d);
        let (sp, tp) = if SPHERES {
            (F::splat(0.0), F::splat(0.0))
        } else {
            closest_points_segment_segment_lanes::<W>(&d, &u1, h1, &u2, h2)
        };
        let sep = d + u1 * sp - u2 * tp;
        let touch = sep.dot(&sep).lt(reach * reach);
        for l in 0..m {
            let k = start + l;
            touching[count] = k as u32;
            if !SPHERES {
                params[count] = (sp.at(l), tp.at(l));
            }
            count += touch.0[l] as usize;
            let xi = &mut history[k];
            *xi = if touch.0[l] { *xi } else { Vector3::zeros() };
        }
        start += m;
    }
    count
}
