//! Lanes: `L` values of a pair kernel side by side, with the arithmetic written once.
//!
//! [`F`] holds `L` floats, [`M`] `L` conditions and [`V3`] `L` vectors (structure of arrays:
//! components `x`, `y`, `z` of `L` lanes each). Every operation is a short loop over the lanes
//! with no branch, which the compiler turns into one vector instruction per operation at the
//! width of the instruction set it compiles for ([`crate::simd`]). A kernel written over these
//! types with one lane is the one-pair code; with more it gives, lane by lane, the same bits:
//! each lane does the same IEEE operations in the same order.
//!
//! Conditions select, they do not branch: [`F::select`] takes, lane by lane, one of two values
//! that were both computed.

use std::ops::{Add, BitAnd, BitOr, Div, Mul, Neg, Not, Sub};

use nalgebra::{Quaternion, Vector3};

/// `L` floats.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct F<const L: usize>(pub [f64; L]);

/// `L` conditions.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct M<const L: usize>(pub [bool; L]);

/// `L` vectors, components of `L` lanes each.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct V3<const L: usize> {
    /// x components.
    pub x: F<L>,
    /// y components.
    pub y: F<L>,
    /// z components.
    pub z: F<L>,
}

#[inline(always)]
fn map<const L: usize>(f: impl Fn(usize) -> f64) -> F<L> {
    let mut out = [0.0; L];
    for (l, o) in out.iter_mut().enumerate() {
        *o = f(l);
    }
    F(out)
}

#[inline(always)]
fn map_m<const L: usize>(f: impl Fn(usize) -> bool) -> M<L> {
    let mut out = [false; L];
    for (l, o) in out.iter_mut().enumerate() {
        *o = f(l);
    }
    M(out)
}

impl<const L: usize> F<L> {
    /// Every lane `x`.
    #[inline(always)]
    pub fn splat(x: f64) -> Self {
        F([x; L])
    }

    /// Lane `l`.
    #[inline(always)]
    pub fn at(self, l: usize) -> f64 {
        self.0[l]
    }

    /// Square roots.
    #[inline(always)]
    pub fn sqrt(self) -> Self {
        map(|l| self.0[l].sqrt())
    }

    /// Absolute values.
    #[inline(always)]
    pub fn abs(self) -> Self {
        map(|l| self.0[l].abs())
    }

    /// Lane by lane the larger of `self` and `o`, by a compare and a select: a NaN in `self`
    /// takes `o` (as `f64::max` does), a NaN in `o` is returned, and of equal values (`+0`
    /// and `-0`) `o`. One instruction on x86 (`maxpd`), where `f64::max`, which also ignores
    /// a NaN in `o`, takes three; the callers pass the value that may be NaN as `self`.
    #[inline(always)]
    pub fn max(self, o: Self) -> Self {
        map(|l| if self.0[l] > o.0[l] { self.0[l] } else { o.0[l] })
    }

    /// Lane by lane the smaller of `self` and `o`, with the NaN and tie rules of [`F::max`].
    #[inline(always)]
    pub fn min(self, o: Self) -> Self {
        map(|l| if self.0[l] < o.0[l] { self.0[l] } else { o.0[l] })
    }

    /// `self` clamped to `[-h, h]` (as `max(-h).min(h)`).
    #[inline(always)]
    pub fn clamp_sym(self, h: Self) -> Self {
        self.max(-h).min(h)
    }

    /// `self < o`.
    #[inline(always)]
    pub fn lt(self, o: Self) -> M<L> {
        map_m(|l| self.0[l] < o.0[l])
    }

    /// `self > o`.
    #[inline(always)]
    pub fn gt(self, o: Self) -> M<L> {
        map_m(|l| self.0[l] > o.0[l])
    }

    /// `self <= o`.
    #[inline(always)]
    pub fn le(self, o: Self) -> M<L> {
        map_m(|l| self.0[l] <= o.0[l])
    }

