//! The force passes: the packed geometry, the closest points of every listed pair, the contact
//! law and the per-particle sums, serial or on the rayon pool (the same bits either way).

use super::*;

/// What the force passes need of one particle: the geometry pass reads the first cache line,
/// the contact law both.
#[derive(Debug, Clone, Copy, Default)]
#[repr(C, align(64))]
pub(super) struct PackedGeometry {
    position: Vector3<f64>,
    axis: Vector3<f64>,
    half_length: f64,
    radius: f64,
    velocity: Vector3<f64>,
    angular_velocity: Vector3<f64>,
}

/// Result of the parallel force pass for one touching pair, summed per particle afterwards.
#[derive(Debug, Clone, Copy, Default)]
pub(super) struct PairOutput {
    force: Vector3<f64>,
    torque_i: Vector3<f64>,
    torque_j: Vector3<f64>,
}

impl Simulation {
    /// Whether this step's passes run on the rayon pool.
    #[inline]
    pub(super) fn parallel(&self) -> bool {
        self.state.len() >= PARALLEL_MIN_PARTICLES && rayon::current_num_threads() > 1
    }

    pub(super) fn compute_forces(&mut self, record: bool) {
        self.pack_geometry();
        if record || !self.parallel() {
            self.forces_serial(record);
        } else {
            self.forces_parallel();
        }
    }

    /// Refreshes the packed per-particle data from the state.
    fn pack_geometry(&mut self) {
        let s = &self.state;
        self.packed.resize(s.len(), PackedGeometry::default());
        let shape = s
            .position
            .iter()
            .zip(&s.axis)
            .zip(s.length.iter().zip(&s.diameter));
        let motion = s.velocity.iter().zip(&s.angular_velocity);
        for (g, (((r, u), (l, d)), (v, w))) in self.packed.iter_mut().zip(shape.zip(motion)) {
            *g = PackedGeometry {
                position: *r,
                axis: *u,
                half_length: 0.5 * l,
                radius: 0.5 * d,
                velocity: *v,
                angular_velocity: *w,
            };
        }
    }

    /// Kinematics of listed pair `(i, j)` relative to i, through the minimum image.
    #[inline(always)]
    fn pair_kinematics(
        bx: &LeesEdwardsBox,
        gi: &PackedGeometry,
        gj: &PackedGeometry,
    ) -> PairKinematics {
        let (branch, image) = bx.minimum_image(&(gi.position - gj.position));
        PairKinematics {
            branch,
            dv: gi.velocity - gj.velocity - bx.image_velocity(image),
            u_i: gi.axis,
            u_j: gj.axis,
            h_i: gi.half_length,
            h_j: gj.half_length,
            rad_i: gi.radius,
            rad_j: gj.radius,
            w_i: gi.angular_velocity,
            w_j: gj.angular_velocity,
        }
    }

    fn forces_serial(&mut self, record: bool) {
        if self.spheres {
            self.forces_serial_for::<true>(record)
        } else {
            self.forces_serial_for::<false>(record)
        }
    }

    /// The geometry of every pair of a slice of the list: writes the indices (within the slice)
    /// of the touching pairs to `touching` and, unless spheres, their spine parameters to
    /// `params`; clears the history of the others. Returns how many touch. Spherocylinders get
    /// the closest points of four pairs at a time, in lanes (about 15% faster at AR = 1 than one
    /// pair at a time; eight lanes were slower); spheres skip them.
    #[inline(always)]
    fn geometry_pass<const SPHERES: bool>(
        bx: &LeesEdwardsBox,
        packed: &[PackedGeometry],
        owner: &[u32],
        partner: &[u32],
        history: &mut [Vector3<f64>],
        touching: &mut [u32],
        params: &mut [(f64, f64)],
    ) -> usize {
        const GL: usize = 4;
        let mut count = 0;
        let n = owner.len();
        let mut start = 0;
        while start < n {
            let m = GL.min(n - start);
            let mut d = [[0.0; GL]; 3];
            let mut u1 = [[0.0; GL]; 3];
            let mut u2 = [[0.0; GL]; 3];
            let (mut h1, mut h2, mut reach) = ([0.0; GL], [0.0; GL], [0.0; GL]);
            for l in 0..m {
                let (gi, gj) = (
                    &packed[owner[start + l] as usize],
                    &packed[partner[start + l] as usize],
                );
                let (branch, _) = bx.minimum_image(&(gi.position - gj.position));
                for c in 0..3 {
                    d[c][l] = branch[c];
                    u1[c][l] = gi.axis[c];
                    u2[c][l] = gj.axis[c];
                }
                (h1[l], h2[l]) = (gi.half_length, gj.half_length);
                reach[l] = gi.radius + gj.radius;
            }
            let (sp, tp) = if SPHERES {
                ([0.0; GL], [0.0; GL])
            } else {
                closest_points_segment_segment_lanes::<GL>(&d, &u1, &h1, &u2, &h2)
            };
            for l in 0..m {
                let k = start + l;
                let sep = Vector3::new(d[0][l], d[1][l], d[2][l])
                    + Vector3::new(u1[0][l], u1[1][l], u1[2][l]) * sp[l]
                    - Vector3::new(u2[0][l], u2[1][l], u2[2][l]) * tp[l];
                let touch = sep.norm_squared() < reach[l] * reach[l];
                touching[count] = k as u32;
                if !SPHERES {
                    params[count] = (sp[l], tp[l]);
                }
                count += touch as usize;
                let xi = &mut history[k];
                *xi = if touch { *xi } else { Vector3::zeros() };
            }
            start += m;
        }
        count
    }

