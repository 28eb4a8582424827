//! The St Venant projection (MODEL.md §2): the part of a force field `(f1, f2, f3)` that keeps
//! the strains compatible, i.e. derivable from a displacement field.
//!
//! In Fourier space compatibility is `a . E = 0` with
//! `a = (Q2, -(qx^2 - qy^2), 2 (1 - e^{-i kx}) (1 - e^{-i ky}))`, `|a|^2 = 2 Q2^2`, and the
//! projected rate is `F - conj(a) (a . F) / |a|^2` for `k != 0`. The `k = 0` modes are returned as
//! means for the caller to drive; the projected fields come back with zero mean.
//!
//! Layout: a field is `L x L` row-major, index `i * L + j`, `i` along x (axis 0). A real FFT runs
//! along each row (y); along x the solve needs no transform ([`along_x`]). Plans and buffers are
//! made once; [`Projector::multiplier`] and [`Projector::correct_row`], which the lattice uses,
//! allocate only a list of row slices per step.

mod along_x;

use std::f64::consts::PI;
use std::sync::Arc;

use rayon::prelude::*;
use realfft::{ComplexToReal, RealFftPlanner, RealToComplex};
use rustfft::num_complex::{Complex, Complex64};

use crate::params::SystemSize;
use crate::real::Real;
use crate::simd::sum16;

/// The compatibility vector `a` at wave vector `(kx, ky) = 2 pi (ix, iy) / L`, and `1 / |a|^2`
/// (0 at `k = 0`).
#[derive(Debug, Clone, Copy)]
pub struct Constraint {
    pub a1: f64,
    pub a2: f64,
    pub a3: Complex64,
    pub inv_norm: f64,
}

/// Per-axis factors `1 - e^{-i k}` and `|1 - e^{-i k}|^2 = (2 sin(k/2))^2` for `k = 2 pi n / L`.
#[derive(Debug, Clone)]
struct AxisFactors {
    c: Vec<Complex64>,
    q2: Vec<f64>,
}

impl AxisFactors {
    fn new(l: usize) -> Self {
        let c: Vec<Complex64> = (0..l)
            .map(|n| {
                let k = 2.0 * PI * n as f64 / l as f64;
                Complex64::new(1.0 - k.cos(), k.sin())
            })
            .collect();
        let q2 = (0..l)
            .map(|n| {
                let s = 2.0 * (PI * n as f64 / l as f64).sin();
                s * s
            })
            .collect();
        Self { c, q2 }
    }

    #[inline]
    fn constraint(&self, ix: usize, iy: usize) -> Constraint {
        let (qx2, qy2) = (self.q2[ix], self.q2[iy]);
        let q2 = qx2 + qy2;
        let inv_norm = if q2 > 0.0 { 0.5 / (q2 * q2) } else { 0.0 };
        Constraint { a1: q2, a2: -(qx2 - qy2), a3: 2.0 * self.c[ix] * self.c[iy], inv_norm }
    }
}

/// The compatibility vector at wave-vector indices `(ix, iy)` of an `l x l` lattice.
pub fn constraint(l: usize, ix: usize, iy: usize) -> Constraint {
    AxisFactors::new(l).constraint(ix, iy)
}

/// Runs `$site!(j, j - 1, j + 1)` for every `j` of a periodic row of `$l >= 4`: the ends with
/// their wrapped neighbours, the interior in a plain loop the compiler vectorises. (A macro, not
/// a closure, so that the body is inlined into each vector copy.)
macro_rules! periodic_row {
    ($l:expr, $site:ident) => {{
        let l = $l;
        $site!(0, l - 1, 1);
        for j in 1..l - 1 {
            $site!(j, j - 1, j + 1);
        }
        $site!(l - 1, l - 2, 0);
    }};
}

crate::simd::dispatch! {
    /// Row `i` of the constraint field `g = (Lx + Ly) f1 - (Lx - Ly) f2 + 2 Bx By f3`, whose DFT
    /// is `a . F`: `Lx f = 2 f - f(i-1) - f(i+1)` is `qx^2` and `Bx f = f - f(i-1)` is
    /// `1 - e^{-i kx}` (likewise along y, periodic). `up` and `down` are rows `i - 1` and `i + 1`,
    /// as `[f1, f2, f3]`. Returns the row's sums of `f1, f2, f3`.
    fn constraint_row<R: Real>(up: [&[R]; 3], row: [&[R]; 3], down: [&[R]; 3], g: &mut [R]) -> [f64; 3] => constraint_row_body
}

