//! The buffer plan: ensembles too large for one binding are split across bindings, with the
//! same bits as unsplit; what cannot be split or bound is refused before anything is
//! allocated, saying what fits; N = 1e6 in f64 builds its buffers within NVIDIA's limits.

mod common;

use spherocyl_core::Simulation;
use spherocyl_gpu::layout::{Buf, BufferPlan, DeviceLimits, Extent, pair_out};
use spherocyl_gpu::shader::Kernel;
use spherocyl_gpu::{
    ASSUMED_ROW_CAPACITY, ContextOptions, DeviceLimit, EnsembleOptions, GpuContext, GpuEnsemble, GpuError, Precision,
};

fn capped(p: Precision, bytes: u64) -> GpuContext {
    GpuContext::new(&ContextOptions { precision: p, max_binding_bytes: Some(bytes), ..Default::default() })
        .expect("a Vulkan device")
}

fn one_system(n: u64, k: u64) -> Extent {
    Extent { particles: n, systems: 1, cells: n / 8, ku: k, kl: k, largest: n }
}

#[test]
fn a_million_particles_in_f64_build_their_buffers_within_nvidias_limits() {
    let nv = DeviceLimits::NVIDIA_VULKAN;
    for k in [ASSUMED_ROW_CAPACITY as u64, 64] {
        let e = one_system(1_000_000, k);
        let plan = BufferPlan::new(&e, Precision::F64, &nv).unwrap_or_else(|r| panic!("rows of {k}: {r:?}"));
        let pout = plan.parts(Buf::POut);
        println!(
            "N = 1e6, f64, rows of {k}: {:.2} GB on the device; pout {:.2} GB in {} part(s); most bindings of a kernel {}",
            plan.bytes() as f64 / 1e9,
            Buf::POut.bytes(&e, Precision::F64) as f64 / 1e9,
            pout.count,
            Kernel::ALL.iter().map(|&k| plan.kernel_bindings(k)).max().unwrap()
        );
        assert_eq!(pout.count, if k == 64 { 2 } else { 1 });
        for &b in Buf::ALL {
            let per_part = pout.elements.max(1) * b.def().ty.bytes(Precision::F64);
            assert!(b != Buf::POut || per_part <= nv.binding_bytes);
        }
    }
    // Before the split and with 10 reals per pair, one binding held 671 088 particles.
    assert_eq!(((1u64 << 31) - 1) / (40 * 10 * 8), 671_088);
    let largest = spherocyl_gpu::ensemble::max_particles_on(&nv, Precision::F64, ASSUMED_ROW_CAPACITY);
    println!("largest system on NVIDIA's limits, f64, rows of 40: {largest}");
    // The rebuild kernels' grid: 65535 workgroups of 32 per system.
    assert_eq!(largest, 65535 * 32);
}

#[test]
fn the_largest_system_on_this_device() {
    for p in [Precision::F64, Precision::F32] {
        let ctx = common::context(p);
        let limits = DeviceLimits::of(&ctx);
        let n = GpuEnsemble::max_particles(&ctx, p, ASSUMED_ROW_CAPACITY);
        let refused = BufferPlan::new(&one_system(n as u64 * 2, ASSUMED_ROW_CAPACITY as u64), p, &limits).unwrap_err();
        println!("{}: {limits:?}\n  largest system with rows of 40: {n}; twice that is refused by {refused:?}", p.name());
        assert!(n > 0 && BufferPlan::new(&one_system(n as u64, 40), p, &limits).is_ok());
    }
}

/// A cap of the binding size that splits `pout` in at least three parts and every other
/// splittable buffer of `sims` it can, and still fits the device's storage buffers.
fn splitting_cap(ctx: &GpuContext, sims: &[Simulation], p: Precision) -> u64 {
    let refs: Vec<&Simulation> = sims.iter().collect();
    let e = GpuEnsemble::new(ctx, &refs, EnsembleOptions { precision: p, ..Default::default() }).unwrap().extent();
    let limits = DeviceLimits::of(ctx);
    let mut best = None;
    let mut cap = Buf::POut.bytes(&e, p) / 3;
    while cap > 256 {
        let l = DeviceLimits { binding_bytes: cap, ..limits };
        match BufferPlan::new(&e, p, &l) {
            Ok(plan) => best = Some((cap, Buf::ALL.iter().filter(|b| plan.parts(**b).count > 1).count())),
            Err(_) => break,
        }
        cap = cap * 4 / 5;
    }
    best.expect("some cap splits pout and fits").0
}

