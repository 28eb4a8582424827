//! The lattice's local forces (MODEL.md §2), `f1 = -B e1 + alpha sech^2(alpha e1) U2(e2)`,
//! `f2 = -A(e1) U2'(e2)`, `f3 = -U3'(e3)`, written as branch-free arithmetic the compiler
//! vectorises.
//!
//! libm's `sin`, `cos` and `tanh` are opaque calls; with three of them per site they cost more
//! than all the FFTs of a step. Here they are short polynomials after an add-only range
//! reduction, accurate to a few ulp (the tests compare them with libm), so the loop over a row
//! compiles to packed instructions even for the baseline x86-64 target (SSE2, no FMA, no
//! `roundpd`).

use std::f64::consts::{LOG2_E, PI};

use crate::coupling::Coupling;

/// Adding and subtracting `1.5 * 2^52` rounds an `f64` of magnitude below `2^51` to the nearest
/// integer (ties to even) with two additions, which vectorise where `round` does not.
const ROUNDER: f64 = 6_755_399_441_055_744.0;

/// Nearest integer to `x`, for `|x| < 2^51`.
#[inline(always)]
pub fn round_fast(x: f64) -> f64 {
    (x + ROUNDER) - ROUNDER
}

// Near-minimax polynomials in `y = r^2` on `[0, 1/4]`, highest degree first, from mpmath at 40
// digits: `chebyfit(lambda y: sin(pi sqrt(y)) / (pi sqrt(y)), [0, 0.25], 8)` (error 1.1e-16) and
// `chebyfit(lambda y: cos(pi sqrt(y)), [0, 0.25], 9)` (error 3.9e-18).
#[allow(clippy::excessive_precision)]
const SIN_P: [f64; 8] = [
    -6.7270425170826265e-06,
    0.00014832827396380304,
    -0.002346059829910968,
    0.026147845336487233,
    -0.19075182396433998,
    0.8117424252784269,
    -1.6449340668481678,
    0.9999999999999999,
];
#[allow(clippy::excessive_precision)]
const COS_P: [f64; 9] = [
    4.149564353942586e-06,
    -0.00010456655338748738,
    0.0019295562724817132,
    -0.025806888737002202,
    0.23533063012953284,
    -1.335262768843447,
    4.058712126416497,
    -4.934802200544676,
    1.0,
];

/// Polynomial with coefficients highest degree first, as four interleaved Horner chains in
/// `y^4` (degrees `= 0, 1, 2, 3 mod 4`) joined at the end. A single Horner chain is one long
/// dependency: with a loop body this large the CPU cannot overlap iterations, and latency, not
/// arithmetic, set the force loop's speed. Four chains cut it about fourfold for two more
/// multiplications.
#[inline(always)]
fn poly<const N: usize>(p: &[f64; N], y: f64) -> f64 {
    let y2 = y * y;
    let y4 = y2 * y2;
    let mut acc = [0.0; 4];
    for (i, &c) in p.iter().enumerate() {
        let k = (N - 1 - i) % 4;
        acc[k] = acc[k] * y4 + c;
    }
    (acc[0] + y * acc[1]) + y2 * (acc[2] + y * acc[3])
}

/// `(sin(pi r), cos(pi r))` for `|r| <= 1/2`.
#[inline(always)]
fn sin_cos_pi(r: f64) -> (f64, f64) {
    let y = r * r;
    (PI * r * poly(&SIN_P, y), poly(&COS_P, y))
}

/// Energy `1 - cos(pi x / d)` and force `-(pi / d) sin(pi x / d)` of a basin at offset `x`, for
/// any `x` (periodic continuation, as [`crate::basins::energy_and_force`]), given `inv_d = 1 / d`.
///
/// The half angle `u = x / 2d` is reduced to `r = u - round(u)`; `1 - cos(2 pi u) = 2 sin^2` and
/// `sin(2 pi u) = 2 sin cos` of `pi r` need no sign fix-up, since both are even in the shift.
#[inline(always)]
pub fn basin_energy_and_force(x: f64, inv_d: f64) -> (f64, f64) {
    let u = 0.5 * x * inv_d;
    let (s, c) = sin_cos_pi(u - round_fast(u));
    (2.0 * s * s, -2.0 * PI * inv_d * s * c)
}

