//! The linear visco-elastic contact law with a tangential history spring and Coulomb friction.
//!
//! For particles i, j with spine closest points `p_i`, `p_j` (minimum image), distance
//! `r = |p_i - p_j|`, overlap `delta = (D_i + D_j)/2 - r > 0`, normal `n = (p_i - p_j)/r`
//! (from j to i) and contact point `c = p_j + n (D_j/2 - delta/2)`:
//!
//! - `v_rel = (v_i + w_i x a_i) - (v_j + w_j x a_j)`, `a_i = c - r_i`, `a_j = c - r_j`;
//!   `v_n = (v_rel . n) n`, `v_t = v_rel - v_n`;
//! - `f_n = k_n delta n - c_n v_n` (not clipped);
//! - history: `xi` is projected on the tangent plane and rescaled to its old length, then
//!   `xi += v_t dt`; `f_t = -k_t xi - c_t v_t`;
//! - Coulomb: if `|f_t| > mu |f_n|`, `f_t = mu |f_n| f_t/|f_t|` and `xi = -f_t/k_t`;
//! - i receives `f = f_n + f_t` and torque `a_i x f`, j receives `-f` and `a_j x (-f)`.
//!
//! When the pair does not overlap its history is forgotten (`xi = 0`).

use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

use crate::geometry::closest_points_segment_segment_rel;
use crate::params::SimParams;

/// The constants of the contact law, derived once from [`SimParams`].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ContactLaw {
    /// Normal spring `k_n`.
    pub k_n: f64,
    /// Normal damping `c_n` (from the restitution coefficient).
    pub c_n: f64,
    /// Tangential spring `k_t`.
    pub k_t: f64,
    /// Tangential damping `c_t`.
    pub c_t: f64,
    /// Friction coefficient `mu`.
    pub mu: f64,
    /// Time step used to integrate the history, `dt`.
    pub dt: f64,
}

impl From<&SimParams> for ContactLaw {
    fn from(p: &SimParams) -> Self {
        ContactLaw {
            k_n: p.k_n,
            c_n: p.c_n(),
            k_t: p.k_t(),
            c_t: p.c_t,
            mu: p.mu,
            dt: p.dt,
        }
    }
}

/// Geometry and kinematics of one pair, relative to particle i (i's centre at the origin).
#[derive(Debug, Clone, Copy)]
pub struct PairKinematics {
    /// Minimum-image branch vector `r_i - r_j`.
    pub branch: Vector3<f64>,
    /// `v_i - v_j` including the Lees-Edwards velocity jump of j's image.
    pub dv: Vector3<f64>,
    /// Spine axes.
    pub u_i: Vector3<f64>,
    /// Spine axes.
    pub u_j: Vector3<f64>,
    /// Spine half-lengths `L/2`.
    pub h_i: f64,
    /// Spine half-lengths `L/2`.
    pub h_j: f64,
    /// Radii `D/2`.
    pub rad_i: f64,
    /// Radii `D/2`.
    pub rad_j: f64,
    /// Space-frame angular velocities.
    pub w_i: Vector3<f64>,
    /// Space-frame angular velocities.
    pub w_j: Vector3<f64>,
}

/// Everything the law computed for one touching pair.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct ContactForce {
    /// Spine parameter of the closest point on i, in `[-h_i, h_i]`.
    pub s_i: f64,
    /// Spine parameter of the closest point on j.
    pub s_j: f64,
    /// Unit normal from j to i.
    pub normal: Vector3<f64>,
    /// Overlap `delta > 0`.
    pub overlap: f64,
    /// Lever arm `a_i = c - r_i` (the contact point relative to i's centre); j's is
    /// `a_j = a_i + d_ij` ([`ContactForce::lever_j`]).
    pub lever_i: Vector3<f64>,
    /// Normal force on i.
    pub f_n: Vector3<f64>,
    /// Tangential force on i.
    pub f_t: Vector3<f64>,
    /// Whether the Coulomb limit truncated the spring this step (never for `mu = 0`, where
    /// there is no tangential force at all).
    pub sliding: bool,
}

impl ContactForce {
    /// Total force on i, `f_n + f_t`.
    #[inline]
    pub fn force(&self) -> Vector3<f64> {
        self.f_n + self.f_t
    }

