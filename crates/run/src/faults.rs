//! Fault injection, for the fault tests of `docs/reliability.md`. With
//! `SPHEROCYL_FAULT=<point>[@<k>][:<action>]` in the environment, the `k`-th time (the first by
//! default) that the process reaches `<point>`, it either aborts on the spot, as if killed
//! (the default action, `abort`), or the step there fails with "no space left on device"
//! (`enospc`). Unset, the cost is one look at an already-read variable.
//!
//! The points, in the order a run meets them: `create.layout` (the new run file laid out
//! beside the old one), `create.renamed` (moved into place: before the preparation for a new
//! file, after it when an old one is kept until the new run is ready), `create.prepare` (the
//! preparation starts), `sample.written` and
//! `snapshot.written` (written, before the flush), `checkpoint.write` (before the temporary
//! checkpoint is created), `checkpoint.written` (written, before it is synced and renamed),
//! `checkpoint.renamed`, `results.written` (before the run file's `complete` mark),
//! `resume.restored` (the run file restored from its checkpoint's copy), `resume.reopened`,
//! `export.written` (an export written, before it replaces the old one).

use std::sync::OnceLock;
use std::sync::atomic::{AtomicU64, Ordering};

struct Fault {
    point: String,
    hit: u64,
    enospc: bool,
}

fn fault() -> Option<&'static Fault> {
    static FAULT: OnceLock<Option<Fault>> = OnceLock::new();
    FAULT
        .get_or_init(|| {
            let spec = std::env::var("SPHEROCYL_FAULT").ok()?;
            let (spec, action) = spec.split_once(':').unwrap_or((spec.as_str(), "abort"));
            let (point, hit) = spec.split_once('@').unwrap_or((spec, "1"));
            Some(Fault {
                point: point.to_string(),
                hit: hit.parse().unwrap_or(1),
                enospc: action == "enospc",
            })
        })
        .as_ref()
}

/// Passes fault point `name`: aborts the process, or fails with ENOSPC, when the environment
/// asks for it here (see the module doc); else does nothing.
pub fn point(name: &str) -> std::io::Result<()> {
    static HITS: AtomicU64 = AtomicU64::new(0);
    let Some(f) = fault() else { return Ok(()) };
    if f.point != name || HITS.fetch_add(1, Ordering::SeqCst) + 1 != f.hit {
        return Ok(());
    }
    if f.enospc {
        Err(std::io::Error::from_raw_os_error(28))
    } else {
        eprintln!("fault injected at {name}: aborting");
        std::process::abort()
    }
}
