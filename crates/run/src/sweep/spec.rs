//! Sweep files and their expansion into points: the one expansion that the command line and
//! the Python package use, so that both name the same point's run file alike.
//!
//! A sweep file is a configuration (the base of every point) plus a `[sweep]` table:
//! ```toml
//! [shear]
//! strain = 2.0
//! [sweep]
//! protocol = "shear"          # or "pressure-shear", "compress"
//! aspect_ratio = [0.5, 1.0]   # system.aspect_ratio
//! mu = [0.0, 1.0]             # dynamics.mu
//! phi = [0.55]                # system.phi
//! shear_rate = [1e-3, 1e-4]   # dynamics.shear_rate
//! seed = [1]                  # system.seed
//! out_dir = "sweep"
//! jobs = 0                    # runs at once, 0 for every core
//! ```
//!
//! A sweep whose parts need different lists (say, frictional and frictionless flow curves at
//! their own volume fractions) lists them as `[[sweep.grid]]` tables. Each grid is a Cartesian
//! product of its own lists, falling back to the `[sweep]` lists and then to the base; `set`
//! overrides any other key of that grid's points. The points are the union of the grids, in
//! order; a point that two grids both produce with the same configuration is run once.
//! ```toml
//! [sweep]
//! aspect_ratio = [1.0]
//! shear_rate = [1e-3, 1e-4]
//! [[sweep.grid]]
//! mu = [0.0]
//! phi = [0.66, 0.70]
//! [[sweep.grid]]
//! mu = [1.0]
//! phi = [0.56, 0.58]
//! set = { "shear.strain" = 4.0 }
//! ```
//!
//! Any other key of the configuration is swept by `vary = { "table.key" = [values] }`, in
//! `[sweep]` or in a grid (after the five lists, in key order; `output.*` and the five keys
//! above are refused there). Each varied key adds `_<key><value>` to the point's file name
//! ([`crate::schema::point_file_name`]).

use std::path::{Path, PathBuf};

use serde::Deserialize;
use spherocyl_core::protocol::{ShearRun, strain_per_step};

use crate::config::{Config, ConfigError, ProtocolKind};
use crate::io::read_run_config;
use crate::schema::{SWEPT, point_file_name};

/// The `[sweep]` table.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SweepSpec {
    /// Protocol of every point. Default shear.
    #[serde(default = "default_protocol")]
    pub protocol: ProtocolKind,
    /// Aspect ratios (default: the base's).
    pub aspect_ratio: Option<Vec<f64>>,
    /// Friction coefficients.
    pub mu: Option<Vec<f64>>,
    /// Volume fractions.
    pub phi: Option<Vec<f64>>,
    /// Shear rates.
    pub shear_rate: Option<Vec<f64>>,
    /// Seeds.
    pub seed: Option<Vec<u64>>,
    /// Directory of the run files and `summary.csv`. Default `sweep`.
    #[serde(default = "default_dir")]
    pub out_dir: PathBuf,
    /// Runs at once; 0 for every core. Default 0.
    #[serde(default)]
    pub jobs: usize,
    /// Other keys of the configuration, by dotted name, with their lists.
    #[serde(default)]
    pub vary: toml::Table,
    /// Parts of the sweep with their own lists; empty for one grid of the lists above.
    #[serde(default)]
    pub grid: Vec<GridSpec>,
}

/// One `[[sweep.grid]]` table: lists that replace the `[sweep]` ones for this part, and
/// overrides (`"table.key" = value`) of the base configuration.
#[derive(Debug, Clone, PartialEq, Deserialize, Default)]
#[serde(deny_unknown_fields)]
pub struct GridSpec {
    /// Aspect ratios.
    pub aspect_ratio: Option<Vec<f64>>,
    /// Friction coefficients.
    pub mu: Option<Vec<f64>>,
    /// Volume fractions.
    pub phi: Option<Vec<f64>>,
    /// Shear rates.
    pub shear_rate: Option<Vec<f64>>,
    /// Seeds.
    pub seed: Option<Vec<u64>>,
    /// Other keys of the configuration with their lists (replacing the `[sweep]` ones of the
    /// same key).
    #[serde(default)]
    pub vary: toml::Table,
    /// Other keys of the configuration, by dotted name (as `--set`).
    #[serde(default)]
    pub set: toml::Table,
}

