//! The run schema: every name that a run file, its checkpoint, a sweep and its summary use,
//! with the unit and meaning of each quantity. The H5MD writer and reader, `info`, the sweep
//! summary and the Python package (through `spherocyl._core.schema()`) all take their names
//! from here, and `tests/run_files.rs` holds the written files to it.
//!
//! Units are the reduced units of `spherocyl_core::units`: lengths in the small diameter
//! `D_s`, masses in the particle mass `m`, times in `sqrt(m / k_n)`; so stresses are in
//! `k_n / D_s`, energies in `k_n D_s^2`, velocities in `D_s sqrt(k_n / m)`. A unit of `1` is a
//! pure number.
//!
//! ```text
//! /h5md                     version = [1, 1]; author (name), creator (name, version)
//! /particles/all/box        dimension = 3, boundary = periodic x3;
//!     edges/{step,time,value (n, 3, 3)}: the standard triclinic cell, rows a = (Lx, 0, 0),
//!     b = (tilt, Ly, 0), c = (0, 0, Lz), tilt = the offset brought into [-Lx/2, Lx/2)
//!     (files of earlier versions: (n, 3) lengths); lees_edwards_offset/{step,time,value (n,)};
//!     lees_edwards_total_offset/{step,time,value (n,)}: offset + turns Lx, for unwrapping
//!     (absent in files of earlier versions)
//! /particles/all/<PARTICLE_ELEMENTS>/{step, time, value}   one row per snapshot
//! /observables/<SCALARS | TENSORS (n, 3, 3) | strain>/{step, time, value}   one row per sample
//! /observables/stages/<STAGE_FIELDS>/{step, time, value}   one row per compression stage
//! /contacts                 the contact network of every snapshot as one flat table:
//!     <CONTACT_FIELDS> (M,) or (M, 3), the rows of all snapshots one after the other;
//!     count/{step,time,value (n,)}: the rows of each snapshot (absent in earlier versions)
//! /parameters               config (TOML text), protocol, code_version; one group per table
//!                           with one attribute per key
//! /results                  SHEAR_RESULTS or COMPRESS_RESULTS, and RUN_ATTRIBUTES
//! ```

use std::path::{Path, PathBuf};

use crate::config::{Config, ProtocolKind};
pub use spherocyl_core::contact::CONTACT_FIELDS;
pub use spherocyl_core::protocol::{Quantity, SCALARS, TENSORS};

/// Groups, datasets and attributes of the run file.
pub mod h5 {
    /// H5MD metadata.
    pub const H5MD: &str = "h5md";
    /// The particle group (MDAnalysis reads `particles/<group>`).
    pub const PARTICLES: &str = "particles/all";
    /// The simulation box, inside [`PARTICLES`].
    pub const BOX: &str = "box";
    /// The standard triclinic cell per snapshot, rows the edge vectors
    /// ([`spherocyl_core::domain::triclinic_cell`]), inside [`BOX`].
    pub const EDGES: &str = "edges";
    /// Lees-Edwards offset per snapshot, inside [`BOX`].
    pub const OFFSET: &str = "lees_edwards_offset";
    /// Total x shift `D` of the image above per snapshot (the offset plus its whole turns,
    /// [`spherocyl_core::domain::LeesEdwardsBox::total_offset`]), inside [`BOX`]: the unwrapped
    /// position is `r + (n_x Lx + n_y D, n_y Ly, n_z Lz)` with the image counters `n`
    /// ([`spherocyl_core::domain::unwrap_position`]).
    pub const TOTAL_OFFSET: &str = "lees_edwards_total_offset";
    /// Time series of samples.
    pub const OBSERVABLES: &str = "observables";
    /// The strain of each sample, inside [`OBSERVABLES`]; written last, so that its length is
    /// the number of complete samples.
    pub const STRAIN: &str = "strain";
    /// Compression stages, inside [`OBSERVABLES`].
    pub const STAGES: &str = "stages";
    /// The contact network of every snapshot ([`CONTACT_FIELDS`] as flat datasets).
    pub const CONTACTS: &str = "contacts";
    /// The H5MD element of [`CONTACTS`] counting each snapshot's contacts.
    pub const CONTACT_COUNT: &str = "count";
    /// Configuration and code version.
    pub const PARAMETERS: &str = "parameters";
    /// The configuration as TOML text, inside [`PARAMETERS`].
    pub const CONFIG: &str = "config";
    /// Attribute of [`PARAMETERS`]: the protocol name.
    pub const PROTOCOL: &str = "protocol";
    /// Attribute of [`PARAMETERS`]: the version of the code that wrote the file.
    pub const CODE_VERSION: &str = "code_version";
    /// The results of a finished run.
    pub const RESULTS: &str = "results";
    /// Attribute of [`RESULTS`]: 1 once every result is written.
    pub const COMPLETE: &str = "complete";
    /// Attribute of a `[mean, error]` result dataset.
    pub const COLUMNS: &str = "columns";
    /// The value of [`COLUMNS`].
    pub const MEAN_ERROR: &str = "mean, standard error (block average)";
    /// Datasets of an H5MD time-dependent element.
    pub const STEP: &str = "step";
    /// See [`STEP`].
    pub const TIME: &str = "time";
    /// See [`STEP`].
    pub const VALUE: &str = "value";
}

