//! Times the neighbour-list build on the sheared profiling system of `profile_step`:
//! `cargo run --release --example profile_build -- AR BUILDS`; `REP=kx,ky,kz` replicates the
//! box first. Prints the mean time per build and the pairs listed.
use spherocyl_core::neighbor::NeighborList;
use spherocyl_core::{PrepareParams, SimParams, Simulation, prepare_random};
use std::time::Instant;

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let ar: f64 = args.get(1).map(|s| s.parse().unwrap()).unwrap_or(0.0);
    let builds: u32 = args.get(2).map(|s| s.parse().unwrap()).unwrap_or(200);
    let (state, bx) = prepare_random(&PrepareParams {
        n: 1000,
        aspect_ratio: ar,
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
    sim.run(2000).unwrap();
    let (state, bx) = match std::env::var("REP") {
        Ok(rep) => {
            let k: Vec<usize> = rep.split(',').map(|x| x.parse().unwrap()).collect();
            spherocyl_core::protocol::replicate(&sim.state(), sim.domain(), [k[0], k[1], k[2]]).unwrap()
        }
        Err(_) => (sim.state().into_owned(), *sim.domain()),
    };
    let mut list = NeighborList::new(params.skin);
    list.build(&state, &bx);
    let mut times = Vec::new();
    for _ in 0..builds {
        let t = Instant::now();
        list.build(&state, &bx);
        times.push(t.elapsed().as_secs_f64());
    }
    times.sort_by(f64::total_cmp);
    let pairs: u64 = list.pairs().fold(0xcbf2_9ce4_8422_2325_u64, |h, (i, j)| {
        (h ^ (u64::from(i) << 32 | u64::from(j))).wrapping_mul(0x100_0000_01b3)
    });
    println!(
        "N {} AR {ar}: build median {:.3} ms, best {:.3} ms; {} pairs (digest {pairs:016x})",
        state.len(),
        times[times.len() / 2] * 1e3,
        times[0] * 1e3,
        list.len()
    );
}
