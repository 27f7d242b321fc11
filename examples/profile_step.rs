//! A dense sheared N = 1000 system for profiling (`perf record`):
//! `SKIN=0.1 RATE=1e-3 cargo run --release --example profile_step -- AR STEPS`; `REP=kx,ky,kz`
//! replicates the sheared box, `SHUFFLE=1` then hands it over in a random particle order;
//! `N` prepares another number of particles than 1000.
use spherocyl_core::{PrepareParams, SimParams, Simulation, prepare_random};
use std::time::Instant;

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let ar: f64 = args.get(1).map(|s| s.parse().unwrap()).unwrap_or(0.0);
    let steps: u64 = args.get(2).map(|s| s.parse().unwrap()).unwrap_or(5000);
    let t = Instant::now();
    let (state, bx) = prepare_random(&PrepareParams {
        n: std::env::var("N").map(|s| s.parse().unwrap()).unwrap_or(1000),
        aspect_ratio: ar,
        phi: 0.58,
        seed: 1,
        ..Default::default()
    })
    .unwrap();
    eprintln!("prepare: {:.2} s", t.elapsed().as_secs_f64());
    let skin: f64 = std::env::var("SKIN")
        .map(|s| s.parse().unwrap())
        .unwrap_or(SimParams::default().skin);
    let rate: f64 = std::env::var("RATE")
        .map(|s| s.parse().unwrap())
        .unwrap_or(1e-3);
    let params = SimParams {
        mu: 1.0,
        shear_rate: rate,
        skin,
        ..SimParams::default()
    };
    let mut sim = Simulation::new(state, bx.lengths(), params).unwrap();
    sim.add_shear_profile();
    sim.run(2000).unwrap();
    // REP=kx,ky,kz replicates the sheared box into a bigger one.
    if let Ok(rep) = std::env::var("REP") {
        let k: Vec<usize> = rep.split(',').map(|x| x.parse().unwrap()).collect();
        let (big, bbox) =
            spherocyl_core::protocol::replicate(&sim.state(), sim.domain(), [k[0], k[1], k[2]]).unwrap();
        // SHUFFLE=1 hands the replicas over in a random order of the particles (as a random
        // insertion or a foreign data file gives them), not one replica after the other.
        let big = if std::env::var("SHUFFLE").as_deref() == Ok("1") {
            shuffled(&big)
        } else {
            big
        };
        sim = Simulation::with_box(big, bbox, params).unwrap();
    }
    let n = sim.particle_count() as f64;
    let b0 = sim.neighbors().builds();
    // Timed in windows of 500 steps: the best window is the rate least disturbed by other
    // work on the machine; the whole run's mean is printed last.
    let t = Instant::now();
    let mut windows = Vec::new();
    let mut done = 0;
    while done < steps {
        let k = 500.min(steps - done);
        let w = Instant::now();
        timed_run(&mut sim, k);
        windows.push(n * k as f64 / w.elapsed().as_secs_f64());
        done += k;
    }
    let dt = t.elapsed().as_secs_f64();
    windows.sort_by(f64::total_cmp);
    eprintln!(
        "windows: best {:.3e}, median {:.3e} particle-steps/s; {:.0} bytes per particle",
        windows[windows.len() - 1],
        windows[windows.len() / 2],
        sim.memory_bytes() as f64 / n
    );
    let o = sim.observe().unwrap();
    // A digest of the final state's bits, to compare builds and paths.
    let mut digest = 0xcbf2_9ce4_8422_2325_u64;
    let s = sim.state();
    for v in s.positions().iter().chain(s.velocities()).chain(s.angular_velocities()) {
        for c in v.iter() {
            digest = (digest ^ c.to_bits()).wrapping_mul(0x100_0000_01b3);
        }
    }
    eprintln!("state digest {digest:016x}");
    eprintln!("{:.0} bytes per particle", sim.memory_bytes() as f64 / n);
    let parts: Vec<String> = sim
        .memory_parts()
        .iter()
        .map(|(name, b)| format!("{name} {:.0}", *b as f64 / n))
        .collect();
    eprintln!("  by part (after recording a step): {}", parts.join(", "));
    eprintln!(
        "{:.3e} particle-steps/s, {} builds in {steps} steps, {} contacts, {} pairs ({} asleep), sigma {:e}",
        n * steps as f64 / dt,
        sim.neighbors().builds() - b0,
        o.contacts.contacts,
        sim.neighbors().len(),
        sim.neighbors().sleeping(sim.domain()),
        o.shear_stress()
    );
}

/// The timed steps, in a function of their own so that an instruction count can take them
/// alone: `valgrind --tool=callgrind --toggle-collect='*timed_run*'` (not the preparation,
/// whose passes are frictionless, nor the first 2000 steps).
#[inline(never)]
fn timed_run(sim: &mut Simulation, steps: u64) {
    sim.run(steps).unwrap();
}

/// The particles of `s` in a random order (a fixed seed).
fn shuffled(s: &spherocyl_core::ParticleState) -> spherocyl_core::ParticleState {
    use rand::SeedableRng;
    use rand::seq::SliceRandom;
    let mut perm: Vec<usize> = (0..s.len()).collect();
    perm.shuffle(&mut rand_chacha::ChaCha8Rng::seed_from_u64(7));
    let v3 = |v: &[nalgebra::Vector3<f64>]| -> Vec<[f64; 3]> { perm.iter().map(|&i| v[i].into()).collect() };
    let q: Vec<[f64; 4]> = perm
        .iter()
        .map(|&i| {
            let q = s.orientations()[i];
            [q.w, q.i, q.j, q.k]
        })
        .collect();
    let d: Vec<f64> = perm.iter().map(|&i| s.diameters()[i]).collect();
    let l: Vec<f64> = perm.iter().map(|&i| s.lengths()[i]).collect();
    spherocyl_core::ParticleState::from_arrays(
        &v3(s.positions()),
        &q,
        &d,
        &l,
        Some(&v3(s.velocities())),
        Some(&v3(s.angular_velocities())),
        s.mass(),
    )
    .unwrap()
}
