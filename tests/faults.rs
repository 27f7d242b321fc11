//! The fault suite of docs/reliability.md: a run killed at every point where it writes (its
//! file's creation, samples, snapshots, each step of a checkpoint, the results, a resume), a
//! full disk, a file-size limit, damaged run files and checkpoints, foreign checkpoints, a
//! second writer, unwritable places and bad exports. Each case ends with the last finished
//! data intact and, where the run can go on, a run file bit-identical to the one done in one
//! go; each refusal names its cause.

mod cli;

use std::path::Path;
use std::process::{Command, Output, Stdio};
use std::thread::sleep;
use std::time::{Duration, Instant};

use cli::{bin, dataset_bits, run_in, scratch, stderr};

/// A small shear run of several driver chunks (20 000 steps of 60 particles), checkpointing
/// after every chunk.
const SHEAR: [&str; 20] = [
    "shear",
    "--n",
    "60",
    "--phi",
    "0.45",
    "--rate",
    "2e-3",
    "--transient",
    "0.1",
    "--strain",
    "0.3",
    "--set",
    "shear.snapshot_interval=0.1",
    "--seed",
    "3",
    "--checkpoint-interval",
    "1e-9",
    "--threads",
    "1",
    "--quiet",
];

/// The tests of this file run real processes and time some of them: one at a time.
static SERIAL: std::sync::Mutex<()> = std::sync::Mutex::new(());

fn serial() -> std::sync::MutexGuard<'static, ()> {
    SERIAL.lock().unwrap_or_else(|e| e.into_inner())
}

fn with(args: &[&str], extra: &[&str]) -> Vec<String> {
    args.iter().chain(extra).map(|s| s.to_string()).collect()
}

/// Runs the binary in `dir` with `args`, and `SPHEROCYL_FAULT=fault` when given.
fn run(dir: &Path, args: &[String], fault: Option<&str>) -> Output {
    let mut c = bin();
    c.current_dir(dir).args(args);
    match fault {
        Some(f) => c.env("SPHEROCYL_FAULT", f),
        None => c.env_remove("SPHEROCYL_FAULT"),
    };
    c.output().unwrap()
}

/// Every dataset of a run file but the stored configuration (it names the file).
fn physics(path: &Path) -> Vec<(String, Vec<u64>)> {
    dataset_bits(path)
        .into_iter()
        .filter(|(n, _)| n != "/parameters/config")
        .collect()
}

fn assert_same_run(a: &Path, b: &Path) {
    let (x, y) = (physics(a), physics(b));
    let names = |v: &[(String, Vec<u64>)]| v.iter().map(|(n, _)| n.clone()).collect::<Vec<_>>();
    assert_eq!(names(&x), names(&y), "{} and {} hold other datasets", a.display(), b.display());
    for ((name, p), (_, q)) in x.iter().zip(&y) {
        assert!(p == q, "`{name}` differs between {} and {}", a.display(), b.display());
    }
}

/// The one-go run file `whole.h5` of `args` in `dir`.
fn one_go(dir: &Path, args: &[&str]) -> std::path::PathBuf {
    let o = run(dir, &with(args, &["--out", "whole.h5"]), None);
    assert!(o.status.success(), "{}", stderr(&o));
    dir.join("whole.h5")
}

/// `info` on a run file after a fault either reads it or says that `resume` rebuilds it.
fn info_reads_or_points_to_resume(dir: &Path, file: &str) {
    let o = run_in(dir, &["info", file]);
    let e = stderr(&o);
    assert!(o.status.success() || e.contains("resume"), "info after a fault: {e}");
    assert!(!e.contains("panicked"), "{e}");
}

/// Resumes `file` until it finishes (a resume may meet the fault of a later point).
fn resume_to_the_end(dir: &Path, file: &str) {
    let o = run(dir, &["resume".into(), file.into(), "--quiet".into()], None);
    assert!(o.status.success(), "resume: {}", stderr(&o));
}

