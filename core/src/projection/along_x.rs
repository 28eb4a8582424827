//! The multiplier's solve along x, without transforms: for each row frequency `ky != 0`,
//! `H = G / (2 (qx^2 + qy^2)^2)` mode by mode is, in real space along x, `h = (c - S - S^-1)^-2 g / 2`
//! with `c = 2 + qy^2` and `S` the periodic shift `(S g)_i = g_(i-1)`: `2 - S - S^-1` is `qx^2`.
//!
//! With `mu + 1/mu = c`, `mu < 1`, the operator factors as
//! `c - S - S^-1 = (1 - mu S) (1 - mu S^-1) / mu`, so the solve is four first-order periodic
//! recursions, two up the column (`w_i = x_i + mu w_(i-1)`) and two down it, times `mu^2 / 2`.
//! A periodic recursion starts from its exact wrapped value, `w_(-1) = w_(L-1) =
//! sum_m mu^m x_(L-1-m) / (1 - mu^L)` (likewise downward), which each pass sums for the next one
//! as it goes. Each value costs a handful of fused multiply-adds per pass instead of the two
//! column FFTs, the kernel and the two transposes a spectral solve needs; and it runs along the
//! rows of the row spectrum as they lie, [`COLUMNS`] frequencies at a time.
//!
//! The recursions run in `f64` whatever the projector's precision: with `mu` near 1 (the lowest
//! `ky`) an `f32` recursion would lose digits the `f32` transforms keep.

use rustfft::num_complex::Complex;

use crate::real::Real;

/// Row frequencies solved together: 16 complex values are 32 `f64`, four AVX-512 registers, so
/// each row of a pass has four independent recursions in flight.
pub(super) const COLUMNS: usize = 16;

/// The real lanes of a block: real and imaginary parts of [`COLUMNS`] frequencies, interleaved.
const LANES: usize = 2 * COLUMNS;

/// Where the running power `mu^i` of a pass stops: its terms are `2^-664` of the first.
const NEGLIGIBLE: f64 = 1e-200;

/// One row of a block.
pub(super) type Lanes = [f64; LANES];

/// The filters' constants, laid out as the blocks [`solve_block`] takes: per block of
/// [`COLUMNS`] row frequencies (block `k` holds `iy = 1 + k COLUMNS ..`), the recursion's `mu`,
/// the wrap factor `1 / (1 - mu^L)` and the scale `mu^2 / (2 L)` (the `1 / L` is the inverse row
/// transform's normalisation), each duplicated over a frequency's real and imaginary lanes.
/// Lanes past the last frequency get `mu = 0` and scale 0, which keeps them at zero.
#[derive(Debug, Clone)]
pub(super) struct Filters {
    blocks: Vec<[Lanes; 3]>,
}

impl Filters {
    /// The filters of an `l x l` lattice, from `qy2` for `ky = 2 pi iy / l`, `iy = 0..l/2+1`
    /// (`iy = 0` has no solve here).
    pub(super) fn new(l: usize, qy2: &[f64]) -> Self {
        let blocks = qy2[1..]
            .chunks(COLUMNS)
            .map(|block| {
                let mut out = [[0.0; LANES], [1.0; LANES], [0.0; LANES]];
                for (c, &q2) in block.iter().enumerate() {
                    // The smaller root of mu^2 - (2 + q2) mu + 1, without forming (2 + q2)^2 - 4.
                    let m = 0.5 * (2.0 + q2 - (q2 * (4.0 + q2)).sqrt());
                    let values = [m, 1.0 / (1.0 - m.powi(l as i32)), m * m / (2 * l) as f64];
                    for (o, v) in out.iter_mut().zip(values) {
                        (o[2 * c], o[2 * c + 1]) = (v, v);
                    }
                }
                out
            })
            .collect();
        Self { blocks }
    }

    /// The lanes of block `k`.
    pub(super) fn block(&self, k: usize) -> &[Lanes; 3] {
        &self.blocks[k]
    }
}

