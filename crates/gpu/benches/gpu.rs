//! GPU throughput in particle-steps per second, beside one CPU core on the same work.
//!
//! `cargo bench -p spherocyl-gpu --bench gpu -- [--quick] [--precision f64|f32|both]
//! [--steps S] [--json FILE]`
//!
//! Cases (the paper's system: AR = 1, mu = 1, phi = 0.58, bidisperse; shear rates 1e-4 to
//! 1e-2 across a batch):
//! - `single-1e5`, `single-1e6`: one system, the prepared N = 1000 box tiled periodically;
//! - `batch-64x1000`, `batch-512x1000`: independent systems of N = 1000 in one ensemble.
//!
//! `--quick` runs `single-1e4` and `batch-8x1000` instead (for lavapipe in CI). A case that
//! does not fit the device's largest buffer binding is reported as skipped. The CPU baseline
//! is one N = 1000 system on one rayon thread, measured in the same run; each GPU line gives
//! its ratio to it.

use std::time::Instant;

use spherocyl_core::protocol::replicate;
use spherocyl_core::{PrepareParams, SimParams, Simulation, prepare_random};
use spherocyl_gpu::{ContextOptions, EnsembleOptions, GpuContext, GpuEnsemble, Precision};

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

fn main() {
    let args: Vec<String> = std::env::args().collect();
    // `cargo bench` passes --bench; ignore the harness flags.
    let quick = args.iter().any(|a| a == "--quick");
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

    let mut rows = Vec::new();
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
            let t = Instant::now();
            for _ in 0..steps {
                ens.step();
            }
            ens.check().expect("stable");
            let secs = t.elapsed().as_secs_f64();
            let rate = particles as f64 * steps as f64 / secs;
            println!(
                "{:<16} {}  N={particles:<8} {steps} steps in {secs:.3} s  {rate:.3e} particle-steps/s  {:.1}x one CPU core",
                case.name,
                precision.name(),
                rate / cpu_rate
            );
            rows.push(format!(
                "{{\"case\": \"{}\", \"precision\": \"{}\", \"particles\": {particles}, \"steps\": {steps}, \"seconds\": {secs}, \"particle_steps_per_second\": {rate}, \"cpu_core_particle_steps_per_second\": {cpu_rate}, \"ratio_to_cpu_core\": {}, \"device\": \"{}\"}}",
                case.name,
                precision.name(),
                rate / cpu_rate,
                ctx.describe().replace('"', "'")
            ));
        }
    }
    if let Some(path) = json {
        std::fs::write(&path, format!("[\n{}\n]\n", rows.join(",\n"))).expect("--json: writable");
        eprintln!("wrote {path}");
    }
}
