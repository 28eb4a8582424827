//! What the place a search stopped adds to the spread of its means.
//!
//! A search doubles its run until its checks pass, and averages the second half of the run it
//! stopped at. Its checks compare noisy statistics (what is left of a transient, a drift, an
//! error) against thresholds, so a point of the same parameters but another seed may stop one
//! doubling later, and a lattice that ages averages an older window there, lower by about the
//! change the ageing law predicts ([`ageing`]). Over seeds the means are then a mixture of two
//! windows: with a chance `p` of the other stop and a change `D` between the windows, the
//! mixture adds `p (1 - p) D^2` to the variance of a mean, beyond the statistical error of
//! either window (solver 0.12.0, alpha = 0.2, gd = 0.3, L = 64: 9 of 110 seeds doubled, 0.2 %
//! lower, and the seeds spread 1.44x their statistical errors, 0.92x between those of one
//! window; docs/ACCURACY.md §4).
//!
//! A point estimates both from its own last check. Each check that passed would have failed
//! with the chance that its statistic, shifted by its own noise, crosses the threshold
//! ([`fails`]); the point stops elsewhere when any fails ([`any`]). The change is the ageing
//! prediction from the drift across the averaged part, whose square is taken less the square
//! of the drift's error (a noisy prediction squared overstates the change it predicts:
//! [`mixture_error`]).
//!
//! Measured (solver 0.13.0, the same point, three batches of 120, 110 and 55 seeds): the chances
//! sum to 14.0 for 12 points that doubled, and the seeds spread 0.86x the stated errors of sigma
//! (1.28x without the mixture), 1.00x those of e1 (1.17x). The mixture errs on the side of caution
//! at points near a threshold, whose own drift is large partly by the noise that put them there.
//!
//! [`ageing`]: super::ageing

/// The standard normal distribution function, to about 1e-7 (Abramowitz and Stegun 7.1.26).
pub fn normal_cdf(z: f64) -> f64 {
    let x = z.abs() / std::f64::consts::SQRT_2;
    let t = 1.0 / (1.0 + 0.327_591_1 * x);
    let poly =
        t * (0.254_829_592 + t * (-0.284_496_736 + t * (1.421_413_741 + t * (-1.453_152_027 + t * 1.061_405_429))));
    let erfc = poly * (-x * x).exp();
    if z >= 0.0 {
        1.0 - 0.5 * erfc
    } else {
        0.5 * erfc
    }
}

/// The chance that a check which passes while `statistic <= threshold` fails for another
/// sample of it, when the statistic measured is `statistic` with a normal noise of `noise`.
/// Zero without noise below the threshold.
pub fn fails(statistic: f64, threshold: f64, noise: f64) -> f64 {
    if noise.is_nan() || noise <= 0.0 {
        return if statistic > threshold { 1.0 } else { 0.0 };
    }
    normal_cdf((statistic - threshold) / noise)
}

/// The chance that at least one of independent checks, failing with chances `chances`, fails.
pub fn any(chances: impl IntoIterator<Item = f64>) -> f64 {
    1.0 - chances.into_iter().map(|p| 1.0 - p.clamp(0.0, 1.0)).product::<f64>()
}

/// The error a mixture of two windows adds to a mean, with a chance `chance` of the other
/// window and a predicted change `change` between them, known to `change_error`:
/// `sqrt(p (1 - p) max(D^2 - dD^2, 0))`.
pub fn mixture_error(chance: f64, change: f64, change_error: f64) -> f64 {
    let p = chance.clamp(0.0, 1.0);
    (p * (1.0 - p) * (change * change - change_error * change_error).max(0.0)).sqrt()
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    #[test]
    fn the_normal_distribution_function_has_its_known_values() {
        for (z, want) in
            [(0.0, 0.5), (1.0, 0.841_344_75), (-1.0, 0.158_655_25), (2.5, 0.993_790_33), (-3.0, 0.001_349_9)]
        {
            assert!((normal_cdf(z) - want).abs() < 2e-7, "{z}: {}", normal_cdf(z));
        }
        assert_eq!(normal_cdf(f64::INFINITY), 1.0);
        assert_eq!(normal_cdf(f64::NEG_INFINITY), 0.0);
    }

    #[test]
    fn a_check_far_from_its_threshold_does_not_fail() {
        assert!(fails(0.0, 5.0, 1.0) < 1e-6);
        assert!((fails(4.0, 4.0, 1.0) - 0.5).abs() < 1e-8);
        assert_eq!((fails(1.0, 2.0, 0.0), fails(3.0, 2.0, 0.0)), (0.0, 1.0));
        assert!((any([0.5, 0.5]) - 0.75).abs() < 1e-15);
        assert_eq!(any([]), 0.0);
    }

    /// Seeds whose check statistic is normal about `mu` with noise `s` stop at the first window
    /// below a threshold and at the second, lower by `d`, above it. The mixture error the points
    /// state, averaged over the seeds, accounts for the spread the mixture adds.
    #[test]
    fn the_stated_mixture_covers_the_spread_of_two_windows() {
        let mut rng = ChaCha8Rng::seed_from_u64(17);
        let normal = |rng: &mut ChaCha8Rng| {
            let (u, v): (f64, f64) = (rng.gen(), rng.gen());
            (-2.0 * (1.0 - u).ln()).sqrt() * (std::f64::consts::TAU * v).cos()
        };
        let (mu, s, threshold, d) = (0.0, 1.0, 1.5, 4.0);
        let n = 200_000;
        let (mut sum, mut sum2, mut stated) = (0.0, 0.0, 0.0);
        for _ in 0..n {
            let x = mu + s * normal(&mut rng);
            let value = if x > threshold { -d } else { 0.0 };
            sum += value;
            sum2 += value * value;
            // A point sees its own statistic and a noisy prediction of the change.
            let predicted = d + 0.5 * normal(&mut rng);
            let p = if x > threshold { 1.0 - fails(x, threshold, s) } else { fails(x, threshold, s) };
            stated += mixture_error(p, predicted, 0.5).powi(2);
        }
        let spread2 = sum2 / n as f64 - (sum / n as f64).powi(2);
        let ratio = (spread2 / (stated / n as f64)).sqrt();
        // The estimate of p from one noisy statistic overstates it somewhat (its own noise
        // adds to the statistic's): honest within the 0.8-1.25 of an error bar's check.
        assert!((0.8..1.0).contains(&ratio), "spread over stated {ratio}");
    }
}