crate::simd::dispatch! {
    /// Solves frequencies `first..first + width` of the row spectrum `rows` (row `ix` of the
    /// spectrum is `rows[ix]`) in place, with the lanes [`Filters::block`] gives and `buf` (at
    /// least `L` rows) as working space.
    pub(super) fn solve_block<R: Real>(
        rows: &mut [&mut [Complex<R>]], first: usize, width: usize, lanes: &[Lanes; 3], buf: &mut [Lanes],
    ) => solve_block_body
}

#[inline(always)]
fn solve_block_body<R: Real>(
    rows: &mut [&mut [Complex<R>]],
    first: usize,
    width: usize,
    lanes: &[Lanes; 3],
    buf: &mut [Lanes],
) {
    let [mu, wrap, scale] = lanes;
    let buf = &mut buf[..rows.len()];
    // Load, and the first pass's start: sum_i mu^(L-1-i) x_i by Horner.
    let mut d = [0.0f64; LANES];
    for (b, row) in buf.iter_mut().zip(rows.iter()) {
        let row = &row[first..first + width];
        if width == COLUMNS {
            for c in 0..COLUMNS {
                (b[2 * c], b[2 * c + 1]) = (row[c].re.get(), row[c].im.get());
            }
        } else {
            *b = [0.0; LANES];
            for (c, z) in row.iter().enumerate() {
                (b[2 * c], b[2 * c + 1]) = (z.re.get(), z.im.get());
            }
        }
        for k in 0..LANES {
            d[k] = d[k].mul_add(mu[k], b[k]);
        }
    }
    // Up, summing the next (upward) pass's start the same way.
    let mut w = start(&d, wrap);
    let mut d = [0.0f64; LANES];
    for b in buf.iter_mut() {
        for k in 0..LANES {
            w[k] = mu[k].mul_add(w[k], b[k]);
            b[k] = w[k];
            d[k] = d[k].mul_add(mu[k], w[k]);
        }
    }
    // Up again, summing the downward pass's start `sum_i mu^i x_i` with a running power. The
    // power stops at zero before it turns subnormal: arithmetic on subnormals takes a microcode
    // assist per instruction on many CPUs, and those terms are below round-off anyway.
    let mut w = start(&d, wrap);
    let (mut d, mut p) = ([0.0f64; LANES], [1.0f64; LANES]);
    for b in buf.iter_mut() {
        for k in 0..LANES {
            w[k] = mu[k].mul_add(w[k], b[k]);
            b[k] = w[k];
            d[k] = p[k].mul_add(w[k], d[k]);
            p[k] = if p[k] > NEGLIGIBLE { p[k] * mu[k] } else { 0.0 };
        }
    }
    // Down, summing the last pass's start by Horner from the top.
    let mut w = start(&d, wrap);
    let mut d = [0.0f64; LANES];
    for b in buf.iter_mut().rev() {
        for k in 0..LANES {
            w[k] = mu[k].mul_add(w[k], b[k]);
            b[k] = w[k];
            d[k] = d[k].mul_add(mu[k], w[k]);
        }
    }
    // Down again, scaled, into the spectrum.
    let mut w = start(&d, wrap);
    for (b, row) in buf.iter().zip(rows.iter_mut()).rev() {
        let mut out = [0.0; LANES];
        for k in 0..LANES {
            w[k] = mu[k].mul_add(w[k], b[k]);
            out[k] = scale[k] * w[k];
        }
        for (c, z) in row[first..first + width].iter_mut().enumerate() {
            *z = Complex::new(R::of(out[2 * c]), R::of(out[2 * c + 1]));
        }
    }
}

/// The periodic start of a recursion from its zero-start end value.
#[inline(always)]
fn start(d: &Lanes, wrap: &Lanes) -> Lanes {
    let mut w = [0.0; LANES];
    for k in 0..LANES {
        w[k] = d[k] * wrap[k];
    }
    w
}
