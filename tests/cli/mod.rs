//! Helpers for tests that run the `spherocyl` binary.
#![allow(dead_code)]

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

/// The binary under test.
pub fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_spherocyl"))
}

/// A fresh scratch directory for one test.
pub fn scratch(name: &str) -> PathBuf {
    let d = Path::new(env!("CARGO_TARGET_TMPDIR")).join(name);
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// Runs the binary with `args` in `dir`.
pub fn run_in(dir: &Path, args: &[&str]) -> Output {
    bin().current_dir(dir).args(args).output().unwrap()
}

/// stderr as text.
pub fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// Every dataset of a run file as raw bits, by path (attributes of /results excluded: they
/// hold wall-clock figures). f64 data as bits, integers widened.
pub fn dataset_bits(path: &Path) -> Vec<(String, Vec<u64>)> {
    let f = hdf5::File::open(path).unwrap();
    let mut out = Vec::new();
    fn walk(g: &hdf5::Group, prefix: &str, out: &mut Vec<(String, Vec<u64>)>) {
        let mut names = g.member_names().unwrap();
        names.sort();
        for name in names {
            let full = format!("{prefix}/{name}");
            if let Ok(sub) = g.group(&name) {
                walk(&sub, &full, out);
            } else {
                let d = g.dataset(&name).unwrap();
                let dt = d.dtype().unwrap();
                let bits: Vec<u64> = if dt.is::<f64>() {
                    d.read_raw::<f64>()
                        .unwrap()
                        .iter()
                        .map(|x| x.to_bits())
                        .collect()
                } else if dt.is::<i64>() {
                    d.read_raw::<i64>()
                        .unwrap()
                        .iter()
                        .map(|&x| x as u64)
                        .collect()
                } else if dt.is::<i32>() {
                    d.read_raw::<i32>()
                        .unwrap()
                        .iter()
                        .map(|&x| x as i64 as u64)
                        .collect()
                } else if dt.is::<u32>() {
                    d.read_raw::<u32>().unwrap().iter().map(|&x| x as u64).collect()
                } else if dt.is::<u8>() {
                    d.read_raw::<u8>().unwrap().iter().map(|&x| x as u64).collect()
                } else {
                    // Text (the configuration): compare its bytes.
                    let t: hdf5::types::VarLenUnicode = d.read_scalar().unwrap();
                    t.as_bytes().iter().map(|&b| b as u64).collect()
                };
                out.push((full, bits));
            }
        }
    }
    walk(&f, "", &mut out);
    out
}
