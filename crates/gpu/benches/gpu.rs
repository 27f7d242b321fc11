//! GPU throughput in particle-steps per second, beside one CPU core on the same work, and
//! beside the counted cost of a step (`spherocyl_gpu::counts`): dispatches, bytes held and
//! bytes moved per particle-step, and the bandwidth those imply at the measured rate.
//!
//! `cargo bench -p spherocyl-gpu --bench gpu -- [--quick] [--precision f64|f32|both]
//! [--steps S] [--timestamps] [--json FILE]`
//!
//! Cases (the paper's system: AR = 1, mu = 1, phi = 0.58, bidisperse; shear rates 1e-4 to
//! 1e-2 across a batch):
//! - `single-1e5`, `single-1e6`: one system, the prepared N = 1000 box tiled periodically;
//! - `batch-64x1000`, `batch-512x1000`: independent systems of N = 1000 in one ensemble.
//!
//! `--quick` runs `single-1e4` and `batch-8x1000` instead (for lavapipe in CI). A case that
//! does not fit the device is reported as skipped. The CPU baseline is one N = 1000 system
//! on one rayon thread, measured in the same run; each GPU line gives its ratio to it.
//! `--timestamps` times each kernel of one step of every case, where the adapter offers
//! timestamp queries. Every run also checks, in each precision, that a system driven to
//! infinity is stopped at the step it happened (the blow-up test by exponent bits), and the
//! f64 parity with the core (a driver's FMA contraction or f64 division and square root show
//! there); the run fails if either does not hold.

use std::time::Instant;

use spherocyl_core::protocol::replicate;
use spherocyl_core::{PrepareParams, SimParams, Simulation, prepare_random};
use spherocyl_gpu::counts::{Workload, bytes_moved, step_dispatches};
use spherocyl_gpu::layout::Buf;
use spherocyl_gpu::shader::Kernel;
use spherocyl_gpu::{ContextOptions, EnsembleOptions, GpuContext, GpuEnsemble, GpuError, Precision};

struct Case {
    name: String,
    /// Tiling of the base box (single systems) or number of systems (batches).
    tile: Option<[usize; 3]>,
    systems: usize,
}

fn cases(quick: bool) -> Vec<Case> {
    let single = |name: &str, tile| Case {
        name: name.into(),
        tile: Some(tile),
        systems: 1,
    };
    let batch = |b: usize| Case {
        name: format!("batch-{b}x1000"),
        tile: None,
        systems: b,
    };
    if quick {
        vec![single("single-1e4", [2, 5, 1]), batch(8)]
    } else {
        vec![
            single("single-1e5", [5, 4, 5]),
            single("single-1e6", [10, 10, 10]),
            batch(64),
            batch(512),
        ]
    }
}

fn arg(args: &[String], name: &str) -> Option<String> {
    args.iter()
        .position(|a| a == name)
        .and_then(|k| args.get(k + 1).cloned())
}

/// A system whose particle 7 has an angular momentum of 1e300: its quaternion turns NaN in
/// the first step. Returns "caught at step N" or what went wrong.
fn blow_up_check(ctx: &GpuContext, precision: Precision, good: &Simulation) -> (bool, String) {
    let mut c = good.checkpoint();
    c.angular_momentum[7] = [1e300, -1e300, 0.0];
    let bad = Simulation::restore(c).expect("a finite checkpoint");
    let options = EnsembleOptions { precision, ..Default::default() };
    let mut e = match GpuEnsemble::new(ctx, &[good, &bad], options) {
        Ok(e) => e,
        Err(e) => return (false, format!("not built: {e}")),
    };
    let want = bad.step_count() + 1;
    match e.run(10) {
        Err(GpuError::Unstable { system: 1, step, .. }) if step == want => {
            (e.check_system(0).is_ok(), format!("system 1 stopped at step {step} (the first), system 0 sound"))
        }
        other => (false, format!("expected system 1 stopped at step {want}, got {other:?}")),
    }
}

