//! Lees-Edwards sliding-brick boundary conditions.
//!
//! The box spans `[0, Lx) x [0, Ly) x [0, Lz)`. The periodic image above (`y + Ly`) is shifted in
//! x by the offset `Delta = gd Ly t (mod Lx)` and moves with `+gd Ly` in x; the one below by
//! `-Delta` and `-gd Ly`. A particle that leaves through the top re-enters at the bottom with
//! `x -= Delta` and `v_x -= gd Ly` (and the reverse through the bottom).
//!
//! Unwrapping: the box counts the whole turns of the offset (`D = Delta + turns Lx` is the
//! total shift `sum gd Ly dt` of the image above, scaled with x when the box is rescaled, as
//! the positions are), and the image counters of a particle are
//! kept such that `r + (n_x Lx + n_y D, n_y Ly, n_z Lz)` ([`unwrap_position`]) is its position
//! in the infinite sheared lattice of images: continuous in time, moving with the particle's
//! velocity plus the velocity `n_y gd Ly` of the image it is in (the convention of LAMMPS'
//! image flags with a tilted box).

use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};
use crate::lanes::{F, M, V3};

/// A periodic box with a Lees-Edwards shear offset in y.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct LeesEdwardsBox {
    pub(crate) lengths: [f64; 3],
    pub(crate) inverse: [f64; 3],
    pub(crate) shear_rate: f64,
    pub(crate) offset: f64,
    /// Whole turns of the offset since the box was made: the total shift of the image above is
    /// `offset + turns Lx`.
    #[serde(default)]
    pub(crate) turns: i64,
    /// Strain path `sum |gd| dt`, for the neighbour-list criterion (it grows whatever the sign
    /// of the shear rate, so a reversal cannot hide a shift).
    #[serde(default)]
    pub(crate) strain_path: f64,
}

/// Which periodic image of particle j a branch vector refers to: the y image index (-1, 0 or +1
/// for the image below, in, or above the box) decides the x shift and velocity jump.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Image {
    /// y image of j relative to i's box: the image sits at `r_j + shift_y (Ly e_y + Delta e_x)`.
    pub shift_y: i32,
}

/// Longest box side, in `D_s`: at 1e9 an f64 position still resolves 1e-7 of a diameter.
pub const MAX_BOX_LENGTH: f64 = 1e9;

impl LeesEdwardsBox {
    /// A box of the given lengths, shear rate `gd` and initial offset 0.
    pub fn new(lengths: [f64; 3], shear_rate: f64) -> Result<Self> {
        for (k, &l) in lengths.iter().enumerate() {
            if !(l.is_finite() && l > 0.0 && l <= MAX_BOX_LENGTH) {
                let field = ["box.lx", "box.ly", "box.lz"][k];
                return Err(Error::invalid(
                    field,
                    l,
                    format!(
                        "0 < length <= {MAX_BOX_LENGTH:e} (beyond it positions no longer resolve the overlaps of contacts)"
                    ),
                ));
            }
        }
        if !shear_rate.is_finite() {
            return Err(Error::invalid("shear_rate", shear_rate, "a finite number"));
        }
        Ok(LeesEdwardsBox {
            lengths,
            inverse: lengths.map(|l| 1.0 / l),
            shear_rate,
            offset: 0.0,
            turns: 0,
            strain_path: 0.0,
        })
    }

    /// Box lengths `(Lx, Ly, Lz)`.
    #[inline]
    pub fn lengths(&self) -> [f64; 3] {
        self.lengths
    }

    /// Volume `Lx Ly Lz`.
    #[inline]
    pub fn volume(&self) -> f64 {
        self.lengths.iter().product()
    }

    /// Shear rate `gd`.
    #[inline]
    pub fn shear_rate(&self) -> f64 {
        self.shear_rate
    }

    /// Sets the shear rate from now on (the offset keeps its value).
    pub fn set_shear_rate(&mut self, shear_rate: f64) {
        self.shear_rate = shear_rate;
    }

    /// Current offset `Delta` in `[0, Lx)`.
    #[inline]
    pub fn offset(&self) -> f64 {
        self.offset
    }

    /// Whole turns of the offset since the box was made (see [`LeesEdwardsBox::total_offset`]).
    #[inline]
    pub fn turns(&self) -> i64 {
        self.turns
    }

