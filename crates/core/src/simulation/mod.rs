//! The time loop: particles, box, neighbour list and contact law together.

use nalgebra::Vector3;
use rayon::prelude::*;

use crate::contact::{Contact, ContactLaw};
use crate::domain::LeesEdwardsBox;
use crate::error::{Error, Result};
use crate::geometry::closest_points_segment_segment_lanes;
use crate::simd::SimdPath;
use crate::integrate::{omega_from_angular_momentum, rotate_richardson_batch};
use crate::neighbor::NeighborList;
use crate::observables::{
    Observation, contact_stats, energies, fabric_tensor, nematic_tensor, pressure_tensor, s2_and_director,
};
use crate::params::SimParams;
use crate::protocol::fire::FireAction;
use crate::state::ParticleState;

mod forces;
mod motion;
mod order;

use forces::{PackedGeometry, PairSums, PartnerTerm};

/// Below this many particles every pass runs on the calling thread whatever the rayon pool:
/// waking the workers for the parallel regions of a step (two inside [`Simulation::run`]: the
/// blocks of the force pass, then the pass over the particles) costs more than they save. Both
/// paths give the same bits, so this choice does not affect results.
pub const PARALLEL_MIN_PARTICLES: usize = 4096;

/// A system of spherocylinders advancing in time under Lees-Edwards shear.
///
/// Each [`Simulation::step`] is: advance the Lees-Edwards offset; half kick of `v` and `J`
/// with the forces and torques of the previous step; drift `r += dt v`; rotation of `q` at fixed
/// `J`; wrap into the box; rebuild the Verlet list if some pair may have come into range; new
/// forces and torques (from the half-step velocities); second half kick.
///
/// Results do not depend on the number of rayon threads: the force pass runs in fixed blocks of
/// particles, each summing its own pairs in pair order, and the few pairs between blocks are
/// added afterwards in pair order, the same way on one thread or many (see `forces`).
#[derive(Debug, Clone)]
pub struct Simulation {
    pub(crate) params: SimParams,
    pub(crate) law: ContactLaw,
    pub(crate) state: ParticleState,
    pub(crate) domain: LeesEdwardsBox,
    pub(crate) neighbors: NeighborList,
    pub(crate) step: u64,
    pub(crate) time: f64,
    pub(crate) strain: f64,
    contacts: Vec<Contact>,
    pub(crate) contacts_step: u64,
    /// The partner terms of the cross pairs of the last force pass, by cross slot
    /// (see [`forces`]).
    cross_out: Vec<PartnerTerm>,
    /// Box scaling per axis waiting for the next step's drift.
    pub(crate) pending_scale: [f64; 3],
    /// Factor on every velocity, angular momentum and angular velocity at the end of each step
    /// (1: none), see [`Simulation::set_velocity_damping`].
    velocity_damping: f64,
    /// Positions, axes, sizes and velocities packed for the force passes.
    packed: Vec<PackedGeometry>,
    /// Whether every spine has zero length (AR = 0).
    pub(crate) spheres: bool,
    /// The instruction-set path of the force passes (one this CPU runs).
    simd: SimdPath,
    /// Whether `packed` holds the current state (set by the drift, used once).
    packed_fresh: bool,
    /// The fewest particles for which the drift writes `packed` by streaming stores
    /// ([`forces::STREAM_MIN_PARTICLES`]; the tests lower it).
    stream_from: usize,
    /// The fewest particles for which the drift asks for its arrays' lines ahead
    /// ([`motion::DRIFT_PREFETCH_MIN_PARTICLES`]; the tests lower it).
    prefetch_from: usize,
    /// Whether the force pass leaves out the pairs that cannot touch yet
    /// ([`NeighborList::sleep_budget`]; the tests turn it off to compare).
    sleep: bool,
    /// The drift's probe of the rebuild criterion: the largest squared peculiar displacement
    /// of a spine end since the build, and whether one was not finite.
    rebuild_probe: (f64, bool),
    /// Whether the cross-pair sums of the last force pass (one that did not record) are still
    /// to be added (`state.force` and `state.torque` are stale until then).
    sums_pending: bool,
    /// Whether the second half kick of the last step is still to be made: inside
    /// [`Simulation::run`], it is made by the next step's pass over the particles.
    kick_pending: bool,
    /// The user's index of each particle of `state`, which is in the engine's order
    /// (see [`order`]).
    pub(crate) order: Vec<u32>,
    /// Its inverse: the engine's index of each of the user's particles.
    from_user: Vec<u32>,
    /// Whether `order` is the identity.
    in_user_order: bool,
}

