//! Orientational order: the nematic tensor, S2 and the director, local alignment.

use nalgebra::{Matrix3, Vector3};

/// Nematic tensor `T = (3/(2N)) sum_i (u_i u_i^T - I/3)` of unit axes `u_i`.
pub fn nematic_tensor(axes: &[Vector3<f64>]) -> Matrix3<f64> {
    let mut t = Matrix3::zeros();
    for u in axes {
        t += u * u.transpose();
    }
    nematic_tensor_from_sum(&t, axes.len())
}

/// The nematic tensor of `n` axes from the sum of their dyads `sum_i u_i u_i^T` (the CPU's
/// sum or a device's reduction).
pub fn nematic_tensor_from_sum(axis_dyads: &Matrix3<f64>, n: usize) -> Matrix3<f64> {
    let n = n.max(1) as f64;
    (axis_dyads / n - Matrix3::identity() / 3.0) * 1.5
}

/// Components of a director at most this large count as zero when its sign is chosen.
pub const DIRECTOR_SIGN_TOLERANCE: f64 = 1e-12;

/// `S2`, the largest eigenvalue of a (time-averaged) nematic tensor (symmetrised first), and
/// the director, its unit eigenvector. The sign of the director is that which makes its first
/// component larger than [`DIRECTOR_SIGN_TOLERANCE`] in magnitude positive (x, else y, else z).
pub fn s2_and_director(t: &Matrix3<f64>) -> (f64, Vector3<f64>) {
    let sym = (t + t.transpose()) * 0.5;
    let eig = sym.symmetric_eigen();
    let k = eig.eigenvalues.imax();
    let mut d: Vector3<f64> = eig.eigenvectors.column(k).into();
    if d.iter().find(|c| c.abs() > DIRECTOR_SIGN_TOLERANCE).is_some_and(|&c| c < 0.0) {
        d = -d;
    }
    (eig.eigenvalues[k], d)
}

/// Local alignment with the flow, `s_i = (3 u_x^2 - 1) / 2` (1 along x, -1/2 across).
#[inline]
pub fn local_alignment(u: &Vector3<f64>) -> f64 {
    0.5 * (3.0 * u.x * u.x - 1.0)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn perfect_order_and_isotropy() {
        let aligned = vec![Vector3::new(0.0, 1.0, 0.0); 10];
        let (s2, d) = s2_and_director(&nematic_tensor(&aligned));
        assert!((s2 - 1.0).abs() < 1e-14 && (d.y.abs() - 1.0).abs() < 1e-14);
        let iso = [Vector3::x(), Vector3::y(), Vector3::z()];
        assert!(nematic_tensor(&iso).norm() < 1e-15);
        assert_eq!(local_alignment(&Vector3::x()), 1.0);
    }
}
