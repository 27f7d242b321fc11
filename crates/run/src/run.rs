//! Protocol runs: a run file from a configuration (or from its checkpoint), driven to its end
//! by [`crate::driver::drive`]: the preparation, the protocol in chunks, checkpoints on the
//! wall-clock interval and on an interrupt, and the results.
//!
//! What a run promises about its files (docs/reliability.md):
//! - every check that can refuse it ([`crate::preflight`]) is made before any file is touched;
//! - one process at a time writes a run file ([`crate::lock`]);
//! - an existing run file is replaced only when nothing would be lost (an unfinished run that
//!   never checkpointed), or when the caller asks (`overwrite`); the new file is laid out and
//!   its system prepared beside it, then moved into place in one rename;
//! - a checkpoint carries the run file as it stood, so that `resume` rebuilds a run file that a
//!   crash or a full disk damaged, and is refused when it is damaged or another run's.

use std::path::Path;
use std::time::Instant;

use spherocyl_core::protocol::{CompressRun, ShearRun};
use spherocyl_core::Simulation;

use crate::backend::Backend;
use crate::config::{Config, ProtocolKind};
use crate::driver::{Interrupt, Job, Outcome, drive};
use crate::engine::RunEngine;
use crate::error::RunError;
use crate::io::{
    Conclusion, H5mdWriter, IoError, ProtocolState, RunCheckpoint, RunStats, checkpoint_path,
    read_checkpoint, read_run_config, replace_atomically, results_complete, temporary_beside,
    write_checkpoint, write_results,
};
use crate::lock::RunLock;
use crate::progress::{Progress, ProgressSink};

/// Options of a run that are not part of its physics.
#[derive(Debug, Clone, Default)]
pub struct RunOptions {
    /// What asks the run to checkpoint and stop.
    pub interrupt: Interrupt,
    /// The engine (the results do not depend on it beyond rounding; see docs/gpu.md).
    pub backend: Backend,
    /// GPU backend: slots of each neighbour row (`None`: sized from the initial lists). A run
    /// stopped by a row overflow continues from its checkpoint with a larger value.
    pub row_capacity: Option<u32>,
    /// Replace a run file that holds a finished or a checkpointed run (`--force`).
    pub overwrite: bool,
}

/// A run in progress: its configuration, engine, protocol state and run file.
pub struct Running {
    /// The protocol.
    pub kind: ProtocolKind,
    /// Its configuration.
    pub config: Config,
    /// The configuration as stored in the run file.
    pub config_toml: String,
    /// The engine.
    pub sim: RunEngine,
    /// Where the protocol stands.
    pub protocol: ProtocolState,
    /// The run file.
    pub writer: H5mdWriter,
    /// Wall-clock seconds spent stepping (every session).
    pub wall_seconds: f64,
    /// Steps timed in `wall_seconds`.
    pub timed_steps: u64,
    /// What ran it, when not `sim`'s own backend (a batched GPU ensemble keeps CPU mirrors).
    pub backend_label: Option<String>,
    /// The lock of the run file, held while the run lives.
    pub lock: RunLock,
}

/// Whether the existing run file at `path` may be replaced by a new run: refused when it holds
/// a finished run, a checkpointed one (its checkpoint alone counts: `resume` rebuilds the file
/// from it), or anything that is not a readable run file, unless `overwrite`.
fn may_replace(path: &Path, overwrite: bool) -> Result<(), RunError> {
    if overwrite {
        return Ok(());
    }
    let exists = |what: &str, advice: String| RunError::Exists {
        path: path.to_path_buf(),
        what: what.into(),
        advice,
    };
    let force = "--force (overwrite=True in Python) replaces it";
    let resume = format!("continue it with `spherocyl resume {}`", path.display());
    if checkpoint_path(path).exists() {
        let what = if path.exists() {
            "an interrupted run with a checkpoint"
        } else {
            "nothing, but its checkpoint is there (`resume` rebuilds the run file from it)"
        };
        return Err(exists(what, format!("{resume}; {force}")));
    }
    if !path.exists() {
        return Ok(());
    }
    if read_run_config(path).is_err() {
        return Err(exists(
            "something that is not a readable spherocyl run file",
            format!("choose another output path; {force}"),
        ));
    }
    if results_complete(path) {
        return Err(exists(
            "a finished run",
            format!("choose another output path; {force}"),
        ));
    }
    Ok(())
}

