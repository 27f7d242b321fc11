//! Every check that can refuse a run, done before any file is touched: the configuration's
//! ranges, what the backend runs, whether the box fits the particles, the memory the run needs
//! and the steps it plans. A run that passes can still fail (a blow-up, a full disk), but not
//! for a reason known in advance.

use spherocyl_core::protocol::{PreparationPlan, plan_preparation, steps_for_strain, strain_per_step};
use spherocyl_core::{Error, compact};

use crate::backend::Backend;
use crate::config::{Config, ConfigError, ProtocolKind};
use crate::error::RunError;

/// Bytes of memory a run needs per particle, all told: the simulation (about 1 KB), its
/// checkpoint copy and the preparation's work arrays. Measured ~1 KB for the simulation alone
/// (README, "Benchmarks").
pub const BYTES_PER_PARTICLE: f64 = 2048.0;

/// What a run will do, known before it starts.
#[derive(Debug, Clone, PartialEq)]
pub struct RunPlan {
    /// The preparation (the final box, the compression).
    pub preparation: PreparationPlan,
    /// Steps of the protocol (an upper bound for compression cycles).
    pub protocol_steps: f64,
    /// Memory the run needs, in bytes (an estimate).
    pub memory_bytes: f64,
    /// The instruction-set path of the CPU force passes on this machine (`None` on the GPU).
    pub cpu_path: Option<spherocyl_core::SimdPath>,
}

impl RunPlan {
    /// Steps in all: the preparation's compression and the protocol.
    pub fn steps(&self) -> f64 {
        self.preparation.compression_steps + self.protocol_steps
    }
}

fn refuse(key: &str, value: String, allowed: String) -> RunError {
    RunError::Config(ConfigError::OutOfRange {
        key: key.into(),
        value,
        allowed,
    })
}

/// Checks a run of `kind` with `config` on `backend` without touching any file; the plan of a
/// run that may start.
pub fn check(config: &Config, kind: ProtocolKind, backend: Backend) -> Result<RunPlan, RunError> {
    config.validate(kind)?;
    backend.check(kind)?;
    let mut system = config.system;
    if kind == ProtocolKind::Compress {
        system.phi = config.compress.phi_min;
    }
    let too_small = |range: f64, side: f64| {
        refuse(
            "system.n",
            system.n.to_string(),
            format!(
                "enough particles for a box more than twice their interaction range (box too small: the range {} of system.aspect_ratio, the diameters and dynamics.skin needs a box side above {}, this one is {}): more particles, a lower volume fraction or shorter ones",
                compact(range),
                compact(2.0 * range),
                compact(side)
            ),
        )
    };
    let preparation = plan_preparation(&system).map_err(|e| match e {
        Error::BoxTooSmall { range, lengths } => too_small(range, lengths[0]),
        // A cycle prepares its system at compress.phi_min.
        Error::InvalidParameter {
            field: "phi",
            value,
            allowed,
        } if kind == ProtocolKind::Compress => refuse("compress.phi_min", value, allowed),
        other => ConfigError::from_core(other, "system.").into(),
    })?;
    // The run's own neighbour range (its skin) must fit the smallest box of the run too: a
    // compression cycle shrinks the box to phi_max.
    let d_max = if system.big_fraction > 0.0 {
        system.size_ratio.max(1.0)
    } else {
        1.0
    };
    let range = system.aspect_ratio * d_max + d_max + config.dynamics.skin;
    let smallest = match kind {
        ProtocolKind::Compress => {
            preparation.box_side * (config.compress.phi_min / config.compress.phi_max).cbrt()
        }
        _ => preparation.box_side,
    };
    if range >= 0.5 * smallest {
        return Err(too_small(range, smallest));
    }
    let protocol_steps = match kind {
        ProtocolKind::Compress => {
            config.compress.stages().len() as f64 * config.compress.max_relax_steps as f64
        }
        _ => {
            let dg = strain_per_step(&config.dynamics)?;
            let strain = config.shear.transient + config.shear.strain;
            // As the schedule counts, but in f64: the count may not fit a u64.
            let steps = (strain / dg).round();
            if steps < u64::MAX as f64 {
                steps_for_strain(strain, dg) as f64
            } else {
                steps
            }
        }
    };
    let plan = RunPlan {
        preparation,
        protocol_steps,
        memory_bytes: system.n as f64 * BYTES_PER_PARTICLE,
        cpu_path: (backend == Backend::Cpu)
            .then(|| spherocyl_core::SimdPath::default_for(system.aspect_ratio == 0.0)),
    };
    let max = config.output.max_steps as f64;
    if plan.preparation.compression_steps > max {
        return Err(refuse(
            "system.compression_rate",
            compact(system.compression_rate),
            format!(
                "a rate whose compression from phi_insert to phi takes at most `output.max_steps` = {} steps (this one takes {})",
                compact(max),
                compact(plan.preparation.compression_steps)
            ),
        ));
    }
    if plan.steps() > max {
        let (key, value, why) = match kind {
            ProtocolKind::Compress => (
                "compress.max_relax_steps",
                config.compress.max_relax_steps.to_string(),
                "stages x compress.max_relax_steps",
            ),
            _ => (
                "dynamics.shear_rate",
                compact(config.dynamics.shear_rate),
                "(shear.transient + shear.strain) / (|dynamics.shear_rate| dynamics.dt)",
            ),
        };
        return Err(refuse(
            key,
            value,
            format!(
                "a run of at most `output.max_steps` = {} steps; this one needs {} ({why}, plus the preparation): raise `output.max_steps` if you mean it",
                compact(max),
                compact(plan.steps())
            ),
        ));
    }
    if let Some(available) = available_memory() {
        if plan.memory_bytes > available {
            return Err(refuse(
                "system.n",
                system.n.to_string(),
                format!(
                    "a system that fits in memory: this one needs about {} (about {} per particle), this machine has {} available",
                    bytes(plan.memory_bytes),
                    bytes(BYTES_PER_PARTICLE),
                    bytes(available)
                ),
            ));
        }
    }
    Ok(plan)
}

