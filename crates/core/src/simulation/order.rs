//! The engine's order of the particles, and the user's.
//!
//! A simulation keeps its particles along a space-filling curve: the Morton order of the cells
//! of the neighbour grid ([`crate::neighbor::morton_order`]), sorted again at every rebuild of
//! the Verlet list. Then the partners of a particle's pairs lie close to it in memory and the
//! pair passes read them from cache, whatever order the particles came in (a random insertion
//! puts neighbours anywhere in the arrays). The order is a function of the positions at the
//! rebuild, so it does not depend on the thread count.
//!
//! Every boundary keeps the user's order, the order the state was given in: the state that
//! [`Simulation::state`] returns, the particle indices of the recorded contacts, hence files,
//! arrays and observables per particle. Only the engine's own arrays are in its order:
//! [`Simulation::neighbors`] and a [`crate::SimulationCheckpoint`], which stores them as they
//! are together with the user's index of each entry (its `order`), so that a restored run
//! goes on in the same engine order, bit for bit.

use std::borrow::Cow;

use super::Simulation;
use crate::neighbor::{NeighborList, morton_order};
use crate::state::ParticleState;

impl Simulation {
    /// The user's index of each entry of the engine's arrays (the list's pairs, a
    /// checkpoint's per-particle arrays).
    pub fn particle_order(&self) -> &[u32] {
        &self.order
    }

    /// The engine's index of the user's particle `user`.
    pub(crate) fn engine_index(&self, user: u32) -> usize {
        self.from_user[user as usize] as usize
    }

    /// Number of particles.
    pub fn particle_count(&self) -> usize {
        self.state.len()
    }

    /// Sorts the particles along the Morton curve of their current positions, on cells as
    /// wide as the interaction range.
    pub(super) fn sort_particles(&mut self) {
        let width = NeighborList::interaction_range(&self.state, self.params.skin);
        let from = morton_order(&self.state.position, &self.domain, width);
        if !is_identity(&from) {
            self.reorder(&from);
        }
    }

    /// Puts the particle now at `from[k]` at entry `k` of the engine's arrays (a permutation):
    /// the state, the user's indices and the list's pairs with their histories. The packed copy
    /// is then stale.
    pub(crate) fn reorder(&mut self, from: &[u32]) {
        // The pending sums read the list's incidence as it stands.
        debug_assert!(!self.sums_pending && !self.kick_pending);
        self.state = self.state.permuted(from);
        self.order = from.iter().map(|&i| self.order[i as usize]).collect();
        self.from_user = inverse(&self.order);
        self.in_user_order = is_identity(&self.order);
        self.neighbors.renumber(&inverse(from));
        self.packed_fresh = false;
    }

    /// The state in the user's order.
    pub(super) fn user_state(&self) -> Cow<'_, ParticleState> {
        if self.in_user_order {
            Cow::Borrowed(&self.state)
        } else {
            Cow::Owned(self.state.permuted(&self.from_user))
        }
    }

    /// Gives the recorded contacts the user's particle indices, each seen from its lower
    /// index (`i < j`, [`crate::contact::Contact::swapped`] where the engine's order had them
    /// the other way), sorted by `(i, j)` as a list built in the user's order would be.
    pub(super) fn contacts_to_user_order(&mut self) {
        if self.in_user_order {
            return;
        }
        for c in &mut self.contacts {
            c.i = self.order[c.i as usize];
            c.j = self.order[c.j as usize];
            if c.i > c.j {
                *c = c.swapped();
            }
        }
        self.contacts.sort_unstable_by_key(|c| (c.i, c.j));
    }
}

/// Whether `order` is `0, 1, 2, ...`.
pub(super) fn is_identity(order: &[u32]) -> bool {
    order.iter().enumerate().all(|(k, &i)| i as usize == k)
}

