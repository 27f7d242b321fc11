//! Spine closest points against parry's segment-segment query.

use nalgebra::Vector3;
use parry3d_f64::math::Pose;
use parry3d_f64::query::closest_points::closest_points_segment_segment_with_locations;
use parry3d_f64::shape::Segment;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use spherocyl_core::geometry::closest_points_segment_segment;

/// Distance between segments `a0 a1` and `b0 b1`: ours and parry's.
fn both(a0: Vector3<f64>, a1: Vector3<f64>, b0: Vector3<f64>, b1: Vector3<f64>) -> (f64, f64) {
    let seg = |p: Vector3<f64>, q: Vector3<f64>| {
        let c = 0.5 * (p + q);
        let h = 0.5 * (q - p).norm();
        let u = if h > 0.0 {
            (q - p) / (2.0 * h)
        } else {
            Vector3::z()
        };
        (c, u, h)
    };
    let (c1, u1, h1) = seg(a0, a1);
    let (c2, u2, h2) = seg(b0, b1);
    let (s, t) = closest_points_segment_segment(&c1, &u1, h1, &c2, &u2, h2);
    assert!(
        s.abs() <= h1 && t.abs() <= h2,
        "parameters outside the segments"
    );
    let ours = ((c1 + s * u1) - (c2 + t * u2)).norm();

    let s1 = Segment::new(a0.into(), a1.into());
    let s2 = Segment::new(b0.into(), b1.into());
    let (l1, l2) = closest_points_segment_segment_with_locations(&Pose::IDENTITY, &s1, &s2);
    let theirs = (s1.point_at(&l1) - s2.point_at(&l2)).length();
    (ours, theirs)
}

/// Same distance to 1e-12, relative to the larger of the distance and the segments' scale (1).
fn assert_same(case: &str, a0: [f64; 3], a1: [f64; 3], b0: [f64; 3], b1: [f64; 3]) {
    let v = |a: [f64; 3]| Vector3::from(a);
    let (ours, theirs) = both(v(a0), v(a1), v(b0), v(b1));
    assert!(
        (ours - theirs).abs() <= 1e-12 * theirs.max(1.0),
        "{case}: ours {ours}, parry {theirs}"
    );
}

#[test]
fn random_segment_pairs_match_parry() {
    let mut rng = ChaCha8Rng::seed_from_u64(42);
    let mut p = || {
        Vector3::new(
            rng.random_range(-1.0..1.0),
            rng.random_range(-1.0..1.0),
            rng.random_range(-1.0..1.0),
        )
    };
    let mut worst = 0.0_f64;
    for k in 0..100_000 {
        let (a0, mut a1, b0, mut b1) = (p(), p(), p(), p());
        // Every tenth pair has a point-like spine (AR = 0), every twentieth two.
        if k % 10 == 0 {
            a1 = a0;
        }
        if k % 20 == 0 {
            b1 = b0;
        }
        let (ours, theirs) = both(a0, a1, b0, b1);
        let err = (ours - theirs).abs() / theirs.max(1.0);
        worst = worst.max(err);
        assert!(err <= 1e-12, "pair {k}: ours {ours}, parry {theirs}");
    }
    assert!(worst < 1e-12);
}

#[test]
fn special_configurations_match_parry() {
    // Parallel, overlapping projections, offset sideways.
    assert_same(
        "parallel",
        [0.0, 0.0, 0.0],
        [2.0, 0.0, 0.0],
        [1.0, 1.0, 0.0],
        [3.0, 1.0, 0.0],
    );
    assert_same(
        "antiparallel",
        [0.0, 0.0, 0.0],
        [2.0, 0.0, 0.0],
        [3.0, 0.5, 0.2],
        [1.0, 0.5, 0.2],
    );
    assert_same(
        "parallel disjoint",
        [0.0, 0.0, 0.0],
        [1.0, 0.0, 0.0],
        [2.0, 1.0, 0.0],
        [3.0, 1.0, 0.0],
    );
    // Collinear, overlapping and disjoint.
    assert_same(
        "collinear overlapping",
        [0.0, 0.0, 0.0],
        [2.0, 0.0, 0.0],
        [1.0, 0.0, 0.0],
        [3.0, 0.0, 0.0],
    );
    assert_same(
        "collinear disjoint",
        [0.0, 0.0, 0.0],
        [1.0, 0.0, 0.0],
        [1.5, 0.0, 0.0],
        [3.0, 0.0, 0.0],
    );
    // Crossing (distance 0) and skew crossing at a distance.
    assert_same(
        "crossing",
        [-1.0, 0.0, 0.0],
        [1.0, 0.0, 0.0],
        [0.0, -1.0, 0.0],
        [0.0, 1.0, 0.0],
    );
    assert_same(
        "skew",
        [-1.0, 0.0, 0.0],
        [1.0, 0.0, 0.0],
        [0.0, -1.0, 0.7],
        [0.3, 1.0, 0.7],
    );
    // Touching: an end point lying on the other segment, and end to end.
    assert_same(
        "T junction",
        [-1.0, 0.0, 0.0],
        [1.0, 0.0, 0.0],
        [0.2, 0.0, 0.0],
        [0.2, 1.0, 0.0],
    );
    assert_same(
        "end to end",
        [-1.0, 0.0, 0.0],
        [0.0, 0.0, 0.0],
        [0.0, 0.0, 0.0],
        [0.0, 1.0, 1.0],
    );
    // Zero length: point-point, point-segment, either order.
    assert_same(
        "points",
        [0.1, 0.2, 0.3],
        [0.1, 0.2, 0.3],
        [1.0, -1.0, 0.5],
        [1.0, -1.0, 0.5],
    );
    assert_same(
        "point-segment",
        [0.5, 0.5, 0.0],
        [0.5, 0.5, 0.0],
        [0.0, 0.0, 0.0],
        [2.0, 0.0, 0.0],
    );
    assert_same(
        "segment-point",
        [0.0, 0.0, 0.0],
        [2.0, 0.0, 0.0],
        [3.0, 0.5, 0.0],
        [3.0, 0.5, 0.0],
    );
    // Parallel up to the rounding of inexact coordinates, and nearly parallel (1e-6 rad, above
    // the parallel tolerance) side by side.
    let (o, d) = ([0.1, 0.2, 0.3], [0.3, 0.7, 0.11]);
    let at = |k: f64, shift: f64| {
        [
            o[0] + k * d[0] + shift,
            o[1] + k * d[1],
            o[2] + k * d[2] - shift,
        ]
    };
    assert_same(
        "parallel with rounding",
        at(0.0, 0.0),
        at(3.0, 0.0),
        at(1.0, 0.9),
        at(7.0, 0.9),
    );
    assert_same(
        "nearly parallel",
        [0.0, 0.0, 0.0],
        [2.0, 0.0, 0.0],
        [0.5, 1.0, 0.0],
        [2.5, 1.0 + 2e-6, 0.0],
    );
}
