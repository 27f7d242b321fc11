//! Rigid-body rotation with quaternions (the Richardson scheme of LAMMPS `fix nve/asphere`).
//!
//! Orientation `q` rotates body vectors into the space frame (`v = q v_body q*`); the spine is
//! the body z axis. Angular momentum `J` is kept in the space frame; for the axisymmetric
//! spherocylinder `w = A diag(1/I) A^T J = J/I_perp + (1/I_par - 1/I_perp) (u . J) u`.

use crate::lanes::{F, LaneMemory, Portable, V3};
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

/// `L` quaternions side by side (structure of arrays, like [`crate::lanes::V3`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct QuatLanes<const L: usize> {
    /// Real parts.
    pub w: F<L>,
    /// First imaginary parts.
    pub i: F<L>,
    /// Second imaginary parts.
    pub j: F<L>,
    /// Third imaginary parts.
    pub k: F<L>,
}

impl<const L: usize> QuatLanes<L> {
    /// Lanes `q(l)`, `l = 0..L`: a gather built in registers.
    #[inline(always)]
    pub fn from_fn(q: impl Fn(usize) -> Quaternion<f64>) -> Self {
        let all: [Quaternion<f64>; L] = std::array::from_fn(q);
        QuatLanes {
            w: F(std::array::from_fn(|l| all[l].w)),
            i: F(std::array::from_fn(|l| all[l].i)),
            j: F(std::array::from_fn(|l| all[l].j)),
            k: F(std::array::from_fn(|l| all[l].k)),
        }
    }

    /// Lane `l`.
    #[inline(always)]
    pub fn at(&self, l: usize) -> Quaternion<f64> {
        Quaternion::new(self.w.0[l], self.i.0[l], self.j.0[l], self.k.0[l])
    }

    /// The norms, in nalgebra's order of the sum: `sqrt((i^2 + k^2) + (j^2 + w^2))`.
    #[inline(always)]
    fn norm(&self) -> F<L> {
        let (a, b) = (self.i * self.i, self.j * self.j);
        let (c, d) = (self.k * self.k, self.w * self.w);
        ((a + c) + (b + d)).sqrt()
    }

    /// Every component times `s`.
    #[inline(always)]
    fn scale(&self, s: F<L>) -> Self {
        QuatLanes {
            w: self.w * s,
            i: self.i * s,
            j: self.j * s,
            k: self.k * s,
        }
    }

    /// `self / |self|`, as `self * (1 / |self|)`.
    #[inline(always)]
    fn normalized(&self) -> Self {
        self.scale(F::splat(1.0) / self.norm())
    }
}

/// Spine axes `u = q e_z q*` of unit quaternions.
#[inline(always)]
pub fn axis_lanes<const L: usize>(q: &QuatLanes<L>) -> V3<L> {
    let QuatLanes { w, i: x, j: y, k: z } = *q;
    V3 {
        x: F::splat(2.0) * (x * z + w * y),
        y: F::splat(2.0) * (y * z - w * x),
        z: F::splat(1.0) - F::splat(2.0) * (x * x + y * y),
    }
}

/// [`omega_from_angular_momentum`] in lanes: `w = j / I_perp + (1/I_par - 1/I_perp) (u . j) u`.
#[inline(always)]
pub fn omega_lanes<const L: usize>(j: &V3<L>, u: &V3<L>, inv_par: F<L>, inv_perp: F<L>) -> V3<L> {
    *j * inv_perp + *u * ((inv_par - inv_perp) * u.dot(j))
}

/// `normalize(q + h (0, w) q)`: one first-order step of `dq/dt = (1/2) (0, w) q` of length
/// `2 h`. The product is nalgebra's, term by term in its order, less the terms of the zero
/// real part of `(0, w)`: `0 q_c` is a zero, and adding it to the next term changes nothing
/// but the sign of a zero sum, so these are nalgebra's bits for every finite input whose
/// product has no zero component (eight operations of about sixty fewer).
#[inline(always)]
fn quaternion_euler_step<const L: usize>(q: &QuatLanes<L>, w: &V3<L>, h: f64) -> QuatLanes<L> {
    let wq = QuatLanes {
        w: -(w.x * q.i) - w.y * q.j - w.z * q.k,
        i: w.x * q.w + w.y * q.k - w.z * q.j,
        j: -(w.x * q.k) + w.y * q.w + w.z * q.i,
        k: w.x * q.j - w.y * q.i + w.z * q.w,
    };
    let h = F::splat(h);
    QuatLanes {
        w: q.w + wq.w * h,
        i: q.i + wq.i * h,
        j: q.j + wq.j * h,
        k: q.k + wq.k * h,
    }
    .normalized()
}

