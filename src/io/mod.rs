//! Files: the H5MD run file, checkpoints, and exports.

pub mod checkpoint;
pub mod h5md;
pub mod xyz;

pub use checkpoint::{
    ProtocolState, RunCheckpoint, checkpoint_path, read_checkpoint, write_checkpoint,
};
pub use h5md::{H5mdWriter, IoError, IoResult};