#[inline(always)]
fn constraint_row_body<R: Real>(up: [&[R]; 3], row: [&[R]; 3], down: [&[R]; 3], g: &mut [R]) -> [f64; 3] {
    let two = R::of(2.0);
    let l = g.len();
    let [u1, u2, u3] = up.map(|f| &f[..l]);
    let [r1, r2, r3] = row.map(|f| &f[..l]);
    let [d1, d2, _] = down.map(|f| &f[..l]);
    // Lx acts on f1 - f2, Ly on f1 + f2.
    macro_rules! site {
        ($j:expr, $jm:expr, $jp:expr) => {{
            let (j, jm, jp) = ($j, $jm, $jp);
            let lx = two * (r1[j] - r2[j]) - (u1[j] - u2[j]) - (d1[j] - d2[j]);
            let ly = two * (r1[j] + r2[j]) - (r1[jm] + r2[jm]) - (r1[jp] + r2[jp]);
            let bxby = (r3[j] - u3[j]) - (r3[jm] - u3[jm]);
            g[j] = lx + ly + two * bxby;
        }};
    }
    periodic_row!(l, site);
    [sum16(r1), sum16(r2), sum16(r3)]
}

crate::simd::dispatch! {
    /// Row `i` of the projected fields, `o_c = f_c - (mean_c + conj(a_c) h)`, with the adjoint
    /// stencils of [`constraint_row`] applied to the multiplier field `h`: `(Lx + Ly) h`,
    /// `-(Lx - Ly) h` and `2 Fx Fy h`, `Fx h = h - h(i+1)` being `1 - e^{i kx}`. `up` and `down`
    /// are rows `i - 1` and `i + 1` of `h`. (Every slice is a parameter of its own: the compiler
    /// then knows that the outputs do not overlap the inputs, and vectorises.)
    #[allow(clippy::too_many_arguments)]
    fn projected_row<R: Real>(
        f1: &[R], f2: &[R], f3: &[R], means: [R; 3], up: &[R], h: &[R], down: &[R],
        o1: &mut [R], o2: &mut [R], o3: &mut [R],
    ) => projected_row_body
}

#[inline(always)]
#[allow(clippy::too_many_arguments)]
fn projected_row_body<R: Real>(
    f1: &[R],
    f2: &[R],
    f3: &[R],
    means: [R; 3],
    up: &[R],
    h: &[R],
    down: &[R],
    o1: &mut [R],
    o2: &mut [R],
    o3: &mut [R],
) {
    let two = R::of(2.0);
    let l = o1.len();
    let (o2, o3, up, h, down) = (&mut o2[..l], &mut o3[..l], &up[..l], &h[..l], &down[..l]);
    let (f1, f2, f3) = (&f1[..l], &f2[..l], &f3[..l]);
    macro_rules! site {
        ($j:expr, $jm:expr, $jp:expr) => {{
            let (j, jm, jp) = ($j, $jm, $jp);
            let lx = two * h[j] - up[j] - down[j];
            let ly = two * h[j] - h[jm] - h[jp];
            let fxfy = (h[j] - down[j]) - (h[jp] - down[jp]);
            o1[j] = f1[j] - (means[0] + (lx + ly));
            o2[j] = f2[j] - (means[1] - (lx - ly));
            o3[j] = f3[j] - (means[2] + two * fxfy);
        }};
    }
    periodic_row!(l, site);
}

/// FFT plans and buffers for projecting three `L x L` real fields.
///
/// Compatibility is one scalar condition per mode, so the projection needs the transform of one
/// scalar field, not of three: the constraint `a . F` is the DFT of a stencil of the forces
/// (`constraint_row`), the multiplier `(a . F) / |a|^2` is that spectrum times the real kernel
/// `1 / (2 Q2^2)`, and `conj(a)` times it is the adjoint stencil of the multiplier's real field.
/// Along x the kernel needs no transform either: after the real FFT of each row, each row
/// frequency `ky != 0` is solved by recursive filters down the spectrum's columns
/// ([`along_x`]), and only `ky = 0` by a 1D transform. So a step costs one real FFT per row each
/// way.
///
/// The work is split into `bands` bands (contiguous rows of the field for the row transforms and
/// stencils, contiguous row frequencies for the solve along x), each with its own scratch, run
/// in parallel by rayon when called inside a pool. Every value is computed by the same
/// operations whatever the banding, so the result does not depend on the thread count.
pub struct Projector<R: Real = f64> {
    l: usize,
    /// Number of non-negative `ky` frequencies kept by the real FFT: `L/2 + 1`.
    h: usize,
    bands: usize,
    r2c: Arc<dyn RealToComplex<R>>,
    c2r: Arc<dyn ComplexToReal<R>>,
    /// The recursive filters of the row frequencies `ky != 0`.
    filters: along_x::Filters,
    /// The kernel of the `ky = 0` column along x, `1 / (2 qx^4 L^2)` (0 at `kx = 0`): the `1 / L^2`
    /// normalises its transform and the rows' inverse transforms.
    uniform_kernel: Vec<R>,
    /// The multiplier field, `L x L` real.
    multiplier: Vec<R>,
    /// Row-layout spectrum `[ix * H + iy]`.
    rows: Vec<Complex<R>>,
    /// The `ky = 0` column, and its spectrum along x.
    uniform_column: Vec<R>,
    uniform_spectrum: Vec<Complex<R>>,
    /// Per-row sums of the three fields.
    sums: Vec<[f64; 3]>,
    /// One scratch buffer per band, long enough for the row transforms.
    scratch: Vec<Vec<Complex<R>>>,
    /// One row of the constraint field per band, transformed as soon as it is made.
    constraint_rows: Vec<Vec<R>>,
    /// One block of the solve along x per band, `L` rows of [`along_x::COLUMNS`] frequencies.
    blocks: Vec<Vec<along_x::Lanes>>,
}

