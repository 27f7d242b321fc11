//! The counted cost of a step: each kernel's counted traffic names exactly the buffers naga
//! finds it binds, in the directions it uses them; the figures of a dense sheared system.

mod common;

use std::collections::BTreeMap;

use spherocyl_gpu::counts::{TRAFFIC, Workload, bytes_held_per_particle, bytes_moved, step_dispatches};
use spherocyl_gpu::layout::{BufferPlan, Extent};
use spherocyl_gpu::reflect::entry_uses;
use spherocyl_gpu::shader::{Kernel, step_source};
use spherocyl_gpu::{EnsembleOptions, GpuEnsemble, Precision};

#[test]
fn each_kernels_counted_traffic_is_what_it_binds() {
    let e = Extent { particles: 1000, systems: 2, cells: 300, ku: 16, kl: 16, largest: 600 };
    let plan = BufferPlan::unsplit(&e, Precision::F64);
    let uses = entry_uses(&step_source(&plan)).unwrap();
    let buffer_of: BTreeMap<String, &str> = plan.bindings().into_iter().map(|(b, _, d)| (d.var_name(), b.def().name)).collect();
    assert_eq!(TRAFFIC.len(), Kernel::ALL.len());
    for (&k, model) in Kernel::ALL.iter().zip(&TRAFFIC) {
        assert_eq!(k, model.kernel);
        let bound: BTreeMap<&str, (bool, bool)> = uses[k.entry()]
            .iter()
            .filter(|u| u.group == 0)
            .map(|u| (buffer_of[&u.name], (u.read, u.write)))
            .collect();
        let mut counted: BTreeMap<&str, (bool, bool)> = BTreeMap::new();
        for x in model.touches {
            let e = counted.entry(x.buf.def().name).or_default();
            e.0 |= x.reads > 0.0;
            e.1 |= x.writes > 0.0;
        }
        let names = |m: &BTreeMap<&str, (bool, bool)>| m.keys().map(|s| s.to_string()).collect::<Vec<_>>();
        assert_eq!(names(&counted), names(&bound), "{}: the buffers counted and the buffers bound", k.entry());
        for (name, (r, w)) in &counted {
            let (br, bw) = bound[name];
            assert!(!r || br, "{}: counts loads of `{name}` but never loads it", k.entry());
            assert!(!w || bw, "{}: counts stores to `{name}` but never stores to it", k.entry());
        }
    }
}

#[test]
fn the_counted_figures_of_a_dense_sheared_system() {
    let d = step_dispatches();
    println!(
        "dispatches per step: {} encoded ({} recorded); {} launching work on a step without a rebuild, {} with one",
        d.encoded, d.encoded_recorded, d.working_idle, d.working_rebuilding
    );
    for p in [Precision::F64, Precision::F32] {
        let ctx = common::context(p);
        let sim = common::sheared(1000, 1.0, 0.58, 1.0, 1e-2, 1, 200);
        let mut ens = GpuEnsemble::new(&ctx, &[&sim], EnsembleOptions { precision: p, ..Default::default() }).unwrap();
        let w = Workload::measure(&mut ens, 400, 100).unwrap();
        let held = bytes_held_per_particle(&ens.extent(), p);
        // Buffers of a few bytes are allocated at 16.
        assert!((held - ens.device_bytes() as f64 / 1000.0).abs() < 1.0, "{held}");
        let (idle, rebuild, mean) = (bytes_moved(p, &w.rebuilding(false)), bytes_moved(p, &w.rebuilding(true)), bytes_moved(p, &w));
        println!(
            "{}: {w:?}\n  rows of {}: {held:.0} bytes held per particle; moved per particle-step: {:.0} (idle), {:.0} (rebuilding), {:.0} (mean; {:.0} loaded, {:.0} stored)",
            p.name(),
            ens.row_capacity(),
            idle.total(),
            rebuild.total(),
            mean.total(),
            mean.read,
            mean.written
        );
        assert!(w.listed > 2.0 && w.touching > 1.0 && w.rebuild_rate > 0.0);
        assert!(idle.total() < rebuild.total());
    }
}