    /// `self == o`.
    #[inline(always)]
    pub fn eq(self, o: Self) -> M<L> {
        map_m(|l| self.0[l] == o.0[l])
    }

    /// `self != o`.
    #[inline(always)]
    pub fn ne(self, o: Self) -> M<L> {
        map_m(|l| self.0[l] != o.0[l])
    }

    /// `a` where `m`, else `b`.
    #[inline(always)]
    pub fn select(m: M<L>, a: Self, b: Self) -> Self {
        map(|l| if m.0[l] { a.0[l] } else { b.0[l] })
    }
}

impl<const L: usize> M<L> {
    /// Every lane `c`.
    #[inline(always)]
    pub fn splat(c: bool) -> Self {
        M([c; L])
    }

    /// The conditions as bits, lane `l`'s at bit `l` (a vector compare's mask, one
    /// instruction on x86, where the conditions as bytes take several per lane); `L <= 32`.
    #[inline(always)]
    pub fn bits(self) -> u32 {
        const { assert!(L <= 32, "at most 32 lanes") };
        let mut b = 0;
        for (l, &c) in self.0.iter().enumerate() {
            b |= (c as u32) << l;
        }
        b
    }

    /// Whether every lane is `true`.
    #[inline(always)]
    pub fn all(self) -> bool {
        self.0.iter().all(|&c| c)
    }
}

macro_rules! binary {
    ($tr:ident, $f:ident, $op:tt) => {
        impl<const L: usize> $tr for F<L> {
            type Output = F<L>;
            #[inline(always)]
            fn $f(self, o: F<L>) -> F<L> {
                map(|l| self.0[l] $op o.0[l])
            }
        }
        impl<const L: usize> $tr<f64> for F<L> {
            type Output = F<L>;
            #[inline(always)]
            fn $f(self, o: f64) -> F<L> {
                map(|l| self.0[l] $op o)
            }
        }
        impl<const L: usize> $tr<F<L>> for f64 {
            type Output = F<L>;
            #[inline(always)]
            fn $f(self, o: F<L>) -> F<L> {
                map(|l| self $op o.0[l])
            }
        }
    };
}
binary!(Add, add, +);
binary!(Sub, sub, -);
binary!(Mul, mul, *);
binary!(Div, div, /);

impl<const L: usize> Neg for F<L> {
    type Output = F<L>;
    #[inline(always)]
    fn neg(self) -> F<L> {
        map(|l| -self.0[l])
    }
}

impl<const L: usize> BitAnd for M<L> {
    type Output = M<L>;
    #[inline(always)]
    fn bitand(self, o: M<L>) -> M<L> {
        map_m(|l| self.0[l] & o.0[l])
    }
}

impl<const L: usize> BitOr for M<L> {
    type Output = M<L>;
    #[inline(always)]
    fn bitor(self, o: M<L>) -> M<L> {
        map_m(|l| self.0[l] | o.0[l])
    }
}

impl<const L: usize> Not for M<L> {
    type Output = M<L>;
    #[inline(always)]
    fn not(self) -> M<L> {
        map_m(|l| !self.0[l])
    }
}

impl<const L: usize> V3<L> {
    /// Every lane `(x, y, z)`.
    #[inline(always)]
    pub fn splat(x: f64, y: f64, z: f64) -> Self {
        V3 {
            x: F::splat(x),
            y: F::splat(y),
            z: F::splat(z),
        }
    }

    /// Every lane zero.
    #[inline(always)]
    pub fn zeros() -> Self {
        Self::splat(0.0, 0.0, 0.0)
    }

    /// Lane `l`.
    #[inline(always)]
    pub fn at(&self, l: usize) -> nalgebra::Vector3<f64> {
        nalgebra::Vector3::new(self.x.0[l], self.y.0[l], self.z.0[l])
    }

    /// Sets lane `l`.
    #[inline(always)]
    pub fn set(&mut self, l: usize, v: &nalgebra::Vector3<f64>) {
        (self.x.0[l], self.y.0[l], self.z.0[l]) = (v.x, v.y, v.z);
    }

