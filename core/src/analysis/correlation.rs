//! The angle of maximum correlation of a strain map (MODEL.md §3): the periodic autocorrelation
//! `C(r) = <m(x) m(x + r)>` by FFT, integrated along rays from the origin to radius `R`, maximised
//! near +45° and near -45°, with parabolic refinement.
//!
//! Convention: theta from the x axis (array axis 0, the extension axis when e2 grows); the
//! deviation is `delta = (theta_plus - theta_minus) / 2 - 45°`, positive when slip lines turn
//! toward the compressed y axis.

use rustfft::num_complex::Complex64;
use rustfft::FftPlanner;

/// Angular resolution of the search grid, degrees.
const GRID_DEG: f64 = 0.5;
/// Radial step along a ray, lattice units.
const RAY_STEP: f64 = 0.5;

/// The periodic autocorrelation of an `l x l` map with its mean removed, normalised so that
/// `C(0) = 1` (a constant map gives all zeros). Index `[dx * l + dy]`.
pub fn autocorrelation(map: &[f64], l: usize) -> Vec<f64> {
    assert_eq!(map.len(), l * l, "map must be l x l");
    let mean = map.iter().sum::<f64>() / map.len() as f64;
    let mut buf: Vec<Complex64> = map.iter().map(|&v| Complex64::new(v - mean, 0.0)).collect();
    let mut planner = FftPlanner::<f64>::new();
    fft2(&mut buf, l, planner.plan_fft_forward(l).as_ref());
    buf.iter_mut().for_each(|z| *z = Complex64::new(z.norm_sqr(), 0.0));
    fft2(&mut buf, l, planner.plan_fft_inverse(l).as_ref());
    let c0 = buf[0].re;
    if c0 <= 0.0 {
        return vec![0.0; l * l];
    }
    buf.iter().map(|z| z.re / c0).collect()
}

/// In-place 2D FFT of an `l x l` row-major buffer.
fn fft2(buf: &mut [Complex64], l: usize, fft: &dyn rustfft::Fft<f64>) {
    fft.process(buf);
    transpose(buf, l);
    fft.process(buf);
    transpose(buf, l);
}

fn transpose(buf: &mut [Complex64], l: usize) {
    for i in 0..l {
        for j in i + 1..l {
            buf.swap(i * l + j, j * l + i);
        }
    }
}

/// Bilinear interpolation of a periodic `l x l` field at real coordinates `(x, y)`.
fn periodic_bilinear(c: &[f64], l: usize, x: f64, y: f64) -> f64 {
    let (fx, fy) = (x.floor(), y.floor());
    let (tx, ty) = (x - fx, y - fy);
    let wrap = |v: f64| (v as i64).rem_euclid(l as i64) as usize;
    let (i0, j0) = (wrap(fx), wrap(fy));
    let (i1, j1) = ((i0 + 1) % l, (j0 + 1) % l);
    let at = |i: usize, j: usize| c[i * l + j];
    (1.0 - tx) * ((1.0 - ty) * at(i0, j0) + ty * at(i0, j1)) + tx * ((1.0 - ty) * at(i1, j0) + ty * at(i1, j1))
}

/// `sum C` along the ray at `theta` (radians) from `RAY_STEP` to `radius`.
pub fn ray_integral(c: &[f64], l: usize, theta: f64, radius: f64) -> f64 {
    let (cos, sin) = (theta.cos(), theta.sin());
    let n = (radius / RAY_STEP).floor() as usize;
    (1..=n)
        .map(|k| {
            let s = k as f64 * RAY_STEP;
            periodic_bilinear(c, l, s * cos, s * sin)
        })
        .sum::<f64>()
        * RAY_STEP
}

/// The angle in `[lo, hi]` degrees that maximises the ray integral, refined by a parabola
/// through the best grid point and its neighbours.
fn best_angle(c: &[f64], l: usize, radius: f64, lo: f64, hi: f64) -> f64 {
    let n = ((hi - lo) / GRID_DEG).round() as usize;
    let value = |deg: f64| ray_integral(c, l, deg.to_radians(), radius);
    let samples: Vec<f64> = (0..=n).map(|i| value(lo + i as f64 * GRID_DEG)).collect();
    let best = samples.iter().enumerate().fold(0, |b, (i, v)| if *v > samples[b] { i } else { b });
    let at = |i: usize| lo + i as f64 * GRID_DEG;
    if best == 0 || best == n {
        return at(best);
    }
    let (ym, y0, yp) = (samples[best - 1], samples[best], samples[best + 1]);
    let curvature = ym - 2.0 * y0 + yp;
    let shift = if curvature < 0.0 { 0.5 * (ym - yp) / curvature } else { 0.0 };
    at(best) + shift.clamp(-0.5, 0.5) * GRID_DEG
}

