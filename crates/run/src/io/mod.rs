//! Files: the H5MD run file and its results, checkpoints, and exports. Every name comes from
//! [`crate::schema`].

pub mod checkpoint;
mod element;
pub mod h5md;
pub mod results;
pub mod xyz;

use std::path::{Path, PathBuf};

pub use checkpoint::{ProtocolState, RunCheckpoint, read_checkpoint, write_checkpoint};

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

