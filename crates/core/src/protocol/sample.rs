//! One sample of a run: every observable of MODEL.md at one step, as named numbers.

use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};
use crate::observables::Observation;
use crate::simulation::Simulation;

/// A named quantity with its unit (in the reduced units of [`crate::units`]; `1` for a pure
/// number) and its meaning.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Quantity {
    /// Name, as in the run file and the Python series.
    pub name: &'static str,
    /// Unit.
    pub unit: &'static str,
    /// What it is.
    pub meaning: &'static str,
}

impl Quantity {
    /// A quantity.
    pub const fn new(name: &'static str, unit: &'static str, meaning: &'static str) -> Quantity {
        Quantity {
            name,
            unit,
            meaning,
        }
    }

    /// The names of a list of quantities, in order.
    pub const fn names<const K: usize>(list: &[Quantity; K]) -> [&'static str; K] {
        let mut out = [""; K];
        let mut k = 0;
        while k < K {
            out[k] = list[k].name;
            k += 1;
        }
        out
    }
}

const fn q(name: &'static str, unit: &'static str, meaning: &'static str) -> Quantity {
    Quantity::new(name, unit, meaning)
}

/// Unit of stresses and pressures.
pub const STRESS: &str = "k_n/D_s";
/// Unit of energies.
pub const ENERGY: &str = "k_n D_s^2";

/// The scalars of a [`Sample`], in the order of [`Sample::scalars`].
pub const SCALARS: [Quantity; 21] = [
    q("shear_stress", STRESS, "shear stress sigma = -P_xy of the pressure tensor"),
    q("pressure", STRESS, "pressure p = tr(P)/3"),
    q("first_normal_stress_difference", STRESS, "N1 = sigma_xx - sigma_yy = P_yy - P_xx"),
    q("second_normal_stress_difference", STRESS, "N2 = sigma_yy - sigma_zz = P_zz - P_yy"),
    q("kinetic_shear_stress", STRESS, "-P_xy of the kinetic part (peculiar velocities)"),
    q("contact_shear_stress", STRESS, "-P_xy of the contact part"),
    q("kinetic_pressure", STRESS, "tr(P)/3 of the kinetic part"),
    q("contact_pressure", STRESS, "tr(P)/3 of the contact part"),
    q("s2", "1", "largest eigenvalue of this sample's nematic tensor"),
    q("coordination_number", "1", "mean contacts per particle, 2 N_contacts / N"),
    q("side_contacts_per_particle", "1", "contacts on a particle's cylindrical side, per particle (a contact counts for both its particles)"),
    q("end_contacts_per_particle", "1", "contacts on a particle's end caps, per particle (a contact counts for both its particles)"),
    q("side_end_ratio", "1", "R_con = side / end contacts (inf with no end contact, 0 with no contact)"),
    q("sliding_fraction", "1", "fraction of contacts at the Coulomb limit"),
    q("kinetic_energy_translational", ENERGY, "sum m |v|^2 / 2, lab-frame velocities"),
    q("kinetic_energy_translational_peculiar", ENERGY, "sum m |v'|^2 / 2, the shear profile removed"),
    q("kinetic_energy_rotational", ENERGY, "sum J . w / 2"),
    q("elastic_energy_normal", ENERGY, "normal springs, sum k_n delta^2 / 2"),
    q("elastic_energy_tangential", ENERGY, "tangential springs, sum k_t |xi|^2 / 2"),
    q("volume_fraction", "1", "particle volume over box volume"),
    q("box_ly", "D_s", "box height L_y (the gradient direction)"),
];

/// The 3x3 tensors of a [`Sample`] (row-major), in the order of [`Sample::tensors`].
pub const TENSORS: [Quantity; 5] = [
    q("pressure_tensor", STRESS, "P = (1/V) [sum m v' v'^T + sum_contacts d f^T]"),
    q("kinetic_pressure_tensor", STRESS, "(1/V) sum m v' v'^T, peculiar velocities"),
    q("contact_pressure_tensor", STRESS, "(1/V) sum_contacts d_ij f_ij^T"),
    q("nematic_tensor", "1", "(3/(2N)) sum (u u^T - I/3) of the spine axes"),
    q("fabric_tensor", "1", "mean over touching pairs of n n^T, n the contact normal"),
];

