//! The precision of a lattice's forces, rates and transforms: `f64`, or `f32` for speed.
//!
//! The state (strains, basins) is `f64` in either case, so that small increments of large
//! strains are not rounded away; only the forces, the projected rates and the FFT work in the
//! chosen [`Real`]. Every operation is IEEE-rounded in that type, so runs are as reproducible in
//! `f32` as in `f64`.

use std::fmt::Debug;
use std::ops::{Add, AddAssign, Div, Mul, MulAssign, Neg, Sub, SubAssign};

/// The precision a lattice point computes its forces, rates and transforms in.
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize), serde(rename_all = "snake_case"))]
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub enum Precision {
    /// Double precision throughout.
    #[default]
    F64,
    /// Single-precision forces, rates and FFTs on a double-precision state: faster, with a
    /// relative error of about 1e-7 in each rate (`docs/ACCURACY.md` gives what it does to the
    /// results).
    F32,
}

impl Precision {
    pub const ALL: [Precision; 2] = [Self::F64, Self::F32];

    pub fn name(self) -> &'static str {
        match self {
            Self::F64 => "f64",
            Self::F32 => "f32",
        }
    }
}

/// A floating-point type the lattice can compute its rates in.
pub trait Real:
    rustfft::FftNum
    + Default
    + PartialOrd
    + Debug
    + Add<Output = Self>
    + Sub<Output = Self>
    + Mul<Output = Self>
    + Div<Output = Self>
    + Neg<Output = Self>
    + AddAssign
    + SubAssign
    + MulAssign
{
    /// `"f64"` or `"f32"`.
    const NAME: &'static str;
    const PRECISION: Precision;
    /// `1.5 * 2^m` (`m` mantissa bits): adding and subtracting it rounds to an integer.
    const ROUNDER: Self;
    /// `ln 2` split so that `k * LN2_HI` is exact for the small `k` of [`crate::forces`].
    const LN2_HI: Self;
    const LN2_LO: Self;

    /// The nearest value of this type.
    fn of(x: f64) -> Self;
    /// The exact `f64` value.
    fn get(self) -> f64;
    /// `x` clamped to `[lo, hi]`.
    fn clamp_to(self, lo: Self, hi: Self) -> Self;
    /// `2^k`, where `shifted = x + ROUNDER` rounded `x` to the integer `k` (held in its low
    /// mantissa bits), for `k` in the normal exponent range.
    fn pow2_of_rounded(shifted: Self) -> Self;
    /// `self`, negated if the integer `k` that `shifted = x + ROUNDER` rounded `x` to is odd (its
    /// parity is the lowest mantissa bit of `shifted`): a sign flip by bit operations, off the
    /// multiplier. For `|x| < 2^(m-1)`.
    fn negate_if_odd(self, shifted: Self) -> Self;
    /// `self * a + b`, rounded once (fused multiply-add): one instruction in the vector copies of
    /// [`crate::simd`], libm's correctly rounded `fma` in the baseline, the same bits either way.
    fn fma(self, a: Self, b: Self) -> Self;
}

impl Real for f64 {
    const NAME: &'static str = "f64";
    const PRECISION: Precision = Precision::F64;
    const ROUNDER: Self = 6_755_399_441_055_744.0;
    const LN2_HI: Self = f64::from_bits(0x3fe6_2e42_fee0_0000);
    const LN2_LO: Self = f64::from_bits(0x3dea_39ef_3579_3c76);

    #[inline(always)]
    fn of(x: f64) -> Self {
        x
    }
    #[inline(always)]
    fn get(self) -> f64 {
        self
    }
    #[inline(always)]
    fn clamp_to(self, lo: Self, hi: Self) -> Self {
        self.clamp(lo, hi)
    }
    #[inline(always)]
    fn fma(self, a: Self, b: Self) -> Self {
        self.mul_add(a, b)
    }
    #[inline(always)]
    fn negate_if_odd(self, shifted: Self) -> Self {
        f64::from_bits(self.to_bits() ^ (shifted.to_bits() << 63))
    }
    #[inline(always)]
    fn pow2_of_rounded(shifted: Self) -> Self {
        f64::from_bits(shifted.to_bits().wrapping_add(1023) << 52)
    }
}

impl Real for f32 {
    const NAME: &'static str = "f32";
    const PRECISION: Precision = Precision::F32;
    const ROUNDER: Self = 12_582_912.0;
    // fdlibm's single-precision split (e_expf.c).
    const LN2_HI: Self = f32::from_bits(0x3f31_7180);
    const LN2_LO: Self = f32::from_bits(0x3717_f7d1);

    #[inline(always)]
    fn of(x: f64) -> Self {
        x as f32
    }
    #[inline(always)]
    fn get(self) -> f64 {
        f64::from(self)
    }
    #[inline(always)]
    fn clamp_to(self, lo: Self, hi: Self) -> Self {
        self.clamp(lo, hi)
    }
    #[inline(always)]
    fn fma(self, a: Self, b: Self) -> Self {
        self.mul_add(a, b)
    }
    #[inline(always)]
    fn negate_if_odd(self, shifted: Self) -> Self {
        f32::from_bits(self.to_bits() ^ (shifted.to_bits() << 31))
    }
    #[inline(always)]
    fn pow2_of_rounded(shifted: Self) -> Self {
        f32::from_bits(shifted.to_bits().wrapping_add(127) << 23)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn pow2<R: Real>(k: i32) -> f64 {
        let shifted = R::of(f64::from(k)) + R::ROUNDER;
        R::pow2_of_rounded(shifted).get()
    }

    #[test]
    fn powers_of_two_from_the_rounder() {
        for k in -100..100 {
            assert_eq!(pow2::<f64>(k), 2f64.powi(k), "f64 k = {k}");
            assert_eq!(pow2::<f32>(k), 2f64.powi(k), "f32 k = {k}");
        }
    }

    #[test]
    fn negation_follows_the_parity_of_the_rounded_integer() {
        fn check<R: Real>() {
            for k in -1000..1000 {
                for frac in [-0.49, -0.25, 0.0, 0.3, 0.49] {
                    let x = R::of(f64::from(k) + frac);
                    let shifted = x + R::ROUNDER;
                    let want = if k % 2 == 0 { 1.5 } else { -1.5 };
                    assert_eq!(R::of(1.5).negate_if_odd(shifted).get(), want, "{} k = {k}, frac {frac}", R::NAME);
                }
            }
        }
        check::<f64>();
        check::<f32>();
    }

    #[test]
    fn ln2_splits_add_up() {
        assert!((f64::LN2_HI + f64::LN2_LO - std::f64::consts::LN_2).abs() < 1e-17);
        assert!((f64::from(f32::LN2_HI) + f64::from(f32::LN2_LO) - std::f64::consts::LN_2).abs() < 1e-10);
    }
}
