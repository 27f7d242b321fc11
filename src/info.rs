//! Reading a run file back: parameters, progress and results, as text or JSON.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use serde_json::{Value, json};

use crate::io::checkpoint_path;
use crate::io::h5md::Ctx;
use crate::run::{RunError, read_run_config};

/// What a run file says about its run.
#[derive(Debug, Clone)]
pub struct RunInfo {
    /// The file.
    pub path: PathBuf,
    /// Protocol name.
    pub protocol: String,
    /// Effective configuration (TOML).
    pub config_toml: String,
    /// Samples written.
    pub samples: usize,
    /// Snapshots written.
    pub snapshots: usize,
    /// Compression stages written.
    pub stages: usize,
    /// Strain and step of the last sample.
    pub last_sample: Option<(f64, i64)>,
    /// Whether a checkpoint is waiting to be resumed.
    pub checkpoint: bool,
    /// Whether the results are written.
    pub complete: bool,
    /// Results: each dataset (`[mean, error]` pairs as objects) and attribute.
    pub results: BTreeMap<String, Value>,
}

fn num(x: f64) -> Value {
    serde_json::Number::from_f64(x).map_or(Value::Null, Value::Number)
}

/// Reads the run file at `path`.
pub fn read_info(path: &Path) -> Result<RunInfo, RunError> {
    let (kind, config_toml) = read_run_config(path)?;
    let file = hdf5::File::open(path).ctx(path, "cannot open the run file")?;
    let len = |name: &str| file.dataset(name).map(|d| d.shape()[0]).unwrap_or(0);
    let samples = len("observables/strain/value");
    let last_sample = if samples > 0 {
        let strain: Vec<f64> = file
            .dataset("observables/strain/value")
            .and_then(|d| d.read_raw())
            .ctx(path, "cannot read the strain series")?;
        let step: Vec<i64> = file
            .dataset("observables/strain/step")
            .and_then(|d| d.read_raw())
            .ctx(path, "cannot read the strain series")?;
        Some((strain[samples - 1], step[samples - 1]))
    } else {
        None
    };
    let mut results = BTreeMap::new();
    let mut complete = false;
    if let Ok(g) = file.group("results") {
        for name in g.member_names().ctx(path, "cannot list the results")? {
            let d = g.dataset(&name).ctx(path, "cannot open a result")?;
            let v: Vec<f64> = d.read_raw().ctx(path, "cannot read a result")?;
            let is_pair = d.attr("columns").is_ok() && v.len() == 2;
            let value = if is_pair {
                json!({"mean": num(v[0]), "error": num(v[1])})
            } else if v.len() == 1 {
                num(v[0])
            } else {
                Value::Array(v.into_iter().map(num).collect())
            };
            results.insert(name, value);
        }
        for name in g
            .attr_names()
            .ctx(path, "cannot list the result attributes")?
        {
            let a = g.attr(&name).ctx(path, "cannot open a result attribute")?;
            let value = match a.read_scalar::<f64>() {
                Ok(x) => num(x),
                Err(_) => a
                    .read_scalar::<hdf5::types::VarLenUnicode>()
                    .map(|s| Value::String(s.as_str().to_string()))
                    .unwrap_or(Value::Null),
            };
            if name == "complete" {
                complete = value == json!(1.0);
            }
            results.insert(name, value);
        }
    }
    Ok(RunInfo {
        path: path.to_path_buf(),
        protocol: kind.name().to_string(),
        config_toml,
        samples,
        snapshots: len("particles/all/position/value"),
        stages: len("observables/stages/phi/value"),
        last_sample,
        checkpoint: checkpoint_path(path).exists(),
        complete,
        results,
    })
}

impl RunInfo {
    /// The results as a JSON object (`null` for values that are not numbers, such as the
    /// error of a too-short series).
    pub fn to_json(&self) -> Value {
        json!({
            "file": self.path.display().to_string(),
            "protocol": self.protocol,
            "complete": self.complete,
            "samples": self.samples,
            "snapshots": self.snapshots,
            "stages": self.stages,
            "checkpoint": self.checkpoint,
            "results": self.results,
        })
    }

    /// A readable summary.
    pub fn to_text(&self) -> String {
        let mut out = format!("{}: {} run\n", self.path.display(), self.protocol);
        out.push_str("\n[parameters]\n");
        out.push_str(&self.config_toml);
        out.push_str("\n[progress]\n");
        out.push_str(&format!(
            "samples {}  snapshots {}  stages {}\n",
            self.samples, self.snapshots, self.stages
        ));
        if let Some((strain, step)) = self.last_sample {
            out.push_str(&format!("last sample: strain {strain:.4} at step {step}\n"));
        }
        out.push_str(if self.complete {
            "finished\n"
        } else if self.checkpoint {
            "unfinished, checkpoint present: `spherocyl resume` continues it\n"
        } else {
            "unfinished, no checkpoint: `spherocyl resume` starts it over\n"
        });
        if !self.results.is_empty() {
            out.push_str("\n[results]\n");
            for (k, v) in &self.results {
                let text = match v {
                    Value::Object(o) => format!(
                        "{} +- {}",
                        o.get("mean").map_or("?".into(), |x| x.to_string()),
                        o.get("error").map_or("?".into(), |x| x.to_string())
                    ),
                    Value::Array(a) if a.len() > 9 => format!("[{} values]", a.len()),
                    other => other.to_string(),
                };
                out.push_str(&format!("{k} = {text}\n"));
            }
        }
        out
    }
}
