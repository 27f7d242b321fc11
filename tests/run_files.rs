//! The run file of a small shear run: H5MD layout, time series, results, `info --json`, the
//! XYZ export, and the errors of a run that cannot write or that blows up.

mod cli;

use cli::{run_in, scratch, stderr};

const N: usize = 120;

fn small_run(dir: &std::path::Path) {
    let o = run_in(
        dir,
        &[
            "shear",
            "--n",
            "120",
            "--ar",
            "1.5",
            "--mu",
            "0.5",
            "--phi",
            "0.45",
            "--rate",
            "1e-2",
            "--transient",
            "0.1",
            "--strain",
            "0.3",
            "--set",
            "shear.sample_interval=0.02",
            "--set",
            "shear.snapshot_interval=0.1",
            "--out",
            "r.h5",
            "--quiet",
        ],
    );
    assert!(o.status.success(), "{}", stderr(&o));
}

#[test]
fn h5md_layout() {
    let dir = scratch("h5md_layout");
    small_run(&dir);
    let f = hdf5::File::open(dir.join("r.h5")).unwrap();
    let version: Vec<i32> = f
        .group("h5md")
        .unwrap()
        .attr("version")
        .unwrap()
        .read_raw()
        .unwrap();
    assert_eq!(version, [1, 1]);
    for g in [
        "h5md/author",
        "h5md/creator",
        "particles/all/box",
        "observables",
        "parameters",
        "results",
    ] {
        assert!(f.link_exists(g), "{g} missing");
    }
    let creator: hdf5::types::VarLenUnicode = f
        .group("h5md/creator")
        .unwrap()
        .attr("name")
        .unwrap()
        .read_scalar()
        .unwrap();
    assert_eq!(creator.as_str(), "spherocyl");
    let dim: i32 = f
        .group("particles/all/box")
        .unwrap()
        .attr("dimension")
        .unwrap()
        .read_scalar()
        .unwrap();
    assert_eq!(dim, 3);
    // Snapshots: k = 0, every 0.1 strain, the end: 0, 0.1, ..., 0.4.
    let snaps = 5;
    for (name, tail) in [
        ("position", vec![N, 3]),
        ("image", vec![N, 3]),
        ("velocity", vec![N, 3]),
        ("orientation", vec![N, 4]),
        ("angular_velocity", vec![N, 3]),
        ("species", vec![N]),
        ("diameter", vec![N]),
        ("length", vec![N]),
    ] {
        let base = format!("particles/all/{name}");
        let mut want = vec![snaps];
        want.extend(tail);
        assert_eq!(
            f.dataset(&format!("{base}/value")).unwrap().shape(),
            want,
            "{name}"
        );
        assert_eq!(
            f.dataset(&format!("{base}/step")).unwrap().shape(),
            [snaps],
            "{name}"
        );
        assert_eq!(
            f.dataset(&format!("{base}/time")).unwrap().shape(),
            [snaps],
            "{name}"
        );
    }
    assert_eq!(
        f.dataset("particles/all/box/edges/value").unwrap().shape(),
        [snaps, 3, 3]
    );
    assert_eq!(
        f.dataset("particles/all/box/lees_edwards_offset/value")
            .unwrap()
            .shape(),
        [snaps]
    );
    // Orientations are unit quaternions; lengths are AR * D.
    let q: Vec<f64> = f
        .dataset("particles/all/orientation/value")
        .unwrap()
        .read_raw()
        .unwrap();
    for c in q.chunks(4) {
        assert!((c.iter().map(|x| x * x).sum::<f64>() - 1.0).abs() < 1e-12);
    }
    let d: Vec<f64> = f
        .dataset("particles/all/diameter/value")
        .unwrap()
        .read_raw()
        .unwrap();
    let l: Vec<f64> = f
        .dataset("particles/all/length/value")
        .unwrap()
        .read_raw()
        .unwrap();
    assert!(d.iter().zip(&l).all(|(d, l)| (l - 1.5 * d).abs() < 1e-12));
    // Samples: the initial one plus one per 0.02 strain over 0.4.
    let samples = 21;
    for name in spherocyl_core::protocol::SCALAR_NAMES {
        let v = f.dataset(&format!("observables/{name}/value")).unwrap();
        assert_eq!(v.shape(), [samples], "{name}");
    }
    for name in spherocyl_core::protocol::TENSOR_NAMES {
        assert_eq!(
            f.dataset(&format!("observables/{name}/value"))
                .unwrap()
                .shape(),
            [samples, 3, 3]
        );
    }
    // Steps are increasing and the strain is gd * t.
    let step: Vec<i64> = f
        .dataset("observables/strain/step")
        .unwrap()
        .read_raw()
        .unwrap();
    let time: Vec<f64> = f
        .dataset("observables/strain/time")
        .unwrap()
        .read_raw()
        .unwrap();
    let strain: Vec<f64> = f
        .dataset("observables/strain/value")
        .unwrap()
        .read_raw()
        .unwrap();
    assert!(step.windows(2).all(|w| w[1] > w[0]));
    for (t, g) in time.iter().zip(&strain) {
        assert!((g - 1e-2 * t).abs() < 1e-9);
    }
    // The stored configuration is the effective one.
    let text = spherocyl_run::io::read_text(&f.group("parameters").unwrap(), "config").unwrap();
    let c = spherocyl_run::config::Config::from_toml(&text, "file").unwrap();
    assert_eq!(
        (c.system.n, c.system.aspect_ratio, c.dynamics.mu),
        (N, 1.5, 0.5)
    );
    let mu: f64 = f
        .group("parameters/dynamics")
        .unwrap()
        .attr("mu")
        .unwrap()
        .read_scalar()
        .unwrap();
    assert_eq!(mu, 0.5);
    // Results: the mean shear stress is the mean of the measured samples (strain > 0.1).
    let sigma: Vec<f64> = f
        .dataset("observables/shear_stress/value")
        .unwrap()
        .read_raw()
        .unwrap();
    let measured: Vec<f64> = sigma
        .iter()
        .zip(&strain)
        .filter(|(_, g)| **g > 0.1 + 1e-9)
        .map(|(s, _)| *s)
        .collect();
    assert_eq!(measured.len(), 15);
    let mean = measured.iter().sum::<f64>() / measured.len() as f64;
    let r: Vec<f64> = f
        .dataset("results/shear_stress")
        .unwrap()
        .read_raw()
        .unwrap();
    assert!(
        (r[0] - mean).abs() <= 1e-12 * mean.abs(),
        "{} vs {mean}",
        r[0]
    );
    assert!(r[1] > 0.0 && r[1].is_finite());
    let s2: Vec<f64> = f.dataset("results/s2").unwrap().read_raw().unwrap();
    assert!(s2[0] > 0.0 && s2[0] <= 1.0);
    let hist: Vec<f64> = f
        .dataset("results/beta_xy_histogram")
        .unwrap()
        .read_raw()
        .unwrap();
    let total: f64 = hist.iter().sum::<f64>() * (180.0 / hist.len() as f64);
    assert!((total - 1.0).abs() < 1e-9, "P(beta) integrates to {total}");
}

