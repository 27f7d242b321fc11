//! The configuration of a run: a TOML file whose tables mirror the parameter structs of the
//! core, with the paper's values as defaults, validated once before anything runs.
//!
//! ```toml
//! [system]          # PrepareParams: n, aspect_ratio, phi, seed, size_ratio, big_fraction, ...
//! [dynamics]        # SimParams: dt, k_n, kt_over_kn, restitution, c_t, mu, mass, shear_rate, skin
//! [shear]           # ShearParams: transient, strain, sample_interval, snapshot_interval, ...
//! [pressure_shear]  # PressureControl: pressure, gain, feedback_every, max_step
//! [compress]        # CompressParams: phi_min, phi_max, phi_step, relax_kinetic_energy, ...
//! [output]          # OutputParams: path, checkpoint_interval, threads
//! ```

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};
use spherocyl_core::protocol::{CompressParams, PressureControl, ShearParams};
use spherocyl_core::{PrepareParams, SimParams};

/// Errors of reading or checking a configuration.
#[derive(Debug, thiserror::Error)]
pub enum ConfigError {
    /// The file could not be read.
    #[error("cannot read configuration {path}: {source}")]
    Read {
        /// The file.
        path: PathBuf,
        /// Why.
        source: std::io::Error,
    },
    /// The TOML is malformed, has an unknown key or a value of the wrong type.
    #[error("configuration {origin}: {message}")]
    Parse {
        /// Where the text came from.
        origin: String,
        /// The parser's message (names the key and line).
        message: String,
    },
    /// A value is out of range.
    #[error("configuration: invalid value for `{key}`: {value} (allowed: {allowed})")]
    OutOfRange {
        /// The dotted key.
        key: String,
        /// The value, printed.
        value: String,
        /// The allowed range.
        allowed: String,
    },
}

impl From<spherocyl_core::Error> for ConfigError {
    fn from(e: spherocyl_core::Error) -> Self {
        rename(e, "")
    }
}

impl ConfigError {
    /// A core range error as a configuration error, its field prefixed with `table`
    /// (`phi` -> `system.phi`) unless it already names one.
    pub fn from_core(e: spherocyl_core::Error, table: &'static str) -> Self {
        rename(e, table)
    }
}

/// Where and how a run writes.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct OutputParams {
    /// The run's H5MD file. Default `run.h5`. Its checkpoint is the same path with
    /// `.checkpoint` appended.
    pub path: PathBuf,
    /// Wall-clock seconds between checkpoints. Default 300.
    pub checkpoint_interval: f64,
    /// Worker threads, 0 for every core, at most [`MAX_THREADS`]. Default 0. Results do not
    /// depend on it.
    pub threads: usize,
    /// Most simulation steps a run may plan (preparation and protocol together); a run that
    /// needs more is refused before it starts, saying how many it needs. Default 1e10 (days of
    /// a 1000-particle system on one core).
    pub max_steps: u64,
}

/// Most worker threads of `output.threads`.
pub const MAX_THREADS: usize = 1024;

impl Default for OutputParams {
    fn default() -> Self {
        OutputParams {
            path: PathBuf::from("run.h5"),
            checkpoint_interval: 300.0,
            threads: 0,
            max_steps: 10_000_000_000,
        }
    }
}

/// The whole configuration of a run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Config {
    /// The prepared system.
    pub system: PrepareParams,
    /// Contact law, integration and drive.
    pub dynamics: SimParams,
    /// Steady shear (also the schedule of `pressure-shear`).
    pub shear: ShearParams,
    /// Pressure control of `pressure-shear`.
    pub pressure_shear: PressureControl,
    /// Compression-decompression cycle.
    pub compress: CompressParams,
    /// Output.
    pub output: OutputParams,
}

impl Default for Config {
    /// The paper's AR = 1, mu = 1 system: N = 1000 bidisperse particles at phi = 0.58, sheared
    /// at 1e-3.
    fn default() -> Self {
        Config {
            system: PrepareParams::default(),
            dynamics: SimParams::default(),
            shear: ShearParams::default(),
            pressure_shear: PressureControl::default(),
            compress: CompressParams::default(),
            output: OutputParams::default(),
        }
    }
}

/// The protocols a configuration can run.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum ProtocolKind {
    /// Steady shear at fixed volume fraction.
    Shear,
    /// Steady shear at fixed pressure.
    PressureShear,
    /// Compression-decompression cycle.
    Compress,
}

impl ProtocolKind {
    /// The protocol of a command-line spelling (`pressure_shear` is accepted too).
    pub fn from_name(name: &str) -> Option<ProtocolKind> {
        match name {
            "shear" => Some(ProtocolKind::Shear),
            "pressure-shear" | "pressure_shear" => Some(ProtocolKind::PressureShear),
            "compress" => Some(ProtocolKind::Compress),
            _ => None,
        }
    }

