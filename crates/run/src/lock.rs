//! One writer per run file: a run holds an exclusive lock on `<run file>.lock` for as long as
//! it may write the run file or its checkpoint. A second run (or sweep point) aimed at the same
//! file is refused before it touches anything; readers that cannot open a file use the lock to
//! say who holds it. The operating system drops the lock when its process ends, however it ends
//! (SIGKILL included), so a lock never outlives its run. The lock file holds the holder's pid
//! and is removed when the lock is released (a killed run leaves it behind, unlocked and
//! harmless); a lock taken on a file that was removed meanwhile is taken again on the new one.

use std::fs::{File, OpenOptions, TryLockError};
use std::io::{Read, Seek, Write};
use std::path::{Path, PathBuf};

use crate::io::IoError;

/// The lock file of a run file.
pub fn lock_path(run: &Path) -> PathBuf {
    let mut s = run.as_os_str().to_owned();
    s.push(".lock");
    PathBuf::from(s)
}

/// The exclusive lock of one run file, held until dropped.
#[derive(Debug)]
pub struct RunLock {
    _file: File,
    path: PathBuf,
}

/// Why a run file cannot be locked.
#[derive(Debug, thiserror::Error)]
pub enum LockError {
    /// Another process holds it.
    #[error("{run} is in use by another run ({holder}): wait for it to end, or use another file")]
    Busy {
        /// The run file.
        run: PathBuf,
        /// Who holds the lock, as far as its file says.
        holder: String,
    },
    /// The lock file could not be created or locked.
    #[error(transparent)]
    Io(#[from] IoError),
}

impl RunLock {
    /// Takes the lock of `run` without waiting.
    pub fn acquire(run: &Path) -> Result<RunLock, LockError> {
        let path = lock_path(run);
        let fs = |action: &str, source| IoError::Fs {
            path: path.clone(),
            action: action.into(),
            source,
        };
        let mut file = loop {
            let mut file = OpenOptions::new()
                .read(true)
                .write(true)
                .create(true)
                .truncate(false)
                .open(&path)
                .map_err(|e| fs("cannot create the lock file of the run", e))?;
            match file.try_lock() {
                Ok(()) => {}
                Err(TryLockError::WouldBlock) => {
                    return Err(LockError::Busy {
                        run: run.to_path_buf(),
                        holder: holder_of(&mut file),
                    });
                }
                Err(TryLockError::Error(e)) => return Err(fs("cannot lock the run file", e).into()),
            }
            // The lock counts only if the path still names the locked file (its holder may
            // have removed it between our open and our lock).
            if same_file(&file, &path) {
                break file;
            }
        };
        // Who holds it, for the message of whoever comes next.
        let _ = file.set_len(0);
        let _ = file.rewind();
        let _ = write!(file, "process {} on {}", std::process::id(), hostname());
        let _ = file.flush();
        Ok(RunLock { _file: file, path })
    }

    /// The lock file.
    pub fn path(&self) -> &Path {
        &self.path
    }
}

impl Drop for RunLock {
    fn drop(&mut self) {
        // Removed while still locked: whoever opened it meanwhile finds it gone and retries.
        let _ = std::fs::remove_file(&self.path);
    }
}

fn same_file(file: &File, path: &Path) -> bool {
    use std::os::unix::fs::MetadataExt;
    match (file.metadata(), std::fs::metadata(path)) {
        (Ok(a), Ok(b)) => a.dev() == b.dev() && a.ino() == b.ino(),
        _ => false,
    }
}

/// Who holds the lock of `run`, when a live process does (`None` when nobody does, or when
/// there is no lock file).
pub fn holder(run: &Path) -> Option<String> {
    let mut file = File::open(lock_path(run)).ok()?;
    match file.try_lock_shared() {
        Ok(()) => {
            let _ = file.unlock();
            None
        }
        Err(TryLockError::WouldBlock) => Some(holder_of(&mut file)),
        Err(TryLockError::Error(_)) => None,
    }
}

fn holder_of(file: &mut File) -> String {
    // The holder writes its pid right after it takes the lock: wait a moment for it.
    for _ in 0..50 {
        let mut text = String::new();
        let _ = file.rewind();
        let _ = file.read_to_string(&mut text);
        let text = text.trim();
        if !text.is_empty() {
            return text.to_string();
        }
        std::thread::sleep(std::time::Duration::from_millis(2));
    }
    "another process".into()
}

fn hostname() -> String {
    std::fs::read_to_string("/proc/sys/kernel/hostname")
        .map(|s| s.trim().to_string())
        .ok()
        .filter(|s| !s.is_empty())
        .unwrap_or_else(|| "this machine".into())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_second_lock_is_refused_and_released_on_drop() {
        let dir = std::env::temp_dir().join(format!("spherocyl-lock-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let run = dir.join("r.h5");
        let first = RunLock::acquire(&run).unwrap();
        // flock locks belong to open file descriptions: a second open in this process conflicts
        // as another process's would.
        match RunLock::acquire(&run) {
            Err(LockError::Busy { holder, .. }) => {
                assert!(holder.contains(&std::process::id().to_string()), "{holder}")
            }
            other => panic!("the second lock was not refused: {other:?}"),
        }
        assert!(holder(&run).is_some());
        drop(first);
        assert!(holder(&run).is_none() && !lock_path(&run).exists());
        RunLock::acquire(&run).unwrap();
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
