//! The `spherocyl` command line: with no arguments, a default sheared system (N = 1000,
//! AR = 1, mu = 1, phi = 0.55, shear rate 1e-3) for 3 strain units, one line per 0.1 strain.

use std::process::ExitCode;
use std::time::Instant;

use clap::Parser;
use spherocyl::{PrepareParams, SimParams, Simulation, prepare_random};

/// Steady shear of bidisperse spherocylinders under Lees-Edwards boundaries.
#[derive(Debug, Parser)]
#[command(version, about)]
struct Cli {
    /// Number of particles.
    #[arg(long, default_value_t = 1000)]
    n: usize,
    /// Aspect ratio L/D.
    #[arg(long, default_value_t = 1.0)]
    ar: f64,
    /// Friction coefficient.
    #[arg(long, default_value_t = 1.0)]
    mu: f64,
    /// Volume fraction.
    #[arg(long, default_value_t = 0.55)]
    phi: f64,
    /// Shear rate.
    #[arg(long, default_value_t = 1e-3)]
    rate: f64,
    /// Strain to run.
    #[arg(long, default_value_t = 3.0)]
    strain: f64,
    /// Strain between printed samples.
    #[arg(long, default_value_t = 0.1)]
    sample: f64,
    /// Seed of the initial state.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Worker threads (0: all cores).
    #[arg(long, default_value_t = 0)]
    threads: usize,
}

fn run(cli: &Cli) -> Result<(), Box<dyn std::error::Error>> {
    if cli.threads > 0 {
        rayon::ThreadPoolBuilder::new()
            .num_threads(cli.threads)
            .build_global()?;
    }
    if !(cli.rate.is_finite() && cli.rate > 0.0) {
        return Err(format!(
            "invalid value for `rate`: {} (allowed: a finite number > 0)",
            cli.rate
        )
        .into());
    }
    if !(cli.strain.is_finite() && cli.strain > 0.0)
        || !(cli.sample.is_finite() && cli.sample > 0.0)
    {
        return Err("`strain` and `sample` must be finite numbers > 0".into());
    }
    let prep = PrepareParams {
        n: cli.n,
        aspect_ratio: cli.ar,
        phi: cli.phi,
        seed: cli.seed,
        ..Default::default()
    };
    eprintln!(
        "preparing N = {} AR = {} at phi = {} (seed {}) ...",
        cli.n, cli.ar, cli.phi, cli.seed
    );
    let (state, bx) = prepare_random(&prep)?;
    let params = SimParams {
        mu: cli.mu,
        shear_rate: cli.rate,
        ..Default::default()
    };
    let mut sim = Simulation::new(state, bx.lengths(), params)?;
    sim.add_shear_profile();
    let steps_per_sample = ((cli.sample / (cli.rate * params.dt)).round() as u64).max(1);
    let samples = ((cli.strain / cli.sample).round() as u64).max(1);
    println!(
        "# N = {} AR = {} mu = {} phi = {:.4} rate = {:e} dt = {}",
        cli.n,
        cli.ar,
        cli.mu,
        sim.volume_fraction(),
        cli.rate,
        params.dt
    );
    println!(
        "# {:>8} {:>13} {:>13} {:>8} {:>7} {:>12}",
        "strain", "shear_stress", "pressure", "S2", "Z", "pstep/s"
    );
    for _ in 0..samples {
        let t0 = Instant::now();
        sim.run(steps_per_sample)?;
        let rate = (steps_per_sample * cli.n as u64) as f64 / t0.elapsed().as_secs_f64();
        let o = sim.observe()?;
        println!(
            "{:>10.4} {:>13.6e} {:>13.6e} {:>8.4} {:>7.3} {:>12.4e}",
            o.strain,
            o.shear_stress(),
            o.pressure(),
            o.s2,
            o.contacts.coordination,
            rate
        );
    }
    Ok(())
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    match run(&cli) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::FAILURE
        }
    }
}