#[test]
fn a_split_ensemble_keeps_the_bits_of_an_unsplit_one() {
    for p in [Precision::F64, Precision::F32] {
        let sims = vec![
            common::sheared(300, 1.0, 0.6, 1.0, 3e-2, 5, 50),
            common::sheared(200, 0.0, 0.62, 0.5, -2e-2, 6, 50),
        ];
        let refs: Vec<&Simulation> = sims.iter().collect();
        let whole_ctx = common::context(p);
        let cap = splitting_cap(&whole_ctx, &sims, p);
        let split_ctx = capped(p, cap);
        let options = EnsembleOptions { precision: p, ..Default::default() };
        let mut whole = GpuEnsemble::new(&whole_ctx, &refs, options).unwrap();
        let mut split = GpuEnsemble::new(&split_ctx, &refs, options).unwrap();
        assert!(!whole.plan().is_split());
        let parts: Vec<(&str, u32)> = Buf::ALL
            .iter()
            .filter(|b| split.plan().parts(**b).count > 1)
            .map(|b| (b.def().name, split.plan().parts(*b).count))
            .collect();
        println!("{}: bindings of {cap} bytes: parts {parts:?}; pair_forces binds {}", p.name(), split.bindings(Kernel::PairForces));
        assert!(split.plan().parts(Buf::POut).count >= 3, "{parts:?}");
        assert!(parts.len() >= 3, "{parts:?}");
        let builds0 = whole.builds(0).unwrap();
        whole.run(300).unwrap();
        split.run(300).unwrap();
        assert!(whole.builds(0).unwrap() > builds0, "the lists were rebuilt along the way");
        assert_eq!(whole.observe().unwrap(), split.observe().unwrap(), "{}", p.name());
        for b in 0..sims.len() {
            assert_eq!(whole.download_checkpoint(b).unwrap(), split.download_checkpoint(b).unwrap(), "{}: system {b}", p.name());
            assert_eq!(whole.touching_pairs(b).unwrap(), split.touching_pairs(b).unwrap());
        }
    }
}

#[test]
fn what_cannot_be_split_or_bound_is_refused_with_what_fits() {
    let p = Precision::F64;
    let sim = common::sheared(60, 0.5, 0.3, 1.0, 1e-2, 3, 0);
    let refused = |ctx: &GpuContext, options: EnsembleOptions| match GpuEnsemble::new(ctx, &[&sim], options) {
        Err(e @ GpuError::TooLarge { .. }) => {
            let message = e.to_string();
            let GpuError::TooLarge { particles, what, needed, limit, max_particles } = e else { unreachable!() };
            assert_eq!(particles, 60);
            assert!(needed > limit, "{needed} {limit}");
            let named = message.contains("split") && message.contains(&max_particles.to_string());
            assert!(named || (max_particles == 0 && message.contains("row capacity")), "{message}");
            println!("{message}");
            (what, max_particles)
        }
        other => panic!("expected TooLarge, got {other:?}"),
    };
    let rows = GpuEnsemble::new(&common::context(p), &[&sim], EnsembleOptions::default()).unwrap().row_capacity();
    // A per-particle vector beyond a binding: not splittable.
    let tiny = capped(p, 1024);
    let (what, fit) = refused(&tiny, EnsembleOptions::default());
    assert_eq!(what, DeviceLimit::BindingBytes { buffer: "shape" });
    assert_eq!(fit, GpuEnsemble::max_particles(&tiny, p, rows));
    assert!(fit < 60);
    // Pair outputs in so many parts that a kernel binds more storage buffers than a stage may.
    let small = capped(p, 2048);
    let (what, fit) = refused(&small, EnsembleOptions::default());
    assert!(matches!(what, DeviceLimit::StorageBuffers { .. }), "{what:?}");
    assert_eq!(fit, GpuEnsemble::max_particles(&small, p, rows));
    assert!(fit < 60);
    // Rows longer than the workgroup memory `build_rows` sorts them in.
    let ctx = common::context(p);
    let storage = DeviceLimits::of(&ctx).workgroup_storage;
    let long = (storage / (32 * 2 * 4) + 1) as u32;
    let (what, _) = refused(&ctx, EnsembleOptions { row_capacity: Some(long), ..Default::default() });
    assert_eq!(what, DeviceLimit::WorkgroupStorage { kernel: "build_rows" });
}