fn default_protocol() -> ProtocolKind {
    ProtocolKind::Shear
}

fn default_dir() -> PathBuf {
    PathBuf::from("sweep")
}

/// One point of a sweep.
#[derive(Debug, Clone)]
pub struct SweepPoint {
    /// Its configuration (output path inside the sweep directory).
    pub config: Config,
    /// The swept values: the five of [`SWEPT`] by summary column, then each varied key by
    /// its dotted name.
    pub values: Vec<(String, toml::Value)>,
}

impl SweepPoint {
    /// The point of a configuration whose sweep also varied the keys `vary` (its values read
    /// from the configuration).
    pub fn of_config(config: Config, vary: &[String]) -> Result<SweepPoint, ConfigError> {
        let flat = flatten(&config);
        let mut values = Vec::new();
        for (column, key) in SWEPT
            .iter()
            .map(|s| (s.0.to_string(), s.1.to_string()))
            .chain(vary.iter().map(|k| (k.clone(), k.clone())))
        {
            let v = flat.get(&key).cloned().ok_or_else(|| ConfigError::OutOfRange {
                key: key.clone(),
                value: "?".into(),
                allowed: "a dotted key of the configuration".into(),
            })?;
            values.push((column, v));
        }
        Ok(SweepPoint { config, values })
    }
}

/// Reads a sweep file: the base configuration and the sweep table.
pub fn read_sweep(path: &Path) -> Result<(Config, SweepSpec), ConfigError> {
    let text = std::fs::read_to_string(path).map_err(|source| ConfigError::Read {
        path: path.to_path_buf(),
        source,
    })?;
    parse_sweep(&text, &path.display().to_string())
}

/// Parses the text of a sweep file; `origin` names it in errors.
pub fn parse_sweep(text: &str, origin: &str) -> Result<(Config, SweepSpec), ConfigError> {
    let origin = origin.to_string();
    let mut table: toml::Table = toml::from_str(text).map_err(|e| ConfigError::Parse {
        origin: origin.clone(),
        message: e.to_string(),
    })?;
    let spec = table.remove("sweep").ok_or_else(|| ConfigError::Parse {
        origin: origin.clone(),
        message: "missing the [sweep] table".into(),
    })?;
    let spec: SweepSpec = spec
        .try_into()
        .map_err(|e: toml::de::Error| ConfigError::Parse {
            origin: format!("{origin} [sweep]"),
            message: e.to_string(),
        })?;
    let base = Config::from_table(table).map_err(|e| match e {
        ConfigError::Parse { message, .. } => ConfigError::Parse {
            origin: origin.clone(),
            message,
        },
        other => other,
    })?;
    Ok((base, spec))
}