    /// Two passes: the geometry of every listed pair, compacting the touching ones (clearing the
    /// history of the others), then the contact law over the touching pairs in pair order.
    fn forces_serial_for<const SPHERES: bool>(&mut self, record: bool) {
        let s = &mut self.state;
        let nl = &mut self.neighbors;
        let bx = &self.domain;
        let law = &self.law;
        let npairs = nl.owner.len();
        let (touching, params) = (&mut self.touching, &mut self.touching_params);
        touching.resize(npairs, 0);
        if !SPHERES {
            params.resize(npairs, (0.0, 0.0));
        }
        let count = Self::geometry_pass::<SPHERES>(
            bx,
            &self.packed,
            &nl.owner,
            &nl.partner,
            &mut nl.history,
            touching,
            params,
        );
        s.force.iter_mut().for_each(|f| *f = Vector3::zeros());
        s.torque.iter_mut().for_each(|t| *t = Vector3::zeros());
        if record {
            self.contacts.clear();
            self.contacts.reserve_exact(count);
        }
        for (c, &k) in touching[..count].iter().enumerate() {
            let k = k as usize;
            let (sp, tp) = if SPHERES { (0.0, 0.0) } else { params[c] };
            let (i, j) = (nl.owner[k] as usize, nl.partner[k] as usize);
            let kin = Self::pair_kinematics(bx, &self.packed[i], &self.packed[j]);
            let xi = &mut nl.history[k];
            if let Some(c) = contact_force_at(&kin, sp, tp, law, xi) {
                let f = c.force();
                s.force[i] += f;
                s.force[j] += -f;
                s.torque[i] += c.torque_i();
                s.torque[j] += c.torque_j(&kin.branch);
                if record {
                    self.contacts.push(Contact::new(
                        i as u32, j as u32, kin.branch, c, *xi, kin.h_i, kin.h_j,
                    ));
                }
            }
        }
    }

    fn forces_parallel(&mut self) {
        if self.spheres {
            self.forces_parallel_for::<true>()
        } else {
            self.forces_parallel_for::<false>()
        }
    }

    /// Pairs in chunks of a fixed size (whatever the thread count), each chunk run as the
    /// serial two passes but keeping the outputs of its touching pairs; then each particle sums
    /// its touching pairs' outputs in pair order, as the serial pass does.
    fn forces_parallel_for<const SPHERES: bool>(&mut self) {
        const CHUNK: usize = 2048;
        const NO_OUTPUT: u32 = u32::MAX;
        self.neighbors.ensure_incidence(self.state.len());
        let s = &mut self.state;
        let nl = &mut self.neighbors;
        let bx = &self.domain;
        let law = &self.law;
        let packed = &self.packed;
        let npairs = nl.owner.len();
        self.chunk_output
            .resize_with(npairs.div_ceil(CHUNK), Vec::new);
        self.pair_slot.resize(npairs, NO_OUTPUT);
        self.touching.resize(npairs, 0);
        self.touching_params.resize(npairs, (0.0, 0.0));
        (
            nl.owner.par_chunks(CHUNK),
            nl.partner.par_chunks(CHUNK),
            nl.history.par_chunks_mut(CHUNK),
            self.chunk_output.par_iter_mut(),
            self.pair_slot.par_chunks_mut(CHUNK),
            self.touching.par_chunks_mut(CHUNK),
            self.touching_params.par_chunks_mut(CHUNK),
        )
            .into_par_iter()
            .for_each(|(owner, partner, history, out, slot, touching, params)| {
                slot.iter_mut().for_each(|x| *x = NO_OUTPUT);
                out.clear();
                let count = Self::geometry_pass::<SPHERES>(
                    bx, packed, owner, partner, history, touching, params,
                );
                for (c, &k) in touching[..count].iter().enumerate() {
                    let k = k as usize;
                    let (sp, tp) = if SPHERES { (0.0, 0.0) } else { params[c] };
                    let (i, j) = (owner[k] as usize, partner[k] as usize);
                    let kin = Self::pair_kinematics(bx, &packed[i], &packed[j]);
                    if let Some(c) = contact_force_at(&kin, sp, tp, law, &mut history[k]) {
                        slot[k] = out.len() as u32;
                        out.push(PairOutput {
                            force: c.force(),
                            torque_i: c.torque_i(),
                            torque_j: c.torque_j(&kin.branch),
                        });
                    }
                }
            });
        let (out, slot) = (&self.chunk_output, &self.pair_slot);
        let (start, inc) = (&nl.incidence_start, &nl.incidence);
        (&mut s.force, &mut s.torque)
            .into_par_iter()
            .enumerate()
            .with_min_len(256)
            .for_each(|(p, (f, t))| {
                let mut fs = Vector3::zeros();
                let mut ts = Vector3::zeros();
                for &e in &inc[start[p] as usize..start[p + 1] as usize] {
                    let k = (e >> 1) as usize;
                    if slot[k] == NO_OUTPUT {
                        continue;
                    }
                    let o = &out[k / CHUNK][slot[k] as usize];
                    if e & 1 == 0 {
                        fs += o.force;
                        ts += o.torque_i;
                    } else {
                        fs += -o.force;
                        ts += o.torque_j;
                    }
                }
                *f = fs;
                *t = ts;
            });
    }
}