/// Every group and dataset path of a file, and the attribute names of its results group.
fn layout(f: &hdf5::File) -> (Vec<String>, Vec<String>) {
    fn walk(g: &hdf5::Group, prefix: &str, out: &mut Vec<String>) {
        for name in g.member_names().unwrap() {
            let full = if prefix.is_empty() { name.clone() } else { format!("{prefix}/{name}") };
            if let Ok(sub) = g.group(&name) {
                walk(&sub, &full, out);
            } else {
                out.push(full);
            }
        }
    }
    let mut paths = Vec::new();
    walk(f, "", &mut paths);
    (paths, f.group("results").unwrap().attr_names().unwrap())
}

#[test]
fn the_run_file_holds_exactly_what_the_schema_names() {
    use spherocyl_run::config::ProtocolKind;
    use spherocyl_run::schema::{self, ResultKind, h5};
    let dir = scratch("schema");
    small_run(&dir);
    let f = hdf5::File::open(dir.join("r.h5")).unwrap();
    let (paths, attrs) = layout(&f);
    let element = |path: String| -> Vec<String> {
        [h5::STEP, h5::TIME, h5::VALUE].iter().map(|p| schema::join(&path, p)).collect()
    };
    let mut expected: Vec<String> = Vec::new();
    for q in schema::PARTICLE_ELEMENTS {
        expected.extend(element(schema::join(h5::PARTICLES, q.name)));
    }
    for b in [h5::EDGES, h5::OFFSET, h5::TOTAL_OFFSET] {
        expected.extend(element(schema::join(&schema::join(h5::PARTICLES, h5::BOX), b)));
    }
    for q in schema::SCALARS.iter().chain(&schema::TENSORS) {
        expected.extend(element(schema::join(h5::OBSERVABLES, q.name)));
    }
    expected.extend(element(schema::join(h5::OBSERVABLES, h5::STRAIN)));
    for q in schema::CONTACT_FIELDS {
        expected.push(schema::join(h5::CONTACTS, q.name));
    }
    expected.extend(element(schema::join(h5::CONTACTS, h5::CONTACT_COUNT)));
    expected.push(schema::join(h5::PARAMETERS, h5::CONFIG));
    let results = schema::results(ProtocolKind::Shear);
    for r in results.iter().filter(|r| r.kind != ResultKind::Attribute) {
        expected.push(schema::join(h5::RESULTS, r.name));
    }
    let mut found: Vec<String> = paths.into_iter().filter(|p| !p.starts_with(h5::H5MD)).collect();
    found.sort();
    expected.sort();
    assert_eq!(found, expected);
    let mut attrs = attrs;
    attrs.sort();
    let mut want: Vec<&str> = results
        .iter()
        .filter(|r| r.kind == ResultKind::Attribute)
        .map(|r| r.name)
        .collect();
    want.sort();
    assert_eq!(attrs, want);
    // Each [mean, error] result carries its columns attribute.
    for r in results.iter().filter(|r| r.kind == ResultKind::MeanError) {
        let d = f.dataset(&schema::join(h5::RESULTS, r.name)).unwrap();
        assert!(d.attr(h5::COLUMNS).is_ok(), "{}", r.name);
        assert_eq!(d.shape(), [2], "{}", r.name);
    }
}