impl<R: Real> std::fmt::Debug for Projector<R> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Projector").field("l", &self.l).field("bands", &self.bands).finish_non_exhaustive()
    }
}

impl<R: Real> Projector<R> {
    /// Plans and buffers for `size`, with the work cut into `bands` (at least 1; use the number of
    /// threads that will run it).
    pub fn new(size: SystemSize, bands: usize) -> Self {
        let l = size.get();
        let h = l / 2 + 1;
        let bands = bands.clamp(1, h);
        let mut rplanner = RealFftPlanner::<R>::new();
        let r2c = rplanner.plan_fft_forward(l);
        let c2r = rplanner.plan_fft_inverse(l);
        let scratch_len = r2c.get_scratch_len().max(c2r.get_scratch_len());
        let q2 = AxisFactors::new(l).q2;
        let norm = (l * l) as f64;
        let uniform_kernel = q2[..h].iter().map(|&q| R::of(if q > 0.0 { 0.5 / (q * q * norm) } else { 0.0 })).collect();
        Self {
            l,
            h,
            bands,
            r2c,
            c2r,
            filters: along_x::Filters::new(l, &q2[..h]),
            uniform_kernel,
            multiplier: vec![R::default(); l * l],
            rows: vec![Complex::default(); h * l],
            uniform_column: vec![R::default(); l],
            uniform_spectrum: vec![Complex::default(); h],
            sums: vec![[0.0; 3]; l],
            scratch: vec![vec![Complex::default(); scratch_len]; bands],
            constraint_rows: vec![vec![R::default(); l]; bands],
            blocks: vec![vec![[0.0; 2 * along_x::COLUMNS]; l]; bands],
        }
    }

    /// Bytes held by the multiplier field, the spectrum, the row sums and the scratch.
    pub fn buffer_bytes(&self) -> usize {
        let real = std::mem::size_of::<R>();
        let complexes =
            self.rows.len() + self.uniform_spectrum.len() + self.scratch.iter().map(Vec::len).sum::<usize>();
        let reals = self.multiplier.len()
            + self.uniform_column.len()
            + self.uniform_kernel.len()
            + self.constraint_rows.iter().map(Vec::len).sum::<usize>();
        let blocks: usize = self.blocks.iter().map(|b| std::mem::size_of_val(&b[..])).sum();
        (2 * complexes + reals) * real + self.sums.len() * std::mem::size_of::<[f64; 3]>() + blocks
    }

    /// Rows per band when `n` rows are cut into the projector's bands.
    fn band_rows(&self, n: usize) -> usize {
        n.div_ceil(self.bands)
    }

    /// Replaces each of the three fields by its compatible, zero-mean part and returns the three
    /// means. Fields are `L x L`, row-major. ([`Projector::multiplier`] and
    /// [`Projector::correct_row`] give the same rates row by row, without storing them.)
    ///
    /// Panics if a field does not have `L^2` values.
    pub fn project(&mut self, fields: [&mut [R]; 3]) -> [f64; 3] {
        let l = self.l;
        let [f1, f2, f3] = fields;
        let means = self.multiplier([&mut *f1, &mut *f2, &mut *f3], |_, _| {});
        let mut row = [vec![R::default(); l], vec![R::default(); l], vec![R::default(); l]];
        for (i, ((f1, f2), f3)) in
            f1.chunks_exact_mut(l).zip(f2.chunks_exact_mut(l)).zip(f3.chunks_exact_mut(l)).enumerate()
        {
            let [r1, r2, r3] = &mut row;
            self.correct_row(i, [&*f1, &*f2, &*f3], means, [r1, r2, r3]);
            for (f, r) in [f1, f2, f3].into_iter().zip(&row) {
                f.copy_from_slice(r);
            }
        }
        means
    }

