//! The peak of a noisy curve sampled in bins (the annealed loading's stress against strain).
//!
//! The largest bin is biased up by the noise, most where the peak is sharp and many bins sit
//! near the top, each a fresh chance to draw high. Here each bin is replaced by a local
//! quadratic least-squares fit over `half` bins either side (fewer at the ends), which keeps a
//! smooth peak's height (a parabola is fitted exactly) while averaging the noise of `2 half + 1`
//! bins; the peak is the largest fitted value. The noise is measured from the residuals of the
//! same fits, so the error needs no plateau to be flat. The bias and error are measured on
//! synthetic curves with a known peak in the tests below.

/// A peak, its bin and its error.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Peak {
    /// Height of the smoothed curve at its largest.
    pub value: f64,
    /// The bin where it is largest.
    pub bin: usize,
    /// Standard error of `value` from the bins' noise.
    pub error: f64,
    /// The bins' noise (standard deviation of one bin about the smoothed curve).
    pub noise: f64,
}

/// The local quadratic fit at bin `i` over bins `i - half ..= i + half` within `y`: its value at
/// `i`, and the variance of that value per unit bin variance (the fit's leverage on bin `i`).
fn local_fit(y: &[f64], i: usize, half: usize) -> (f64, f64) {
    let (lo, hi) = (i.saturating_sub(half), (i + half).min(y.len() - 1));
    // Normal equations of y = a + b x + c x^2 with x = j - i, solved for a by Cramer's rule.
    let (mut s, mut t) = ([0.0; 5], [0.0; 3]);
    for (j, &v) in y.iter().enumerate().take(hi + 1).skip(lo) {
        let x = j as f64 - i as f64;
        let mut p = 1.0;
        for (k, sk) in s.iter_mut().enumerate() {
            *sk += p;
            if k < 3 {
                t[k] += p * v;
            }
            p *= x;
        }
    }
    let det3 = |m: [[f64; 3]; 3]| {
        m[0][0] * (m[1][1] * m[2][2] - m[1][2] * m[2][1]) - m[0][1] * (m[1][0] * m[2][2] - m[1][2] * m[2][0])
            + m[0][2] * (m[1][0] * m[2][1] - m[1][1] * m[2][0])
    };
    let normal = [[s[0], s[1], s[2]], [s[1], s[2], s[3]], [s[2], s[3], s[4]]];
    let det = det3(normal);
    let a = det3([[t[0], s[1], s[2]], [t[1], s[2], s[3]], [t[2], s[3], s[4]]]) / det;
    // (X^T X)^-1 at (0, 0): the cofactor over the determinant.
    let leverage = (s[2] * s[4] - s[3] * s[3]) / det;
    (a, leverage)
}

