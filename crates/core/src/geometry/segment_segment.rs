//! Closest points between two line segments (the spines of two spherocylinders).
//!
//! A segment is given by its centre `c`, a direction `u` (unit length, or close to it) and a
//! half-length `h >= 0`; its points are `c + s u` with `s in [-h, h]`. A zero half-length is a
//! point, so spheres (AR = 0) need no special case.

use nalgebra::Vector3;

use crate::lanes::{F, V3};

/// Squared sine of the angle between two spines below which they are treated as parallel and the
/// overlap-midpoint rule of MODEL.md is used: an angle below about 1e-7 rad, the rounding level
/// of unit axes computed from quaternions. Within it the midpoint distance exceeds the true
/// minimum by at most `angle x overlap length`.
pub const PARALLEL_SIN2_TOLERANCE: f64 = 1e-14;

/// Spine parameters `(s, t)` of the closest points `c1 + s u1` and `c2 + t u2`.
///
/// The minimiser of `|c1 + s u1 - c2 - t u2|^2` over `s in [-h1, h1]`, `t in [-h2, h2]`,
/// following the clamped-line construction (Ericson, Real-Time Collision Detection, 5.1.9).
/// The directions must have unit length (to rounding). When the spines are parallel the closest
/// pair is not unique: `s` is then the midpoint of the overlap of segment 1 with the projection
/// of segment 2 on its line (or the nearest end of segment 1 when the projections do not overlap)
/// and `t` the matching point of segment 2, so that side-by-side contacts carry no spurious
/// torque.
#[inline]
pub fn closest_points_segment_segment(
    c1: &Vector3<f64>,
    u1: &Vector3<f64>,
    h1: f64,
    c2: &Vector3<f64>,
    u2: &Vector3<f64>,
    h2: f64,
) -> (f64, f64) {
    let d = c1 - c2;
    closest_points_segment_segment_rel(&d, u1, h1, u2, h2)
}

/// [`closest_points_segment_segment`] with the centre separation `d = c1 - c2` given directly
/// (the minimum-image branch vector in a periodic box).
#[inline(always)]
pub fn closest_points_segment_segment_rel(
    d: &Vector3<f64>,
    u1: &Vector3<f64>,
    h1: f64,
    u2: &Vector3<f64>,
    h2: f64,
) -> (f64, f64) {
    let (s, t) = closest_points_segment_segment_lanes::<1>(
        &(*d).into(),
        &(*u1).into(),
        F([h1]),
        &(*u2).into(),
        F([h2]),
    );
    (s.at(0), t.at(0))
}

/// [`closest_points_segment_segment_rel`] for `L` pairs at once ([`crate::lanes`]).
/// Branch-free (both the general and the parallel answers are computed and one is selected)
/// so that the lanes vectorise; every lane gives the bits the one-pair function gives, which is
/// this function with one lane.
#[inline(always)]
pub fn closest_points_segment_segment_lanes<const L: usize>(
    d: &V3<L>,
    u1: &V3<L>,
    h1: F<L>,
    u2: &V3<L>,
    h2: F<L>,
) -> (F<L>, F<L>) {
    let b = u1.dot(u2);
    let c = u1.dot(d);
    let f = u2.dot(d);
    let denom = 1.0 - b * b;
    // General case: clamp s on the free optimum, then t, then s again if t was clamped.
    let s0 = ((b * f - c) / denom).clamp_sym(h1);
    let t_free = b * s0 + f;
    let t_gen = t_free.clamp_sym(h2);
    let s1 = (b * t_gen - c).clamp_sym(h1);
    let s_gen = F::select(t_gen.ne(t_free), s1, s0);
    // Parallel spines: the midpoint of the overlap of segment 1 with the projection of
    // segment 2's ends on line 1, or the nearest end of segment 1 without overlap.
    let half = (b * h2).abs();
    let lo = (-c - half).max(-h1);
    let hi = (-c + half).min(h1);
    let s_par = F::select(lo.le(hi), 0.5 * (lo + hi), (-c).clamp_sym(h1));
    let t_par = (b * s_par + f).clamp_sym(h2);
    let parallel = denom.le(F::splat(PARALLEL_SIN2_TOLERANCE));
    (
        F::select(parallel, s_par, s_gen),
        F::select(parallel, t_par, t_gen),
    )
}

/// Distance between two segments, from [`closest_points_segment_segment_rel`].
#[inline]
pub fn distance_segment_segment_rel(
    d: &Vector3<f64>,
    u1: &Vector3<f64>,
    h1: f64,
    u2: &Vector3<f64>,
    h2: f64,
) -> f64 {
    let (s, t) = closest_points_segment_segment_rel(d, u1, h1, u2, h2);
    (d + s * u1 - t * u2).norm()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn v(x: f64, y: f64, z: f64) -> Vector3<f64> {
        Vector3::new(x, y, z)
    }

    #[test]
    fn crossing_segments_meet_at_their_centres() {
        let (s, t) = closest_points_segment_segment(
            &v(0.0, 0.0, 0.5),
            &v(1.0, 0.0, 0.0),
            1.0,
            &v(0.0, 0.0, 0.0),
            &v(0.0, 1.0, 0.0),
            1.0,
        );
        assert_eq!((s, t), (0.0, 0.0));
    }

    #[test]
    fn parallel_side_by_side_takes_overlap_midpoint() {
        // Segment 2 spans x in [0.5, 2.5], segment 1 spans [-1, 1]: overlap [0.5, 1].
        let (s, t) = closest_points_segment_segment(
            &v(0.0, 0.0, 0.0),
            &v(1.0, 0.0, 0.0),
            1.0,
            &v(1.5, 1.0, 0.0),
            &v(-1.0, 0.0, 0.0),
            1.0,
        );
        assert!((s - 0.75).abs() < 1e-15);
        assert!((t - 0.75).abs() < 1e-15, "t = {t}");
    }

    #[test]
    fn collinear_disjoint_segments_use_facing_ends() {
        let (s, t) = closest_points_segment_segment(
            &v(0.0, 0.0, 0.0),
            &v(0.0, 0.0, 1.0),
            1.0,
            &v(0.0, 0.0, 3.0),
            &v(0.0, 0.0, 1.0),
            0.5,
        );
        assert_eq!((s, t), (1.0, -0.5));
    }

    #[test]
    fn points_are_segments_of_zero_length() {
        let (s, t) = closest_points_segment_segment(
            &v(0.3, 0.0, 0.0),
            &v(0.0, 0.0, 1.0),
            0.0,
            &v(0.0, 0.0, 0.0),
            &v(1.0, 0.0, 0.0),
            1.0,
        );
        assert_eq!((s, t), (0.0, 0.3));
    }
}
