//! The linear visco-elastic contact law with a tangential history spring and Coulomb friction.
//!
//! For particles i, j with spine closest points `p_i`, `p_j` (minimum image), distance
//! `r = |p_i - p_j|`, overlap `delta = (D_i + D_j)/2 - r > 0`, normal `n = (p_i - p_j)/r`
//! (from j to i) and contact point `c = p_j + n (D_j/2 - delta/2)`:
//!
//! - `v_rel = (v_i + w_i x a_i) - (v_j + w_j x a_j)`, `a_i = c - r_i`, `a_j = c - r_j`;
//!   `v_n = (v_rel . n) n`, `v_t = v_rel - v_n`;
//! - `f_n = k_n delta n - c_n v_n` (not clipped), computed as `f n` with the signed
//!   magnitude `f = k_n delta - c_n (v_rel . n)` ([`ContactForce::normal_force`]);
//! - history: `xi` is projected on the tangent plane and rescaled to its old length, then
//!   `xi += v_t dt`; `f_t = -k_t xi - c_t v_t`;
//! - Coulomb: if `|f_t| > mu |f_n|` (taken as `mu |f|`), `f_t = mu |f_n| f_t/|f_t|` and
//!   `xi = -f_t/k_t`;
//! - i receives `f = f_n + f_t` and torque `a_i x f`, j receives `-f` and `a_j x (-f)`.
//!
//! When the pair does not overlap its history is forgotten (`xi = 0`).

use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

use crate::geometry::closest_points_segment_segment_rel;
use crate::lanes::{F, M, V3};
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
    /// Normal force on i along `normal`, `k_n delta - c_n (v_rel . n)` (negative when the
    /// damping pulls the particles together); the vector is [`ContactForce::f_n`].
    pub normal_force: f64,
    /// Tangential force on i.
    pub f_t: Vector3<f64>,
    /// Whether the Coulomb limit truncated the spring this step (never for `mu = 0`, where
    /// there is no tangential force at all).
    pub sliding: bool,
}

impl ContactForce {
    /// Normal force on i, `normal_force n` (the vector the law adds).
    #[inline]
    pub fn f_n(&self) -> Vector3<f64> {
        normal_force_vector(&self.normal, self.normal_force)
    }

    /// Total force on i, `f_n + f_t`.
    #[inline]
    pub fn force(&self) -> Vector3<f64> {
        self.f_n() + self.f_t
    }

    /// Lever arm `a_j = c - r_j` of j's minimum image, from the branch vector `d_ij`.
    #[inline]
    pub fn lever_j(&self, branch: &Vector3<f64>) -> Vector3<f64> {
        lever_j_of(&self.lever_i, branch)
    }

    /// Torque on i, `a_i x f`.
    #[inline]
    pub fn torque_i(&self) -> Vector3<f64> {
        torque_i_of(&self.lever_i, &self.force())
    }

    /// Torque on j, `a_j x (-f)`, from the branch vector `d_ij`.
    #[inline]
    pub fn torque_j(&self, branch: &Vector3<f64>) -> Vector3<f64> {
        torque_j_of(&self.lever_j(branch), &self.force())
    }
}

/// The normal force on i as a vector, `f n`, from its magnitude `f` along the unit normal `n`
/// (the law's [`ContactForce::f_n`] and the record's [`super::Contact::f_n`]).
#[inline]
pub(super) fn normal_force_vector(normal: &Vector3<f64>, normal_force: f64) -> Vector3<f64> {
    normal * normal_force
}

/// Lever arm `a_j = a_i + d_ij` of j's minimum image, from i's lever arm and the branch vector.
#[inline]
pub(super) fn lever_j_of(lever_i: &Vector3<f64>, branch: &Vector3<f64>) -> Vector3<f64> {
    lever_i + branch
}