#[test]
fn a_kill_at_any_write_resumes_to_the_run_done_in_one_go() {
    let _one = serial();
    let dir = scratch("faults_kill_points");
    let whole = one_go(&dir, &SHEAR);
    for (k, fault) in [
        "create.layout",
        "create.renamed",
        "sample.written@9",
        "snapshot.written@2",
        "checkpoint.write@2",
        "checkpoint.written@2",
        "checkpoint.renamed@2",
        "checkpoint.written@6",
        "results.written",
    ]
    .iter()
    .enumerate()
    {
        let file = format!("cut{k}.h5");
        let o = run(&dir, &with(&SHEAR, &["--out", &file]), Some(fault));
        assert!(!o.status.success(), "{fault}: the fault did not stop the run");
        assert!(stderr(&o).contains("fault injected"), "{fault}: {}", stderr(&o));
        if *fault == "create.layout" {
            // Killed before the new file took its place: nothing was written, the command
            // runs again (and clears what the killed one left).
            assert!(!dir.join(&file).exists());
            let o = run(&dir, &with(&SHEAR, &["--out", &file]), None);
            assert!(o.status.success(), "{}", stderr(&o));
        } else {
            info_reads_or_points_to_resume(&dir, &file);
            resume_to_the_end(&dir, &file);
        }
        assert_same_run(&whole, &dir.join(&file));
        assert!(!dir.join(format!("{file}.checkpoint")).exists(), "{fault}: a stale checkpoint");
        assert!(!dir.join(format!("{file}.lock")).exists(), "{fault}: a stale lock");
        let leftovers: Vec<_> = std::fs::read_dir(&dir)
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .filter(|n| n.starts_with(&file) && (n.contains(".new-") || n.contains(".restore-")))
            .collect();
        assert!(leftovers.is_empty(), "{fault}: {leftovers:?}");
    }
    // Killed while resuming, then resumed again.
    for fault in ["resume.restored", "resume.reopened", "sample.written@3", "checkpoint.renamed@1"] {
        let o = run(&dir, &with(&SHEAR, &["--out", "again.h5", "--force"]), Some("checkpoint.renamed@2"));
        assert!(!o.status.success());
        let o = run(&dir, &["resume".into(), "again.h5".into(), "--quiet".into()], Some(fault));
        assert!(!o.status.success(), "{fault}: {}", stderr(&o));
        resume_to_the_end(&dir, "again.h5");
        assert_same_run(&whole, &dir.join("again.h5"));
    }
}

#[test]
fn a_damaged_run_file_is_rebuilt_from_its_checkpoint() {
    let _one = serial();
    let dir = scratch("faults_rebuild");
    let whole = one_go(&dir, &SHEAR);
    for (k, damage) in ["truncated", "garbage", "missing", "stale end"].iter().enumerate() {
        let file = format!("d{k}.h5");
        let o = run(&dir, &with(&SHEAR, &["--out", &file]), Some("checkpoint.renamed@3"));
        assert!(!o.status.success());
        let path = dir.join(&file);
        let bytes = std::fs::read(&path).unwrap();
        match *damage {
            "truncated" => std::fs::write(&path, &bytes[..bytes.len() / 2]).unwrap(),
            "garbage" => std::fs::write(&path, vec![0x5a; bytes.len()]).unwrap(),
            // What a kill in the middle of HDF5's flush can leave (seen once in CI): the
            // indices written, the superblock not, so that its end-of-file address (version 0
            // superblock, bytes 40..48) lies before chunks the indices point to; here before
            // the strain series' last chunk. The file opens and its configuration reads; its
            // last rows do not, and a run continued in it would write over them.
            "stale end" => {
                assert_eq!(&bytes[..8], b"\x89HDF\r\n\x1a\n");
                assert_eq!(bytes[8], 0, "superblock version");
                let eoa = u64::from_le_bytes(bytes[40..48].try_into().unwrap());
                assert_eq!(eoa, bytes.len() as u64, "the end of a flushed file");
                let last = {
                    let f = hdf5::File::open(&path).unwrap();
                    let strain = f.dataset("observables/strain/value").unwrap();
                    (0..strain.num_chunks().unwrap())
                        .map(|c| strain.chunk_info(c).unwrap().addr)
                        .max()
                        .unwrap()
                };
                assert!(last < eoa);
                let mut stale = bytes.clone();
                stale[40..48].copy_from_slice(&last.to_le_bytes());
                std::fs::write(&path, stale).unwrap();
            }
            _ => std::fs::remove_file(&path).unwrap(),
        }
        if *damage != "missing" {
            let o = run_in(&dir, &["info", &file]);
            assert!(!o.status.success());
            assert!(stderr(&o).contains("resume") && stderr(&o).contains("rebuilds"), "{}", stderr(&o));
        }
        let o = run(&dir, &["resume".into(), file.clone()], None);
        assert!(o.status.success(), "{damage}: {}", stderr(&o));
        if *damage != "stale end" {
            // (A file whose configuration reads is rebuilt without a note, as after any kill.)
            assert!(stderr(&o).contains("rebuilding it from its checkpoint"), "{damage}: {}", stderr(&o));
        }
        assert_same_run(&whole, &path);
    }
}

