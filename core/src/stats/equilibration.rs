//! Where a series' initial transient ends, detected from the series itself.
//!
//! The rule is the marginal standard error rule (White 1997) in the form Clark et al. (2024)
//! recommend: the start `t0` that minimises the squared standard error of the mean of
//! `x[t0..]`, with that error measured with the series' autocorrelation ([`autocorr`]). Cutting
//! off a transient lowers the spread faster than the shorter series raises the error; past the
//! transient the error only grows. The series is first averaged into at most
//! [`DETECTION_BATCHES`] batches: a drift is visible against the noise of a batch mean, and lost
//! in the noise of a single sample.
//!
//! As in MSER, a start in the second half of the series means the run is too short to have
//! equilibrated ([`Detection::equilibrated`]): the steady part must be at least as long as the
//! transient it follows.
//!
//! [`autocorr`]: super::autocorr

use super::autocorr;

/// Batches the detection averages a series into.
pub const DETECTION_BATCHES: usize = 128;
/// Last candidate start, as a fraction of the series (the error of a shorter tail is too noisy
/// to compare).
pub const LAST_CANDIDATE: f64 = 0.75;

/// A detected start of the steady state.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Detection {
    /// Index of the first sample of the steady part.
    pub start: usize,
    /// Samples in the series.
    pub len: usize,
    /// Standard error of the mean of the steady part, at the batch resolution.
    pub error: f64,
}

impl Detection {
    /// Whether the steady part is at least half the series.
    pub fn equilibrated(&self) -> bool {
        2 * self.start <= self.len
    }
}

/// The start of the steady state of `x`; `None` for a series too short to analyse (fewer than
/// 8 samples).
pub fn detect(x: &[f64]) -> Option<Detection> {
    let n = x.len();
    if n < 8 {
        return None;
    }
    // Batches end at the last sample: the newest samples matter most to the decision.
    let k = n.div_ceil(DETECTION_BATCHES);
    let m = n / k;
    let offset = n - m * k;
    let batches: Vec<f64> = x[offset..].chunks_exact(k).map(|c| c.iter().sum::<f64>() / k as f64).collect();
    let last = ((LAST_CANDIDATE * m as f64) as usize).min(m - 2);
    let mut best = (0, f64::INFINITY);
    for t in 0..=last {
        let se = autocorr::analyse(&batches[t..]).map_or(f64::INFINITY, |c| c.error);
        if se < best.1 {
            best = (t, se);
        }
    }
    let start = if best.0 == 0 { 0 } else { offset + best.0 * k };
    Some(Detection { start, len: n, error: best.1 })
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};

    /// AR(1) noise of correlation `phi` (unit innovations) on a deterministic `shape`.
    fn series(n: usize, phi: f64, seed: u64, shape: impl Fn(usize) -> f64) -> Vec<f64> {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
        let mut x = 0.0;
        (0..n)
            .map(|i| {
                x = phi * x + rng.gen_range(-1.0..1.0);
                shape(i) + x
            })
            .collect()
    }

    /// Over seeds, the detected start of an exponential relaxation lies after the relaxation has
    /// fallen below the noise of the steady mean, and well before the end of the series.
    #[test]
    fn finds_an_exponential_transient() {
        let (n, tau) = (20_000, 1000.0);
        let mut starts = Vec::new();
        for seed in 0..20 {
            let x = series(n, 0.9, seed, |i| 5.0 * (-(i as f64) / tau).exp());
            let d = detect(&x).unwrap();
            assert!(d.equilibrated(), "seed {seed}: {d:?}");
            starts.push(d.start);
            // What is left of the transient after the start biases the mean by less than its error.
            let bias = 5.0 * tau * (-(d.start as f64) / tau).exp() / (n - d.start) as f64;
            assert!(bias < 1.5 * d.error, "seed {seed}: start {} leaves a bias {bias} vs error {}", d.start, d.error);
        }
        starts.sort_unstable();
        eprintln!("measured: exponential transient (tau 1000 of 20000): starts {starts:?}");
        assert!(starts[10] > 2000 && starts[10] < 8000, "median start {}", starts[10]);
    }

    #[test]
    fn finds_the_end_of_a_linear_ramp() {
        // A ramp over the first 4000 samples, then flat.
        let mut starts = Vec::new();
        for seed in 0..20 {
            let x = series(16_000, 0.5, 50 + seed, |i| 3.0 * (1.0 - i as f64 / 4000.0).max(0.0));
            let d = detect(&x).unwrap();
            assert!(d.equilibrated());
            starts.push(d.start);
        }
        starts.sort_unstable();
        eprintln!("measured: linear ramp ending at 4000 of 16000: starts {starts:?}");
        assert!(starts[0] >= 3000 && starts[19] <= 6500, "{starts:?}");
    }

    #[test]
    fn a_stationary_series_starts_early() {
        let mut late = 0;
        for seed in 0..40 {
            let d = detect(&series(8000, 0.9, 200 + seed, |_| 0.0)).unwrap();
            assert!(d.equilibrated(), "seed {seed}: {d:?}");
            late += usize::from(d.start > 2000);
        }
        eprintln!("measured: stationary AR(1): {late} of 40 starts past a quarter of the series");
        assert!(late <= 6);
    }

    #[test]
    fn a_drift_that_lasts_the_whole_run_is_not_equilibrated() {
        // The run is half the relaxation time long: still relaxing at its end.
        for seed in 0..10 {
            let x = series(10_000, 0.5, 300 + seed, |i| 10.0 * (-(i as f64) / 20_000.0).exp());
            assert!(!detect(&x).unwrap().equilibrated(), "seed {seed}");
        }
    }

    #[test]
    fn constant_and_short_series() {
        assert_eq!(detect(&[1.0; 5]), None);
        let d = detect(&[1.0; 100]).unwrap();
        assert_eq!((d.start, d.error), (0, 0.0));
    }
}