/// Force alone, `-(pi / d) sin(pi x / d)`, for any `x` and `inv_d = 1 / d`: one polynomial
/// instead of two. With
/// `t = x / d = n + r`, `sin(pi t) = (-1)^n sin(pi r)`, the parity found by rounding `n / 2`.
#[inline(always)]
pub fn basin_force(x: f64, inv_d: f64) -> f64 {
    let t = x * inv_d;
    let n = round_fast(t);
    let r = t - n;
    let odd = n - 2.0 * round_fast(0.5 * n); // -1, 0 or 1
    let sign = 1.0 - 2.0 * odd * odd;
    -PI * inv_d * sign * (PI * r * poly(&SIN_P, r * r))
}

/// `ln 2` split so that `k * LN2_HI` is exact for the `|k| < 2^10` used here (fdlibm's split).
const LN2_HI: f64 = f64::from_bits(0x3fe6_2e42_fee0_0000);
const LN2_LO: f64 = f64::from_bits(0x3dea_39ef_3579_3c76);

// `e^r` on `[-ln2/2, ln2/2]`: `chebyfit(exp, [-log(2)/2, log(2)/2], 12)` (error 3.2e-18).
#[allow(clippy::excessive_precision)]
const EXP_P: [f64; 12] = [
    2.5110037605963777e-08,
    2.763263963904103e-07,
    2.755724091857897e-06,
    2.4801485482328494e-05,
    0.00019841269890047113,
    0.0013888888952314775,
    0.008333333333319601,
    0.0416666666664881,
    0.1666666666666668,
    0.5000000000000019,
    1.0,
    1.0,
];

/// `e^z` for `|z| <= 700`: `2^k e^r` with `|r| <= ln2 / 2`; `2^k` is built from the exponent
/// bits, which the rounding leaves in the low mantissa bits of `z log2 e + 1.5 * 2^52`.
#[inline(always)]
fn exp_fast(z: f64) -> f64 {
    let shifted = z * LOG2_E + ROUNDER;
    let k = shifted - ROUNDER;
    let r = (z - k * LN2_HI) - k * LN2_LO;
    let p = poly(&EXP_P, r);
    let two_k = f64::from_bits(shifted.to_bits().wrapping_add(1023) << 52);
    p * two_k
}

/// `A(e1) = 1 - tanh(alpha e1)` and its slope `alpha sech^2(alpha e1)`, from `z = e^{2 alpha e1}`:
/// `A = 2 / (z + 1)` and `sech^2 = A (2 - A)`, with no cancellation in either. Beyond
/// `|alpha e1| = 20`, `tanh = +-1` to round-off, so the argument is clamped there.
#[inline(always)]
pub fn amplitude_and_slope(c: &Coupling, e1: f64) -> (f64, f64) {
    let y = (c.alpha * e1).clamp(-20.0, 20.0);
    let a = 2.0 / (exp_fast(2.0 * y) + 1.0);
    (a, c.alpha * a * (2.0 - a))
}

