//! Geometry of spherocylinders: spine-spine closest points, volume and inertia.

mod segment_segment;
mod spherocylinder;

pub use segment_segment::{
    PARALLEL_SIN2_TOLERANCE, closest_points_segment_segment, closest_points_segment_segment_lanes,
    closest_points_segment_segment_rel, distance_segment_segment_rel,
};
pub use spherocylinder::{spherocylinder_inertia, spherocylinder_volume};