    /// `x x' + y y' + z z'`, from the left.
    #[inline(always)]
    pub fn dot(&self, o: &Self) -> F<L> {
        self.x * o.x + self.y * o.y + self.z * o.z
    }

    /// The cross product, components as nalgebra orders them.
    #[inline(always)]
    pub fn cross(&self, o: &Self) -> Self {
        V3 {
            x: self.y * o.z - self.z * o.y,
            y: self.z * o.x - self.x * o.z,
            z: self.x * o.y - self.y * o.x,
        }
    }

    /// `a` where `m`, else `b`, component by component.
    #[inline(always)]
    pub fn select(m: M<L>, a: Self, b: Self) -> Self {
        V3 {
            x: F::select(m, a.x, b.x),
            y: F::select(m, a.y, b.y),
            z: F::select(m, a.z, b.z),
        }
    }
}

impl<const L: usize> Add for V3<L> {
    type Output = V3<L>;
    #[inline(always)]
    fn add(self, o: V3<L>) -> V3<L> {
        V3 {
            x: self.x + o.x,
            y: self.y + o.y,
            z: self.z + o.z,
        }
    }
}

impl<const L: usize> Sub for V3<L> {
    type Output = V3<L>;
    #[inline(always)]
    fn sub(self, o: V3<L>) -> V3<L> {
        V3 {
            x: self.x - o.x,
            y: self.y - o.y,
            z: self.z - o.z,
        }
    }
}

impl<const L: usize> Neg for V3<L> {
    type Output = V3<L>;
    #[inline(always)]
    fn neg(self) -> V3<L> {
        V3 {
            x: -self.x,
            y: -self.y,
            z: -self.z,
        }
    }
}

impl<const L: usize> Mul<F<L>> for V3<L> {
    type Output = V3<L>;
    #[inline(always)]
    fn mul(self, s: F<L>) -> V3<L> {
        V3 {
            x: self.x * s,
            y: self.y * s,
            z: self.z * s,
        }
    }
}

impl<const L: usize> Mul<f64> for V3<L> {
    type Output = V3<L>;
    #[inline(always)]
    fn mul(self, s: f64) -> V3<L> {
        V3 {
            x: self.x * s,
            y: self.y * s,
            z: self.z * s,
        }
    }
}

impl<const L: usize> Div<F<L>> for V3<L> {
    type Output = V3<L>;
    #[inline(always)]
    fn div(self, s: F<L>) -> V3<L> {
        V3 {
            x: self.x / s,
            y: self.y / s,
            z: self.z / s,
        }
    }
}

impl From<nalgebra::Vector3<f64>> for V3<1> {
    #[inline(always)]
    fn from(v: nalgebra::Vector3<f64>) -> Self {
        V3 {
            x: F([v.x]),
            y: F([v.y]),
            z: F([v.z]),
        }
    }
}

/// Where a kernel's lanes come from and go to: `L` consecutive elements of an array of
/// vectors, quaternions or pairs, element `l` in lane `l` (the kernels' arithmetic is the same
/// whichever way they are moved). [`Portable`] runs anywhere; [`Avx`] is made only where the
/// CPU runs AVX and moves four lanes by whole-register loads, shuffles and stores (other
/// widths as [`Portable`]).
pub trait LaneMemory: Copy {
    /// The vectors `a` (`L` of them) in lanes.
    fn load_vectors<const L: usize>(self, a: &[Vector3<f64>]) -> V3<L>;
    /// Stores the lanes `v` into `a` (`L` vectors).
    fn store_vectors<const L: usize>(self, v: &V3<L>, a: &mut [Vector3<f64>]);
    /// The quaternions `q` (`L` of them) in lanes: their components `[i, j, k, w]`.
    fn load_quaternions<const L: usize>(self, q: &[Quaternion<f64>]) -> [F<L>; 4];
    /// Stores the lanes of quaternion components `[i, j, k, w]` into `q` (`L` quaternions).
    fn store_quaternions<const L: usize>(self, c: &[F<L>; 4], q: &mut [Quaternion<f64>]);
    /// The pairs `a` (`L` of them) in lanes: their first values, their second values.
    fn load_pairs<const L: usize>(self, a: &[[f64; 2]]) -> [F<L>; 2];
}

