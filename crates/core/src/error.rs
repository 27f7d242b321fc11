//! The error type of the core crate.

use thiserror::Error;

/// Everything that can go wrong at the core's public boundary.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum Error {
    /// A parameter is outside its allowed range.
    #[error("invalid value for `{field}`: {value} (allowed: {allowed})")]
    InvalidParameter {
        /// Name of the parameter, as spelled in the configuration.
        field: &'static str,
        /// The offending value, printed.
        value: String,
        /// The allowed range, in words.
        allowed: String,
    },
    /// Arrays handed in for a state have inconsistent lengths or bad entries.
    #[error("invalid state array `{field}`: {reason}")]
    InvalidArray {
        /// Name of the array.
        field: &'static str,
        /// What is wrong with it.
        reason: String,
    },
    /// The box is too small for the interaction range under the minimum-image convention.
    #[error(
        "box too small: the interaction range {} (spine lengths + diameters + `skin`) must be below half of every `box` length ({}, {}, {}); use more particles, a larger box or shorter ones",
        compact(*range), compact(lengths[0]), compact(lengths[1]), compact(lengths[2])
    )]
    BoxTooSmall {
        /// Largest centre-centre interaction distance, including the skin.
        range: f64,
        /// Box lengths `(Lx, Ly, Lz)`.
        lengths: [f64; 3],
    },
    /// A random initial state could not be built.
    #[error("could not prepare the initial state: {0}")]
    Preparation(String),
    /// Contacts were asked for at a step whose force evaluation did not record them.
    #[error(
        "no contacts recorded at step {step}: advance with step_recording() (or run()) before observing"
    )]
    NotRecorded {
        /// The current step.
        step: u64,
    },
    /// The simulation became numerically unstable (a non-finite value or an overlap deeper than
    /// the particles allow).
    #[error("numerical instability at step {step}: {reason}")]
    Unstable {
        /// Step at which it was detected.
        step: u64,
        /// What was detected.
        reason: String,
    },
    /// A protocol's output sink failed (a file could not be written, for instance).
    #[error("output failed at step {step}: {message}")]
    Output {
        /// Step at which the output was due.
        step: u64,
        /// What the sink reported.
        message: String,
    },
    /// A long computation (the preparation) was asked to stop before it ended.
    #[error("interrupted {during} before it ended")]
    Interrupted {
        /// What was interrupted.
        during: &'static str,
    },
    /// The engine that advances the system (the GPU backend) failed.
    #[error("{backend} backend: {message}")]
    Backend {
        /// Which backend.
        backend: &'static str,
        /// What it reported.
        message: String,
    },
}

/// Result with the core's [`enum@Error`].
pub type Result<T> = std::result::Result<T, Error>;

impl Error {
    /// Whether the input was at fault (a parameter, an array, a box too small for the
    /// particles) rather than the run.
    pub fn is_input_error(&self) -> bool {
        matches!(
            self,
            Error::InvalidParameter { .. } | Error::InvalidArray { .. } | Error::BoxTooSmall { .. }
        )
    }

    /// Shorthand for [`Error::InvalidParameter`]; numbers are written compactly
    /// ([`ShowValue`]).
    pub fn invalid(field: &'static str, value: impl ShowValue, allowed: impl Into<String>) -> Self {
        Error::InvalidParameter {
            field,
            value: value.show(),
            allowed: allowed.into(),
        }
    }
}

/// How a value is written in an error message: a number compactly (`1e-300`, never three
/// hundred digits), anything else as it displays.
pub trait ShowValue {
    /// The text of the value.
    fn show(&self) -> String;
}

/// A real number in at most about 16 characters: as Rust displays it when that is short, else
/// in scientific notation.
pub fn compact(x: f64) -> String {
    let d = x.to_string();
    if d.len() <= 16 {
        return d;
    }
    // Seven significant digits, trailing zeros dropped: 1e-300, 1.348181e101.
    let s = format!("{x:.6e}");
    match s.split_once('e') {
        Some((m, e)) if m.contains('.') => {
            format!("{}e{e}", m.trim_end_matches('0').trim_end_matches('.'))
        }
        _ => s,
    }
}

#[cfg(test)]
mod tests {
    use super::compact;

    #[test]
    fn numbers_in_messages_are_short() {
        assert_eq!(compact(0.58), "0.58");
        assert_eq!(compact(1e-300), "1e-300");
        assert_eq!(compact(1.3481808638925482e101), "1.348181e101");
        assert_eq!(compact(f64::INFINITY), "inf");
    }
}

impl ShowValue for f64 {
    fn show(&self) -> String {
        compact(*self)
    }
}

macro_rules! show_as_display {
    ($($t:ty),*) => {$(
        impl ShowValue for $t {
            fn show(&self) -> String {
                self.to_string()
            }
        }
    )*};
}
show_as_display!(u8, u16, u32, u64, usize, i8, i16, i32, i64, bool, str, String);

impl<T: ShowValue + ?Sized> ShowValue for &T {
    fn show(&self) -> String {
        (**self).show()
    }
}
