//! The AR = 0 system run side by side with LAMMPS (`benches/lammps_baseline.sh` for the timing,
//! `benches/lammps_crosscheck.sh` for the timing and the stresses).
//!
//! `cargo run --release --example lammps_baseline -- DIR [TRANSIENT MEASURED]` prepares N = 1000
//! bidisperse spheres at phi = 0.58 (seed 1), writes them as a LAMMPS data file
//! `DIR/data.spheres` with the matching input `DIR/in.shear` (gran/hooke/history with the same
//! k_n, k_t, damping per unit effective mass gamma_n = c_n / m_eff, mu = 1, dt, shear rate 1e-3 by
//! fix deform xy erate remap v; the pressure tensor with peculiar velocities, compute
//! temp/deform, every 100 steps of the measured run into `DIR/lammps.dat`), then runs spherocyl
//! on the same state for the same steps on one thread, with the same samples into
//! `DIR/spherocyl.dat` (`step sigma p`), and prints its particle-steps per second over the
//! measured steps. Defaults: 5000 transient and 10000 measured steps.

use std::io::Write;
use std::time::Instant;

use spherocyl_core::{PrepareParams, SimParams, Simulation, prepare_random};

/// Steps between two stress samples, in both codes.
const SAMPLE_EVERY: u64 = 100;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let usage =
        "usage: lammps_baseline DIR [TRANSIENT MEASURED] (steps; MEASURED a multiple of 100)";
    let args: Vec<String> = std::env::args().skip(1).collect();
    let dir = args.first().ok_or(usage)?.clone();
    let steps = |k: usize, default: u64| -> Result<u64, String> {
        args.get(k).map_or(Ok(default), |a| {
            a.parse()
                .map_err(|_| format!("{usage}: `{a}` is not a step count"))
        })
    };
    let (transient, measured) = (steps(1, 5000)?, steps(2, 10000)?);
    if measured == 0 || measured % SAMPLE_EVERY != 0 {
        return Err(usage.into());
    }
    let (state, bx) = prepare_random(&PrepareParams {
        n: 1000,
        aspect_ratio: 0.0,
        phi: 0.58,
        seed: 1,
        ..Default::default()
    })?;
    let params = SimParams {
        mu: 1.0,
        shear_rate: 1e-3,
        ..SimParams::default()
    };
    let [lx, ly, lz] = bx.lengths();

    let mut f = std::fs::File::create(format!("{dir}/data.spheres"))?;
    writeln!(
        f,
        "spherocyl AR = 0 benchmark state\n\n{} atoms\n1 atom types\n",
        state.len()
    )?;
    writeln!(
        f,
        "0 {lx} xlo xhi\n0 {ly} ylo yhi\n0 {lz} zlo zhi\n0 0 0 xy xz yz\n\nAtoms # sphere\n"
    )?;
    for (i, (r, &d)) in state.positions().iter().zip(state.diameters()).enumerate() {
        // Unit mass whatever the size: density = 1 / (pi d^3 / 6).
        let density = 1.0 / (std::f64::consts::PI / 6.0 * d.powi(3));
        writeln!(f, "{} 1 {d} {density} {} {} {}", i + 1, r.x, r.y, r.z)?;
    }
    let gamma_n = params.c_n() / params.reduced_mass();
    let v = 0.5 * params.shear_rate * ly;
    let mut inp = std::fs::File::create(format!("{dir}/in.shear"))?;
    writeln!(
        inp,
        "units lj\natom_style sphere\nboundary p p p\nnewton off\ncomm_modify vel yes\nread_data data.spheres\nchange_box all triclinic\n\
         pair_style gran/hooke/history {} {} {gamma_n} 0.0 {} 1\npair_coeff * *\nneighbor {} bin\nneigh_modify delay 0 every 1 check yes\n\
         timestep {}\nvelocity all ramp vx {} {v} y 0 {ly} sum yes units box\nfix 1 all nve/sphere\n\
         fix 2 all deform 1 xy erate {} remap v flip yes\nthermo {measured}\nrun {transient}\n\
         compute tdef all temp/deform\ncompute ptot all pressure tdef\n\
         fix 3 all ave/time {SAMPLE_EVERY} 1 {SAMPLE_EVERY} c_ptot[4] c_ptot[1] c_ptot[2] c_ptot[3] file lammps.dat\n\
         run {measured}",
        params.k_n,
        params.k_t(),
        params.mu,
        params.skin,
        params.dt,
        -v,
        params.shear_rate
    )?;

    let pool = rayon::ThreadPoolBuilder::new().num_threads(1).build()?;
    let (rate, samples) = pool.install(
        || -> Result<(f64, Vec<(u64, f64, f64)>), spherocyl_core::Error> {
            let mut sim = Simulation::new(state, bx.lengths(), params)?;
            sim.add_shear_profile();
            sim.run(transient)?;
            let mut samples = Vec::with_capacity((measured / SAMPLE_EVERY) as usize);
            let t = Instant::now();
            for _ in 0..measured / SAMPLE_EVERY {
                sim.run(SAMPLE_EVERY)?;
                let o = sim.observe()?;
                samples.push((o.step, o.shear_stress(), o.pressure_tensor.pressure()));
            }
            Ok((
                1000.0 * measured as f64 / t.elapsed().as_secs_f64(),
                samples,
            ))
        },
    )?;
    let mut out = std::io::BufWriter::new(std::fs::File::create(format!("{dir}/spherocyl.dat"))?);
    for (step, sigma, p) in samples {
        writeln!(out, "{step} {sigma:.10e} {p:.10e}")?;
    }
    out.flush()?;
    println!("spherocyl {rate:.4e} particle-steps/s");
    Ok(())
}
