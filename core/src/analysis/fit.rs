//! Fits with uncertainties: weighted straight lines and the Herschel-Bulkley flow curve
//! `gd = A (sigma - sigma_c)^beta`.
//!
//! Every error is a marginal one, from the parameters' full covariance matrix `(J^T W J)^-1`
//! (`W` the points' weights `1 / err^2`, `J` the model's Jacobian at the optimum), scaled by the
//! reduced chi-square when it exceeds one (the scatter exceeds the error bars, so a fit never
//! claims more precision than its residuals allow) and by the reduced chi-square alone when the
//! points carry no errors. Derived numbers (`beta = 1 / n` and `A` here, `phi = asin(sin_phi)` in
//! `sweep`) get theirs by the delta method through that matrix, and the covariances themselves
//! are reported, since anyone carrying a fit further (a line's value at some `x`, `sigma_c`
//! beside `beta`) needs them.
//!
//! Why not the intercept's error of the line `sigma = sigma_c + c x` in `x = gd^n` at the best
//! `n`, as this module once reported: that is the error of `sigma_c` *given* `n`, a conditional
//! error (`c` re-fitted, `n` not), not the marginal one `sqrt((F^-1)_ss)` of the Fisher matrix
//! `F`. The two differ by `1 / sqrt(1 - rho^2)`, `rho` the correlation of `sigma_c` with `n`, and
//! on a flow curve that correlation is nearly total: `sigma_c` is an extrapolation to `gd = 0`,
//! and a power law of smaller `n` (larger `beta`) falls more steeply towards it and ends lower.
//! On the lattice's six rates (`gd = 0.003 .. 1`) `rho` is about 0.91, and fits of replicates
//! scatter 2.2 times wider than the fixed-`n` error says (the Monte-Carlo test below). At
//! alpha = 0, docs/PAPER.md's `sigma_c = 3.49 ± 0.0088` is `3.49 ± 0.022`, with
//! `beta = 2.19 ± 0.19` and `corr(sigma_c, beta) = -0.92`.

/// A data point `y(x)` with an optional standard error on `y`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Datum {
    pub x: f64,
    pub y: f64,
    pub err: Option<f64>,
}

/// `y = intercept + slope x`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Line {
    pub slope: f64,
    pub slope_err: f64,
    pub intercept: f64,
    pub intercept_err: f64,
    /// Covariance of slope and intercept, scaled like the errors: the line's value at `x` has
    /// variance `intercept_err^2 + 2 x slope_intercept_cov + x^2 slope_err^2`.
    pub slope_intercept_cov: f64,
    /// Reduced chi-square (1 when errors were unknown and estimated from the residuals).
    pub chi2_dof: f64,
}

impl Line {
    /// Correlation coefficient of slope and intercept (0 when either is exact).
    pub fn correlation(&self) -> f64 {
        correlation(self.slope_intercept_cov, self.slope_err, self.intercept_err)
    }
}

fn correlation(cov: f64, err_a: f64, err_b: f64) -> f64 {
    let denominator = err_a * err_b;
    if denominator > 0.0 {
        (cov / denominator).clamp(-1.0, 1.0)
    } else {
        0.0
    }
}

/// Whether every point has a usable error (positive and finite).
fn errors_known(data: &[Datum]) -> bool {
    data.iter().all(|d| d.err.is_some_and(|e| e > 0.0 && e.is_finite()))
}

/// Weights `1 / err^2`; unit weights if any error is missing or zero.
fn weights(data: &[Datum]) -> Vec<f64> {
    let known = errors_known(data);
    data.iter().map(|d| if known { 1.0 / d.err.unwrap().powi(2) } else { 1.0 }).collect()
}

/// What multiplies `(J^T W J)^-1`: with known errors `max(chi2/dof, 1)`, so that errors are
/// inflated only when the scatter exceeds the error bars; without them the residuals set the
/// scale, `chi2 / dof` (0 with no degree of freedom: nothing to estimate it from).
fn variance_scale(chi2_dof: f64, dof: usize, known: bool) -> f64 {
    if known {
        chi2_dof.max(1.0)
    } else if dof > 0 {
        chi2_dof
    } else {
        0.0
    }
}

