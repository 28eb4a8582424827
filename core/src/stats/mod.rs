//! Statistics of a run's time series: block means in bounded memory ([`track`]), the error of a
//! correlated mean ([`autocorr`]), where the initial transient ends ([`equilibration`]), and the
//! mean over independent replicas ([`replicas`]); and the block-averaged means of fixed windows
//! the scenes still use ([`BlockAverager`]).

pub mod autocorr;
pub mod equilibration;
pub mod replicas;
pub mod track;

/// Bins kept by a [`BlockAverager`].
pub const MAX_BINS: usize = 4096;
/// Fewest blocks a blocking level may have to count.
pub const MIN_BLOCKS: usize = 16;

/// A mean and its standard error (`None` when there were too few samples to estimate one).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Estimate {
    pub mean: f64,
    pub error: Option<f64>,
}

/// Running mean over a known number of samples, binned for blocking analysis.
#[derive(Debug, Clone)]
pub struct BlockAverager {
    bin_size: u64,
    in_bin: u64,
    bin_sum: f64,
    bins: Vec<f64>,
    total: f64,
    count: u64,
}

impl BlockAverager {
    /// An averager for about `expected` samples.
    pub fn new(expected: u64) -> Self {
        let bin_size = expected.div_ceil(MAX_BINS as u64).max(1);
        Self { bin_size, in_bin: 0, bin_sum: 0.0, bins: Vec::with_capacity(MAX_BINS), total: 0.0, count: 0 }
    }

    #[inline]
    pub fn push(&mut self, x: f64) {
        self.total += x;
        self.count += 1;
        self.bin_sum += x;
        self.in_bin += 1;
        if self.in_bin == self.bin_size {
            self.bins.push(self.bin_sum / self.bin_size as f64);
            self.bin_sum = 0.0;
            self.in_bin = 0;
        }
    }

    pub fn count(&self) -> u64 {
        self.count
    }

    /// Mean of every sample, with the blocking error of the full bins.
    pub fn estimate(&self) -> Estimate {
        Estimate { mean: self.total / self.count.max(1) as f64, error: blocking_error(&self.bins) }
    }

    /// Estimates over the first and second halves of the full bins.
    pub fn halves(&self) -> (Estimate, Estimate) {
        let (a, b) = self.bins.split_at(self.bins.len() / 2);
        let est = |x: &[f64]| Estimate { mean: mean(x), error: blocking_error(x) };
        (est(a), est(b))
    }

    /// Whether the two halves agree within three combined standard errors (`None` if unknown).
    pub fn stationary(&self) -> Option<bool> {
        let (a, b) = self.halves();
        let (ea, eb) = (a.error?, b.error?);
        Some((a.mean - b.mean).abs() <= 3.0 * (ea * ea + eb * eb).sqrt())
    }
}

fn mean(x: &[f64]) -> f64 {
    x.iter().sum::<f64>() / x.len().max(1) as f64
}

/// Largest standard error of the mean over blocking levels with at least [`MIN_BLOCKS`] blocks;
/// `None` for fewer than [`MIN_BLOCKS`] samples.
pub fn blocking_error(samples: &[f64]) -> Option<f64> {
    blocking_error_with(samples, MIN_BLOCKS)
}

/// [`blocking_error`] for short series of expensive samples (e.g. one per strain window), whose
/// levels may go down to `min_blocks` blocks (at least 2).
pub fn blocking_error_with(samples: &[f64], min_blocks: usize) -> Option<f64> {
    let min_blocks = min_blocks.max(2);
    if samples.len() < min_blocks {
        return None;
    }
    let mut x = samples.to_vec();
    let mut worst = 0.0f64;
    while x.len() >= min_blocks {
        let n = x.len() as f64;
        let m = mean(&x);
        let var = x.iter().map(|v| (v - m) * (v - m)).sum::<f64>() / (n - 1.0);
        worst = worst.max((var / n).sqrt());
        x = x.chunks_exact(2).map(|p| 0.5 * (p[0] + p[1])).collect();
    }
    Some(worst)
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};

    #[test]
    fn white_noise_error_is_sigma_over_root_n() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(4);
        let n = 200_000;
        let mut avg = BlockAverager::new(n);
        for _ in 0..n {
            avg.push(rng.gen_range(-1.0..1.0));
        }
        let est = avg.estimate();
        let expect = (1.0f64 / 3.0).sqrt() / (n as f64).sqrt();
        let err = est.error.unwrap();
        assert!(err > 0.8 * expect && err < 1.6 * expect, "{err} vs {expect}");
        assert!(est.mean.abs() < 5.0 * expect);
        assert_eq!(avg.stationary(), Some(true));
    }

    #[test]
    fn correlated_series_gets_a_larger_error() {
        // AR(1) with correlation time ~100 samples: the naive error is ~14x too small.
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
        let n = 400_000;
        let mut avg = BlockAverager::new(n);
        let (mut x, mut naive) = (0.0f64, BlockAverager::new(n));
        for _ in 0..n {
            x = 0.99 * x + rng.gen_range(-1.0..1.0);
            avg.push(x);
            naive.push(rng.gen_range(-1.0..1.0) * 7.0);
        }
        let e = avg.estimate().error.unwrap();
        let white = naive.estimate().error.unwrap();
        assert!(e > 5.0 * white, "blocking error {e} vs white {white}");
    }

    #[test]
    fn a_drift_is_not_stationary() {
        let n = 100_000;
        let mut avg = BlockAverager::new(n);
        for i in 0..n {
            avg.push(i as f64 / n as f64 + 0.001 * ((i * 7919) % 13) as f64);
        }
        assert_eq!(avg.stationary(), Some(false));
    }

    #[test]
    fn too_few_samples_give_no_error() {
        let mut avg = BlockAverager::new(4);
        avg.push(1.0);
        assert_eq!(avg.estimate(), Estimate { mean: 1.0, error: None });
    }
}