/// [`LaneMemory`] as the compiler makes of element-by-element code.
#[derive(Debug, Clone, Copy, Default)]
pub struct Portable;

impl LaneMemory for Portable {
    #[inline(always)]
    fn load_vectors<const L: usize>(self, a: &[Vector3<f64>]) -> V3<L> {
        let a = &a[..L];
        V3 {
            x: map(|l| a[l].x),
            y: map(|l| a[l].y),
            z: map(|l| a[l].z),
        }
    }

    #[inline(always)]
    fn store_vectors<const L: usize>(self, v: &V3<L>, a: &mut [Vector3<f64>]) {
        for (l, out) in a[..L].iter_mut().enumerate() {
            *out = v.at(l);
        }
    }

    #[inline(always)]
    fn load_quaternions<const L: usize>(self, q: &[Quaternion<f64>]) -> [F<L>; 4] {
        let q = &q[..L];
        std::array::from_fn(|c| map(|l| q[l].coords[c]))
    }

    #[inline(always)]
    fn store_quaternions<const L: usize>(self, c: &[F<L>; 4], q: &mut [Quaternion<f64>]) {
        for (l, out) in q[..L].iter_mut().enumerate() {
            *out = Quaternion::new(c[3].0[l], c[0].0[l], c[1].0[l], c[2].0[l]);
        }
    }

    #[inline(always)]
    fn load_pairs<const L: usize>(self, a: &[[f64; 2]]) -> [F<L>; 2] {
        let a = &a[..L];
        [map(|l| a[l][0]), map(|l| a[l][1])]
    }
}

/// [`LaneMemory`] by AVX for four lanes (and [`Portable`]'s code for other widths). Inside a
/// function compiled for AVX2 ([`crate::simd`]) each move of four elements is whole-register
/// loads or stores and a few shuffles; each shuffled register passes an empty `asm!` block,
/// so that the compiler keeps the shuffles as written (it otherwise takes every lane apart
/// and vectorises the arithmetic anew, in halves and single values).
#[derive(Debug, Clone, Copy)]
pub struct Avx(());

// The loads and stores read a slice of vectors as its 3 L consecutive values and one of
// quaternions as its 4 L (nalgebra's `repr(C)` storage).
const _: () = assert!(std::mem::size_of::<Vector3<f64>>() == 24 && std::mem::size_of::<Quaternion<f64>>() == 32);

impl Avx {
    /// The AVX moves.
    ///
    /// # Safety
    /// The CPU runs AVX (every path that takes this is compiled for AVX2 and taken only where
    /// the CPU runs it, [`crate::simd::SimdPath::is_available`]).
    #[allow(unsafe_code)]
    pub unsafe fn new() -> Self {
        Avx(())
    }
}

#[cfg(target_arch = "x86_64")]
#[allow(unsafe_code)]
mod avx {
    //! The four-lane moves of [`super::Avx`], each for a CPU that runs AVX.
    use super::F;
    use std::arch::x86_64::*;

    /// `v` as it is, through an empty `asm!` block the compiler cannot see through.
    ///
    /// # Safety
    /// The CPU runs AVX.
    #[target_feature(enable = "avx")]
    #[inline]
    pub(super) unsafe fn opaque(mut v: __m256d) -> __m256d {
        // SAFETY: an empty block that reads and writes only the register it is given.
        unsafe { std::arch::asm!("/* {0} */", inout(ymm_reg) v, options(pure, nomem, nostack, preserves_flags)) };
        v
    }

    /// Four lanes as a register.
    ///
    /// # Safety
    /// The CPU runs AVX.
    #[inline(always)]
    pub(super) unsafe fn reg<const L: usize>(f: &F<L>) -> __m256d {
        assert!(L == 4);
        // SAFETY: four values read from an array of four.
        unsafe { opaque(_mm256_loadu_pd(f.0.as_ptr())) }
    }