    /// Lever arm `a_j = c - r_j` of j's minimum image, from the branch vector `d_ij`.
    #[inline]
    pub fn lever_j(&self, branch: &Vector3<f64>) -> Vector3<f64> {
        self.lever_i + branch
    }

    /// Torque on i, `a_i x f`.
    #[inline]
    pub fn torque_i(&self) -> Vector3<f64> {
        self.lever_i.cross(&self.force())
    }

    /// Torque on j, `a_j x (-f)`, from the branch vector `d_ij`.
    #[inline]
    pub fn torque_j(&self, branch: &Vector3<f64>) -> Vector3<f64> {
        self.lever_j(branch).cross(&(-self.force()))
    }
}

/// Evaluates the contact law for one pair, updating its history `xi` in place.
///
/// Returns `None` (and clears `xi`) when the spherocylinders do not overlap.
#[inline]
pub fn contact_force(
    k: &PairKinematics,
    law: &ContactLaw,
    xi: &mut Vector3<f64>,
) -> Option<ContactForce> {
    let (s, t) = closest_points_segment_segment_rel(&k.branch, &k.u_i, k.h_i, &k.u_j, k.h_j);
    contact_force_at(k, s, t, law, xi)
}

/// [`contact_force`] with the spine parameters `(s, t)` of the closest points already known
/// (`(0, 0)` for spheres).
///
/// The law runs in three stages: [`normal_stage`], [`history_stage`], [`tangential_stage`].
#[inline(always)]
pub fn contact_force_at(
    k: &PairKinematics,
    s: f64,
    t: f64,
    law: &ContactLaw,
    xi: &mut Vector3<f64>,
) -> Option<ContactForce> {
    let Some(ns) = normal_stage(k, s, t, law) else {
        *xi = Vector3::zeros();
        return None;
    };
    if law.mu == 0.0 {
        // Frictionless: the Coulomb limit is zero, so the spring and its force are zero.
        *xi = Vector3::zeros();
        return Some(ns.with_tangential(Vector3::zeros(), false));
    }
    history_stage(xi, &ns, law);
    Some(tangential_stage(xi, &ns, law))
}

/// What the normal part of the law yields for a touching pair.
#[derive(Debug, Clone, Copy)]
pub struct NormalStage {
    s: f64,
    t: f64,
    normal: Vector3<f64>,
    overlap: f64,
    lever_i: Vector3<f64>,
    v_t: Vector3<f64>,
    f_n: Vector3<f64>,
}

impl NormalStage {
    /// The law's output once the tangential force is known.
    #[inline(always)]
    fn with_tangential(&self, f_t: Vector3<f64>, sliding: bool) -> ContactForce {
        ContactForce {
            s_i: self.s,
            s_j: self.t,
            normal: self.normal,
            overlap: self.overlap,
            lever_i: self.lever_i,
            f_n: self.f_n,
            f_t,
            sliding,
        }
    }
}

/// Stage 1: contact geometry, relative velocity at the contact and the normal force, or `None`
/// when the spherocylinders do not overlap.
#[inline(always)]
pub fn normal_stage(k: &PairKinematics, s: f64, t: f64, law: &ContactLaw) -> Option<NormalStage> {
    // Closest points relative to r_i; r_j sits at -branch. Points (spheres) need no products.
    let (p_j, sep) = if k.h_i == 0.0 && k.h_j == 0.0 {
        (-k.branch, k.branch)
    } else {
        let p_j = k.u_j * t - k.branch;
        (p_j, k.u_i * s - p_j)
    };
    let r2 = sep.norm_squared();
    let reach = k.rad_i + k.rad_j;
    if r2 >= reach * reach {
        return None;
    }
    let r = r2.sqrt();
    let normal = if r > 0.0 {
        sep * (1.0 / r)
    } else {
        // Spines touching exactly: fall back on the centre line, then on any direction.
        let b = k.branch.norm();
        if b > 0.0 { k.branch / b } else { Vector3::x() }
    };
    let overlap = reach - r;
    let contact = p_j + normal * (k.rad_j - 0.5 * overlap);
    let lever_i = contact;
    let lever_j = contact + k.branch;
    let v_rel = k.dv + k.w_i.cross(&lever_i) - k.w_j.cross(&lever_j);
    let v_n = normal * v_rel.dot(&normal);
    let v_t = v_rel - v_n;
    let f_n = normal * (law.k_n * overlap) - v_n * law.c_n;
    Some(NormalStage {
        s,
        t,
        normal,
        overlap,
        lever_i,
        v_t,
        f_n,
    })
}