    /// The first half of a projection. Lets `fill(i, rows)` write row `i` of the three fields (or
    /// leave it as it is), builds each constraint row and its real FFT as soon as the rows it
    /// needs are written, while they are in cache, and solves for the multiplier field, from
    /// which [`Projector::correct_row`] gives the projected rows. Returns the fields' means.
    ///
    /// Panics if a field does not have `L^2` values.
    pub fn multiplier(&mut self, fields: [&mut [R]; 3], fill: impl Fn(usize, [&mut [R]; 3]) + Sync) -> [f64; 3] {
        let (l, h) = (self.l, self.h);
        for f in &fields {
            assert_eq!(f.len(), l * l, "field must have L^2 values");
        }
        let band = self.band_rows(l);
        let r2c = &self.r2c;
        let transform = |g: &mut [R], out: &mut [Complex<R>], scratch: &mut [Complex<R>]| {
            r2c.process_with_scratch(g, out, scratch).expect("buffer sizes fixed at construction");
        };
        let [f1, f2, f3] = fields;
        // Each band fills its rows and makes the constraint rows whose neighbours are all its own.
        f1.par_chunks_mut(band * l)
            .zip(f2.par_chunks_mut(band * l))
            .zip(f3.par_chunks_mut(band * l))
            .zip(self.rows.par_chunks_mut(band * h).zip(self.sums.par_chunks_mut(band)))
            .zip(self.scratch.par_iter_mut().zip(self.constraint_rows.par_iter_mut()))
            .enumerate()
            .for_each(|(b, ((((f1, f2), f3), (spectra, sums)), (scratch, g)))| {
                for k in 0..f1.len() / l {
                    let rows = k * l..(k + 1) * l;
                    fill(b * band + k, [&mut f1[rows.clone()], &mut f2[rows.clone()], &mut f3[rows]]);
                    if k >= 2 {
                        let row = |r: usize| [&f1[..], &f2[..], &f3[..]].map(|f| &f[r * l..(r + 1) * l]);
                        sums[k - 1] = constraint_row(row(k - 2), row(k - 1), row(k), g);
                        transform(g, &mut spectra[(k - 1) * h..k * h], scratch);
                    }
                }
            });
        // Then the first and last row of every band, whose neighbours are in the next bands.
        let f = [&*f1, &*f2, &*f3];
        let row = |i: usize| f.map(|f| &f[i * l..(i + 1) * l]);
        let (g, scratch) = (&mut self.constraint_rows[0], &mut self.scratch[0]);
        for first in (0..l).step_by(band) {
            let last = (first + band).min(l) - 1;
            for i in [first, last].into_iter().take(if last > first { 2 } else { 1 }) {
                let (up, down) = ((i + l - 1) % l, (i + 1) % l);
                self.sums[i] = constraint_row(row(up), row(i), row(down), g);
                transform(g, &mut self.rows[i * h..(i + 1) * h], scratch);
            }
        }
        let mut total = [0.0; 3];
        for s in &self.sums {
            for (t, s) in total.iter_mut().zip(s) {
                *t += s;
            }
        }
        self.solve();
        let n = (l * l) as f64;
        total.map(|t| t / n)
    }

    /// Row `i` of the compatible, zero-mean part of the fields last given to
    /// [`Projector::multiplier`] (which returned `means`), from that row `f` of the fields, into
    /// `out`.
    pub fn correct_row(&self, i: usize, f: [&[R]; 3], means: [f64; 3], out: [&mut [R]; 3]) {
        let l = self.l;
        let h = |i: usize| &self.multiplier[i * l..(i + 1) * l];
        let ([f1, f2, f3], [o1, o2, o3]) = (f, out);
        projected_row(f1, f2, f3, means.map(R::of), h((i + l - 1) % l), h(i), h((i + 1) % l), o1, o2, o3);
    }

    /// Row spectra of the constraint field -> multiplier field: the `ky = 0` column by a 1D
    /// transform along x; the other row frequencies, a band per thread, by the recursive filters
    /// of [`along_x`], [`along_x::COLUMNS`] at a time; then, a band of rows per thread, the real
    /// inverse FFTs.
    fn solve(&mut self) {
        let (l, h) = (self.l, self.h);
        self.solve_uniform_column();
        // Row frequencies 1..h in whole blocks per band: every frequency is solved by the same
        // operations whatever block it falls in, so the banding changes no bit.
        let blocks = (h - 1).div_ceil(along_x::COLUMNS);
        let per_band = blocks.div_ceil(self.bands) * along_x::COLUMNS;
        let mut bands: Vec<Vec<&mut [Complex<R>]>> = (0..self.bands).map(|_| Vec::with_capacity(l)).collect();
        for row in self.rows.chunks_exact_mut(h) {
            let mut rest = &mut row[1..];
            for band in &mut bands {
                let n = per_band.min(rest.len());
                let (piece, tail) = std::mem::take(&mut rest).split_at_mut(n);
                band.push(piece);
                rest = tail;
            }
        }
        let filters = &self.filters;
        bands.into_par_iter().zip(&mut self.blocks).enumerate().for_each(|(b, (mut band, buf))| {
            let width = band[0].len();
            for first in (0..width).step_by(along_x::COLUMNS) {
                let n = along_x::COLUMNS.min(width - first);
                let lanes = filters.block((b * per_band + first) / along_x::COLUMNS);
                along_x::solve_block(&mut band, first, n, lanes, buf);
            }
        });
        let rows_band = self.band_rows(l);
        let c2r = &self.c2r;
        self.rows
            .par_chunks_mut(rows_band * h)
            .zip(self.multiplier.par_chunks_mut(rows_band * l))
            .zip(&mut self.scratch)
            .for_each(|((rows, out), scratch)| {
                for (row_in, row_out) in rows.chunks_exact_mut(h).zip(out.chunks_exact_mut(l)) {
                    // The DC and Nyquist bins of a real row are real; round-off is dropped here.
                    row_in[0].im = R::default();
                    row_in[h - 1].im = R::default();
                    c2r.process_with_scratch(row_in, row_out, scratch).expect("buffer sizes fixed at construction");
                }
            });
    }

