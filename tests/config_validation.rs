//! Bad configurations are refused before anything runs, with a message that names the key,
//! the value and the allowed range; nothing is written.

mod cli;

use cli::{run_in, scratch, stderr};

fn refused(args: &[&str], key: &str, value: &str, range_words: &str) {
    let dir = scratch(&format!("config_{}", key.replace('.', "_")));
    let o = run_in(&dir, args);
    let e = stderr(&o);
    assert!(!o.status.success(), "{args:?} was accepted");
    assert!(
        e.contains(&format!("`{key}`")),
        "{args:?}: no key `{key}` in: {e}"
    );
    assert!(e.contains(value), "{args:?}: no value {value} in: {e}");
    assert!(
        e.contains(range_words),
        "{args:?}: no range `{range_words}` in: {e}"
    );
    assert!(!e.contains("panicked"), "{e}");
    assert!(
        std::fs::read_dir(&dir).unwrap().next().is_none(),
        "{args:?} wrote files before refusing"
    );
}

#[test]
fn out_of_range_values_are_named() {
    refused(
        &["shear", "--phi", "0.9"],
        "system.phi",
        "0.9",
        "0 < phi <= 0.76",
    );
    refused(&["shear", "--phi", "0"], "system.phi", "0", "0 < phi");
    refused(
        &["shear", "--ar", "-1"],
        "system.aspect_ratio",
        "-1",
        ">= 0",
    );
    refused(&["shear", "--mu", "-0.5"], "dynamics.mu", "-0.5", ">= 0");
    refused(
        &["shear", "--set", "system.relaxation=annealed"],
        "system.relaxation",
        "annealed",
        "expected `damped` or `fire`",
    );
    refused(&["shear", "--n", "1"], "system.n", "1", "at least 2");
    refused(
        &["shear", "--set", "dynamics.restitution=1.5"],
        "dynamics.restitution",
        "1.5",
        "0 < e <= 1",
    );
    refused(
        &["shear", "--set", "dynamics.restitution=0"],
        "dynamics.restitution",
        "0",
        "0 < e <= 1",
    );
    refused(
        &["shear", "--set", "dynamics.dt=0.5"],
        "dynamics.dt",
        "0.5",
        "contact time",
    );
    refused(
        &["shear", "--set", "dynamics.dt=-0.01"],
        "dynamics.dt",
        "-0.01",
        "> 0",
    );
    refused(
        &["shear", "--rate", "0"],
        "dynamics.shear_rate",
        "0",
        "0 < rate <= 1",
    );
    refused(&["shear", "--strain", "-1"], "shear.strain", "-1", "> 0");
    refused(
        &["compress", "--phi-min", "0.7", "--phi-max", "0.65"],
        "compress.phi_min",
        "0.7",
        "phi_min < `compress.phi_max`",
    );
    refused(
        &["compress", "--phi-max", "0.8"],
        "compress.phi_max",
        "0.8",
        "<= 0.76",
    );
    refused(
        &["pressure-shear", "--pressure", "-1"],
        "pressure_shear.pressure",
        "-1",
        "> 0",
    );
    refused(
        &["shear", "--checkpoint-interval", "0"],
        "output.checkpoint_interval",
        "0",
        "> 0",
    );
}

#[test]
fn unknown_keys_are_refused() {
    let dir = scratch("config_unknown");
    std::fs::write(dir.join("bad.toml"), "[shear]\nstrian = 2.0\n").unwrap();
    let o = run_in(&dir, &["shear", "--config", "bad.toml"]);
    let e = stderr(&o);
    assert!(!o.status.success());
    assert!(e.contains("strian") && e.contains("bad.toml"), "{e}");
    std::fs::write(dir.join("bad2.toml"), "[shaer]\nstrain = 2.0\n").unwrap();
    let e = stderr(&run_in(&dir, &["shear", "--config", "bad2.toml"]));
    assert!(e.contains("shaer"), "{e}");
    let e = stderr(&run_in(&dir, &["shear", "--set", "system.nn=3"]));
    assert!(e.contains("unknown key `system.nn`"), "{e}");
    let e = stderr(&run_in(&dir, &["shear", "--set", "system.n=-3"]));
    assert!(e.contains("system.n"), "{e}");
    let e = stderr(&run_in(&dir, &["shear", "--config", "missing.toml"]));
    assert!(e.contains("missing.toml"), "{e}");
}