/// f64 parity with the core on this device: 200 steps of a dense sheared system (largest
/// position difference, tolerance 1e-9; lavapipe 3.5e-14), and one force evaluation of it
/// (largest force difference over the largest force; lavapipe 1e-16), where a driver's FMA
/// contraction or f64 division and square root show.
fn parity_check(ctx: &GpuContext) -> (bool, String) {
    let (state, bx) = prepare_random(&PrepareParams { n: 400, aspect_ratio: 2.0, phi: 0.5, seed: 5, ..Default::default() })
        .expect("prepared");
    let mut cpu = Simulation::new(state, bx.lengths(), SimParams { mu: 1.0, shear_rate: 3e-2, ..Default::default() })
        .expect("simulation");
    cpu.add_shear_profile();
    cpu.run(200).expect("warm-up");
    let mut gpu = match GpuEnsemble::new(ctx, &[&cpu], EnsembleOptions::default()) {
        Ok(e) => e,
        Err(e) => return (false, format!("not built: {e}")),
    };
    let mut one = cpu.clone();
    one.run(1).expect("a step");
    let mut first = match GpuEnsemble::new(ctx, &[&cpu], EnsembleOptions::default()) {
        Ok(e) => e,
        Err(e) => return (false, format!("not built: {e}")),
    };
    first.run(1).expect("a step");
    let got1 = first.download(0).expect("read back");
    let fs = one.state().forces().iter().map(|f| f.norm()).fold(0.0, f64::max);
    let df = one.state().forces().iter().zip(got1.state().forces()).map(|(a, b)| (a - b).norm()).fold(0.0, f64::max) / fs;
    cpu.run(200).expect("cpu");
    gpu.run(200).expect("gpu");
    let got = gpu.download(0).expect("read back");
    let dr = cpu
        .state()
        .positions()
        .iter()
        .zip(got.state().positions())
        .map(|(a, b)| cpu.domain().minimum_image(&(a - b)).0.norm())
        .fold(0.0, f64::max);
    (dr < 1e-9, format!("one step: forces {df:.1e} of the largest; 200 steps: positions {dr:.1e} (tolerance 1e-9)"))
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    // `cargo bench` passes --bench; ignore the harness flags.
    let quick = args.iter().any(|a| a == "--quick");
    let timestamps = args.iter().any(|a| a == "--timestamps");
    let steps: u64 = arg(&args, "--steps")
        .map(|s| s.parse().expect("--steps: a number"))
        .unwrap_or(if quick { 20 } else { 500 });
    let precisions = match arg(&args, "--precision").as_deref() {
        Some("f64") => vec![Precision::F64],
        Some("f32") => vec![Precision::F32],
        None | Some("both") => vec![Precision::F64, Precision::F32],
        Some(p) => panic!("--precision {p}: allowed f64, f32, both"),
    };
    let json = arg(&args, "--json");

    let t = Instant::now();
    let (state, bx) = prepare_random(&PrepareParams {
        n: 1000,
        aspect_ratio: 1.0,
        phi: 0.58,
        seed: 1,
        ..Default::default()
    })
    .expect("prepared");
    eprintln!("base system prepared in {:.1} s", t.elapsed().as_secs_f64());
    let params = |rate: f64| SimParams {
        shear_rate: rate,
        mu: 1.0,
        ..Default::default()
    };
    let system = |state: &spherocyl_core::ParticleState, lengths, rate| {
        let mut s = Simulation::new(state.clone(), lengths, params(rate)).expect("simulation");
        s.add_shear_profile();
        s
    };

    // One CPU core on one N = 1000 system.
    let mut cpu = system(&state, bx.lengths(), 1e-3);
    cpu.run(200).expect("warm-up");
    let cpu_steps = if quick { 500 } else { 3000 };
    let pool = rayon::ThreadPoolBuilder::new().num_threads(1).build().expect("pool");
    let t = Instant::now();
    pool.install(|| cpu.run(cpu_steps)).expect("cpu run");
    let cpu_rate = 1000.0 * cpu_steps as f64 / t.elapsed().as_secs_f64();
    println!("cpu-1core  N=1000  {cpu_rate:.3e} particle-steps/s (baseline)");
    let d = step_dispatches();
    println!(
        "counted: {} dispatches a step ({} recorded), {} of them launching work when no list is rebuilt, {} when one is",
        d.encoded, d.encoded_recorded, d.working_idle, d.working_rebuilding
    );

    let mut rows = Vec::new();
    let mut failed = false;
    for precision in precisions {
        let ctx = match GpuContext::new(&ContextOptions {
            precision,
            ..Default::default()
        }) {
            Ok(c) => c,
            Err(e) => {
                println!("{}: skipped: {e}", precision.name());
                continue;
            }
        };
        eprintln!("device: {}", ctx.describe());
        let (caught, how) = blow_up_check(&ctx, precision, &cpu);
        failed |= !caught;
        println!("blow-up {}  {}: {how}", precision.name(), if caught { "caught" } else { "FAILED" });
        if precision == Precision::F64 {
            let (close, how) = parity_check(&ctx);
            failed |= !close;
            println!("parity f64  {}: {how}", if close { "within" } else { "FAILED" });
        }
        for case in cases(quick) {
            let sims: Vec<Simulation> = match case.tile {
                Some(tile) => {
                    let (big, bigbox) = replicate(&state, &bx, tile).expect("tiled");
                    vec![system(&big, bigbox.lengths(), 1e-3)]
                }
                None => (0..case.systems)
                    .map(|k| {
                        // Rates spread over 1e-4 .. 1e-2 across the batch.
                        let f = k as f64 / (case.systems.max(2) - 1) as f64;
                        system(&state, bx.lengths(), 1e-4 * 100f64.powf(f))
                    })
                    .collect(),
            };
            let refs: Vec<&Simulation> = sims.iter().collect();
            let particles: usize = sims.iter().map(|s| s.state().len()).sum();
            let options = EnsembleOptions {
                precision,
                steps_per_submit: 100,
                ..Default::default()
            };
            let mut ens = match GpuEnsemble::new(&ctx, &refs, options) {
                Ok(e) => e,
                Err(e) => {
                    println!("{:<16} {}  skipped: {e}", case.name, precision.name());
                    continue;
                }
            };
            ens.run(20).expect("warm-up");
            let builds0: Vec<u64> = (0..ens.len()).map(|b| ens.builds(b).expect("builds")).collect();
            let encoded0 = ens.encoded();
            let t = Instant::now();
            for _ in 0..steps {
                ens.step();
            }
            ens.check().expect("stable");
            let secs = t.elapsed().as_secs_f64();
            let encoded = ens.encoded();
            let rate = particles as f64 * steps as f64 / secs;
            println!(
                "{:<16} {}  N={particles:<8} {steps} steps in {secs:.3} s  {rate:.3e} particle-steps/s  {:.1}x one CPU core",
                case.name,
                precision.name(),
                rate / cpu_rate
            );
            // The counted cost of the same steps (none of them recorded).
            let w = Workload::after(&mut ens, &builds0, steps, u64::MAX).expect("workload");
            let moved = bytes_moved(precision, &w);
            let (idle, busy) = (bytes_moved(precision, &w.rebuilding(false)), bytes_moved(precision, &w.rebuilding(true)));
            let held = ens.device_bytes() as f64 / particles as f64;
            let per_step = |n: u64| n as f64 / steps as f64;
            let split: Vec<String> = Buf::ALL
                .iter()
                .filter(|b| ens.plan().parts(**b).count > 1)
                .map(|b| format!("{} in {}", b.def().name, ens.plan().parts(*b).count))
                .collect();
            let widest = Kernel::ALL.iter().map(|&k| ens.bindings(k)).max().unwrap_or(0);
            println!(
                "  counted: {:.2} direct + {:.2} indirect dispatches a step; rebuild rate {:.4}; {:.1} listed and {:.2} touching pairs a particle; \
                 {held:.0} bytes held a particle (rows of {}{}); {:.0} bytes moved a particle-step ({:.0} without a rebuild, {:.0} with one): {:.1} GB/s at this rate; \
                 at most {widest} bindings a kernel",
                per_step(encoded.direct - encoded0.direct),
                per_step(encoded.indirect - encoded0.indirect),
                w.rebuild_rate,
                w.listed,
                w.touching,
                ens.row_capacity(),
                if split.is_empty() { String::new() } else { format!("; split: {}", split.join(", ")) },
                moved.total(),
                idle.total(),
                busy.total(),
                rate * moved.total() / 1e9,
            );
            let mut kernel_times = String::new();
            if timestamps {
                match ens.profile_step() {
                    Ok(Some(times)) => {
                        let total: f64 = times.iter().map(|t| t.1).sum();
                        let list: Vec<String> = times.iter().map(|(k, ns)| format!("{} {:.1} us", k.entry(), ns / 1e3)).collect();
                        println!("  kernels of one step ({:.1} us): {}", total / 1e3, list.join(", "));
                        kernel_times = times
                            .iter()
                            .map(|(k, ns)| format!("\"{}\": {ns}", k.entry()))
                            .collect::<Vec<_>>()
                            .join(", ");
                    }
                    Ok(None) => println!("  kernels: this adapter offers no timestamp queries"),
                    Err(e) => println!("  kernels: not timed: {e}"),
                }
            }
            rows.push(format!(
                "{{\"case\": \"{}\", \"precision\": \"{}\", \"particles\": {particles}, \"steps\": {steps}, \"seconds\": {secs}, \
                 \"particle_steps_per_second\": {rate}, \"cpu_core_particle_steps_per_second\": {cpu_rate}, \"ratio_to_cpu_core\": {}, \
                 \"direct_dispatches_per_step\": {}, \"indirect_dispatches_per_step\": {}, \"rebuild_rate\": {}, \
                 \"listed_per_particle\": {}, \"touching_per_particle\": {}, \"row_capacity\": {}, \"bytes_held_per_particle\": {held}, \
                 \"bytes_moved_per_particle_step\": {}, \"bytes_moved_idle\": {}, \"bytes_moved_rebuilding\": {}, \
                 \"implied_gigabytes_per_second\": {}, \"kernel_ns\": {{{kernel_times}}}, \"device\": \"{}\"}}",
                case.name,
                precision.name(),
                rate / cpu_rate,
                per_step(encoded.direct - encoded0.direct),
                per_step(encoded.indirect - encoded0.indirect),
                w.rebuild_rate,
                w.listed,
                w.touching,
                ens.row_capacity(),
                moved.total(),
                idle.total(),
                busy.total(),
                rate * moved.total() / 1e9,
                ctx.describe().replace('"', "'")
            ));
        }
    }
    if let Some(path) = json {
        std::fs::write(&path, format!("[\n{}\n]\n", rows.join(",\n"))).expect("--json: writable");
        eprintln!("wrote {path}");
    }
    if failed {
        eprintln!("a blow-up went undetected, or f64 parity with the core was lost");
        std::process::exit(1);
    }
}
