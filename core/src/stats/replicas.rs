//! The mean of independent replicas of a run and its error.
//!
//! Each replica's own error ([`autocorr`]) sees only the correlations its series is long enough
//! to show. The lattice has slow modes (metastable band arrangements, a slow ageing of the
//! stored energy) whose correlation strains are tens of units, longer than any affordable
//! window, so a single run's error undercounts: by 1.4-1.6x at L = 64 over windows of 10-40
//! (docs/ACCURACY.md). Replicas started from independent seeds are independent, slow modes and
//! all, so the spread of their means measures the whole error. With few replicas that spread is
//! itself noisy; the error stated is the larger of the two estimates, which keeps the
//! correlation-aware error of each replica as a floor. The spread's standard deviation is
//! divided by `c4(R)`, which makes it unbiased for normal means (a sample standard deviation of
//! `R` values is `c4(R) = 0.80, 0.92, 0.97` of the true one on average for `R = 2, 4, 8`).
//!
//! [`autocorr`]: super::autocorr

use super::autocorr::Correlated;

/// A mean over replicas.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Combined {
    pub mean: f64,
    /// The error stated: the larger of `within` and `between`.
    pub error: f64,
    /// From the replicas' own errors, `sqrt(sum e_r^2) / R`.
    pub within: f64,
    /// From the spread of the replicas' means, `s / (c4(R) sqrt(R))` (`None` for one replica).
    pub between: Option<f64>,
    /// Independent samples the stated error is worth in all replicas together: `var / error^2 + R`
    /// for a mean sample variance `var` (for one replica, its own `n / (2 tau)`; see
    /// [`autocorr::analyse`] for the `+ R`).
    ///
    /// [`autocorr::analyse`]: super::autocorr::analyse
    pub n_eff: f64,
    /// Integrated autocorrelation time the stated error implies, in samples of one replica:
    /// `R n / (2 n_eff)` for `R` replicas of `n` samples.
    pub tau: f64,
    /// Whether every replica's autocorrelation window closed.
    pub settled: bool,
}

/// The mean of the sample standard deviation of `n >= 2` normal values, in units of their
/// standard deviation: `sqrt(2 / (n - 1)) Γ(n/2) / Γ((n-1)/2)`.
pub fn c4(n: usize) -> f64 {
    assert!(n >= 2, "a spread needs two values");
    // g(k) = Γ(k/2) / Γ((k-1)/2): g(2) = 1/sqrt(pi), g(k+1) g(k) = (k-1)/2.
    let mut g = 1.0 / std::f64::consts::PI.sqrt();
    for k in 2..n {
        g = (k as f64 - 1.0) / (2.0 * g);
    }
    (2.0 / (n as f64 - 1.0)).sqrt() * g
}

/// The error of the mean of `R` independent values from their spread, `s / (c4(R) sqrt(R))`
/// (`None` for one value).
pub fn spread_error(values: &[f64]) -> Option<f64> {
    let r = values.len();
    (r > 1).then(|| {
        let rf = r as f64;
        let mean = values.iter().sum::<f64>() / rf;
        let s2 = values.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (rf - 1.0);
        (s2 / rf).sqrt() / c4(r)
    })
}

