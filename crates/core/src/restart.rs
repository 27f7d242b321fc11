//! Everything a [`Simulation`] needs to continue bit for bit, as plain arrays.
//!
//! A [`SimulationCheckpoint`] holds the raw bits of every quantity that the next steps read:
//! particle state (quaternions as stored, not renormalised), forces and torques of the last
//! evaluation (the next half kick uses them), the box with its offset and strain path, and the
//! Verlet list with its pair histories, reference axes and peculiar displacements (the rebuild
//! criterion decides when positions are re-listed, so it is part of the trajectory). Work
//! buffers and the cell list are rebuilt on demand and are not stored.

use nalgebra::{Quaternion, Vector3};
use serde::{Deserialize, Serialize};

use crate::contact::ContactLaw;
use crate::domain::LeesEdwardsBox;
use crate::error::{Error, Result};
use crate::neighbor::NeighborList;
use crate::params::SimParams;
use crate::simulation::Simulation;
use crate::state::ParticleState;

/// Plain-array image of a [`Simulation`]. Quaternions are `[w, x, y, z]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SimulationCheckpoint {
    /// Parameters of the run.
    pub params: SimParams,
    /// Steps done.
    pub step: u64,
    /// Time.
    pub time: f64,
    /// Accumulated strain `sum gd dt`.
    pub strain: f64,
    /// Box lengths.
    pub lengths: [f64; 3],
    /// Lees-Edwards offset.
    pub offset: f64,
    /// Whole turns of the Lees-Edwards offset (0 in checkpoints of earlier versions).
    #[serde(default)]
    pub offset_turns: i64,
    /// Strain path `sum |gd| dt` of the box.
    pub strain_path: f64,
    /// Box scaling not yet applied.
    pub pending_scale: [f64; 3],
    /// Particle mass.
    pub mass: f64,
    /// Positions.
    pub position: Vec<[f64; 3]>,
    /// Orientations `[w, x, y, z]`, raw.
    pub orientation: Vec<[f64; 4]>,
    /// Velocities.
    pub velocity: Vec<[f64; 3]>,
    /// Space-frame angular momenta.
    pub angular_momentum: Vec<[f64; 3]>,
    /// Angular velocities.
    pub angular_velocity: Vec<[f64; 3]>,
    /// Spine axes.
    pub axis: Vec<[f64; 3]>,
    /// Forces of the last evaluation.
    pub force: Vec<[f64; 3]>,
    /// Torques of the last evaluation.
    pub torque: Vec<[f64; 3]>,
    /// Diameters.
    pub diameter: Vec<f64>,
    /// Spine lengths.
    pub length: Vec<f64>,
    /// `(1/I_par, 1/I_perp)`.
    pub inv_inertia: Vec<[f64; 2]>,
    /// Periodic image counters.
    pub image: Vec<[i32; 3]>,
    /// Verlet list: first member of each pair.
    pub pair_owner: Vec<u32>,
    /// Verlet list: second member of each pair.
    pub pair_partner: Vec<u32>,
    /// Tangential history spring of each pair.
    pub pair_history: Vec<[f64; 3]>,
    /// Peculiar displacement of each particle since the last build.
    pub displacement: Vec<[f64; 3]>,
    /// Axes at the last build.
    pub reference_axis: Vec<[f64; 3]>,
    /// Box strain path at the last build.
    pub reference_strain_path: f64,
    /// Scaling slack since the last build.
    pub slack: f64,
    /// Interaction range of the last build.
    pub range: f64,
    /// Number of builds so far.
    pub builds: u64,
    /// The user's index of each particle of the per-particle arrays, which are in the
    /// engine's order (empty: the identity, as in checkpoints written before the engine had
    /// an order of its own).
    #[serde(default)]
    pub order: Vec<u32>,
}

fn v3(v: &[Vector3<f64>]) -> Vec<[f64; 3]> {
    v.iter().map(|x| [x.x, x.y, x.z]).collect()
}

fn from_v3(v: &[[f64; 3]]) -> Vec<Vector3<f64>> {
    v.iter().map(|&x| Vector3::from(x)).collect()
}

