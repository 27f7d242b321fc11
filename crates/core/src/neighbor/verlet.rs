//! Verlet list with a skin, carrying the tangential history of each pair across rebuilds.

use std::ops::Range;

use nalgebra::Vector3;
use rayon::prelude::*;

use super::cell_list::CellList;
use crate::buffers::resize_snug;
use crate::domain::LeesEdwardsBox;
use crate::geometry::closest_points_segment_segment_lanes;
use crate::lanes::{F, V3};
use crate::simd::{LANES_AVX2, LANES_AVX512, LANES_BASELINE, SimdPath};
use crate::state::ParticleState;

/// Particles per parallel chunk of a list build.
pub const BUILD_CHUNK: usize = 256;

/// The [`NeighborList::wake`] of a pair that touched when last tested: below every budget,
/// and the mark that its history may be nonzero.
pub(crate) const TOUCHING: f32 = -1.0;

/// Whether a pair with [`NeighborList::wake`] `wake` sleeps when the
/// [`NeighborList::sleep_budget`] is `budget`: its wake budget is not reached yet (never for
/// a NaN budget, which tests every pair, nor for a [`TOUCHING`] pair).
#[inline(always)]
pub(crate) fn asleep(budget: f64, wake: f32) -> bool {
    budget < f64::from(wake)
}

/// [`NeighborList::cross_slot`] of a pair inside one block.
pub(crate) const NO_CROSS_SLOT: u32 = u32::MAX;

/// Half list of pairs `i < j` whose spines were closer than `(D_i + D_j)/2 + skin` at the last
/// build, sorted by `i` then `j`, with the history spring `xi` of each pair.
///
/// The rebuild criterion follows the pair separation in the frame of the shear flow. For a
/// pair (i, j') with j' any periodic image of j, `d = r_i - r_j'` changes as
/// `dd/dt = (v'_i - v'_j) + gd d_y e_x` with the peculiar velocities `v' = v - gd (y - Ly/2) e_x`
/// (the Lees-Edwards jump makes this hold across the sheared boundary). So over the time since
/// the build, `|Delta d| <= |A_i| + |A_j| + Gamma max|d_y|`, where `A_i = sum v'_i dt` is the
/// peculiar displacement and `Gamma = sum |gd| dt` the strain since the build; rotation adds
/// at most `h |u - u_0|` at a spine end. A pair that was not listed had a spine distance at least
/// `(D_i + D_j)/2 + skin`; before it first touches, `|d_y|` stays below its centre distance at
/// contact, `2 h_max + 2 r_max`, plus the peculiar motion `4 max|A| <= 2 skin` in between. It
/// therefore cannot touch while `2 max_i e_i + Gamma (2 h_max + 2 r_max + 2 skin) <= skin`,
/// with `e_i` the largest peculiar displacement of a spine end of i. An affine scaling of the box
/// by `f < 1` brings such pairs closer by at most `(1/f - 1) (2 h_max + 2 r_max + 2 skin)`, added
/// as slack to the left side. [`NeighborList::needs_rebuild`] checks exactly that. Unlike
/// absolute displacements, this does not grow with the box height.
#[derive(Debug, Clone, Default)]
pub struct NeighborList {
    pub(crate) skin: f64,
    pub(crate) owner: Vec<u32>,
    pub(crate) partner: Vec<u32>,
    pub(crate) history: Vec<Vector3<f64>>,
    /// For each particle `i`, its run of pairs as owner: `run_start[i]..run_start[i + 1]` (the
    /// list is sorted by owner).
    pub(crate) run_start: Vec<u32>,
    /// The blocks of the force pass ([`NeighborList::ensure_incidence`]): particles
    /// `b * block..(b + 1) * block` form block `b`; a *cross* pair has its partner in a later
    /// block than its owner. `cross_slot[k]` is the index of pair `k` among the cross pairs in
    /// pair order ([`NO_CROSS_SLOT`] if it is not one).
    pub(crate) block: usize,
    pub(crate) cross_slot: Vec<u32>,
    /// For each particle `j`, the slots of the cross pairs it is the partner of, in pair order:
    /// `cross_pairs[cross_start[j]..cross_start[j + 1]]`.
    pub(crate) cross_start: Vec<u32>,
    pub(crate) cross_pairs: Vec<u32>,
    /// The particles that are the partner of some cross pair, in order.
    pub(crate) cross_particles: Vec<u32>,
    /// The first cross slot of each block's pairs: block `b`'s are
    /// `block_cross[b]..block_cross[b + 1]`.
    pub(crate) block_cross: Vec<u32>,
    /// Whether `run_start` and the block incidence belong to the last build.
    pub(crate) incidence_valid: bool,
    /// Peculiar displacement of each particle since the build, `sum dt v'`.
    pub(crate) displacement: Vec<Vector3<f64>>,
    pub(crate) reference_axis: Vec<Vector3<f64>>,
    pub(crate) reference_strain_path: f64,
    /// Largest decrease of any pair distance from box scaling since the build.
    pub(crate) slack: f64,
    /// The sum over the steps since the build of the largest peculiar displacement of a
    /// spine end in each step (bounded as that of the centre plus that of the rotation): see
    /// [`NeighborList::sleep_budget`].
    pub(crate) travel: f64,
    /// For each pair, the [`NeighborList::sleep_budget`] below which it cannot touch (0 or
    /// less if it may touch now): the force pass tests only the pairs whose value the budget
    /// has reached. Negative ([`TOUCHING`]) for a pair that touched when last tested, so
    /// that its history may be nonzero (every other pair's is zero): the pass clears the
    /// history of a pair only when it stops touching, instead of rewriting every listed
    /// pair's. All negative for a new list ([`NeighborList::ensure_incidence`]: a build, a
    /// renumbering, a restore).
    pub(crate) wake: Vec<f32>,
    /// Interaction range of the last build, [`NeighborList::interaction_range`].
    pub(crate) range: f64,
    cells: CellList,
    pub(crate) builds: u64,
}

