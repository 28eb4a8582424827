//! The errors a goal's fit weighs its points by: each point's stated error, smoothed over the
//! group and calibrated against the seeds' scatter.
//!
//! A point's stated error is itself an estimate, from its own run's time series. On the draft
//! lattice (L = 16, alpha = 0) its logarithm scatters by 0.8-1.2 between seeds of one rate and
//! window, about 45 % in the error (docs/ADAPTIVE.md, "Honesty"). A fit weighted by those
//! errors leans on the points whose error came out small, and a goal that stops as soon as the
//! fit's stated error is within its bound stops on the draws where it came out small: the
//! answers of repeated goal sweeps spread 1.5 times their stated errors (10 repeats), and the
//! planner's synthetic flow curve with errors that noisy showed the same 1.5 over 300 repeats
//! (`tests::the_stated_error_is_honest_when_point_errors_are_noisy`).
//!
//! What the noise does not change is what a run's error depends on: the variance of a time
//! average falls as 1 / (the strain averaged, over all replicas), `e^2 = kappa(gd) / W`. So:
//!
//! 1. `kappa(gd) = K gd^b`: `b` is the least-squares slope of `ln(e^2 W)` on `ln gd` over the
//!    group's points (0 with one rate), `K` the mean of `e^2 W / gd^b` (the mean, not that of
//!    the logarithms, which lies below it: the variance is what must come out unbiased);
//! 2. each point's error is `sqrt(kappa(gd) / W)`;
//! 3. times `s`, from how the points scatter in those errors: `chi2` of the seeds at each rate
//!    about their mean (points less rates degrees of freedom) and of the rates' means about the
//!    group's Herschel-Bulkley fit (rates less 3; this part at most its degrees of freedom: a
//!    scatter beyond the errors there is misfit, not noise), pooled, shrunk towards 1 by a prior of
//!    [`PRIOR_DOF`] degrees of freedom: `s^2 = (chi2 + PRIOR_DOF) / (dof + PRIOR_DOF)`. The
//!    stated errors of lattice points lean cautious (ACCURACY.md: the seeds of one setting
//!    spread 0.7-0.9 times them), and the honesty a goal is held to is the spread of its
//!    answers over seeds; with few points the stated errors stand. The core's fit then scales
//!    its covariance by `max(chi2/dof, 1)` as for any fit, which a misfit the prior held back
//!    still raises.
//!
//! Points without an averaged window (none in the group may lack one), or fewer than
//! [`MIN_POINTS`] of them, keep their stated errors; so do points that draw no random numbers
//! (the planner does not call this for them: their scatter about the fit is misfit, not noise).

use yieldsweep_core::analysis::fit;

use super::{fit_data, Observation};

/// Points needed before errors are smoothed: the initial design's.
pub const MIN_POINTS: usize = 4;

/// Degrees of freedom of the prior that the stated errors are right, against which the seeds'
/// scatter calibrates them (a scatter over 10 degrees of freedom is itself uncertain by 45 %).
pub const PRIOR_DOF: f64 = 10.0;

/// `observations` with their errors smoothed and calibrated (the module's doc).
pub fn calibrated(observations: &[Observation]) -> Vec<Observation> {
    let windows: Option<Vec<f64>> = observations.iter().map(|o| o.window.filter(|w| *w > 0.0)).collect();
    let Some(windows) = windows else { return observations.to_vec() };
    if observations.len() < MIN_POINTS {
        return observations.to_vec();
    }
    let xs: Vec<f64> = observations.iter().map(|o| o.x.ln()).collect();
    let ys: Vec<f64> = observations.iter().zip(&windows).map(|(o, w)| (o.err * o.err * w).ln()).collect();
    let n = xs.len() as f64;
    let (mx, my) = (xs.iter().sum::<f64>() / n, ys.iter().sum::<f64>() / n);
    let sxx: f64 = xs.iter().map(|x| (x - mx).powi(2)).sum();
    let b = if sxx > 1e-12 { xs.iter().zip(&ys).map(|(x, y)| (x - mx) * (y - my)).sum::<f64>() / sxx } else { 0.0 };
    let k = observations.iter().zip(&windows).map(|(o, w)| o.err * o.err * w / o.x.powf(b)).sum::<f64>() / n;
    let mut smooth: Vec<Observation> = observations
        .iter()
        .zip(&windows)
        .map(|(o, w)| Observation { err: (k * o.x.powf(b) / w).sqrt(), ..*o })
        .collect();
    let (chi2, dof) = scatter(&smooth);
    let scale = ((chi2 + PRIOR_DOF) / (dof + PRIOR_DOF)).sqrt();
    for o in &mut smooth {
        o.err *= scale;
    }
    smooth
}

