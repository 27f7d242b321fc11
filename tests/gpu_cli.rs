//! The command line's `--backend` and `--precision` flags.
#![cfg(feature = "gpu")]

mod cli;

use cli::{run_in, scratch, stderr};

#[test]
fn the_command_line_selects_the_backend_and_refuses_what_it_cannot_run() {
    let dir = scratch("gpu_cli");
    let o = run_in(
        &dir,
        &["shear", "--backend", "gpu", "--n", "100", "--phi", "0.4", "--rate", "1e-2", "--strain", "0.05", "--transient", "0.0", "--quiet"],
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let info = run_in(&dir, &["info", "run.h5"]);
    assert!(String::from_utf8_lossy(&info.stdout).contains("backend = \"gpu"), "{}", String::from_utf8_lossy(&info.stdout));
    let o = run_in(&dir, &["compress", "--backend", "gpu", "--n", "100", "--out", "c.h5"]);
    assert!(!o.status.success());
    assert!(stderr(&o).contains("CPU backend"), "{}", stderr(&o));
    let o = run_in(&dir, &["shear", "--backend", "quantum", "--out", "q.h5"]);
    assert!(!o.status.success());
    assert!(stderr(&o).contains("\"cpu\", \"gpu\""), "{}", stderr(&o));
    let o = run_in(&dir, &["shear", "--backend", "gpu", "--precision", "f16", "--out", "q.h5"]);
    assert!(stderr(&o).contains("\"f64\", \"f32\""), "{}", stderr(&o));
}
