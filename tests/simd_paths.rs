//! Every instruction-set path of the force passes ([`spherocyl_core::simd`]) gives the same
//! trajectory, bit for bit, on the serial and the parallel pass, for spheres and
//! spherocylinders, with and without friction: the paths differ in width, never in arithmetic.

mod common;

use common::state_bits;
use spherocyl_core::protocol::replicate;
use spherocyl_core::{PrepareParams, SimParams, SimdPath, Simulation, prepare_random};

fn trajectory(path: SimdPath, aspect_ratio: f64, mu: f64, copies: usize, threads: usize) -> Vec<u64> {
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .unwrap();
    pool.install(|| {
        let (state, bx) = prepare_random(&PrepareParams {
            n: 600,
            aspect_ratio,
            phi: 0.6,
            seed: 3,
            ..Default::default()
        })
        .unwrap();
        let params = SimParams {
            mu,
            c_t: if mu > 0.5 { 0.0 } else { 0.05 },
            shear_rate: 2e-2,
            ..SimParams::default()
        };
        let (state, bx) = replicate(&state, &bx, [copies, copies, copies]).unwrap();
        let mut sim = Simulation::new(state, bx.lengths(), params).unwrap();
        sim.set_simd_path(path).unwrap();
        assert_eq!(sim.simd_path(), path);
        sim.add_shear_profile();
        for k in 0..600 {
            if k % 11 == 0 {
                sim.step_recording().unwrap()
            } else {
                sim.step().unwrap()
            }
        }
        sim.step_recording().unwrap();
        let o = sim.observe().unwrap();
        assert!(o.contacts.coordination > 1.0, "a dense sheared system has contacts");
        let mut bits = state_bits(&sim);
        bits.extend(sim.contacts().unwrap().iter().flat_map(|c| {
            [c.force(), c.torque_i(), c.history]
                .into_iter()
                .flat_map(|v| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>())
        }));
        bits
    })
}

#[test]
fn every_path_gives_the_baseline_bits() {
    let paths = SimdPath::available();
    println!("paths on this CPU: {paths:?}");
    for (ar, mu) in [(0.0, 1.0), (1.0, 1.0), (2.0, 0.1), (1.0, 0.0)] {
        let base = trajectory(SimdPath::Baseline, ar, mu, 1, 1);
        for &p in &paths[1..] {
            assert!(
                trajectory(p, ar, mu, 1, 1) == base,
                "{p} differs from the baseline path at AR = {ar}, mu = {mu}"
            );
        }
    }
}

#[test]
fn every_path_gives_the_same_bits_on_two_threads() {
    // 4800 particles: above the parallel threshold. Spheres (the sphere passes), rods with
    // and without friction.
    for (ar, mu) in [(1.0, 1.0), (0.0, 1.0), (2.0, 0.0)] {
        let base = trajectory(SimdPath::Baseline, ar, mu, 2, 1);
        for p in SimdPath::available() {
            assert!(
                trajectory(p, ar, mu, 2, 2) == base,
                "{p} on two threads differs from the baseline on one at AR = {ar}, mu = {mu}"
            );
        }
    }
}

#[test]
fn a_path_the_cpu_lacks_is_refused_with_the_ones_it_has() {
    let (state, bx) = prepare_random(&PrepareParams {
        n: 50,
        phi: 0.3,
        ..Default::default()
    })
    .unwrap();
    let mut sim = Simulation::new(state, bx.lengths(), SimParams::default()).unwrap();
    for p in SimdPath::ALL {
        let r = sim.set_simd_path(p);
        if p.is_available() {
            assert!(r.is_ok());
        } else {
            let e = r.unwrap_err().to_string();
            assert!(e.contains("simd_path") && e.contains("baseline"), "{e}");
        }
    }
}

#[test]
fn the_check_names_the_path_a_run_takes_and_the_variable_sets_it() {
    let check = |simd: Option<&str>, ar: &str| {
        let mut c = std::process::Command::new(env!("CARGO_BIN_EXE_spherocyl"));
        c.args(["shear", "--check", "--ar", ar]);
        match simd {
            Some(v) => c.env("SPHEROCYL_SIMD", v),
            None => c.env_remove("SPHEROCYL_SIMD"),
        };
        let o = c.output().unwrap();
        assert!(o.status.success());
        String::from_utf8(o.stdout).unwrap()
    };
    let spheres = SimdPath::default_for(true);
    assert!(check(None, "0").contains(&format!("CPU force passes: the {spheres} instruction-set path")));
    assert!(check(Some("baseline"), "1").contains("the baseline instruction-set path"));
    // A path this CPU lacks, or no path at all, is ignored.
    let widest = SimdPath::widest();
    assert!(check(Some("sse9"), "1").contains(&format!("the {widest} instruction-set path")));
}