    /// The `ky = 0` column of the row spectrum (real: the rows' sums), where the filters of
    /// [`along_x`] would be singular at `kx = 0`: by a real transform along x, the kernel
    /// `1 / (2 qx^4)` with `k = 0` dropped, and back.
    fn solve_uniform_column(&mut self) {
        let h = self.h;
        for (c, row) in self.uniform_column.iter_mut().zip(self.rows.chunks_exact(h)) {
            *c = row[0].re;
        }
        let (col, spec, scratch) = (&mut self.uniform_column, &mut self.uniform_spectrum, &mut self.scratch[0]);
        self.r2c.process_with_scratch(col, spec, scratch).expect("buffer sizes fixed at construction");
        for (s, &k) in spec.iter_mut().zip(&self.uniform_kernel) {
            *s = *s * k;
        }
        spec[0].im = R::default();
        spec[h - 1].im = R::default();
        self.c2r.process_with_scratch(spec, col, scratch).expect("buffer sizes fixed at construction");
        for (&c, row) in col.iter().zip(self.rows.chunks_exact_mut(h)) {
            row[0] = Complex::new(c, R::default());
        }
    }
}

#[cfg(test)]
pub(crate) mod reference {
    //! Slow twins, for tests only: a direct DFT and a projection mode by mode.
    use super::*;

    /// Projects modes in place: `F -= conj(a) (a . F) / |a|^2`.
    pub fn project_mode(c: &Constraint, f1: &mut Complex64, f2: &mut Complex64, f3: &mut Complex64) {
        let s = (*f1 * c.a1 + *f2 * c.a2 + *f3 * c.a3) * c.inv_norm;
        *f1 -= s * c.a1;
        *f2 -= s * c.a2;
        *f3 -= s * c.a3.conj();
    }

    /// Direct 2D DFT `E[k] = sum_r e[r] exp(-i k.r)`, index `[ix * L + iy]`.
    pub fn dft(field: &[f64], l: usize) -> Vec<Complex64> {
        let mut out = vec![Complex64::default(); l * l];
        for kx in 0..l {
            for ky in 0..l {
                let mut s = Complex64::default();
                for x in 0..l {
                    for y in 0..l {
                        let ph = -2.0 * PI * ((kx * x + ky * y) % l) as f64 / l as f64;
                        s += field[x * l + y] * Complex64::from_polar(1.0, ph);
                    }
                }
                out[kx * l + ky] = s;
            }
        }
        out
    }

    /// Inverse of [`dft`], real part.
    pub fn idft(spec: &[Complex64], l: usize) -> Vec<f64> {
        let mut out = vec![0.0; l * l];
        for x in 0..l {
            for y in 0..l {
                let mut s = Complex64::default();
                for kx in 0..l {
                    for ky in 0..l {
                        let ph = 2.0 * PI * ((kx * x + ky * y) % l) as f64 / l as f64;
                        s += spec[kx * l + ky] * Complex64::from_polar(1.0, ph);
                    }
                }
                out[x * l + y] = s.re / (l * l) as f64;
            }
        }
        out
    }

    /// Projection by direct DFT, mode by mode, zero mean.
    pub fn project(fields: [&[f64]; 3], l: usize) -> [Vec<f64>; 3] {
        let mut s: Vec<Vec<Complex64>> = fields.iter().map(|f| dft(f, l)).collect();
        for kx in 0..l {
            for ky in 0..l {
                let m = kx * l + ky;
                let c = constraint(l, kx, ky);
                let (mut a, mut b, mut d) = (s[0][m], s[1][m], s[2][m]);
                project_mode(&c, &mut a, &mut b, &mut d);
                s[0][m] = a;
                s[1][m] = b;
                s[2][m] = d;
            }
        }
        for f in &mut s {
            f[0] = Complex64::default();
        }
        [idft(&s[0], l), idft(&s[1], l), idft(&s[2], l)]
    }

    /// `max_k |a . E| / max_k |E|` of three fields: zero for compatible ones.
    pub fn residual(fields: [&[f64]; 3], l: usize) -> f64 {
        let s: Vec<Vec<Complex64>> = fields.iter().map(|f| dft(f, l)).collect();
        let (mut worst, mut scale) = (0.0f64, 0.0f64);
        for kx in 0..l {
            for ky in 0..l {
                let m = kx * l + ky;
                let c = constraint(l, kx, ky);
                let dot = s[0][m] * c.a1 + s[1][m] * c.a2 + s[2][m] * c.a3;
                worst = worst.max(dot.norm());
                scale = scale.max(s[0][m].norm()).max(s[1][m].norm()).max(s[2][m].norm());
            }
        }
        worst / scale.max(f64::MIN_POSITIVE)
    }