#[test]
fn a_full_disk_stops_the_run_and_loses_nothing() {
    let _one = serial();
    let dir = scratch("faults_enospc");
    let whole = one_go(&dir, &SHEAR);
    for (k, fault) in ["checkpoint.write@3:enospc", "checkpoint.written@2:enospc", "sample.written@12:enospc", "snapshot.written@3:enospc"]
        .iter()
        .enumerate()
    {
        let file = format!("full{k}.h5");
        let o = run(&dir, &with(&SHEAR, &["--out", &file]), Some(fault));
        assert!(!o.status.success(), "{fault}");
        let e = stderr(&o);
        assert!(e.contains("No space left on device") && e.contains(&file), "{fault}: {e}");
        assert!(!dir.join(format!("{file}.checkpoint.tmp")).exists(), "{fault}: a partial checkpoint");
        info_reads_or_points_to_resume(&dir, &file);
        resume_to_the_end(&dir, &file);
        assert_same_run(&whole, &dir.join(&file));
    }
}

#[test]
fn a_file_size_limit_mid_run_loses_nothing() {
    let _one = serial();
    let dir = scratch("faults_efbig");
    // Many samples: the run file grows as the run goes.
    let many = with(&SHEAR, &["--set", "shear.sample_interval=0.001"]);
    let many: Vec<&str> = many.iter().map(String::as_str).collect();
    let whole = one_go(&dir, &many);
    // The size of the first checkpoint, from a run stopped right after it.
    let o = run(&dir, &with(&many, &["--out", "probe.h5"]), Some("checkpoint.renamed@1"));
    assert!(!o.status.success());
    let first = std::fs::metadata(dir.join("probe.h5.checkpoint")).unwrap().len();
    let size = std::fs::metadata(&whole).unwrap().len();
    assert!(first < size, "the run file does not grow: {first} >= {size}");
    // A limit between the two: the first checkpoint is written, a later write of the run file
    // or of a checkpoint (which holds a copy of it) fails with EFBIG.
    let limit_kb = (first + size) / 2 / 1024;
    let args = with(&many, &["--out", "big.h5"]).join(" ");
    let o = Command::new("bash")
        .current_dir(&dir)
        .arg("-c")
        .arg(format!("trap '' XFSZ; ulimit -f {limit_kb}; exec \"$0\" {args}"))
        .arg(env!("CARGO_BIN_EXE_spherocyl"))
        .env_remove("SPHEROCYL_FAULT")
        .output()
        .unwrap();
    assert!(!o.status.success(), "the limit did not stop the run");
    let e = stderr(&o);
    assert!(e.contains("big.h5") && !e.contains("panicked"), "{e}");
    info_reads_or_points_to_resume(&dir, "big.h5");
    resume_to_the_end(&dir, "big.h5");
    assert_same_run(&whole, &dir.join("big.h5"));
}

