//! Seeded fuzzing of configurations and flags: whatever values the keys get, the checks made
//! before a run (`Config::set`, `Config::from_toml`, `preflight::check`, `spherocyl ... --check`)
//! never panic and never abort, and every refusal names its key. `SPHEROCYL_FUZZ_CASES` sets
//! the number of cases (CI runs the default; `benches/fuzz.sh` runs many more).

mod cli;

use proptest::prelude::*;
use proptest::test_runner::{Config as Runner, RngAlgorithm, TestRng, TestRunner};
use spherocyl_run::config::{Config, ProtocolKind};
use spherocyl_run::{Backend, preflight};

fn cases(default: u32) -> u32 {
    std::env::var("SPHEROCYL_FUZZ_CASES")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(default)
}

/// A seeded runner: the same cases every time.
fn runner(cases: u32) -> TestRunner {
    TestRunner::new_with_rng(
        Runner {
            cases,
            failure_persistence: None,
            ..Runner::default()
        },
        TestRng::from_seed(RngAlgorithm::ChaCha, &[7; 32]),
    )
}

/// Every key of the configuration, by dotted name.
fn keys() -> Vec<String> {
    let mut out = Vec::new();
    if let Ok(toml::Value::Table(t)) = toml::Value::try_from(Config::default()) {
        for (table, v) in t {
            if let toml::Value::Table(inner) = v {
                out.extend(inner.keys().map(|k| format!("{table}.{k}")));
            }
        }
    }
    out
}

/// Values a key may be given as text: the extremes of every number, wrong types, garbage.
fn value() -> impl Strategy<Value = String> {
    prop_oneof![
        prop_oneof![
            Just("0"),
            Just("-0.0"),
            Just("-1"),
            Just("1"),
            Just("2"),
            Just("1e-300"),
            Just("1e300"),
            Just("1e400"),
            Just("-1e400"),
            Just("nan"),
            Just("inf"),
            Just("-inf"),
            Just("18446744073709551615"),
            Just("9223372036854775807"),
            Just("-9223372036854775808"),
            Just("4294967296"),
            Just("\"text\""),
            Just("[1, 2.5, 0.3]"),
            Just("{ a = 1 }"),
            Just("true"),
            Just(""),
            Just("0x10"),
        ]
        .prop_map(String::from),
        any::<f64>().prop_map(|x| format!("{x:e}")),
        (-10.0f64..10.0).prop_map(|x| x.to_string()),
        (0.0f64..1.0).prop_map(|x| x.to_string()),
        any::<i64>().prop_map(|k| k.to_string()),
        (0u64..5000).prop_map(|k| k.to_string()),
    ]
}

/// Whether an error message names one of the configuration's keys, as `table.key` in
/// backticks (or, for a value TOML cannot read, the override `table.key=value`).
fn names_a_key(message: &str, keys: &[String]) -> bool {
    keys.iter()
        .any(|k| message.contains(&format!("`{k}`")) || message.contains(&format!("`{k}=")))
}

#[test]
fn random_values_of_any_key_are_refused_by_name_or_planned() {
    let keys = keys();
    let pick = (0..keys.len(), value());
    let accepted = std::cell::Cell::new(0u32);
    runner(cases(3000))
        .run(&prop::collection::vec(pick, 1..4), |changes| {
            let mut c = Config::default();
            c.output.path = "never-written.h5".into();
            for (k, v) in &changes {
                if let Err(e) = c.set(&keys[*k], v) {
                    let m = e.to_string();
                    prop_assert!(m.contains(&keys[*k]), "set {}={v}: {m}", keys[*k]);
                }
            }
            for kind in [ProtocolKind::Shear, ProtocolKind::PressureShear, ProtocolKind::Compress] {
                match preflight::check(&c, kind, Backend::Cpu) {
                    Ok(plan) => {
                        accepted.set(accepted.get() + 1);
                        prop_assert!(plan.steps().is_finite() && plan.steps() <= c.output.max_steps as f64);
                        prop_assert!(plan.preparation.box_side.is_finite());
                    }
                    Err(e) => {
                        let m = e.to_string();
                        prop_assert!(names_a_key(&m, &keys), "{changes:?}: {m}");
                        prop_assert!(m.len() < 1000, "an unreadable message: {m}");
                    }
                }
            }
            Ok(())
        })
        .unwrap();
    assert!(accepted.get() > 0, "every case was refused: the fuzz tests nothing that runs");
    assert!(!std::path::Path::new("never-written.h5").exists());
}

#[test]
fn random_configuration_files_are_read_or_refused_without_panicking() {
    let keys = keys();
    let line = (prop::sample::select(keys.clone()), value())
        .prop_map(|(k, v)| {
            let (table, key) = k.split_once('.').expect("dotted");
            format!("[{table}]\n{key} = {v}\n")
        });
    let junk = prop_oneof![
        Just("system = [100, 2.5, 0.3]\n".to_string()),
        Just("[system\n".to_string()),
        Just("n = 5\n".to_string()),
        Just("[nothing]\nx = 1\n".to_string()),
        "[ -~]{0,40}".prop_map(|s| format!("{s}\n")),
    ];
    runner(cases(1000))
        .run(&prop::collection::vec(prop_oneof![line, junk], 0..5), |parts| {
            let text: String = parts.concat();
            if let Ok(c) = Config::from_toml(&text, "fuzz") {
                for kind in [ProtocolKind::Shear, ProtocolKind::Compress] {
                    if let Err(e) = preflight::check(&c, kind, Backend::Cpu) {
                        prop_assert!(names_a_key(&e.to_string(), &keys), "{text}: {e}");
                    }
                }
            }
            Ok(())
        })
        .unwrap();
    let e = Config::from_toml("system = [100, 2.5, 0.3]\n", "t").unwrap_err().to_string();
    assert!(e.contains("`system` must be a table"), "{e}");
}

#[test]
fn random_flags_never_panic_and_name_what_they_refuse() {
    let flags = [
        "--n", "--ar", "--mu", "--phi", "--rate", "--strain", "--transient", "--pressure",
        "--phi-min", "--phi-max", "--seed", "--threads", "--checkpoint-interval",
    ];
    let dir = cli::scratch("fuzz_flags");
    let arg = (prop::sample::select(flags.to_vec()), value());
    let commands = prop::sample::select(vec!["shear", "pressure-shear", "compress"]);
    runner(cases(150))
        .run(&(commands, prop::collection::vec(arg, 1..4)), |(command, args)| {
            let mut all = vec![command.to_string(), "--check".to_string(), "--quiet".to_string()];
            for (f, v) in &args {
                all.push(f.to_string());
                all.push(v.clone());
            }
            let o = cli::bin().current_dir(&dir).args(&all).output().unwrap();
            let e = cli::stderr(&o);
            let code = o.status.code();
            // 0: planned; 1: refused by the engine; 2: refused by the argument parser.
            prop_assert!(matches!(code, Some(0..=2)), "{all:?}: exit {code:?}: {e}");
            prop_assert!(!e.contains("panicked"), "{all:?}: {e}");
            if code == Some(1) {
                prop_assert!(names_a_key(&e, &keys()), "{all:?}: {e}");
            }
            if code == Some(2) {
                prop_assert!(flags.iter().any(|f| e.contains(f)), "{all:?}: {e}");
            }
            Ok(())
        })
        .unwrap();
    assert!(std::fs::read_dir(&dir).unwrap().next().is_none(), "--check wrote a file");
}
