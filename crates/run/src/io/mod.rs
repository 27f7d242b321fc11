//! Files: the H5MD run file and its results, checkpoints, and exports. Every name comes from
//! [`crate::schema`].

pub mod checkpoint;
mod contacts;
mod element;
mod export;
pub mod h5md;
pub mod lammps;
pub mod results;
pub mod xyz;

use std::path::{Path, PathBuf};

pub use checkpoint::{ProtocolState, RunCheckpoint, read_checkpoint, read_state, write_checkpoint, write_state};

pub use element::read_text;
pub use h5md::{H5mdWriter, read_run_config};
pub use results::{Conclusion, RunStats, read_results, results_complete, write_results};
pub use crate::schema::checkpoint_path;

/// Errors of reading and writing run files and checkpoints.
#[derive(Debug, thiserror::Error)]
pub enum IoError {
    /// An HDF5 call failed.
    #[error("{path}: {action}: {source}")]
    Hdf5 {
        /// The file.
        path: PathBuf,
        /// What was being done.
        action: String,
        /// The library's message.
        source: hdf5::Error,
    },
    /// The file is readable but not what was expected.
    #[error("{path}: {message}")]
    Format {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        message: String,
    },
    /// A filesystem operation failed.
    #[error("{path}: {action}: {source}")]
    Fs {
        /// The file.
        path: PathBuf,
        /// What was being done.
        action: String,
        /// The OS error.
        source: std::io::Error,
    },
}

/// Result of this module.
pub type IoResult<T> = Result<T, IoError>;

pub(crate) trait Ctx<T> {
    fn ctx(self, path: &Path, action: &str) -> IoResult<T>;
}

impl<T> Ctx<T> for hdf5::Result<T> {
    fn ctx(self, path: &Path, action: &str) -> IoResult<T> {
        self.map_err(|source| IoError::Hdf5 {
            path: path.to_path_buf(),
            action: action.to_string(),
            source,
        })
    }
}


/// Makes the finished temporary file `tmp` the file `dest`: syncs it, renames it over `dest`
/// (atomic: a reader or a crash sees the old file or the new one, never a mix) and syncs the
/// directory so that the rename survives a power cut. `what` names the file in errors.
pub fn replace_atomically(tmp: &Path, dest: &Path, what: &str) -> IoResult<()> {
    let fs = |path: &Path, action: String, source| IoError::Fs {
        path: path.to_path_buf(),
        action,
        source,
    };
    std::fs::File::open(tmp)
        .and_then(|f| f.sync_all())
        .map_err(|e| fs(tmp, format!("cannot sync the new {what} (disk full?)"), e))?;
    std::fs::rename(tmp, dest).map_err(|e| fs(dest, format!("cannot move the new {what} into place"), e))?;
    let dir = dest.parent().filter(|d| !d.as_os_str().is_empty()).unwrap_or(Path::new("."));
    if let Ok(d) = std::fs::File::open(dir) {
        let _ = d.sync_all();
    }
    Ok(())
}

/// A temporary path beside `path` for a file that will replace it (unique to this process).
pub fn temporary_beside(path: &Path, tag: &str) -> PathBuf {
    let mut s = path.as_os_str().to_owned();
    s.push(format!(".{tag}-{}", std::process::id()));
    PathBuf::from(s)
}