impl Simulation {
    /// The plain-array image of this simulation, from which [`Simulation::restore`] continues
    /// bit for bit.
    pub fn checkpoint(&self) -> SimulationCheckpoint {
        let s = &self.state;
        let nl = &self.neighbors;
        SimulationCheckpoint {
            params: self.params,
            step: self.step,
            time: self.time,
            strain: self.strain,
            lengths: self.domain.lengths,
            offset: self.domain.offset,
            offset_turns: self.domain.turns,
            strain_path: self.domain.strain_path,
            pending_scale: self.pending_scale,
            mass: s.mass,
            position: v3(&s.position),
            orientation: s.orientation.iter().map(|q| [q.w, q.i, q.j, q.k]).collect(),
            velocity: v3(&s.velocity),
            angular_momentum: v3(&s.angular_momentum),
            angular_velocity: v3(&s.angular_velocity),
            axis: v3(&s.axis),
            force: v3(&s.force),
            torque: v3(&s.torque),
            diameter: s.diameter.clone(),
            length: s.length.clone(),
            inv_inertia: s.inv_inertia.clone(),
            image: s.image.clone(),
            pair_owner: nl.owner.clone(),
            pair_partner: nl.partner.clone(),
            pair_history: v3(&nl.history),
            displacement: v3(&nl.displacement),
            reference_axis: v3(&nl.reference_axis),
            reference_strain_path: nl.reference_strain_path,
            slack: nl.slack,
            range: nl.range,
            builds: nl.builds,
            order: self.order.clone(),
        }
    }

    /// Continues from a checkpoint. The arrays are checked for consistent lengths, finite
    /// values and valid pair indices; nothing is recomputed, so the next steps are those the
    /// checkpointed run would have taken.
    pub fn restore(c: SimulationCheckpoint) -> Result<Simulation> {
        c.params.validate()?;
        let n = c.position.len();
        let check = |field: &'static str, len: usize, want: usize| {
            if len == want {
                Ok(())
            } else {
                Err(Error::InvalidArray {
                    field,
                    reason: format!("has {len} entries, expected {want}"),
                })
            }
        };
        if n < 2 {
            return Err(Error::invalid("n", n, "at least 2 particles"));
        }
        check("orientation", c.orientation.len(), n)?;
        check("velocity", c.velocity.len(), n)?;
        check("angular_momentum", c.angular_momentum.len(), n)?;
        check("angular_velocity", c.angular_velocity.len(), n)?;
        check("axis", c.axis.len(), n)?;
        check("force", c.force.len(), n)?;
        check("torque", c.torque.len(), n)?;
        check("diameter", c.diameter.len(), n)?;
        check("length", c.length.len(), n)?;
        check("inv_inertia", c.inv_inertia.len(), n)?;
        check("image", c.image.len(), n)?;
        check("displacement", c.displacement.len(), n)?;
        check("reference_axis", c.reference_axis.len(), n)?;
        let pairs = c.pair_owner.len();
        check("pair_partner", c.pair_partner.len(), pairs)?;
        check("pair_history", c.pair_history.len(), pairs)?;
        let finite3 = crate::state::check_finite3;
        finite3("position", &c.position)?;
        finite3("velocity", &c.velocity)?;
        finite3("angular_momentum", &c.angular_momentum)?;
        finite3("force", &c.force)?;
        finite3("torque", &c.torque)?;
        finite3("pair_history", &c.pair_history)?;
        for (k, (&i, &j)) in c.pair_owner.iter().zip(&c.pair_partner).enumerate() {
            let sorted = k == 0 || (c.pair_owner[k - 1], c.pair_partner[k - 1]) < (i, j);
            if !(i < j && (j as usize) < n && sorted) {
                return Err(Error::InvalidArray {
                    field: "pair_owner",
                    reason: format!("pair {k} = ({i}, {j}) is not a sorted pair i < j < {n}"),
                });
            }
        }
        let order = if c.order.is_empty() {
            (0..n as u32).collect()
        } else {
            check("order", c.order.len(), n)?;
            let mut seen = vec![false; n];
            for (k, &u) in c.order.iter().enumerate() {
                if (u as usize) >= n || std::mem::replace(&mut seen[u as usize], true) {
                    return Err(Error::InvalidArray {
                        field: "order",
                        reason: format!(
                            "entry {k} = {u} is not a distinct particle index below {n} (the order must be a permutation of 0..{n})"
                        ),
                    });
                }
            }
            c.order
        };
        let mut domain = LeesEdwardsBox::new(c.lengths, c.params.shear_rate)?;
        domain.offset = c.offset;
        domain.turns = c.offset_turns;
        domain.strain_path = c.strain_path;
        let state = ParticleState {
            position: from_v3(&c.position),
            orientation: c
                .orientation
                .iter()
                .map(|q| Quaternion::new(q[0], q[1], q[2], q[3]))
                .collect(),
            velocity: from_v3(&c.velocity),
            angular_momentum: from_v3(&c.angular_momentum),
            angular_velocity: from_v3(&c.angular_velocity),
            axis: from_v3(&c.axis),
            force: from_v3(&c.force),
            torque: from_v3(&c.torque),
            diameter: c.diameter,
            length: c.length,
            inv_inertia: c.inv_inertia,
            mass: c.mass,
            image: c.image,
        };
        let mut neighbors = NeighborList::new(c.params.skin);
        neighbors.owner = c.pair_owner;
        neighbors.partner = c.pair_partner;
        neighbors.history = from_v3(&c.pair_history);
        neighbors.displacement = from_v3(&c.displacement);
        neighbors.reference_axis = from_v3(&c.reference_axis);
        neighbors.reference_strain_path = c.reference_strain_path;
        neighbors.slack = c.slack;
        neighbors.range = c.range;
        neighbors.builds = c.builds;
        neighbors.incidence_valid = false;
        Ok(Simulation::from_parts(
            c.params,
            ContactLaw::from(&c.params),
            state,
            domain,
            neighbors,
            (c.step, c.time, c.strain),
            c.pending_scale,
            order,
        ))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::protocol::{PrepareParams, prepare_random};

