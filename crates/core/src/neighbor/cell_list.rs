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

    /// Calls `f(j)` for every particle in the cells that can hold a Lees-Edwards image of any
    /// point within one cell width of `r` (possibly more than once when a dimension has fewer
    /// than three cells).
    pub fn for_each_candidate(
        &self,
        r: &Vector3<f64>,
        bx: &LeesEdwardsBox,
        mut f: impl FnMut(u32),
    ) {
        let [nx, ny, nz] = self.dims.map(|n| n as i64);
        let lx = bx.lengths()[0];
        let cy0 = self.coord(r.y, 1) as i64;
        let cz0 = self.coord(r.z, 2) as i64;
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
            let cy = cy.rem_euclid(ny) as usize;
            let cx0 = self.coord(x, 0) as i64;
            for dx in -1..=1_i64 {
                let cx = (cx0 + dx).rem_euclid(nx) as usize;
                for dz in -1..=1_i64 {
                    let cz = (cz0 + dz).rem_euclid(nz) as usize;
                    let c = self.index(cx, cy, cz);
                    for &j in &self.particles[self.start[c] as usize..self.start[c + 1] as usize] {
                        f(j);
                    }
                }
            }
        }
    }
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
}
