//! The AR = 0 benchmark system for a side-by-side timing with LAMMPS (`benches/lammps_baseline.sh`).
//!
//! `cargo run --release --example lammps_baseline -- DIR` prepares N = 1000 bidisperse spheres at
//! phi = 0.58 (seed 1), writes them as a LAMMPS data file `DIR/data.spheres` with the matching
//! input `DIR/in.shear` (gran/hooke/history with the same k_n, k_t, damping per unit effective
//! mass gamma_n = c_n / m_eff, mu = 1, dt, shear rate 1e-3 by fix deform xy erate remap v), then
//! times spherocyl on the same state for the same steps on one thread and prints its
//! particle-steps per second.

use std::io::Write;
use std::time::Instant;

use spherocyl::{PrepareParams, SimParams, Simulation, prepare_random};

const TRANSIENT: u64 = 5000;
const MEASURED: u64 = 10000;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let dir = std::env::args()
        .nth(1)
        .ok_or("usage: lammps_baseline DIR")?;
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
         fix 2 all deform 1 xy erate {} remap v flip yes\nthermo {MEASURED}\nrun {TRANSIENT}\nrun {MEASURED}",
        params.k_n,
        params.k_t(),
        params.mu,
        params.skin,
        params.dt,
        -v,
        params.shear_rate
    )?;

    let pool = rayon::ThreadPoolBuilder::new().num_threads(1).build()?;
    let rate = pool.install(|| -> Result<f64, spherocyl::Error> {
        let mut sim = Simulation::new(state, bx.lengths(), params)?;
        sim.add_shear_profile();
        sim.run(TRANSIENT)?;
        let t = Instant::now();
        sim.run(MEASURED)?;
        Ok(1000.0 * MEASURED as f64 / t.elapsed().as_secs_f64())
    })?;
    println!("spherocyl {rate:.4e} particle-steps/s");
    Ok(())
}
