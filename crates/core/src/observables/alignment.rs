//! The alignment angle `beta_xy` between the flow direction and a particle's axis.

use nalgebra::Vector3;

/// Angle between x and the projection of `u` on the xy plane, in degrees, folded to
/// `(-90, 90]` because `u` and `-u` are the same axis. Positive angles point the axis towards
/// +y for +x (into the extensional quadrant of the flow `v_x = gd y`). An axis along z has no
/// projection and gets 90.
pub fn beta_xy(u: &Vector3<f64>) -> f64 {
    if u.x == 0.0 && u.y == 0.0 {
        return 90.0;
    }
    let mut b = u.y.atan2(u.x).to_degrees();
    if b > 90.0 {
        b -= 180.0;
    } else if b <= -90.0 {
        b += 180.0;
    }
    b
}

/// Histogram of `beta_xy` over `bins` equal bins spanning `(-90, 90]`, normalised as a
/// probability density in 1/degree.
/// Each bin is closed on its upper edge: bin `k` holds `(-90 + k w, -90 + (k + 1) w]`, `w = 180 /
/// bins`.
pub fn beta_xy_histogram(axes: &[Vector3<f64>], bins: usize) -> Vec<f64> {
    let mut h = vec![0.0; bins.max(1)];
    let w = 180.0 / h.len() as f64;
    for u in axes {
        let b = beta_xy(u);
        let k = (((b + 90.0) / w).ceil() as usize).clamp(1, h.len()) - 1;
        h[k] += 1.0;
    }
    beta_xy_density(&h, axes.len())
}

/// The density per degree of bin counts of `n` angles over (-90, 90] (the CPU's counts or a
/// device's).
pub fn beta_xy_density(counts: &[f64], n: usize) -> Vec<f64> {
    let w = 180.0 / counts.len().max(1) as f64;
    let norm = n.max(1) as f64 * w;
    counts.iter().map(|x| x / norm).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn folding() {
        assert!((beta_xy(&Vector3::new(1.0, 1.0, 0.0)) - 45.0).abs() < 1e-12);
        assert!((beta_xy(&Vector3::new(-1.0, -1.0, 0.3)) - 45.0).abs() < 1e-12);
        assert!((beta_xy(&Vector3::new(-1.0, 1.0, 0.0)) + 45.0).abs() < 1e-12);
        assert_eq!(beta_xy(&Vector3::new(0.0, -1.0, 0.0)), 90.0);
        let h = beta_xy_histogram(&[Vector3::x(), Vector3::y()], 18);
        assert!((h.iter().sum::<f64>() * 10.0 - 1.0).abs() < 1e-12);
    }
}
