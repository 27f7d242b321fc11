//! Contacts between spherocylinders: the force law, its history, side/end classification.

mod force_law;
mod record;

pub use force_law::{contact_force, contact_force_at, is_side_contact, ContactForce, ContactLaw, PairKinematics};
pub use record::Contact;