#[test]
fn damaged_checkpoints_are_refused_or_harmless() {
    let _one = serial();
    let dir = scratch("faults_bitflips");
    let whole = one_go(&dir, &SHEAR);
    let o = run(&dir, &with(&SHEAR, &["--out", "c.h5"]), Some("checkpoint.renamed@2"));
    assert!(!o.status.success());
    let (run_file, ckpt) = (dir.join("c.h5"), dir.join("c.h5.checkpoint"));
    let good_ckpt = std::fs::read(&ckpt).unwrap();
    let good_run = std::fs::read(&run_file).unwrap();
    let (mut refused, mut harmless) = (0, 0);
    for k in 0..40 {
        let mut bad = good_ckpt.clone();
        let at = (k * 7919 + 13) % bad.len();
        bad[at] ^= 1 << (k % 8);
        std::fs::write(&ckpt, &bad).unwrap();
        std::fs::write(&run_file, &good_run).unwrap();
        let o = run(&dir, &["resume".into(), "c.h5".into(), "--quiet".into()], None);
        if o.status.success() {
            // The flip hit bytes no reader uses: the resumed run is the right one.
            assert_same_run(&whole, &run_file);
            harmless += 1;
        } else {
            let e = stderr(&o);
            assert!(e.contains("checkpoint") && !e.contains("panicked"), "flip at {at}: {e}");
            assert_eq!(std::fs::read(&ckpt).unwrap(), bad, "flip at {at}: the checkpoint changed");
            assert_eq!(std::fs::read(&run_file).unwrap(), good_run, "flip at {at}: the run file changed");
            refused += 1;
        }
    }
    assert!(refused >= 20, "{refused} refused, {harmless} harmless");
}

#[test]
fn a_foreign_checkpoint_is_refused() {
    let _one = serial();
    let dir = scratch("faults_foreign");
    let mut other = SHEAR.to_vec();
    other[14] = "4"; // --seed
    for (file, args) in [("a.h5", &SHEAR[..]), ("b.h5", &other[..])] {
        let o = run(&dir, &with(args, &["--out", file]), Some("checkpoint.renamed@2"));
        assert!(!o.status.success());
    }
    std::fs::copy(dir.join("b.h5.checkpoint"), dir.join("a.h5.checkpoint")).unwrap();
    let before = (std::fs::read(dir.join("a.h5")).unwrap(), std::fs::read(dir.join("a.h5.checkpoint")).unwrap());
    let o = run_in(&dir, &["resume", "a.h5"]);
    assert!(!o.status.success());
    let e = stderr(&o);
    assert!(e.contains("belongs to another run") && e.contains("system.seed"), "{e}");
    let after = (std::fs::read(dir.join("a.h5")).unwrap(), std::fs::read(dir.join("a.h5.checkpoint")).unwrap());
    assert!(before == after, "a refused resume changed its files");
}

#[test]
fn a_second_writer_is_refused_and_the_first_goes_on() {
    let _one = serial();
    let dir = scratch("faults_two_writers");
    let mut slow = SHEAR.to_vec();
    slow[10] = "3.0"; // --strain: a run of some seconds
    let first = bin()
        .current_dir(&dir)
        .args(with(&slow, &["--out", "r.h5"]))
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let t0 = Instant::now();
    while !dir.join("r.h5.checkpoint").exists() {
        assert!(t0.elapsed() < Duration::from_secs(60), "the first run wrote no checkpoint");
        sleep(Duration::from_millis(10));
    }
    let pid = first.id().to_string();
    for args in [
        with(&SHEAR, &["--out", "r.h5"]),
        with(&SHEAR, &["--out", "r.h5", "--force"]),
        vec!["resume".to_string(), "r.h5".to_string()],
    ] {
        let o = run(&dir, &args, None);
        assert!(!o.status.success(), "{args:?} ran beside a live run");
        let e = stderr(&o);
        assert!(e.contains("in use by another run") && e.contains(&pid), "{args:?}: {e}");
    }
    let o = run_in(&dir, &["info", "r.h5"]);
    assert!(stderr(&o).contains("in use by a running spherocyl run") || o.status.success(), "{}", stderr(&o));
    let out = first.wait_with_output().unwrap();
    assert!(out.status.success(), "the first run: {}", String::from_utf8_lossy(&out.stderr));
    let o = run_in(&dir, &["info", "r.h5", "--json"]);
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(v["complete"], true);
}

