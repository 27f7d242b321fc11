//! A cell list over the Lees-Edwards box, used to build the Verlet list in O(N).

use nalgebra::Vector3;

use crate::domain::LeesEdwardsBox;

/// Particles binned into cells at least `width` wide, by counting sort.
#[derive(Debug, Clone, Default)]
pub struct CellList {
    dims: [usize; 3],
    widths: [f64; 3],
    /// `start[c]..start[c + 1]` indexes `particles` for cell `c`.
    start: Vec<u32>,
    particles: Vec<u32>,
}

/// Cells per axis of a grid over `lengths` with cells no narrower than `min_width`, for `n`
/// particles: as many as fit, but never more than [`max_cells`]`(n)` in all (a dilute system
/// gets wider cells instead of a grid far larger than its particles). Every count is at
/// least 1.
pub fn cell_dims(lengths: [f64; 3], min_width: f64, n: usize) -> [usize; 3] {
    let mut dims = lengths.map(|l| (l / min_width).floor().clamp(1.0, 1e15));
    let cap = max_cells(n) as f64;
    // Cut the longest axis in proportion until the grid fits the cap (each cut leaves the
    // product at most the cap, or the axis at 1: three cuts at most).
    loop {
        let total: f64 = dims.iter().product();
        if total <= cap {
            break;
        }
        let d = (0..3)
            .max_by(|&a, &b| dims[a].total_cmp(&dims[b]))
            .expect("three axes");
        dims[d] = (dims[d] * cap / total).floor().max(1.0);
    }
    dims.map(|x| x as usize)
}

/// Most cells of a grid for `n` particles: `2 n + 64` (memory O(N) whatever the box).
pub fn max_cells(n: usize) -> usize {
    2 * n + 64
}

impl CellList {
    /// Bins `positions` (inside `bx`) into cells no narrower than `min_width`
    /// ([`cell_dims`]).
    pub fn build(&mut self, positions: &[Vector3<f64>], bx: &LeesEdwardsBox, min_width: f64) {
        let lengths = bx.lengths();
        self.dims = cell_dims(lengths, min_width, positions.len());
        for d in 0..3 {
            self.widths[d] = lengths[d] / self.dims[d] as f64;
        }
        let ncell = self.dims.iter().product::<usize>();
        self.start.clear();
        self.start.resize(ncell + 1, 0);
        let cells: Vec<u32> = positions.iter().map(|r| self.cell_of(r) as u32).collect();
        for &c in &cells {
            self.start[c as usize + 1] += 1;
        }
        for c in 0..ncell {
            self.start[c + 1] += self.start[c];
        }
        let mut fill = self.start.clone();
        self.particles.clear();
        self.particles.resize(positions.len(), 0);
        for (i, &c) in cells.iter().enumerate() {
            self.particles[fill[c as usize] as usize] = i as u32;
            fill[c as usize] += 1;
        }
    }

    #[inline]
    fn coord(&self, x: f64, d: usize) -> usize {
        ((x / self.widths[d]).floor().max(0.0) as usize).min(self.dims[d] - 1)
    }

    #[inline]
    fn cell_of(&self, r: &Vector3<f64>) -> usize {
        self.index(self.coord(r.x, 0), self.coord(r.y, 1), self.coord(r.z, 2))
    }

    #[inline]
    fn index(&self, cx: usize, cy: usize, cz: usize) -> usize {
        (cx * self.dims[1] + cy) * self.dims[2] + cz
    }

    /// Calls `f(particles, raw)` for every cell that can hold a Lees-Edwards image of any
    /// point within one cell width of `r` (a cell possibly more than once when a dimension has
    /// fewer than three cells), with the cell's particles in increasing index order, and `raw`
    /// true where the plain difference `r - r_j` of every particle of the cell is already its
    /// minimum image, bit for bit: the cell was reached without crossing a boundary and every
    /// axis has at least [`MIN_RAW_CELLS`] cells, so that the difference is below 0.4 of the
    /// box on each axis. Inlined, so that the caller's test of the candidates is compiled for
    /// the caller's instruction-set path (1.1x per list build at N = 1000, AR 0 and 2).
    #[inline(always)]
    pub fn for_each_candidate(
        &self,
        r: &Vector3<f64>,
        bx: &LeesEdwardsBox,
        mut f: impl FnMut(&[u32], bool),
    ) {
        let [nx, ny, nz] = self.dims.map(|n| n as i64);
        let lx = bx.lengths()[0];
        let raw_grid = self.dims.iter().all(|&d| d >= MIN_RAW_CELLS);
        let cy0 = self.coord(r.y, 1) as i64;
        let cz0 = self.coord(r.z, 2) as i64;
        // The three z cells, wrapped, and whether each is inside the box.
        let zs = [-1, 0, 1].map(|dz| (wrap_cell(cz0 + dz, nz), (0..nz).contains(&(cz0 + dz))));
        for dy in -1..=1_i64 {
            let cy = cy0 + dy;
            // Images across the sheared boundary are shifted in x by the offset.
            let x = if cy < 0 {
                (r.x + bx.offset()).rem_euclid(lx)
            } else if cy >= ny {
                (r.x - bx.offset()).rem_euclid(lx)
            } else {
                r.x
            };
            let inside_y = (0..ny).contains(&cy);
            let cy = wrap_cell(cy, ny);
            let cx0 = self.coord(x, 0) as i64;
            for dx in -1..=1_i64 {
                let inside_xy = inside_y && (0..nx).contains(&(cx0 + dx));
                let cx = wrap_cell(cx0 + dx, nx);
                for &(cz, inside_z) in &zs {
                    let c = self.index(cx, cy, cz);
                    let raw = raw_grid && inside_xy && inside_z;
                    f(&self.particles[self.start[c] as usize..self.start[c + 1] as usize], raw);
                }
            }
        }
    }
}

