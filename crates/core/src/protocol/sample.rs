//! One sample of a run: every observable of MODEL.md at one step, as named numbers.

use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};
use crate::observables::Observation;
use crate::simulation::Simulation;

/// Names of [`Sample::scalars`], in order (as written to the `observables` group).
pub const SCALAR_NAMES: [&str; 21] = [
    "shear_stress",
    "pressure",
    "first_normal_stress_difference",
    "second_normal_stress_difference",
    "kinetic_shear_stress",
    "contact_shear_stress",
    "kinetic_pressure",
    "contact_pressure",
    "s2",
    "coordination_number",
    "side_contacts_per_particle",
    "end_contacts_per_particle",
    "side_end_ratio",
    "sliding_fraction",
    "kinetic_energy_translational",
    "kinetic_energy_translational_peculiar",
    "kinetic_energy_rotational",
    "elastic_energy_normal",
    "elastic_energy_tangential",
    "volume_fraction",
    "box_ly",
];

/// Names of [`Sample::tensors`] (3x3, row-major).
pub const TENSOR_NAMES: [&str; 5] = [
    "pressure_tensor",
    "kinetic_pressure_tensor",
    "contact_pressure_tensor",
    "nematic_tensor",
    "fabric_tensor",
];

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
    let s = sim.state();
    let step = sim.step_count();
    for i in 0..s.len() {
        let ok = s.positions()[i].iter().all(|x| x.is_finite())
            && s.velocities()[i].iter().all(|x| x.is_finite())
            && s.angular_momenta()[i].iter().all(|x| x.is_finite());
        if !ok {
            return Err(Error::Unstable {
                step,
                reason: format!(
                    "particle {i} has a non-finite position, velocity or angular momentum"
                ),
            });
        }
    }
    if let Ok(contacts) = sim.contacts() {
        let d = s.diameters();
        for c in contacts {
            let dmin = d[c.i as usize].min(d[c.j as usize]);
            if c.force.overlap > max_overlap * dmin {
                return Err(Error::Unstable {
                    step,
                    reason: format!(
                        "particles {} and {} overlap by {:.4} (more than {max_overlap} of the smaller diameter {dmin}): lower the shear rate or dt",
                        c.i, c.j, c.force.overlap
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
        use crate::contact::{Contact, ContactForce};
        use nalgebra::Vector3;
        let c = |i, j| Contact {
            i,
            j,
            branch: Vector3::zeros(),
            force: ContactForce::default(),
            history: Vector3::zeros(),
            side_i: false,
            side_j: false,
        };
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