/// The checks of a preparation alone (Python's `System.random`): its parameters, its box and
/// the memory its system needs; errors name the keys without a table (`n`, `phi`).
pub fn check_preparation(
    params: &spherocyl_core::PrepareParams,
) -> Result<PreparationPlan, RunError> {
    let plan = plan_preparation(params)?;
    let memory = params.n as f64 * BYTES_PER_PARTICLE;
    if let Some(available) = available_memory() {
        if memory > available {
            return Err(Error::invalid(
                "n",
                params.n,
                format!(
                    "a system that fits in memory: this one needs about {}, this machine has {} available",
                    bytes(memory),
                    bytes(available)
                ),
            )
            .into());
        }
    }
    Ok(plan)
}

/// Memory available to a new process, in bytes (Linux: `MemAvailable`), when known.
pub fn available_memory() -> Option<f64> {
    let text = std::fs::read_to_string("/proc/meminfo").ok()?;
    let line = text.lines().find(|l| l.starts_with("MemAvailable:"))?;
    let kb: f64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kb * 1024.0)
}

/// Bytes for a person: `3.2 GB`.
pub fn bytes(b: f64) -> String {
    const UNITS: [&str; 5] = ["B", "KB", "MB", "GB", "TB"];
    let mut x = b;
    let mut k = 0;
    while x >= 1000.0 && k + 1 < UNITS.len() {
        x /= 1000.0;
        k += 1;
    }
    format!("{x:.1} {}", UNITS[k])
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_plan_is_refused_naming_the_key_and_how_much() {
        let mut c = Config::default();
        let plan = check(&c, ProtocolKind::Shear, Backend::Cpu).unwrap();
        assert_eq!(plan.protocol_steps, 400_000.0);
        c.dynamics.shear_rate = 1e-300;
        let e = check(&c, ProtocolKind::Shear, Backend::Cpu).unwrap_err().to_string();
        assert!(e.contains("dynamics.shear_rate") && e.contains("output.max_steps"), "{e}");
        c.dynamics.shear_rate = 1e-3;
        c.system.compression_rate = 1e-300;
        let e = check(&c, ProtocolKind::Shear, Backend::Cpu).unwrap_err().to_string();
        assert!(e.contains("system.compression_rate"), "{e}");
        c.system.compression_rate = 0.02;
        c.system.n = 2;
        let e = check(&c, ProtocolKind::Shear, Backend::Cpu).unwrap_err().to_string();
        assert!(e.contains("box too small") && e.contains("`system.n`"), "{e}");
        // A compression cycle's box is smallest at phi_max.
        c.system.n = 30;
        c.compress.phi_min = 0.3;
        c.compress.phi_max = 0.62;
        c.compress.phi_step = 0.02;
        let e = check(&c, ProtocolKind::Compress, Backend::Cpu).unwrap_err().to_string();
        assert!(e.contains("box too small"), "{e}");
        c.system.n = 1000;
        c.system.phi = 1e-300;
        let e = check(&c, ProtocolKind::Shear, Backend::Cpu).unwrap_err().to_string();
        assert!(e.contains("system.phi") && e.contains("1e-300") && e.len() < 400, "{e}");
        if available_memory().is_some() {
            c.system.phi = 0.58;
            c.system.n = 4_000_000_000;
            let e = check(&c, ProtocolKind::Shear, Backend::Cpu).unwrap_err().to_string();
            assert!(e.contains("system.n") && e.contains("memory"), "{e}");
        }
    }
}