/// Names of [`Sample::scalars`], in order (as written to the `observables` group).
pub const SCALAR_NAMES: [&str; 21] = Quantity::names(&SCALARS);

/// Names of [`Sample::tensors`] (3x3, row-major).
pub const TENSOR_NAMES: [&str; 5] = Quantity::names(&TENSORS);

/// Index of a scalar in [`SCALAR_NAMES`].
pub fn scalar_index(name: &str) -> Option<usize> {
    SCALAR_NAMES.iter().position(|&n| n == name)
}

/// Every observable at one step. `s2` is the instantaneous largest eigenvalue; averages of
/// the nematic order use the time-averaged tensor.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Sample {
    /// Step number.
    pub step: u64,
    /// Time.
    pub time: f64,
    /// Accumulated strain.
    pub strain: f64,
    /// Values named by [`SCALAR_NAMES`].
    pub scalars: Vec<f64>,
    /// 3x3 tensors named by [`TENSOR_NAMES`], row-major.
    pub tensors: Vec<[f64; 9]>,
}

fn row_major(m: &nalgebra::Matrix3<f64>) -> [f64; 9] {
    let mut out = [0.0; 9];
    for r in 0..3 {
        for c in 0..3 {
            out[3 * r + c] = m[(r, c)];
        }
    }
    out
}

impl Sample {
    /// The sample of `sim`'s current step (its contacts must be recorded).
    pub fn of(sim: &Simulation) -> Result<(Sample, Observation)> {
        let o = sim.observe()?;
        let s = Sample::from_observation(&o, sim.volume_fraction(), sim.domain().lengths()[1]);
        Ok((s, o))
    }

    /// The sample of an observation, with the volume fraction and box height of its state.
    pub fn from_observation(o: &Observation, volume_fraction: f64, box_ly: f64) -> Sample {
        let p = &o.pressure_tensor;
        let c = &o.contacts;
        let e = &o.energies;
        let scalars = vec![
            o.shear_stress(),
            o.pressure(),
            p.first_normal_difference(),
            p.second_normal_difference(),
            -p.kinetic[(0, 1)],
            -p.contact[(0, 1)],
            p.kinetic.trace() / 3.0,
            p.contact.trace() / 3.0,
            o.s2,
            c.coordination,
            c.side_per_particle,
            c.end_per_particle,
            c.side_end_ratio,
            c.sliding_fraction,
            e.translational,
            e.translational_peculiar,
            e.rotational,
            e.elastic_normal,
            e.elastic_tangential,
            volume_fraction,
            box_ly,
        ];
        debug_assert_eq!(scalars.len(), SCALAR_NAMES.len());
        let tensors = vec![
            row_major(&p.total()),
            row_major(&p.kinetic),
            row_major(&p.contact),
            row_major(&o.nematic),
            row_major(&o.fabric),
        ];
        Sample {
            step: o.step,
            time: o.time,
            strain: o.strain,
            scalars,
            tensors,
        }
    }

    /// Value of a named scalar.
    pub fn get(&self, name: &str) -> Option<f64> {
        scalar_index(name).map(|k| self.scalars[k])
    }
}

/// Checks that a state has not blown up: every position and velocity finite, no overlap deeper
/// than `max_overlap` times the smaller diameter of its pair. Names the step and particle.
pub fn check_stability(sim: &Simulation, max_overlap: f64) -> Result<()> {
    // The engine's arrays, read in its order; messages name the user's particles.
    let s = &sim.state;
    let step = sim.step_count();
    for k in 0..s.len() {
        let ok = s.position[k].iter().all(|x| x.is_finite())
            && s.velocity[k].iter().all(|x| x.is_finite())
            && s.angular_momentum[k].iter().all(|x| x.is_finite());
        if !ok {
            return Err(Error::Unstable {
                step,
                reason: format!(
                    "particle {} has a non-finite position, velocity or angular momentum",
                    sim.order[k]
                ),
            });
        }
    }
    if let Ok(contacts) = sim.contacts() {
        let d = |user: u32| s.diameter[sim.engine_index(user)];
        for c in contacts {
            let dmin = d(c.i).min(d(c.j));
            if c.overlap > max_overlap * dmin {
                return Err(Error::Unstable {
                    step,
                    reason: format!(
                        "particles {} and {} overlap by {:.4} (more than {max_overlap} of the smaller diameter {dmin}): lower the shear rate or dt",
                        c.i, c.j, c.overlap
                    ),
                });
            }
        }
    }
    Ok(())
}