/// The points of the sweep: the Cartesian product of each grid (the five lists of [`SWEPT`]
/// in that order, then the varied keys in key order, the last fastest), grid after grid; a
/// point produced twice with the same configuration appears once. Every point is validated.
pub fn expand(base: &Config, spec: &SweepSpec) -> Result<Vec<SweepPoint>, ConfigError> {
    let whole = GridSpec::default();
    let grids: Vec<(String, &GridSpec)> = if spec.grid.is_empty() {
        vec![("sweep".to_string(), &whole)]
    } else {
        spec.grid
            .iter()
            .enumerate()
            .map(|(k, g)| (format!("sweep.grid[{k}]"), g))
            .collect()
    };
    let mut points: Vec<SweepPoint> = Vec::new();
    for (label, grid) in grids {
        let mut base = base.clone();
        for (key, value) in &grid.set {
            check_override(&label, key, value)?;
            base.set(key, &value.to_string())?;
        }
        let axes = grid_axes(&label, &base, spec, grid)?;
        let mut index = vec![0usize; axes.len()];
        loop {
            let mut c = base.clone();
            let mut values = Vec::with_capacity(axes.len());
            let mut vary = Vec::new();
            for ((column, key, list), &k) in axes.iter().zip(&index) {
                let text = list[k].to_string();
                c.set(key, &text)?;
                if !SWEPT.iter().any(|s| s.1 == key) {
                    vary.push((key.clone(), text.clone()));
                }
                values.push((column.clone(), list[k].clone()));
            }
            c.output.threads = 1;
            c.output.path = spec
                .out_dir
                .join(point_file_name(spec.protocol, &c, &vary));
            c.validate(spec.protocol)?;
            match points
                .iter()
                .find(|p| p.config.output.path == c.output.path)
            {
                Some(p) if p.config == c => {}
                Some(_) => {
                    return Err(ConfigError::OutOfRange {
                        key: format!("{label}.set"),
                        value: c.output.path.display().to_string(),
                        allowed: "overrides that do not give one file name two different \
                                  configurations (vary them in a separate sweep)"
                            .into(),
                    });
                }
                None => points.push(SweepPoint { config: c, values }),
            }
            // The next combination, the last axis fastest.
            let mut d = axes.len();
            loop {
                if d == 0 {
                    break;
                }
                d -= 1;
                index[d] += 1;
                if index[d] < axes[d].2.len() {
                    break;
                }
                index[d] = 0;
            }
            if index.iter().all(|&k| k == 0) {
                break;
            }
        }
    }
    Ok(points)
}

/// The axes of one grid: summary column, configuration key and values, the five of [`SWEPT`]
/// (the grid's list, else the sweep's, else the base value) then the varied keys.
fn grid_axes(
    label: &str,
    base: &Config,
    spec: &SweepSpec,
    grid: &GridSpec,
) -> Result<Vec<(String, String, Vec<toml::Value>)>, ConfigError> {
    let flat = flatten(base);
    let named = |g: &GridSpec, column: &str| -> Option<Vec<toml::Value>> {
        let f = |v: &Option<Vec<f64>>| v.as_ref().map(|l| l.iter().map(|&x| toml::Value::Float(x)).collect());
        match column {
            "aspect_ratio" => f(&g.aspect_ratio),
            "mu" => f(&g.mu),
            "phi" => f(&g.phi),
            "shear_rate" => f(&g.shear_rate),
            "seed" => g.seed.as_ref().map(|l| l.iter().map(|&x| toml::Value::Integer(x as i64)).collect()),
            _ => None,
        }
    };
    let top = GridSpec {
        aspect_ratio: spec.aspect_ratio.clone(),
        mu: spec.mu.clone(),
        phi: spec.phi.clone(),
        shear_rate: spec.shear_rate.clone(),
        seed: spec.seed.clone(),
        ..GridSpec::default()
    };
    let mut axes = Vec::new();
    for (column, key, _) in SWEPT {
        let list = named(grid, column)
            .or_else(|| named(&top, column))
            .unwrap_or_else(|| vec![flat.get(key).cloned().expect("a swept key of the configuration")]);
        axes.push((column.to_string(), key.to_string(), list));
    }
    let mut vary = spec.vary.clone();
    vary.extend(grid.vary.clone());
    for (key, value) in &vary {
        let bad = |allowed: &str| ConfigError::OutOfRange {
            key: format!("{label}.vary.{key}"),
            value: value.to_string(),
            allowed: allowed.into(),
        };
        if SWEPT.iter().any(|s| s.1 == key) {
            return Err(bad("a key other than the five named lists (give it as that list)"));
        }
        if key.starts_with("output.") {
            return Err(bad("a key outside [output] (the sweep sets each point's file and threads)"));
        }
        if !flat.contains_key(key) {
            return Err(bad("a dotted key of the configuration, e.g. \"system.n\""));
        }
        let Some(list) = value.as_array() else {
            return Err(bad("a list of values"));
        };
        axes.push((key.clone(), key.clone(), list.clone()));
    }
    for (column, _, list) in &axes {
        if list.is_empty() {
            return Err(ConfigError::OutOfRange {
                key: format!("{label}.{column}"),
                value: "[]".into(),
                allowed: "a non-empty list".into(),
            });
        }
    }
    Ok(axes)
}