/// Advances orientations `q` (with axes `u`, as [`axis_lanes`] gives them) by `dt` at constant
/// space-frame angular momenta `j`; inverse principal moments `inv_par`, `inv_perp`.
///
/// One full first-order step and two half steps (re-evaluating `w` in between), combined by
/// Richardson extrapolation `q = normalize(2 q_half - q_full)`, second-order accurate. The
/// scheme of every path: one lane is [`rotate_richardson`], more lanes give the same bits lane
/// by lane.
#[inline(always)]
pub fn rotate_richardson_lanes<const L: usize>(
    q: &QuatLanes<L>,
    u: &V3<L>,
    j: &V3<L>,
    inv_par: F<L>,
    inv_perp: F<L>,
    dt: f64,
) -> QuatLanes<L> {
    let w = omega_lanes(j, u, inv_par, inv_perp);
    let q_full = quaternion_euler_step(q, &w, 0.5 * dt);
    let q_half = quaternion_euler_step(q, &w, 0.25 * dt);
    let w_half = omega_lanes(j, &axis_lanes(&q_half), inv_par, inv_perp);
    let q_half = quaternion_euler_step(&q_half, &w_half, 0.25 * dt);
    let two = F::splat(2.0);
    QuatLanes {
        w: q_half.w * two - q_full.w,
        i: q_half.i * two - q_full.i,
        j: q_half.j * two - q_full.j,
        k: q_half.k * two - q_full.k,
    }
    .normalized()
}

/// Advances `q` by `dt` at constant space-frame angular momentum `j`: the one-lane case of
/// [`rotate_richardson_lanes`].
#[inline]
pub fn rotate_richardson(
    q: &Quaternion<f64>,
    j: &Vector3<f64>,
    inv_inertia: [f64; 2],
    dt: f64,
) -> Quaternion<f64> {
    let ql = QuatLanes::<1>::from_fn(|_| *q);
    let [inv_par, inv_perp] = inv_inertia;
    let u = axis_lanes(&ql);
    rotate_richardson_lanes(&ql, &u, &V3::from(*j), F([inv_par]), F([inv_perp]), dt).at(0)
}

/// [`rotate_richardson`] over many particles, `L` at a time (the last `n mod L` one at a
/// time), bit-for-bit the same per particle whatever `L`, also updating each axis `u` and the
/// angular velocity `w` from the new orientation. On entry `u[p]` must be the axis of `q[p]`
/// (as [`axis_of`] gives it). Compiled inside an instruction-set path ([`crate::simd`]), each
/// stage is one vector instruction over the lanes, which `mem` loads from and stores to the
/// particles' arrays ([`LaneMemory`]): the kernel is vectorised across particles rather than
/// across a quaternion's components.
///
/// Returns the largest squared distance a spine end moved by the rotation,
/// `max (L/2)^2 |u_new - u|^2` over the particles (spine lengths `length`; a NaN is passed
/// over, as the caller's test of finite axes catches it).
#[inline(always)]
#[allow(clippy::too_many_arguments)]
pub fn rotate_richardson_batch<const L: usize>(
    mem: impl LaneMemory,
    q: &mut [Quaternion<f64>],
    j: &[Vector3<f64>],
    u: &mut [Vector3<f64>],
    w: &mut [Vector3<f64>],
    inv_inertia: &[[f64; 2]],
    length: &[f64],
    dt: f64,
) -> f64 {
    let n = q.len();
    // Every array cut to the particles' count, so that an index is checked once against it,
    // not against each array's length in turn.
    let mut arrays = RotationArrays {
        q,
        j: &j[..n],
        u: &mut u[..n],
        w: &mut w[..n],
        inv_inertia: &inv_inertia[..n],
        length: &length[..n],
    };
    let full = n - n % L;
    let mut tip2 = F::<L>::splat(0.0);
    for p in (0..full).step_by(L) {
        let moved = arrays.rotate::<L>(mem, p, dt);
        tip2 = F::select(moved.gt(tip2), moved, tip2);
    }
    let mut largest = tip2.0.into_iter().fold(0.0, |a, b| if b > a { b } else { a });
    for p in full..n {
        let moved = arrays.rotate::<1>(Portable, p, dt).0[0];
        if moved > largest {
            largest = moved;
        }
    }
    largest
}

/// The arrays of [`rotate_richardson_batch`], each cut to the particles' count.
struct RotationArrays<'a> {
    q: &'a mut [Quaternion<f64>],
    j: &'a [Vector3<f64>],
    u: &'a mut [Vector3<f64>],
    w: &'a mut [Vector3<f64>],
    inv_inertia: &'a [[f64; 2]],
    length: &'a [f64],
}

