//! Contacts between spherocylinders: the force law, its history, side/end classification.

mod force_law;
mod record;

pub use force_law::{
    ContactForce, ContactLaw, LawLanes, PairKinematics, PairLanes, contact_force,
    closest_separation, contact_force_at, contact_forces_lanes, contact_geometry_lanes, contact_law_lanes, LawGeometry, is_side_contact,
};
pub use record::{CONTACT_FIELDS, Contact, ContactColumn, contact_columns};