/// Torque on i, `a_i x f`, of the force `f` on i.
#[inline]
pub(super) fn torque_i_of(lever_i: &Vector3<f64>, force: &Vector3<f64>) -> Vector3<f64> {
    lever_i.cross(force)
}

/// Torque on j, `a_j x (-f)`, of the force `f` on i (j receives `-f`).
#[inline]
pub(super) fn torque_j_of(lever_j: &Vector3<f64>, force: &Vector3<f64>) -> Vector3<f64> {
    lever_j.cross(&(-force))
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
/// (`(0, 0)` for spheres): [`contact_law_lanes`] with one lane. A pair whose distance or
/// reach is NaN does not touch (`None`, history cleared), as the force passes treat it.
#[inline(always)]
pub fn contact_force_at(
    k: &PairKinematics,
    s: f64,
    t: f64,
    law: &ContactLaw,
    xi: &mut Vector3<f64>,
) -> Option<ContactForce> {
    let pairs = PairLanes::<1> {
        branch: k.branch.into(),
        dv: k.dv.into(),
        u_i: k.u_i.into(),
        u_j: k.u_j.into(),
        h_i: F([k.h_i]),
        h_j: F([k.h_j]),
        rad_i: F([k.rad_i]),
        rad_j: F([k.rad_j]),
        w_i: k.w_i.into(),
        w_j: k.w_j.into(),
        s: F([s]),
        t: F([t]),
    };
    let mut x = V3::from(*xi);
    let out = contact_law_lanes::<1, false>(&pairs, law, &mut x);
    *xi = x.at(0);
    out.geometry.touching.0[0].then(|| out.contact(0))
}

/// `L` pairs for [`contact_law_lanes`]: the fields of [`PairKinematics`] in lanes, plus the
/// spine parameters `s`, `t` of the closest points.
#[derive(Debug, Clone, Copy)]
pub struct PairLanes<const L: usize> {
    /// Minimum-image branch vectors `r_i - r_j`.
    pub branch: V3<L>,
    /// `v_i - v_j` with the Lees-Edwards jump of j's image.
    pub dv: V3<L>,
    /// Spine axes of i.
    pub u_i: V3<L>,
    /// Spine axes of j.
    pub u_j: V3<L>,
    /// Spine half-lengths of i.
    pub h_i: F<L>,
    /// Spine half-lengths of j.
    pub h_j: F<L>,
    /// Radii of i.
    pub rad_i: F<L>,
    /// Radii of j.
    pub rad_j: F<L>,
    /// Angular velocities of i.
    pub w_i: V3<L>,
    /// Angular velocities of j.
    pub w_j: V3<L>,
    /// Spine parameters of the closest points on i.
    pub s: F<L>,
    /// Spine parameters of the closest points on j.
    pub t: F<L>,
}

impl<const L: usize> Default for PairLanes<L> {
    #[inline(always)]
    fn default() -> Self {
        let (v, f) = (V3::zeros(), F::splat(0.0));
        PairLanes {
            branch: v,
            dv: v,
            u_i: v,
            u_j: v,
            h_i: f,
            h_j: f,
            rad_i: f,
            rad_j: f,
            w_i: v,
            w_j: v,
            s: f,
            t: f,
        }
    }
}

/// What [`contact_law_lanes`] gives for `L` pairs: its first half's [`LawGeometry`] (whether
/// each pair touches, the normal, the overlap, the levers, the normal force) and the second
/// half's forces (a lane that does not touch holds values of no meaning, but for
/// `geometry.touching`).
#[derive(Debug, Clone, Copy)]
pub struct LawLanes<const L: usize> {
    /// The contacts' geometry, relative motion and normal force.
    pub geometry: LawGeometry<L>,
    /// Whether the Coulomb limit truncated the spring.
    pub sliding: M<L>,
    /// Tangential forces on i.
    pub f_t: V3<L>,
    /// Total forces on i, `f_n + f_t`.
    pub force: V3<L>,
    /// Torques on i, `a_i x f`.
    pub torque_i: V3<L>,
    /// Torques on j, `a_j x (-f)`.
    pub torque_j: V3<L>,
}

impl<const L: usize> LawLanes<L> {
    /// Lane `l` as a [`ContactForce`].
    #[inline(always)]
    pub fn contact(&self, l: usize) -> ContactForce {
        let g = &self.geometry;
        ContactForce {
            s_i: g.s.at(l),
            s_j: g.t.at(l),
            normal: g.normal.at(l),
            overlap: g.overlap.at(l),
            lever_i: g.lever_i.at(l),
            normal_force: g.normal_force.at(l),
            f_t: self.f_t.at(l),
            sliding: self.sliding.0[l],
        }
    }
}

/// The closest point on j's spine relative to i's centre and the separation `p_i - p_j` of
/// the closest points, for branch vectors `b = r_i - r_j` and the spine parameters `s`, `t`
/// of the closest points: `p_j = u_j t - b`, `p_i - p_j = u_i s - p_j` (r_j sits at `-b`). A
/// point pair (both half-lengths zero) takes the centre line directly; `POINTS` (every
/// particle a sphere) skips the products. The law's geometry, and the force passes' overlap
/// test uses it too, so that both find the same distance (computed once when inlined together).
#[inline(always)]
pub fn closest_separation<const L: usize, const POINTS: bool>(
    b: &V3<L>,
    u_i: &V3<L>,
    h_i: F<L>,
    s: F<L>,
    u_j: &V3<L>,
    h_j: F<L>,
    t: F<L>,
) -> (V3<L>, V3<L>) {
    if POINTS {
        (-*b, *b)
    } else {
        let zero = F::splat(0.0);
        let points = h_i.eq(zero) & h_j.eq(zero);
        let pj = *u_j * t - *b;
        let sep = *u_i * s - pj;
        (V3::select(points, -*b, pj), V3::select(points, *b, sep))
    }
}

/// The contact law (the module's equations) for `L` pairs at once, updating their histories
/// `xi` in place and clearing those of the pairs that do not touch.
///
/// Branch-free ([`crate::lanes`]): every alternative of the law (an empty history, the
/// Coulomb truncation) is computed and one selected, so that the lanes vectorise; only the
/// centre line of spines touching exactly is computed just for a batch with such a lane
/// (one well-predicted branch), and each lane gives the bits of this function with one lane
/// ([`contact_force_at`]) on any instruction set. `POINTS` skips the closest-point products
/// when every particle is a sphere (the caller knows; a sphere pair gives the same values
/// either way). The friction branches depend on `law` only.
#[inline(always)]
pub fn contact_law_lanes<const L: usize, const POINTS: bool>(
    p: &PairLanes<L>,
    law: &ContactLaw,
    xi: &mut V3<L>,
) -> LawLanes<L> {
    contact_forces_lanes(&contact_geometry_lanes::<L, POINTS>(p, law, xi), law, xi)
}

/// The first half of [`contact_law_lanes`]: for `L` pairs, the contact's geometry, the
/// relative motion at it, the normal force and the history rotated and loaded (the spring
/// before the Coulomb truncation). A pass may hold it while it begins another batch (the
/// halves of the law of two batches are independent work; the halves are cut so that each
/// has one root and division of the normal or the spring's rotation, and the other the
/// Coulomb truncation's).
#[derive(Debug, Clone, Copy)]
pub struct LawGeometry<const L: usize> {
    /// Whether the pair overlaps.
    pub touching: M<L>,
    /// Unit normals from j to i.
    pub normal: V3<L>,
    /// Overlaps.
    pub overlap: F<L>,
    /// Lever arms `a_i`.
    pub lever_i: V3<L>,
    /// Lever arms `a_j = a_i + d_ij`.
    pub lever_j: V3<L>,
    /// Tangential relative velocities.
    pub v_t: V3<L>,
    /// Normal forces on i along the normals ([`ContactForce::normal_force`]).
    pub normal_force: F<L>,
    /// The histories rotated into the tangent planes and loaded by `v_t dt` (zero without
    /// friction), before the Coulomb truncation.
    pub spring: V3<L>,
    /// Spine parameters the law was given.
    pub s: F<L>,
    /// Spine parameters the law was given.
    pub t: F<L>,
}

/// The first half of [`contact_law_lanes`] ([`LawGeometry`]) for `L` pairs with histories `xi`.
#[inline(always)]
pub fn contact_geometry_lanes<const L: usize, const POINTS: bool>(p: &PairLanes<L>, law: &ContactLaw, xi: &V3<L>) -> LawGeometry<L> {
    let zero = F::splat(0.0);
    let b = p.branch;
    let (p_j, sep) = closest_separation::<L, POINTS>(&b, &p.u_i, p.h_i, p.s, &p.u_j, p.h_j, p.t);
    let r2 = sep.dot(&sep);
    let reach = p.rad_i + p.rad_j;
    let touching = r2.lt(reach * reach);
    let r = r2.sqrt();
    // Spines touching exactly: the centre line, then any direction (for spheres the centre
    // line is the separation, so only the last is left). The centre line's root and
    // divisions only when a lane needs them (almost never): the same normals.
    let apart = r.gt(zero);
    let normal = sep * (1.0 / r);
    let normal = if POINTS {
        V3::select(apart, normal, V3::splat(1.0, 0.0, 0.0))
    } else if apart.all() {
        normal
    } else {
        let bn = b.dot(&b).sqrt();
        let fallback = V3::select(bn.gt(zero), b / bn, V3::splat(1.0, 0.0, 0.0));
        V3::select(apart, normal, fallback)
    };
    let overlap = reach - r;
    let contact = p_j + normal * (p.rad_j - 0.5 * overlap);
    let lever_i = contact;
    let lever_j = contact + b;
    let v_rel = p.dv + p.w_i.cross(&lever_i) - p.w_j.cross(&lever_j);
    let vn = v_rel.dot(&normal);
    let v_t = v_rel - normal * vn;
    let normal_force = law.k_n * overlap - law.c_n * vn;
    let spring = if law.mu != 0.0 {
        // The history rotated into the tangent plane (its length kept), loaded by v_t dt.
        let x0 = *xi;
        let len2 = x0.dot(&x0);
        let proj = x0 - normal * x0.dot(&normal);
        let p2 = proj.dot(&proj);
        let rotated = V3::select(p2.gt(zero), proj * (len2 / p2).sqrt(), V3::zeros());
        V3::select(len2.gt(zero), rotated, x0) + v_t * law.dt
    } else {
        V3::zeros()
    };
    LawGeometry {
        touching,
        normal,
        overlap,
        lever_i,
        lever_j,
        v_t,
        normal_force,
        spring,
        s: p.s,
        t: p.t,
    }
}

/// The second half of [`contact_law_lanes`]: the tangential force and its Coulomb truncation,
/// the forces and the torques of pairs of geometry `g`; sets their histories `xi` (zero for
/// the pairs that do not touch).
#[inline(always)]
pub fn contact_forces_lanes<const L: usize>(g: &LawGeometry<L>, law: &ContactLaw, xi: &mut V3<L>) -> LawLanes<L> {
    let LawGeometry {
        touching,
        normal,
        lever_i,
        lever_j,
        v_t,
        normal_force,
        spring: x1,
        ..
    } = *g;
    let f_n = normal * normal_force;
    let (f_t, x, sliding) = if law.mu != 0.0 {
        // The tangential force, truncated at the Coulomb limit (with the spring).
        let mut f_t = -(x1 * law.k_t);
        if law.c_t != 0.0 {
            f_t = f_t - v_t * law.c_t;
        }
        let ft2 = f_t.dot(&f_t);
        let limit2 = law.mu * law.mu * (normal_force * normal_force);
        let truncated = ft2.gt(limit2);
        let f_t = V3::select(truncated, f_t * (limit2 / ft2).sqrt(), f_t);
        (f_t, V3::select(truncated, f_t * (-1.0 / law.k_t), x1), truncated)
    } else {
        // Frictionless: the Coulomb limit is zero, so the spring and its force are zero.
        (V3::zeros(), V3::zeros(), M::splat(false))
    };
    *xi = V3::select(touching, x, V3::zeros());
    let force = f_n + f_t;
    LawLanes {
        geometry: *g,
        sliding,
        f_t,
        force,
        torque_i: lever_i.cross(&force),
        torque_j: lever_j.cross(&(-force)),
    }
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
        assert!((c.f_t.norm() - 0.5 * c.f_n().norm()).abs() < 1e-15);
        assert!((xi * law.k_t + c.f_t).norm() < 1e-15);
    }

    /// Puts pair `k` in lane `l` of `lanes`, with the spine parameters of its closest points,
    /// which it returns.
    fn set_lane<const L: usize>(lanes: &mut PairLanes<L>, l: usize, k: &PairKinematics) -> (f64, f64) {
        let (s, t) = closest_points_segment_segment_rel(&k.branch, &k.u_i, k.h_i, &k.u_j, k.h_j);
        lanes.branch.set(l, &k.branch);
        lanes.dv.set(l, &k.dv);
        lanes.u_i.set(l, &k.u_i);
        lanes.u_j.set(l, &k.u_j);
        lanes.w_i.set(l, &k.w_i);
        lanes.w_j.set(l, &k.w_j);
        (lanes.h_i.0[l], lanes.h_j.0[l]) = (k.h_i, k.h_j);
        (lanes.rad_i.0[l], lanes.rad_j.0[l]) = (k.rad_i, k.rad_j);
        (lanes.s.0[l], lanes.t.0[l]) = (s, t);
        (s, t)
    }

    /// Spines that cross (their closest points one point) take the centre line as the
    /// normal, and the x axis when the centres coincide too: for one pair, and in a lane
    /// among lanes whose spines are apart (the law computes the centre line only then).
    #[test]
    fn crossing_spines_take_the_centre_line_then_the_x_axis() {
        let law = ContactLaw::from(&SimParams::default());
        let pair = |branch: Vector3<f64>| PairKinematics {
            branch,
            dv: Vector3::zeros(),
            u_i: Vector3::x(),
            u_j: Vector3::y(),
            h_i: 0.5,
            h_j: 0.5,
            rad_i: 0.5,
            rad_j: 0.5,
            w_i: Vector3::zeros(),
            w_j: Vector3::zeros(),
        };
        // Spine i at s = -0.2 meets spine j at t = -0.3: r_i - 0.2 x = r_i - b - 0.3 y.
        let b = Vector3::new(0.2, -0.3, 0.0);
        let apart = pair(Vector3::new(0.1, 0.2, 0.6));
        for (k, want) in [(pair(b), b / b.norm()), (pair(Vector3::zeros()), Vector3::x())] {
            let c = contact_force(&k, &law, &mut Vector3::zeros()).unwrap();
            assert!((c.normal - want).norm() < 1e-15, "{:?} against {want:?}", c.normal);
            assert!((c.overlap - 1.0).abs() < 1e-15);
            let mut lanes = PairLanes::<4>::default();
            for (l, p) in [&apart, &k, &apart, &apart].into_iter().enumerate() {
                set_lane(&mut lanes, l, p);
            }
            let out = contact_law_lanes::<4, false>(&lanes, &law, &mut V3::zeros());
            assert_eq!(out.geometry.normal.at(1), c.normal);
            let a = contact_force(&apart, &law, &mut Vector3::zeros()).unwrap();
            assert_eq!(out.geometry.normal.at(0), a.normal);
            assert!(a.normal.dot(&want).abs() < 0.9, "the apart pair's normal is another");
        }
    }

    /// Random pairs near contact, with the cases the law selects between: spines touching
    /// exactly, empty histories, histories along the normal, sliding and sticking, spheres.
    fn random_pair(rng: &mut impl rand::Rng, case: usize) -> (PairKinematics, Vector3<f64>) {
        fn unit(rng: &mut impl rand::Rng) -> Vector3<f64> {
            let v = Vector3::new(
                rng.random::<f64>() - 0.5,
                rng.random::<f64>() - 0.5,
                rng.random::<f64>() - 0.5,
            );
            v / v.norm()
        }
        let h = if case % 5 == 0 { 0.0 } else { 0.5 };
        let u_i = unit(rng);
        let u_j = unit(rng);
        let mut branch = unit(rng) * (0.6 + 0.8 * rng.random::<f64>());
        if case % 7 == 3 {
            branch = Vector3::zeros();
        }
        let kin = PairKinematics {
            branch,
            dv: unit(rng) * rng.random::<f64>() * 0.1,
            u_i,
            u_j,
            h_i: h,
            h_j: h,
            rad_i: 0.5,
            rad_j: 0.7,
            w_i: unit(rng) * 0.05,
            w_j: unit(rng) * 0.05,
        };
        let xi = match case % 4 {
            0 => Vector3::zeros(),
            1 => branch * 0.01,
            _ => unit(rng) * rng.random::<f64>() * 0.05,
        };
        (kin, xi)
    }

    #[test]
    fn eight_lanes_give_the_bits_of_one_pair_at_a_time() {
        use rand::SeedableRng;
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
        for (mu, c_t) in [(1.0, 0.0), (0.1, 0.02), (0.0, 0.0)] {
            let law = ContactLaw::from(&SimParams {
                mu,
                c_t,
                ..Default::default()
            });
            let mut touching = 0;
            for batch in 0..200 {
                let pairs: Vec<_> = (0..8).map(|l| random_pair(&mut rng, batch * 8 + l)).collect();
                let mut lanes = PairLanes::<8>::default();
                let mut xi = V3::<8>::zeros();
                let mut st = Vec::new();
                for (l, (k, x)) in pairs.iter().enumerate() {
                    st.push(set_lane(&mut lanes, l, k));
                    xi.set(l, x);
                }
                let out = contact_law_lanes::<8, false>(&lanes, &law, &mut xi);
                for (l, (k, x)) in pairs.iter().enumerate() {
                    let mut x1 = *x;
                    let one = contact_force_at(k, st[l].0, st[l].1, &law, &mut x1);
                    let bits = |v: Vector3<f64>| v.map(f64::to_bits);
                    assert_eq!(bits(xi.at(l)), bits(x1), "history of lane {l}");
                    assert_eq!(out.geometry.touching.0[l], one.is_some());
                    if let Some(c) = one {
                        touching += 1;
                        let w = out.contact(l);
                        assert_eq!(bits(w.force()), bits(c.force()));
                        assert_eq!(bits(w.torque_i()), bits(c.torque_i()));
                        assert_eq!(bits(out.torque_j.at(l)), bits(c.torque_j(&k.branch)));
                        assert_eq!(bits(out.force.at(l)), bits(c.force()));
                        assert_eq!(w.sliding, c.sliding);
                        assert_eq!(w.overlap.to_bits(), c.overlap.to_bits());
                    }
                }
            }
            assert!(touching > 400, "{touching} of 1600 pairs touch: too few to test");
        }
    }

    #[test]
    fn side_and_end() {
        assert!(is_side_contact(0.2, 0.5));
        assert!(!is_side_contact(0.5, 0.5));
        assert!(!is_side_contact(0.0, 0.0));
    }
}
