//! Compression-decompression of frictionless bidisperse spheres: the pressure rises above
//! jamming and vanishes below it, the jammed packing is at least isostatic once rattlers are
//! removed (Z >= 2d = 6 for frictionless spheres), and the jamming density from the
//! decompression branch is that of random close packing of this mixture (about 0.648 for a
//! 50:50 mixture of size ratio 1.4; O'Hern et al., PRE 68, 011306, 2003, give 0.639-0.648
//! depending on N and protocol).

mod cli;

use cli::{run_in, scratch, stderr};

/// A dataset of a run file, as numbers.
fn read(f: &hdf5::File, path: &str) -> Vec<f64> {
    f.dataset(path).unwrap().read_raw().unwrap()
}

/// One field of every compression stage of a run file, in stage order.
fn stage_series(f: &hdf5::File, name: &str) -> Vec<f64> {
    read(f, &format!("observables/stages/{name}/value"))
}

#[test]
fn pressure_appears_above_jamming_and_vanishes_below() {
    let dir = scratch("compression_cycle");
    let o = run_in(
        &dir,
        &[
            "compress",
            "--n",
            "150",
            "--ar",
            "0",
            "--mu",
            "0",
            "--phi-min",
            "0.6",
            "--phi-max",
            "0.7",
            "--set",
            "compress.phi_step=0.025",
            "--set",
            "compress.max_relax_steps=40000",
            "--set",
            "compress.relax_kinetic_energy=1e-11",
            "--seed",
            "2",
            "--out",
            "c.h5",
            "--quiet",
        ],
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let f = hdf5::File::open(dir.join("c.h5")).unwrap();
    let series = |name: &str| stage_series(&f, name);
    let (phi, p, z) = (
        series("phi"),
        series("pressure"),
        series("coordination_number_no_rattlers"),
    );
    let compressing = series("compressing");
    assert_eq!(phi.len(), 9);
    let top = 4;
    assert!((phi[top] - 0.7).abs() < 1e-12 && compressing[top] == 1.0);
    let jammed = 1e-6;
    // Far above jamming: a finite pressure and an (at least) isostatic contact network.
    assert!(p[top] > 1e3 * jammed, "p(0.70) = {}", p[top]);
    assert!(z[top] >= 5.9, "Z without rattlers = {}", z[top]);
    // Below jamming, on both branches: no pressure left once relaxed.
    for k in [0, phi.len() - 1] {
        assert!((phi[k] - 0.6).abs() < 1e-12);
        assert!(p[k] < jammed, "p({}) = {}", phi[k], p[k]);
    }
    // Pressure grows with phi above jamming on the decompression branch.
    assert!(p[top] > p[top + 1], "{p:?}");
    let phic = read(&f, "results/jamming_density");
    assert!(
        (0.635..=0.665).contains(&phic[0]),
        "phi_c = {} (stages {phi:?}, pressures {p:?})",
        phic[0]
    );
}

/// The same cycle relaxed by FIRE: every stage, the jammed ones included, comes to rest in force
/// balance well before the cap, and, in force balance, the jammed packings are at least
/// isostatic without rattlers (Maxwell: Z >= 2d (1 - 1/N') for N' load-bearing spheres).
#[test]
fn fire_balances_every_stage_and_jams_at_random_close_packing() {
    let dir = scratch("compression_cycle_fire");
    let o = run_in(
        &dir,
        &[
            "compress", "--n", "150", "--ar", "0", "--mu", "0", "--phi-min", "0.6", "--phi-max",
            "0.7", "--set", "compress.phi_step=0.025", "--set", "compress.max_relax_steps=40000",
            "--set", "compress.relaxation=\"fire\"", "--seed", "2", "--out", "c.h5", "--quiet",
        ],
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let f = hdf5::File::open(dir.join("c.h5")).unwrap();
    let series = |name: &str| stage_series(&f, name);
    let (phi, p, z) = (
        series("phi"),
        series("pressure"),
        series("coordination_number_no_rattlers"),
    );
    let (converged, steps, rattlers) = (series("converged"), series("relax_steps"), series("rattlers"));
    assert_eq!(phi.len(), 9);
    assert!(converged.iter().all(|&c| c == 1.0), "converged {converged:?}, steps {steps:?}");
    assert!(steps.iter().all(|&s| s < 40000.0), "{steps:?}");
    let jammed = 1e-6;
    let mut seen = 0;
    for k in 0..phi.len() {
        if p[k] > 10.0 * jammed {
            let n = 150.0 - rattlers[k];
            assert!(z[k] >= 6.0 * (1.0 - 1.0 / n) - 1e-9, "Z = {} at phi {} ({n} spheres)", z[k], phi[k]);
            seen += 1;
        }
    }
    assert!(seen >= 3, "jammed stages: {p:?}");
    for k in [0, phi.len() - 1] {
        assert!(p[k] < jammed, "p({}) = {}", phi[k], p[k]);
    }
    let phic = read(&f, "results/jamming_density");
    assert!((0.635..=0.665).contains(&phic[0]), "phi_c = {} (pressures {p:?})", phic[0]);
}
