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