    /// Strains of a displacement field: `u` on x-bonds at `(i + 1/2, j)`, `v` on y-bonds at
    /// `(i, j + 1/2)`; `e1, e2` on nodes, `e3` at plaquette centres `(i + 1/2, j + 1/2)`.
    pub fn compatible(u: &[f64], v: &[f64], l: usize) -> [Vec<f64>; 3] {
        let at = |f: &[f64], i: usize, j: usize| f[(i % l) * l + (j % l)];
        let mut e = [vec![0.0; l * l], vec![0.0; l * l], vec![0.0; l * l]];
        for i in 0..l {
            for j in 0..l {
                let dxu = at(u, i, j) - at(u, i + l - 1, j);
                let dyv = at(v, i, j) - at(v, i, j + l - 1);
                let dxv = at(v, i + 1, j) - at(v, i, j);
                let dyu = at(u, i, j + 1) - at(u, i, j);
                e[0][i * l + j] = dxu + dyv;
                e[1][i * l + j] = dxu - dyv;
                e[2][i * l + j] = dxv + dyu;
            }
        }
        e
    }
}

#[cfg(test)]
mod tests {
    use super::reference::*;
    use super::*;
    use rand::{Rng, SeedableRng};

    fn random_fields(l: usize, seed: u64) -> [Vec<f64>; 3] {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
        let mut f = || (0..l * l).map(|_| rng.gen_range(-1.0..1.0)).collect::<Vec<f64>>();
        [f(), f(), f()]
    }

    /// Cutting the rows into bands (down to one or two rows a band, whose constraint rows all
    /// need a neighbouring band) and the row frequencies into bands of whole blocks (L = 70 has
    /// three blocks of the solve along x, so that bands hold one or two of them, or none) changes
    /// no bit of the projection.
    #[test]
    fn the_band_count_changes_no_bit() {
        for (l, most) in [(4, 4), (6, 6), (10, 10), (70, 4)] {
            let fields = random_fields(l, 3);
            let mut one = fields.clone();
            let means =
                Projector::new(SystemSize::new(l as i64).unwrap(), 1).project(one.each_mut().map(|f| &mut f[..]));
            for bands in 2..=most {
                let mut f = fields.clone();
                let m =
                    Projector::new(SystemSize::new(l as i64).unwrap(), bands).project(f.each_mut().map(|f| &mut f[..]));
                assert_eq!((f == one, m.map(f64::to_bits)), (true, means.map(f64::to_bits)), "L = {l}, {bands} bands");
            }
        }
    }

    /// The dispatched stencil rows give the baseline's bits under every vector copy.
    #[test]
    fn every_vector_copy_of_the_stencils_gives_the_same_bits() {
        let l = 37;
        let f: Vec<[Vec<f64>; 3]> = (0..3).map(|i| random_fields(l, 10 + i)).collect();
        let rows = |i: usize| f[i].each_ref().map(|x| &x[..l]);
        let h = &f[0][0];
        let stencils = || {
            let mut g = vec![0.0; l];
            let sums = constraint_row(rows(0), rows(1), rows(2), &mut g);
            let mut out = [vec![0.0; l], vec![0.0; l], vec![0.0; l]];
            let (up, row, down) = (&h[..l], &h[l..2 * l], &h[2 * l..3 * l]);
            let ([f1, f2, f3], [o1, o2, o3]) = (rows(1), out.each_mut().map(|x| &mut x[..]));
            projected_row(f1, f2, f3, [0.1, -0.2, 0.3], up, row, down, o1, o2, o3);
            let bits = |x: &[f64]| x.iter().map(|v| v.to_bits()).collect::<Vec<u64>>();
            (bits(&g), sums.map(f64::to_bits), out.map(|o| bits(&o)))
        };
        crate::simd::assert_same_under_every_isa(stencils, |a, b| a == b);
    }

    /// The solve along x gives the baseline's bits under every vector copy, for a full block and
    /// a partial one.
    #[test]
    fn every_vector_copy_of_the_solve_along_x_gives_the_same_bits() {
        let l = 40;
        let h = l / 2 + 1;
        let [re, im, _] = random_fields(l, 21);
        let spectrum: Vec<Complex64> = re.iter().zip(&im).map(|(&a, &b)| Complex64::new(a, b)).take(l * h).collect();
        let filters = along_x::Filters::new(l, &AxisFactors::new(l).q2[..h]);
        let solve = || {
            let mut s = spectrum.clone();
            let mut rows: Vec<&mut [Complex64]> = s.chunks_exact_mut(h).map(|r| &mut r[1..]).collect();
            let mut buf = vec![[0.0; 2 * along_x::COLUMNS]; l];
            along_x::solve_block(&mut rows, 0, along_x::COLUMNS, filters.block(0), &mut buf);
            along_x::solve_block(&mut rows, along_x::COLUMNS, 4, filters.block(1), &mut buf);
            s.iter().map(|z| (z.re.to_bits(), z.im.to_bits())).collect::<Vec<_>>()
        };
        crate::simd::assert_same_under_every_isa(solve, |a, b| a == b);
    }