impl Simulation {
    /// A simulation of `state` in a box of `lengths`, with offset 0 and the shear rate of
    /// `params`. Positions are wrapped into the box. Velocities are taken as given; see
    /// [`Simulation::add_shear_profile`].
    pub fn new(state: ParticleState, lengths: [f64; 3], params: SimParams) -> Result<Self> {
        let domain = LeesEdwardsBox::new(lengths, params.shear_rate)?;
        Self::with_box(state, domain, params)
    }

    /// A simulation in a given box (its offset kept; its shear rate set from `params`).
    pub fn with_box(
        mut state: ParticleState,
        mut domain: LeesEdwardsBox,
        params: SimParams,
    ) -> Result<Self> {
        params.validate()?;
        if (state.mass - params.mass).abs() > 0.0 {
            return Err(Error::invalid(
                "mass",
                state.mass,
                format!(
                    "the state's particle mass must equal params.mass = {}",
                    params.mass
                ),
            ));
        }
        domain.set_shear_rate(params.shear_rate);
        let range = NeighborList::interaction_range(&state, params.skin);
        let lengths = domain.lengths();
        if lengths.iter().any(|&l| range >= 0.5 * l) {
            return Err(Error::BoxTooSmall { range, lengths });
        }
        for i in 0..state.len() {
            let (r, v) = (&mut state.position[i], &mut state.velocity[i]);
            domain.wrap(r, v);
        }
        let state_is_spheres = state.length.iter().all(|&l| l == 0.0);
        let n = state.len();
        let mut sim = Simulation {
            law: ContactLaw::from(&params),
            params,
            state,
            domain,
            neighbors: NeighborList::new(params.skin),
            step: 0,
            time: 0.0,
            strain: 0.0,
            contacts: Vec::new(),
            contacts_step: 0,
            cross_out: Vec::new(),
            pending_scale: [1.0; 3],
            velocity_damping: 1.0,
            packed: Vec::new(),
            spheres: state_is_spheres,
            simd: SimdPath::default_for(state_is_spheres),
            packed_fresh: false,
            stream_from: forces::STREAM_MIN_PARTICLES,
            prefetch_from: motion::DRIFT_PREFETCH_MIN_PARTICLES,
            sleep: true,
            rebuild_probe: (0.0, false),
            sums_pending: false,
            kick_pending: false,
            order: (0..n as u32).collect(),
            from_user: (0..n as u32).collect(),
            in_user_order: true,
        };
        sim.sort_particles();
        sim.neighbors.build_with(&sim.state, &sim.domain, sim.simd);
        sim.refresh_forces();
        Ok(sim)
    }

    /// A simulation assembled from restored parts (see [`crate::restart`]); work buffers start
    /// empty and the recorded contacts are invalid until the next recording step.
    pub(crate) fn from_parts(
        params: SimParams,
        law: ContactLaw,
        state: ParticleState,
        domain: LeesEdwardsBox,
        neighbors: NeighborList,
        (step, time, strain): (u64, f64, f64),
        pending_scale: [f64; 3],
        order: Vec<u32>,
    ) -> Simulation {
        let spheres = state.length.iter().all(|&l| l == 0.0);
        let in_user_order = order::is_identity(&order);
        let from_user = order::inverse(&order);
        Simulation {
            params,
            law,
            state,
            domain,
            neighbors,
            step,
            time,
            strain,
            contacts: Vec::new(),
            contacts_step: u64::MAX,
            cross_out: Vec::new(),
            pending_scale,
            velocity_damping: 1.0,
            packed: Vec::new(),
            spheres,
            simd: SimdPath::default_for(spheres),
            packed_fresh: false,
            stream_from: forces::STREAM_MIN_PARTICLES,
            prefetch_from: motion::DRIFT_PREFETCH_MIN_PARTICLES,
            sleep: true,
            rebuild_probe: (0.0, false),
            sums_pending: false,
            kick_pending: false,
            order,
            from_user,
            in_user_order,
        }
    }

