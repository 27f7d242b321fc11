//! A two-point sweep: one run file per point, a summary with one row each, and a second call
//! that skips the finished points.

mod cli;

use cli::{run_in, scratch, stderr};

#[test]
fn two_point_sweep_and_restart() {
    let dir = scratch("sweep");
    std::fs::write(
        dir.join("sweep.toml"),
        r#"
[system]
n = 100
phi = 0.45
[dynamics]
shear_rate = 1e-2
[shear]
transient = 0.05
strain = 0.15
[sweep]
protocol = "shear"
mu = [0.0, 1.0]
out_dir = "out"
jobs = 2
"#,
    )
    .unwrap();
    let o = run_in(&dir, &["sweep", "sweep.toml"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let files: Vec<_> = [
        "shear_ar1_mu0_phi0.45_rate1e-2_seed1.h5",
        "shear_ar1_mu1_phi0.45_rate1e-2_seed1.h5",
    ]
    .iter()
    .map(|n| dir.join("out").join(n))
    .collect();
    for f in &files {
        assert!(f.exists(), "{} missing", f.display());
    }
    let summary = std::fs::read_to_string(dir.join("out/summary.csv")).unwrap();
    let rows: Vec<&str> = summary.lines().collect();
    assert_eq!(rows.len(), 3, "{summary}");
    let header: Vec<&str> = rows[0].split(',').collect();
    let col = |name: &str| header.iter().position(|h| *h == name).unwrap();
    for (row, mu) in rows[1..].iter().zip(["0", "1"]) {
        let cells: Vec<&str> = row.split(',').collect();
        assert_eq!(cells[col("mu")], mu);
        assert_eq!(cells[col("status")], "ran");
        let sigma: f64 = cells[col("shear_stress")].parse().unwrap();
        assert!(sigma > 0.0, "{row}");
    }
    // Each row is its file's results.
    let f = hdf5::File::open(&files[1]).unwrap();
    let r: Vec<f64> = f
        .dataset("results/shear_stress")
        .unwrap()
        .read_raw()
        .unwrap();
    let cells: Vec<&str> = rows[2].split(',').collect();
    assert_eq!(cells[col("shear_stress")].parse::<f64>().unwrap(), r[0]);
    drop(f);
    // Restart: both points are skipped and their files left alone.
    let before: Vec<_> = files
        .iter()
        .map(|f| std::fs::metadata(f).unwrap().modified().unwrap())
        .collect();
    let o = run_in(&dir, &["sweep", "sweep.toml"]);
    assert!(o.status.success());
    assert_eq!(stderr(&o).matches(": skipped").count(), 2, "{}", stderr(&o));
    let after: Vec<_> = files
        .iter()
        .map(|f| std::fs::metadata(f).unwrap().modified().unwrap())
        .collect();
    assert_eq!(before, after);
}

#[test]
fn grids_expand_to_their_union_with_overrides() {
    use spherocyl_run::sweep::{expand, parse_sweep};
    let text = r#"
[system]
n = 100
[shear]
strain = 0.5
[sweep]
protocol = "shear"
shear_rate = [1e-2, 1e-3]
out_dir = "o"
[[sweep.grid]]
mu = [0.0]
phi = [0.60, 0.62]
[[sweep.grid]]
mu = [1.0]
phi = [0.55]
set = { "shear.strain" = 2.0, "system.n" = 200 }
[[sweep.grid]]
mu = [0.0]
phi = [0.62]
"#;
    let (base, spec) = parse_sweep(text, "test").unwrap();
    let points = expand(&base, &spec).unwrap();
    // 2 x 2 + 1 x 2, and the third grid repeats two points of the first with the same
    // configuration: they are not added again.
    assert_eq!(points.len(), 6);
    let names: Vec<String> = points
        .iter()
        .map(|p| {
            p.config
                .output
                .path
                .file_name()
                .unwrap()
                .to_string_lossy()
                .into_owned()
        })
        .collect();
    assert_eq!(names[0], "shear_ar1_mu0_phi0.6_rate1e-2_seed1.h5");
    assert_eq!(names[5], "shear_ar1_mu1_phi0.55_rate1e-3_seed1.h5");
    for p in &points[..4] {
        assert_eq!((p.config.shear.strain, p.config.system.n), (0.5, 100));
    }
    for p in &points[4..] {
        assert_eq!((p.config.shear.strain, p.config.system.n), (2.0, 200));
        assert_eq!(p.config.dynamics.mu, 1.0);
    }
    // The error of expanding `text` with one replacement made.
    let error_of = |from: &str, to: &str| {
        let (b, spec) = parse_sweep(&text.replace(from, to), "test").unwrap();
        expand(&b, &spec).unwrap_err().to_string()
    };
    // One file name, two configurations: refused, naming the grid.
    let e = error_of(
        "phi = [0.62]\n",
        "phi = [0.62]\nset = { \"shear.strain\" = 1.0 }\n",
    );
    assert!(e.contains("sweep.grid[2].set"), "{e}");
    // Overrides are checked like `--set`: an unknown key and an out-of-range value are named.
    let e = error_of("\"system.n\" = 200", "\"system.nn\" = 200");
    assert!(e.contains("system.nn"), "{e}");
    let e = error_of("phi = [0.55]", "phi = [0.95]");
    assert!(e.contains("system.phi"), "{e}");
    let e = error_of("phi = [0.55]", "phi = []");
    assert!(e.contains("sweep.grid[1].phi"), "{e}");
    // An override must be one key that the grid does not sweep: a bare dotted key is a
    // nested table (it would replace the whole [shear] table), a swept key would be
    // overwritten by the grid's list.
    let e = error_of("\"shear.strain\" = 2.0", "shear.strain = 2.0");
    assert!(
        e.contains("sweep.grid[1].set.shear") && e.contains("in quotes"),
        "{e}"
    );
    let e = error_of("\"system.n\" = 200", "\"system.phi\" = 0.5");
    assert!(e.contains("sweep.grid[1].set.system.phi"), "{e}");
    let e = error_of("\"system.n\" = 200", "\"output.threads\" = 2");
    assert!(e.contains("outside [output]"), "{e}");
}

#[test]
fn a_finished_point_run_with_another_configuration_is_not_reused() {
    let dir = scratch("sweep_changed");
    let sweep = |strain: &str| {
        format!(
            "[system]\nn = 100\nphi = 0.45\n[dynamics]\nshear_rate = 1e-2\n[shear]\ntransient = 0.05\n\
             strain = {strain}\n[sweep]\nprotocol = \"shear\"\nmu = [0.0]\nout_dir = \"unused\"\njobs = 1\n"
        )
    };
    std::fs::write(dir.join("sweep.toml"), sweep("0.1")).unwrap();
    let o = run_in(&dir, &["sweep", "sweep.toml", "--out-dir", "elsewhere"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let file = dir.join("elsewhere/shear_ar1_mu0_phi0.45_rate1e-2_seed1.h5");
    assert!(file.exists() && !dir.join("unused").exists());
    let plan = run_in(
        &dir,
        &["sweep", "sweep.toml", "--out-dir", "elsewhere", "--plan"],
    );
    let out = String::from_utf8_lossy(&plan.stdout).into_owned();
    // (0.05 + 0.1) / (1e-2 * 0.01) = 1500 steps of 100 particles.
    assert!(
        out.contains("1.500e5") && out.contains("(done)") && out.contains("1 points"),
        "{out}"
    );
    std::fs::write(dir.join("sweep.toml"), sweep("0.2")).unwrap();
    let plan = run_in(
        &dir,
        &["sweep", "sweep.toml", "--out-dir", "elsewhere", "--plan"],
    );
    let out = String::from_utf8_lossy(&plan.stdout).into_owned();
    assert!(
        out.contains("(refused: ") && !out.contains("(done)"),
        "{out}"
    );
    let o = run_in(&dir, &["sweep", "sweep.toml", "--out-dir", "elsewhere"]);
    assert!(!o.status.success());
    let summary = std::fs::read_to_string(dir.join("elsewhere/summary.csv")).unwrap();
    assert!(
        summary.contains("another configuration (shear.strain = 0.1 there, 0.2 here)"),
        "{summary}"
    );
}
