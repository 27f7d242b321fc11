//! Extended XYZ export of a run's snapshots, for OVITO.
//!
//! One frame per snapshot. The comment line carries the standard triclinic cell of the
//! Lees-Edwards box as `Lattice` (rows `a = (Lx, 0, 0)`, `b = (tilt, Ly, 0)`, `c = (0, 0, Lz)`,
//! the tilt being the offset brought into `[-Lx/2, Lx/2)`, as in the run file's `box/edges`),
//! `Origin`, `pbc`, `Time` and `step`; positions are moved by lattice vectors into that cell,
//! so every particle lies inside the drawn cell. Columns: `species` (`small`, `big`: names no
//! reader takes for chemical elements), `pos`, `orientation` as OVITO's quaternion order
//! `x y z w`, `aspherical_shape` as `(radius, radius, spine length)`: OVITO's spherocylinder
//! shape takes the radius from X and the cylinder length from Z, along the body z axis, which
//! is the spine axis here. Select the "Spherocylinder" shape in OVITO's Particles visual element
//! to see capsules.

use std::io::Write;
use std::path::Path;

use spherocyl_core::domain::wrap_into_cell;

use super::IoResult;
use super::export::{export_file, for_each_frame};
pub use super::export::read_cell;

/// Writes every snapshot of the run file `input` as extended XYZ to the file `output`
/// ([`export_file`]: replaced atomically, never the run file itself). Returns the number of
/// frames.
pub fn export_xyz_file(input: &Path, output: &Path, force: bool) -> IoResult<usize> {
    export_file(input, output, force, export_xyz)
}

/// Writes every snapshot of the run file `input` as extended XYZ to `out`. Returns the number
/// of frames.
pub fn export_xyz(input: &Path, out: &mut dyn Write) -> IoResult<usize> {
    for_each_frame(input, |f| {
        let n = f.diameter.len();
        let cell = &f.cell;
        writeln!(out, "{n}")?;
        writeln!(
            out,
            "Lattice=\"{} 0 0 {} {} 0 0 0 {}\" Origin=\"0 0 0\" pbc=\"T T T\" \
             Properties=species:S:1:pos:R:3:orientation:R:4:aspherical_shape:R:3:velo:R:3 \
             Time={} step={}",
            cell[0][0], cell[1][0], cell[1][1], cell[2][2], f.time, f.step
        )?;
        let (pos, q, v) = (&f.position, &f.orientation, &f.velocity);
        for i in 0..n {
            let r = 0.5 * f.diameter[i];
            let p = wrap_into_cell([pos[3 * i], pos[3 * i + 1], pos[3 * i + 2]], cell);
            writeln!(
                out,
                "{} {} {} {} {} {} {} {} {} {} {} {} {} {}",
                if f.species[i] == 0 { SMALL } else { BIG },
                p[0],
                p[1],
                p[2],
                q[4 * i + 1],
                q[4 * i + 2],
                q[4 * i + 3],
                q[4 * i],
                r,
                r,
                f.length[i],
                v[3 * i],
                v[3 * i + 1],
                v[3 * i + 2],
            )?;
        }
        Ok(())
    })
}

/// The species name of the small particles in the export.
pub const SMALL: &str = "small";
/// The species name of the big particles in the export.
pub const BIG: &str = "big";

