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
    Vector3::new(2.0 * (x * z + w * y), 2.0 * (y * z - w * x), 1.0 - 2.0 * (x * x + y * y))
}

/// Space-frame angular velocity of an axisymmetric body with axis `u`, from its space-frame
/// angular momentum `j` and inverse principal moments `[1/I_par, 1/I_perp]`.
#[inline]
pub fn omega_from_angular_momentum(j: &Vector3<f64>, u: &Vector3<f64>, inv_inertia: [f64; 2]) -> Vector3<f64> {
    let [inv_par, inv_perp] = inv_inertia;
    j * inv_perp + u * ((inv_par - inv_perp) * u.dot(j))
}

/// `normalize(q + h (0, w) q)`: one first-order step of `dq/dt = (1/2) (0, w) q` of length
/// `2 h`.
#[inline]
fn quaternion_euler_step(q: &Quaternion<f64>, w: &Vector3<f64>, h: f64) -> Quaternion<f64> {
    let wq = Quaternion::from_imag(*w) * q;
    let n = q + wq * h;
    n / n.norm()
}

/// Advances `q` by `dt` at constant space-frame angular momentum `j`.
///
/// One full first-order step and two half steps (re-evaluating `w` in between), combined by
/// Richardson extrapolation `q = normalize(2 q_half - q_full)`, second-order accurate.
#[inline]
pub fn rotate_richardson(q: &Quaternion<f64>, j: &Vector3<f64>, inv_inertia: [f64; 2], dt: f64) -> Quaternion<f64> {
    let w = omega_from_angular_momentum(j, &axis_of(q), inv_inertia);
    let q_full = quaternion_euler_step(q, &w, 0.5 * dt);
    let q_half = quaternion_euler_step(q, &w, 0.25 * dt);
    let w_half = omega_from_angular_momentum(j, &axis_of(&q_half), inv_inertia);
    let q_half = quaternion_euler_step(&q_half, &w_half, 0.25 * dt);
    let q_new = q_half * 2.0 - q_full;
    q_new / q_new.norm()
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{UnitQuaternion, Unit};

    #[test]
    fn axis_matches_nalgebra_rotation() {
        let uq = UnitQuaternion::from_axis_angle(&Unit::new_normalize(Vector3::new(0.3, -1.0, 0.4)), 1.1);
        let u = axis_of(uq.quaternion());
        assert!((u - uq * Vector3::z()).norm() < 1e-15);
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
        assert!((order - 2.0).abs() < 0.2, "observed order {order} ({e1}, {e2})");
    }
}