impl NeighborList {
    /// An empty list with the given skin; call [`NeighborList::build`] before use.
    pub fn new(skin: f64) -> Self {
        NeighborList {
            skin,
            ..Default::default()
        }
    }

    /// Verlet skin.
    pub fn skin(&self) -> f64 {
        self.skin
    }

    /// Number of listed pairs.
    pub fn len(&self) -> usize {
        self.owner.len()
    }

    /// Whether no pair is listed.
    pub fn is_empty(&self) -> bool {
        self.owner.is_empty()
    }

    /// How many listed pairs the next force pass leaves out, as unable to touch yet (see
    /// [`NeighborList::sleep_budget`]), for the box `bx` of the simulation.
    pub fn sleeping(&self, bx: &LeesEdwardsBox) -> usize {
        let budget = self.sleep_budget(bx);
        self.wake.iter().filter(|&&w| asleep(budget, w)).count()
    }

    /// How many times the list was built.
    pub fn builds(&self) -> u64 {
        self.builds
    }

    /// Listed pairs `(i, j)`, in the indices of the state the list was built from (a
    /// simulation's engine order: see `Simulation::particle_order`).
    pub fn pairs(&self) -> impl Iterator<Item = (u32, u32)> + '_ {
        self.owner.iter().copied().zip(self.partner.iter().copied())
    }

    /// Largest centre distance at which two particles of `state` can be listed.
    pub fn interaction_range(state: &ParticleState, skin: f64) -> f64 {
        let (h, r) = state.max_half_length_and_radius();
        2.0 * h + 2.0 * r + skin
    }

    /// Interaction range of the last build (0 before the first).
    pub fn range(&self) -> f64 {
        self.range
    }

    /// Whether some pair not listed may now touch (see the type's doc). Also returns whether a
    /// non-finite displacement was met.
    pub fn needs_rebuild(&self, state: &ParticleState, bx: &LeesEdwardsBox) -> (bool, bool) {
        let mut max_e = 0.0_f64;
        let mut bad = false;
        for i in 0..state.len() {
            let e2 = self.end_displacement2(i, &state.axis[i], state.length[i]);
            bad |= !e2.is_finite();
            max_e = max_e.max(e2);
        }
        (self.rebuild_needed(max_e, bx), bad)
    }

    /// The squared largest peculiar displacement of a spine end of particle `i` since the
    /// build, for its current `axis` and spine `length`.
    #[inline(always)]
    pub(crate) fn end_displacement2(&self, i: usize, axis: &Vector3<f64>, length: f64) -> f64 {
        Self::end_displacement2_of(&self.displacement[i], axis, &self.reference_axis[i], length)
    }

    /// [`NeighborList::end_displacement2`] of a particle displaced by `d` whose axis was
    /// `reference` at the build: [`NeighborList::end_displacement2_lanes`] with one lane.
    #[inline(always)]
    pub(crate) fn end_displacement2_of(
        d: &Vector3<f64>,
        axis: &Vector3<f64>,
        reference: &Vector3<f64>,
        length: f64,
    ) -> f64 {
        Self::end_displacement2_lanes(&V3::from(*d), &V3::from(*axis), &V3::from(*reference), F([length])).0[0]
    }

    /// [`NeighborList::end_displacement2_of`] of `L` particles: the larger squared
    /// displacement of the two spine ends, `|d +- (u - u_ref) L/2|^2` ([`F::max`]: a NaN in
    /// the second is returned, so that the caller's finite test sees it).
    #[inline(always)]
    pub(crate) fn end_displacement2_lanes<const L: usize>(
        d: &V3<L>,
        axis: &V3<L>,
        reference: &V3<L>,
        length: F<L>,
    ) -> F<L> {
        let tip = (*axis - *reference) * (0.5 * length);
        let (plus, minus) = (*d + tip, *d - tip);
        plus.dot(&plus).max(minus.dot(&minus))
    }

    /// Adds to the travel since the build a step's bound on how far any spine end moved
    /// (peculiar): `shift + turn`, the largest move of a centre and the largest move of a
    /// spine end by the rotation (the drift measures both).
    pub(crate) fn add_travel(&mut self, step: f64) {
        self.travel += step;
    }

    /// The sleep budget of the listed pairs: a bound, growing from the build on, of how much
    /// the spine distance of any listed pair that has not touched since can have shrunk.
    ///
    /// As in the rebuild criterion (the type's doc), between two times a pair's spine
    /// distance shrinks by at most the peculiar moves of its two spine ends, each at most the
    /// step bounds summed in [`NeighborList::travel`], plus `Gamma (2 h_max + 2 r_max + 2 skin)`
    /// for the shear (`Gamma` the strain path between them) and the box scaling's slack: so by
    /// at most the growth of `2 travel + Gamma_build (range + skin) + slack` as long as that
    /// growth is under `skin` (which keeps `|d_y|` of a pair about to touch under
    /// `range + skin`). A pair found apart by a gap `g` when the budget was `b` therefore
    /// cannot touch before the budget passes `b + min(g, skin)`: its [`NeighborList::wake`].
    #[inline]
    pub(crate) fn sleep_budget(&self, bx: &LeesEdwardsBox) -> f64 {
        let affine = (bx.strain_path() - self.reference_strain_path) * (self.range + self.skin);
        2.0 * self.travel + affine + self.slack
    }

    /// [`NeighborList::needs_rebuild`] from the largest [`NeighborList::end_displacement2`].
    #[inline]
    pub(crate) fn rebuild_needed(&self, max_end_displacement2: f64, bx: &LeesEdwardsBox) -> bool {
        let affine = (bx.strain_path() - self.reference_strain_path) * (self.range + self.skin);
        2.0 * max_end_displacement2.sqrt() + affine + self.slack > self.skin
    }

    /// Rebuilds the list from the current state, keeping the history of pairs still listed:
    /// [`NeighborList::build_with`] on the path a new simulation of this state takes
    /// ([`SimdPath::default_for`]; every path finds the same list).
    pub fn build(&mut self, state: &ParticleState, bx: &LeesEdwardsBox) {
        let spheres = state.length.iter().all(|&l| l == 0.0);
        self.build_with(state, bx, SimdPath::default_for(spheres));
    }

    /// Rebuilds the list from the current state, keeping the history of pairs still listed,
    /// with the candidate search compiled for `path` (the baseline if this CPU does not run
    /// it; the list does not depend on the path). The rows are found in parallel chunks of
    /// [`BUILD_CHUNK`] particles; the list does not depend on the chunks or the thread count.
    pub fn build_with(&mut self, state: &ParticleState, bx: &LeesEdwardsBox, path: SimdPath) {
        let path = if path.is_available() { path } else { SimdPath::Baseline };
        let n = state.len();
        let skin = self.skin;
        self.range = Self::interaction_range(state, skin);
        self.cells.build(&state.position, bx, self.range);
        let search = Search {
            state,
            bx,
            cells: &self.cells,
            skin,
            spheres: state.length.iter().all(|&l| l == 0.0),
        };
        // Rows in chunks of consecutive particles, each chunk's rows one after the other in
        // one array.
        let chunks: Vec<(Vec<u32>, Vec<u32>)> = (0..n.div_ceil(BUILD_CHUNK))
            .into_par_iter()
            .map(|c| search.rows(path, c * BUILD_CHUNK..((c + 1) * BUILD_CHUNK).min(n)))
            .collect();

        // Carry the history over: both the old and the new rows are sorted by j.
        let total: usize = chunks.iter().map(|(p, _)| p.len()).sum();
        let mut owner = Vec::with_capacity(total);
        let mut partner = Vec::with_capacity(total);
        let mut history = Vec::with_capacity(total);
        let mut old = 0;
        let rows = chunks.iter().flat_map(|(partners, ends)| {
            ends.iter().scan(0, |start, &end| {
                let row = &partners[*start..end as usize];
                *start = end as usize;
                Some(row)
            })
        });
        for (i, row) in rows.enumerate() {
            for &j in row {
                while old < self.owner.len()
                    && (self.owner[old] as usize, self.partner[old]) < (i, j)
                {
                    old += 1;
                }
                let xi = if old < self.owner.len()
                    && self.owner[old] as usize == i
                    && self.partner[old] == j
                {
                    self.history[old]
                } else {
                    Vector3::zeros()
                };
                owner.push(i as u32);
                partner.push(j);
                history.push(xi);
            }
        }
        self.owner = owner;
        self.partner = partner;
        self.history = history;

        self.incidence_valid = false;

        self.displacement.clear();
        self.displacement.resize(n, Vector3::zeros());
        self.reference_axis.clear();
        self.reference_axis.extend_from_slice(&state.axis);
        self.reference_strain_path = bx.strain_path();
        self.slack = 0.0;
        self.travel = 0.0;
        self.builds += 1;
    }

    /// Renumbers the particles: particle `i` becomes `new_index[i]` (a permutation). Each
    /// pair keeps its history, seen from its new owner (the lower new index): a pair whose
    /// particles swap roles has its spring negated, `xi_ji = -xi_ij`, as the relative motion
    /// and the branch vector are. The pairs are sorted again by owner and partner, and the
    /// per-particle references follow their particles.
    pub(crate) fn renumber(&mut self, new_index: &[u32]) {
        let mut pairs: Vec<(u32, u32, Vector3<f64>)> = (0..self.owner.len())
            .map(|k| {
                let (a, b) = (
                    new_index[self.owner[k] as usize],
                    new_index[self.partner[k] as usize],
                );
                if a < b {
                    (a, b, self.history[k])
                } else {
                    (b, a, -self.history[k])
                }
            })
            .collect();
        // Distinct keys: the unstable sort is deterministic.
        pairs.sort_unstable_by_key(|&(a, b, _)| (a, b));
        self.owner = pairs.iter().map(|p| p.0).collect();
        self.partner = pairs.iter().map(|p| p.1).collect();
        self.history = pairs.iter().map(|p| p.2).collect();
        let follow = |v: &[Vector3<f64>]| {
            let mut out = vec![Vector3::zeros(); v.len()];
            for (i, &x) in v.iter().enumerate() {
                out[new_index[i] as usize] = x;
            }
            out
        };
        self.displacement = follow(&self.displacement);
        self.reference_axis = follow(&self.reference_axis);
        self.incidence_valid = false;
    }

    /// Accounts for a box scaling that brought every pair closer by at most `amount`.
    pub(crate) fn add_slack(&mut self, amount: f64) {
        self.slack += amount;
    }

    /// Builds the owner runs and the cross incidence of blocks of `block` particles (see the
    /// fields) if the last build has none yet for this block size. Cross slots are numbered in
    /// pair order, so each block's cross pairs have consecutive slots and each particle's list
    /// is in pair order.
    pub(crate) fn ensure_incidence(&mut self, n: usize, block: usize) {
        if self.incidence_valid && self.block == block {
            return;
        }
        debug_assert!(block > 0);
        let npairs = self.owner.len();
        self.wake.clear();
        resize_snug(&mut self.wake, npairs, TOUCHING);
        self.block = block;
        self.run_start.clear();
        self.run_start.resize(n + 1, 0);
        self.cross_start.clear();
        self.cross_start.resize(n + 1, 0);
        self.cross_slot.clear();
        resize_snug(&mut self.cross_slot, npairs, NO_CROSS_SLOT);
        let blocks = n.div_ceil(block);
        self.block_cross.clear();
        self.block_cross.resize(blocks + 1, 0);
        let mut slots = 0u32;
        for k in 0..npairs {
            let (i, j) = (self.owner[k] as usize, self.partner[k] as usize);
            self.run_start[i + 1] += 1;
            if i / block != j / block {
                self.cross_slot[k] = slots;
                slots += 1;
                self.cross_start[j + 1] += 1;
                self.block_cross[i / block + 1] += 1;
            }
        }
        for b in 0..blocks {
            self.block_cross[b + 1] += self.block_cross[b];
        }
        self.cross_particles.clear();
        for i in 0..n {
            if self.cross_start[i + 1] > 0 {
                self.cross_particles.push(i as u32);
            }
            self.run_start[i + 1] += self.run_start[i];
            self.cross_start[i + 1] += self.cross_start[i];
        }
        let mut fill = self.cross_start.clone();
        self.cross_pairs.clear();
        resize_snug(&mut self.cross_pairs, slots as usize, 0);
        for k in 0..npairs {
            let c = self.cross_slot[k];
            if c != NO_CROSS_SLOT {
                let j = self.partner[k] as usize;
                self.cross_pairs[fill[j] as usize] = c;
                fill[j] += 1;
            }
        }
        debug_assert!(
            self.owner.windows(2).all(|w| w[0] <= w[1]),
            "pairs sorted by owner"
        );
        self.incidence_valid = true;
    }

    /// Number of cross pairs of the last [`NeighborList::ensure_incidence`].
    pub(crate) fn cross_count(&self) -> usize {
        self.cross_pairs.len()
    }

    /// History spring of pair `(i, j)` with `i < j`, if listed (indices as in
    /// [`NeighborList::pairs`]).
    pub fn history_of(&self, i: u32, j: u32) -> Option<Vector3<f64>> {
        let start = self.owner.partition_point(|&o| o < i);
        let end = self.owner.partition_point(|&o| o <= i);
        self.partner[start..end]
            .binary_search(&j)
            .ok()
            .map(|k| self.history[start + k])
    }

    /// Bytes held by the list's arrays.
    pub fn memory_bytes(&self) -> usize {
        self.memory_parts().iter().sum()
    }

    /// [`NeighborList::memory_bytes`] in three parts: the per-pair arrays (owner, partner,
    /// history, wake budget, cross slot), the per-particle rebuild reference (displacement
    /// and axis since the build), and the run and cross-pair bookkeeping.
    pub fn memory_parts(&self) -> [usize; 3] {
        use std::mem::size_of;
        [
            self.owner.capacity() * 4
                + self.partner.capacity() * 4
                + self.history.capacity() * size_of::<Vector3<f64>>()
                + self.wake.capacity() * 4
                + self.cross_slot.capacity() * 4,
            (self.displacement.capacity() + self.reference_axis.capacity())
                * size_of::<Vector3<f64>>(),
            (self.run_start.capacity() + self.cross_start.capacity()) * 4
                + (self.cross_pairs.capacity() + self.block_cross.capacity()) * 4
                + self.cross_particles.capacity() * 4,
        ]
    }
}