/// Power law `y = c x^slope`: the line through `(ln x, ln y)` of the points with both positive
/// (unweighted); `None` with fewer than 2 distinct `x`.
pub fn power_law(points: &[[f64; 2]]) -> Option<Line> {
    let logs: Vec<Datum> = points
        .iter()
        .filter(|p| p[0] > 0.0 && p[1] > 0.0)
        .map(|p| Datum { x: p[0].ln(), y: p[1].ln(), err: None })
        .collect();
    line(&logs)
}

/// Weighted least-squares line; `None` with fewer than 2 distinct `x`.
pub fn line(data: &[Datum]) -> Option<Line> {
    let w = weights(data);
    let known = errors_known(data);
    let (sw, sx, sy): (f64, f64, f64) =
        data.iter().zip(&w).fold((0.0, 0.0, 0.0), |(a, b, c), (d, w)| (a + w, b + w * d.x, c + w * d.y));
    let (mx, my) = (sx / sw, sy / sw);
    let sxx: f64 = data.iter().zip(&w).map(|(d, w)| w * (d.x - mx).powi(2)).sum();
    if data.len() < 2 || sxx <= 0.0 {
        return None;
    }
    let sxy: f64 = data.iter().zip(&w).map(|(d, w)| w * (d.x - mx) * (d.y - my)).sum();
    let slope = sxy / sxx;
    let intercept = my - slope * mx;
    let chi2: f64 = data.iter().zip(&w).map(|(d, w)| w * (d.y - intercept - slope * d.x).powi(2)).sum();
    let dof = data.len().saturating_sub(2);
    let chi2_dof = if dof > 0 { chi2 / dof as f64 } else { 0.0 };
    let scale = variance_scale(chi2_dof, dof, known);
    // In the centred form `y = my + slope (x - mx)` the mean and the slope are uncorrelated, so
    // the intercept `my - slope mx` carries all the covariance, through `mx`.
    Some(Line {
        slope,
        slope_err: (scale / sxx).sqrt(),
        intercept,
        intercept_err: (scale * (1.0 / sw + mx * mx / sxx)).sqrt(),
        slope_intercept_cov: -scale * mx / sxx,
        chi2_dof: if known { chi2_dof } else { 1.0 },
    })
}

/// A Herschel-Bulkley fit `gd = A (sigma - sigma_c)^beta`, with marginal errors.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HerschelBulkley {
    pub sigma_c: f64,
    pub sigma_c_err: f64,
    pub beta: f64,
    pub beta_err: f64,
    pub a: f64,
    pub a_err: f64,
    /// Correlation coefficient of `sigma_c` and `beta`: about -0.9 on a lattice flow curve (see
    /// the module doc), so the two errors must not be read as independent.
    pub corr_sigma_c_beta: f64,
    pub chi2_dof: f64,
}

/// Best `sigma = sigma_c + c gd^n` for fixed `n`, as a line in `x = gd^n`, and its chi-square.
fn hb_at(points: &[Datum], n: f64) -> Option<(Line, f64)> {
    let data: Vec<Datum> = points.iter().map(|d| Datum { x: d.x.powf(n), ..*d }).collect();
    let l = line(&data)?;
    let w = weights(points);
    let chi2 = data.iter().zip(&w).map(|(d, w)| w * (d.y - l.intercept - l.slope * d.x).powi(2)).sum();
    Some((l, chi2))
}