    /// Total x shift `D = offset + turns Lx` of the image above since the box was made
    /// (`sum gd Ly dt`, not wrapped, scaled with x by every rescaling of the box, like the
    /// positions): what [`unwrap_position`] adds per y image.
    #[inline]
    pub fn total_offset(&self) -> f64 {
        self.offset + self.turns as f64 * self.lengths[0]
    }

    /// Sets the whole turns of the offset (for states read back from a file).
    pub fn with_turns(mut self, turns: i64) -> Self {
        self.turns = turns;
        self
    }

    /// Strain path since the box was made, `sum |gd| dt`.
    #[inline]
    pub fn strain_path(&self) -> f64 {
        self.strain_path
    }

    /// Sets the offset, wrapped into `[0, Lx)` (for states read back from a file); the turns
    /// are left as they are.
    pub fn with_offset(mut self, offset: f64) -> Self {
        self.offset = offset.rem_euclid(self.lengths[0]);
        if self.offset >= self.lengths[0] {
            self.offset = 0.0;
        }
        self
    }

    /// The xy tilt of the standard triclinic cell of this box: the offset brought into
    /// `[-Lx/2, Lx/2)` ([`triclinic_tilt`]).
    #[inline]
    pub fn tilt(&self) -> f64 {
        triclinic_tilt(self.offset, self.lengths[0])
    }

    /// The edge vectors of the standard triclinic cell, as rows ([`triclinic_cell`]).
    pub fn cell(&self) -> [[f64; 3]; 3] {
        triclinic_cell(self.lengths, self.offset)
    }

    /// Velocity jump `gd Ly` of the image above.
    #[inline]
    pub fn velocity_jump(&self) -> f64 {
        self.shear_rate * self.lengths[1]
    }

    /// Streaming velocity `gd (y - Ly/2)` of the imposed linear profile at height `y`
    /// ([`LeesEdwardsBox::streaming_velocity_lanes`] with one lane).
    #[inline]
    pub fn streaming_velocity(&self, y: f64) -> f64 {
        self.streaming_velocity_lanes(F([y])).0[0]
    }

    /// [`LeesEdwardsBox::streaming_velocity`] of `L` heights.
    #[inline(always)]
    pub fn streaming_velocity_lanes<const L: usize>(&self, y: F<L>) -> F<L> {
        F::splat(self.shear_rate) * (y - 0.5 * self.lengths[1])
    }

    /// Advances the offset by one time step.
    #[inline]
    pub fn advance(&mut self, dt: f64) {
        let d = self.shear_rate * self.lengths[1] * dt;
        self.strain_path += (self.shear_rate * dt).abs();
        let lx = self.lengths[0];
        let o = self.offset + d;
        self.offset = o.rem_euclid(lx);
        if self.offset >= lx {
            self.offset = 0.0;
        }
        // The whole box lengths the wrap took off (0 when it took none: then o is the offset).
        self.turns += ((o - self.offset) / lx).round() as i64;
    }

    /// Scales the box (and the offset) by `factor` in every direction.
    pub fn scale(&mut self, factor: f64) {
        self.scale_axes([factor; 3]);
    }

    /// Scales each box length by its own factor; the offset (an x distance) scales with x, and
    /// so does the total offset (the turns stay).
    pub fn scale_axes(&mut self, factors: [f64; 3]) {
        for (l, f) in self.lengths.iter_mut().zip(factors) {
            *l *= f;
        }
        self.inverse = self.lengths.map(|l| 1.0 / l);
        self.offset *= factors[0];
    }

    /// [`LeesEdwardsBox::wrap`], returning the number of box lengths subtracted along each axis
    /// (for x, not counting the offset shift of a y crossing).
    #[inline(always)]
    pub fn wrap_image(&self, r: &mut Vector3<f64>, v: &mut Vector3<f64>) -> [i32; 3] {
        if self.contains(r) {
            return [0; 3];
        }
        self.wrap_image_outside(r, v)
    }

    /// Whether `r` lies in the box, `[0, L)` on each axis (where [`LeesEdwardsBox::wrap`]
    /// leaves it as it is); false for a NaN.
    #[inline(always)]
    pub fn contains(&self, r: &Vector3<f64>) -> bool {
        self.contains_lanes(&V3::from(*r)).0[0]
    }

