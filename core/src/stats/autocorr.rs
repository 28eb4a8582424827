//! The standard error of a mean of correlated samples, from the integrated autocorrelation time
//! `tau = 1/2 + sum_k rho(k)` summed over Sokal's self-consistent window (the smallest `M` with
//! `M >= c tau(M)`, `c =` [`WINDOW_FACTOR`]).
//!
//! The autocovariances are summed directly, lag by lag, until the window closes: the series this
//! sees are block means (a few thousand at most), and the window is short unless the series is
//! strongly correlated, so the direct sum is cheaper than an FFT and needs no plan.

/// Sokal's `c`: the window closes at `M >= c tau(M)`. Larger is less biased and noisier; 5-10 is
/// the usual range.
pub const WINDOW_FACTOR: f64 = 6.0;
/// Fewest independent samples for a trusted `tau`: a series shorter than about `40 tau` shows
/// too little of its own correlation (its mean removes the slowest part), so its window closes
/// early on a `tau` that is too small.
pub const MIN_SETTLED_N_EFF: f64 = 20.0;

/// What the autocorrelation analysis of a series says about its mean.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Correlated {
    pub mean: f64,
    /// Variance of one sample (the lag-0 autocovariance, over `n`).
    pub variance: f64,
    /// Integrated autocorrelation time in samples (at least 1/2, its value for independent
    /// samples): the variance of the mean is `variance * 2 tau / n`.
    pub tau: f64,
    /// Independent samples the series is worth, `n / (2 tau)`.
    pub n_eff: f64,
    /// Standard error of the mean.
    pub error: f64,
    /// Whether the window closed before reaching half the series with at least
    /// [`MIN_SETTLED_N_EFF`] independent samples. When not, `tau` is likely too small: the
    /// series is too short for its own correlations.
    pub settled: bool,
}

/// The mean of `x` with its correlation-aware error; `None` for fewer than two samples.
///
/// The error is `sqrt(variance / (n_eff - 1))`, which for independent samples is the usual
/// `s / sqrt(n)` with `s` the sample standard deviation (the `- 1` undoes the bias of measuring
/// the variance about the sample's own mean). With `n_eff < 2` there is no honest error; the
/// sample spread is returned and `settled` is false.
pub fn analyse(x: &[f64]) -> Option<Correlated> {
    let n = x.len();
    if n < 2 {
        return None;
    }
    let mean = x.iter().sum::<f64>() / n as f64;
    let d: Vec<f64> = x.iter().map(|v| v - mean).collect();
    let autocov = |k: usize| d[..n - k].iter().zip(&d[k..]).map(|(a, b)| a * b).sum::<f64>() / n as f64;
    let variance = autocov(0);
    if variance <= 0.0 {
        return Some(Correlated { mean, variance: 0.0, tau: 0.5, n_eff: n as f64, error: 0.0, settled: true });
    }
    let mut tau = 0.5;
    let mut settled = false;
    for m in 1..=n / 2 {
        tau += autocov(m) / variance;
        if m as f64 >= WINDOW_FACTOR * tau {
            settled = true;
            break;
        }
    }
    let tau = tau.max(0.5);
    let n_eff = n as f64 / (2.0 * tau);
    if n_eff < 2.0 {
        return Some(Correlated { mean, variance, tau, n_eff, error: variance.sqrt(), settled: false });
    }
    let settled = settled && n_eff >= MIN_SETTLED_N_EFF;
    Some(Correlated { mean, variance, tau, n_eff, error: (variance / (n_eff - 1.0)).sqrt(), settled })
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};

    /// AR(1) `x' = phi x + noise`: `tau = (1 + phi) / (2 (1 - phi))`.
    fn ar1(phi: f64, n: usize, seed: u64) -> Vec<f64> {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
        let mut x = 0.0;
        (0..n)
            .map(|_| {
                x = phi * x + rng.gen_range(-1.0..1.0);
                x
            })
            .collect()
    }

    /// The slow twin: every autocovariance to half the series, and Sokal's window found by
    /// scanning them all.
    fn reference_tau(x: &[f64]) -> f64 {
        let n = x.len();
        let m = x.iter().sum::<f64>() / n as f64;
        let c: Vec<f64> =
            (0..=n / 2).map(|k| (0..n - k).map(|i| (x[i] - m) * (x[i + k] - m)).sum::<f64>() / n as f64).collect();
        let mut tau = 0.5;
        for (k, ck) in c.iter().enumerate().skip(1) {
            tau += ck / c[0];
            if k as f64 >= WINDOW_FACTOR * tau {
                break;
            }
        }
        tau
    }

    #[test]
    fn tau_of_ar1_series_is_the_known_one() {
        for (phi, seed) in [(0.0, 1), (0.5, 2), (0.9, 3), (0.98, 4)] {
            let x = ar1(phi, 200_000, seed);
            let a = analyse(&x).unwrap();
            let expect = (1.0 + phi) / (2.0 * (1.0 - phi));
            eprintln!("measured: AR(1) phi {phi}: tau {:.3} (exact {expect:.3})", a.tau);
            assert!((a.tau - expect).abs() < 0.1 * expect + 0.02, "phi {phi}: tau {} vs {expect}", a.tau);
            assert!(a.settled);
            assert!((a.tau - reference_tau(&x[..20_000]).max(0.5)).abs() < 0.5 * expect || phi > 0.9);
        }
    }

    #[test]
    fn matches_the_slow_twin() {
        for (phi, seed) in [(0.3, 7), (0.8, 8)] {
            let x = ar1(phi, 5000, seed);
            assert!((analyse(&x).unwrap().tau - reference_tau(&x).max(0.5)).abs() < 1e-12);
        }
    }

    /// The stated error covers the spread of the means of independent series (coverage on AR(1)).
    #[test]
    fn error_matches_the_spread_of_independent_means() {
        for phi in [0.0, 0.9] {
            let runs: Vec<Correlated> = (0..400).map(|s| analyse(&ar1(phi, 4000, 100 + s)).unwrap()).collect();
            let n = runs.len() as f64;
            let mean = runs.iter().map(|r| r.mean).sum::<f64>() / n;
            let spread = (runs.iter().map(|r| (r.mean - mean).powi(2)).sum::<f64>() / (n - 1.0)).sqrt();
            let stated = runs.iter().map(|r| r.error).sum::<f64>() / n;
            eprintln!("measured: AR(1) phi {phi}: spread / mean stated error = {:.3}", spread / stated);
            assert!((0.85..1.18).contains(&(spread / stated)), "phi {phi}: {spread} vs {stated}");
        }
    }

    #[test]
    fn a_series_shorter_than_its_correlations_says_so() {
        let a = analyse(&ar1(0.999, 500, 9)).unwrap();
        assert!(!a.settled);
    }

    #[test]
    fn degenerate_series() {
        assert_eq!(analyse(&[1.0]), None);
        let c = analyse(&[2.0; 10]).unwrap();
        assert_eq!((c.mean, c.error, c.settled), (2.0, 0.0, true));
    }
}
