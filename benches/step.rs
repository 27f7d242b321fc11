//! Step throughput of dense sheared systems (phi = 0.58, mu = 1, shear rate 1e-3, after a
//! transient): N = 1000 at AR = 0, 1 and 2 on one thread, on the path a simulation takes by
//! itself ([`SimdPath::default_for`]) and on the baseline one; N = 1e4 and 1e5 (replicas of
//! N = 1000) at AR = 0, 1 and 2 on one and two threads; and the preparation of N = 1e4 at
//! AR = 1, phi 0.58 ([`prepare_random`]) on two threads, with its defaults and with the fast
//! settings (`compression_rate` 0.1, `relaxation` fire).
//! Criterion reports elements per second = particle-steps per second (for the preparation,
//! particles prepared per second); the path taken and the memory per particle are printed
//! beside it. `BENCH_BIG=0` leaves out N = 1e5, `BENCH_BIG=2` adds N = 1e6.
//!
//! Each iteration is a run of [`STEPS`] steps that records no contacts ([`Engine::run`]), as
//! the protocols advance between their samples: each step's second half kick is deferred to
//! the next one's pass over the particles, so a step has two parallel regions, not three.

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use spherocyl_core::protocol::{Engine, Relaxation, replicate};
use spherocyl_core::{PrepareParams, SimParams, SimdPath, Simulation, prepare_random};

/// Steps per timed iteration.
const STEPS: u64 = 10;

/// One timed iteration: [`STEPS`] steps of `sim`, recording none.
fn advance(sim: &mut Simulation) {
    Engine::run(sim, STEPS, false).unwrap();
}

/// A steady sheared system of `1000 * copies` particles.
fn steady(aspect_ratio: f64, copies: [usize; 3]) -> Simulation {
    let (state, bx) = prepare_random(&PrepareParams {
        n: 1000,
        aspect_ratio,
        phi: 0.58,
        seed: 1,
        ..Default::default()
    })
    .unwrap();
    let params = SimParams {
        mu: 1.0,
        shear_rate: 1e-3,
        ..SimParams::default()
    };
    let mut sim = Simulation::new(state, bx.lengths(), params).unwrap();
    sim.add_shear_profile();
    // Transient: strain 0.05 (the stress has built up by then at this density).
    sim.run(5000).unwrap();
    if copies == [1, 1, 1] {
        return sim;
    }
    let (big, bbox) = replicate(&sim.state(), sim.domain(), copies).unwrap();
    let mut sim = Simulation::with_box(big, bbox, params).unwrap();
    sim.run(200).unwrap();
    sim
}

fn report(name: &str, sim: &mut Simulation) {
    let n = sim.particle_count();
    sim.step_recording().unwrap();
    let o = sim.observe().unwrap();
    println!(
        "{name}: N = {n}, path {}, {} listed pairs ({} asleep), Z = {:.2}, shear stress {:.3e}, {:.0} bytes per particle",
        sim.simd_path(),
        sim.neighbors().len(),
        sim.neighbors().sleeping(sim.domain()),
        o.contacts.coordination,
        o.shear_stress(),
        sim.memory_bytes() as f64 / n as f64
    );
    let parts: Vec<String> = sim
        .memory_parts()
        .iter()
        .map(|(part, b)| format!("{part} {:.0}", *b as f64 / n as f64))
        .collect();
    println!("  bytes per particle by part: {}", parts.join(", "));
}

fn bench_step(c: &mut Criterion) {
    let mut group = c.benchmark_group("step");
    group.sample_size(20);
    let pool = |threads| {
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap()
    };
    let one = pool(1);
    for ar in [0.0, 1.0, 2.0] {
        let mut sim = one.install(|| steady(ar, [1, 1, 1]));
        // The path a simulation takes by itself, then the baseline for the ratio.
        let default = sim.simd_path();
        let mut paths = vec![default];
        if default != SimdPath::Baseline {
            paths.push(SimdPath::Baseline);
        }
        for path in paths {
            sim.set_simd_path(path).unwrap();
            let name = format!("N1000_AR{ar}_1thread_{path}");
            report(&name, &mut sim);
            group.throughput(Throughput::Elements(sim.particle_count() as u64 * STEPS));
            group.bench_function(&name, |b| one.install(|| b.iter(|| advance(&mut sim))));
        }
    }
    let sizes: &[([usize; 3], &str)] = match std::env::var("BENCH_BIG").as_deref() {
        Ok("0") => &[([5, 2, 1], "N1e4")],
        Ok("2") => &[([5, 2, 1], "N1e4"), ([5, 5, 4], "N1e5"), ([10, 10, 10], "N1e6")],
        _ => &[([5, 2, 1], "N1e4"), ([5, 5, 4], "N1e5")],
    };
    for &(copies, label) in sizes {
        for ar in [0.0, 1.0, 2.0] {
            let mut sim = steady(ar, copies);
            for threads in [1, 2] {
                let name = format!("{label}_AR{ar}_{threads}threads");
                let p = pool(threads);
                p.install(|| report(&name, &mut sim));
                group.throughput(Throughput::Elements(sim.particle_count() as u64 * STEPS));
                group.sample_size(10);
                group.bench_function(&name, |b| p.install(|| b.iter(|| advance(&mut sim))));
            }
        }
    }
    group.finish();
}

fn bench_prepare(c: &mut Criterion) {
    let mut group = c.benchmark_group("prepare");
    group.sample_size(10);
    let params = PrepareParams {
        n: 10_000,
        aspect_ratio: 1.0,
        phi: 0.58,
        seed: 1,
        ..Default::default()
    };
    let two = rayon::ThreadPoolBuilder::new()
        .num_threads(2)
        .build()
        .unwrap();
    group.throughput(Throughput::Elements(params.n as u64));
    group.bench_function("N1e4_AR1_phi0.58_2threads", |b| {
        two.install(|| b.iter(|| prepare_random(&params).unwrap()))
    });
    let fast = PrepareParams {
        compression_rate: 0.1,
        relaxation: Relaxation::Fire,
        ..params
    };
    group.bench_function("N1e4_AR1_phi0.58_2threads_rate0.1_fire", |b| {
        two.install(|| b.iter(|| prepare_random(&fast).unwrap()))
    });
    group.finish();
}

criterion_group!(benches, bench_step, bench_prepare);
criterion_main!(benches);
