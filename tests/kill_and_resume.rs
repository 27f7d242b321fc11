//! A run killed at several points (SIGKILL, and SIGTERM once) and resumed each time ends with
//! a run file bit-identical to the same run done in one go: every snapshot, every sample of
//! every observable, and the results.

mod cli;

use std::process::{Child, Stdio};
use std::thread::sleep;
use std::time::{Duration, Instant};

use cli::{bin, dataset_bits, run_in, scratch, stderr};

const ARGS: [&str; 20] = [
    "shear",
    "--n",
    "150",
    "--ar",
    "1.0",
    "--phi",
    "0.5",
    "--rate",
    "1e-2",
    "--transient",
    "0.2",
    "--strain",
    "2.0",
    "--set",
    "shear.snapshot_interval=0.2",
    "--seed",
    "4",
    "--checkpoint-interval",
    "0.02",
    "--quiet",
];

fn spawn(dir: &std::path::Path, extra: &[&str]) -> Child {
    bin()
        .current_dir(dir)
        .args(extra)
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap()
}

/// The tests of this file time real runs: one at a time.
static SERIAL: std::sync::Mutex<()> = std::sync::Mutex::new(());

#[test]
fn killed_and_resumed_run_is_bit_identical() {
    let _one = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
    let dir = scratch("kill_and_resume");
    let mut whole: Vec<&str> = ARGS.to_vec();
    whole.extend(["--out", "whole.h5"]);
    let t0 = Instant::now();
    let o = run_in(&dir, &whole);
    assert!(o.status.success(), "{}", stderr(&o));
    let one_go = t0.elapsed();

    let mut cut: Vec<&str> = ARGS.to_vec();
    cut.extend(["--out", "cut.h5"]);
    // Interruptions after growing fractions of the one-go wall time (the first may land in
    // the preparation, before any checkpoint), until the run gets to finish: each resume
    // continues from the last checkpoint, so the run always progresses.
    let mut child = spawn(&dir, &cut);
    let mut kills = 0;
    let mut terms = 0;
    let mut terms_in_preparation = 0;
    for k in 0..40 {
        sleep(one_go.mul_f64(0.1 + 0.05 * k as f64));
        if child.try_wait().unwrap().is_some() {
            break;
        }
        if k >= 1 && terms == 0 {
            // As Ctrl-C / SIGTERM would: the run checkpoints and exits with 130. A signal that
            // lands in the preparation (nothing to checkpoint yet) exits with 130 and says so;
            // then the next interruption is a SIGTERM again, until one lands in the protocol.
            let stamp = || {
                std::fs::metadata(dir.join("cut.h5.checkpoint"))
                    .and_then(|m| m.modified())
                    .ok()
            };
            let before = stamp();
            let pid = child.id().to_string();
            assert!(
                std::process::Command::new("kill")
                    .args(["-TERM", &pid])
                    .status()
                    .unwrap()
                    .success()
            );
            let out = child.wait_with_output().unwrap();
            let err = String::from_utf8_lossy(&out.stderr).into_owned();
            assert_eq!(out.status.code(), Some(130), "{err}");
            let after = stamp();
            if after.is_some() && after != before {
                // This SIGTERM wrote the checkpoint.
                terms += 1;
            } else {
                assert!(
                    err.contains("interrupted the preparation, before the first sample"),
                    "a SIGTERM after the preparation leaves a checkpoint: {err}"
                );
                terms_in_preparation += 1;
            }
        } else {
            child.kill().unwrap();
            child.wait().unwrap();
            kills += 1;
        }
        // A killed run leaves a readable file, or (killed in the middle of HDF5's flush) one
        // that `info` says its checkpoint rebuilds; a kill before the first checkpoint may
        // leave one that cannot be read at all (docs/reliability.md, "Not promised"): then the
        // resume starts the run over.
        let info = run_in(&dir, &["info", "cut.h5", "--json"]);
        let e = stderr(&info);
        assert!(
            info.status.success()
                || (e.contains("resume") && e.contains("rebuilds"))
                || !dir.join("cut.h5.checkpoint").exists(),
            "{e}"
        );
        assert!(!e.contains("panicked"), "{e}");
        child = spawn(&dir, &["resume", "cut.h5", "--quiet"]);
    }
    let out = child.wait_with_output().unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(
        kills >= 3 && terms == 1,
        "the run ended before the kills ({kills} kills, {terms} SIGTERMs, \
         {terms_in_preparation} in the preparation)"
    );
    assert!(
        !dir.join("cut.h5.checkpoint").exists(),
        "a finished run removes its checkpoint"
    );

    // The stored configurations differ only in output.path.
    let keep = |v: Vec<(String, Vec<u64>)>| {
        v.into_iter()
            .filter(|(n, _)| n != "/parameters/config")
            .collect::<Vec<_>>()
    };
    let a = keep(dataset_bits(&dir.join("whole.h5")));
    let b = keep(dataset_bits(&dir.join("cut.h5")));
    let names = |v: &[(String, Vec<u64>)]| v.iter().map(|(n, _)| n.clone()).collect::<Vec<_>>();
    assert_eq!(names(&a), names(&b));
    for ((name, x), (_, y)) in a.iter().zip(&b) {
        assert!(
            x == y,
            "`{name}` differs between the one-go and the interrupted run"
        );
    }
    assert!(
        a.iter()
            .any(|(n, v)| n == "/observables/shear_stress/value" && v.len() == 221)
    );
    // 2.2 strain at 0.01 per sample, plus the initial sample.
    // Resuming a finished run changes nothing.
    let again = run_in(&dir, &["resume", "cut.h5"]);
    assert!(again.status.success());
    assert!(stderr(&again).contains("already finished"));
}

#[test]
fn corrupt_checkpoint_is_reported_and_kept() {
    let _one = SERIAL.lock().unwrap_or_else(|e| e.into_inner());
    let dir = scratch("corrupt_checkpoint");
    let mut args: Vec<&str> = ARGS.to_vec();
    args.extend(["--out", "c.h5"]);
    let mut child = spawn(&dir, &args);
    // Wait for a first checkpoint, then stop the run.
    let t0 = Instant::now();
    while !dir.join("c.h5.checkpoint").exists() {
        assert!(
            t0.elapsed() < Duration::from_secs(60),
            "no checkpoint written"
        );
        sleep(Duration::from_millis(20));
    }
    child.kill().unwrap();
    child.wait().unwrap();
    std::fs::write(dir.join("c.h5.checkpoint"), b"not a checkpoint").unwrap();
    let o = run_in(&dir, &["resume", "c.h5"]);
    assert!(!o.status.success());
    let e = stderr(&o);
    assert!(
        e.contains("c.h5.checkpoint") && e.contains("checkpoint"),
        "{e}"
    );
    assert_eq!(
        std::fs::read(dir.join("c.h5.checkpoint")).unwrap(),
        b"not a checkpoint"
    );
}