/// The peak of `y` smoothed by local quadratic fits over `half` bins either side.
///
/// Preconditions: `half >= 1` and `y.len() >= 3`, so that every fit has at least three bins.
/// The error treats the bins' noise as independent from bin to bin (the tests measure how far
/// that holds for correlated noise).
pub fn smoothed_peak(y: &[f64], half: usize) -> Peak {
    assert!(half >= 1 && y.len() >= 3, "a peak needs 3 bins and a fit half-width of 1, got {} and {half}", y.len());
    let fits: Vec<(f64, f64)> = (0..y.len()).map(|i| local_fit(y, i, half)).collect();
    let (bin, &(value, leverage)) =
        fits.iter().enumerate().max_by(|a, b| a.1 .0.total_cmp(&b.1 .0)).expect("at least 3 bins");
    // Each residual has variance sigma^2 (1 - leverage): dividing it out makes them unbiased.
    let variance =
        y.iter().zip(&fits).map(|(v, (f, lev))| (v - f).powi(2) / (1.0 - lev).max(1e-12)).sum::<f64>() / y.len() as f64;
    let noise = variance.sqrt();
    Peak { value, bin, error: noise * leverage.sqrt(), noise }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    #[test]
    fn a_parabola_is_fitted_exactly_and_its_noise_is_zero() {
        let y: Vec<f64> = (0..40).map(|i| 3.0 - 0.01 * (i as f64 - 17.0).powi(2)).collect();
        let p = smoothed_peak(&y, 5);
        assert_eq!(p.bin, 17);
        assert!((p.value - 3.0).abs() < 1e-9 && p.noise < 1e-7, "{p:?}");
    }

    /// An annealed loading curve in bins of strain 0.01: a rounded elastic rise to `peak` at
    /// strain `at`, then a fall to the flow stress 3.7 over the strain `decay`.
    fn loading(peak: f64, at: f64, decay: f64, bins: usize) -> Vec<f64> {
        let (flow, width) = (3.7, 0.01);
        (0..bins)
            .map(|i| {
                // The bin's mean, from 20 samples across it.
                (0..20)
                    .map(|k| {
                        let g = (i as f64 + (k as f64 + 0.5) / 20.0) * width;
                        if g < at {
                            peak * (1.0 - (1.0 - g / at).powi(2))
                        } else {
                            flow + (peak - flow) * (-(g - at) / decay).exp()
                        }
                    })
                    .sum::<f64>()
                    / 20.0
            })
            .collect()
    }

    struct Trial {
        bias: f64,
        rms: f64,
        mean_error: f64,
    }

    /// `trials` noisy copies of `curve` (AR(1) noise of standard deviation `noise`, lag-one
    /// correlation `rho`), estimated by `estimate`; bias and scatter against `truth`.
    fn trials(curve: &[f64], truth: f64, noise: f64, rho: f64, estimate: impl Fn(&[f64]) -> (f64, f64)) -> Trial {
        let mut rng = ChaCha8Rng::seed_from_u64(11);
        let n = 400;
        let (mut sum, mut sum2, mut errors) = (0.0, 0.0, 0.0);
        for _ in 0..n {
            let mut z = 0.0;
            let noisy: Vec<f64> = curve
                .iter()
                .map(|c| {
                    // Box-Muller: a standard normal from two uniforms.
                    let (u, v): (f64, f64) = (rng.gen::<f64>().max(1e-300), rng.gen());
                    let g = (-2.0 * u.ln()).sqrt() * (std::f64::consts::TAU * v).cos();
                    z = rho * z + (1.0 - rho * rho).sqrt() * g;
                    c + noise * z
                })
                .collect();
            let (value, error) = estimate(&noisy);
            sum += value - truth;
            sum2 += (value - truth).powi(2);
            errors += error;
        }
        let bias = sum / n as f64;
        Trial { bias, rms: (sum2 / n as f64).sqrt(), mean_error: errors / n as f64 }
    }

    fn largest_bin(y: &[f64]) -> (f64, f64) {
        (y.iter().copied().fold(f64::MIN, f64::max), 0.0)
    }

    fn smoothed(y: &[f64]) -> (f64, f64) {
        let p = smoothed_peak(y, 3);
        (p.value, p.error)
    }

    #[test]
    fn the_smoothed_peak_is_nearly_unbiased_where_the_largest_bin_is_not() {
        // Sharp (a fall over strain 0.05 just after the peak, as at B = 20) and broad peaks 0.3-0.8
        // over the flow stress; bin noise 0.03-0.1, independent or with lag-one correlation 0.5.
        for (peak, at, decay, noise) in [
            (4.5, 0.2, 0.05, 0.06),
            (4.5, 0.2, 0.05, 0.03),
            (4.0, 0.25, 0.3, 0.03),
            (4.0, 0.25, 0.1, 0.06),
            (4.0, 0.25, 0.1, 0.1),
        ] {
            let curve = loading(peak, at, decay, 200);
            for rho in [0.0, 0.5] {
                let raw = trials(&curve, peak, noise, rho, largest_bin);
                let fit = trials(&curve, peak, noise, rho, smoothed);
                eprintln!(
                    "measured: peak {peak} at {at}, decay {decay}, noise {noise}, rho {rho}: largest bin bias {:+.4} rms {:.4}; smoothed bias {:+.4} rms {:.4}, mean stated error {:.4}",
                    raw.bias, raw.rms, fit.bias, fit.rms, fit.mean_error
                );
                // The smoothing's own bias (a sharp peak rounded off) and the noise's left over.
                assert!(fit.bias.abs() < 0.02 + 0.3 * noise, "smoothed bias {:+.4}", fit.bias);
                if decay > 0.05 {
                    assert!(fit.bias.abs() < 0.5 * raw.bias.abs(), "smoothed bias {} vs {}", fit.bias, raw.bias);
                    assert!(fit.rms < raw.rms, "smoothed scatter {} vs {}", fit.rms, raw.rms);
                }
                // The stated error assumes independent bins: right for them, half the scatter
                // when neighbours correlate at 0.5.
                let ratio = fit.mean_error / fit.rms;
                let expected = if rho == 0.0 { 0.6..1.4 } else { 0.3..1.0 };
                assert!(expected.contains(&ratio), "stated error / scatter = {ratio:.2}");
            }
        }
    }
}
