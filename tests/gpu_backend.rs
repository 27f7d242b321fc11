//! The GPU backend behind the run drivers: a shear run writes the same file as on the CPU, a
//! sweep runs as one batched ensemble whose points equal single GPU runs, and an interrupted
//! batch resumes bit for bit. Runs on lavapipe in CI. (The command line's backend flags are
//! tested in `gpu_cli.rs`: a child process inherits HDF5's file locks, so spawning one here
//! would race the in-process runs.)
#![cfg(feature = "gpu")]

mod cli;

use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicUsize, Ordering};

use cli::{dataset_bits, scratch};
use spherocyl_run::config::{Config, ProtocolKind};
use spherocyl_run::gpu::Precision;
use spherocyl_run::progress::Silent;
use spherocyl_run::sweep::{PointStatus, SweepPoint, sweep_points};
use spherocyl_run::{Backend, Interrupt, Outcome, RunOptions, start};

const SWEEP: &str = r#"
[system]
n = 100
phi = 0.45
[dynamics]
shear_rate = 1e-2
[shear]
transient = 0.1
strain = 0.3
sample_interval = 0.01
snapshot_interval = 0.2
[sweep]
protocol = "shear"
aspect_ratio = [0.0, 1.0]
mu = [0.0, 1.0]
out_dir = "out"
"#;

fn gpu() -> RunOptions {
    RunOptions {
        backend: Backend::Gpu(Precision::F64),
        ..Default::default()
    }
}

/// Runs the sweep file of `dir` into `dir/out`; each point with its status, and the summary.
fn run_sweep(dir: &Path, opts: &RunOptions) -> (Vec<(SweepPoint, PointStatus)>, PathBuf) {
    let (spec, points) = sweep_points(&dir.join("sweep.toml"), Some(&dir.join("out"))).unwrap();
    let (statuses, summary) = spherocyl_run::sweep::run_sweep(&spec, &points, opts, &mut Silent).unwrap();
    (points.into_iter().zip(statuses).collect(), summary)
}

/// Every dataset of a run file except the stored configuration (it names the file).
fn physics_bits(path: &Path) -> Vec<(String, Vec<u64>)> {
    dataset_bits(path)
        .into_iter()
        .filter(|(name, _)| !name.starts_with("/parameters"))
        .collect()
}

fn result(path: &Path, name: &str) -> (f64, f64) {
    let f = hdf5::File::open(path).unwrap();
    let v: Vec<f64> = f.dataset(&format!("results/{name}")).unwrap().read_raw().unwrap();
    (v[0], v[1])
}

fn sweep_files(dir: &Path) -> Vec<PathBuf> {
    let mut v: Vec<PathBuf> = std::fs::read_dir(dir.join("out"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == "h5"))
        .collect();
    v.sort();
    v
}

#[test]
fn a_gpu_sweep_is_one_batch_whose_points_equal_single_gpu_runs() {
    let dir = scratch("gpu_sweep");
    std::fs::write(dir.join("sweep.toml"), SWEEP).unwrap();
    let (points, summary) = run_sweep(&dir, &gpu());
    assert_eq!(points.len(), 4);
    assert!(points.iter().all(|(_, s)| *s == PointStatus::Ran), "{points:?}");
    assert!(summary.exists());
    let files = sweep_files(&dir);
    assert_eq!(files.len(), 4);
    let f = hdf5::File::open(&files[0]).unwrap();
    let backend: hdf5::types::VarLenUnicode =
        f.group("results").unwrap().attr("backend").unwrap().read_scalar().unwrap();
    assert!(backend.as_str().starts_with("gpu (f64 batch of 4)"), "{}", backend.as_str());
    drop(f);
    // One point alone on the device gives the same file, bit for bit.
    let (p, _) = &points[3];
    let mut config: Config = p.config.clone();
    config.output.path = dir.join("alone.h5");
    assert_eq!(start(&config, ProtocolKind::Shear, &gpu(), &mut Silent).unwrap(), Outcome::Finished);
    assert_eq!(physics_bits(&config.output.path), physics_bits(&p.config.output.path));
    // And on the CPU the same system gives the same physics within its error bars.
    config.output.path = dir.join("cpu.h5");
    start(&config, ProtocolKind::Shear, &RunOptions::default(), &mut Silent).unwrap();
    for name in ["shear_stress", "pressure", "s2"] {
        let (a, ea) = result(&config.output.path, name);
        let (b, eb) = result(&p.config.output.path, name);
        assert!((a - b).abs() <= 3.0 * (ea * ea + eb * eb).sqrt(), "{name}: {a} ± {ea} vs {b} ± {eb}");
    }
    // A second call skips every finished point.
    let (again, _) = run_sweep(&dir, &gpu());
    assert!(again.iter().all(|(_, s)| *s == PointStatus::Skipped), "{again:?}");
}