#[test]
fn fabric_results_are_the_means_of_the_sampled_fabric() {
    let dir = scratch("fabric");
    small_run(&dir);
    let f = hdf5::File::open(dir.join("r.h5")).unwrap();
    let fab: Vec<f64> = f.dataset("observables/fabric_tensor/value").unwrap().read_raw().unwrap();
    let strain: Vec<f64> = f.dataset("observables/strain/value").unwrap().read_raw().unwrap();
    let measured: Vec<&[f64]> = fab
        .chunks(9)
        .zip(&strain)
        .filter(|(_, g)| **g > 0.1 + 1e-9)
        .map(|(t, _)| t)
        .collect();
    assert_eq!(measured.len(), 15);
    let mean: Vec<f64> = (0..9)
        .map(|k| measured.iter().map(|t| t[k]).sum::<f64>() / measured.len() as f64)
        .collect();
    let r: Vec<f64> = f.dataset("results/fabric_tensor").unwrap().read_raw().unwrap();
    for k in 0..9 {
        assert!((r[k] - mean[k]).abs() <= 1e-12, "entry {k}: {} vs {}", r[k], mean[k]);
    }
    // Each sample is a mean of unit dyads: symmetric with trace 1 when there are contacts.
    let z: Vec<f64> = f.dataset("observables/coordination_number/value").unwrap().read_raw().unwrap();
    for (t, z) in fab.chunks(9).zip(&z) {
        if *z > 0.0 {
            assert!((t[0] + t[4] + t[8] - 1.0).abs() < 1e-12 && (t[1] - t[3]).abs() < 1e-15, "{t:?}");
        }
    }
    let xy: Vec<f64> = f.dataset("results/fabric_xy").unwrap().read_raw().unwrap();
    assert_eq!(xy[0], r[1]);
    // Under shear the normals favour the compressional axis.
    assert!(xy[0] < 0.0, "F_xy = {}", xy[0]);
}