#[test]
fn two_sweeps_on_one_directory_never_touch_each_others_points() {
    let _one = serial();
    let dir = scratch("faults_two_sweeps");
    std::fs::write(
        dir.join("s.toml"),
        "[system]\nn = 60\nphi = 0.45\n[dynamics]\nshear_rate = 2e-3\n[shear]\ntransient = 0.1\nstrain = 3.0\n\
         [output]\ncheckpoint_interval = 1e-9\n[sweep]\nprotocol = \"shear\"\nmu = [0.0]\nout_dir = \"out\"\n",
    )
    .unwrap();
    let mut first = bin().current_dir(&dir).args(["sweep", "s.toml", "--quiet"]).spawn().unwrap();
    let point = dir.join("out/shear_ar1_mu0_phi0.45_rate2e-3_seed1.h5");
    let t0 = Instant::now();
    while !Path::new(&format!("{}.checkpoint", point.display())).exists() {
        assert!(t0.elapsed() < Duration::from_secs(60), "the first sweep wrote no checkpoint");
        sleep(Duration::from_millis(10));
    }
    let o = run_in(&dir, &["sweep", "s.toml"]);
    assert!(!o.status.success());
    let summary = std::fs::read_to_string(dir.join("out/summary.csv")).unwrap();
    assert!(summary.contains("in use by another run"), "{summary}");
    assert!(first.wait().unwrap().success());
    let o = run_in(&dir, &["info", &point.display().to_string(), "--json"]);
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(v["complete"], true, "{}", stderr(&o));
}

#[test]
fn a_run_refused_for_any_reason_leaves_an_existing_file_alone() {
    let _one = serial();
    let dir = scratch("faults_refusals");
    let o = run(&dir, &with(&SHEAR, &["--out", "fin.h5"]), None);
    assert!(o.status.success());
    let good = std::fs::read(dir.join("fin.h5")).unwrap();
    // The paper's defaults but for the one value each case changes.
    for (extra, words) in [
        (vec!["--n", "2"], "box too small"),
        (vec!["--ar", "100"], "box too small"),
        (vec!["--ar", "1e308"], "system.aspect_ratio"),
        (vec!["--phi", "0.9"], "system.phi"),
        (vec!["--phi", "1e-300"], "system.phi"),
        (vec!["--n", "4000000000"], "system.n"),
        (vec!["--set", "dynamics.dt=1e-300"], "dynamics"),
        (vec!["--set", "system.compression_rate=1e-300"], "system.compression_rate"),
        (vec!["--threads", "100000"], "output.threads"),
        (vec![], "holds a finished run"),
    ] {
        let mut args = with(&["shear", "--quiet", "--out", "fin.h5"], &[]);
        args.extend(extra.iter().map(|s| s.to_string()));
        let t0 = Instant::now();
        let o = run(&dir, &args, None);
        assert!(!o.status.success(), "{extra:?} was accepted");
        let e = stderr(&o);
        assert!(e.contains(words) && !e.contains("panicked"), "{extra:?}: {e}");
        assert!(t0.elapsed() < Duration::from_secs(10), "{extra:?} took {:?} to refuse", t0.elapsed());
        assert_eq!(std::fs::read(dir.join("fin.h5")).unwrap(), good, "{extra:?} changed the file");
    }
    // A mass other than 1 runs (the prepared state takes it).
    let o = run(&dir, &with(&SHEAR, &["--out", "m.h5", "--set", "dynamics.mass=2"]), None);
    assert!(o.status.success(), "{}", stderr(&o));
    // --force replaces a finished run.
    let mut other = SHEAR.to_vec();
    other[14] = "9";
    let o = run(&dir, &with(&other, &["--out", "fin.h5", "--force"]), None);
    assert!(o.status.success(), "{}", stderr(&o));
    assert_ne!(std::fs::read(dir.join("fin.h5")).unwrap(), good);
    // Unwritable places fail before anything is prepared, and leave nothing behind.
    let loud: Vec<&str> = SHEAR.iter().copied().filter(|a| *a != "--quiet").collect();
    for out in ["/sys/spherocyl-test.h5", "no/such/dir/r.h5"] {
        let o = run(&dir, &with(&loud, &["--out", out]), None);
        let e = stderr(&o);
        assert!(!o.status.success() && e.contains(out), "{e}");
        assert!(!e.contains("preparing") && !e.contains("panicked"), "{e}");
    }
    assert!(stderr(&run(&dir, &with(&loud, &["--out", "no/such/dir/r.h5"]), None)).contains("does not exist"));
    // A file that would be replaced at once (an unfinished run that never checkpointed) is
    // left alone by a refused run too, with or without --force.
    let o = run(&dir, &with(&SHEAR, &["--out", "stub.h5"]), Some("create.prepare"));
    assert!(!o.status.success());
    let stub = std::fs::read(dir.join("stub.h5")).unwrap();
    for force in [false, true] {
        let mut args = with(&["shear", "--quiet", "--out", "stub.h5", "--n", "2"], &[]);
        if force {
            args.push("--force".into());
        }
        let o = run(&dir, &args, None);
        assert!(!o.status.success() && stderr(&o).contains("box too small"), "{}", stderr(&o));
        assert_eq!(std::fs::read(dir.join("stub.h5")).unwrap(), stub, "--force = {force}");
    }
}