    /// [`LeesEdwardsBox::contains`] of `L` positions.
    #[inline(always)]
    pub fn contains_lanes<const L: usize>(&self, r: &V3<L>) -> M<L> {
        let [lx, ly, lz] = self.lengths.map(F::splat);
        let zero = F::splat(0.0);
        // One branch for the caller, not six: `&` does not short-circuit.
        zero.le(r.x) & r.x.lt(lx) & zero.le(r.y) & r.y.lt(ly) & zero.le(r.z) & r.z.lt(lz)
    }

    /// [`LeesEdwardsBox::wrap_image`] of a position outside the box (rare: out of line, so
    /// that the test above inlines into the drift).
    #[cold]
    #[inline(never)]
    fn wrap_image_outside(&self, r: &mut Vector3<f64>, v: &mut Vector3<f64>) -> [i32; 3] {
        let r0 = *r;
        self.wrap(r, v);
        let ny = ((r0.y - r.y) * self.inverse[1]).round();
        let nx = ((r0.x - ny * self.offset - r.x) * self.inverse[0]).round();
        let nz = ((r0.z - r.z) * self.inverse[2]).round();
        [nx as i32, ny as i32, nz as i32]
    }

    /// Adds the crossings `k` that [`LeesEdwardsBox::wrap_image`] returned to a particle's image
    /// counters, in the convention of [`unwrap_position`]: a y crossing moved x by the offset
    /// `D - turns Lx`, so the x count also takes off `k_y turns`.
    #[inline]
    pub fn count_crossings(&self, k: [i32; 3], image: &mut [i32; 3]) {
        image[0] += k[0] - k[1] * self.turns as i32;
        image[1] += k[1];
        image[2] += k[2];
    }

    /// Wraps a position into the box, applying the Lees-Edwards shift to x and `vx`.
    #[inline]
    pub fn wrap(&self, r: &mut Vector3<f64>, v: &mut Vector3<f64>) {
        let [lx, ly, lz] = self.lengths;
        // Particles move far less than a box length per step: one image shift is the rule, the
        // loop only guards against a position a rounding error below 0 landing on Ly.
        for _ in 0..4 {
            let n = if r.y >= ly {
                1.0
            } else if r.y < 0.0 {
                -1.0
            } else {
                break;
            };
            r.y -= n * ly;
            r.x -= n * self.offset;
            v.x -= n * self.velocity_jump();
        }
        if !(r.y >= 0.0 && r.y < ly) && r.y.is_finite() {
            let n = (r.y / ly).floor();
            r.y -= n * ly;
            r.x -= n * self.offset;
            v.x -= n * self.velocity_jump();
            if r.y >= ly {
                r.y = 0.0;
            }
        }
        r.x = wrap_periodic(r.x, lx);
        r.z = wrap_periodic(r.z, lz);
    }

    /// Minimum-image branch vector `r_i - r_j'` for `dr = r_i - r_j` (both in the box), and the
    /// image of j it refers to: [`LeesEdwardsBox::minimum_image_lanes`] with one lane.
    #[inline]
    pub fn minimum_image(&self, dr: &Vector3<f64>) -> (Vector3<f64>, Image) {
        let mut d = V3::from(*dr);
        let shift = self.minimum_image_lanes::<1>(&mut d);
        (
            d.at(0),
            Image {
                shift_y: shift.at(0) as i32,
            },
        )
    }

    /// The minimum image of `L` separations at once ([`crate::lanes`]), replaced in place;
    /// returns each lane's `shift_y` (-1, 0 or 1, as a float). Branch-free, so that the lanes
    /// vectorise, with the bits of one lane whatever the instruction set.
    #[inline(always)]
    pub fn minimum_image_lanes<const L: usize>(&self, d: &mut V3<L>) -> F<L> {
        let [lx, ly, lz] = self.lengths;
        let [ix, _, iz] = self.inverse;
        let half = F::splat(0.5 * ly);
        // The y image: -1, 0 or +1.
        let one = F::splat(1.0);
        let s = F::select(
            d.y.gt(half),
            one,
            F::select(d.y.lt(-half), -one, F::splat(0.0)),
        );
        d.y = d.y - s * ly;
        let x = d.x - s * self.offset;
        d.x = x - lx * round_to_integer(x * ix);
        d.z = d.z - lz * round_to_integer(d.z * iz);
        s
    }

    /// Velocity of j's image minus j's own velocity, `shift_y gd Ly e_x`.
    #[inline]
    pub fn image_velocity(&self, image: Image) -> Vector3<f64> {
        Vector3::new(image.shift_y as f64 * self.velocity_jump(), 0.0, 0.0)
    }
}