/// Every key of a configuration by dotted name, with its value.
fn flatten(c: &Config) -> std::collections::BTreeMap<String, toml::Value> {
    let mut out = std::collections::BTreeMap::new();
    if let Ok(toml::Value::Table(t)) = toml::Value::try_from(c) {
        for (table, v) in t {
            if let toml::Value::Table(inner) = v {
                for (k, x) in inner {
                    out.insert(format!("{table}.{k}"), x);
                }
            }
        }
    }
    out
}

/// A `set` override must name one key (a dotted name in quotes: a bare `compress.phi_min`
/// is a nested TOML table, which would replace the whole table) and not one that the grid
/// sweeps or the sweep places (`output.*`).
fn check_override(label: &str, key: &str, value: &toml::Value) -> Result<(), ConfigError> {
    let bad = |allowed: &str| ConfigError::OutOfRange {
        key: format!("{label}.set.{key}"),
        value: value.to_string(),
        allowed: allowed.into(),
    };
    if value.is_table() {
        return Err(bad(
            "a single value: write the dotted key in quotes, e.g. \"compress.phi_min\" = 0.64",
        ));
    }
    if SWEPT.iter().any(|s| s.1 == key) {
        return Err(bad(
            "a key the grid does not sweep (give it as the grid's list instead)",
        ));
    }
    if key.starts_with("output.") {
        return Err(bad(
            "a key outside [output] (the sweep sets each point's file and threads)",
        ));
    }
    Ok(())
}

/// When the run file of a point already exists with another protocol or configuration, the
/// reason (naming the first differing key): reusing it would give results of another run.
/// An unreadable file is not judged here (the run or resume reports it).
pub fn existing_differs(c: &Config, protocol: ProtocolKind) -> Option<String> {
    let path = &c.output.path;
    if !path.exists() {
        return None;
    }
    let (kind, text) = read_run_config(path).ok()?;
    let why = match Config::from_toml(&text, "stored configuration") {
        Ok(stored) => config_difference(kind, &stored, protocol, c)?,
        Err(e) => return Some(format!("{}: {e}", path.display())),
    };
    Some(if kind != protocol {
        format!("{} holds {why}; remove it or use another out_dir", path.display())
    } else {
        format!(
            "{} was run with another configuration ({why}); remove it or use another out_dir",
            path.display()
        )
    })
}

/// How a stored run (`stored_kind`, `stored`) differs from the one asked for (`kind`,
/// `wanted`): `None` when they are the same run, else the protocols or the first differing
/// key (`table.key = A there, B here`). `output.*` is not compared.
pub fn config_difference(
    stored_kind: ProtocolKind,
    stored: &Config,
    kind: ProtocolKind,
    wanted: &Config,
) -> Option<String> {
    if stored_kind != kind {
        return Some(format!("a {} run, not {}", stored_kind.name(), kind.name()));
    }
    let mut a = stored.clone();
    a.output = wanted.output.clone();
    if a == *wanted {
        return None;
    }
    let (fa, fc) = (flatten(&a), flatten(wanted));
    Some(
        fa.iter()
            .zip(&fc)
            .find(|(x, y)| x != y)
            .map_or_else(
                || "?".to_string(),
                |(x, y)| format!("{} = {} there, {} here", x.0, x.1, y.1),
            ),
    )
}

/// Particle-steps a point costs: exact for shear runs (N times the steps of transient +
/// strain, by the schedule's own rule), an upper bound for compression cycles (every stage at
/// its relaxation cap). The flag tells which.
pub fn planned_particle_steps(c: &Config, protocol: ProtocolKind) -> Result<(f64, bool), ConfigError> {
    let n = c.system.n as f64;
    Ok(match protocol {
        ProtocolKind::Compress => {
            let p = &c.compress;
            (
                n * p.stages().len() as f64 * p.max_relax_steps as f64,
                false,
            )
        }
        _ => {
            strain_per_step(&c.dynamics)?;
            let run = ShearRun::new(c.shear, None)?;
            let (_, _, total, _) = run.schedule_for(&c.dynamics)?;
            (n * total as f64, true)
        }
    })
}