/// The chi-square of the points in their errors, and its degrees of freedom: of the seeds at
/// each rate about their mean (points less rates), and of the rates' means about the group's
/// Herschel-Bulkley fit (rates less 3, once there are four), this part at most its degrees of
/// freedom. Seeds that scatter beyond their errors are noise, which more seeds average away;
/// rates that scatter beyond them about the fit are the form's misfit, which no seed removes
/// and the fit's own `max(chi2/dof, 1)` and the planner's misfit term already take. Counted as
/// noise, the misfit of draft points at L = 64, alpha = 0.4 (the grids' chi2/dof up to 31) sent
/// the goal to 281 rounds and 654 points, 1.9 times the cheapest uniform grid, its error
/// falling as if the misfit averaged away.
fn scatter(observations: &[Observation]) -> (f64, f64) {
    let data = fit_data(observations);
    let (mut chi2, mut dof) = (0.0, 0.0);
    for d in &data {
        let here: Vec<&Observation> = observations.iter().filter(|o| o.x == d.x).collect();
        chi2 += here.iter().map(|o| ((o.y - d.y) / o.err).powi(2)).sum::<f64>();
        dof += (here.len() - 1) as f64;
    }
    if let Some(hb) = fit::herschel_bulkley(&data) {
        let rates = (data.len() - 3) as f64;
        chi2 += (hb.chi2_dof * rates).min(rates);
        dof += rates;
    }
    (chi2, dof)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn point(gd: f64, sigma: f64, err: f64, window: Option<f64>) -> Observation {
        Observation { x: gd, y: sigma, err, seconds: 1.0, target: None, at_budget: false, window }
    }

    #[test]
    fn errors_follow_the_window_and_their_mean_variance_is_kept() {
        // Two rates, errors whose e^2 W scatter about 1e-3 (b = 0): every point then states
        // sqrt(mean(e^2 W) / W), and sigma alike at a rate gives no scatter to calibrate by.
        let obs = [
            point(0.1, 4.0, (2e-3f64 / 10.0).sqrt(), Some(10.0)),
            point(0.1, 4.0, (0.5e-3f64 / 10.0).sqrt(), Some(10.0)),
            point(1.0, 4.5, (1.5e-3f64 / 20.0).sqrt(), Some(20.0)),
            point(1.0, 4.5, (0.5e-3f64 / 40.0).sqrt(), Some(40.0)),
        ];
        let out = calibrated(&obs);
        let k: f64 = obs.iter().map(|o| o.err * o.err * o.window.unwrap()).sum::<f64>() / 4.0;
        // No scatter at either rate: s^2 = PRIOR_DOF / (2 + PRIOR_DOF).
        let s2 = PRIOR_DOF / (2.0 + PRIOR_DOF);
        for o in &out {
            let expect = (k / o.window.unwrap() * s2).sqrt();
            // b is fitted on the logarithms: near 0 here, not exactly.
            assert!((o.err / expect - 1.0).abs() < 0.05, "{o:?}: {expect}");
        }
        assert_eq!(out[0].err, out[1].err);
        assert!((out[2].err / out[3].err - 2f64.sqrt()).abs() < 1e-9);
    }

    #[test]
    fn a_scatter_of_seeds_twice_the_errors_doubles_them_once_it_outweighs_the_prior() {
        // 40 seeds at one rate alternating 4 +- 0.02 with stated errors 0.01: chi2 = 160 over 39.
        let obs: Vec<Observation> =
            (0..40).map(|i| point(0.3, 4.0 + if i % 2 == 0 { 0.02 } else { -0.02 }, 0.01, Some(10.0))).collect();
        let out = calibrated(&obs);
        let expect = 0.01 * ((40.0 * 4.0 + PRIOR_DOF) / (39.0 + PRIOR_DOF)).sqrt();
        assert!(out.iter().all(|o| (o.err - expect).abs() < 1e-12), "{:?} {expect}", out[0]);
    }

    /// Rates far off the fit (a misfit of 10 errors) scale no error up: more seeds would not
    /// remove a misfit, and the fit's own chi2/dof takes it.
    #[test]
    fn a_misfit_about_the_fit_scales_no_error_up() {
        let obs: Vec<Observation> = [0.05, 0.1, 0.2, 0.4, 0.7, 1.0]
            .iter()
            .enumerate()
            .map(|(i, &gd)| {
                let off = if i % 2 == 0 { 0.1 } else { -0.1 };
                point(gd, 3.6 + gd.powf(0.45) + off, 0.01, Some(10.0))
            })
            .collect();
        let out = calibrated(&obs);
        assert!(out.iter().all(|o| (o.err - 0.01).abs() < 1e-9), "{:?}", out[0]);
    }

    #[test]
    fn without_windows_or_with_few_points_the_stated_errors_stand() {
        let obs = [point(0.1, 4.0, 0.01, None), point(0.2, 4.1, 0.02, Some(10.0)), point(0.3, 4.2, 0.03, Some(10.0))];
        assert_eq!(calibrated(&obs), obs.to_vec());
        assert_eq!(calibrated(&obs[1..]), obs[1..].to_vec());
    }
}