    /// Adds the linear profile `v_x += gd (y - Ly/2)` to every velocity (start of a shear run)
    /// and re-evaluates the forces for the new velocities.
    pub fn add_shear_profile(&mut self) {
        for i in 0..self.state.len() {
            self.state.velocity[i].x += self.domain.streaming_velocity(self.state.position[i].y);
        }
        self.refresh_forces();
    }

    /// Evaluates forces, torques and contacts of the current state without loading the
    /// tangential springs (as LAMMPS does at setup): the law runs with a zero time step, so each
    /// spring is only turned into the current tangent plane and held to the Coulomb limit.
    fn refresh_forces(&mut self) {
        let law = self.law;
        self.law.dt = 0.0;
        self.compute_forces(true);
        self.law = law;
        self.contacts_step = self.step;
    }

    /// Advances one time step.
    pub fn step(&mut self) -> Result<()> {
        self.advance(false, false)
    }

    /// Advances one step and keeps the list of contacts of its force evaluation, for
    /// [`Simulation::contacts`] and [`Simulation::observe`].
    pub fn step_recording(&mut self) -> Result<()> {
        self.advance(true, false)
    }

    /// Advances `steps` steps, recording the contacts of the last one.
    ///
    /// Each step but the last leaves its second half kick (and its force pass's cross-pair
    /// sums) to the next step's pass over the particles, which makes them first, with the same
    /// arithmetic: one pass over the particles per step instead of two, and two parallel
    /// regions per step (the force blocks, the pass over the particles). Nothing outside this
    /// loop sees the deferred state.
    pub fn run(&mut self, steps: u64) -> Result<()> {
        self.run_steps(steps, true, None)
    }

    /// [`Simulation::run`] of `factors.len()` steps, step `k` scaling the box by `factors[k]`
    /// (as [`Simulation::scale_box`] before each [`Simulation::step`]: the same trajectory,
    /// with the deferred kicks of `run`).
    pub fn run_scaling(&mut self, factors: &[f64]) -> Result<()> {
        self.run_steps(factors.len() as u64, true, Some(factors))
    }

    /// [`Simulation::run`], recording the contacts of the last step only if `record_last`
    /// (a recording step's force pass runs on this thread: the protocols record only the
    /// steps they sample), step `k` scaling the box by `factors[k]` if given.
    pub(crate) fn run_steps(&mut self, steps: u64, record_last: bool, factors: Option<&[f64]>) -> Result<()> {
        for k in 0..steps {
            let last = k + 1 == steps;
            let scaled = factors.map_or(Ok(()), |f| self.scale_box(f[k as usize]));
            if let Err(e) = scaled.and_then(|_| self.advance(last && record_last, !last)) {
                self.settle();
                return Err(e);
            }
        }
        Ok(())
    }

    /// One step, its second half kick deferred if `defer_kick`. Called from outside the rayon
    /// pool with a parallel step ahead, the step runs on a worker: its parallel regions then
    /// start from within the pool, which wakes far less than one injection per region from the
    /// outside.
    fn advance(&mut self, record: bool, defer_kick: bool) -> Result<()> {
        if self.parallel() && rayon::current_thread_index().is_none() {
            rayon::scope(|_| self.advance_here(record, defer_kick))
        } else {
            self.advance_here(record, defer_kick)
        }
    }

    /// Makes what a step deferred (sums, second half kick), so that the state is that of the
    /// end of the last step.
    fn settle(&mut self) {
        debug_assert!(self.kick_pending || !self.sums_pending);
        if self.kick_pending {
            let dt = self.params.dt;
            self.kick(dt);
        }
    }

