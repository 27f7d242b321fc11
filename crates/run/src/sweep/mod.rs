//! Sweeps: the points of a sweep file (the Cartesian product of lists of parameters, or a
//! union of grids), one run file per point plus one summary table; finished points are skipped
//! on restart and interrupted ones resumed from their checkpoints.

mod run;
mod spec;

#[cfg(feature = "gpu")]
pub use run::run_batched;
pub use run::{
    Cell, PointStatus, point_verdict, run_point, run_sweep, summary_table, sweep_points,
    write_summary,
};
pub use spec::{
    GridSpec, SweepPoint, SweepSpec, config_difference, existing_differs, expand, parse_sweep,
    planned_particle_steps, read_sweep,
};