/// Nearest integer (ties to even) of `x` for `|x| < 2^51`, by the add-and-subtract trick: no
/// libm call on CPUs without a rounding instruction.
#[inline]
fn round_to_integer<X>(x: X) -> X
where
    X: std::ops::Add<f64, Output = X> + std::ops::Sub<f64, Output = X>,
{
    const SHIFT: f64 = 6_755_399_441_055_744.0; // 2^52 + 2^51
    (x + SHIFT) - SHIFT
}

/// `x` wrapped into `[0, l)`; the same value as `rem_euclid` for `x` in `[-l, 2l)`.
#[inline]
fn wrap_periodic(x: f64, l: f64) -> f64 {
    let w = if x >= l {
        x - l
    } else if x < 0.0 {
        x + l
    } else {
        return x;
    };
    if w >= 0.0 && w < l {
        w
    } else {
        let w = x.rem_euclid(l);
        if w >= l { 0.0 } else { w }
    }
}

/// The xy tilt of the triclinic cell equivalent to a Lees-Edwards box of x length `lx` and
/// offset `offset`: `offset - k lx` in `[-lx/2, lx/2)`, for the integer `k` that brings it there.
/// The cell's lattice vector `(tilt, Ly, 0)` differs from the image translation
/// `(offset, Ly, 0)` by a whole `lx` along x, so both describe the same periodic system; the
/// tilt is the smallest such shear (no cell more tilted than 45 degrees for a cubic box).
pub fn triclinic_tilt(offset: f64, lx: f64) -> f64 {
    let t = offset - lx * (offset / lx + 0.5).floor();
    // Rounding can land one ulp outside the half-open range.
    if t >= 0.5 * lx {
        t - lx
    } else if t < -0.5 * lx {
        t + lx
    } else {
        t
    }
}

/// The edge vectors, as rows, of the standard triclinic cell (LAMMPS', H5MD's and OVITO's
/// convention) of a Lees-Edwards box of `lengths` and `offset`: `a = (Lx, 0, 0)`,
/// `b = (tilt, Ly, 0)`, `c = (0, 0, Lz)`, with the tilt of [`triclinic_tilt`]; origin at 0.
pub fn triclinic_cell(lengths: [f64; 3], offset: f64) -> [[f64; 3]; 3] {
    let [lx, ly, lz] = lengths;
    [[lx, 0.0, 0.0], [triclinic_tilt(offset, lx), ly, 0.0], [0.0, 0.0, lz]]
}

/// The unwrapped position of a particle at `r` in a box of `lengths` and total offset
/// `total_offset` ([`LeesEdwardsBox::total_offset`]), with image counters `image`
/// ([`LeesEdwardsBox::count_crossings`]): `r + (n_x Lx + n_y D, n_y Ly, n_z Lz)`, its position
/// in the infinite lattice of sheared images, continuous across every crossing.
#[inline]
pub fn unwrap_position(r: [f64; 3], image: [i32; 3], total_offset: f64, lengths: [f64; 3]) -> [f64; 3] {
    [
        r[0] + image[0] as f64 * lengths[0] + image[1] as f64 * total_offset,
        r[1] + image[1] as f64 * lengths[1],
        r[2] + image[2] as f64 * lengths[2],
    ]
}

