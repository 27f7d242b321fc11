//! The run driver: the one loop that advances every kind of work in chunks of steps, polls for
//! an interrupt between chunks, keeps the checkpoint clock and feeds a progress sink. The
//! command line, Python's `Simulation.run`, protocol runs and GPU batches all go through
//! [`drive`]; what differs is the [`Job`].
//!
//! The trajectory never depends on the chunking: a chunk only bounds how long the driver goes
//! without looking at the clock and the interrupt flag.

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Instant;

use crate::error::RunError;
use crate::progress::{Progress, ProgressSink};

/// Particle-steps per chunk: about 0.05 s of work on one CPU core.
pub const CHUNK_PARTICLE_STEPS: u64 = 200_000;
/// The most steps in one chunk.
pub const MAX_CHUNK_STEPS: u64 = 10_000;

/// Steps per chunk for a job of `particles` particles: [`CHUNK_PARTICLE_STEPS`] particle-steps,
/// between 1 and [`MAX_CHUNK_STEPS`] steps.
pub fn chunk_steps(particles: usize) -> u64 {
    (CHUNK_PARTICLE_STEPS / particles.max(1) as u64).clamp(1, MAX_CHUNK_STEPS)
}

/// What asks a job to stop, looked at between two chunks.
#[derive(Clone, Default)]
pub struct Interrupt {
    /// Set by a signal handler (the command line's SIGINT and SIGTERM).
    pub stop: Arc<AtomicBool>,
    /// Called between chunks; `true` asks for the same stop (the Python bindings check for a
    /// pending KeyboardInterrupt here).
    pub poll: Option<Arc<dyn Fn() -> bool + Send + Sync>>,
}

impl std::fmt::Debug for Interrupt {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Interrupt")
            .field("stop", &self.stop)
            .field("poll", &self.poll.is_some())
            .finish()
    }
}

impl Interrupt {
    /// Whether a stop was asked for (polling first; a poll that says yes sets `stop`).
    pub fn requested(&self) -> bool {
        if self.poll.as_ref().is_some_and(|p| p()) {
            self.stop.store(true, Ordering::SeqCst);
        }
        self.stopped()
    }

    /// Whether `stop` is set, without polling.
    pub fn stopped(&self) -> bool {
        self.stop.load(Ordering::SeqCst)
    }
}

/// How a driven job ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Outcome {
    /// Every step done; results written.
    Finished,
    /// Stopped by an interrupt after writing its checkpoints.
    Interrupted,
    /// The file already held a finished run (nothing was driven).
    AlreadyFinished,
}

/// Work that the driver advances.
pub trait Job {
    /// Particles advanced by one step (all systems of a batch): sets the chunk.
    fn particles(&self) -> usize;
    /// Advances at most `steps` steps; returns whether the job is finished.
    fn advance(&mut self, steps: u64) -> Result<bool, RunError>;
    /// Where the job stands.
    fn progress(&mut self) -> Result<Progress, RunError>;
    /// Wall-clock seconds between checkpoints (infinite for a job without files).
    fn checkpoint_interval(&self) -> f64 {
        f64::INFINITY
    }
    /// Writes what a later run needs to continue (nothing for a job without files).
    fn checkpoint(&mut self) -> Result<(), RunError> {
        Ok(())
    }
}

/// Advances `job` to its end, or until `interrupt` asks to stop: then the job writes its
/// checkpoint and the outcome is [`Outcome::Interrupted`]. Between chunks the job checkpoints
/// every [`Job::checkpoint_interval`] seconds and `sink` sees its progress. An error stops the
/// job where it is, with no checkpoint (the last one stays).
pub fn drive(
    job: &mut dyn Job,
    interrupt: &Interrupt,
    sink: &mut dyn ProgressSink,
) -> Result<Outcome, RunError> {
    let result = drive_chunks(job, interrupt, sink);
    sink.end(result.as_ref().ok() == Some(&Outcome::Finished));
    result
}

fn drive_chunks(
    job: &mut dyn Job,
    interrupt: &Interrupt,
    sink: &mut dyn ProgressSink,
) -> Result<Outcome, RunError> {
    let chunk = chunk_steps(job.particles());
    let interval = job.checkpoint_interval();
    sink.start(&job.progress()?);
    let mut last_checkpoint = Instant::now();
    loop {
        let finished = job.advance(chunk)?;
        sink.update(&job.progress()?);
        if finished {
            return Ok(Outcome::Finished);
        }
        if interrupt.requested() {
            job.checkpoint()?;
            return Ok(Outcome::Interrupted);
        }
        if last_checkpoint.elapsed().as_secs_f64() >= interval {
            job.checkpoint()?;
            last_checkpoint = Instant::now();
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::progress::Silent;

    /// Counts steps; asks to stop after `stop_after` chunks.
    struct Counter {
        steps: u64,
        total: u64,
        checkpoints: usize,
        chunks: Vec<u64>,
    }

    impl Job for Counter {
        fn particles(&self) -> usize {
            50_000
        }
        fn advance(&mut self, steps: u64) -> Result<bool, RunError> {
            let k = steps.min(self.total - self.steps);
            self.chunks.push(k);
            self.steps += k;
            Ok(self.steps == self.total)
        }
        fn progress(&mut self) -> Result<Progress, RunError> {
            Ok(Progress::new(self.steps, self.total, self.steps as usize, String::new()))
        }
        fn checkpoint_interval(&self) -> f64 {
            0.0
        }
        fn checkpoint(&mut self) -> Result<(), RunError> {
            self.checkpoints += 1;
            Ok(())
        }
    }

    #[test]
    fn chunks_are_bounded_and_the_clock_checkpoints() {
        assert_eq!(chunk_steps(1), MAX_CHUNK_STEPS);
        assert_eq!(chunk_steps(1000), 200);
        assert_eq!(chunk_steps(10_000_000), 1);
        let mut c = Counter { steps: 0, total: 10, checkpoints: 0, chunks: vec![] };
        let out = drive(&mut c, &Interrupt::default(), &mut Silent).unwrap();
        assert_eq!(out, Outcome::Finished);
        assert_eq!(c.chunks, vec![4, 4, 2]);
        // An interval of 0 checkpoints after every unfinished chunk.
        assert_eq!(c.checkpoints, 2);
    }

    #[test]
    fn an_interrupt_checkpoints_and_stops() {
        let hits = Arc::new(std::sync::atomic::AtomicUsize::new(0));
        let h = hits.clone();
        let interrupt = Interrupt {
            poll: Some(Arc::new(move || h.fetch_add(1, Ordering::SeqCst) >= 1)),
            ..Default::default()
        };
        let mut c = Counter { steps: 0, total: 100, checkpoints: 0, chunks: vec![] };
        let out = drive(&mut c, &interrupt, &mut Silent).unwrap();
        assert_eq!(out, Outcome::Interrupted);
        assert_eq!(c.steps, 8);
        assert!(interrupt.stopped());
        assert_eq!(c.checkpoints, 2);
    }
}
