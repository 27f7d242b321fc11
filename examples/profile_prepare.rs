//! Times a preparation: `cargo run --release --example profile_prepare -- N AR THREADS`.
//! `PHI_INSERT`, `RATE` (the compression rate) and `DAMPING` override the defaults of
//! [`PrepareParams`]; `RELAX=fire` relaxes by FIRE.
use spherocyl_core::protocol::Relaxation;
use spherocyl_core::{PrepareParams, prepare_random};
use std::time::Instant;

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let n: usize = args.get(1).map(|s| s.parse().unwrap()).unwrap_or(100_000);
    let ar: f64 = args.get(2).map(|s| s.parse().unwrap()).unwrap_or(1.0);
    let threads: usize = args.get(3).map(|s| s.parse().unwrap()).unwrap_or(2);
    let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
    let env = |name: &str, default: f64| -> f64 {
        std::env::var(name).map_or(default, |v| v.parse().expect(name))
    };
    let defaults = PrepareParams::default();
    let params = PrepareParams {
        n,
        aspect_ratio: ar,
        phi_insert: env("PHI_INSERT", defaults.phi_insert),
        compression_rate: env("RATE", defaults.compression_rate),
        damping: env("DAMPING", defaults.damping),
        relaxation: std::env::var("RELAX").map_or(defaults.relaxation, |v| {
            Relaxation::from_name(&v).unwrap_or_else(|| panic!("RELAX: damped or fire, not {v}"))
        }),
        ..defaults
    };
    let t = Instant::now();
    let (state, _) = pool
        .install(|| {
            prepare_random(&params)
        })
        .unwrap();
    let secs = t.elapsed().as_secs_f64();
    // A digest of the state's bits, to compare builds.
    let mut digest = 0xcbf2_9ce4_8422_2325_u64;
    for v in state.positions().iter().chain(state.velocities()) {
        for c in v.iter() {
            digest = (digest ^ c.to_bits()).wrapping_mul(0x100_0000_01b3);
        }
    }
    for q in state.orientations() {
        for c in q.coords.iter() {
            digest = (digest ^ c.to_bits()).wrapping_mul(0x100_0000_01b3);
        }
    }
    eprintln!(
        "prepare N = {n}, AR = {ar}, phi_insert {}, compression_rate {}, damping {}, {:?}, {threads} threads: {secs:.1} s, state digest {digest:016x}",
        params.phi_insert, params.compression_rate, params.damping, params.relaxation
    );
}