/// Stage 2: the history spring rotated into the current tangent plane (its length kept), then
/// loaded by `v_t dt`.
#[inline(always)]
pub fn history_stage(xi: &mut Vector3<f64>, ns: &NormalStage, law: &ContactLaw) {
    let len2 = xi.norm_squared();
    if len2 > 0.0 {
        let proj = *xi - ns.normal * xi.dot(&ns.normal);
        let p2 = proj.norm_squared();
        *xi = if p2 > 0.0 {
            proj * (len2 / p2).sqrt()
        } else {
            Vector3::zeros()
        };
    }
    *xi += ns.v_t * law.dt;
}

/// Stage 3: the tangential force with Coulomb truncation (which also truncates the spring).
#[inline(always)]
pub fn tangential_stage(xi: &mut Vector3<f64>, ns: &NormalStage, law: &ContactLaw) -> ContactForce {
    let mut f_t = -(*xi * law.k_t);
    if law.c_t != 0.0 {
        f_t -= ns.v_t * law.c_t;
    }
    let ft2 = f_t.norm_squared();
    let limit2 = law.mu * law.mu * ns.f_n.norm_squared();
    let truncated = ft2 > limit2;
    if truncated {
        f_t *= (limit2 / ft2).sqrt();
        *xi = f_t * (-1.0 / law.k_t);
    }
    ns.with_tangential(f_t, truncated && law.mu > 0.0)
}

/// Whether a contact lies on the cylindrical side of a particle (spine parameter strictly inside
/// `(-h, h)`) rather than on one of its caps.
#[inline]
pub fn is_side_contact(s: f64, h: f64) -> bool {
    s > -h && s < h
}

#[cfg(test)]
mod tests {
    use super::*;

    fn spheres(gap: f64) -> PairKinematics {
        PairKinematics {
            branch: Vector3::new(1.0 - gap, 0.0, 0.0),
            dv: Vector3::zeros(),
            u_i: Vector3::z(),
            u_j: Vector3::z(),
            h_i: 0.0,
            h_j: 0.0,
            rad_i: 0.5,
            rad_j: 0.5,
            w_i: Vector3::zeros(),
            w_j: Vector3::zeros(),
        }
    }

    #[test]
    fn overlapping_spheres_repel_along_the_centre_line() {
        let law = ContactLaw::from(&SimParams::default());
        let mut xi = Vector3::zeros();
        let c = contact_force(&spheres(0.01), &law, &mut xi).unwrap();
        assert!((c.overlap - 0.01).abs() < 1e-15);
        assert!((c.force() - Vector3::new(0.01, 0.0, 0.0)).norm() < 1e-15);
        assert!(c.torque_i().norm() < 1e-18);
        let mut xi = Vector3::new(0.0, 1.0, 0.0);
        assert!(contact_force(&spheres(-0.01), &law, &mut xi).is_none());
        assert_eq!(xi, Vector3::zeros(), "an open contact forgets its history");
    }

    #[test]
    fn coulomb_truncation_keeps_the_spring_consistent() {
        let law = ContactLaw::from(&SimParams {
            mu: 0.5,
            ..Default::default()
        });
        let mut xi = Vector3::new(0.0, 1.0, 0.0);
        let c = contact_force(&spheres(0.01), &law, &mut xi).unwrap();
        assert!(c.sliding);
        assert!((c.f_t.norm() - 0.5 * c.f_n.norm()).abs() < 1e-15);
        assert!((xi * law.k_t + c.f_t).norm() < 1e-15);
    }

    #[test]
    fn side_and_end() {
        assert!(is_side_contact(0.2, 0.5));
        assert!(!is_side_contact(0.5, 0.5));
        assert!(!is_side_contact(0.0, 0.0));
    }
}