/// Position `r` of the box `[0, Lx) x [0, Ly) x [0, Lz)` moved by a lattice vector of the
/// triclinic cell `cell` (rows, [`triclinic_cell`]) into that cell: `y` and `z` are unchanged
/// (the box and the cell share them) and `x` moves by a whole `Lx` to lie in
/// `[tilt y / Ly, tilt y / Ly + Lx)`.
pub fn wrap_into_cell(r: [f64; 3], cell: &[[f64; 3]; 3]) -> [f64; 3] {
    let (lx, tilt, ly) = (cell[0][0], cell[1][0], cell[1][1]);
    let start = tilt * (r[1] / ly);
    let mut x = r[0] - lx * ((r[0] - start) / lx).floor();
    // Rounding can leave x one ulp outside [start, start + lx).
    if x >= start + lx {
        x -= lx;
    } else if x < start {
        x += lx;
    }
    [x, r[1], r[2]]
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A position is inside when every coordinate is in `[0, L)`: 0 is, L, a negative zero's
    /// neighbour below 0 and NaN are not; each lane of `contains_lanes` answers for its own
    /// position, as `contains` does.
    #[test]
    fn the_box_contains_the_half_open_cell_lane_by_lane() {
        let b = LeesEdwardsBox::new([10.0, 8.0, 6.0], 0.01).unwrap();
        let below = -f64::MIN_POSITIVE;
        let cases = [
            (Vector3::new(0.0, 0.0, 0.0), true),
            (Vector3::new(9.999, 7.999, 5.999), true),
            (Vector3::new(-0.0, 4.0, 3.0), true),
            (Vector3::new(10.0, 4.0, 3.0), false),
            (Vector3::new(5.0, 8.0, 3.0), false),
            (Vector3::new(5.0, 4.0, 6.0), false),
            (Vector3::new(below, 4.0, 3.0), false),
            (Vector3::new(5.0, below, 3.0), false),
            (Vector3::new(5.0, 4.0, below), false),
            (Vector3::new(f64::NAN, 4.0, 3.0), false),
            (Vector3::new(5.0, f64::NAN, 3.0), false),
            (Vector3::new(5.0, 4.0, f64::NAN), false),
        ];
        for (r, inside) in cases {
            assert_eq!(b.contains(&r), inside, "{r:?}");
        }
        // Four at a time, every case in every lane beside the others.
        for k in 0..cases.len() {
            let mut lanes = V3::<4>::zeros();
            for l in 0..4 {
                lanes.set(l, &cases[(k + 5 * l) % cases.len()].0);
            }
            let got = b.contains_lanes(&lanes);
            for l in 0..4 {
                assert_eq!(got.0[l], cases[(k + 5 * l) % cases.len()].1, "lane {l} of {k}");
            }
        }
    }

    #[test]
    fn image_counters_follow_crossings() {
        let b = LeesEdwardsBox::new([10.0, 8.0, 6.0], 0.01)
            .unwrap()
            .with_offset(7.5);
        let mut v = Vector3::zeros();
        // Through the top (x shifted by -7.5 lands below 0: one more x image) and the -z face.
        let mut r = Vector3::new(5.0, 8.1, -0.2);
        assert_eq!(b.wrap_image(&mut r, &mut v), [-1, 1, -1]);
        assert!((r.x - 7.5).abs() < 1e-12 && (r.z - 5.8).abs() < 1e-12);
        let mut r = Vector3::new(10.3, 4.0, 3.0);
        assert_eq!(b.wrap_image(&mut r, &mut v), [1, 0, 0]);
        let mut r = Vector3::new(1.0, 4.0, 3.0);
        assert_eq!(b.wrap_image(&mut r, &mut v), [0, 0, 0]);
    }

    #[test]
    fn unwrapped_positions_follow_the_motion_through_the_sheared_images() {
        // A particle in free flight with a constant velocity U in the infinite sheared lattice,
        // for long enough that it crosses the top many times and the offset turns several
        // times (gd Ly t = 70 against Lx = 10). In the box its velocity is U less the velocity
        // n_y gd Ly of the image it is in; its unwrapped position must be the straight line.
        for gd in [0.37, -0.21] {
            let mut b = LeesEdwardsBox::new([10.0, 8.0, 6.0], gd).unwrap();
            let (dt, u0) = (0.01, Vector3::new(1.3, 9.0, -2.1));
            let start = Vector3::new(4.0, 1.0, 2.0);
            let (mut r, mut image) = (start, [0; 3]);
            let mut v = u0;
            let mut crossed = 0;
            for step in 1..=2500 {
                b.advance(dt);
                r += v * dt;
                let k = b.wrap_image(&mut r, &mut v);
                crossed += k[1].abs();
                b.count_crossings(k, &mut image);
                let u = unwrap_position([r.x, r.y, r.z], image, b.total_offset(), b.lengths());
                let want = start + u0 * (step as f64 * dt);
                for d in 0..3 {
                    assert!((u[d] - want[d]).abs() < 1e-9, "gd {gd} step {step} axis {d}: {} vs {}", u[d], want[d]);
                }
                // The box velocity is U less the image's velocity.
                assert!((v.x + image[1] as f64 * b.velocity_jump() - u0.x).abs() < 1e-12);
            }
            assert!(crossed >= 20, "{crossed} crossings");
            assert!(b.turns().abs() >= 3, "{} turns", b.turns());
            assert!((b.total_offset() - gd * 8.0 * 25.0).abs() < 1e-9);
        }
    }

    #[test]
    fn crossing_the_top_shifts_by_offset_and_jump() {
        let mut b = LeesEdwardsBox::new([10.0, 8.0, 6.0], 0.01).unwrap();
        for _ in 0..1234 {
            b.advance(0.01);
        }
        let delta = b.offset();
        assert!((delta - (0.01 * 8.0 * 0.01 * 1234.0_f64).rem_euclid(10.0)).abs() < 1e-12);
        let mut r = Vector3::new(5.0, 8.1, 3.0);
        let mut v = Vector3::new(0.2, 0.1, 0.0);
        b.wrap(&mut r, &mut v);
        assert!((r.y - 0.1).abs() < 1e-15);
        assert_eq!(r.x, (5.0 - delta).rem_euclid(10.0));
        assert_eq!(v.x, 0.2 - 0.01 * 8.0);
    }

    #[test]
    fn minimum_image_across_the_sheared_boundary() {
        let b = LeesEdwardsBox::new([10.0, 10.0, 10.0], 0.1)
            .unwrap()
            .with_offset(3.0);
        // i near the top, j near the bottom: j's image above is at x_j + 3.
        let ri = Vector3::new(4.0, 9.5, 5.0);
        let rj = Vector3::new(1.2, 0.3, 5.0);
        let (d, im) = b.minimum_image(&(ri - rj));
        assert_eq!(im.shift_y, 1);
        assert!(
            (d - Vector3::new(4.0 - 4.2, 9.5 - 10.3, 0.0)).norm() < 1e-12,
            "{d}"
        );
        assert_eq!(b.image_velocity(im).x, 0.1 * 10.0);
    }

    #[test]
    fn fast_rounding_and_wrapping_agree_with_std() {
        for x in [
            -2.7, -2.5, -1.5, -0.5, -0.2, 0.0, 0.49, 0.5, 1.5, 2.5001, 3.7,
        ] {
            let r = round_to_integer(x);
            assert!(
                (r - x.round()).abs() <= 1.0 && (r - x).abs() <= 0.5,
                "{x}: {r}"
            );
        }
        for x in [-9.99, -3.0, -1e-17, 0.0, 4.2, 10.0, 19.9] {
            let w = wrap_periodic(x, 10.0);
            let expect = x.rem_euclid(10.0);
            assert_eq!(w, if expect >= 10.0 { 0.0 } else { expect }, "{x}");
        }
    }

    #[test]
    fn tilt_is_the_offset_brought_into_the_half_open_range() {
        let lx = 10.0;
        for (offset, tilt) in [(0.0, 0.0), (4.999, 4.999), (5.0, -5.0), (9.99, -0.01), (-5.0, -5.0), (15.0, -5.0)] {
            let t = triclinic_tilt(offset, lx);
            assert!((t - tilt).abs() < 1e-12, "offset {offset}: tilt {t}, expected {tilt}");
            assert!((-0.5 * lx..0.5 * lx).contains(&t));
            // The same lattice: the tilt differs from the offset by whole box lengths.
            let k = (offset - t) / lx;
            assert!((k - k.round()).abs() < 1e-12);
        }
        // Just below Lx: the tilt must not round up to +Lx/2.
        let t = triclinic_tilt(lx * (1.0 - f64::EPSILON), lx);
        assert!((-0.5 * lx..0.5 * lx).contains(&t));
    }

    #[test]
    fn wrapped_positions_lie_in_the_cell_and_are_images_of_the_box_positions() {
        use rand::{Rng, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        let lengths = [7.0, 5.0, 3.0];
        for _ in 0..2000 {
            let offset = rng.random_range(0.0..7.0);
            let cell = triclinic_cell(lengths, offset);
            let r = [rng.random_range(0.0..7.0), rng.random_range(0.0..5.0), rng.random_range(0.0..3.0)];
            let w = wrap_into_cell(r, &cell);
            // Fractional coordinates in the cell's basis lie in [0, 1).
            let sy = w[1] / cell[1][1];
            let sx = (w[0] - cell[1][0] * sy) / cell[0][0];
            assert!((0.0..1.0).contains(&sx) && (0.0..1.0).contains(&sy), "{r:?} -> {w:?}");
            assert_eq!((w[1], w[2]), (r[1], r[2]));
            let k = (w[0] - r[0]) / lengths[0];
            assert!((k - k.round()).abs() < 1e-12);
        }
    }
}

