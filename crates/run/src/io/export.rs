//! What every export of a run's snapshots shares: the atomic, refusing file replacement and
//! the reading of one snapshot as plain arrays with its standard triclinic cell.

use std::io::Write;
use std::path::Path;

use hdf5::File;
use spherocyl_core::domain::triclinic_cell;

use super::h5md::read_row;
use super::{Ctx, IoError, IoResult};
use crate::schema::{box_path, h5, particle_path};

/// Writes every snapshot of the run file `input` with `writer` (an export format's) to the file
/// `output`, which is replaced atomically: a failing export leaves an existing `output` as it
/// was and no partial file behind, and `output` may not be `input` itself. Returns the number
/// of frames.
pub fn export_file(
    input: &Path,
    output: &Path,
    force: bool,
    writer: fn(&Path, &mut dyn Write) -> IoResult<usize>,
) -> IoResult<usize> {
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
        let frames = writer(input, &mut w)?;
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

/// One snapshot of a run file as plain arrays (flat, row-major), with its triclinic cell.
pub(crate) struct Frame {
    pub step: i64,
    pub time: f64,
    pub cell: [[f64; 3]; 3],
    pub position: Vec<f64>,
    pub orientation: Vec<f64>,
    pub velocity: Vec<f64>,
    pub diameter: Vec<f64>,
    pub length: Vec<f64>,
    pub species: Vec<i32>,
}

/// The snapshots of the run file `input`, one [`Frame`] at a time.
pub(crate) fn for_each_frame(
    input: &Path,
    mut f: impl FnMut(&Frame) -> Result<(), std::io::Error>,
) -> IoResult<usize> {
    let file = File::open(input).ctx(input, "cannot open the run file")?;
    let steps: Vec<i64> = file
        .dataset(&particle_path("position", h5::STEP))
        .ctx(input, "not a spherocyl run file (no particles/all/position)")?
        .read_raw()
        .ctx(input, "cannot read snapshot steps")?;
    let times: Vec<f64> = file
        .dataset(&particle_path("position", h5::TIME))
        .and_then(|d| d.read_raw())
        .ctx(input, "cannot read snapshot times")?;
    for k in 0..steps.len() {
        let read =
            |name: &str| read_row::<f64>(&file, name, k).ctx(input, &format!("cannot read {name}"));
        let frame = Frame {
            step: steps[k],
            time: times[k],
            cell: read_cell(&file, k).ctx(input, "cannot read the box")?,
            position: read("position")?,
            orientation: read("orientation")?,
            velocity: read("velocity")?,
            diameter: read("diameter")?,
            length: read("length")?,
            species: read_row::<i32>(&file, "species", k).ctx(input, "cannot read species")?,
        };
        f(&frame).map_err(|source| IoError::Fs {
            path: input.to_path_buf(),
            action: "cannot write the export".into(),
            source,
        })?;
    }
    Ok(steps.len())
}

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