/// `path` inside `group` (`"a/b"` from `"a"` and `"b"`).
pub fn join(group: &str, path: &str) -> String {
    format!("{group}/{path}")
}

/// Dataset `part` ([`h5::STEP`], [`h5::TIME`], [`h5::VALUE`]) of particle element `name`.
pub fn particle_path(name: &str, part: &str) -> String {
    format!("{}/{name}/{part}", h5::PARTICLES)
}

/// Dataset `part` of the box element `name` ([`h5::EDGES`], [`h5::OFFSET`],
/// [`h5::TOTAL_OFFSET`]).
pub fn box_path(name: &str, part: &str) -> String {
    format!("{}/{}/{name}/{part}", h5::PARTICLES, h5::BOX)
}

/// Dataset `part` of the sampled observable `name` (or [`h5::STRAIN`]).
pub fn observable_path(name: &str, part: &str) -> String {
    format!("{}/{name}/{part}", h5::OBSERVABLES)
}

/// Dataset `part` of the stage field `name`.
pub fn stage_path(name: &str, part: &str) -> String {
    format!("{}/{}/{name}/{part}", h5::OBSERVABLES, h5::STAGES)
}

/// The time-dependent elements of the particle group, in the order they are written.
pub const PARTICLE_ELEMENTS: [Quantity; 8] = [
    q("position", "D_s", "centre, wrapped into the box"),
    q("image", "1", "periodic image counters n: the unwrapped position is r + (n_x Lx + n_y D, n_y Ly, n_z Lz), D the box's lees_edwards_total_offset"),
    q("velocity", "D_s sqrt(k_n/m)", "lab-frame velocity, shear profile included"),
    q("orientation", "1", "unit quaternion [w, x, y, z] rotating the body z axis onto the spine axis"),
    q("angular_velocity", "sqrt(k_n/m)", "space-frame angular velocity, radians per time unit"),
    q("species", "1", "0: small (D = 1), 1: big"),
    q("diameter", "D_s", "diameter D"),
    q("length", "D_s", "spine length L (cylinder length; 0 for a sphere)"),
];

/// The fields of a compression stage, in the order they are written.
pub const STAGE_FIELDS: [Quantity; 11] = [
    q("phi", "1", "volume fraction of the stage"),
    q("compressing", "1", "1 on the compression branch, 0 on decompression"),
    q("pressure", "k_n/D_s", "pressure tr(P)/3 at the end of relaxation"),
    q("coordination_number", "1", "mean contacts per particle"),
    q("coordination_number_no_rattlers", "1", "mean contacts per particle without rattlers"),
    q("rattlers", "1", "particles removed as rattlers"),
    q("side_contacts_per_particle", "1", "side contacts per particle"),
    q("end_contacts_per_particle", "1", "end contacts per particle"),
    q("kinetic_energy", "k_n D_s^2", "kinetic energy per particle at the end of relaxation"),
    q("relax_steps", "1", "relaxation steps taken"),
    q("converged", "1", "1 when the stage reached rest and force balance before the step cap"),
];

const fn q(name: &'static str, unit: &'static str, meaning: &'static str) -> Quantity {
    Quantity::new(name, unit, meaning)
}

/// How a result is stored in the results group.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ResultKind {
    /// A dataset `[mean, block error]` with the attribute [`h5::COLUMNS`].
    MeanError,
    /// A dataset of one number.
    Number,
    /// A dataset of several numbers (a vector, histogram, or a row-major 3x3 matrix).
    Array,
    /// An attribute of the results group.
    Attribute,
}

