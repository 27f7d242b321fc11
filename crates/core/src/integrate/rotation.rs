//! Rigid-body rotation with quaternions (the Richardson scheme of LAMMPS `fix nve/asphere`).
//!
//! Orientation `q` rotates body vectors into the space frame (`v = q v_body q*`); the spine is
//! the body z axis. Angular momentum `J` is kept in the space frame; for the axisymmetric
//! spherocylinder `w = A diag(1/I) A^T J = J/I_perp + (1/I_par - 1/I_perp) (u . J) u`.

use nalgebra::{Quaternion, Vector3};

/// Spine axis `u = q e_z q*` of a unit quaternion.
#[inline]
pub fn axis_of(q: &Quaternion<f64>) -> Vector3<f64> {
    let (w, x, y, z) = (q.w, q.i, q.j, q.k);
    Vector3::new(
        2.0 * (x * z + w * y),
        2.0 * (y * z - w * x),
        1.0 - 2.0 * (x * x + y * y),
    )
}

/// Space-frame angular velocity of an axisymmetric body with axis `u`, from its space-frame
/// angular momentum `j` and inverse principal moments `[1/I_par, 1/I_perp]`.
#[inline]
pub fn omega_from_angular_momentum(
    j: &Vector3<f64>,
    u: &Vector3<f64>,
    inv_inertia: [f64; 2],
) -> Vector3<f64> {
    let [inv_par, inv_perp] = inv_inertia;
    j * inv_perp + u * ((inv_par - inv_perp) * u.dot(j))
}

/// `normalize(q + h (0, w) q)`: one first-order step of `dq/dt = (1/2) (0, w) q` of length
/// `2 h`.
#[inline]
fn quaternion_euler_step(q: &Quaternion<f64>, w: &Vector3<f64>, h: f64) -> Quaternion<f64> {
    let wq = Quaternion::from_imag(*w) * q;
    let n = q + wq * h;
    n * (1.0 / n.norm())
}

/// Advances `q` by `dt` at constant space-frame angular momentum `j`.
///
/// One full first-order step and two half steps (re-evaluating `w` in between), combined by
/// Richardson extrapolation `q = normalize(2 q_half - q_full)`, second-order accurate.
#[inline]
pub fn rotate_richardson(
    q: &Quaternion<f64>,
    j: &Vector3<f64>,
    inv_inertia: [f64; 2],
    dt: f64,
) -> Quaternion<f64> {
    let w = omega_from_angular_momentum(j, &axis_of(q), inv_inertia);
    let q_full = quaternion_euler_step(q, &w, 0.5 * dt);
    let q_half = quaternion_euler_step(q, &w, 0.25 * dt);
    let w_half = omega_from_angular_momentum(j, &axis_of(&q_half), inv_inertia);
    let q_half = quaternion_euler_step(&q_half, &w_half, 0.25 * dt);
    let q_new = q_half * 2.0 - q_full;
    q_new * (1.0 / q_new.norm())
}

/// Lanes of [`rotate_richardson_batch`]: the stages of the scheme run over this many particles
/// at a time so that their long dependency chains (three square roots and divisions each)
/// overlap.
const LANES: usize = 8;

/// [`rotate_richardson`] over many particles, bit-for-bit the same per particle, also updating
/// each axis `u` and the angular velocity `w` from the new orientation. On entry `u[p]` must be
/// the axis of `q[p]` (as [`axis_of`] gives it).
pub fn rotate_richardson_batch(
    q: &mut [Quaternion<f64>],
    j: &[Vector3<f64>],
    u: &mut [Vector3<f64>],
    w: &mut [Vector3<f64>],
    inv_inertia: &[[f64; 2]],
    dt: f64,
) {
    let n = q.len();
    let mut start = 0;
    while start < n {
        let m = LANES.min(n - start);
        let mut q_full = [Quaternion::identity(); LANES];
        let mut q_half = [Quaternion::identity(); LANES];
        for k in 0..m {
            let p = start + k;
            // u[p] holds the axis of q[p] on entry.
            let wk = omega_from_angular_momentum(&j[p], &u[p], inv_inertia[p]);
            q_full[k] = quaternion_euler_step(&q[p], &wk, 0.5 * dt);
            q_half[k] = quaternion_euler_step(&q[p], &wk, 0.25 * dt);
        }
        for k in 0..m {
            let p = start + k;
            let wh = omega_from_angular_momentum(&j[p], &axis_of(&q_half[k]), inv_inertia[p]);
            q_half[k] = quaternion_euler_step(&q_half[k], &wh, 0.25 * dt);
        }
        for k in 0..m {
            let p = start + k;
            let q_new = q_half[k] * 2.0 - q_full[k];
            q[p] = q_new * (1.0 / q_new.norm());
            u[p] = axis_of(&q[p]);
            w[p] = omega_from_angular_momentum(&j[p], &u[p], inv_inertia[p]);
        }
        start += m;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Unit, UnitQuaternion};

    #[test]
    fn axis_matches_nalgebra_rotation() {
        let uq = UnitQuaternion::from_axis_angle(
            &Unit::new_normalize(Vector3::new(0.3, -1.0, 0.4)),
            1.1,
        );
        let u = axis_of(uq.quaternion());
        assert!((u - uq * Vector3::z()).norm() < 1e-15);
    }

    #[test]
    fn batch_equals_one_by_one_bit_for_bit() {
        let n = 19;
        let mut q: Vec<Quaternion<f64>> = (0..n)
            .map(|k| {
                let a = Unit::new_normalize(Vector3::new(1.0, k as f64 * 0.3, -0.5));
                *UnitQuaternion::from_axis_angle(&a, 0.1 * k as f64).quaternion()
            })
            .collect();
        let j: Vec<Vector3<f64>> = (0..n)
            .map(|k| Vector3::new(0.1, -0.02 * k as f64, 0.3))
            .collect();
        let inv: Vec<[f64; 2]> = (0..n).map(|k| [2.0 + k as f64, 1.0]).collect();
        let expect: Vec<Quaternion<f64>> = (0..n)
            .map(|k| rotate_richardson(&q[k], &j[k], inv[k], 0.01))
            .collect();
        let mut u: Vec<Vector3<f64>> = q.iter().map(axis_of).collect();
        let mut w = vec![Vector3::zeros(); n];
        rotate_richardson_batch(&mut q, &j, &mut u, &mut w, &inv, 0.01);
        assert_eq!(q, expect);
        assert_eq!(u[3], axis_of(&expect[3]));
    }

    /// Error of the axis after spinning a sphere about x at rate 0.5 for 10 time units.
    fn spin_error(dt: f64) -> f64 {
        let inv = [2.5, 2.5];
        let j = Vector3::new(0.5 / 2.5, 0.0, 0.0);
        let mut q = Quaternion::identity();
        for _ in 0..(10.0 / dt).round() as usize {
            q = rotate_richardson(&q, &j, inv, dt);
        }
        let expect = UnitQuaternion::from_axis_angle(&Vector3::x_axis(), 5.0);
        (axis_of(&q) - expect * Vector3::z()).norm()
    }

    #[test]
    fn rotation_about_a_principal_axis_converges_at_second_order() {
        let (e1, e2) = (spin_error(0.02), spin_error(0.01));
        assert!(e2 < 1e-4, "{e2}");
        let order = (e1 / e2).log2();
        assert!(
            (order - 2.0).abs() < 0.2,
            "observed order {order} ({e1}, {e2})"
        );
    }
}