/// One row's worth of state: strains and basins `(e0, D)` of components 2 and 3.
#[derive(Debug, Clone, Copy)]
pub struct SiteState<'a> {
    pub e: [&'a [f64]; 3],
    pub e0: [&'a [f64]; 2],
    pub d: [&'a [f64]; 2],
}

/// Writes the local forces of `state` into `out` (without the pressure, which is uniform and
/// enters through the mean). Every slice must have the length of `out[0]`.
pub fn local_forces(c: &Coupling, state: SiteState<'_>, out: [&mut [f64]; 3]) {
    let [o1, o2, o3] = out;
    let n = o1.len();
    // Equal lengths up front let the compiler drop the bounds checks and vectorise.
    let (o2, o3) = (&mut o2[..n], &mut o3[..n]);
    let [e1, e2, e3] = state.e.map(|e| &e[..n]);
    let [e0_2, e0_3] = state.e0.map(|e| &e[..n]);
    let [d2, d3] = state.d.map(|d| &d[..n]);
    for s in 0..n {
        // Division is the slowest packed instruction here and stalls the loop: one serves both
        // reciprocals (`d2 d3` is in [1/4, 1], so the product costs one rounding, no range).
        let q = 1.0 / (d2[s] * d3[s]);
        let (inv_d2, inv_d3) = (d3[s] * q, d2[s] * q);
        let (u2, f2) = basin_energy_and_force(e2[s] - e0_2[s], inv_d2);
        let (amp, slope) = amplitude_and_slope(c, e1[s]);
        o1[s] = -c.b * e1[s] + slope * u2;
        o2[s] = amp * f2;
        o3[s] = basin_force(e3[s] - e0_3[s], inv_d3);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::basins;
    use proptest::prelude::*;

    /// A few ulp of the quantity's scale: the polynomials are compared with libm, which is
    /// itself correct to about one ulp.
    const TOL: f64 = 8.0 * f64::EPSILON;

    proptest! {
        #[test]
        fn basin_terms_match_libm(x in -3.0f64..3.0, d in 0.5f64..1.0) {
            let (u, f) = basin_energy_and_force(x, 1.0 / d);
            let (u_ref, f_ref) = basins::energy_and_force(x, d);
            // libm rounds the argument `pi x / d` before reducing it: an error that grows with it.
            let tol = TOL * (1.0 + PI * x.abs() / d);
            prop_assert!((u - u_ref).abs() <= tol * 2.0, "U {u} vs {u_ref}");
            prop_assert!((f - f_ref).abs() <= tol * PI / d, "f {f} vs {f_ref}");
            let f_alone = basin_force(x, 1.0 / d);
            prop_assert!((f_alone - f_ref).abs() <= tol * PI / d, "force alone {f_alone} vs {f_ref}");
        }

        #[test]
        fn amplitude_matches_libm(e1 in -30.0f64..30.0, alpha in -2.0f64..2.0) {
            let c = Coupling { alpha, b: 4.0 };
            let (a, slope) = amplitude_and_slope(&c, e1);
            let (a_ref, slope_ref) = c.amplitude_and_slope(e1);
            prop_assert!((a - a_ref).abs() <= TOL * 2.0, "A {a} vs {a_ref}");
            prop_assert!((slope - slope_ref).abs() <= TOL * alpha.abs(), "slope {slope} vs {slope_ref}");
        }

        #[test]
        fn exp_matches_libm(z in -700.0f64..700.0) {
            let (e, e_ref) = (exp_fast(z), z.exp());
            prop_assert!((e - e_ref).abs() <= TOL * e_ref, "{e} vs {e_ref}");
        }
    }

    #[test]
    fn alpha_zero_is_exact() {
        // Mean e1 stays 0 at alpha = 0 only if the slope is exactly 0 and A exactly 1.
        let c = Coupling { alpha: 0.0, b: 4.0 };
        for e1 in [-1.0, 0.0, 0.3, 5.0] {
            assert_eq!(amplitude_and_slope(&c, e1), (1.0, 0.0));
        }
    }

    #[test]
    fn basin_edges_and_centre_are_exact_enough() {
        for d in [0.5, 0.77, 1.0] {
            assert_eq!(basin_energy_and_force(0.0, 1.0 / d), (0.0, 0.0));
            let (u, f) = basin_energy_and_force(d, 1.0 / d);
            assert!((u - 2.0).abs() < 1e-15 && f.abs() < 1e-14, "edge: {u} {f}");
        }
    }

    #[test]
    fn nan_propagates() {
        let c = Coupling { alpha: 0.3, b: 4.0 };
        assert!(amplitude_and_slope(&c, f64::NAN).0.is_nan());
        assert!(basin_energy_and_force(f64::NAN, 1.4).1.is_nan());
        assert!(basin_force(f64::NAN, 1.4).is_nan());
    }
}