/// Where a protocol sends what it produces. Errors are reported as strings and stop the run
/// with [`Error::Output`].
pub trait RunSink {
    /// A new sample (already stored in the protocol's own record).
    fn sample(&mut self, sample: &Sample) -> std::result::Result<(), String>;
    /// A snapshot of the particles is due.
    fn snapshot(&mut self, sim: &Simulation) -> std::result::Result<(), String>;
    /// A compression stage is finished (its relaxed state is `sim`'s).
    fn stage(
        &mut self,
        _sim: &Simulation,
        _stage: &crate::protocol::Stage,
    ) -> std::result::Result<(), String> {
        Ok(())
    }
}

/// A sink that keeps nothing (for tests and dry runs).
#[derive(Debug, Default, Clone, Copy)]
pub struct NullSink;

impl RunSink for NullSink {
    fn sample(&mut self, _: &Sample) -> std::result::Result<(), String> {
        Ok(())
    }
    fn snapshot(&mut self, _: &Simulation) -> std::result::Result<(), String> {
        Ok(())
    }
}

/// Mean and standard error of `x` from `blocks` equal consecutive blocks (the error of a
/// correlated series: the spread of block means over `sqrt(blocks - 1)`). Samples that do not
/// fill the last block are left out of the error but kept in the mean. Fewer than 2 blocks
/// (or fewer samples than blocks) give a NaN error, reported as such.
pub fn block_average(x: &[f64], blocks: usize) -> (f64, f64) {
    let n = x.len();
    if n == 0 {
        return (f64::NAN, f64::NAN);
    }
    let mean = x.iter().sum::<f64>() / n as f64;
    let b = blocks.min(n);
    if b < 2 {
        return (mean, f64::NAN);
    }
    let size = n / b;
    let means: Vec<f64> = (0..b)
        .map(|k| x[k * size..(k + 1) * size].iter().sum::<f64>() / size as f64)
        .collect();
    let m = means.iter().sum::<f64>() / b as f64;
    let var = means.iter().map(|v| (v - m).powi(2)).sum::<f64>() / (b - 1) as f64;
    (mean, (var / b as f64).sqrt())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn block_error_of_white_noise_matches_theory() {
        // Independent samples of variance 1/12 (uniform): error of the mean sqrt(1/12 n).
        use rand::{Rng, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
        let x: Vec<f64> = (0..20_000).map(|_| rng.random::<f64>()).collect();
        let (m, e) = block_average(&x, 20);
        let want = (1.0 / 12.0 / x.len() as f64).sqrt();
        assert!((m - 0.5).abs() < 5.0 * want);
        assert!((e / want - 1.0).abs() < 0.5, "{e} vs {want}");
        assert!(block_average(&x[..1], 10).1.is_nan());
    }

    #[test]
    fn rattlers_are_removed_iteratively() {
        use crate::contact::Contact;
        let c = |i, j| Contact { i, j, ..Contact::default() };
        // A complete graph on 5 particles (4 contacts each) plus a chain 5-6 hanging off 0.
        let mut cs = Vec::new();
        for i in 0..5 {
            for j in i + 1..5 {
                cs.push(c(i, j));
            }
        }
        cs.push(c(0, 5));
        cs.push(c(5, 6));
        let (z, r) = crate::observables::coordination_without_rattlers(&cs, 8, 4);
        assert_eq!(r, 3);
        assert_eq!(z, 4.0);
    }
}