/// Removes what an earlier process of this run file left when it was killed in the middle of
/// replacing a file (`<run>.new-<pid>`, `<run>.restore-<pid>`, `<run>.checkpoint.tmp`): only
/// called with the run file's lock held, so no live process writes them.
fn remove_leftovers(path: &Path) {
    let (Some(dir), Some(name)) = (path.parent(), path.file_name()) else {
        return;
    };
    let dir = if dir.as_os_str().is_empty() { Path::new(".") } else { dir };
    let name = name.to_string_lossy();
    let Ok(entries) = std::fs::read_dir(dir) else {
        return;
    };
    for e in entries.flatten() {
        let f = e.file_name().to_string_lossy().into_owned();
        let ours = [".new-", ".restore-", ".checkpoint.tmp"]
            .iter()
            .any(|tag| f.strip_prefix(name.as_ref()).is_some_and(|rest| rest.starts_with(tag)));
        if ours {
            let _ = std::fs::remove_file(e.path());
        }
    }
}

/// The directory of `path` must exist (a clearer refusal than the lock file's).
fn check_directory(path: &Path) -> Result<(), RunError> {
    let dir = path.parent().filter(|d| !d.as_os_str().is_empty()).unwrap_or(Path::new("."));
    if dir.is_dir() {
        Ok(())
    } else {
        Err(IoError::Format {
            path: path.to_path_buf(),
            message: format!("the directory {} does not exist", dir.display()),
        }
        .into())
    }
}

/// Removes the checkpoint `c` beside the finished run file `path` if it is this run's own (the
/// same protocol and configuration); another run's is refused and kept. The caller holds the
/// run file's lock.
pub fn remove_stale_checkpoint(path: &Path, c: &RunCheckpoint) -> Result<(), RunError> {
    let (kind, text) = read_run_config(path)?;
    if kind == c.kind && text == c.config_toml {
        let _ = std::fs::remove_file(checkpoint_path(path));
        Ok(())
    } else {
        Err(IoError::Format {
            path: checkpoint_path(path),
            message: "the checkpoint belongs to another run than the finished run file beside it: it is kept; remove it, or put it beside its own run file".into(),
        }
        .into())
    }
}

/// Whether a process other than this one holds a file lock on `path` (HDF5 locks the files it
/// opens).
fn open_elsewhere(path: &Path) -> bool {
    std::fs::File::open(path).is_ok_and(|f| matches!(f.try_lock(), Err(std::fs::TryLockError::WouldBlock)))
}

/// Where a damaged run file is kept: `<run>.damaged-<seconds since 1970>`.
fn damaged_name(path: &Path) -> std::path::PathBuf {
    let t = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_secs());
    let mut s = path.as_os_str().to_owned();
    s.push(format!(".damaged-{t}"));
    s.into()
}