#[test]
fn show_config_prints_the_effective_configuration() {
    let dir = scratch("config_show");
    std::fs::write(
        dir.join("c.toml"),
        "[system]\nn = 321\n[shear]\nstrain = 4.5\n",
    )
    .unwrap();
    let o = run_in(
        &dir,
        &[
            "show-config",
            "--config",
            "c.toml",
            "--mu",
            "0.25",
            "--set",
            "shear.blocks=7",
        ],
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let text = String::from_utf8(o.stdout).unwrap();
    let c = spherocyl_run::config::Config::from_toml(&text, "show-config").unwrap();
    assert_eq!(c.system.n, 321);
    assert_eq!(c.shear.strain, 4.5);
    assert_eq!(c.dynamics.mu, 0.25);
    assert_eq!(c.shear.blocks, 7);
    // Every other key is at its default: the paper's AR = 1, mu = 1 system.
    let d = spherocyl_run::config::Config::default();
    assert_eq!(c.system.aspect_ratio, 1.0);
    assert_eq!(c.dynamics.restitution, d.dynamics.restitution);
    for table in [
        "[system]",
        "[dynamics]",
        "[shear]",
        "[pressure_shear]",
        "[compress]",
        "[output]",
    ] {
        assert!(text.contains(table), "{table} missing from:\n{text}");
    }
}

#[test]
fn example_configurations_are_valid() {
    use spherocyl_run::config::{Config, ProtocolKind};
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("examples");
    for (file, kind) in [
        ("shear.toml", ProtocolKind::Shear),
        ("pressure_shear.toml", ProtocolKind::PressureShear),
        ("compress.toml", ProtocolKind::Compress),
    ] {
        let c = Config::from_file(&root.join(file)).unwrap();
        c.validate(kind).unwrap_or_else(|e| panic!("{file}: {e}"));
    }
    let (base, spec) = spherocyl_run::sweep::read_sweep(&root.join("sweep.toml")).unwrap();
    let points = spherocyl_run::sweep::expand(&base, &spec).unwrap();
    assert_eq!(points.len(), 18);
}

/// The paper's sweep files (every budget) expand and validate, and a run file that two of a
/// budget's sweeps share has one configuration in both (the reproduction runs each once).
#[test]
fn paper_sweeps_are_valid_and_consistent() {
    use std::collections::BTreeMap;
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("examples/paper");
    for budget in ["quick", "standard", "full"] {
        let mut seen: BTreeMap<std::path::PathBuf, (String, spherocyl_run::config::Config)> =
            BTreeMap::new();
        let mut files = 0;
        for entry in std::fs::read_dir(root.join(budget)).unwrap() {
            let path = entry.unwrap().path();
            if path.extension().is_none_or(|e| e != "toml") {
                continue;
            }
            files += 1;
            let (base, spec) = spherocyl_run::sweep::read_sweep(&path)
                .unwrap_or_else(|e| panic!("{}: {e}", path.display()));
            let points = spherocyl_run::sweep::expand(&base, &spec)
                .unwrap_or_else(|e| panic!("{}: {e}", path.display()));
            assert!(!points.is_empty());
            for p in points {
                let name = path.display().to_string();
                if let Some((other, c)) = seen.get(&p.config.output.path) {
                    assert_eq!(
                        c,
                        &p.config,
                        "{} differs between {other} and {name}",
                        p.config.output.path.display()
                    );
                } else {
                    seen.insert(p.config.output.path.clone(), (name, p.config));
                }
            }
        }
        assert_eq!(files, 8, "{budget}: one sweep per figure");
    }
}
