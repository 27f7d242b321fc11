//! Contacts between spherocylinders: the force law, its history, side/end classification.

mod force_law;
mod record;

pub use force_law::{
    ContactForce, ContactLaw, NormalStage, PairKinematics, contact_force, contact_force_at,
    history_stage, is_side_contact, normal_stage, tangential_stage,
};
pub use record::Contact;