/// Angles of maximum correlation near +45° and -45°, in degrees, and the deviation.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SlipAngles {
    pub theta_plus: f64,
    pub theta_minus: f64,
    /// `(theta_plus - theta_minus) / 2 - 45`.
    pub delta: f64,
}

/// Slip angles of the map `m` (`l x l`, axis 0 = x), rays out to `radius` (e.g. `l / 4`).
pub fn slip_angles(map: &[f64], l: usize, radius: f64) -> SlipAngles {
    let c = autocorrelation(map, l);
    let theta_plus = best_angle(&c, l, radius, 1.0, 89.0);
    let theta_minus = best_angle(&c, l, radius, -89.0, -1.0);
    SlipAngles { theta_plus, theta_minus, delta: 0.5 * (theta_plus - theta_minus) - 45.0 }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Periodic soft lines along the lattice vectors `dirs` (each `(a, b)`: direction `(a, b)` in
    /// `(x, y)`), `64 / |(a, b)|` apart so that they close on an `l = 64` torus.
    fn lines(l: usize, dirs: &[(i64, i64)]) -> Vec<f64> {
        let mut m = vec![0.0; l * l];
        for &(a, b) in dirs {
            let norm = ((a * a + b * b) as f64).sqrt();
            for i in 0..l as i64 {
                for j in 0..l as i64 {
                    let r = (b * i - a * j).rem_euclid(l as i64) as f64;
                    let d = r.min(l as f64 - r) / norm;
                    m[(i as usize) * l + j as usize] += (-d * d).exp();
                }
            }
        }
        m
    }

    /// Naive autocorrelation, the slow twin of the FFT one.
    fn naive_autocorrelation(map: &[f64], l: usize) -> Vec<f64> {
        let mean = map.iter().sum::<f64>() / map.len() as f64;
        let mut c = vec![0.0; l * l];
        for dx in 0..l {
            for dy in 0..l {
                let mut s = 0.0;
                for x in 0..l {
                    for y in 0..l {
                        s += (map[x * l + y] - mean) * (map[((x + dx) % l) * l + (y + dy) % l] - mean);
                    }
                }
                c[dx * l + dy] = s;
            }
        }
        let c0 = c[0];
        c.iter().map(|v| v / c0).collect()
    }

    #[test]
    fn fft_autocorrelation_matches_the_naive_one() {
        let l = 12;
        let m: Vec<f64> = (0..l * l).map(|i| ((i * 37 + 11) % 17) as f64).collect();
        let (a, b) = (autocorrelation(&m, l), naive_autocorrelation(&m, l));
        let worst = a.iter().zip(&b).map(|(x, y)| (x - y).abs()).fold(0.0, f64::max);
        assert!(worst < 1e-12, "{worst:e}");
    }

    #[test]
    fn diagonal_lines_give_45_degrees() {
        let l = 64;
        let a = slip_angles(&lines(l, &[(1, 1), (1, -1)]), l, 16.0);
        assert!((a.theta_plus - 45.0).abs() < 0.2 && (a.theta_minus + 45.0).abs() < 0.2, "{a:?}");
        assert!(a.delta.abs() < 0.2, "{a:?}");
    }

    #[test]
    fn tilted_lines_are_found_to_a_fraction_of_a_degree() {
        // Directions (4, 5) and (5, -4): 51.34° and -38.66°, lattice vectors so the lines close.
        let l = 64;
        let a = slip_angles(&lines(l, &[(4, 5), (5, -4)]), l, 16.0);
        let (p, q) = (5f64.atan2(4.0).to_degrees(), (-4f64).atan2(5.0).to_degrees());
        assert!((a.theta_plus - p).abs() < 0.5, "{a:?} vs {p}");
        assert!((a.theta_minus - q).abs() < 0.5, "{a:?} vs {q}");
        assert!((a.delta - (0.5 * (p - q) - 45.0)).abs() < 0.5);
    }
}