    fn bits(sim: &Simulation) -> Vec<u64> {
        let c = sim.checkpoint();
        let mut out = vec![c.step, c.time.to_bits(), c.offset.to_bits()];
        for v in [
            &c.position,
            &c.velocity,
            &c.angular_momentum,
            &c.force,
            &c.torque,
        ] {
            out.extend(v.iter().flatten().map(|x| x.to_bits()));
        }
        out.extend(c.orientation.iter().flatten().map(|x| x.to_bits()));
        out.extend(c.pair_history.iter().flatten().map(|x| x.to_bits()));
        out
    }

    #[test]
    fn restored_run_continues_bit_for_bit() {
        let (state, bx) = prepare_random(&PrepareParams {
            n: 150,
            aspect_ratio: 1.0,
            phi: 0.5,
            seed: 3,
            ..Default::default()
        })
        .unwrap();
        let params = SimParams {
            shear_rate: 1e-2,
            ..Default::default()
        };
        let mut a = Simulation::new(state, bx.lengths(), params).unwrap();
        a.add_shear_profile();
        a.run(700).unwrap();
        a.scale_box_axes([1.0, 0.999, 1.0]).unwrap();
        let mut b = Simulation::restore(a.checkpoint()).unwrap();
        assert_eq!(bits(&a), bits(&b));
        a.run(1500).unwrap();
        b.run(1500).unwrap();
        assert!(
            a.neighbors().builds() > 1,
            "the list must rebuild in the test window"
        );
        assert_eq!(bits(&a), bits(&b));
    }

    #[test]
    fn inconsistent_checkpoint_is_refused() {
        let (state, bx) = prepare_random(&PrepareParams {
            n: 40,
            aspect_ratio: 0.5,
            phi: 0.3,
            ..Default::default()
        })
        .unwrap();
        let sim = Simulation::new(state, bx.lengths(), SimParams::default()).unwrap();
        let mut c = sim.checkpoint();
        c.torque.pop();
        let e = Simulation::restore(c).unwrap_err().to_string();
        assert!(e.contains("torque"), "{e}");
        let mut c = sim.checkpoint();
        c.position[3][1] = f64::NAN;
        let e = Simulation::restore(c).unwrap_err().to_string();
        assert!(e.contains("position") && e.contains("entry 3"), "{e}");
    }
}