    /// A register as four lanes.
    ///
    /// # Safety
    /// The CPU runs AVX.
    #[inline(always)]
    pub(super) unsafe fn lanes<const L: usize>(v: __m256d) -> F<L> {
        assert!(L == 4);
        let mut f = [0.0; L];
        // SAFETY: four values written into an array of four.
        unsafe { _mm256_storeu_pd(f.as_mut_ptr(), opaque(v)) };
        F(f)
    }

    /// The twelve values `x0 y0 z0 x1 | y1 z1 x2 y2 | z2 x3 y3 z3` at `p` as `[x]`, `[y]`,
    /// `[z]`: loaded as `[x0 y0 | x2 y2]`, `[z0 x1 | z2 x3]`, `[y1 z1 | y3 z3]`, each
    /// component then taken from two of these by one blend or shuffle.
    ///
    /// # Safety
    /// The CPU runs AVX; `p` points to twelve values.
    #[inline(always)]
    pub(super) unsafe fn load3<const L: usize>(p: *const f64) -> [F<L>; 3] {
        // SAFETY: every load reads two of the twelve values.
        unsafe {
            let two = |lo: usize, hi: usize| _mm256_insertf128_pd::<1>(_mm256_castpd128_pd256(_mm_loadu_pd(p.add(lo))), _mm_loadu_pd(p.add(hi)));
            let (xy, zx, yz) = (two(0, 6), two(2, 8), two(4, 10));
            [
                lanes(_mm256_blend_pd::<0b1010>(xy, zx)),
                lanes(_mm256_shuffle_pd::<0b0101>(xy, yz)),
                lanes(_mm256_blend_pd::<0b1010>(zx, yz)),
            ]
        }
    }

    /// The inverse of [`load3`]: its three registers made back from the components, put in
    /// memory order by three 128-bit permutes and stored as three 32-byte stores at `p`.
    ///
    /// # Safety
    /// The CPU runs AVX; `p` points to room for twelve values.
    #[inline(always)]
    pub(super) unsafe fn store3<const L: usize>(c: [&F<L>; 3], p: *mut f64) {
        // SAFETY: the stores write the twelve values.
        unsafe {
            let (x, y, z) = (reg(c[0]), reg(c[1]), reg(c[2]));
            let xy = _mm256_unpacklo_pd(x, y);
            let zx = _mm256_blend_pd::<0b1010>(z, x);
            let yz = _mm256_unpackhi_pd(y, z);
            _mm256_storeu_pd(p, _mm256_permute2f128_pd::<0x20>(xy, zx));
            _mm256_storeu_pd(p.add(4), _mm256_permute2f128_pd::<0x30>(yz, xy));
            _mm256_storeu_pd(p.add(8), _mm256_permute2f128_pd::<0x31>(zx, yz));
        }
    }

    /// Four rows of four values at `p` (row `l` at `p + 4 l`) as four columns: the halves of
    /// rows 0 and 2 (1 and 3) in one register each, then one unpack per column.
    ///
    /// # Safety
    /// The CPU runs AVX; `p` points to sixteen values.
    #[inline(always)]
    pub(super) unsafe fn load4<const L: usize>(p: *const f64) -> [F<L>; 4] {
        // SAFETY: every load reads two of the sixteen values.
        unsafe {
            let two = |a: usize, b: usize| _mm256_insertf128_pd::<1>(_mm256_castpd128_pd256(_mm_loadu_pd(p.add(a))), _mm_loadu_pd(p.add(b)));
            let (lo02, lo13, hi02, hi13) = (two(0, 8), two(4, 12), two(2, 10), two(6, 14));
            [
                lanes(_mm256_unpacklo_pd(lo02, lo13)),
                lanes(_mm256_unpackhi_pd(lo02, lo13)),
                lanes(_mm256_unpacklo_pd(hi02, hi13)),
                lanes(_mm256_unpackhi_pd(hi02, hi13)),
            ]
        }
    }

