//! The kicks and the drift of the velocity-Verlet step, with the rotation and the wrap.

use super::*;

impl Simulation {
    /// First half kick, drift, rotation and wrap; then the packing of the force passes and the
    /// probe of the rebuild criterion.
    ///
    /// Spheres (AR = 0) carry angular momentum and angular velocity but their orientation is
    /// not integrated (as in LAMMPS' sphere style): nothing depends on it.
    pub(super) fn kick_drift(&mut self, dt: f64) {
        let half = 0.5 * dt;
        let inv_m = 1.0 / self.state.mass;
        let bx = self.domain;
        let spheres = self.spheres;
        let serial = !self.parallel();
        let s = &mut self.state;
        let translate = |r: &mut Vector3<f64>,
                         v: &mut Vector3<f64>,
                         j: &mut Vector3<f64>,
                         w: &mut Vector3<f64>,
                         disp: &mut Vector3<f64>,
                         img: &mut [i32; 3],
                         f: &Vector3<f64>,
                         tau: &Vector3<f64>,
                         inv_i: &[f64; 2]| {
            *v += f * (half * inv_m);
            *j += tau * half;
            let dr = *v * dt;
            let mut peculiar = dr;
            peculiar.x -= bx.streaming_velocity(r.y) * dt;
            *r += dr;
            *disp += peculiar;
            let k = bx.wrap_image(r, v);
            // Crossings are rare: leave the counter's cache line clean otherwise.
            if k != [0; 3] {
                for (c, dk) in img.iter_mut().zip(k) {
                    *c += dk;
                }
            }
            if spheres {
                *w = *j * inv_i[1];
            }
        };
        if serial {
            for i in 0..s.len() {
                translate(
                    &mut s.position[i],
                    &mut s.velocity[i],
                    &mut s.angular_momentum[i],
                    &mut s.angular_velocity[i],
                    &mut self.neighbors.displacement[i],
                    &mut s.image[i],
                    &s.force[i],
                    &s.torque[i],
                    &s.inv_inertia[i],
                );
            }
        } else {
            (
                &mut s.position,
                &mut s.velocity,
                &mut s.angular_momentum,
                &mut s.angular_velocity,
                &mut self.neighbors.displacement,
                &mut s.image,
                &s.force,
                &s.torque,
                &s.inv_inertia,
            )
                .into_par_iter()
                .with_min_len(256)
                .for_each(|(r, v, j, w, d, img, f, tau, ii)| {
                    translate(r, v, j, w, d, img, f, tau, ii)
                });
        }
        if !spheres {
            self.rotate(dt);
        }
        // Pack for this step's force passes and probe the rebuild criterion, in one pass.
        let (s, nl) = (&self.state, &self.neighbors);
        self.packed.resize(s.len(), PackedGeometry::default());
        self.rebuild_probe = if serial {
            forces::pack_particles(&mut self.packed, s, nl, 0)
        } else {
            const CHUNK: usize = 1024;
            self.packed
                .par_chunks_mut(CHUNK)
                .enumerate()
                .map(|(c, chunk)| forces::pack_particles(chunk, s, nl, c * CHUNK))
                .reduce(|| (0.0, false), |a, b| (a.0.max(b.0), a.1 | b.1))
        };
        self.packed_fresh = true;
    }

    /// The rotation of the drift: `q` at fixed `J`, then the axes and angular velocities.
    fn rotate(&mut self, dt: f64) {
        let serial = !self.parallel();
        let s = &mut self.state;
        const CHUNK: usize = 256;
        if serial {
            rotate_richardson_batch(
                &mut s.orientation,
                &s.angular_momentum,
                &mut s.axis,
                &mut s.angular_velocity,
                &s.inv_inertia,
                dt,
            );
        } else {
            (
                s.orientation.par_chunks_mut(CHUNK),
                s.angular_momentum.par_chunks(CHUNK),
                s.axis.par_chunks_mut(CHUNK),
                s.angular_velocity.par_chunks_mut(CHUNK),
                s.inv_inertia.par_chunks(CHUNK),
            )
                .into_par_iter()
                .for_each(|(q, j, u, w, ii)| rotate_richardson_batch(q, j, u, w, ii, dt));
        }
    }

    /// Second half kick.
    pub(super) fn kick(&mut self, dt: f64) {
        let parallel = self.parallel();
        let half = 0.5 * dt;
        let inv_m = 1.0 / self.state.mass;
        let s = &mut self.state;
        let kernel = |v: &mut Vector3<f64>,
                      j: &mut Vector3<f64>,
                      w: &mut Vector3<f64>,
                      u: &Vector3<f64>,
                      f: &Vector3<f64>,
                      tau: &Vector3<f64>,
                      ii: &[f64; 2]| {
            *v += f * (half * inv_m);
            *j += tau * half;
            *w = omega_from_angular_momentum(j, u, *ii);
        };
        if !parallel {
            for i in 0..s.len() {
                kernel(
                    &mut s.velocity[i],
                    &mut s.angular_momentum[i],
                    &mut s.angular_velocity[i],
                    &s.axis[i],
                    &s.force[i],
                    &s.torque[i],
                    &s.inv_inertia[i],
                );
            }
        } else {
            (
                &mut s.velocity,
                &mut s.angular_momentum,
                &mut s.angular_velocity,
                &s.axis,
                &s.force,
                &s.torque,
                &s.inv_inertia,
            )
                .into_par_iter()
                .with_min_len(256)
                .for_each(|(v, j, w, u, f, tau, ii)| kernel(v, j, w, u, f, tau, ii));
        }
    }
}