    fn advance_here(&mut self, record: bool, defer_kick: bool) -> Result<()> {
        let dt = self.params.dt;
        self.domain.advance(dt);
        // A pending box scaling is made in the drift's pass, right after each particle's wrap.
        self.kick_drift(dt);
        let (max_e2, bad) = self.rebuild_probe;
        let rebuild = self.neighbors.rebuild_needed(max_e2, &self.domain);
        if bad {
            // The step stops here: the packed copy is not this state's to use later.
            self.packed_fresh = false;
            return Err(Error::Unstable {
                step: self.step + 1,
                reason: "a position or orientation is not finite".into(),
            });
        }
        if rebuild {
            self.sort_particles();
            self.neighbors.build_with(&self.state, &self.domain, self.simd);
        }
        self.compute_forces(record);
        if defer_kick {
            self.kick_pending = true;
        } else {
            self.kick(dt);
        }
        self.step += 1;
        self.time += dt;
        self.strain += self.domain.shear_rate() * dt;
        if record {
            self.contacts_step = self.step;
        }
        Ok(())
    }

    /// Contacts of the last recorded force evaluation ([`Simulation::step_recording`]).
    pub fn contacts(&self) -> Result<&[Contact]> {
        if self.contacts_step == self.step {
            Ok(&self.contacts)
        } else {
            Err(Error::NotRecorded { step: self.step })
        }
    }

