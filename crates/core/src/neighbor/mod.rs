//! Neighbour search: a cell list to find candidates in O(N), a Verlet list with a skin.

mod cell_list;
mod verlet;

pub use cell_list::{CellList, cell_dims, max_cells, morton_code, morton_order};
pub use verlet::NeighborList;
pub(crate) use verlet::{TOUCHING, asleep};
