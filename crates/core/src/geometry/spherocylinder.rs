//! Shape of one spherocylinder: volume and principal moments of inertia.
//!
//! Conventions: `diameter` is the cap diameter `D`, `length` the spine length `L = AR * D`.

use std::f64::consts::PI;

/// Volume `pi D^2 L / 4 + pi D^3 / 6`.
#[inline]
pub fn spherocylinder_volume(diameter: f64, length: f64) -> f64 {
    PI * diameter * diameter * length / 4.0 + PI * diameter.powi(3) / 6.0
}

/// Principal moments of inertia `(I_par, I_perp)` of a uniform solid spherocylinder of mass
/// `mass`, about its spine axis and about a perpendicular axis through its centre.
///
/// The mass splits between the cylinder (`m_c`) and the two caps (`m_s`) by volume;
/// `I_par = m_c R^2/2 + m_s 2R^2/5` and
/// `I_perp = m_c (R^2/4 + L^2/12) + m_s (2R^2/5 + L^2/4 + 3LR/8)` with `R = D/2` (MODEL.md).
/// For `L = 0` both reduce to the sphere's `2 m R^2 / 5`.
#[inline]
pub fn spherocylinder_inertia(mass: f64, diameter: f64, length: f64) -> (f64, f64) {
    let r = 0.5 * diameter;
    let v_cyl = PI * r * r * length;
    let v_caps = 4.0 / 3.0 * PI * r.powi(3);
    let m_c = mass * v_cyl / (v_cyl + v_caps);
    let m_s = mass * v_caps / (v_cyl + v_caps);
    let l = length;
    let i_par = m_c * r * r / 2.0 + m_s * 2.0 * r * r / 5.0;
    let i_perp = m_c * (r * r / 4.0 + l * l / 12.0)
        + m_s * (2.0 * r * r / 5.0 + l * l / 4.0 + 3.0 * l * r / 8.0);
    (i_par, i_perp)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sphere_limits() {
        let (ip, it) = spherocylinder_inertia(1.0, 2.0, 0.0);
        assert!((ip - 0.4).abs() < 1e-15 && (it - 0.4).abs() < 1e-15);
        assert!((spherocylinder_volume(1.0, 0.0) - PI / 6.0).abs() < 1e-15);
    }

    #[test]
    fn inertia_matches_numerical_quadrature() {
        // Integrate rho (x^2 + y^2) and rho (y^2 + z^2) over a voxelised spherocylinder.
        let (d, l) = (1.0, 2.0);
        let r = d / 2.0;
        let n = 160;
        let (lx, lz) = (r, l / 2.0 + r);
        let (hx, hz) = (2.0 * lx / n as f64, 2.0 * lz / n as f64);
        let (mut vol, mut ipar, mut iperp) = (0.0, 0.0, 0.0);
        for a in 0..n {
            for b in 0..n {
                for c in 0..n {
                    let x = -lx + (a as f64 + 0.5) * hx;
                    let y = -lx + (b as f64 + 0.5) * hx;
                    let z = -lz + (c as f64 + 0.5) * hz;
                    let zc = z.clamp(-l / 2.0, l / 2.0);
                    if x * x + y * y + (z - zc) * (z - zc) <= r * r {
                        let dv = hx * hx * hz;
                        vol += dv;
                        ipar += dv * (x * x + y * y);
                        iperp += dv * (y * y + z * z);
                    }
                }
            }
        }
        let (ip, it) = spherocylinder_inertia(1.0, d, l);
        assert!((vol / spherocylinder_volume(d, l) - 1.0).abs() < 2e-3);
        assert!(
            (ipar / vol / ip - 1.0).abs() < 5e-3,
            "{} vs {}",
            ipar / vol,
            ip
        );
        assert!(
            (iperp / vol / it - 1.0).abs() < 5e-3,
            "{} vs {}",
            iperp / vol,
            it
        );
    }
}