impl RotationArrays<'_> {
    /// The particles `p..p + K` rotated by `dt` (moved by `mem`); their squared end moves.
    #[inline(always)]
    fn rotate<const K: usize>(&mut self, mem: impl LaneMemory, p: usize, dt: f64) -> F<K> {
        let at = p..p + K;
        let [qi, qj, qk, qw] = mem.load_quaternions::<K>(&self.q[at.clone()]);
        let ql = QuatLanes { w: qw, i: qi, j: qj, k: qk };
        let (jl, ul) = (mem.load_vectors::<K>(&self.j[at.clone()]), mem.load_vectors::<K>(&self.u[at.clone()]));
        let [inv_par, inv_perp] = mem.load_pairs::<K>(&self.inv_inertia[at.clone()]);
        let length = &self.length[at.clone()];
        let h = F::<K>(std::array::from_fn(|l| 0.5 * length[l]));
        let q_new = rotate_richardson_lanes(&ql, &ul, &jl, inv_par, inv_perp, dt);
        let u_new = axis_lanes(&q_new);
        let w_new = omega_lanes(&jl, &u_new, inv_par, inv_perp);
        mem.store_quaternions(&[q_new.i, q_new.j, q_new.k, q_new.w], &mut self.q[at.clone()]);
        mem.store_vectors(&u_new, &mut self.u[at.clone()]);
        mem.store_vectors(&w_new, &mut self.w[at]);
        let du = u_new - ul;
        du.dot(&du) * (h * h)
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

    /// The scheme written with nalgebra's quaternions, as it was before the lanes: the lanes
    /// must give its bits.
    fn reference_richardson(
        q: &Quaternion<f64>,
        j: &Vector3<f64>,
        inv_inertia: [f64; 2],
        dt: f64,
    ) -> Quaternion<f64> {
        let step = |q: &Quaternion<f64>, w: &Vector3<f64>, h: f64| {
            let n = q + Quaternion::from_imag(*w) * q * h;
            n * (1.0 / n.norm())
        };
        let w = omega_from_angular_momentum(j, &axis_of(q), inv_inertia);
        let q_full = step(q, &w, 0.5 * dt);
        let q_half = step(q, &w, 0.25 * dt);
        let w_half = omega_from_angular_momentum(j, &axis_of(&q_half), inv_inertia);
        let q_half = step(&q_half, &w_half, 0.25 * dt);
        let q_new = q_half * 2.0 - q_full;
        q_new * (1.0 / q_new.norm())
    }

    fn batch_case(n: usize) -> (Vec<Quaternion<f64>>, Vec<Vector3<f64>>, Vec<[f64; 2]>) {
        let q = (0..n)
            .map(|k| {
                let a = Unit::new_normalize(Vector3::new(1.0, k as f64 * 0.3, -0.5));
                *UnitQuaternion::from_axis_angle(&a, 0.1 * k as f64 - 0.7).quaternion()
            })
            .collect();
        let j = (0..n)
            .map(|k| Vector3::new(0.1, -0.02 * k as f64, 0.3 - 0.05 * k as f64))
            .collect();
        let inv = (0..n).map(|k| [2.0 + k as f64, 1.0]).collect();
        (q, j, inv)
    }

    fn batch<const L: usize>(n: usize) -> (Vec<Quaternion<f64>>, Vec<Vector3<f64>>, Vec<Vector3<f64>>) {
        batch_by::<L>(Portable, n)
    }

    fn batch_by<const L: usize>(mem: impl LaneMemory, n: usize) -> (Vec<Quaternion<f64>>, Vec<Vector3<f64>>, Vec<Vector3<f64>>) {
        let (mut q, j, inv) = batch_case(n);
        let mut u: Vec<Vector3<f64>> = q.iter().map(axis_of).collect();
        let mut w = vec![Vector3::zeros(); n];
        rotate_richardson_batch::<L>(mem, &mut q, &j, &mut u, &mut w, &inv, &vec![1.0; n], 0.01);
        (q, u, w)
    }

    #[test]
    fn lanes_give_the_bits_of_the_nalgebra_scheme_at_every_width() {
        let n = 19;
        let (q0, j, inv) = batch_case(n);
        let expect: Vec<Quaternion<f64>> = (0..n)
            .map(|k| reference_richardson(&q0[k], &j[k], inv[k], 0.01))
            .collect();
        let one: Vec<Quaternion<f64>> = (0..n)
            .map(|k| rotate_richardson(&q0[k], &j[k], inv[k], 0.01))
            .collect();
        assert_eq!(one, expect);
        let (q, u, w) = batch::<1>(n);
        assert_eq!(q, expect);
        for k in 0..n {
            assert_eq!(u[k], axis_of(&expect[k]));
            assert_eq!(w[k], omega_from_angular_momentum(&j[k], &u[k], inv[k]));
        }
        // 19 particles: every width has a short last batch.
        assert_eq!(batch::<2>(n), (q.clone(), u.clone(), w.clone()));
        assert_eq!(batch::<4>(n), (q.clone(), u.clone(), w.clone()));
        #[cfg(target_arch = "x86_64")]
        if std::is_x86_feature_detected!("avx2") {
            // SAFETY: the CPU runs AVX (checked above).
            #[allow(unsafe_code)]
            let avx = unsafe { crate::lanes::Avx::new() };
            assert_eq!(batch_by::<4>(avx, n), (q.clone(), u.clone(), w.clone()));
        }
        assert_eq!(batch::<8>(n), (q, u, w));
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
