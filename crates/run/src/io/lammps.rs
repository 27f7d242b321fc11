//! LAMMPS dump export of a run's snapshots (the text `dump custom` format), which OVITO,
//! LAMMPS' own tools and the LIGGGHTS and LAMMPS post-processing scripts read.
//!
//! One frame per snapshot: `ITEM: TIMESTEP` (the snapshot's step), the particle count, and the
//! standard triclinic cell of the Lees-Edwards box as LAMMPS' tilted box (`xy` the tilt in
//! `[-Lx/2, Lx/2)`, `xz = yz = 0`, the bounds padded by the tilt as LAMMPS writes them), then
//! one line per particle, inside the cell: `id` (1-based, the run's order), `type` (1 small,
//! 2 big), `x y z`, `vx vy vz`, `quatw quati quatj quatk` (the unit quaternion rotating the
//! body z axis onto the spine), `shapex shapey shapez`, `diameter`, `length`.
//!
//! `shapex shapey shapez` = `(D, D, 2 L)`: OVITO halves the shape columns of a LAMMPS dump
//! (LAMMPS' ellipsoid shapes are diameters, OVITO's half-axes), and its Spherocylinder shape
//! takes the radius from x and the spine length from z, so OVITO draws the capsules as they
//! are once that shape is chosen. `diameter` and `length` carry D and the spine length L as
//! they are, for any other reader.

use std::io::Write;
use std::path::Path;

use spherocyl_core::domain::wrap_into_cell;

use super::IoResult;
use super::export::{export_file, for_each_frame};

/// Writes every snapshot of the run file `input` as a LAMMPS dump to the file `output`
/// ([`export_file`]: replaced atomically, never the run file itself). Returns the number of
/// frames.
pub fn export_lammps_file(input: &Path, output: &Path, force: bool) -> IoResult<usize> {
    export_file(input, output, force, export_lammps)
}

/// The `ITEM: BOX BOUNDS` lines of a LAMMPS triclinic box with origin 0, edge lengths
/// `(Lx, Ly, Lz)` of `cell` and tilt `xy`: LAMMPS writes `xlo_bound = xlo + min(0, xy)` and
/// `xhi_bound = xhi + max(0, xy)` (xz = yz = 0 here).
fn box_bounds(cell: &[[f64; 3]; 3]) -> [[f64; 3]; 3] {
    let (lx, xy, ly, lz) = (cell[0][0], cell[1][0], cell[1][1], cell[2][2]);
    [[xy.min(0.0), lx + xy.max(0.0), xy], [0.0, ly, 0.0], [0.0, lz, 0.0]]
}

/// Writes every snapshot of the run file `input` as a LAMMPS dump to `out`. Returns the number
/// of frames.
pub fn export_lammps(input: &Path, out: &mut dyn Write) -> IoResult<usize> {
    for_each_frame(input, |f| {
        let n = f.diameter.len();
        writeln!(out, "ITEM: TIMESTEP\n{}\nITEM: NUMBER OF ATOMS\n{n}", f.step)?;
        writeln!(out, "ITEM: BOX BOUNDS xy xz yz pp pp pp")?;
        for row in box_bounds(&f.cell) {
            writeln!(out, "{} {} {}", row[0], row[1], row[2])?;
        }
        writeln!(
            out,
            "ITEM: ATOMS id type x y z vx vy vz quatw quati quatj quatk shapex shapey shapez diameter length"
        )?;
        let (pos, q, v) = (&f.position, &f.orientation, &f.velocity);
        for i in 0..n {
            let p = wrap_into_cell([pos[3 * i], pos[3 * i + 1], pos[3 * i + 2]], &f.cell);
            let (d, l) = (f.diameter[i], f.length[i]);
            writeln!(
                out,
                "{} {} {} {} {} {} {} {} {} {} {} {} {} {} {} {} {}",
                i + 1,
                f.species[i] + 1,
                p[0],
                p[1],
                p[2],
                v[3 * i],
                v[3 * i + 1],
                v[3 * i + 2],
                q[4 * i],
                q[4 * i + 1],
                q[4 * i + 2],
                q[4 * i + 3],
                d,
                d,
                2.0 * l,
                d,
                l,
            )?;
        }
        Ok(())
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bounds_pad_the_x_range_by_the_tilt_as_lammps_does() {
        let cell = [[10.0, 0.0, 0.0], [-3.0, 8.0, 0.0], [0.0, 0.0, 6.0]];
        assert_eq!(box_bounds(&cell), [[-3.0, 10.0, -3.0], [0.0, 8.0, 0.0], [0.0, 6.0, 0.0]]);
        let cell = [[10.0, 0.0, 0.0], [2.5, 8.0, 0.0], [0.0, 0.0, 6.0]];
        // LAMMPS recovers xlo = xlo_bound - min(0, xy) = 0 and xhi = xhi_bound - max(0, xy).
        let b = box_bounds(&cell);
        assert_eq!((b[0][0] - 0.0_f64.min(2.5), b[0][1] - 2.5_f64.max(0.0)), (0.0, 10.0));
    }
}