#[test]
fn an_interrupted_batch_resumes_bit_for_bit() {
    let whole = scratch("gpu_batch_whole");
    let cut = scratch("gpu_batch_cut");
    for d in [&whole, &cut] {
        std::fs::write(d.join("sweep.toml"), SWEEP).unwrap();
    }
    run_sweep(&whole, &gpu());
    // Stop at the second poll once every point is prepared and started (the preparations
    // poll too): after two chunks of the driver, 1000 of the 4000 steps.
    let (_, planned) = sweep_points(&cut.join("sweep.toml"), Some(&cut.join("out"))).unwrap();
    let files: Vec<PathBuf> = planned.iter().map(|p| p.config.output.path.clone()).collect();
    let calls = Arc::new(AtomicUsize::new(0));
    let c = calls.clone();
    let opts = RunOptions {
        interrupt: Interrupt {
            // Prepared and started: each file holds its first snapshot (a laid-out file without
            // data is about 100 kB; the chunks of the first snapshot take it past 1.3 MB).
            poll: Some(Arc::new(move || {
                files
                    .iter()
                    .all(|f| std::fs::metadata(f).is_ok_and(|m| m.len() > 1_000_000))
                    && c.fetch_add(1, Ordering::SeqCst) >= 1
            })),
            ..Default::default()
        },
        ..gpu()
    };
    let (points, _) = run_sweep(&cut, &opts);
    assert!(points.iter().all(|(_, s)| *s == PointStatus::Interrupted), "{points:?}");
    for (p, _) in &points {
        assert!(spherocyl_run::io::checkpoint_path(&p.config.output.path).exists());
    }
    let (points, _) = run_sweep(&cut, &gpu());
    assert!(points.iter().all(|(_, s)| *s == PointStatus::Resumed), "{points:?}");
    for (a, b) in sweep_files(&whole).iter().zip(sweep_files(&cut)) {
        assert_eq!(physics_bits(a), physics_bits(&b), "{}", b.display());
    }
}

#[test]
fn a_system_that_blows_up_fails_alone_while_the_batch_goes_on() {
    let dir = scratch("gpu_batch_blowup");
    std::fs::write(
        dir.join("sweep.toml"),
        r#"
[system]
n = 100
aspect_ratio = 0.0
phi = 0.62
[shear]
transient = 0.0
strain = 5.0
sample_interval = 0.01
[sweep]
protocol = "shear"
out_dir = "out"
[[sweep.grid]]
shear_rate = [1.0]
[[sweep.grid]]
shear_rate = [1e-2]
set = { "shear.strain" = 0.1 }
"#,
    )
    .unwrap();
    let (points, _) = run_sweep(&dir, &gpu());
    match &points[0].1 {
        PointStatus::Failed(m) => assert!(m.contains("instability") || m.contains("unstable"), "{m}"),
        s => panic!("the rate-1 point should blow up: {s:?}"),
    }
    assert_eq!(points[1].1, PointStatus::Ran, "{points:?}");
}