impl Running {
    /// A new run of `kind` with `config`: every check made (before any file is touched), the
    /// run file locked, the new file laid out and the system prepared beside it, then moved
    /// into place; the protocol has not started. `lock` is the run file's lock when the caller
    /// holds it already.
    pub fn create(
        config: &Config,
        kind: ProtocolKind,
        opts: &RunOptions,
        lock: Option<RunLock>,
        sink: &mut dyn ProgressSink,
    ) -> Result<Running, RunError> {
        crate::preflight::check(config, kind, opts.backend)?;
        let path = config.output.path.clone();
        check_directory(&path)?;
        let lock = match lock {
            Some(l) => l,
            None => RunLock::acquire(&path)?,
        };
        may_replace(&path, opts.overwrite)?;
        remove_leftovers(&path);
        let existed_before = path.exists();
        // A run file worth keeping (finished, checkpointed, or not a run) is replaced only once
        // the new run is prepared; anything else is replaced at once, so that a run killed
        // while it prepares leaves a run file that `resume` starts over.
        let keep_until_ready = existed_before && may_replace(&path, false).is_err();
        let mut system = config.system;
        let mut dynamics = config.dynamics;
        if kind == ProtocolKind::Compress {
            system.phi = config.compress.phi_min;
            dynamics.shear_rate = 0.0;
        }
        let config_toml = config.to_toml();
        // Lay the new file out beside the old one first: an unwritable place fails before the
        // preparation, and the old file is untouched until the new one is ready.
        let tmp = temporary_beside(&path, "new");
        let mut writer = match H5mdWriter::create(
            &tmp,
            &config_toml,
            kind.name(),
            system.n,
            kind != ProtocolKind::Compress,
        ) {
            Ok(w) => w,
            Err(e) => {
                let _ = std::fs::remove_file(&tmp);
                return Err(e.into());
            }
        };
        if let Err(source) = crate::faults::point("create.layout") {
            drop(writer);
            let _ = std::fs::remove_file(&tmp);
            return Err(IoError::Fs {
                path: tmp.clone(),
                action: "cannot lay out the run file".into(),
                source,
            }
            .into());
        }
        let place = |writer: &mut H5mdWriter| -> Result<(), RunError> {
            writer.file().flush().map_err(|source| IoError::Hdf5 {
                path: tmp.clone(),
                action: "cannot flush the new run file".into(),
                source,
            })?;
            replace_atomically(&tmp, &path, "run file")?;
            writer.set_path(&path);
            // Committed: the new file holds the place; the old run's checkpoint goes (a kill
            // before this leaves it beside the new file, where `resume` refuses it as another
            // run's, or finds it the same run's).
            let _ = std::fs::remove_file(checkpoint_path(&path));
            let _ = crate::faults::point("create.renamed");
            Ok(())
        };
        if !keep_until_ready {
            if let Err(e) = place(&mut writer) {
                drop(writer);
                let _ = std::fs::remove_file(&tmp);
                return Err(e);
            }
        }
        let ready = (|| -> Result<RunEngine, RunError> {
            crate::faults::point("create.prepare").map_err(|source| IoError::Fs {
                path: path.clone(),
                action: "cannot prepare the run".into(),
                source,
            })?;
            sink.note(&format!(
                "preparing {} particles, AR = {}, phi = {} (seed {})",
                system.n,
                system.aspect_ratio,
                spherocyl_core::compact(system.phi),
                system.seed
            ));
            let (mut state, bx) =
                spherocyl_core::protocol::prepare_random_until(&system, &|| opts.interrupt.requested())
                    .map_err(|e| match e {
                        spherocyl_core::Error::Interrupted { during } => RunError::Interrupted { during },
                        other => other.into(),
                    })?;
            if state.mass() != dynamics.mass {
                state = state.with_mass(dynamics.mass)?;
            }
            RunEngine::new(
                Simulation::with_box(state, bx, dynamics)?,
                opts.backend,
                kind,
                opts.row_capacity,
            )
        })();
        let sim = match ready {
            Ok(sim) => sim,
            Err(e) => {
                // The new run's file holds no sample: it goes, but for an interrupted
                // preparation in place, which `resume` starts over.
                // A file placed over one that was there stays (it holds what the old one held
                // for a resume: the configuration, no sample).
                let placed = writer.path().to_path_buf();
                drop(writer);
                let keep = placed == path
                    && (existed_before || matches!(e, RunError::Interrupted { .. }));
                if !keep {
                    let _ = std::fs::remove_file(&placed);
                }
                return Err(e);
            }
        };
        if keep_until_ready {
            if let Err(e) = place(&mut writer) {
                drop(writer);
                let _ = std::fs::remove_file(&tmp);
                return Err(e);
            }
        }
        let protocol = match kind {
            ProtocolKind::Shear => ProtocolState::Shear(ShearRun::new(config.shear, None)?),
            ProtocolKind::PressureShear => {
                ProtocolState::Shear(ShearRun::new(config.shear, Some(config.pressure_shear))?)
            }
            ProtocolKind::Compress => ProtocolState::Compress(CompressRun::new(config.compress)?),
        };
        Ok(Running {
            kind,
            config: config.clone(),
            config_toml,
            sim,
            protocol,
            writer,
            wall_seconds: 0.0,
            timed_steps: 0,
            backend_label: None,
            lock,
        })
    }