#[test]
fn info_json_and_xyz_export() {
    let dir = scratch("info_and_export");
    small_run(&dir);
    let o = run_in(&dir, &["info", "r.h5", "--json"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(v["complete"], true);
    assert_eq!(v["protocol"], "shear");
    let r = &v["results"];
    for key in [
        "shear_stress",
        "pressure",
        "s2",
        "coordination_number",
        "side_contacts_per_particle",
        "end_contacts_per_particle",
        "fabric_xy",
    ] {
        assert!(
            r[key]["mean"].is_f64() && r[key]["error"].is_f64(),
            "{key}: {}",
            r[key]
        );
    }
    assert!(r["particle_steps_per_second"].as_f64().unwrap() > 0.0);
    assert_eq!(r["fabric_tensor"].as_array().unwrap().len(), 9);
    let text = run_in(&dir, &["info", "r.h5"]);
    let text = String::from_utf8_lossy(&text.stdout);
    assert!(text.contains("finished") && text.contains("fabric_tensor = ["), "{text}");

    let o = run_in(
        &dir,
        &["export", "r.h5", "--format", "xyz", "--out", "r.xyz"],
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let xyz = std::fs::read_to_string(dir.join("r.xyz")).unwrap();
    let lines: Vec<&str> = xyz.lines().collect();
    assert_eq!(lines.len(), 5 * (N + 2));
    assert_eq!(lines[0], N.to_string());
    assert!(
        lines[1].contains("Lattice=\"")
            && lines[1].contains("orientation:R:4:aspherical_shape:R:3")
    );
    // Row 0 of the first frame against the file: OVITO's quaternion order is x y z w, the
    // shape is (radius, radius, spine length).
    let f = hdf5::File::open(dir.join("r.h5")).unwrap();
    let q: Vec<f64> = f
        .dataset("particles/all/orientation/value")
        .unwrap()
        .read_raw()
        .unwrap();
    let cols: Vec<f64> = lines[2]
        .split_whitespace()
        .skip(1)
        .map(|c| c.parse().unwrap())
        .collect();
    assert_eq!(&cols[3..7], &[q[1], q[2], q[3], q[0]]);
    assert_eq!(&cols[7..10], &[0.5, 0.5, 1.5]);

    // The cell is the file's, and every particle lies in it, moved from the file's position by
    // whole box lengths along x only; species are names no reader takes for elements.
    let edges: Vec<f64> = f.dataset("particles/all/box/edges/value").unwrap().read_raw().unwrap();
    let pos: Vec<f64> = f.dataset("particles/all/position/value").unwrap().read_raw().unwrap();
    let species: Vec<i32> = f.dataset("particles/all/species/value").unwrap().read_raw().unwrap();
    for k in 0..5 {
        let head = lines[k * (N + 2) + 1];
        let m = &edges[9 * k..9 * k + 9];
        let lattice = format!("Lattice=\"{} 0 0 {} {} 0 0 0 {}\"", m[0], m[3], m[4], m[8]);
        assert!(head.contains(&lattice), "{head} vs {lattice}");
        for i in 0..N {
            let line = lines[k * (N + 2) + 2 + i];
            let name = line.split_whitespace().next().unwrap();
            assert_eq!(name, if species[k * N + i] == 0 { "small" } else { "big" });
            let c: Vec<f64> = line.split_whitespace().skip(1).take(3).map(|c| c.parse().unwrap()).collect();
            let sy = c[1] / m[4];
            let sx = (c[0] - m[3] * sy) / m[0];
            assert!((0.0..1.0).contains(&sx) && (0.0..1.0).contains(&sy), "frame {k} particle {i}: {c:?}");
            let r = &pos[3 * (k * N + i)..3 * (k * N + i) + 3];
            assert_eq!((c[1], c[2]), (r[1], r[2]));
            let shift = (c[0] - r[0]) / m[0];
            assert!((shift - shift.round()).abs() < 1e-9, "{c:?} vs {r:?}");
        }
    }
}

#[test]
fn the_box_is_the_standard_triclinic_cell_of_the_offset() {
    let dir = scratch("triclinic");
    small_run(&dir);
    let f = hdf5::File::open(dir.join("r.h5")).unwrap();
    let e = f.dataset("particles/all/box/edges/value").unwrap();
    assert_eq!(e.shape(), [5, 3, 3]);
    let m: Vec<f64> = e.read_raw().unwrap();
    let offsets: Vec<f64> = f
        .dataset("particles/all/box/lees_edwards_offset/value")
        .unwrap()
        .read_raw()
        .unwrap();
    let mut tilted = 0;
    for (k, &offset) in offsets.iter().enumerate() {
        let r = &m[9 * k..9 * k + 9];
        let (lx, ly, lz, tilt) = (r[0], r[4], r[8], r[3]);
        assert!(lx > 0.0 && ly > 0.0 && lz > 0.0);
        assert_eq!([r[1], r[2], r[5], r[6], r[7]], [0.0; 5], "frame {k}: {r:?}");
        assert!((-0.5 * lx..0.5 * lx).contains(&tilt), "frame {k}: tilt {tilt}");
        let whole = (offset - tilt) / lx;
        assert!((whole - whole.round()).abs() < 1e-12, "frame {k}: offset {offset}, tilt {tilt}");
        tilted += (tilt != 0.0) as usize;
    }
    assert!(tilted >= 4, "the box was sheared: {offsets:?}");
}

#[test]
fn unwritable_output_fails_before_running() {
    let dir = scratch("unwritable");
    let o = run_in(&dir, &["shear", "--n", "100", "--out", "no/such/dir/r.h5"]);
    assert!(!o.status.success());
    let e = stderr(&o);
    assert!(
        e.contains("no/such/dir/r.h5") && e.contains("does not exist"),
        "{e}"
    );
    assert!(!e.contains("preparing"), "the run started: {e}");
}

#[test]
fn blown_up_run_names_step_and_particles_and_keeps_its_samples() {
    let dir = scratch("blow_up");
    // A shear rate of 1 with soft contacts drives overlaps far beyond a third of a diameter.
    let o = run_in(
        &dir,
        &[
            "shear",
            "--n",
            "100",
            "--ar",
            "0",
            "--phi",
            "0.62",
            "--rate",
            "1",
            "--transient",
            "0",
            "--strain",
            "5",
            "--set",
            "shear.sample_interval=0.01",
            "--out",
            "b.h5",
            "--quiet",
        ],
    );
    assert!(!o.status.success());
    let e = stderr(&o);
    assert!(e.contains("numerical instability at step"), "{e}");
    assert!(e.contains("particles") && e.contains("overlap"), "{e}");
    let info = run_in(&dir, &["info", "b.h5", "--json"]);
    assert!(info.status.success());
    let v: serde_json::Value = serde_json::from_slice(&info.stdout).unwrap();
    assert_eq!(v["complete"], false);
    assert!(v["samples"].as_u64().unwrap() >= 1);
}