/// Cell `c` of an axis of `n` cells wrapped into `0..n`, for `c` in `-1..=n` (what
/// `rem_euclid` gives there, without its integer division).
#[inline(always)]
fn wrap_cell(c: i64, n: i64) -> usize {
    (if c < 0 {
        c + n
    } else if c >= n {
        c - n
    } else {
        c
    }) as usize
}

/// Fewest cells per axis for [`CellList::for_each_candidate`] to call a cell's
/// differences raw: two particles in neighbouring cells are less than two cell widths apart,
/// below 0.4 of the box with five cells, where the minimum image subtracts nothing.
pub const MIN_RAW_CELLS: usize = 5;

/// Spreads the low 21 bits of `x` three bits apart (bit `b` goes to bit `3 b`).
#[inline]
fn spread_bits3(x: u64) -> u64 {
    let mut x = x & 0x1f_ffff;
    x = (x | x << 32) & 0x001f_0000_0000_ffff;
    x = (x | x << 16) & 0x001f_0000_ff00_00ff;
    x = (x | x << 8) & 0x100f_00f0_0f00_f00f;
    x = (x | x << 4) & 0x10c3_0c30_c30c_30c3;
    x = (x | x << 2) & 0x1249_2492_4924_9249;
    x
}

/// The Morton (Z-order) code of cell `(cx, cy, cz)`: its coordinates' bits interleaved, so
/// that cells close in space are mostly close on the curve (coordinates beyond 2^21 - 1 are
/// clamped, which keeps the order valid and only less local).
#[inline]
pub fn morton_code(c: [usize; 3]) -> u64 {
    let m = |x: usize| spread_bits3((x as u64).min(0x1f_ffff));
    m(c[0]) << 2 | m(c[1]) << 1 | m(c[2])
}