/// What the candidate search of a list build reads.
#[derive(Clone, Copy)]
struct Search<'a> {
    state: &'a ParticleState,
    bx: &'a LeesEdwardsBox,
    cells: &'a CellList,
    skin: f64,
    spheres: bool,
}

impl Search<'_> {
    /// [`Search::rows_lanes`] compiled for `path` (one this CPU runs).
    #[allow(unsafe_code)]
    fn rows(self, path: SimdPath, rows: Range<usize>) -> (Vec<u32>, Vec<u32>) {
        match path {
            #[cfg(target_arch = "x86_64")]
            // SAFETY: the caller passes a path its CPU runs (`SimdPath::is_available`).
            SimdPath::Avx512 => unsafe { rows_avx512(self, rows) },
            #[cfg(target_arch = "x86_64")]
            // SAFETY: as above.
            SimdPath::Avx2 => unsafe { rows_avx2(self, rows) },
            _ => self.rows_lanes::<LANES_BASELINE>(rows),
        }
    }

    /// The centre separations `r_i - r_j` of `W` candidates `js`, as the minimum image gives
    /// them (`raw`: the plain differences are that already).
    #[inline(always)]
    fn separation<const W: usize>(&self, ri: &Vector3<f64>, js: &[usize; W], raw: bool) -> V3<W> {
        let position = &self.state.position;
        let mut d = V3 {
            x: F(std::array::from_fn(|l| ri.x - position[js[l]].x)),
            y: F(std::array::from_fn(|l| ri.y - position[js[l]].y)),
            z: F(std::array::from_fn(|l| ri.z - position[js[l]].z)),
        };
        if !raw {
            self.bx.minimum_image_lanes(&mut d);
        }
        d
    }

    /// The listing distance `(D_i + D_j)/2 + skin` of `W` candidates `js` of a particle of
    /// radius `radi`.
    #[inline(always)]
    fn cut<const W: usize>(&self, radi: f64, js: &[usize; W]) -> F<W> {
        F::splat(radi) + F(std::array::from_fn(|l| 0.5 * self.state.diameter[js[l]])) + F::splat(self.skin)
    }

    /// The rows of particles `rows`, one after the other, and the end of each: the partners
    /// `j > i` of each particle `i` whose spine distance is below `(D_i + D_j)/2 + skin`,
    /// sorted. The candidates of the cells around `i` are tested `W` at a time, first by their
    /// centre distance against the bounding spheres (`(D_i + D_j)/2 + skin + h_i + h_j`,
    /// which for spheres is the whole test), then the few left by the spine distance; each lane
    /// gives the bits of the one-pair functions (the minimum image, the closest points), so
    /// the list is the same on every path.
    #[inline(always)]
    fn rows_lanes<const W: usize>(self, rows: Range<usize>) -> (Vec<u32>, Vec<u32>) {
        let Search {
            state,
            bx,
            cells,
            spheres,
            ..
        } = self;
        let mut partners = Vec::new();
        let mut ends = Vec::with_capacity(rows.len());
        // Scratch reused from one particle to the next: the candidates past the first test.
        let mut near: Vec<u32> = Vec::new();
        for i in rows {
            near.clear();
            let ri = state.position[i];
            let (hi, radi) = (0.5 * state.length[i], 0.5 * state.diameter[i]);
            cells.for_each_candidate(&ri, bx, |cell, raw| {
                // Only partners after i: a cell's particles are in index order, and in the
                // engine's (Morton) order most cells lie wholly before or after i.
                let later = match (cell.first(), cell.last()) {
                    (_, Some(&last)) if last as usize <= i => return,
                    (Some(&first), _) if first as usize > i => cell,
                    _ => &cell[cell.partition_point(|&j| j as usize <= i)..],
                };
                // Each candidate is written and kept if it passes (no branch per candidate).
                let base = near.len();
                near.resize(base + later.len(), 0);
                let mut kept = base;
                for batch in later.chunks(W) {
                    let m = batch.len();
                    // A short batch repeats its last candidate (tested, not kept twice).
                    let js: [usize; W] = std::array::from_fn(|l| batch[l.min(m - 1)] as usize);
                    let d = self.separation(&ri, &js, raw);
                    let reach = if spheres {
                        self.cut(radi, &js)
                    } else {
                        self.cut(radi, &js) + F::splat(hi) + F(std::array::from_fn(|l| 0.5 * state.length[js[l]]))
                    };
                    let pass = d.dot(&d).lt(reach * reach);
                    for l in 0..m {
                        near[kept] = js[l] as u32;
                        kept += pass.0[l] as usize;
                    }
                }
                near.truncate(kept);
            });
            let start = partners.len();
            if spheres {
                partners.extend_from_slice(&near);
            } else {
                // The spine distance of those left, their separations found again (the
                // minimum image of a raw difference is that difference, bit for bit).
                let ui = V3::splat(state.axis[i].x, state.axis[i].y, state.axis[i].z);
                for batch in near.chunks(W) {
                    let m = batch.len();
                    let js: [usize; W] = std::array::from_fn(|l| batch[l.min(m - 1)] as usize);
                    let d = self.separation(&ri, &js, false);
                    let uj = V3 {
                        x: F(std::array::from_fn(|l| state.axis[js[l]].x)),
                        y: F(std::array::from_fn(|l| state.axis[js[l]].y)),
                        z: F(std::array::from_fn(|l| state.axis[js[l]].z)),
                    };
                    let hj = F(std::array::from_fn(|l| 0.5 * state.length[js[l]]));
                    let (s, t) = closest_points_segment_segment_lanes(&d, &ui, F::splat(hi), &uj, hj);
                    let sep = d + ui * s - uj * t;
                    let close = sep.dot(&sep).sqrt().lt(self.cut(radi, &js));
                    for l in 0..m {
                        if close.0[l] {
                            partners.push(js[l] as u32);
                        }
                    }
                }
            }
            // A cell met twice (an axis of fewer than three cells) gives its particles twice.
            let row = &mut partners[start..];
            row.sort_unstable();
            let unique = dedup_sorted(row);
            partners.truncate(start + unique);
            ends.push(partners.len() as u32);
        }
        (partners, ends)
    }
}

