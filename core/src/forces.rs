//! The lattice's local forces (MODEL.md §2), `f1 = -B e1 + alpha sech^2(alpha e1) U2(e2)`,
//! `f2 = -A(e1) U2'(e2)`, `f3 = -U3'(e3)`, written as branch-free arithmetic the compiler
//! vectorises.
//!
//! libm's `sin`, `cos` and `tanh` are opaque calls; with three of them per site they cost more
//! than all the FFTs of a step. Here they are short polynomials, of degrees fit to each
//! precision, after an add-only range reduction, accurate to a few ulp (the tests compare them
//! with libm), so the loop over a row compiles to packed instructions (no `roundpd`, which SSE2
//! lacks). The polynomials' Horner steps are fused multiply-adds ([`Real::fma`]): in the vector
//! copies that halves their instructions, and the force loop took a fifth less time.

use std::f64::consts::{LOG2_E, PI};

use crate::coupling::Coupling;
use crate::real::Real;

/// Nearest integer to `x` (ties to even) by adding and subtracting `1.5 * 2^m`, two additions
/// that vectorise where `round` does not; for `|x| < 2^(m-1)`.
#[inline(always)]
pub fn round_fast<R: Real>(x: R) -> R {
    rounding(x).1
}

/// The sum `x + 1.5 * 2^m` of [`round_fast`] (whose lowest mantissa bit is the parity of the
/// nearest integer, for [`Real::negate_if_odd`]) and that integer.
#[inline(always)]
fn rounding<R: Real>(x: R) -> (R, R) {
    let shifted = x + R::ROUNDER;
    (shifted, shifted - R::ROUNDER)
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

// The same functions for `f32`, whose ulp (1.2e-7 at 1) needs far shorter polynomials: 5 and 6
// coefficients (errors 4.3e-9 and 2.2e-10, a few hundredths of that ulp; and 7 for the exp
// below). With the `f64` coefficients an `f32` force loop took 15 % longer for terms that round
// away, and was no more accurate: its largest errors against libm over a dense grid were 4.5 ulp
// in U, 5.9 in f2 and 3.6 in f3; they are 4.2, 5.2 and 3.5 with these.
#[allow(clippy::excessive_precision)]
const SIN_P32: [f64; 5] =
    [0.02471864459807641, -0.19044175272048114, 0.8117148426658763, -1.6449332063351194, 0.999999995698809];
#[allow(clippy::excessive_precision)]
const COS_P32: [f64; 6] = [
    -0.024395932097550446,
    0.2349370685950865,
    -1.3352119493905503,
    4.058709154763134,
    -4.934802136928946,
    0.999999999779154,
];

/// [`poly`] with the coefficients `in_f64` or `in_f32`, by the precision of `R`.
#[inline(always)]
fn poly_for<R: Real, const N: usize, const M: usize>(in_f64: &[f64; N], in_f32: &[f64; M], y: R) -> R {
    if single::<R>() {
        poly(in_f32, y)
    } else {
        poly(in_f64, y)
    }
}

/// `R` is `f32` (a constant: the branches on it compile away).
#[inline(always)]
fn single<R: Real>() -> bool {
    std::mem::size_of::<R>() == std::mem::size_of::<f32>()
}

/// Polynomial with coefficients highest degree first, as four interleaved Horner chains in
/// `y^4` (degrees `= 0, 1, 2, 3 mod 4`) joined at the end. A single Horner chain is one long
/// dependency: with a loop body this large the CPU cannot overlap iterations, and latency, not
/// arithmetic, set the force loop's speed. Four chains cut it about fourfold for two more
/// multiplications.
#[inline(always)]
fn poly<R: Real, const N: usize>(p: &[f64; N], y: R) -> R {
    let y2 = y * y;
    let y4 = y2 * y2;
    let mut acc = [R::default(); 4];
    for (i, &c) in p.iter().enumerate() {
        let k = (N - 1 - i) % 4;
        // A chain starts at its leading coefficient: `0 * y4 + c` is `c`, but the compiler may not
        // drop that operation (it is not `c` for an infinite `y4`), and it was a fifth of the
        // polynomials' arithmetic.
        acc[k] = if i < 4 { R::of(c) } else { acc[k].fma(y4, R::of(c)) };
    }
    y2.fma(y.fma(acc[3], acc[2]), y.fma(acc[1], acc[0]))
}

/// `(sin(pi r), cos(pi r))` for `|r| <= 1/2`.
#[inline(always)]
fn sin_cos_pi<R: Real>(r: R) -> (R, R) {
    let y = r * r;
    (R::of(PI) * r * poly_for(&SIN_P, &SIN_P32, y), poly_for(&COS_P, &COS_P32, y))
}

/// Energy `1 - cos(pi x / d)` and force `-(pi / d) sin(pi x / d)` of a basin at offset `x`, for
/// any `x` (periodic continuation, as [`crate::basins::energy_and_force`]), given `inv_d = 1 / d`.
///
/// The half angle `u = x / 2d` is reduced to `r = u - round(u)`; `1 - cos(2 pi u) = 2 sin^2` and
/// `sin(2 pi u) = 2 sin cos` of `pi r` need no sign fix-up, since both are even in the shift.
#[inline(always)]
pub fn basin_energy_and_force<R: Real>(x: R, inv_d: R) -> (R, R) {
    let u = R::of(0.5) * x * inv_d;
    let (s, c) = sin_cos_pi(u - round_fast(u));
    // `s + s` is `2 s` exactly, on the adder rather than the multiplier, which the polynomials
    // keep busy.
    ((s + s) * s, R::of(-2.0 * PI) * inv_d * s * c)
}

/// Force alone, `-(pi / d) sin(pi x / d)`, for any `x` and `inv_d = 1 / d`: one polynomial
/// instead of two. With `t = x / d = n + r`, `sin(pi t) = (-1)^n sin(pi r)`; the parity of `n`
/// is the lowest bit of `t + 1.5 * 2^m`, the sum that rounds `t` ([`Real::negate_if_odd`]).
#[inline(always)]
pub fn basin_force<R: Real>(x: R, inv_d: R) -> R {
    let t = x * inv_d;
    let (shifted, n) = rounding(t);
    let r = t - n;
    (-(R::of(PI) * inv_d * (R::of(PI) * r * poly_for(&SIN_P, &SIN_P32, r * r)))).negate_if_odd(shifted)
}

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
// For `f32`: `chebyfit(exp, [-log(2)/2, log(2)/2], 7)` (relative error 1.9e-9; the largest error
// of A against libm is 0.8 ulp with these and with the `f64` coefficients).
#[allow(clippy::excessive_precision)]
const EXP_P32: [f64; 7] = [
    0.0013941108433972674,
    0.008375126398153335,
    0.04166635289677516,
    0.16666415514653277,
    0.5000000047117757,
    1.000000037716214,
    1.0,
];

/// `e^z` of `z = 2 y`, for `|z| <= 80`: `2^k e^r` with `|r| <= ln2 / 2`; `2^k` is built from
/// the exponent bits, which the rounding leaves in the low mantissa bits of
/// `z log2 e + 1.5 * 2^m`. Taking `y` lets that rounding start from `y (2 log2 e)`, the same
/// product, without waiting for `z`: this is the force loop's longest chain of dependent
/// operations.
#[inline(always)]
fn exp_of_twice<R: Real>(y: R) -> R {
    let shifted = y.fma(R::of(2.0 * LOG2_E), R::ROUNDER);
    let k = shifted - R::ROUNDER;
    let r = (-k).fma(R::LN2_LO, (-k).fma(R::LN2_HI, y + y));
    poly_for(&EXP_P, &EXP_P32, r) * R::pow2_of_rounded(shifted)
}

/// `A(e1) = 1 - tanh(alpha e1)` and its slope `alpha sech^2(alpha e1)`, from `z = e^{2 alpha e1}`:
/// `A = 2 / (z + 1)` and `sech^2 = A (2 - A)`, with no cancellation in either. Beyond
/// `|alpha e1| = 20`, `tanh = +-1` to round-off, so the argument is clamped there.
#[inline(always)]
pub fn amplitude_and_slope<R: Real>(c: &Coupling, e1: R) -> (R, R) {
    let y = (R::of(c.alpha) * e1).clamp_to(R::of(-20.0), R::of(20.0));
    let a = R::of(2.0) / (exp_of_twice(y) + R::of(1.0));
    (a, R::of(c.alpha) * a * (R::of(2.0) - a))
}

/// One row's worth of state: strains, and the basins of components 2 and 3 as centres `e0` and
/// reciprocal half-widths `1 / D`.
#[derive(Debug, Clone, Copy)]
pub struct SiteState<'a> {
    pub e: [&'a [f64]; 3],
    pub e0: [&'a [f64]; 2],
    pub inv_d: [&'a [f64]; 2],
}

crate::simd::dispatch! {
    /// Writes the local forces of `state` into `out` (without the pressure, which is uniform and
    /// enters through the mean), computed in `R` from offsets taken in `f64`. Every slice must
    /// have the length of `out[0]`.
    pub fn local_forces<R: Real>(c: &Coupling, state: SiteState<'_>, out: [&mut [R]; 3]) => local_forces_body
}

crate::simd::dispatch! {
    /// Sum over a row of the local energy `B/2 e1^2 + A(e1) U2(e2) + U3(e3)` (no pressure work),
    /// in `f64` with the polynomials of the forces: site energies a chunk at a time, each chunk
    /// summed by [`crate::simd::sum16`], the chunks' sums added in order.
    pub fn row_energy(c: &Coupling, state: SiteState<'_>) -> f64 => row_energy_body
}

/// The local energy of one site from its volume strain, shear offsets and reciprocal half-widths.
#[inline(always)]
fn site_energy(c: &Coupling, e1: f64, x2: f64, x3: f64, inv_d2: f64, inv_d3: f64) -> f64 {
    let (u2, _) = basin_energy_and_force(x2, inv_d2);
    let (u3, _) = basin_energy_and_force(x3, inv_d3);
    let (amp, _) = amplitude_and_slope(c, e1);
    0.5 * c.b * e1 * e1 + amp * u2 + u3
}

#[inline(always)]
fn row_energy_body(c: &Coupling, state: SiteState<'_>) -> f64 {
    let n = state.e[0].len();
    let [e1, e2, e3] = state.e.map(|e| &e[..n]);
    let [e0_2, e0_3] = state.e0.map(|e| &e[..n]);
    let [w2, w3] = state.inv_d.map(|w| &w[..n]);
    let mut buf = [0.0; CHUNK];
    let mut total = 0.0;
    for start in (0..n).step_by(CHUNK) {
        let m = CHUNK.min(n - start);
        for (k, u) in buf[..m].iter_mut().enumerate() {
            let s = start + k;
            *u = site_energy(c, e1[s], e2[s] - e0_2[s], e3[s] - e0_3[s], w2[s], w3[s]);
        }
        total += crate::simd::sum16(&buf[..m]);
    }
    total
}

/// Sites converted to `R` at a time when `R` is narrower than `f64`: the conversion loop runs at
/// the lane count of `f64`, the arithmetic loop after it at that of `R` (twice as many lanes in
/// `f32`). In `f64` the arithmetic reads the state directly. [`row_energy`] keeps its site
/// energies in chunks of the same size.
const CHUNK: usize = 64;

/// The forces `(f1, f2, f3)` of one site from its volume strain `e1`, shear offsets `x2, x3`
/// from the basin centres and reciprocal half-widths `inv_d2, inv_d3` (stored, not divided for:
/// division is the slowest packed instruction and stalled this loop).
///
/// `COUPLED = false` is `alpha = 0`, where `A = 1` and the volume feels no shear energy: no
/// exponential, no division, no energy, and the shear force from the one polynomial of
/// [`basin_force`]; about half the arithmetic.
#[inline(always)]
fn site_forces<R: Real, const COUPLED: bool>(c: &Coupling, e1: R, x2: R, x3: R, inv_d2: R, inv_d3: R) -> (R, R, R) {
    if !COUPLED {
        return (R::of(-c.b) * e1, basin_force(x2, inv_d2), basin_force(x3, inv_d3));
    }
    let (u2, f2) = basin_energy_and_force(x2, inv_d2);
    let (amp, slope) = amplitude_and_slope(c, e1);
    (slope.fma(u2, R::of(-c.b) * e1), amp * f2, basin_force(x3, inv_d3))
}

#[inline(always)]
fn local_forces_body<R: Real>(c: &Coupling, state: SiteState<'_>, out: [&mut [R]; 3]) {
    if c.alpha == 0.0 {
        forces_of::<R, false>(c, state, out);
    } else {
        forces_of::<R, true>(c, state, out);
    }
}

/// [`local_forces`] with the coupling on or off.
#[inline(always)]
fn forces_of<R: Real, const COUPLED: bool>(c: &Coupling, state: SiteState<'_>, out: [&mut [R]; 3]) {
    let [o1, o2, o3] = out;
    let n = o1.len();
    // Equal lengths up front let the compiler drop the bounds checks and vectorise.
    let (o2, o3) = (&mut o2[..n], &mut o3[..n]);
    let [e1, e2, e3] = state.e.map(|e| &e[..n]);
    let [e0_2, e0_3] = state.e0.map(|e| &e[..n]);
    let [inv_d2, inv_d3] = state.inv_d.map(|w| &w[..n]);
    if !single::<R>() {
        for s in 0..n {
            let x = [e2[s] - e0_2[s], e3[s] - e0_3[s]];
            (o1[s], o2[s], o3[s]) = site_forces::<R, COUPLED>(
                c,
                R::of(e1[s]),
                R::of(x[0]),
                R::of(x[1]),
                R::of(inv_d2[s]),
                R::of(inv_d3[s]),
            );
        }
        return;
    }
    // Inputs in R, a chunk at a time: the volume strain, the shear offsets from the basin centres
    // (taken in f64, where they are exact differences of large strains), the reciprocal
    // half-widths.
    let mut v = [[R::default(); CHUNK]; 5];
    let mut start = 0;
    while start < n {
        let m = CHUNK.min(n - start);
        let range = start..start + m;
        let [v1, x2, x3, w2, w3] = &mut v;
        for k in 0..m {
            let s = start + k;
            v1[k] = R::of(e1[s]);
            x2[k] = R::of(e2[s] - e0_2[s]);
            x3[k] = R::of(e3[s] - e0_3[s]);
            w2[k] = R::of(inv_d2[s]);
            w3[k] = R::of(inv_d3[s]);
        }
        let (o1, o2, o3) = (&mut o1[range.clone()], &mut o2[range.clone()], &mut o3[range]);
        for k in 0..m {
            (o1[k], o2[k], o3[k]) = site_forces::<R, COUPLED>(c, v1[k], x2[k], x3[k], w2[k], w3[k]);
        }
        start += m;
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
    const TOL32: f64 = 8.0 * f32::EPSILON as f64;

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
            // In f32, from the offset rounded to f32: a few f32 ulp of the same scales.
            let tol32 = TOL32 * (1.0 + PI * x.abs() / d);
            let (u32_, f32_) = basin_energy_and_force(x as f32, 1.0 / d as f32);
            prop_assert!((f64::from(u32_) - u_ref).abs() <= tol32 * 2.0, "f32 U {u32_} vs {u_ref}");
            prop_assert!((f64::from(f32_) - f_ref).abs() <= tol32 * PI / d, "f32 f {f32_} vs {f_ref}");
            let f_alone = basin_force(x as f32, 1.0 / d as f32);
            prop_assert!((f64::from(f_alone) - f_ref).abs() <= tol32 * PI / d, "f32 force alone {f_alone} vs {f_ref}");
        }

        #[test]
        fn amplitude_matches_libm(e1 in -30.0f64..30.0, alpha in -2.0f64..2.0) {
            let c = Coupling { alpha, b: 4.0 };
            let (a, slope) = amplitude_and_slope::<f64>(&c, e1);
            let (a_ref, slope_ref) = c.amplitude_and_slope(e1);
            prop_assert!((a - a_ref).abs() <= TOL * 2.0, "A {a} vs {a_ref}");
            prop_assert!((slope - slope_ref).abs() <= TOL * alpha.abs(), "slope {slope} vs {slope_ref}");
            let (a, slope) = amplitude_and_slope::<f32>(&c, e1 as f32);
            prop_assert!((f64::from(a) - a_ref).abs() <= TOL32 * 2.0, "f32 A {a} vs {a_ref}");
            prop_assert!((f64::from(slope) - slope_ref).abs() <= TOL32 * alpha.abs(), "f32 slope {slope} vs {slope_ref}");
        }

        #[test]
        fn exp_matches_libm(z in -700.0f64..700.0) {
            let (e, e_ref) = (exp_of_twice(0.5 * z), z.exp());
            prop_assert!((e - e_ref).abs() <= TOL * e_ref, "{e} vs {e_ref}");
        }

        #[test]
        fn exp_matches_libm_in_f32(z in -80.0f32..80.0) {
            let (e, e_ref) = (f64::from(exp_of_twice(0.5 * z)), f64::from(z).exp());
            // The argument itself is exact; k ln2 is split so that the reduction adds no error.
            prop_assert!((e - e_ref).abs() <= TOL32 * e_ref, "{e} vs {e_ref}");
        }
    }

    fn same_bits_under_every_isa<R: Real>(bits: fn(R) -> u64) {
        use rand::{Rng, SeedableRng};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(4);
        let n = 203;
        let mut v = |lo: f64, hi: f64| (0..n).map(|_| rng.gen_range(lo..hi)).collect::<Vec<f64>>();
        let e = [v(-2.0, 2.0), v(-30.0, 30.0), v(-30.0, 30.0)];
        let e0 = [v(-30.0, 30.0), v(-30.0, 30.0)];
        let d = [v(1.0, 2.0), v(1.0, 2.0)];
        let state = SiteState {
            e: e.each_ref().map(|x| &x[..]),
            e0: e0.each_ref().map(|x| &x[..]),
            inv_d: d.each_ref().map(|x| &x[..]),
        };
        // alpha = 0 takes the uncoupled path of the force loop.
        for alpha in [0.7, 0.0] {
            let c = Coupling { alpha, b: 4.0 };
            let forces = || {
                let mut out = [vec![R::default(); n], vec![R::default(); n], vec![R::default(); n]];
                local_forces(&c, state, out.each_mut().map(|x| &mut x[..]));
                out.map(|o| o.into_iter().map(bits).collect::<Vec<u64>>())
            };
            crate::simd::assert_same_under_every_isa(forces, |a, b| a == b);
            let energy = || row_energy(&c, state).to_bits();
            crate::simd::assert_same_under_every_isa(energy, |a, b| a == b);
        }
    }

    #[test]
    fn every_vector_copy_gives_the_same_bits() {
        same_bits_under_every_isa::<f64>(f64::to_bits);
        same_bits_under_every_isa::<f32>(|x| u64::from(x.to_bits()));
    }

    #[test]
    fn alpha_zero_is_exact() {
        // Mean e1 stays 0 at alpha = 0 only if the slope is exactly 0 and A exactly 1.
        let c = Coupling { alpha: 0.0, b: 4.0 };
        for e1 in [-1.0, 0.0, 0.3, 5.0] {
            assert_eq!(amplitude_and_slope::<f64>(&c, e1), (1.0, 0.0));
            assert_eq!(amplitude_and_slope::<f32>(&c, e1 as f32), (1.0, 0.0));
        }
    }

    #[test]
    fn basin_edges_and_centre_are_exact_enough() {
        for d in [0.5f64, 0.77, 1.0] {
            assert_eq!(basin_energy_and_force(0.0, 1.0 / d), (0.0, 0.0));
            let (u, f) = basin_energy_and_force(d, 1.0 / d);
            assert!((u - 2.0).abs() < 1e-15 && f.abs() < 1e-14, "edge: {u} {f}");
        }
    }

    #[test]
    fn nan_propagates() {
        let c = Coupling { alpha: 0.3, b: 4.0 };
        assert!(amplitude_and_slope::<f64>(&c, f64::NAN).0.is_nan());
        assert!(amplitude_and_slope::<f32>(&c, f32::NAN).0.is_nan());
        assert!(basin_energy_and_force(f64::NAN, 1.4).1.is_nan());
        assert!(basin_force(f64::NAN, 1.4).is_nan());
    }
}