#[test]
fn a_checkpoint_is_never_deleted_by_a_new_run_or_a_stale_check() {
    let _one = serial();
    let dir = scratch("faults_checkpoint_kept");
    let whole = one_go(&dir, &SHEAR);
    // A checkpoint whose run file is gone is a run: a new `shear` there is refused.
    let o = run(&dir, &with(&SHEAR, &["--out", "r.h5"]), Some("checkpoint.renamed@3"));
    assert!(!o.status.success());
    std::fs::remove_file(dir.join("r.h5")).unwrap();
    let mut other = SHEAR.to_vec();
    other[14] = "4";
    let o = run(&dir, &with(&other, &["--out", "r.h5"]), None);
    assert!(!o.status.success() && stderr(&o).contains("resume"), "{}", stderr(&o));
    assert!(dir.join("r.h5.checkpoint").exists());
    resume_to_the_end(&dir, "r.h5");
    assert_same_run(&whole, &dir.join("r.h5"));
    // Another run's checkpoint beside a finished run file is refused and kept, not removed as
    // stale.
    let o = run(&dir, &with(&other, &["--out", "o.h5"]), Some("checkpoint.renamed@2"));
    assert!(!o.status.success());
    std::fs::rename(dir.join("o.h5.checkpoint"), dir.join("whole.h5.checkpoint")).unwrap();
    let o = run_in(&dir, &["resume", "whole.h5"]);
    assert!(!o.status.success() && stderr(&o).contains("another run"), "{}", stderr(&o));
    assert!(dir.join("whole.h5.checkpoint").exists());
    std::fs::remove_file(dir.join("whole.h5.checkpoint")).unwrap();
    // --force over a checkpointed run, killed while the new one prepares: the old run is
    // untouched, and resumes to its end.
    let o = run(&dir, &with(&SHEAR, &["--out", "f.h5"]), Some("checkpoint.renamed@2"));
    assert!(!o.status.success());
    let before = (std::fs::read(dir.join("f.h5")).unwrap(), std::fs::read(dir.join("f.h5.checkpoint")).unwrap());
    for fault in ["create.layout", "create.prepare"] {
        let o = run(&dir, &with(&other, &["--out", "f.h5", "--force"]), Some(fault));
        assert!(!o.status.success(), "{fault}");
        let after = (std::fs::read(dir.join("f.h5")).unwrap(), std::fs::read(dir.join("f.h5.checkpoint")).unwrap());
        assert!(before == after, "{fault}: the old run was touched");
    }
    resume_to_the_end(&dir, "f.h5");
    assert_same_run(&whole, &dir.join("f.h5"));
    // A resume that starts a run over and fails keeps the run file.
    let o = run(&dir, &with(&SHEAR, &["--out", "s.h5"]), Some("create.prepare"));
    assert!(!o.status.success());
    let o = run(&dir, &["resume".into(), "s.h5".into()], Some("create.prepare:enospc"));
    assert!(!o.status.success());
    assert!(run_in(&dir, &["info", "s.h5"]).status.success(), "the run file is gone");
    resume_to_the_end(&dir, "s.h5");
    assert_same_run(&whole, &dir.join("s.h5"));
}