impl ResultKind {
    /// The name used in the Python schema.
    pub fn name(self) -> &'static str {
        match self {
            ResultKind::MeanError => "mean_error",
            ResultKind::Number => "number",
            ResultKind::Array => "array",
            ResultKind::Attribute => "attribute",
        }
    }
}

/// One result of a run.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ResultField {
    /// Dataset or attribute name in the results group.
    pub name: &'static str,
    /// How it is stored.
    pub kind: ResultKind,
    /// Unit.
    pub unit: &'static str,
    /// What it is.
    pub meaning: String,
}

/// The result name of a sample scalar: its mean over the measured samples. `s2` is stored as
/// `s2_instantaneous` (the mean of the per-sample S2), since `s2` proper is the largest
/// eigenvalue of the time-averaged nematic tensor.
pub fn scalar_result_name(sample_name: &'static str) -> &'static str {
    if sample_name == "s2" {
        "s2_instantaneous"
    } else {
        sample_name
    }
}

/// Results of a shear run other than the scalar means (which follow [`SCALARS`] under
/// [`scalar_result_name`]), in the order they are written.
pub const SHEAR_EXTRA_RESULTS: [(&str, ResultKind, &str, &str); 10] = [
    ("s2", ResultKind::MeanError, "1", "S2, the largest eigenvalue of the time-averaged nematic tensor, with the spread of the blocks' S2"),
    ("director", ResultKind::Array, "1", "eigenvector of S2 (3), signed by its first non-negligible component"),
    ("nematic_tensor", ResultKind::Array, "1", "time-averaged nematic tensor (3x3)"),
    ("beta_xy_histogram", ResultKind::Array, "1/degree", "time-averaged P(beta_xy), a density over equal bins of (-90, 90]"),
    ("beta_xy_bin_centres", ResultKind::Array, "degree", "centres of the P(beta_xy) bins"),
    ("bagnold_viscosity", ResultKind::Number, "m/D_s", "eta_B = sigma / gd^2 of the mean shear stress"),
    ("fabric_tensor", ResultKind::Array, "1", "mean fabric tensor <n n^T> (3x3)"),
    ("fabric_tensor_error", ResultKind::Array, "1", "block error of each entry of fabric_tensor (3x3)"),
    ("fabric_xy", ResultKind::MeanError, "1", "F_xy of the mean fabric tensor, negative when the contact normals favour the compressional axis"),
    ("samples", ResultKind::Attribute, "1", "measured samples averaged"),
];

/// Results of a compression cycle, in the order they are written.
pub const COMPRESS_RESULTS: [(&str, ResultKind, &str, &str); 4] = [
    ("jamming_density", ResultKind::Number, "1", "phi_c: the decompression branch's p(phi) extrapolated to p = 0 (NaN when it never unjams)"),
    ("stages", ResultKind::Attribute, "1", "stages run"),
    ("stages_converged", ResultKind::Attribute, "1", "stages that reached rest and force balance"),
    ("jamming_density_method", ResultKind::Attribute, "", "how phi_c was obtained"),
];

/// Attributes of the results group of every run, in the order they are written.
pub const RUN_ATTRIBUTES: [(&str, ResultKind, &str, &str); 6] = [
    ("particle_steps_per_second", ResultKind::Attribute, "1/s", "particles times steps per wall-clock second of stepping"),
    ("wall_seconds", ResultKind::Attribute, "s", "wall-clock seconds spent stepping (every session)"),
    ("steps", ResultKind::Attribute, "1", "simulation steps at the end"),
    ("protocol", ResultKind::Attribute, "", "the protocol"),
    ("backend", ResultKind::Attribute, "", "the engine that ran it (cpu, or the GPU adapter)"),
    (h5::COMPLETE, ResultKind::Attribute, "1", "1 once every result is written"),
];

fn fields(list: &[(&'static str, ResultKind, &'static str, &'static str)]) -> Vec<ResultField> {
    list.iter()
        .map(|&(name, kind, unit, meaning)| ResultField {
            name,
            kind,
            unit,
            meaning: meaning.to_string(),
        })
        .collect()
}

/// Every result of a run of `protocol`, in the order they are written.
pub fn results(protocol: ProtocolKind) -> Vec<ResultField> {
    let mut out = match protocol {
        ProtocolKind::Shear | ProtocolKind::PressureShear => {
            let mut v: Vec<ResultField> = SCALARS
                .iter()
                .map(|s| ResultField {
                    name: scalar_result_name(s.name),
                    kind: ResultKind::MeanError,
                    unit: s.unit,
                    meaning: format!("mean over the measured samples of: {}", s.meaning),
                })
                .collect();
            v.extend(fields(&SHEAR_EXTRA_RESULTS));
            v
        }
        ProtocolKind::Compress => fields(&COMPRESS_RESULTS),
    };
    out.extend(fields(&RUN_ATTRIBUTES));
    out
}

/// The configuration keys a sweep varies by name, with the summary column and file-name tag of
/// each, in the order of the expansion (the last fastest) and of the file name.
pub const SWEPT: [(&str, &str, &str); 5] = [
    ("aspect_ratio", "system.aspect_ratio", "ar"),
    ("mu", "dynamics.mu", "mu"),
    ("phi", "system.phi", "phi"),
    ("shear_rate", "dynamics.shear_rate", "rate"),
    ("seed", "system.seed", "seed"),
];

/// The results in a sweep summary (`summary.csv` and the Python table), each as the columns
/// `<name>` and, for `[mean, error]` results, `<name>_error`.
pub const SUMMARY_RESULTS: [&str; 14] = [
    "shear_stress",
    "pressure",
    "s2",
    "coordination_number",
    "side_contacts_per_particle",
    "end_contacts_per_particle",
    "side_end_ratio",
    "sliding_fraction",
    "volume_fraction",
    "first_normal_stress_difference",
    "fabric_xy",
    "bagnold_viscosity",
    "jamming_density",
    "particle_steps_per_second",
];

/// The summary columns of a sweep whose points also vary the configuration keys `vary`:
/// `file`, the swept values, `status`, then the results.
pub fn summary_columns(vary: &[String]) -> Vec<String> {
    let mut out = vec!["file".to_string()];
    out.extend(SWEPT.iter().map(|s| s.0.to_string()));
    out.extend(vary.iter().cloned());
    out.push("status".into());
    let all: Vec<ResultField> = results(ProtocolKind::Shear)
        .into_iter()
        .chain(results(ProtocolKind::Compress))
        .collect();
    for r in SUMMARY_RESULTS {
        out.push(r.to_string());
        if all.iter().any(|f| f.name == r && f.kind == ResultKind::MeanError) {
            out.push(format!("{r}_error"));
        }
    }
    out
}

/// The run file name of a sweep point: the protocol, the five swept values (`SWEPT`), then each
/// other varied key as `_<key><value>` (its dotted name and TOML value).
pub fn point_file_name(protocol: ProtocolKind, c: &Config, vary: &[(String, String)]) -> String {
    let mut name = format!(
        "{}_ar{}_mu{}_phi{}_rate{:e}_seed{}",
        protocol.name(),
        c.system.aspect_ratio,
        c.dynamics.mu,
        c.system.phi,
        c.dynamics.shear_rate,
        c.system.seed
    );
    for (key, value) in vary {
        let v = value.trim_matches('"').replace(std::path::MAIN_SEPARATOR, "-");
        name.push_str(&format!("_{key}{v}"));
    }
    name.push_str(".h5");
    name
}

/// The checkpoint file of a run file: the same path with `.checkpoint` appended.
pub fn checkpoint_path(run: &Path) -> PathBuf {
    let mut s = run.as_os_str().to_owned();
    s.push(".checkpoint");
    PathBuf::from(s)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_summary_result_is_a_result() {
        let names: Vec<&str> = results(ProtocolKind::Shear)
            .into_iter()
            .chain(results(ProtocolKind::Compress))
            .map(|r| r.name)
            .collect();
        for r in SUMMARY_RESULTS {
            assert!(names.contains(&r), "{r}");
        }
    }

    #[test]
    fn point_names_carry_every_varied_value() {
        let c = Config::default();
        assert_eq!(
            point_file_name(ProtocolKind::Shear, &c, &[]),
            "shear_ar1_mu1_phi0.58_rate1e-3_seed1.h5"
        );
        let v = [("system.n".to_string(), "500".to_string())];
        assert!(point_file_name(ProtocolKind::Compress, &c, &v).ends_with("_seed1_system.n500.h5"));
    }
}