/// The inverse permutation: `inverse(p)[p[k]] = k`.
pub(super) fn inverse(p: &[u32]) -> Vec<u32> {
    let mut inv = vec![0u32; p.len()];
    for (k, &i) in p.iter().enumerate() {
        inv[i as usize] = k as u32;
    }
    inv
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::contact::Contact;
    use crate::params::SimParams;
    use crate::protocol::{PrepareParams, prepare_random};
    use rand::SeedableRng;
    use rand::seq::SliceRandom;

    /// A frictional sheared system with loaded springs.
    fn sheared() -> Simulation {
        let (state, bx) = prepare_random(&PrepareParams {
            n: 300,
            aspect_ratio: 1.0,
            phi: 0.56,
            seed: 5,
            ..Default::default()
        })
        .unwrap();
        let params = SimParams {
            mu: 1.0,
            shear_rate: 1e-2,
            ..Default::default()
        };
        let mut sim = Simulation::new(state, bx.lengths(), params).unwrap();
        sim.add_shear_profile();
        sim.run(400).unwrap();
        sim
    }

    /// The listed pairs in the user's indices, each with its spring seen from the lower index.
    fn user_pairs(sim: &Simulation) -> Vec<(u32, u32, [u64; 3])> {
        let o = sim.particle_order();
        let nl = sim.neighbors();
        let mut v: Vec<_> = nl
            .pairs()
            .zip(&nl.history)
            .map(|((i, j), h)| {
                let (a, b) = (o[i as usize], o[j as usize]);
                let h = if a < b { *h } else { -h };
                (a.min(b), a.max(b), [h.x, h.y, h.z].map(f64::to_bits))
            })
            .collect();
        v.sort_unstable();
        v
    }

    #[test]
    fn the_engine_order_is_hidden_at_the_boundary() {
        let (state, bx) = prepare_random(&PrepareParams {
            n: 400,
            aspect_ratio: 0.5,
            phi: 0.66,
            seed: 2,
            ..Default::default()
        })
        .unwrap();
        let sim = Simulation::new(state.clone(), bx.lengths(), SimParams::default()).unwrap();
        // The engine sorted its particles (a random insertion is far from Morton order) ...
        assert!(!is_identity(sim.particle_order()));
        let mut seen = sim.particle_order().to_vec();
        seen.sort_unstable();
        assert!(is_identity(&seen), "the order is a permutation");
        // ... and the user sees the state as given, entry for entry.
        let got = sim.state();
        assert_eq!(got.positions(), state.positions());
        assert_eq!(got.orientations(), state.orientations());
        assert_eq!(got.diameters(), state.diameters());
        // Contacts name the user's particles: each branch vector is the minimum image of the
        // user's positions of its two particles.
        let contacts = sim.contacts().unwrap();
        assert!(!contacts.is_empty());
        assert!(contacts.windows(2).all(|w| (w[0].i, w[0].j) < (w[1].i, w[1].j)));
        assert!(contacts.iter().all(|c| c.i < c.j));
        for c in contacts {
            let (d, _) = sim
                .domain()
                .minimum_image(&(got.positions()[c.i as usize] - got.positions()[c.j as usize]));
            assert!((d - c.branch).norm() <= 1e-12, "contact ({}, {})", c.i, c.j);
        }
    }

    #[test]
    fn a_renumbered_simulation_follows_the_same_trajectory() {
        let mut a = sheared();
        let mut b = a.clone();
        let mut from: Vec<u32> = (0..a.particle_count() as u32).collect();
        from.shuffle(&mut rand_chacha::ChaCha8Rng::seed_from_u64(9));
        b.reorder(&from);
        // The same particles and pairs, springs included (negated where the roles swapped).
        assert_eq!(*a.state(), *b.state());
        assert_eq!(user_pairs(&a), user_pairs(&b));
        let springs = a.neighbors().history.iter().filter(|h| h.norm() > 0.0).count();
        assert!(springs > 100, "{springs} loaded springs");
        // One step: the same forces up to the order of the sums.
        a.step_recording().unwrap();
        b.step_recording().unwrap();
        let (sa, sb) = (a.state(), b.state());
        let scale = sa.forces().iter().map(|f| f.norm()).fold(0.0, f64::max);
        for i in 0..sa.len() {
            assert!((sa.forces()[i] - sb.forces()[i]).norm() <= 1e-12 * scale, "force {i}");
            assert!((sa.torques()[i] - sb.torques()[i]).norm() <= 1e-12 * scale, "torque {i}");
        }
        let key = |s: &Simulation| {
            let mut v: Vec<(u32, u32)> =
                s.contacts().unwrap().iter().map(|c| (c.i.min(c.j), c.i.max(c.j))).collect();
            v.sort_unstable();
            v
        };
        assert_eq!(key(&a), key(&b));
        // Through list rebuilds (each sorts again): the trajectories stay together to rounding.
        let builds = a.neighbors().builds();
        a.run(600).unwrap();
        b.run(600).unwrap();
        assert!(a.neighbors().builds() > builds, "a rebuild in the window");
        let (sa, sb) = (a.state(), b.state());
        for i in 0..sa.len() {
            let (d, _) = a.domain().minimum_image(&(sa.positions()[i] - sb.positions()[i]));
            assert!(d.norm() <= 1e-9, "particle {i} drifted apart by {}", d.norm());
        }
    }

    #[test]
    fn stability_errors_name_the_users_particles() {
        use crate::protocol::sample::check_stability;
        let mut sim = sheared();
        assert!(!is_identity(sim.particle_order()));
        sim.step_recording().unwrap();
        // The deepest overlap relative to the smaller diameter (from the user's state): its
        // particles' user indices are those of the message.
        let d = sim.state().diameters().to_vec();
        let depth = |c: &Contact| c.overlap / d[c.i as usize].min(d[c.j as usize]);
        let contacts = sim.contacts().unwrap();
        let c = contacts.iter().max_by(|a, b| depth(a).total_cmp(&depth(b))).unwrap().clone();
        let deep = 0.999 * depth(&c);
        assert_eq!(contacts.iter().filter(|x| depth(x) > deep).count(), 1, "one deepest contact");
        let e = check_stability(&sim, deep).unwrap_err().to_string();
        assert!(e.contains(&format!("particles {} and {}", c.i, c.j)), "{e}");
        // A non-finite velocity of the user's particle 17.
        let k = sim.engine_index(17);
        assert_ne!(k, 17, "the engine holds particle 17 elsewhere");
        sim.state.velocity[k].y = f64::NAN;
        let e = check_stability(&sim, 0.5).unwrap_err().to_string();
        assert!(e.contains("particle 17 "), "{e}");
    }

    #[test]
    fn a_checkpoint_with_a_broken_order_is_refused() {
        let sim = sheared();
        let mut c = sim.checkpoint();
        assert_eq!(c.order, sim.particle_order());
        c.order[1] = c.order[0];
        let e = Simulation::restore(c.clone()).unwrap_err().to_string();
        assert!(e.contains("order") && e.contains("permutation"), "{e}");
        c.order.pop();
        let e = Simulation::restore(c).unwrap_err().to_string();
        assert!(e.contains("order"), "{e}");
    }
}