#[test]
fn a_run_file_open_elsewhere_is_not_rebuilt_and_a_damaged_one_is_kept_aside() {
    let _one = serial();
    let dir = scratch("faults_open_elsewhere");
    let whole = one_go(&dir, &SHEAR);
    let o = run(&dir, &with(&SHEAR, &["--out", "r.h5"]), Some("checkpoint.renamed@3"));
    assert!(!o.status.success());
    {
        // This process holds HDF5's lock on the file, as a reader in another program would.
        let held = hdf5::File::open(dir.join("r.h5")).unwrap();
        let o = run_in(&dir, &["resume", "r.h5"]);
        assert!(!o.status.success() && stderr(&o).contains("open in another program"), "{}", stderr(&o));
        drop(held);
    }
    let bytes = std::fs::read(dir.join("r.h5")).unwrap();
    std::fs::write(dir.join("r.h5"), &bytes[..bytes.len() / 3]).unwrap();
    resume_to_the_end(&dir, "r.h5");
    assert_same_run(&whole, &dir.join("r.h5"));
    let aside: Vec<_> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| n.starts_with("r.h5.damaged-"))
        .collect();
    assert_eq!(aside.len(), 1, "{aside:?}");
    assert_eq!(std::fs::metadata(dir.join(&aside[0])).unwrap().len() as usize, bytes.len() / 3);
}

#[test]
fn a_hopeless_insertion_honours_a_signal() {
    let _one = serial();
    let dir = scratch("faults_insertion_signal");
    // Long rods of one size at the insertion's own volume fraction: random addition stalls.
    let child = bin()
        .current_dir(&dir)
        .args([
            "shear", "--ar", "20", "--n", "1500", "--phi", "0.3", "--set", "system.phi_insert=0.3",
            "--set", "system.big_fraction=0", "--out", "r.h5", "--quiet",
        ])
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    sleep(Duration::from_millis(1500));
    let pid = child.id().to_string();
    assert!(Command::new("kill").args(["-TERM", &pid]).status().unwrap().success());
    let stopped = Instant::now();
    let out = child.wait_with_output().unwrap();
    let e = String::from_utf8_lossy(&out.stderr).into_owned();
    assert!(stopped.elapsed() < Duration::from_secs(5), "the insertion went on for {:?}: {e}", stopped.elapsed());
    // Stopped by the signal, or failed by itself already: never left running.
    assert!(out.status.code() == Some(130) || e.contains("random insertion"), "{e}");
}