    /// The run of file `path` as its checkpoint `c` left it, on `backend` (`lock` held): the
    /// checkpoint must be the run file's own (the same protocol and configuration). The run
    /// file is rebuilt from the copy in the checkpoint (a file that cannot be read is first
    /// kept aside); rows written after the checkpoint are dropped, to be written again by the
    /// resumed run. Only a checkpoint without a copy continues the file in place.
    pub fn restore(
        path: &Path,
        c: RunCheckpoint,
        opts: &RunOptions,
        lock: RunLock,
        sink: &mut dyn ProgressSink,
    ) -> Result<Running, RunError> {
        let ckpt = checkpoint_path(path);
        let foreign = |why: String| IoError::Format {
            path: ckpt.clone(),
            message: format!(
                "the checkpoint belongs to another run ({why}): nothing was resumed; remove it, or put it beside its own run file"
            ),
        };
        // The run file's configuration as it stands, read once (None: no file).
        let on_disk = path.exists().then(|| read_run_config(path));
        if let Some(Ok((kind, text))) = &on_disk {
            let (kind, text) = (*kind, text);
            if kind != c.kind {
                return Err(foreign(format!(
                    "a `{}` run's, the run file holds a `{}` run",
                    c.kind.name(),
                    kind.name()
                ))
                .into());
            }
            if *text != c.config_toml {
                let a = Config::from_toml(text, "the run file")?;
                let b = Config::from_toml(&c.config_toml, "the checkpoint")?;
                let why = crate::sweep::config_difference(kind, &a, kind, &b)
                    .unwrap_or_else(|| "another configuration".into());
                return Err(foreign(why).into());
            }
        }
        let kind = c.kind;
        opts.backend.check(kind)?;
        let mut config = Config::from_toml(&c.config_toml, &ckpt.display().to_string())?;
        config.output.path = path.to_path_buf();
        remove_leftovers(path);
        // Everything that can refuse the resume comes before the run file is touched.
        let step = c.sim.step;
        let sim = RunEngine::new(Simulation::restore(c.sim)?, opts.backend, kind, opts.row_capacity)?;
        if path.exists() {
            if open_elsewhere(path) {
                return Err(IoError::Format {
                    path: path.to_path_buf(),
                    message: "the run file is open in another program (it holds HDF5's lock on it): close it there, then resume".into(),
                }
                .into());
            }
            if matches!(on_disk, Some(Err(_))) && hdf5::File::open(path).is_ok() {
                return Err(RunError::Exists {
                    path: path.to_path_buf(),
                    what: "a readable HDF5 file that is not a spherocyl run file".into(),
                    advice: "move it away; `resume` then rebuilds the run file from its checkpoint".into(),
                });
            }
        }
        let writer = if c.run_file.is_empty() {
            // A checkpoint without a copy of the run file: the file is continued in place.
            if !path.exists() {
                return Err(IoError::Format {
                    path: path.to_path_buf(),
                    message: "the run file is missing and its checkpoint holds no copy of it".into(),
                }
                .into());
            }
            H5mdWriter::reopen(path, c.samples, c.stages, c.snapshots).map_err(|damage| IoError::Format {
                path: path.to_path_buf(),
                message: format!("the run file cannot be continued ({damage}) and its checkpoint holds no copy of it"),
            })?
        } else {
            // The run file always restarts from the checkpoint's copy, never from the file as
            // the interruption left it: a kill in the middle of HDF5's flush can leave a file
            // that opens and reads its configuration, yet whose superblock is older than its
            // indices (chunks past the recorded end of the file), and new rows would then be
            // written over live ones. What the copy lacks, the rows after the checkpoint, the
            // resumed run writes again, bit for bit.
            let why = match &on_disk {
                None => Some("it is missing".to_string()),
                Some(Err(e)) => Some(e.to_string()),
                Some(Ok(_)) => None,
            };
            if let Some(why) = &why {
                sink.note(&format!(
                    "{}: the run file cannot be continued ({why}); rebuilding it from its checkpoint at step {step}",
                    path.display(),
                ));
                // The damaged file is kept aside, never overwritten.
                if path.exists() {
                    let aside = damaged_name(path);
                    std::fs::rename(path, &aside).map_err(|source| IoError::Fs {
                        path: path.to_path_buf(),
                        action: "cannot move the damaged run file aside".into(),
                        source,
                    })?;
                    sink.note(&format!("the damaged file is kept as {}", aside.display()));
                }
            }
            let tmp = temporary_beside(path, "restore");
            let written = std::fs::write(&tmp, &c.run_file)
                .map_err(|source| IoError::Fs {
                    path: tmp.clone(),
                    action: "cannot rebuild the run file from its checkpoint".into(),
                    source,
                })
                .and_then(|_| replace_atomically(&tmp, path, "run file"));
            if let Err(e) = written {
                let _ = std::fs::remove_file(&tmp);
                return Err(e.into());
            }
            let _ = crate::faults::point("resume.restored");
            H5mdWriter::reopen(path, c.samples, c.stages, c.snapshots)?
        };
        let _ = crate::faults::point("resume.reopened");
        Ok(Running {
            kind,
            config,
            config_toml: c.config_toml,
            sim,
            protocol: c.protocol,
            writer,
            wall_seconds: c.wall_seconds,
            timed_steps: c.timed_steps,
            backend_label: None,
            lock,
        })
    }