    /// `mu + 1/mu = 2 + qy^2`, i.e. `(1 - mu)^2 = qy^2 mu`, for the lowest row frequencies (where
    /// `mu` is nearest 1), so that the factored filters are the operator `qx^2 + qy^2` along x.
    /// The residual is what rounding `mu` to `f64` leaves, `eps / (1 - mu)`: the filters' `Q2` is
    /// that close at the lowest modes.
    #[test]
    fn the_filters_factor_the_operator() {
        for l in [4, 6, 64, 1024, 4096] {
            let q2 = &AxisFactors::new(l).q2[..l / 2 + 1];
            let filters = along_x::Filters::new(l, q2);
            let lanes = filters.block(0);
            let mut worst = 0.0f64;
            for (c, &q) in q2.iter().enumerate().skip(1).take(along_x::COLUMNS) {
                let mu = lanes[0][2 * (c - 1)];
                let nu = 1.0 - mu; // exact: mu is in [1/2, 1) or the difference is large
                let err = (nu * nu - q * mu).abs() / (q * mu);
                assert!(
                    mu > 0.0 && mu < 1.0 && err < 8.0 * f64::EPSILON / nu,
                    "L = {l}, iy = {c}: mu {mu}, error {err:e}"
                );
                worst = worst.max(err);
            }
            eprintln!("measured: L={l} filters' relative error in Q2 at the lowest modes {worst:.1e}");
        }
    }

    /// 2D DFT of a real field by rustfft (rows, then columns), index `[ix * L + iy]`: the
    /// reference for sizes the direct DFT cannot reach.
    fn fft2(field: &[f64], l: usize) -> Vec<Complex64> {
        let fft = rustfft::FftPlanner::new().plan_fft_forward(l);
        let mut s: Vec<Complex64> = field.iter().map(|&x| Complex64::new(x, 0.0)).collect();
        fft.process(&mut s);
        let mut t: Vec<Complex64> = (0..l * l).map(|k| s[(k % l) * l + k / l]).collect();
        fft.process(&mut t);
        (0..l * l).map(|k| t[(k % l) * l + k / l]).collect()
    }

    /// At large L, where the solve along x runs its recursions over hundreds of rows with `mu`
    /// near 1, the projected field still satisfies the constraint to round-off, and compatible
    /// fields stay unchanged. The residual (relative to the largest mode, through an independent
    /// FFT) grows as L^2, the conditioning of the kernel `1 / Q2^2` between its largest and
    /// smallest modes; the spectral solve the filters replaced measured the same, 1.4e-14,
    /// 3.7e-13 and 4.2e-12 at L = 64, 256 and 1024 (1.6e-14, 2.7e-13 and 4.1e-12 now).
    #[test]
    fn large_lattices_project_to_round_off() {
        for l in [64, 256, 1024] {
            let mut f = random_fields(l, 17);
            project(l, &mut f);
            let s: Vec<Vec<Complex64>> = f.iter().map(|x| fft2(x, l)).collect();
            let (mut worst, mut scale) = (0.0f64, 0.0f64);
            let axis = AxisFactors::new(l);
            for ix in 0..l {
                for iy in 0..l {
                    let m = ix * l + iy;
                    let c = axis.constraint(ix, iy);
                    let dot = s[0][m] * c.a1 + s[1][m] * c.a2 + s[2][m] * c.a3;
                    // |a| is up to 8 sqrt(2): compare with |a| times the modes' size.
                    worst = worst.max(dot.norm() / (2.0 * c.a1 * c.a1).sqrt().max(1.0));
                    scale = scale.max(s[0][m].norm()).max(s[1][m].norm()).max(s[2][m].norm());
                }
            }
            let r = worst / scale;
            let [u, v, _] = random_fields(l, 18);
            let e = compatible(&u, &v, l);
            let mut g = e.clone();
            let means = project(l, &mut g);
            let changed = (0..3)
                .map(|c| g[c].iter().zip(&e[c]).map(|(x, y)| (x + means[c] - y).abs()).fold(0.0, f64::max))
                .fold(0.0, f64::max);
            eprintln!("measured: L={l} relative residual {r:.2e}, compatible field changed by {changed:.2e}");
            let bound = 1e-17 * (l * l) as f64;
            assert!(r < bound && changed < 1e-13, "L = {l}: residual {r:e}, compatible field changed by {changed:e}");
        }
    }

    fn project(l: usize, f: &mut [Vec<f64>; 3]) -> [f64; 3] {
        let mut p = Projector::new(SystemSize::new(l as i64).unwrap(), 1);
        let [a, b, c] = f;
        p.project([a, b, c])
    }

    fn max_diff(a: &[f64], b: &[f64]) -> f64 {
        a.iter().zip(b).map(|(x, y)| (x - y).abs()).fold(0.0, f64::max)
    }