    /// The inverse of [`load4`]: four columns transposed into four rows by four unpacks and
    /// four 128-bit permutes, stored whole at `p`.
    ///
    /// # Safety
    /// The CPU runs AVX; `p` points to room for sixteen values.
    #[inline(always)]
    pub(super) unsafe fn store4<const L: usize>(c: [&F<L>; 4], p: *mut f64) {
        // SAFETY: the stores write the sixteen values.
        unsafe {
            let (x, y, z, w) = (reg(c[0]), reg(c[1]), reg(c[2]), reg(c[3]));
            let (xy02, xy13) = (_mm256_unpacklo_pd(x, y), _mm256_unpackhi_pd(x, y));
            let (zw02, zw13) = (_mm256_unpacklo_pd(z, w), _mm256_unpackhi_pd(z, w));
            _mm256_storeu_pd(p, _mm256_permute2f128_pd::<0x20>(xy02, zw02));
            _mm256_storeu_pd(p.add(4), _mm256_permute2f128_pd::<0x20>(xy13, zw13));
            _mm256_storeu_pd(p.add(8), _mm256_permute2f128_pd::<0x31>(xy02, zw02));
            _mm256_storeu_pd(p.add(12), _mm256_permute2f128_pd::<0x31>(xy13, zw13));
        }
    }

    /// Four pairs at `p` as their first and their second values: two loads, two permutes
    /// of halves and two unpacks.
    ///
    /// # Safety
    /// The CPU runs AVX; `p` points to eight values.
    #[inline(always)]
    pub(super) unsafe fn load2<const L: usize>(p: *const f64) -> [F<L>; 2] {
        // SAFETY: the loads read the eight values.
        unsafe {
            let (ab, cd) = (_mm256_loadu_pd(p), _mm256_loadu_pd(p.add(4)));
            let (ac, bd) = (_mm256_permute2f128_pd::<0x20>(ab, cd), _mm256_permute2f128_pd::<0x31>(ab, cd));
            [lanes(_mm256_unpacklo_pd(ac, bd)), lanes(_mm256_unpackhi_pd(ac, bd))]
        }
    }
}

impl LaneMemory for Avx {
    #[inline(always)]
    #[allow(unsafe_code)]
    fn load_vectors<const L: usize>(self, a: &[Vector3<f64>]) -> V3<L> {
        #[cfg(target_arch = "x86_64")]
        if L == 4 {
            let a = &a[..L];
            // SAFETY: an `Avx` is made only where the CPU runs AVX; `a` holds four vectors,
            // twelve values.
            let [x, y, z] = unsafe { avx::load3::<L>(a.as_ptr().cast()) };
            return V3 { x, y, z };
        }
        Portable.load_vectors(a)
    }

    #[inline(always)]
    #[allow(unsafe_code)]
    fn store_vectors<const L: usize>(self, v: &V3<L>, a: &mut [Vector3<f64>]) {
        #[cfg(target_arch = "x86_64")]
        if L == 4 {
            let a = &mut a[..L];
            // SAFETY: as in `load_vectors`.
            return unsafe { avx::store3([&v.x, &v.y, &v.z], a.as_mut_ptr().cast()) };
        }
        Portable.store_vectors(v, a)
    }

    #[inline(always)]
    #[allow(unsafe_code)]
    fn load_quaternions<const L: usize>(self, q: &[Quaternion<f64>]) -> [F<L>; 4] {
        #[cfg(target_arch = "x86_64")]
        if L == 4 {
            let q = &q[..L];
            // SAFETY: an `Avx` is made only where the CPU runs AVX; `q` holds four
            // quaternions, sixteen values, each quaternion's `[i, j, k, w]` in order.
            return unsafe { avx::load4::<L>(q.as_ptr().cast()) };
        }
        Portable.load_quaternions(q)
    }