#[test]
fn a_batch_driver_packs_ensembles_that_need_no_split() {
    let ctx = common::context(Precision::F64);
    let binding = DeviceLimits::of(&ctx).binding_bytes;
    // The pair outputs (PAIR_OUT reals per row slot) are the largest per-particle buffer.
    let budget = spherocyl_gpu::particle_budget(&ctx, Precision::F64, None);
    assert_eq!(budget as u64, binding / (40 * pair_out::LEN as u64 * 8));
    assert_eq!(spherocyl_gpu::particle_budget(&ctx, Precision::F64, Some(40)), budget);
    let f32_budget = spherocyl_gpu::particle_budget(&ctx, Precision::F32, None);
    assert!(f32_budget == 2 * budget || f32_budget == 2 * budget + 1, "{f32_budget} {budget}");
    assert!(spherocyl_gpu::particle_budget(&ctx, Precision::F64, Some(16)) > budget);
    assert!(GpuEnsemble::max_particles(&ctx, Precision::F64, 40) > budget, "larger systems are split");
}

#[test]
fn a_million_particles_in_f64_build_their_buffers_and_step_here() {
    use spherocyl_core::protocol::replicate;
    use spherocyl_core::{PrepareParams, SimParams, prepare_random};
    // The paper's dense system, N = 1000 tiled 10 x 10 x 10.
    let (state, bx) =
        prepare_random(&PrepareParams { n: 1000, aspect_ratio: 1.0, phi: 0.58, seed: 1, ..Default::default() }).unwrap();
    let (big, bigbox) = replicate(&state, &bx, [10, 10, 10]).unwrap();
    let params = SimParams { shear_rate: 1e-3, mu: 1.0, ..Default::default() };
    let mut cpu = Simulation::new(big, bigbox.lengths(), params).unwrap();
    cpu.add_shear_profile();
    let ctx = common::context(Precision::F64);
    // Rows of 24 (the longest is 13): with the 32 the lists would size them to, pair_forces
    // would bind 36 storage buffers in 128 MiB parts, more than lavapipe's 32.
    let t = std::time::Instant::now();
    let mut gpu = GpuEnsemble::new(&ctx, &[&cpu], EnsembleOptions { row_capacity: Some(24), ..Default::default() }).unwrap();
    let parts: Vec<(&str, u32)> =
        Buf::ALL.iter().filter(|b| gpu.plan().parts(**b).count > 1).map(|b| (b.def().name, gpu.plan().parts(*b).count)).collect();
    println!(
        "N = 1e6, f64: {:.2} GB in {:.1} s; parts {parts:?}; pair_forces binds {}",
        gpu.device_bytes() as f64 / 1e9,
        t.elapsed().as_secs_f64(),
        gpu.bindings(Kernel::PairForces)
    );
    assert!(gpu.plan().parts(Buf::POut).count > 1);
    gpu.run(1).unwrap();
    cpu.run(1).unwrap();
    let got = gpu.download(0).unwrap();
    let bx = cpu.domain();
    let dr = cpu
        .state()
        .positions()
        .iter()
        .zip(got.state().positions())
        .map(|(x, y)| bx.minimum_image(&(x - y)).0.norm())
        .fold(0.0, f64::max);
    let df = cpu.state().forces().iter().zip(got.state().forces()).map(|(x, y)| (x - y).norm()).fold(0.0, f64::max);
    println!("after one step: |dr| {dr:.1e}, |df| {df:.1e}");
    assert!(dr < 1e-12 && df < 1e-12, "{dr} {df}");
}
