//! Blow-up detection by exponent bits, which an optimiser that assumes no NaN or infinity
//! cannot fold away: the device's test on special reals against Rust's, and systems whose
//! state turns infinite or NaN stopped at the step where it happened, the others going on.

mod common;

use nalgebra::Vector3;
use spherocyl_core::contact::PairKinematics;
use spherocyl_core::{ContactLaw, SimParams, Simulation};
use spherocyl_gpu::probe::probe_pairs;
use spherocyl_gpu::shader::{PROBE_FILES, STEP_FILES};
use spherocyl_gpu::{EnsembleOptions, GpuEnsemble, GpuError, Precision};

/// The device's test: finite, and within f32's range (a real beyond it is a blow-up too).
fn passes(x: f64) -> bool {
    (x as f32).is_finite()
}

#[test]
fn the_blow_up_test_reads_exponent_bits_in_both_precisions() {
    let specials = [
        0.0,
        -0.0,
        1.0,
        -2.5,
        1e-310,
        f32::MIN_POSITIVE as f64 / 4.0,
        f32::MAX as f64,
        1e38,
        -3.5e38,
        1e39,
        f64::MAX,
        f64::INFINITY,
        f64::NEG_INFINITY,
        f64::NAN,
        -f64::NAN,
    ];
    let law = ContactLaw::from(&SimParams::default());
    let z = Vector3::new(0.0, 0.0, 1.0);
    let pairs: Vec<_> = specials
        .iter()
        .map(|&s| {
            let kin = PairKinematics {
                branch: Vector3::new(0.3, s, 0.2),
                dv: Vector3::zeros(),
                u_i: z,
                u_j: z,
                h_i: 0.5,
                h_j: 0.5,
                rad_i: 0.5,
                rad_j: 0.5,
                w_i: Vector3::zeros(),
                w_j: Vector3::zeros(),
            };
            (kin, Vector3::zeros(), law)
        })
        .collect();
    for p in [Precision::F64, Precision::F32] {
        let ctx = common::context(p);
        let out = probe_pairs(&ctx, p, &pairs).unwrap();
        for (s, o) in specials.iter().zip(&out) {
            assert_eq!(o.finite, passes(*s), "{}: {s:e}", p.name());
        }
    }
}

#[test]
fn no_shader_tests_finiteness_by_a_float_comparison() {
    let finite = STEP_FILES.iter().find(|f| f.0 == "finite.wgsl").unwrap().1;
    assert!(finite.contains("bitcast<u32>(f32(x))") && PROBE_FILES.iter().any(|f| f.0 == "finite.wgsl"));
    for (file, src) in STEP_FILES.iter().chain(&PROBE_FILES) {
        let code: String = src.lines().map(|l| l.split("//").next().unwrap_or("")).collect::<Vec<_>>().join("\n");
        assert!(!code.contains("REAL_MAX"), "{file}: a finiteness test by comparison");
    }
}

/// `sim` with one particle's velocity or angular momentum set to a huge finite value: its
/// displacement overflows, or its quaternion turns NaN, in the first step.
fn poisoned(sim: &Simulation, velocity: bool) -> Simulation {
    let mut c = sim.checkpoint();
    if velocity {
        c.velocity[7] = [1e200, 0.0, 0.0];
    } else {
        c.angular_momentum[7] = [1e300, -1e300, 0.0];
    }
    Simulation::restore(c).unwrap()
}

#[test]
fn a_system_that_blows_up_is_stopped_at_that_step_while_the_others_go_on() {
    for p in [Precision::F64, Precision::F32] {
        let ctx = common::context(p);
        let good = common::sheared(150, 1.0, 0.5, 1.0, 1e-2, 3, 20);
        for velocity in [true, false] {
            let bad = poisoned(&good, velocity);
            let options = EnsembleOptions { precision: p, ..Default::default() };
            let mut e = GpuEnsemble::new(&ctx, &[&good, &bad], options).unwrap();
            match e.run(10) {
                Err(GpuError::Unstable { system, step, reason }) => {
                    assert_eq!((system, step), (1, bad.step_count() + 1), "{}: {reason}", p.name());
                    assert!(reason.contains("not finite"), "{reason}");
                }
                other => panic!("{} (velocity {velocity}): expected Unstable, got {other:?}", p.name()),
            }
            e.check_system(0).unwrap();
            e.set_active(1, false).unwrap();
            e.run(10).unwrap();
            assert_eq!(e.step_count(0), good.step_count() + 20);
        }
    }
}