    /// The shear protocol (a batch holds shear runs only).
    pub fn shear(&mut self) -> Option<&mut ShearRun> {
        match &mut self.protocol {
            ProtocolState::Shear(r) => Some(r),
            ProtocolState::Compress(_) => None,
        }
    }

    /// Writes the checkpoint of the run as it stands, with a copy of the run file (flushed).
    pub fn checkpoint(&mut self) -> Result<(), RunError> {
        let sim = self.sim.engine().simulation()?.checkpoint();
        let path = self.writer.path().to_path_buf();
        if !self.writer.still_at_its_path() {
            return Err(IoError::Format {
                path: path.clone(),
                message: "the run file was replaced or removed by another program while this run wrote it: the run stops, its last checkpoint is kept".into(),
            }
            .into());
        }
        self.writer.file().flush().map_err(|source| IoError::Hdf5 {
            path: path.clone(),
            action: "cannot flush the run file".into(),
            source,
        })?;
        let run_file = std::fs::read(&path).map_err(|source| IoError::Fs {
            path: path.clone(),
            action: "cannot read the run file into its checkpoint".into(),
            source,
        })?;
        let c = RunCheckpoint {
            kind: self.kind,
            config_toml: self.config_toml.clone(),
            sim,
            protocol: self.protocol.clone(),
            samples: self.writer.samples(),
            stages: self.writer.stages(),
            snapshots: self.writer.snapshots(),
            wall_seconds: self.wall_seconds,
            timed_steps: self.timed_steps,
            run_file,
        };
        write_checkpoint(&checkpoint_path(&path), &c)?;
        Ok(())
    }

    /// Protocol steps (or stages) done and in all.
    pub fn steps_done(&mut self) -> Result<(u64, u64), RunError> {
        Ok(match &self.protocol {
            ProtocolState::Shear(r) => r.progress(self.sim.engine())?,
            ProtocolState::Compress(r) => {
                let (d, t) = r.progress();
                (d as u64, t as u64)
            }
        })
    }

    fn stats(&self) -> RunStats {
        RunStats {
            particles: self.sim.len(),
            steps: self.sim.step_count(),
            wall_seconds: self.wall_seconds,
            timed_steps: self.timed_steps,
            protocol: self.kind.name(),
            backend: self
                .backend_label
                .clone()
                .unwrap_or_else(|| self.sim.describe()),
        }
    }

    /// One line on where the run stands.
    pub fn describe(&self) -> String {
        let rate = self.stats().rate_or(0.0);
        match &self.protocol {
            ProtocolState::Shear(r) => {
                let last = r.samples.last();
                let get = |name| last.and_then(|s| s.get(name)).unwrap_or(f64::NAN);
                format!(
                    "strain {:.3}  samples {}  shear stress {:.4e}  pressure {:.4e}  phi {:.4}  {:.3e} particle-steps/s",
                    self.sim.strain(),
                    r.samples.len(),
                    get("shear_stress"),
                    get("pressure"),
                    self.sim.volume_fraction(),
                    rate
                )
            }
            ProtocolState::Compress(r) => {
                let last = r.done.last();
                format!(
                    "stage {}  phi {:.4}  pressure {:.4e}  Z {:.3}  {:.3e} particle-steps/s",
                    r.done.len(),
                    last.map_or(f64::NAN, |s| s.phi),
                    last.map_or(f64::NAN, |s| s.pressure),
                    last.map_or(f64::NAN, |s| s.coordination_no_rattlers),
                    rate
                )
            }
        }
    }

    fn units(&self) -> usize {
        match &self.protocol {
            ProtocolState::Shear(s) => s.samples.len(),
            ProtocolState::Compress(c) => c.done.len(),
        }
    }

    /// Writes the results of the finished run and removes its checkpoint. A last checkpoint
    /// first holds every sample: a kill while the results are written loses nothing, and
    /// `resume` only writes them.
    pub fn finish(&mut self) -> Result<(), RunError> {
        self.checkpoint()?;
        let stats = self.stats();
        let shear_rate = self.sim.params().shear_rate;
        let path = self.writer.path().to_path_buf();
        match &self.protocol {
            ProtocolState::Shear(r) => write_results(
                self.writer.file(),
                &path,
                &Conclusion::Shear {
                    results: &r.results(),
                    shear_rate,
                },
                &stats,
            )?,
            ProtocolState::Compress(r) => {
                write_results(self.writer.file(), &path, &Conclusion::Compress(r), &stats)?
            }
        }
        let _ = std::fs::remove_file(checkpoint_path(&path));
        Ok(())
    }
}