    /// The contacts of the current state: those recorded by its step if it was recorded (as
    /// every step with a sample or a snapshot of a protocol is), otherwise those of a fresh
    /// evaluation of the current positions and velocities with the springs as stored, not
    /// advanced (a state read back from a device, say), which leaves this simulation as it is.
    pub fn current_contacts(&self) -> std::borrow::Cow<'_, [Contact]> {
        match self.contacts() {
            Ok(c) => std::borrow::Cow::Borrowed(c),
            Err(_) => {
                let mut fresh = self.clone();
                fresh.refresh_forces();
                std::borrow::Cow::Owned(fresh.contacts)
            }
        }
    }

    /// Every single-state observable of the current step. Needs the contacts of this step:
    /// advance with [`Simulation::step_recording`] (or [`Simulation::run`]) first.
    pub fn observe(&self) -> Result<Observation> {
        let contacts = self.contacts()?;
        let nematic = nematic_tensor(&self.state.axis);
        let (s2, director) = s2_and_director(&nematic);
        Ok(Observation {
            step: self.step,
            time: self.time,
            strain: self.strain,
            pressure_tensor: pressure_tensor(&self.state, &self.domain, contacts),
            nematic,
            s2,
            director,
            contacts: contact_stats(contacts, self.state.len()),
            fabric: fabric_tensor(contacts),
            energies: energies(&self.state, &self.domain, contacts, &self.params),
        })
    }

    /// Multiplies every velocity and angular momentum by `factor` (for preparation protocols;
    /// a shear run has no such damping).
    pub fn damp_velocities(&mut self, factor: f64) {
        let s = &mut self.state;
        for i in 0..s.len() {
            s.velocity[i] *= factor;
            s.angular_momentum[i] *= factor;
            s.angular_velocity[i] *= factor;
        }
    }

    /// From now on, every step ends by multiplying each velocity, angular momentum and angular
    /// velocity by `factor`, in `[0, 1]` (1: no damping, the default; a shear run has none): the
    /// same arithmetic as [`Simulation::damp_velocities`] after each step, made in the step's
    /// own passes over the particles (damped preparation and relaxation protocols). Not part of
    /// a checkpoint: a protocol sets it for the steps it damps and sets it back after them.
    pub fn set_velocity_damping(&mut self, factor: f64) -> Result<()> {
        if !(factor.is_finite() && (0.0..=1.0).contains(&factor)) {
            return Err(Error::invalid(
                "velocity_damping",
                factor,
                "a factor in [0, 1] (1: no damping)",
            ));
        }
        self.velocity_damping = factor;
        Ok(())
    }

    /// The factor of [`Simulation::set_velocity_damping`] (1: none).
    pub fn velocity_damping(&self) -> f64 {
        self.velocity_damping
    }

    /// Sets the time step from now on, checked as `dt` of [`SimParams`] is (the adaptive step
    /// of a relaxation protocol; a shear run keeps the configured one). The contact law takes
    /// it too, as it does from the parameters on a restart.
    pub fn set_time_step(&mut self, dt: f64) -> Result<()> {
        let p = SimParams { dt, ..self.params };
        p.validate()?;
        self.params = p;
        self.law = ContactLaw::from(&p);
        Ok(())
    }

    /// Kinetic energy per particle, translational and rotational, in `k_n D_s^2`: the sum over
    /// the particles in the engine's order (the user's would give other last bits).
    pub fn kinetic_energy_per_particle(&self) -> f64 {
        let s = &self.state;
        let m = s.mass();
        let mut e = 0.0;
        for i in 0..s.len() {
            e += 0.5 * m * s.velocities()[i].norm_squared()
                + 0.5 * s.angular_momenta()[i].dot(&s.angular_velocities()[i]);
        }
        e / s.len() as f64
    }

    /// The power of the current forces on the current velocities, `sum_i F_i . v_i`
    /// ([`crate::protocol::fire::power`]).
    pub fn power(&self) -> f64 {
        crate::protocol::fire::power(&self.state.force, &self.state.velocity)
    }

    /// FIRE's steering ([`crate::protocol::fire`]): the velocities mixed towards the forces
    /// over the whole system, or stopped, as `translation` says
    /// ([`crate::protocol::fire::mix_towards`]); each particle's angular momentum mixed towards
    /// its torque with weight `alpha_rotation`, or stopped where the torque opposes the
    /// rotation ([`crate::protocol::fire::mix_each_towards`]); then the angular velocities from
    /// the new angular momenta.
    pub fn steer(&mut self, translation: FireAction, alpha_rotation: f64) {
        use crate::protocol::fire::{mix_each_towards, mix_towards};
        let s = &mut self.state;
        match translation {
            FireAction::Mix(alpha) => mix_towards(&mut s.velocity, &s.force, alpha),
            FireAction::Stop => s.velocity.iter_mut().for_each(|v| *v = Vector3::zeros()),
        }
        mix_each_towards(&mut s.angular_momentum, &s.torque, &s.angular_velocity, alpha_rotation);
        for i in 0..s.len() {
            s.angular_velocity[i] =
                omega_from_angular_momentum(&s.angular_momentum[i], &s.axis[i], s.inv_inertia[i]);
        }
    }

    /// Scales the box and every position by `factor` (affine compression for `factor < 1`)
    /// during the next step, right after the drift, so that its forces see the scaled box.
    pub fn scale_box(&mut self, factor: f64) -> Result<()> {
        self.scale_box_axes([factor; 3])
    }

    /// Scales each box length and position coordinate by its own factor (x, y, z) during the
    /// next step, right after the drift. The Lees-Edwards offset scales with x; velocities are
    /// kept. Factors of successive calls before a step multiply.
    pub fn scale_box_axes(&mut self, factors: [f64; 3]) -> Result<()> {
        let mut total = self.pending_scale;
        for d in 0..3 {
            let f = factors[d];
            if !(f.is_finite() && f > 0.0) {
                return Err(Error::invalid("factor", f, "a finite number > 0"));
            }
            total[d] *= f;
        }
        let range = self.neighbors.range();
        let old = self.domain.lengths();
        let lengths = [0, 1, 2].map(|d| old[d] * total[d]);
        if lengths.iter().any(|&l| !(l.is_finite() && range < 0.5 * l)) {
            return Err(Error::BoxTooSmall { range, lengths });
        }
        self.pending_scale = total;
        Ok(())
    }

    /// The box and the scaling of the positions that the next drift makes of the pending
    /// scale factors, or `None` when there are none.
    fn take_scale(&mut self) -> Option<motion::BoxScaling> {
        let factors = std::mem::replace(&mut self.pending_scale, [1.0; 3]);
        if factors == [1.0; 3] {
            return None;
        }
        let mut scaled = self.domain;
        scaled.scale_axes(factors);
        Some(motion::BoxScaling {
            factors: Vector3::from(factors),
            bx: scaled,
        })
    }

    /// What follows the positions' scaling by `factors` in the drift: the box takes the scaled
    /// lengths, and the list a slack for the pairs the scaling brought closer. A pair that can
    /// touch was at most range / f_min apart before: it came closer by at most
    /// (1/f_min - 1) range. Expansion brings no pair closer. The particles' peculiar
    /// displacements are not moved: the rebuild probe stands.
    fn finish_scale(&mut self, scaling: &motion::BoxScaling) {
        self.domain = scaling.bx;
        let f_min = scaling.factors.iter().copied().fold(f64::INFINITY, f64::min);
        let range = NeighborList::interaction_range(&self.state, self.params.skin);
        self.neighbors
            .add_slack((1.0 / f_min - 1.0).max(0.0) * range);
    }

    /// Sets the shear rate from now on (velocities are left as they are).
    pub fn set_shear_rate(&mut self, shear_rate: f64) -> Result<()> {
        let p = SimParams {
            shear_rate,
            ..self.params
        };
        p.validate()?;
        self.params = p;
        self.domain.set_shear_rate(shear_rate);
        Ok(())
    }

    /// The instruction-set path of the force passes ([`crate::simd`]).
    pub fn simd_path(&self) -> SimdPath {
        self.simd
    }

    /// Runs the force passes on `path` from now on (every path gives the same bits), or an
    /// error naming the paths this CPU runs.
    pub fn set_simd_path(&mut self, path: SimdPath) -> Result<()> {
        if !path.is_available() {
            return Err(Error::invalid(
                "simd_path",
                path.name(),
                format!(
                    "a path this CPU runs: {}",
                    SimdPath::available()
                        .iter()
                        .map(|p| p.name())
                        .collect::<Vec<_>>()
                        .join(", ")
                ),
            ));
        }
        self.simd = path;
        Ok(())
    }

    /// Parameters.
    pub fn params(&self) -> &SimParams {
        &self.params
    }
    /// Contact-law constants.
    pub fn law(&self) -> &ContactLaw {
        &self.law
    }
    /// Particles, in the user's order (the order of the state the simulation was made from).
    /// The engine keeps its own order (see [`Simulation::particle_order`]), so this is a copy
    /// made per call unless the two orders agree.
    pub fn state(&self) -> std::borrow::Cow<'_, ParticleState> {
        self.user_state()
    }
    /// Box.
    pub fn domain(&self) -> &LeesEdwardsBox {
        &self.domain
    }
    /// Verlet list; its pairs are in the engine's order of the particles
    /// ([`Simulation::particle_order`] maps them to the user's).
    pub fn neighbors(&self) -> &NeighborList {
        &self.neighbors
    }
    /// Steps done.
    pub fn step_count(&self) -> u64 {
        self.step
    }
    /// Time, in `sqrt(m/k_n)`.
    pub fn time(&self) -> f64 {
        self.time
    }
    /// Accumulated shear strain `sum gd dt`.
    pub fn strain(&self) -> f64 {
        self.strain
    }
    /// Volume fraction `sum v_i / V`.
    pub fn volume_fraction(&self) -> f64 {
        self.state.particle_volume() / self.domain.volume()
    }

    /// Bytes held by the state, the neighbour list and the work buffers: the sum of
    /// [`Simulation::memory_parts`].
    pub fn memory_bytes(&self) -> usize {
        self.memory_parts().iter().map(|&(_, b)| b).sum()
    }

    /// [`Simulation::memory_bytes`] by part, in bytes (allocated capacity): the particle
    /// state, the packed copy of the force passes, the neighbour list's pairs (indices,
    /// histories, touched flags), its per-particle rebuild reference, its block and cross
    /// bookkeeping, the cross terms, the contact record of the last recorded step, the
    /// engine's order, and the force pass's scratch (per thread: one block's, once per thread
    /// of the pool).
    pub fn memory_parts(&self) -> [(&'static str, usize); 9] {
        use std::mem::size_of;
        let s = &self.state;
        let v3 = size_of::<Vector3<f64>>();
        let per = 7 * v3 + size_of::<nalgebra::Quaternion<f64>>() + 2 * 8 + 16;
        let [pairs, reference, bookkeeping] = self.neighbors.memory_parts();
        [
            ("state", s.len() * per),
            ("packed", self.packed.capacity() * size_of::<PackedGeometry>()),
            ("list pairs", pairs),
            ("list reference", reference),
            ("list bookkeeping", bookkeeping),
            ("cross terms", self.cross_out.capacity() * size_of::<PartnerTerm>()),
            ("contacts", self.contacts.capacity() * size_of::<Contact>()),
            ("order", (self.order.capacity() + self.from_user.capacity()) * size_of::<u32>()),
            (
                "scratch",
                forces::scratch_bytes(&self.neighbors) * rayon::current_num_threads(),
            ),
        ]
    }
}
