//! Step throughput of dense sheared systems (phi = 0.58, mu = 1, shear rate 1e-3, after a
//! transient): N = 1000 at AR = 0 and AR = 1 on one thread, N = 1e4 and 1e5 on all threads.
//! Criterion reports elements per second = particle-steps per second; memory per particle is
//! printed beside it.

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use spherocyl_core::protocol::replicate;
use spherocyl_core::{PrepareParams, SimParams, Simulation, prepare_random};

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
    let (big, bbox) = replicate(sim.state(), sim.domain(), copies).unwrap();
    let mut sim = Simulation::with_box(big, bbox, params).unwrap();
    sim.run(200).unwrap();
    sim
}

fn report(name: &str, sim: &Simulation) {
    let n = sim.state().len();
    let o = sim.observe().unwrap();
    println!(
        "{name}: N = {n}, {} listed pairs, Z = {:.2}, shear stress {:.3e}, {:.0} bytes per particle",
        sim.neighbors().len(),
        o.contacts.coordination,
        o.shear_stress(),
        sim.memory_bytes() as f64 / n as f64
    );
}

fn bench_step(c: &mut Criterion) {
    let mut group = c.benchmark_group("step");
    group.sample_size(20);
    let one = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .unwrap();
    for ar in [0.0, 1.0] {
        let name = format!("N1000_AR{ar}_1thread");
        let mut sim = one.install(|| steady(ar, [1, 1, 1]));
        report(&name, &sim);
        group.throughput(Throughput::Elements(1000));
        group.bench_function(&name, |b| one.install(|| b.iter(|| sim.step().unwrap())));
    }
    for (copies, label) in [([5, 2, 1], "N1e4"), ([5, 5, 4], "N1e5")] {
        let name = format!("{label}_AR1_allthreads");
        let mut sim = steady(1.0, copies);
        report(&name, &sim);
        group.throughput(Throughput::Elements(sim.state().len() as u64));
        group.sample_size(10);
        group.bench_function(&name, |b| b.iter(|| sim.step().unwrap()));
    }
    group.finish();
}

criterion_group!(benches, bench_step);
criterion_main!(benches);