#[test]
fn exports_never_damage_a_file() {
    let _one = serial();
    let dir = scratch("faults_export");
    let o = run(&dir, &with(&SHEAR, &["--out", "r.h5"]), None);
    assert!(o.status.success());
    let good = std::fs::read(dir.join("r.h5")).unwrap();
    let o = run_in(&dir, &["export", "r.h5", "--out", "r.h5"]);
    assert!(!o.status.success() && stderr(&o).contains("would replace the run file"), "{}", stderr(&o));
    assert_eq!(std::fs::read(dir.join("r.h5")).unwrap(), good);
    std::fs::copy(dir.join("r.h5"), dir.join("data.xyz")).unwrap();
    let o = run_in(&dir, &["export", "data.xyz"]);
    assert!(!o.status.success());
    assert_eq!(std::fs::read(dir.join("data.xyz")).unwrap(), good);
    let o = run_in(&dir, &["export", "r.h5"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let xyz = std::fs::read(dir.join("r.xyz")).unwrap();
    // A run file, a checkpoint or a lock is never an export's output, unless --force.
    for target in ["r.h5.checkpoint", "other.h5"] {
        std::fs::copy(dir.join("r.h5"), dir.join(target)).unwrap();
        let o = run_in(&dir, &["export", "r.h5", "--out", target]);
        assert!(!o.status.success() && stderr(&o).contains("--force"), "{target}: {}", stderr(&o));
        assert_eq!(std::fs::read(dir.join(target)).unwrap(), good);
    }
    assert!(run_in(&dir, &["export", "r.h5", "--out", "other.h5", "--force"]).status.success());
    let o = run(&dir, &["export".into(), "r.h5".into()], Some("export.written:enospc"));
    assert!(!o.status.success() && stderr(&o).contains("No space left"), "{}", stderr(&o));
    assert_eq!(std::fs::read(dir.join("r.xyz")).unwrap(), xyz, "a failing export changed the old one");
    let leftovers: Vec<_> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| n.contains("export-"))
        .collect();
    assert!(leftovers.is_empty(), "{leftovers:?}");
    let o = run_in(&dir, &["export", "/nonexistent-spherocyl.h5"]);
    assert!(!o.status.success());
    assert!(!Path::new("/nonexistent-spherocyl.xyz").exists());
}

#[test]
fn pressure_shear_compress_and_sweeps_resume_after_a_kill() {
    let _one = serial();
    let dir = scratch("faults_protocols");
    let mut pressure = SHEAR.to_vec();
    pressure[0] = "pressure-shear";
    pressure[2] = "200"; // --n: a box that stays larger than the interaction range
    let compress: Vec<&str> = vec![
        "compress", "--n", "60", "--ar", "0.5", "--phi-min", "0.62", "--phi-max", "0.68", "--set",
        "compress.phi_step=0.02", "--set", "compress.max_relax_steps=3000", "--checkpoint-interval",
        "1e-9", "--threads", "1", "--quiet",
    ];
    // The FIRE relaxation carries its time step and mixing through the checkpoint.
    let fire_args = with(&compress, &["--set", "compress.relaxation=\"fire\""]);
    let fire: Vec<&str> = fire_args.iter().map(String::as_str).collect();
    for (name, args) in [("p", pressure), ("c", compress), ("f", fire)] {
        let whole = dir.join(format!("{name}_whole.h5"));
        let o = run(&dir, &with(&args, &["--out", &whole.display().to_string()]), None);
        assert!(o.status.success(), "{name}: {}", stderr(&o));
        let file = format!("{name}_cut.h5");
        let o = run(&dir, &with(&args, &["--out", &file]), Some("checkpoint.renamed@2"));
        assert!(!o.status.success());
        resume_to_the_end(&dir, &file);
        assert_same_run(&whole, &dir.join(&file));
    }
    // A sweep killed part-way and run again.
    let sweep = "[system]\nn = 60\nphi = 0.45\n[dynamics]\nshear_rate = 2e-3\n[shear]\ntransient = 0.1\n\
                 strain = 0.3\n[output]\ncheckpoint_interval = 1e-9\n[sweep]\nprotocol = \"shear\"\n\
                 mu = [0.0, 1.0]\njobs = 1\n";
    for d in ["whole", "cut"] {
        std::fs::write(dir.join(format!("{d}.toml")), format!("{sweep}out_dir = \"{d}\"\n")).unwrap();
    }
    assert!(run_in(&dir, &["sweep", "whole.toml", "--quiet"]).status.success());
    let o = run(&dir, &["sweep".into(), "cut.toml".into(), "--quiet".into()], Some("checkpoint.renamed@4"));
    assert!(!o.status.success());
    let o = run_in(&dir, &["sweep", "cut.toml", "--quiet"]);
    assert!(o.status.success(), "{}", stderr(&o));
    for name in ["shear_ar1_mu0_phi0.45_rate2e-3_seed1.h5", "shear_ar1_mu1_phi0.45_rate2e-3_seed1.h5"] {
        assert_same_run(&dir.join("whole").join(name), &dir.join("cut").join(name));
    }
}

#[test]
fn a_signal_during_the_preparation_stops_it_at_once() {
    let _one = serial();
    let dir = scratch("faults_preparation_signal");
    // A preparation of many seconds (40 000 particles compressed from 0.2 to 0.6).
    let child = bin()
        .current_dir(&dir)
        .args(["shear", "--n", "40000", "--phi", "0.6", "--out", "big.h5", "--quiet", "--threads", "1"])
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let t0 = Instant::now();
    while !dir.join("big.h5").exists() {
        assert!(t0.elapsed() < Duration::from_secs(30), "the run file was never laid out");
        sleep(Duration::from_millis(10));
    }
    sleep(Duration::from_millis(300));
    let pid = child.id().to_string();
    assert!(Command::new("kill").args(["-TERM", &pid]).status().unwrap().success());
    let stopped = Instant::now();
    let out = child.wait_with_output().unwrap();
    assert!(stopped.elapsed() < Duration::from_secs(5), "the preparation went on for {:?}", stopped.elapsed());
    let e = String::from_utf8_lossy(&out.stderr).into_owned();
    assert_eq!(out.status.code(), Some(130), "{e}");
    assert!(e.contains("interrupted the preparation"), "{e}");
    // The laid-out file stays, for `resume` to start the run over; no checkpoint, no lock.
    let o = run_in(&dir, &["info", "big.h5", "--json"]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(!dir.join("big.h5.checkpoint").exists() && !dir.join("big.h5.lock").exists());
}