/// The particles in space-filling-curve order: binned into the cells of a grid at least
/// `min_width` wide (the grid of [`cell_dims`]), cells visited along the Morton curve, the
/// particles of one cell in index order. Entry `k` is the index of the `k`-th particle on the
/// curve. The same positions give the same order.
pub fn morton_order(positions: &[Vector3<f64>], bx: &LeesEdwardsBox, min_width: f64) -> Vec<u32> {
    let lengths = bx.lengths();
    let dims = cell_dims(lengths, min_width, positions.len());
    let widths = [0, 1, 2].map(|d| lengths[d] / dims[d] as f64);
    let coord = |x: f64, d: usize| ((x / widths[d]).floor().max(0.0) as usize).min(dims[d] - 1);
    let mut keyed: Vec<(u64, u32)> = positions
        .iter()
        .enumerate()
        .map(|(i, r)| (morton_code([coord(r.x, 0), coord(r.y, 1), coord(r.z, 2)]), i as u32))
        .collect();
    // The keys are distinct (the index breaks ties), so the unstable sort is deterministic.
    keyed.sort_unstable();
    keyed.into_iter().map(|(_, i)| i).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_dilute_grid_stays_within_its_cap() {
        // A dense box: every cell that fits.
        assert_eq!(cell_dims([30.0, 30.0, 30.0], 3.0, 1000), [10, 10, 10]);
        // Four particles in a box of 1e4 (a 3e12-cell grid) or 1e300: at most 72 cells.
        for l in [1e4, 1e300] {
            let d = cell_dims([l; 3], 3.0, 4);
            assert!(d.iter().product::<usize>() <= max_cells(4) && d.iter().all(|&k| k >= 1), "{d:?}");
            assert!(d.iter().all(|&k| l / k as f64 >= 3.0));
        }
        assert_eq!(cell_dims([2.0, 50.0, 2.0], 3.0, 10), [1, 16, 1]);
        // One long axis, two of one cell: no loop over the long one's cells.
        let t0 = std::time::Instant::now();
        let d = cell_dims([1e9, 1e-5, 1e-5], 1e-6, 2);
        assert!(d.iter().product::<usize>() <= max_cells(2) && t0.elapsed().as_secs_f64() < 0.01, "{d:?}");
    }

    #[test]
    fn raw_cells_give_the_minimum_image_bit_for_bit() {
        // A sheared box of 6 x 5 x 7 cells and one of 4 cells on an axis (never raw).
        for (lengths, offset, expect_raw) in [
            ([12.0, 10.0, 14.0], 3.7, true),
            ([12.0, 8.0, 14.0], 11.1, false),
        ] {
            let bx = LeesEdwardsBox::new(lengths, 0.0).unwrap().with_offset(offset);
            let mut x = 0x2545_f491_4f6c_dd1d_u64;
            let mut next = |l: f64| {
                x ^= x << 13;
                x ^= x >> 7;
                x ^= x << 17;
                (x >> 11) as f64 / (1u64 << 53) as f64 * l
            };
            let pos: Vec<Vector3<f64>> = (0..400)
                .map(|_| Vector3::new(next(lengths[0]), next(lengths[1]), next(lengths[2])))
                .collect();
            let mut cells = CellList::default();
            cells.build(&pos, &bx, 2.0);
            let (mut raw_seen, mut other_seen) = (0, 0);
            for r in &pos {
                let mut seen = vec![false; pos.len()];
                cells.for_each_candidate(r, &bx, |cell, raw| {
                    assert!(cell.windows(2).all(|w| w[0] < w[1]), "index order");
                    for &j in cell {
                        seen[j as usize] = true;
                        let d = r - pos[j as usize];
                        if raw {
                            let (m, _) = bx.minimum_image(&d);
                            assert!(d.iter().zip(m.iter()).all(|(a, b)| a.to_bits() == b.to_bits()));
                            raw_seen += 1;
                        } else {
                            other_seen += 1;
                        }
                    }
                });
                // Every particle within the range (2) is a candidate.
                for (j, rj) in pos.iter().enumerate() {
                    if bx.minimum_image(&(r - rj)).0.norm() < 2.0 {
                        assert!(seen[j], "a neighbour within range was not a candidate");
                    }
                }
            }
            assert_eq!(raw_seen > 0, expect_raw, "raw candidates {raw_seen}");
            assert!(other_seen > 0);
        }
    }

    #[test]
    fn morton_codes_interleave_the_coordinates() {
        assert_eq!(morton_code([0, 0, 0]), 0);
        assert_eq!(morton_code([0, 0, 1]), 1);
        assert_eq!(morton_code([0, 1, 0]), 2);
        assert_eq!(morton_code([1, 0, 0]), 4);
        assert_eq!(morton_code([1, 1, 1]), 7);
        assert_eq!(morton_code([2, 0, 0]), 32);
        // Bit b of x lands on bit 3 b + 2, for every b of the 21.
        for b in 0..21 {
            assert_eq!(morton_code([1 << b, 0, 0]), 1 << (3 * b + 2));
            assert_eq!(morton_code([0, 0, 1 << b]), 1 << (3 * b));
        }
        // Clamped beyond 21 bits: still monotone along an axis.
        assert_eq!(morton_code([1 << 22, 0, 0]), morton_code([0x1f_ffff, 0, 0]));
    }

    #[test]
    fn morton_order_is_a_permutation_that_groups_cells() {
        let bx = LeesEdwardsBox::new([8.0, 8.0, 8.0], 0.0).unwrap();
        // A deterministic scatter of 500 points.
        let mut x = 0x9e37_79b9_7f4a_7c15_u64;
        let mut next = || {
            x ^= x << 13;
            x ^= x >> 7;
            x ^= x << 17;
            (x >> 11) as f64 / (1u64 << 53) as f64 * 8.0
        };
        let pos: Vec<Vector3<f64>> = (0..500).map(|_| Vector3::new(next(), next(), next())).collect();
        let order = morton_order(&pos, &bx, 2.0);
        let mut seen = order.clone();
        seen.sort_unstable();
        assert_eq!(seen, (0..500).collect::<Vec<u32>>());
        // Along the curve, the cells (2 wide) never go back, and the eight cells of each
        // 4-wide block are consecutive: the codes of the first half lie in the lower blocks.
        let cell = |r: &Vector3<f64>| [r.x, r.y, r.z].map(|c| (c / 2.0) as usize);
        let codes: Vec<u64> = order.iter().map(|&i| morton_code(cell(&pos[i as usize]))).collect();
        assert!(codes.windows(2).all(|w| w[0] <= w[1]));
        let block = |r: &Vector3<f64>| [r.x, r.y, r.z].map(|c| (c / 4.0) as usize);
        let blocks: Vec<u64> = order.iter().map(|&i| morton_code(block(&pos[i as usize]))).collect();
        assert!(blocks.windows(2).all(|w| w[0] <= w[1]));
        // Within a cell, index order.
        for w in order.windows(2) {
            let (a, b) = (&pos[w[0] as usize], &pos[w[1] as usize]);
            if cell(a) == cell(b) {
                assert!(w[0] < w[1]);
            }
        }
    }
}
