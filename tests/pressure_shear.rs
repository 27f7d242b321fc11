//! Shear at fixed pressure: the box height follows the pressure until its mean over the
//! measured strain is the target, and the resulting phi is reported.

mod cli;

use cli::{run_in, scratch, stderr};

#[test]
fn mean_pressure_reaches_the_target() {
    let dir = scratch("pressure_shear");
    let target = 2e-3;
    let o = run_in(
        &dir,
        &[
            "pressure-shear",
            "--n",
            "150",
            "--ar",
            "1.0",
            "--mu",
            "0.5",
            "--phi",
            "0.5",
            "--rate",
            "1e-2",
            "--pressure",
            "2e-3",
            "--transient",
            "1.0",
            "--strain",
            "1.5",
            "--out",
            "p.h5",
            "--quiet",
        ],
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let f = hdf5::File::open(dir.join("p.h5")).unwrap();
    let r = |name: &str| -> Vec<f64> {
        f.dataset(&format!("results/{name}"))
            .unwrap()
            .read_raw()
            .unwrap()
    };
    let (p, phi) = (r("pressure"), r("volume_fraction"));
    // The feedback acts on the instantaneous pressure; its time average is the target within
    // the statistical error (four standard errors, plus 1%).
    assert!(
        (p[0] - target).abs() < 4.0 * p[1] + 0.01 * target,
        "mean pressure {} +- {} for a target of {target}",
        p[0],
        p[1]
    );
    // The box moved: phi is not the starting one, and it is what the box says.
    let phis: Vec<f64> = f
        .dataset("observables/volume_fraction/value")
        .unwrap()
        .read_raw()
        .unwrap();
    let ly: Vec<f64> = f
        .dataset("observables/box_ly/value")
        .unwrap()
        .read_raw()
        .unwrap();
    assert!((phis[0] - 0.5).abs() < 1e-9);
    assert!(
        (phi[0] - 0.5).abs() > 5.0 * phi[1],
        "phi stayed at {} +- {}",
        phi[0],
        phi[1]
    );
    for (a, b) in phis.iter().zip(&ly) {
        assert!(
            (a * b - phis[0] * ly[0]).abs() < 1e-9,
            "phi Ly is the particle volume / (Lx Lz)"
        );
    }
}
