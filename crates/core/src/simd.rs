//! The instruction-set paths of the force passes, chosen at run time.
//!
//! The pair kernels ([`crate::geometry::closest_points_segment_segment_lanes`],
//! [`crate::contact::contact_law_lanes`], [`crate::domain::LeesEdwardsBox::minimum_image_lanes`])
//! are written once over `L` lanes, and so is the rotation ([`crate::integrate::rotate_richardson_lanes`]).
//! The force passes and the drift compile them three times: for the x86-64
//! baseline (SSE2, two lanes), for AVX2 with FMA (four lanes) and for AVX-512 (eight lanes),
//! and pick one when a [`crate::Simulation`] is made ([`SimdPath::default_for`]: the widest
//! the CPU has, AVX2 for spheres), so that one binary or wheel runs at full width on any x86-64
//! machine. Other architectures take the portable path.
//!
//! Every path gives the same bits. Each lane runs the one-lane arithmetic in the same order,
//! IEEE addition, multiplication, division and square root are correctly rounded at any width,
//! and Rust never fuses a multiply and an add (enabling FMA lets the compiler use the wider
//! registers, not contract the arithmetic). The clamps use `f64::max`/`min`, whose sign of a
//! zero on a tie Rust leaves open; x86 gives the same answer at every width (the compiler
//! lowers them to the same `max`/`min` instructions with the same NaN handling), and a tie of
//! zeros arises only for a spine of zero length next to a longer one. `tests/simd_paths.rs`
//! checks whole trajectories.
//!
//! `SPHEROCYL_SIMD=baseline|avx2|avx512` sets the path of new simulations (a path the CPU lacks
//! is ignored); [`crate::Simulation::set_simd_path`] sets one simulation's.

use std::sync::OnceLock;

/// Lanes of the baseline path (SSE2 holds two f64).
pub(crate) const LANES_BASELINE: usize = 2;
/// Lanes of the AVX2 path.
pub(crate) const LANES_AVX2: usize = 4;
/// Lanes of the AVX-512 path.
pub(crate) const LANES_AVX512: usize = 8;

/// One compiled variant of the force passes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum SimdPath {
    /// Portable code for the target's baseline instruction set (SSE2 on x86-64), two lanes.
    Baseline,
    /// x86-64 AVX2 and FMA, four lanes.
    Avx2,
    /// x86-64 AVX-512 (F, VL, DQ), eight lanes.
    Avx512,
}

impl SimdPath {
    /// Every path, narrowest first.
    pub const ALL: [SimdPath; 3] = [SimdPath::Baseline, SimdPath::Avx2, SimdPath::Avx512];

    /// Its name, as `SPHEROCYL_SIMD` takes it.
    pub fn name(self) -> &'static str {
        match self {
            SimdPath::Baseline => "baseline",
            SimdPath::Avx2 => "avx2",
            SimdPath::Avx512 => "avx512",
        }
    }

    /// The path named `name`, if any.
    pub fn from_name(name: &str) -> Option<SimdPath> {
        SimdPath::ALL.into_iter().find(|p| p.name() == name)
    }

    /// Whether this CPU can run the path.
    pub fn is_available(self) -> bool {
        match self {
            SimdPath::Baseline => true,
            #[cfg(target_arch = "x86_64")]
            SimdPath::Avx2 => {
                std::arch::is_x86_feature_detected!("avx2")
                    && std::arch::is_x86_feature_detected!("fma")
            }
            // Every feature the path's code is compiled with (`avx512f` implies AVX2, FMA and
            // F16C), so that a CPU, or a VM, that masks one of them never runs it.
            #[cfg(target_arch = "x86_64")]
            SimdPath::Avx512 => {
                SimdPath::Avx2.is_available()
                    && std::arch::is_x86_feature_detected!("f16c")
                    && std::arch::is_x86_feature_detected!("avx512f")
                    && std::arch::is_x86_feature_detected!("avx512vl")
                    && std::arch::is_x86_feature_detected!("avx512dq")
            }
            #[cfg(not(target_arch = "x86_64"))]
            _ => false,
        }
    }

    /// The paths this CPU can run, narrowest first.
    pub fn available() -> Vec<SimdPath> {
        SimdPath::ALL
            .into_iter()
            .filter(|p| p.is_available())
            .collect()
    }

    /// The widest path this CPU runs.
    pub fn widest() -> SimdPath {
        *SimdPath::available().last().unwrap_or(&SimdPath::Baseline)
    }

    /// The path `SPHEROCYL_SIMD` asks for, if it names one this CPU runs (read once per
    /// process).
    pub fn requested() -> Option<SimdPath> {
        static PATH: OnceLock<Option<SimdPath>> = OnceLock::new();
        *PATH.get_or_init(|| {
            std::env::var("SPHEROCYL_SIMD")
                .ok()
                .and_then(|v| SimdPath::from_name(v.trim()))
                .filter(|p| p.is_available())
        })
    }

    /// The path of a new simulation: [`SimdPath::requested`] if any, else the widest; but
    /// AVX2 for a system of spheres, whose passes are mostly gathers, which eight lanes do not
    /// speed up (measured on an AVX-512 Xeon: AVX2 10% faster for spheres, AVX-512 5-10% faster
    /// for spherocylinders; `docs/performance.md`).
    pub fn default_for(spheres: bool) -> SimdPath {
        if let Some(p) = SimdPath::requested() {
            return p;
        }
        let widest = SimdPath::widest();
        if spheres && widest == SimdPath::Avx512 && SimdPath::Avx2.is_available() {
            SimdPath::Avx2
        } else {
            widest
        }
    }
}

impl std::fmt::Display for SimdPath {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_round_trip_and_the_baseline_is_always_there() {
        for p in SimdPath::ALL {
            assert_eq!(SimdPath::from_name(p.name()), Some(p));
        }
        assert_eq!(SimdPath::from_name("sse9"), None);
        assert!(SimdPath::available().contains(&SimdPath::Baseline));
        assert!(SimdPath::default_for(false).is_available());
        assert!(SimdPath::default_for(true).is_available());
    }
}
