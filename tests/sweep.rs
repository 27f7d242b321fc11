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
    let files: Vec<_> = ["shear_ar1_mu0_phi0.45_rate1e-2_seed1.h5", "shear_ar1_mu1_phi0.45_rate1e-2_seed1.h5"]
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
        assert_eq!(cells[col("status")], "done");
        let sigma: f64 = cells[col("shear_stress")].parse().unwrap();
        assert!(sigma > 0.0, "{row}");
    }
    // Each row is its file's results.
    let f = hdf5::File::open(&files[1]).unwrap();
    let r: Vec<f64> = f.dataset("results/shear_stress").unwrap().read_raw().unwrap();
    let cells: Vec<&str> = rows[2].split(',').collect();
    assert_eq!(cells[col("shear_stress")].parse::<f64>().unwrap(), r[0]);
    drop(f);
    // Restart: both points are skipped and their files left alone.
    let before: Vec<_> = files.iter().map(|f| std::fs::metadata(f).unwrap().modified().unwrap()).collect();
    let o = run_in(&dir, &["sweep", "sweep.toml"]);
    assert!(o.status.success());
    assert_eq!(stderr(&o).matches("Skipped").count(), 2, "{}", stderr(&o));
    let after: Vec<_> = files.iter().map(|f| std::fs::metadata(f).unwrap().modified().unwrap()).collect();
    assert_eq!(before, after);
}