    /// The command-line spelling.
    pub fn name(self) -> &'static str {
        match self {
            ProtocolKind::Shear => "shear",
            ProtocolKind::PressureShear => "pressure-shear",
            ProtocolKind::Compress => "compress",
        }
    }
}

impl Config {
    /// Parses TOML text (`origin` names it in errors). Missing keys take their defaults; each
    /// table must be a table (`[system]` with `key = value` lines: an array in its place is
    /// refused, not read by position).
    pub fn from_toml(text: &str, origin: &str) -> Result<Config, ConfigError> {
        let parse = |message: String| ConfigError::Parse {
            origin: origin.to_string(),
            message,
        };
        let table: toml::Table = toml::from_str(text).map_err(|e| {
            match e.span().and_then(|span| key_at(text, span.start)) {
                // A value TOML cannot read (an integer beyond 64 bits): name its key.
                Some((key, value)) => ConfigError::OutOfRange {
                    key,
                    value,
                    allowed: format!(
                        "a value TOML reads ({})",
                        e.message().trim().trim_end_matches('\n')
                    ),
                },
                None => parse(e.to_string()),
            }
        })?;
        Self::from_table(table).map_err(|e| match e {
            ConfigError::Parse { message, .. } => parse(message),
            other => other,
        })
    }

    /// The configuration of a parsed TOML table (see [`Config::from_toml`]).
    pub fn from_table(table: toml::Table) -> Result<Config, ConfigError> {
        for (key, value) in &table {
            if !value.is_table() {
                return Err(ConfigError::Parse {
                    origin: "configuration".into(),
                    message: format!(
                        "`{key}` must be a table (a `[{key}]` section of `key = value` lines), got {}",
                        value.type_str()
                    ),
                });
            }
        }
        toml::Value::Table(table.clone())
            .try_into()
            .map_err(|e: toml::de::Error| {
                // Name the key that does not fit its type (a number beyond its range, a word
                // for a number), trying each on its own.
                let known = toml::Value::try_from(Config::default()).ok();
                let is_known = |t: &str, k: &str| {
                    known
                        .as_ref()
                        .and_then(|d| d.get(t))
                        .and_then(|d| d.get(k))
                        .is_some()
                };
                let all_known = table.iter().all(|(t, v)| {
                    v.as_table().into_iter().flatten().all(|(k, _)| is_known(t, k))
                });
                let mut probe = Config::default();
                // Unknown keys keep the parser's message (it names them, with the line).
                for (t, v) in table.iter().filter(|_| all_known) {
                    for (k, x) in v.as_table().into_iter().flatten() {
                        if let Err(ConfigError::Parse { message, .. }) =
                            probe.set(&format!("{t}.{k}"), &x.to_string())
                        {
                            return ConfigError::OutOfRange {
                                key: format!("{t}.{k}"),
                                value: x.to_string(),
                                allowed: message,
                            };
                        }
                    }
                }
                ConfigError::Parse {
                    origin: "configuration".into(),
                    message: e.to_string(),
                }
            })
    }

    /// Reads a TOML file.
    pub fn from_file(path: &Path) -> Result<Config, ConfigError> {
        let text = std::fs::read_to_string(path).map_err(|source| ConfigError::Read {
            path: path.to_path_buf(),
            source,
        })?;
        Self::from_toml(&text, &path.display().to_string())
    }

    /// The configuration as TOML.
    pub fn to_toml(&self) -> String {
        toml::to_string(self).expect("every configuration serialises")
    }

    /// Sets one dotted key (`shear.strain`, `dynamics.mu`, ...) from a TOML value written as
    /// text (`3.5`, `"out.h5"`, `[1, 2]`); a bare word that is not TOML is taken as a string.
    pub fn set(&mut self, key: &str, value: &str) -> Result<(), ConfigError> {
        let bad = |message: String| ConfigError::Parse {
            origin: format!("override `{key}={value}`"),
            message,
        };
        let parsed: toml::Value = match toml::from_str::<toml::Table>(&format!("v = {value}")) {
            Ok(mut t) => t.remove("v").expect("parsed key"),
            // A number TOML cannot hold (1e400) is refused as such, not taken for a word.
            Err(_) if value.trim().parse::<f64>().is_ok() => {
                return Err(ConfigError::OutOfRange {
                    key: key.to_string(),
                    value: value.to_string(),
                    allowed: "a finite number (this one is beyond the range of a 64-bit float)"
                        .into(),
                });
            }
            Err(_) => toml::Value::String(value.to_string()),
        };
        let mut root = toml::Value::try_from(&*self).map_err(|e| bad(e.to_string()))?;
        let parts: Vec<&str> = key.split('.').collect();
        let (last, tables) = parts.split_last().expect("split gives at least one part");
        let mut node = root.as_table_mut().expect("a configuration is a table");
        for (k, part) in tables.iter().enumerate() {
            node = node
                .get_mut(*part)
                .and_then(|v| v.as_table_mut())
                .ok_or_else(|| bad(format!("unknown table `{}`", parts[..=k].join("."))))?;
        }
        if !node.contains_key(*last) {
            return Err(bad(format!(
                "unknown key `{key}` (known here: {})",
                node.keys().cloned().collect::<Vec<_>>().join(", ")
            )));
        }
        node.insert(last.to_string(), parsed);
        *self = root
            .try_into()
            .map_err(|e: toml::de::Error| bad(e.to_string()))?;
        Ok(())
    }

