//! Reading a run file back: parameters, progress and results, as text or JSON.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use serde_json::{Value, json};


use crate::error::RunError;
use crate::io::{Ctx, read_results, read_run_config};
use crate::schema::{STAGE_FIELDS, checkpoint_path, h5, observable_path, particle_path, stage_path};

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
    /// What is wrong with the file, if anything.
    pub warnings: Vec<String>,
}


/// Why the run file at `path` cannot be read, said as a person needs it: a run in progress
/// holds it, or it is damaged and its checkpoint can (or cannot) rebuild it.
pub fn unreadable(path: &Path, e: crate::io::IoError) -> crate::io::IoError {
    use crate::io::IoError;
    if !path.exists() {
        return e;
    }
    let message = if let Some(holder) = crate::lock::holder(path) {
        format!("in use by a running spherocyl run ({holder}): it can be read when that run ends")
    } else {
        let ckpt = checkpoint_path(path);
        match crate::io::read_checkpoint(&ckpt) {
            Ok(c) => format!(
                "the run file cannot be read ({e}); its checkpoint (step {}) is sound: `spherocyl resume {}` rebuilds it",
                c.sim.step,
                path.display()
            ),
            Err(_) if ckpt.exists() => {
                format!("the run file cannot be read ({e}), and its checkpoint is damaged too")
            }
            Err(_) => return e,
        }
    };
    IoError::Format {
        path: path.to_path_buf(),
        message,
    }
}

/// Reads the run file at `path`; a file that cannot be read is reported by [`unreadable`],
/// whichever part of it fails (a kill in the middle of a flush can leave a file whose
/// configuration reads and whose series do not).
pub fn read_info(path: &Path) -> Result<RunInfo, RunError> {
    read_info_of(path).map_err(|e| match e {
        RunError::Io(e) => unreadable(path, e).into(),
        other => other,
    })
}

fn read_info_of(path: &Path) -> Result<RunInfo, RunError> {
    let (kind, config_toml) = read_run_config(path)?;
    let file = hdf5::File::open(path).ctx(path, "cannot open the run file")?;
    let len = |name: &str| file.dataset(name).map(|d| d.shape()[0]).unwrap_or(0);
    let strain = observable_path(h5::STRAIN, h5::VALUE);
    let mut samples = len(&strain);
    let mut warnings = Vec::new();
    let last_sample = if samples > 0 {
        let value: Vec<f64> = file
            .dataset(&strain)
            .and_then(|d| d.read_raw())
            .ctx(path, "cannot read the strain series")?;
        let step: Vec<i64> = file
            .dataset(&observable_path(h5::STRAIN, h5::STEP))
            .and_then(|d| d.read_raw())
            .ctx(path, "cannot read the strain series")?;
        // A row whose write failed half-way (a full disk) holds zeros: its step does not follow
        // the one before.
        let n = step.len().min(value.len()).min(samples);
        if n >= 2 && step[n - 1] <= step[n - 2] {
            warnings.push(format!(
                "the last sample row is incomplete (a write failed); `spherocyl resume {}` rewrites it",
                path.display()
            ));
            samples = n - 1;
        }
        (samples > 0).then(|| (value[samples - 1], step[samples - 1]))
    } else {
        None
    };
    let (results, complete) = read_results(&file, path)?;
    Ok(RunInfo {
        warnings,
        path: path.to_path_buf(),
        protocol: kind.name().to_string(),
        config_toml,
        samples,
        snapshots: len(&particle_path("position", h5::VALUE)),
        stages: len(&stage_path(STAGE_FIELDS[0].name, h5::VALUE)),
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
            "warnings": self.warnings,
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
        for w in &self.warnings {
            out.push_str(&format!("warning: {w}\n"));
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