/// The minimum of `f` over `[lo, hi]` (`0 < lo < hi`): the best of a log grid of 81 values, then
/// golden section within the neighbouring grid values: the grid finds the basin without a
/// starting guess, which a local search from a poor one could miss.
fn argmin_log(f: impl Fn(f64) -> f64, lo: f64, hi: f64) -> f64 {
    let ratio = (hi / lo).powf(1.0 / 80.0);
    let best = (0..=80)
        .map(|i| lo * ratio.powi(i))
        .map(|x| (f(x), x))
        .min_by(|a, b| a.0.total_cmp(&b.0))
        .map_or(lo, |(_, x)| x);
    let (mut a, mut b) = ((best / ratio).max(lo), (best * ratio).min(hi));
    let golden = 0.5 * (5f64.sqrt() - 1.0);
    for _ in 0..60 {
        let (l, r) = (b - golden * (b - a), a + golden * (b - a));
        if f(l) < f(r) {
            b = r;
        } else {
            a = l;
        }
    }
    0.5 * (a + b)
}

/// Inverse of a symmetric positive definite 3x3 matrix by cofactors; `None` if it is singular.
fn inverse_3x3(m: [[f64; 3]; 3]) -> Option<[[f64; 3]; 3]> {
    let cof = |i: usize, j: usize| {
        let (r0, r1) = ((i + 1) % 3, (i + 2) % 3);
        let (c0, c1) = ((j + 1) % 3, (j + 2) % 3);
        m[r0][c0] * m[r1][c1] - m[r0][c1] * m[r1][c0]
    };
    let det = m[0][0] * cof(0, 0) + m[0][1] * cof(0, 1) + m[0][2] * cof(0, 2);
    if !(det.is_finite() && det > 0.0) {
        return None;
    }
    // Cyclic cofactors carry their sign; the inverse is the transposed cofactor matrix over det.
    Some(std::array::from_fn(|i| std::array::from_fn(|j| cof(j, i) / det)))
}

