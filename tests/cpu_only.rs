//! The CPU-only command line (`cargo test --no-default-features`): `--backend gpu` is refused
//! before anything runs, naming the missing backend and how to get it, and the CPU runs as
//! always.
#![cfg(not(feature = "gpu"))]

mod cli;

use cli::{run_in, scratch, stderr};

#[test]
fn the_gpu_backend_is_refused_by_name_and_the_cpu_runs() {
    let dir = scratch("cpu_only");
    let out = run_in(&dir, &["shear", "--n", "60", "--phi", "0.4", "--strain", "0.02", "--transient", "0.01",
        "--rate", "1e-2", "--backend", "gpu", "--out", "g.h5", "--quiet"]);
    assert!(!out.status.success());
    let e = stderr(&out);
    assert!(e.contains("this build has no GPU backend") && e.contains("`gpu` feature"), "{e}");
    assert!(!dir.join("g.h5").exists(), "a refused run leaves no file");
    let out = run_in(&dir, &["shear", "--n", "60", "--phi", "0.4", "--strain", "0.02", "--transient", "0.01",
        "--rate", "1e-2", "--out", "c.h5", "--quiet"]);
    assert!(out.status.success(), "{}", stderr(&out));
    assert!(dir.join("c.h5").exists());
}
