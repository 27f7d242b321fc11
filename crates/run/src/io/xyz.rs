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

use hdf5::File;
use spherocyl_core::domain::{triclinic_cell, wrap_into_cell};

use super::h5md::read_row;
use crate::schema::{box_path, h5, particle_path};
use super::{Ctx, IoError, IoResult};

/// Writes every snapshot of the run file `input` as extended XYZ to the file `output`, which is
/// replaced atomically: a failing export leaves an existing `output` as it was and no partial
/// file behind, and `output` may not be `input` itself. Returns the number of frames.
pub fn export_xyz_file(input: &Path, output: &Path, force: bool) -> IoResult<usize> {
    if same_path(input, output) {
        return Err(IoError::Format {
            path: output.to_path_buf(),
            message: "the export would replace the run file it reads: give another --out".into(),
        });
    }
    if !force && precious(output) {
        return Err(IoError::Format {
            path: output.to_path_buf(),
            message: "holds an HDF5 file, a checkpoint or a lock, not an export: give another --out (--force replaces it)".into(),
        });
    }
    // The input first: nothing is created for a file that is not a run.
    super::read_run_config(input)?;
    let tmp = super::temporary_beside(output, "export");
    let result = (|| -> IoResult<usize> {
        let f = std::fs::File::create(&tmp).map_err(|source| IoError::Fs {
            path: output.to_path_buf(),
            action: "cannot create the export".into(),
            source,
        })?;
        let mut w = std::io::BufWriter::new(f);
        let frames = export_xyz(input, &mut w)?;
        w.flush().map_err(|source| IoError::Fs {
            path: output.to_path_buf(),
            action: "cannot write the export".into(),
            source,
        })?;
        drop(w);
        crate::faults::point("export.written").map_err(|source| IoError::Fs {
            path: output.to_path_buf(),
            action: "cannot write the export".into(),
            source,
        })?;
        super::replace_atomically(&tmp, output, "export")?;
        Ok(frames)
    })();
    if result.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    result
}

/// Whether `path` holds something an export must not replace unasked: an HDF5 file (a run file,
/// a checkpoint), or a file of a run's (`.checkpoint`, `.lock`).
fn precious(path: &Path) -> bool {
    if !path.exists() {
        return false;
    }
    let ext = path.extension().map(|e| e.to_string_lossy().to_lowercase());
    if matches!(ext.as_deref(), Some("h5" | "hdf5" | "checkpoint" | "lock")) {
        return true;
    }
    let mut head = [0u8; 8];
    std::fs::File::open(path)
        .and_then(|mut f| std::io::Read::read_exact(&mut f, &mut head))
        .is_ok_and(|_| &head == b"\x89HDF\r\n\x1a\n")
}

/// Whether two paths name the same file (or would: `output` need not exist yet).
fn same_path(a: &Path, b: &Path) -> bool {
    let canon = |p: &Path| -> Option<std::path::PathBuf> {
        if let Ok(c) = p.canonicalize() {
            return Some(c);
        }
        let parent = p.parent().filter(|d| !d.as_os_str().is_empty()).unwrap_or(Path::new("."));
        Some(parent.canonicalize().ok()?.join(p.file_name()?))
    };
    match (canon(a), canon(b)) {
        (Some(x), Some(y)) => x == y,
        _ => a == b,
    }
}

/// Writes every snapshot of the run file `input` as extended XYZ to `out`. Returns the number
/// of frames.
pub fn export_xyz(input: &Path, out: &mut dyn Write) -> IoResult<usize> {
    let file = File::open(input).ctx(input, "cannot open the run file")?;
    let fs_err = |source: std::io::Error| IoError::Fs {
        path: input.to_path_buf(),
        action: "cannot write the XYZ output".into(),
        source,
    };
    let frames = file
        .dataset(&particle_path("position", h5::STEP))
        .ctx(
            input,
            "not a spherocyl run file (no particles/all/position)",
        )?
        .shape()[0];
    let steps: Vec<i64> = file
        .dataset(&particle_path("position", h5::STEP))
        .and_then(|d| d.read_raw())
        .ctx(input, "cannot read snapshot steps")?;
    let times: Vec<f64> = file
        .dataset(&particle_path("position", h5::TIME))
        .and_then(|d| d.read_raw())
        .ctx(input, "cannot read snapshot times")?;
    for k in 0..frames {
        let read =
            |name: &str| read_row::<f64>(&file, name, k).ctx(input, &format!("cannot read {name}"));
        let pos = read("position")?;
        let q = read("orientation")?;
        let d = read("diameter")?;
        let l = read("length")?;
        let v = read("velocity")?;
        let species = read_row::<i32>(&file, "species", k).ctx(input, "cannot read species")?;
        let cell = read_cell(&file, k).ctx(input, "cannot read the box")?;
        let n = d.len();
        writeln!(out, "{n}").map_err(fs_err)?;
        writeln!(
            out,
            "Lattice=\"{} 0 0 {} {} 0 0 0 {}\" Origin=\"0 0 0\" pbc=\"T T T\" \
             Properties=species:S:1:pos:R:3:orientation:R:4:aspherical_shape:R:3:velo:R:3 \
             Time={} step={}",
            cell[0][0], cell[1][0], cell[1][1], cell[2][2], times[k], steps[k]
        )
        .map_err(fs_err)?;
        for i in 0..n {
            let r = 0.5 * d[i];
            let p = wrap_into_cell([pos[3 * i], pos[3 * i + 1], pos[3 * i + 2]], &cell);
            writeln!(
                out,
                "{} {} {} {} {} {} {} {} {} {} {} {} {} {}",
                if species[i] == 0 { SMALL } else { BIG },
                p[0],
                p[1],
                p[2],
                q[4 * i + 1],
                q[4 * i + 2],
                q[4 * i + 3],
                q[4 * i],
                r,
                r,
                l[i],
                v[3 * i],
                v[3 * i + 1],
                v[3 * i + 2],
            )
            .map_err(fs_err)?;
        }
    }
    Ok(frames)
}

/// The species name of the small particles in the export.
pub const SMALL: &str = "small";
/// The species name of the big particles in the export.
pub const BIG: &str = "big";

/// The triclinic cell (rows) of snapshot `k`: `box/edges` as written, or, in a file of an
/// earlier version that holds the lengths only, the cell of those lengths and the offset.
pub fn read_cell(file: &File, k: usize) -> hdf5::Result<[[f64; 3]; 3]> {
    let e = file.dataset(&box_path(h5::EDGES, h5::VALUE))?;
    if e.ndim() == 3 {
        let m = e.read_slice::<f64, _, ndarray::Ix2>(ndarray::s![k, .., ..])?;
        return Ok(std::array::from_fn(|r| std::array::from_fn(|c| m[[r, c]])));
    }
    let l = e.read_slice::<f64, _, ndarray::Ix1>(ndarray::s![k, ..])?;
    let offset = file
        .dataset(&box_path(h5::OFFSET, h5::VALUE))?
        .read_slice::<f64, _, ndarray::Ix1>(ndarray::s![k..k + 1])?[0];
    Ok(triclinic_cell([l[0], l[1], l[2]], offset))
}
