//! Verlet list with a skin, carrying the tangential history of each pair across rebuilds.

use nalgebra::Vector3;
use rayon::prelude::*;

use super::cell_list::CellList;
use crate::buffers::resize_snug;
use crate::domain::LeesEdwardsBox;
use crate::geometry::distance_segment_segment_rel;
use crate::state::ParticleState;

/// Particles per parallel chunk of a list build.
pub const BUILD_CHUNK: usize = 256;

/// The [`NeighborList::wake`] of a pair that touched when last tested: below every budget,
/// and the mark that its history may be nonzero.
pub(crate) const TOUCHING: f32 = -1.0;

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
        self.wake.iter().filter(|&&w| budget < f64::from(w)).count()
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
    /// `reference` at the build.
    #[inline(always)]
    pub(crate) fn end_displacement2_of(
        d: &Vector3<f64>,
        axis: &Vector3<f64>,
        reference: &Vector3<f64>,
        length: f64,
    ) -> f64 {
        let tip = (axis - reference) * (0.5 * length);
        (d + tip).norm_squared().max((d - tip).norm_squared())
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

    /// Rebuilds the list from the current state, keeping the history of pairs still listed.
    /// The rows are found in parallel chunks of [`BUILD_CHUNK`] particles; the list does not
    /// depend on the chunks or the thread count.
    pub fn build(&mut self, state: &ParticleState, bx: &LeesEdwardsBox) {
        let n = state.len();
        let skin = self.skin;
        self.range = Self::interaction_range(state, skin);
        self.cells.build(&state.position, bx, self.range);
        let cells = &self.cells;
        let spheres = state.length.iter().all(|&l| l == 0.0);
        // Rows in chunks of consecutive particles, each chunk's rows one after the other in
        // one array (a scratch row reused, no allocation per particle).
        let chunks: Vec<(Vec<u32>, Vec<u32>)> = (0..n.div_ceil(BUILD_CHUNK))
            .into_par_iter()
            .map(|c| {
                let rows = c * BUILD_CHUNK..((c + 1) * BUILD_CHUNK).min(n);
                let mut partners = Vec::new();
                let mut ends = Vec::with_capacity(rows.len());
                let mut row = Vec::new();
                for i in rows {
                    row.clear();
                    let ri = state.position[i];
                    let (hi, radi) = (0.5 * state.length[i], 0.5 * state.diameter[i]);
                    cells.for_each_candidate(&ri, bx, |cell, raw| {
                        // Only partners after i: a cell's particles are in index order, and in
                        // the engine's (Morton) order most cells lie wholly before or after i.
                        let later = match (cell.first(), cell.last()) {
                            (_, Some(&last)) if last as usize <= i => return,
                            (Some(&first), _) if first as usize > i => cell,
                            _ => &cell[cell.partition_point(|&j| j as usize <= i)..],
                        };
                        for &j in later {
                            let j = j as usize;
                            // The same bits as the minimum image where the cell says so.
                            let dr = ri - state.position[j];
                            let d = if raw { dr } else { bx.minimum_image(&dr).0 };
                            let (hj, radj) = (0.5 * state.length[j], 0.5 * state.diameter[j]);
                            let cut = radi + radj + skin;
                            let near = if spheres {
                                d.norm_squared() < cut * cut
                            } else {
                                let reach = cut + hi + hj;
                                d.norm_squared() < reach * reach
                                    && distance_segment_segment_rel(
                                        &d,
                                        &state.axis[i],
                                        hi,
                                        &state.axis[j],
                                        hj,
                                    ) < cut
                            };
                            if near {
                                row.push(j as u32);
                            }
                        }
                    });
                    row.sort_unstable();
                    row.dedup();
                    partners.extend_from_slice(&row);
                    ends.push(partners.len() as u32);
                }
                (partners, ends)
            })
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
