//! The contact fabric tensor: how the contact normals are distributed over directions.

use nalgebra::Matrix3;

use crate::contact::Contact;

/// Fabric tensor `F = (1/N_c) sum_contacts n n^T`, the mean over the `N_c` touching pairs (each
/// once) of the outer product of the unit contact normal `n` with itself (its sign does not
/// matter). Dimensionless, symmetric, trace 1; `I/3` for isotropic normals; the zero matrix
/// when there is no contact. Under the flow `v_x = gd y`, `F_xy < 0` when the normals favour the
/// compressional axis (x = -y), where the contact forces carry the shear stress.
pub fn fabric_tensor(contacts: &[Contact]) -> Matrix3<f64> {
    fabric_tensor_of_normals(contacts.iter().map(|c| c.normal))
}

/// [`fabric_tensor`] of the unit contact normals `normals` (one per touching pair).
pub fn fabric_tensor_of_normals(normals: impl IntoIterator<Item = nalgebra::Vector3<f64>>) -> Matrix3<f64> {
    let (mut t, mut k) = (Matrix3::zeros(), 0);
    for n in normals {
        t += n * n.transpose();
        k += 1;
    }
    fabric_tensor_from_sum(&t, k)
}

/// The fabric tensor of `contacts` touching pairs from the sum of their normal dyads
/// `sum n n^T` (the CPU's sum or a device's reduction).
pub fn fabric_tensor_from_sum(normal_dyads: &Matrix3<f64>, contacts: usize) -> Matrix3<f64> {
    if contacts == 0 {
        Matrix3::zeros()
    } else {
        normal_dyads / contacts as f64
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn mean_of_normal_dyads() {
        let dyads = Matrix3::new(1.0, 0.5, 0.0, 0.5, 1.0, 0.0, 0.0, 0.0, 0.0);
        let f = fabric_tensor_from_sum(&dyads, 2);
        assert_eq!(f[(0, 1)], 0.25);
        assert!((f.trace() - 1.0).abs() < 1e-15);
        assert_eq!(fabric_tensor(&[]), Matrix3::zeros());
    }
}
