//! The step's schedule: the dispatches a step encodes, the rebuild kernels' grids (empty on a
//! step that rebuilds no list), the bindings of each kernel; and that how steps are encoded
//! and submitted (a step's end fused into the next step's start or not, one step per
//! submission or many, recorded steps in between) changes no bit.

mod common;

use spherocyl_core::Simulation;
use spherocyl_gpu::counts::step_dispatches;
use spherocyl_gpu::layout::Buf;
use spherocyl_gpu::shader::Kernel;
use spherocyl_gpu::{EnsembleOptions, GpuEnsemble, Precision};

fn systems() -> Vec<Simulation> {
    vec![
        common::sheared(200, 0.0, 0.55, 1.0, 1e-2, 1, 50),
        common::sheared(300, 1.0, 0.5, 0.5, 3e-3, 2, 50),
        common::sheared(150, 2.0, 0.45, 0.0, 3e-2, 3, 50),
        common::sheared(250, 0.5, 0.58, 1.0, -5e-3, 4, 50),
    ]
}

#[test]
fn a_step_launches_three_kernels_unless_a_list_is_rebuilt() {
    let d = step_dispatches();
    assert_eq!((d.encoded, d.working_idle, d.working_rebuilding, d.encoded_recorded), (7, 3, 7, 9));
    let ctx = common::context(Precision::F64);
    let sims = systems();
    let refs: Vec<&Simulation> = sims.iter().collect();
    let mut e = GpuEnsemble::new(&ctx, &refs, EnsembleOptions::default()).unwrap();
    // Encoded: the first step starts with kick_drift, every later one with gather_kick_drift;
    // each has decide and pair_forces and four rebuild kernels whose grids the device sets.
    let before = e.encoded();
    for _ in 0..50 {
        e.step();
    }
    let after = e.encoded();
    assert_eq!((after.steps - before.steps, after.direct - before.direct, after.indirect - before.indirect), (50, 150, 200));
    e.step_recording();
    let rec = e.encoded();
    assert_eq!((rec.direct - after.direct, rec.indirect - after.indirect), (5, 4), "a recorded step ends itself");
    // On the device: the rebuild kernels get workgroups exactly on the steps where some
    // system rebuilds, for those systems only.
    let mut builds: Vec<u64> = (0..sims.len()).map(|b| e.builds(b).unwrap()).collect();
    let (mut idle, mut busy) = (0, 0);
    for _ in 0..300 {
        e.step();
        let [groups, rebuilding] = e.rebuild_grid().unwrap();
        let now: Vec<u64> = (0..sims.len()).map(|b| e.builds(b).unwrap()).collect();
        let rebuilt: Vec<usize> = (0..sims.len()).filter(|&b| now[b] > builds[b]).collect();
        assert_eq!(rebuilding as usize, rebuilt.len());
        let widest = rebuilt.iter().map(|&b| sims[b].state().len()).max().unwrap_or(0);
        assert_eq!(groups as usize, if rebuilt.is_empty() { 0 } else { widest.div_ceil(32) });
        if rebuilt.is_empty() {
            idle += 1;
        } else {
            busy += 1;
        }
        builds = now;
    }
    println!("of 300 steps, {idle} rebuilt no list and {busy} rebuilt some");
    assert!(idle > 100 && busy > 5, "{idle} {busy}");
    // Each kernel binds what it uses, not every buffer of the step.
    for &k in Kernel::ALL {
        println!("{:<20} binds {:>2} of {} storage buffers", k.entry(), e.bindings(k), Buf::ALL.len());
        assert!(e.bindings(k) < Buf::ALL.len(), "{}", k.entry());
    }
}

#[test]
fn how_steps_are_encoded_and_submitted_changes_no_bit() {
    let ctx = common::context(Precision::F64);
    let sims = systems();
    let refs: Vec<&Simulation> = sims.iter().collect();
    let steps = 240;
    let run = |per_submit: u32, check_every_step: bool, record_every: u64| {
        let options = EnsembleOptions { steps_per_submit: per_submit, ..Default::default() };
        let mut e = GpuEnsemble::new(&ctx, &refs, options).unwrap();
        // The same capacity whatever the options (it is sized from the same lists).
        for k in 1..=steps {
            if k == steps || k % record_every == 0 {
                e.step_recording();
            } else {
                e.step();
            }
            if check_every_step {
                e.check().unwrap();
            }
        }
        let obs = e.observe().unwrap();
        let states: Vec<_> = (0..sims.len()).map(|b| e.download_checkpoint(b).unwrap()).collect();
        (states, obs)
    };
    let (states, obs) = run(200, false, u64::MAX);
    for (per_submit, check, record_every) in [(1, false, u64::MAX), (200, true, u64::MAX), (7, false, 13)] {
        let (s, o) = run(per_submit, check, record_every);
        assert_eq!(s, states, "{per_submit} per submission, checked {check}, recorded every {record_every}");
        assert_eq!(o, obs);
    }
}