/// Moves the distinct values of a sorted slice to its front, in order; returns how many.
fn dedup_sorted(v: &mut [u32]) -> usize {
    let mut k = 0;
    for r in 0..v.len() {
        if k == 0 || v[r] != v[k - 1] {
            v[k] = v[r];
            k += 1;
        }
    }
    k
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
fn rows_avx2(search: Search, rows: Range<usize>) -> (Vec<u32>, Vec<u32>) {
    search.rows_lanes::<LANES_AVX2>(rows)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f,avx512vl,avx512dq,avx2,fma")]
fn rows_avx512(search: Search, rows: Range<usize>) -> (Vec<u32>, Vec<u32>) {
    search.rows_lanes::<LANES_AVX512>(rows)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::closest_points_segment_segment;
    use crate::protocol::{PrepareParams, prepare_random, replicate};

    /// The pairs `i < j` whose spines come closer than `(D_i + D_j)/2 + skin` over any
    /// periodic image of j (5 x 3 x 3 images: next to a y image shifted by the offset, the
    /// nearest x image can be two boxes away), and those within `1e-10` of that distance,
    /// which either answer may classify.
    fn brute_force(state: &ParticleState, bx: &LeesEdwardsBox, skin: f64) -> (Vec<(u32, u32)>, Vec<(u32, u32)>) {
        let [lx, ly, lz] = bx.lengths();
        let (mut listed, mut borderline) = (Vec::new(), Vec::new());
        for i in 0..state.len() {
            for j in i + 1..state.len() {
                let cut = 0.5 * (state.diameter[i] + state.diameter[j]) + skin;
                let (hi, hj) = (0.5 * state.length[i], 0.5 * state.length[j]);
                let (ui, uj) = (state.axis[i], state.axis[j]);
                let mut best = f64::INFINITY;
                for a in -2..=2 {
                    for b in -1..=1 {
                        for c in -1..=1 {
                            let shift = Vector3::new(
                                f64::from(a) * lx + f64::from(b) * bx.offset(),
                                f64::from(b) * ly,
                                f64::from(c) * lz,
                            );
                            let (p, q) = (state.position[i], state.position[j] + shift);
                            let (s, t) = closest_points_segment_segment(&p, &ui, hi, &q, &uj, hj);
                            best = best.min(((p + s * ui) - (q + t * uj)).norm());
                        }
                    }
                }
                let pair = (i as u32, j as u32);
                if (best - cut).abs() < 1e-10 {
                    borderline.push(pair);
                } else if best < cut {
                    listed.push(pair);
                }
            }
        }
        (listed, borderline)
    }

    /// Every instruction-set path of the build lists exactly the pairs of the brute-force
    /// search, the same on every path: spheres and spherocylinders, boxes of two to seven
    /// cells per axis (a cell met twice; differences taken raw), sheared offsets.
    #[test]
    fn every_path_lists_the_pairs_of_a_brute_force_search() {
        let skin = 0.3;
        for (ar, n, copies) in [(0.0, 300, [1, 1, 1]), (0.5, 250, [2, 1, 2]), (2.0, 200, [1, 1, 1]), (1.0, 120, [3, 2, 2])] {
            let (one, bx) = prepare_random(&PrepareParams {
                n,
                aspect_ratio: ar,
                phi: 0.5,
                seed: 3,
                ..Default::default()
            })
            .unwrap();
            let (state, bx) = replicate(&one, &bx, copies).unwrap();
            for frac in [0.0, 0.37, 0.81] {
                let bx = bx.with_offset(frac * bx.lengths()[0]);
                let (expected, borderline) = brute_force(&state, &bx, skin);
                assert!(!expected.is_empty() && borderline.len() <= 2);
                let mut first: Option<Vec<(u32, u32)>> = None;
                for path in SimdPath::available() {
                    let mut list = NeighborList::new(skin);
                    list.build_with(&state, &bx, path);
                    let pairs: Vec<(u32, u32)> = list.pairs().collect();
                    let found: Vec<(u32, u32)> = pairs.iter().copied().filter(|p| !borderline.contains(p)).collect();
                    let missing: Vec<_> = expected.iter().filter(|p| !found.contains(p)).collect();
                    let extra: Vec<_> = found.iter().filter(|p| !expected.contains(p)).collect();
                    assert!(
                        missing.is_empty() && extra.is_empty(),
                        "AR {ar}, copies {copies:?}, offset {frac} Lx, {path}: missing {missing:?}, extra {extra:?}"
                    );
                    match &first {
                        Some(f) => assert_eq!(&pairs, f, "AR {ar}: {path} lists other pairs"),
                        None => first = Some(pairs),
                    }
                }
            }
        }
    }
}
