//! The simulation box: periodic in x (flow) and z (vorticity), Lees-Edwards in y (gradient).

mod lees_edwards;

pub use lees_edwards::{
    Image, LeesEdwardsBox, MAX_BOX_LENGTH, triclinic_cell, triclinic_tilt, unwrap_position,
    wrap_into_cell,
};