/// Combines the analyses of `R >= 1` replicas of `n` samples each.
pub fn combine(replicas: &[Correlated], n: usize) -> Option<Combined> {
    let r = replicas.len();
    if r == 0 {
        return None;
    }
    let rf = r as f64;
    let mean = replicas.iter().map(|c| c.mean).sum::<f64>() / rf;
    let within = replicas.iter().map(|c| c.error * c.error).sum::<f64>().sqrt() / rf;
    let between = spread_error(&replicas.iter().map(|c| c.mean).collect::<Vec<_>>());
    let error = within.max(between.unwrap_or(0.0));
    let variance = replicas.iter().map(|c| c.variance).sum::<f64>() / rf;
    let n_eff = if error > 0.0 { variance / (error * error) + rf } else { rf * n as f64 };
    let tau = (rf * n as f64 / (2.0 * n_eff)).max(0.5);
    Some(Combined { mean, error, within, between, n_eff, tau, settled: replicas.iter().all(|c| c.settled) })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::stats::autocorr::analyse;
    use rand::{Rng, SeedableRng};

    /// A series with a fast AR(1) part and a slow AR(1) part of small amplitude and a correlation
    /// time longer than the series: what the lattice's stress looks like.
    fn two_timescales(n: usize, seed: u64) -> Vec<f64> {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
        let (mut fast, mut slow) = (0.0, rng.gen_range(-1.0..1.0) * 0.3);
        (0..n)
            .map(|_| {
                fast = 0.7 * fast + rng.gen_range(-1.0..1.0);
                slow = 0.9995 * slow + 0.3 * 0.0316 * rng.gen_range(-1.0..1.0);
                fast + slow
            })
            .collect()
    }

    #[test]
    fn replicas_cover_what_one_run_cannot_see() {
        let (n, r) = (2000, 4);
        let points: Vec<(Combined, f64)> = (0..300)
            .map(|p| {
                let reps: Vec<Correlated> = (0..r).map(|k| analyse(&two_timescales(n, p * 10 + k)).unwrap()).collect();
                let within = reps[0].error;
                (combine(&reps, n).unwrap(), within)
            })
            .collect();
        let np = points.len() as f64;
        let mean = points.iter().map(|p| p.0.mean).sum::<f64>() / np;
        let spread = (points.iter().map(|p| (p.0.mean - mean).powi(2)).sum::<f64>() / (np - 1.0)).sqrt();
        let stated = points.iter().map(|p| p.0.error).sum::<f64>() / np;
        let within = points.iter().map(|p| p.0.within).sum::<f64>() / np;
        eprintln!(
            "measured: two timescales, 4 replicas: spread / stated {:.2}, spread / within-only {:.2}",
            spread / stated,
            spread / within
        );
        assert!((0.8..1.25).contains(&(spread / stated)), "{spread} vs {stated}");
        assert!(spread / within > 1.3, "the slow part should hide from one run: {spread} vs {within}");
    }

    #[test]
    fn c4_is_the_mean_sample_spread() {
        // Tabulated values (e.g. ASTM E2587): c4(2) = 0.7979, c4(4) = 0.9213, c4(10) = 0.9727.
        for (n, want) in [(2, 0.797_885), (3, 0.886_227), (4, 0.921_318), (10, 0.972_659)] {
            assert!((c4(n) - want).abs() < 1e-6, "c4({n}) = {}", c4(n));
        }
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(4);
        let trials = 20_000;
        let mean_s = (0..trials)
            .map(|_| {
                let x: Vec<f64> = (0..4).map(|_| normal(&mut rng)).collect();
                let m = x.iter().sum::<f64>() / 4.0;
                (x.iter().map(|v| (v - m).powi(2)).sum::<f64>() / 3.0).sqrt()
            })
            .sum::<f64>()
            / trials as f64;
        assert!((mean_s - c4(4)).abs() < 0.01, "{mean_s}");
    }

    fn normal(rng: &mut impl Rng) -> f64 {
        let (u, v): (f64, f64) = (rng.gen_range(f64::EPSILON..1.0), rng.gen());
        (-2.0 * u.ln()).sqrt() * (std::f64::consts::TAU * v).cos()
    }

    #[test]
    fn one_replica_is_its_own_analysis() {
        let c = analyse(&two_timescales(1000, 1)).unwrap();
        let k = combine(&[c], 1000).unwrap();
        assert_eq!((k.mean, k.error, k.between), (c.mean, c.error, None));
        assert!((k.tau - c.tau).abs() < 1e-9 * c.tau && (k.n_eff - c.n_eff).abs() < 1e-9 * c.n_eff);
    }
}
