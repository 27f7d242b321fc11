//! What each entry point of a WGSL module binds and how it uses it, from naga's analysis of
//! the very source the device compiles: the host binds each kernel to exactly these buffers,
//! and the tests hold the counted traffic ([`crate::counts`]) to them.

use std::collections::BTreeMap;

use wgpu::naga;

use crate::error::{GpuError, Result};

/// How an entry point uses one bound variable.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Use {
    /// Bind group.
    pub group: u32,
    /// Binding within the group.
    pub binding: u32,
    /// WGSL name of the variable.
    pub name: String,
    /// Whether it is read (loads, atomics).
    pub read: bool,
    /// Whether it is written (stores, atomics).
    pub write: bool,
}

/// The bound variables each entry point of `source` uses, by entry point name, in binding
/// order (only asked for the length with `arrayLength` counts as read).
pub fn entry_uses(source: &str) -> Result<BTreeMap<String, Vec<Use>>> {
    let fail = |message: String| GpuError::Shader { entry: "reflection".into(), message };
    let module = naga::front::wgsl::parse_str(source).map_err(|e| fail(e.emit_to_string(source)))?;
    let caps = naga::valid::Capabilities::FLOAT64;
    let info = naga::valid::Validator::new(naga::valid::ValidationFlags::all(), caps)
        .validate(&module)
        .map_err(|e| fail(format!("{e:?}")))?;
    let mut out = BTreeMap::new();
    for (k, ep) in module.entry_points.iter().enumerate() {
        let fi = info.get_entry_point(k);
        let mut uses = Vec::new();
        for (h, var) in module.global_variables.iter() {
            let Some(rb) = var.binding else { continue };
            let u = fi[h];
            if u.is_empty() {
                continue;
            }
            let atomic = u.contains(naga::valid::GlobalUse::ATOMIC);
            uses.push(Use {
                group: rb.group,
                binding: rb.binding,
                name: var.name.clone().unwrap_or_default(),
                read: atomic
                    || u.intersects(naga::valid::GlobalUse::READ | naga::valid::GlobalUse::QUERY),
                write: atomic || u.contains(naga::valid::GlobalUse::WRITE),
            });
        }
        uses.sort_by_key(|u| (u.group, u.binding));
        out.insert(ep.name.clone(), uses);
    }
    Ok(out)
}
