//! Progress sinks: where the driver and the run layer send what a person watching wants to
//! know. The choice is the caller's: [`Silent`], [`Lines`] on stderr, or (feature `bar`) a
//! terminal progress bar ([`Bar`]); [`auto`] picks the bar on a terminal and lines elsewhere.

use std::time::Instant;

/// Where a job stands.
#[derive(Debug, Clone, PartialEq)]
pub struct Progress {
    /// Steps (or stages) done.
    pub done: u64,
    /// Steps (or stages) in all.
    pub total: u64,
    /// Units of news (samples or stages so far): a line sink prints when this changes.
    pub units: usize,
    /// One line describing the state.
    pub message: String,
    /// Lines of news since the last report (a batch's finished and failed points).
    pub notes: Vec<String>,
}

impl Progress {
    /// A progress record.
    pub fn new(done: u64, total: u64, units: usize, message: String) -> Self {
        Progress {
            done,
            total,
            units,
            message,
            notes: Vec::new(),
        }
    }
}

/// What receives progress and news.
pub trait ProgressSink {
    /// A line of news (preparing, resuming, finished, interrupted, a failed point).
    fn note(&mut self, text: &str);
    /// The job starts at `p`.
    fn start(&mut self, p: &Progress) {
        let _ = p;
    }
    /// After each chunk of steps.
    fn update(&mut self, p: &Progress);
    /// The job ended, finished or not.
    fn end(&mut self, finished: bool) {
        let _ = finished;
    }
}

/// Nothing at all.
#[derive(Debug, Default, Clone, Copy)]
pub struct Silent;

impl ProgressSink for Silent {
    fn note(&mut self, _: &str) {}
    fn update(&mut self, _: &Progress) {}
}

/// News and a line per new unit (sample or stage) on stderr, at most one line every
/// `min_seconds`.
#[derive(Debug, Clone)]
pub struct Lines {
    min_seconds: f64,
    last_units: Option<usize>,
    last_line: Option<Instant>,
}

impl Lines {
    /// A line for every new unit.
    pub fn every_unit() -> Self {
        Self::at_most_every(0.0)
    }

    /// A line for a new unit, at most every `seconds`.
    pub fn at_most_every(seconds: f64) -> Self {
        Lines {
            min_seconds: seconds,
            last_units: None,
            last_line: None,
        }
    }
}

impl ProgressSink for Lines {
    fn note(&mut self, text: &str) {
        eprintln!("{text}");
    }
    fn start(&mut self, p: &Progress) {
        self.last_units = Some(p.units);
        self.last_line = Some(Instant::now());
    }
    fn update(&mut self, p: &Progress) {
        for n in &p.notes {
            eprintln!("{n}");
        }
        let due = self
            .last_line
            .is_none_or(|t| t.elapsed().as_secs_f64() >= self.min_seconds);
        if self.last_units != Some(p.units) && due {
            eprintln!("{}", p.message);
            self.last_line = Some(Instant::now());
        }
        self.last_units = Some(p.units);
    }
}

/// A progress bar on stderr (elapsed time, bar, percentage, ETA and the state's line).
#[cfg(feature = "bar")]
#[derive(Debug, Default)]
pub struct Bar {
    bar: Option<indicatif::ProgressBar>,
}

#[cfg(feature = "bar")]
impl ProgressSink for Bar {
    fn note(&mut self, text: &str) {
        match &self.bar {
            Some(b) => b.println(text),
            None => eprintln!("{text}"),
        }
    }
    fn start(&mut self, p: &Progress) {
        let b = indicatif::ProgressBar::new(p.total);
        b.set_style(
            indicatif::ProgressStyle::with_template(
                "{elapsed_precise} [{bar:30}] {percent:>3}% ETA {eta}  {msg}",
            )
            .expect("a valid template")
            .progress_chars("=> "),
        );
        b.set_position(p.done);
        self.bar = Some(b);
    }
    fn update(&mut self, p: &Progress) {
        for n in &p.notes {
            self.note(n);
        }
        if let Some(b) = &self.bar {
            b.set_position(p.done);
            b.set_message(p.message.clone());
        }
    }
    fn end(&mut self, finished: bool) {
        if let Some(b) = self.bar.take() {
            if finished {
                b.finish();
            } else {
                b.abandon();
            }
        }
    }
}

/// A bar when stderr is a terminal, else a line per unit.
#[cfg(feature = "bar")]
pub fn auto() -> Box<dyn ProgressSink + Send> {
    use std::io::IsTerminal;
    if std::io::stderr().is_terminal() {
        Box::new(Bar::default())
    } else {
        Box::new(Lines::every_unit())
    }
}