impl Job for Running {
    fn particles(&self) -> usize {
        self.sim.len()
    }

    fn advance(&mut self, steps: u64) -> Result<bool, RunError> {
        let t0 = Instant::now();
        let s0 = self.sim.step_count();
        let finished = match &mut self.protocol {
            ProtocolState::Shear(r) => r.advance(self.sim.engine(), steps, &mut self.writer)?,
            ProtocolState::Compress(r) => {
                let sim = self.sim.cpu().ok_or(RunError::Unsupported {
                    protocol: ProtocolKind::Compress,
                })?;
                r.advance(sim, steps, &mut self.writer)?
            }
        };
        self.wall_seconds += t0.elapsed().as_secs_f64();
        self.timed_steps += self.sim.step_count() - s0;
        Ok(finished)
    }

    fn progress(&mut self) -> Result<Progress, RunError> {
        let (done, total) = self.steps_done()?;
        Ok(Progress::new(done, total, self.units(), self.describe()))
    }

    fn checkpoint_interval(&self) -> f64 {
        self.config.output.checkpoint_interval
    }

    fn checkpoint(&mut self) -> Result<(), RunError> {
        Running::checkpoint(self)
    }
}

/// Drives `run` to its end (or an interrupt) and writes its results.
fn drive_run(
    mut run: Running,
    opts: &RunOptions,
    sink: &mut dyn ProgressSink,
) -> Result<Outcome, RunError> {
    let outcome = drive(&mut run, &opts.interrupt, sink)?;
    match outcome {
        Outcome::Finished => {
            run.finish()?;
            sink.note(&format!("finished: {}", run.writer.path().display()));
        }
        Outcome::Interrupted => sink.note(&format!(
            "interrupted at step {}: checkpoint written; continue with `spherocyl resume {}`",
            run.sim.step_count(),
            run.writer.path().display()
        )),
        Outcome::AlreadyFinished => {}
    }
    Ok(outcome)
}

/// Starts a run of `kind` with `config` (checked here), writing `config.output.path` and its
/// checkpoint.
pub fn start(
    config: &Config,
    kind: ProtocolKind,
    opts: &RunOptions,
    sink: &mut dyn ProgressSink,
) -> Result<Outcome, RunError> {
    let run = Running::create(config, kind, opts, None, sink)?;
    drive_run(run, opts, sink)
}

/// The protocol and configuration of the run file at `path`.
pub fn stored_config(path: &Path) -> Result<(ProtocolKind, Config), RunError> {
    let (kind, text) = read_run_config(path)?;
    let mut config = Config::from_toml(&text, &path.display().to_string())?;
    config.output.path = path.to_path_buf();
    Ok((kind, config))
}

/// Continues the run in `path` from its checkpoint, or starts it over (with the same
/// configuration, hence the same trajectory) if it stopped before its first checkpoint.
pub fn resume(
    path: &Path,
    opts: &RunOptions,
    sink: &mut dyn ProgressSink,
) -> Result<Outcome, RunError> {
    let lock = RunLock::acquire(path)?;
    let ckpt = checkpoint_path(path);
    if !ckpt.exists() {
        let (kind, config) = stored_config(path)?;
        if results_complete(path) {
            return Ok(Outcome::AlreadyFinished);
        }
        sink.note(&format!(
            "{}: no checkpoint yet, starting the run over",
            path.display()
        ));
        let run = Running::create(&config, kind, &RunOptions { overwrite: true, ..opts.clone() }, Some(lock), sink)?;
        return drive_run(run, opts, sink);
    }
    // Nothing is read into the run before the checkpoint is known sound.
    let c = read_checkpoint(&ckpt)?;
    if results_complete(path) {
        // A kill between the results and the removal of the checkpoint leaves a stale one:
        // removed if it is this run's, refused (and kept) if another's.
        remove_stale_checkpoint(path, &c)?;
        return Ok(Outcome::AlreadyFinished);
    }
    let step = c.sim.step;
    let run = Running::restore(path, c, opts, lock, sink)?;
    sink.note(&format!("{}: resuming at step {step}", path.display()));
    drive_run(run, opts, sink)
}