    #[inline(always)]
    #[allow(unsafe_code)]
    fn store_quaternions<const L: usize>(self, c: &[F<L>; 4], q: &mut [Quaternion<f64>]) {
        #[cfg(target_arch = "x86_64")]
        if L == 4 {
            let q = &mut q[..L];
            // SAFETY: as in `load_quaternions`.
            return unsafe { avx::store4([&c[0], &c[1], &c[2], &c[3]], q.as_mut_ptr().cast()) };
        }
        Portable.store_quaternions(c, q)
    }

    #[inline(always)]
    #[allow(unsafe_code)]
    fn load_pairs<const L: usize>(self, a: &[[f64; 2]]) -> [F<L>; 2] {
        #[cfg(target_arch = "x86_64")]
        if L == 4 {
            let a = &a[..L];
            // SAFETY: an `Avx` is made only where the CPU runs AVX; `a` holds four pairs,
            // eight values.
            return unsafe { avx::load2::<L>(a.as_ptr().cast()) };
        }
        Portable.load_pairs(a)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::Vector3;

    #[test]
    fn lanes_give_the_bits_of_nalgebra_and_of_one_lane() {
        let a = Vector3::new(0.3, -1.7, 2.9);
        let b = Vector3::new(-4.1, 0.05, 1.3);
        let (la, lb) = (V3::<1>::from(a), V3::<1>::from(b));
        assert_eq!(la.cross(&lb).at(0), a.cross(&b));
        assert_eq!(la.dot(&lb).at(0), a.x * b.x + a.y * b.y + a.z * b.z);
        let mut wide = V3::<4>::zeros();
        let mut other = V3::<4>::zeros();
        for l in 0..4 {
            wide.set(l, &(a * (l as f64 + 0.5)));
            other.set(l, &b);
        }
        let c = wide.cross(&other);
        let d = (wide.dot(&other)).sqrt();
        for l in 0..4 {
            let one = V3::<1>::from(a * (l as f64 + 0.5));
            assert_eq!(c.at(l), one.cross(&lb).at(0));
            assert_eq!(d.at(l).to_bits(), one.dot(&lb).sqrt().at(0).to_bits());
        }
    }

    /// The AVX moves of four lanes give the portable ones' lanes, bit for bit, and their stores
    /// write only the four elements given; other widths take the portable code.
    #[test]
    #[allow(unsafe_code)]
    fn lanes_moved_by_avx_are_those_moved_element_by_element() {
        #[cfg(target_arch = "x86_64")]
        if !std::is_x86_feature_detected!("avx2") {
            return;
        }
        #[cfg(not(target_arch = "x86_64"))]
        return;
        // SAFETY: the CPU runs AVX (checked above).
        let avx = unsafe { Avx::new() };
        let vectors: Vec<Vector3<f64>> = (0..6).map(|k| Vector3::new(1.0 + k as f64, -10.5 - k as f64, 0.125 * k as f64 - 7.0)).collect();
        let quats: Vec<Quaternion<f64>> = (0..6).map(|k| Quaternion::new(0.5 + k as f64, -1.25 * k as f64, 3.0 + 0.5 * k as f64, -2.0 - k as f64)).collect();
        let pairs: Vec<[f64; 2]> = (0..6).map(|k| [2.0 + k as f64, -0.75 * k as f64]).collect();
        for first in [0, 1, 2] {
            let at = first..first + 4;
            let v4 = avx.load_vectors::<4>(&vectors[at.clone()]);
            assert_eq!(v4, Portable.load_vectors::<4>(&vectors[at.clone()]));
            for l in 0..4 {
                assert_eq!(v4.at(l), vectors[first + l]);
            }
            let q4 = avx.load_quaternions::<4>(&quats[at.clone()]);
            assert_eq!(q4, Portable.load_quaternions::<4>(&quats[at.clone()]));
            assert_eq!(q4[3].0[1], quats[first + 1].w);
            assert_eq!(q4[0].0[2], quats[first + 2].i);
            let p4 = avx.load_pairs::<4>(&pairs[at.clone()]);
            assert_eq!(p4, Portable.load_pairs::<4>(&pairs[at.clone()]));
            assert_eq!((p4[0].0[3], p4[1].0[3]), (pairs[first + 3][0], pairs[first + 3][1]));
            // Stored into arrays of guards: the four places given take the lanes, the others
            // keep their bits.
            let guard = f64::from_bits(0x7ff8_dead_beef_0001);
            let mut out = vec![Vector3::repeat(guard); 6];
            avx.store_vectors(&v4, &mut out[at.clone()]);
            let mut qout = vec![Quaternion::new(guard, guard, guard, guard); 6];
            avx.store_quaternions(&q4, &mut qout[at.clone()]);
            for k in 0..6 {
                let inside = at.contains(&k);
                let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
                let want = if inside { bits(vectors[k].as_slice()) } else { vec![guard.to_bits(); 3] };
                assert_eq!(bits(out[k].as_slice()), want, "vector {k} from {first}");
                let want = if inside { bits(quats[k].coords.as_slice()) } else { vec![guard.to_bits(); 4] };
                assert_eq!(bits(qout[k].coords.as_slice()), want, "quaternion {k} from {first}");
            }
        }
        // Two lanes take the portable code.
        assert_eq!(avx.load_vectors::<2>(&vectors[1..3]), Portable.load_vectors::<2>(&vectors[1..3]));
    }

    #[test]
    fn select_takes_lane_by_lane() {
        let x = F([1.0, -2.0, 3.0, f64::NAN]);
        let m = x.gt(F::splat(0.0));
        assert_eq!(m, M([true, false, true, false]));
        let s = F::select(m, x, F::splat(9.0));
        assert_eq!(s.0[..3], [1.0, 9.0, 3.0]);
        assert_eq!(s.0[3], 9.0);
        assert_eq!((!m & M::splat(true)).0, [false, true, false, true]);
        assert_eq!(F([2.5, -7.0]).clamp_sym(F::splat(2.0)).0, [2.0, -2.0]);
    }

    #[test]
    fn condition_bits_put_lane_l_at_bit_l() {
        let x = F([1.0, -2.0, 3.0, f64::NAN, 0.5, -0.0, 7.0, -1.0]);
        let m = x.gt(F::splat(0.0));
        assert_eq!(m.bits(), 0b0101_0101);
        assert_eq!((!m).bits(), 0b1010_1010);
        assert_eq!(M([true]).bits(), 1);
        assert_eq!(M([false; 32]).bits(), 0);
        assert_eq!(M([true; 32]).bits(), u32::MAX);
        for l in 0..8 {
            assert_eq!(m.bits() >> l & 1 != 0, m.0[l], "lane {l}");
        }
    }

    #[test]
    fn max_and_min_follow_their_nan_and_tie_rules() {
        let nan = f64::NAN;
        let x = F([1.0, -3.0, nan, 0.0, -0.0]);
        let o = F([-2.0, 4.0, 5.0, -0.0, 0.0]);
        // The larger, the other value for a NaN self, the other of equal values.
        let max = x.max(o).0.map(f64::to_bits);
        assert_eq!(max, [1.0, 4.0, 5.0, -0.0, 0.0].map(f64::to_bits));
        let min = x.min(o).0.map(f64::to_bits);
        assert_eq!(min, [-2.0, -3.0, 5.0, -0.0, 0.0].map(f64::to_bits));
        // A NaN in the other operand is returned.
        assert!(F([1.0]).max(F([nan])).0[0].is_nan());
        assert!(F([1.0]).min(F([nan])).0[0].is_nan());
        // As `f64::max` and `f64::min` wherever the other operand is a number and the values differ.
        for (a, b) in [(1.0, -2.0), (-3.0, 4.0), (nan, 5.0), (2.0, 2.5)] {
            assert_eq!(F([a]).max(F([b])).0[0], a.max(b));
            assert_eq!(F([a]).min(F([b])).0[0], a.min(b));
        }
        // A NaN clamps to the lower bound, as before.
        assert_eq!(F([nan]).clamp_sym(F::splat(2.0)).0, [-2.0]);
    }
}