    /// Checks every value a protocol will use, naming the key and the allowed range.
    pub fn validate(&self, protocol: ProtocolKind) -> Result<(), ConfigError> {
        let mut system = self.system;
        if protocol == ProtocolKind::Compress {
            // The cycle's own keys first: its phi_min is the prepared system's phi.
            self.compress.validate()?;
            system.phi = self.compress.phi_min;
        }
        system.validate().map_err(|e| rename(e, "system."))?;
        let mut dynamics = self.dynamics;
        if protocol == ProtocolKind::Compress {
            dynamics.shear_rate = 0.0;
        }
        dynamics.validate().map_err(|e| rename(e, "dynamics."))?;
        let o = &self.output;
        if o.threads > MAX_THREADS {
            return Err(spherocyl_core::Error::invalid(
                "output.threads",
                o.threads,
                format!("0 (every core) to {MAX_THREADS}"),
            )
            .into());
        }
        if o.max_steps == 0 {
            return Err(spherocyl_core::Error::invalid("output.max_steps", 0, "at least 1").into());
        }
        if !(o.checkpoint_interval.is_finite() && o.checkpoint_interval > 0.0) {
            return Err(spherocyl_core::Error::invalid(
                "output.checkpoint_interval",
                o.checkpoint_interval,
                "a finite number of seconds > 0",
            )
            .into());
        }
        if o.path.as_os_str().is_empty() {
            return Err(
                spherocyl_core::Error::invalid("output.path", "\"\"", "a file path").into(),
            );
        }
        match protocol {
            ProtocolKind::Shear | ProtocolKind::PressureShear => {
                if !(self.dynamics.shear_rate.is_finite()
                    && self.dynamics.shear_rate > 0.0
                    && self.dynamics.shear_rate <= 1.0)
                {
                    return Err(spherocyl_core::Error::invalid(
                        "dynamics.shear_rate",
                        self.dynamics.shear_rate,
                        "0 < rate <= 1 for a shear run",
                    )
                    .into());
                }
                self.shear.validate()?;
                if protocol == ProtocolKind::PressureShear {
                    self.pressure_shear.validate()?;
                }
            }
            ProtocolKind::Compress => {
                self.compress.validate_for(&dynamics)?;
            }
        }
        Ok(())
    }
}

/// The dotted key and the value text of the `key = value` line holding byte `at` of `text`,
/// with the table from the nearest `[table]` header above it.
fn key_at(text: &str, at: usize) -> Option<(String, String)> {
    let start = text[..at.min(text.len())].rfind('\n').map_or(0, |k| k + 1);
    let line = text[start..].lines().next()?;
    let (key, value) = line.split_once('=')?;
    let table = text[..start]
        .lines()
        .rev()
        .find_map(|l| {
            let l = l.trim();
            l.strip_prefix('[')?.strip_suffix(']').map(str::trim)
        })?;
    Some((format!("{table}.{}", key.trim()), value.trim().to_string()))
}

/// A core range error as a configuration error, its field prefixed with its table
/// (`phi` -> `system.phi`) unless it already names one.
fn rename(e: spherocyl_core::Error, table: &'static str) -> ConfigError {
    match e {
        spherocyl_core::Error::InvalidParameter {
            field,
            value,
            allowed,
        } => ConfigError::OutOfRange {
            key: if field.contains('.') {
                field.to_string()
            } else {
                format!("{table}{field}")
            },
            value,
            allowed,
        },
        other => ConfigError::Parse {
            origin: "value".into(),
            message: other.to_string(),
        },
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_round_trip_through_toml() {
        let c = Config::default();
        let back = Config::from_toml(&c.to_toml(), "test").unwrap();
        assert_eq!(c, back);
        c.validate(ProtocolKind::Shear).unwrap();
        c.validate(ProtocolKind::Compress).unwrap();
        c.validate(ProtocolKind::PressureShear).unwrap();
    }

    #[test]
    fn dotted_overrides() {
        let mut c = Config::default();
        c.set("shear.strain", "7.5").unwrap();
        c.set("output.path", "x.h5").unwrap();
        c.set("system.n", "200").unwrap();
        assert_eq!(c.shear.strain, 7.5);
        assert_eq!(c.output.path, PathBuf::from("x.h5"));
        assert_eq!(c.system.n, 200);
        let e = c.set("shear.strian", "1").unwrap_err().to_string();
        assert!(e.contains("unknown key `shear.strian`"), "{e}");
        let e = c.set("system.n", "\"many\"").unwrap_err().to_string();
        assert!(e.contains("system.n=\"many\""), "{e}");
    }
}