/// Fits flow-curve points `(gd, sigma ± err)` (`x = gd > 0`, `y = sigma`); needs 4 points.
///
/// The model `sigma = sigma_c + c gd^n` (`n = 1 / beta`, `c = A^(-1/beta)`) is linear in
/// `(sigma_c, c)` for each `n`, so `n` is found by a global search over `[0.05, 2]`
/// (`argmin_log`) of the chi-square with `(sigma_c, c)` solved for. The covariance of
/// `(sigma_c, c, n)` is `(J^T W J)^-1` at that optimum (scaled as the module doc says), carried to
/// `(sigma_c, beta, A)` by the delta method.
pub fn herschel_bulkley(points: &[Datum]) -> Option<HerschelBulkley> {
    if points.len() < 4 || points.iter().any(|d| d.x.is_nan() || d.x <= 0.0 || !d.y.is_finite()) {
        return None;
    }
    let n = argmin_log(|n| hb_at(points, n).map_or(f64::INFINITY, |(_, c)| c), 0.05, 2.0);
    let (fit, chi2) = hb_at(points, n)?;
    let c = fit.slope;
    if c <= 0.0 {
        return None;
    }
    let dof = points.len() - 3;
    let chi2_dof = chi2 / dof as f64;
    let scale = variance_scale(chi2_dof, dof, errors_known(points));
    // J^T W J with the Jacobian row d sigma / d(sigma_c, c, n) = (1, gd^n, c gd^n ln gd).
    let mut fisher = [[0.0; 3]; 3];
    for (d, w) in points.iter().zip(weights(points)) {
        let x = d.x.powf(n);
        let j = [1.0, x, c * x * d.x.ln()];
        for (row, ja) in fisher.iter_mut().zip(j) {
            for (f, jb) in row.iter_mut().zip(j) {
                *f += w * ja * jb;
            }
        }
    }
    let cov = inverse_3x3(fisher)?;
    let beta = 1.0 / n;
    let a = c.powf(-beta);
    // Gradients in (sigma_c, c, n) of sigma_c, beta = 1/n and A = c^(-1/n) = exp(-ln c / n).
    let grads = [[1.0, 0.0, 0.0], [0.0, 0.0, -beta * beta], [0.0, -beta * a / c, a * c.ln() * beta * beta]];
    let covariance = |g: &[f64; 3], h: &[f64; 3]| {
        scale * (0..3).flat_map(|i| (0..3).map(move |j| (i, j))).map(|(i, j)| g[i] * cov[i][j] * h[j]).sum::<f64>()
    };
    let err = |g: &[f64; 3]| covariance(g, g).max(0.0).sqrt();
    let (sigma_c_err, beta_err) = (err(&grads[0]), err(&grads[1]));
    Some(HerschelBulkley {
        sigma_c: fit.intercept,
        sigma_c_err,
        beta,
        beta_err,
        a,
        a_err: err(&grads[2]),
        corr_sigma_c_beta: correlation(covariance(&grads[0], &grads[1]), sigma_c_err, beta_err),
        chi2_dof,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};

    /// A standard normal deviate (Box-Muller).
    fn gauss(rng: &mut impl Rng) -> f64 {
        let u: f64 = 1.0 - rng.gen::<f64>();
        (-2.0 * u.ln()).sqrt() * (std::f64::consts::TAU * rng.gen::<f64>()).cos()
    }

    fn mean(v: &[f64]) -> f64 {
        v.iter().sum::<f64>() / v.len() as f64
    }

    fn covariance(a: &[f64], b: &[f64]) -> f64 {
        let (ma, mb) = (mean(a), mean(b));
        a.iter().zip(b).map(|(x, y)| (x - ma) * (y - mb)).sum::<f64>() / (a.len() - 1) as f64
    }

    fn sd(v: &[f64]) -> f64 {
        covariance(v, v).sqrt()
    }

    /// Synthetic data sets per coverage test: the spread is then known to about 2 %.
    const REPLICATES: usize = 1000;

    /// Spread of the fitted values over replicates, in units of their mean stated error. With
    /// errors given and 3 degrees of freedom, expect 0.89 rather than 1: the stated errors are
    /// inflated by `sqrt(max(chi2/dof, 1))`, on average by 1/0.89.
    fn coverage(values: &[f64], errors: &[f64]) -> f64 {
        sd(values) / mean(errors)
    }

    #[test]
    fn a_line_through_exact_points() {
        let data: Vec<Datum> = (0..5).map(|i| Datum { x: i as f64, y: 1.0 + 2.0 * i as f64, err: Some(0.1) }).collect();
        let l = line(&data).unwrap();
        assert!((l.slope - 2.0).abs() < 1e-12 && (l.intercept - 1.0).abs() < 1e-12);
        // chi2 = 0 < 1: errors come from the error bars alone; mean x = 2, sxx = 1000.
        let expect = 0.1 / (10.0f64).sqrt();
        assert!((l.slope_err - expect).abs() < 1e-12, "{}", l.slope_err);
        assert!((l.slope_intercept_cov + 2.0 / 1000.0).abs() < 1e-12, "{}", l.slope_intercept_cov);
    }

    #[test]
    fn line_errors_match_the_scatter_of_replicates() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(17);
        let xs = [0.0, 0.25, 0.5, 0.75, 1.0];
        for known in [true, false] {
            let (mut slopes, mut slope_errs, mut intercepts, mut intercept_errs, mut corrs) =
                (Vec::new(), Vec::new(), Vec::new(), Vec::new(), Vec::new());
            for _ in 0..REPLICATES {
                let data: Vec<Datum> = xs
                    .iter()
                    .enumerate()
                    .map(|(i, &x)| {
                        // Unweighted, the fit assumes one error for all points: give it that.
                        let err = if known { 0.01 * (1.0 + 0.25 * i as f64) } else { 0.015 };
                        Datum { x, y: 4.0 + 0.3 * x + err * gauss(&mut rng), err: known.then_some(err) }
                    })
                    .collect();
                let l = line(&data).unwrap();
                slopes.push(l.slope);
                slope_errs.push(l.slope_err);
                intercepts.push(l.intercept);
                intercept_errs.push(l.intercept_err);
                corrs.push(l.correlation());
            }
            let (rs, ri) = (coverage(&slopes, &slope_errs), coverage(&intercepts, &intercept_errs));
            let rho = covariance(&slopes, &intercepts) / (sd(&slopes) * sd(&intercepts));
            eprintln!(
                "measured: line (errors {}) spread / stated error: slope {rs:.3}, intercept {ri:.3}; \
                 correlation {rho:.3} over replicates, {:.3} stated",
                if known { "given" } else { "unknown" },
                mean(&corrs)
            );
            assert!((0.8..=1.25).contains(&rs) && (0.8..=1.25).contains(&ri), "{rs} {ri}");
            assert!((rho - mean(&corrs)).abs() < 0.1, "{rho} vs {}", mean(&corrs));
        }
    }

    /// Flow-curve parameters typical of the lattice: `sigma(gd = 1) = sigma_c + A^(-1/beta) = 4.4`.
    const SIGMA_C: f64 = 3.4;
    const BETA: f64 = 2.2;
    const A: f64 = 1.0;

    /// Six rates on a log grid from 0.003 to 1.
    fn lattice_rates() -> impl Iterator<Item = f64> {
        (0..6).map(|i| 0.003f64 * (1.0f64 / 0.003).powf(f64::from(i) / 5.0))
    }

    fn flow_curve(mut noise: impl FnMut(usize, f64) -> (f64, f64)) -> Vec<Datum> {
        lattice_rates()
            .enumerate()
            .map(|(i, gd)| {
                let (dy, err) = noise(i, gd);
                Datum { x: gd, y: SIGMA_C + (gd / A).powf(1.0 / BETA) + dy, err: Some(err) }
            })
            .collect()
    }

    #[test]
    fn herschel_bulkley_recovers_its_parameters() {
        let (sc, a, beta) = (3.2, 0.8, 1.7);
        let points: Vec<Datum> = [0.001, 0.003, 0.01, 0.03, 0.1, 0.3, 1.0]
            .iter()
            .enumerate()
            .map(|(i, &gd): (usize, &f64)| {
                let sigma = sc + (gd / a).powf(1.0 / beta);
                let noise = 0.002 * if i % 2 == 0 { 1.0 } else { -1.0 };
                Datum { x: gd, y: sigma + noise, err: Some(0.002) }
            })
            .collect();
        let f = herschel_bulkley(&points).unwrap();
        assert!((f.sigma_c - sc).abs() < 3.0 * f.sigma_c_err, "{f:?}");
        assert!((f.beta - beta).abs() < 3.0 * f.beta_err, "{f:?}");
        assert!((f.a - a).abs() < 3.0 * f.a_err, "{f:?}");
        assert!(f.corr_sigma_c_beta < -0.5, "{f:?}");
    }

    #[test]
    fn herschel_bulkley_errors_match_the_scatter_of_replicates() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(17);
        let mut fits = Vec::new();
        let mut fixed_n_errs = Vec::new();
        for _ in 0..REPLICATES {
            let points = flow_curve(|i, _| {
                let err = 0.005 + 0.001 * i as f64;
                (err * gauss(&mut rng), err)
            });
            let f = herschel_bulkley(&points).unwrap();
            // What this module used to report: the intercept's error with the exponent held fixed.
            fixed_n_errs.push(hb_at(&points, 1.0 / f.beta).unwrap().0.intercept_err);
            fits.push(f);
        }
        let get = |field: fn(&HerschelBulkley) -> f64| fits.iter().map(field).collect::<Vec<f64>>();
        let (sigma_c, beta, a) = (get(|f| f.sigma_c), get(|f| f.beta), get(|f| f.a));
        let r_sigma_c = coverage(&sigma_c, &get(|f| f.sigma_c_err));
        let r_beta = coverage(&beta, &get(|f| f.beta_err));
        let r_a = coverage(&a, &get(|f| f.a_err));
        let r_fixed_n = coverage(&sigma_c, &fixed_n_errs);
        let rho = covariance(&sigma_c, &beta) / (sd(&sigma_c) * sd(&beta));
        let stated_rho = mean(&get(|f| f.corr_sigma_c_beta));
        eprintln!(
            "measured: Herschel-Bulkley spread / stated error over {REPLICATES} replicates: sigma_c {r_sigma_c:.3} \
             (fixed-n error: {r_fixed_n:.2}), beta {r_beta:.3}, A {r_a:.3}; corr(sigma_c, beta) {rho:.3} \
             over replicates, {stated_rho:.3} stated; mean sigma_c {:.4}, beta {:.3}",
            mean(&sigma_c),
            mean(&beta)
        );
        assert!((0.8..=1.25).contains(&r_sigma_c), "sigma_c: {r_sigma_c}");
        assert!((0.8..=1.25).contains(&r_beta), "beta: {r_beta}");
        assert!(r_fixed_n > 2.0, "the fixed-n error should be far too small: {r_fixed_n}");
        assert!((rho - stated_rho).abs() < 0.1, "{rho} vs {stated_rho}");
    }

    #[test]
    fn marginal_error_of_sigma_c_is_its_profile_likelihood_interval() {
        // Exact points with error bars: chi2 = 0 at the optimum, so the interval is delta chi2 = 1.
        let points = flow_curve(|_, _| (0.0, 0.002));
        let f = herschel_bulkley(&points).unwrap();
        let w = weights(&points);
        // chi2 at fixed sigma_c, with c solved for and n searched again.
        let profile = |s: f64| {
            let chi2_at = |n: f64| {
                let xs: Vec<f64> = points.iter().map(|d| d.x.powf(n)).collect();
                let c = points.iter().zip(&xs).zip(&w).map(|((d, x), w)| w * (d.y - s) * x).sum::<f64>()
                    / xs.iter().zip(&w).map(|(x, w)| w * x * x).sum::<f64>();
                points.iter().zip(&xs).zip(&w).map(|((d, x), w)| w * (d.y - s - c * x).powi(2)).sum::<f64>()
            };
            chi2_at(argmin_log(chi2_at, 0.05, 2.0))
        };
        let floor = profile(f.sigma_c);
        let crossing = |dir: f64| {
            let (mut near, mut far) = (0.0, 5.0 * f.sigma_c_err);
            assert!(profile(f.sigma_c + dir * far) - floor > 1.0);
            for _ in 0..50 {
                let mid = 0.5 * (near + far);
                if profile(f.sigma_c + dir * mid) - floor > 1.0 {
                    far = mid;
                } else {
                    near = mid;
                }
            }
            near
        };
        let (below, above) = (crossing(-1.0), crossing(1.0));
        eprintln!(
            "measured: sigma_c profile-likelihood interval -{below:.5} +{above:.5}, marginal error {:.5}",
            f.sigma_c_err
        );
        for half in [below, above] {
            assert!((half / f.sigma_c_err - 1.0).abs() < 0.05, "{half} vs {}", f.sigma_c_err);
        }
    }

    #[test]
    fn inverse_3x3_inverts() {
        let m = [[4.0, 1.0, 0.5], [1.0, 3.0, -0.2], [0.5, -0.2, 2.0]];
        let inv = inverse_3x3(m).unwrap();
        for (i, row) in m.iter().enumerate() {
            for j in 0..3 {
                let p: f64 = row.iter().zip(&inv).map(|(a, inv_row)| a * inv_row[j]).sum();
                assert!((p - f64::from(u8::from(i == j))).abs() < 1e-12, "{i} {j} {p}");
            }
        }
        assert!(inverse_3x3([[1.0, 2.0, 3.0], [2.0, 4.0, 6.0], [0.0, 0.0, 1.0]]).is_none());
    }

    #[test]
    fn too_few_points_give_no_fit() {
        let p = Datum { x: 0.1, y: 1.0, err: None };
        assert!(herschel_bulkley(&[p, p, p]).is_none());
        assert!(line(&[p]).is_none());
    }
}