    #[test]
    fn second_form_of_a_equals_the_first() {
        let l = 16;
        for ix in 0..l {
            for iy in 0..l {
                let (kx, ky) = (2.0 * PI * ix as f64 / l as f64, 2.0 * PI * iy as f64 / l as f64);
                let (qx, qy) = (2.0 * (kx / 2.0).sin(), 2.0 * (ky / 2.0).sin());
                let first = -2.0 * qx * qy * Complex64::from_polar(1.0, -(kx + ky) / 2.0);
                let c = constraint(l, ix, iy);
                assert!((c.a3 - first).norm() < 1e-12);
                let norm = c.a1 * c.a1 + c.a2 * c.a2 + c.a3.norm_sqr();
                assert!((norm - 2.0 * c.a1 * c.a1).abs() < 1e-12);
            }
        }
    }

    #[test]
    fn projected_field_satisfies_the_constraint_to_round_off() {
        for l in [4, 6, 8, 12] {
            let mut f = random_fields(l, 11);
            project(l, &mut f);
            let r = residual([&f[0], &f[1], &f[2]], l);
            eprintln!("measured: L={l} relative residual max|a.F| = {r:.2e}");
            assert!(r < 1e-13, "L={l}: residual {r:e}");
        }
    }

    #[test]
    fn fast_projection_matches_the_direct_one() {
        for l in [4, 6, 8, 10] {
            let f0 = random_fields(l, 5);
            let expect = reference::project([&f0[0], &f0[1], &f0[2]], l);
            let mut f = f0.clone();
            let means = project(l, &mut f);
            for c in 0..3 {
                let d = max_diff(&f[c], &expect[c]);
                assert!(d < 1e-12, "L={l} field {c}: {d:e}");
                let m: f64 = f0[c].iter().sum::<f64>() / (l * l) as f64;
                assert!((means[c] - m).abs() < 1e-14);
            }
        }
    }

    #[test]
    fn compatible_fields_are_left_unchanged() {
        for l in [4, 8, 16, 32] {
            let [u, v, _] = random_fields(l, 2);
            let e = compatible(&u, &v, l);
            assert!(residual([&e[0], &e[1], &e[2]], l) < 1e-13);
            let mut f = e.clone();
            let means = project(l, &mut f);
            for c in 0..3 {
                let m = e[c].iter().sum::<f64>() / (l * l) as f64;
                let shifted: Vec<f64> = f[c].iter().map(|x| x + means[c]).collect();
                let d = max_diff(&shifted, &e[c]);
                eprintln!("measured: L={l} compatible field {c} changed by {d:.2e}");
                assert!(d < 1e-13, "L={l} field {c}: changed by {d:e}");
                assert!((means[c] - m).abs() < 1e-14);
            }
        }
    }

    #[test]
    fn projection_is_idempotent() {
        let l = 16;
        let mut f = random_fields(l, 3);
        project(l, &mut f);
        let once = f.clone();
        project(l, &mut f);
        for c in 0..3 {
            let d = max_diff(&f[c], &once[c]);
            eprintln!("measured: P(Pf) - Pf, field {c}: {d:.2e}");
            assert!(d < 1e-13);
        }
    }

    #[test]
    fn real_fields_stay_real() {
        // Projecting the full complex spectrum of a real field mode by mode keeps it Hermitian,
        // S(-k) = conj(S(k)), so nothing is lost by working with the real-FFT half spectrum.
        for l in [4, 6, 8] {
            let f = random_fields(l, 12);
            let mut s: Vec<Vec<Complex64>> = f.iter().map(|x| dft(x, l)).collect();
            for kx in 0..l {
                for ky in 0..l {
                    let m = kx * l + ky;
                    let (mut a, mut b, mut d) = (s[0][m], s[1][m], s[2][m]);
                    project_mode(&constraint(l, kx, ky), &mut a, &mut b, &mut d);
                    (s[0][m], s[1][m], s[2][m]) = (a, b, d);
                }
            }
            for (c, spec) in s.iter().enumerate() {
                for kx in 0..l {
                    for ky in 0..l {
                        let minus = ((l - kx) % l) * l + (l - ky) % l;
                        let d = (spec[kx * l + ky] - spec[minus].conj()).norm();
                        assert!(d < 1e-12, "L={l} field {c} k=({kx},{ky}): not Hermitian by {d:e}");
                    }
                }
            }
        }
    }

    #[test]
    fn projection_is_orthogonal() {
        // <Pf, g> = <f, Pg>: the projected flow is a gradient flow.
        let l = 8;
        let f = random_fields(l, 8);
        let g = random_fields(l, 9);
        let (mut pf, mut pg) = (f.clone(), g.clone());
        project(l, &mut pf);
        project(l, &mut pg);
        let dot = |a: &[Vec<f64>; 3], b: &[Vec<f64>; 3]| -> f64 {
            (0..3).map(|c| a[c].iter().zip(&b[c]).map(|(x, y)| x * y).sum::<f64>()).sum()
        };
        assert!((dot(&pf, &g) - dot(&f, &pg)).abs() < 1e-11);
    }
}
