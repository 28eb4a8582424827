//! Fits with uncertainties: weighted straight lines and the Herschel-Bulkley flow curve
//! `gd = A (sigma - sigma_c)^beta`.
//!
//! Errors are scaled by `sqrt(chi2 / dof)` when the scatter exceeds the error bars, so a fit
//! never claims more precision than its residuals allow.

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
    /// Reduced chi-square (1 when errors were unknown and estimated from the residuals).
    pub chi2_dof: f64,
}

/// Weights `1 / err^2`; unit weights if any error is missing or zero.
fn weights(data: &[Datum]) -> Vec<f64> {
    let usable = data.iter().all(|d| d.err.is_some_and(|e| e > 0.0 && e.is_finite()));
    data.iter().map(|d| if usable { 1.0 / d.err.unwrap().powi(2) } else { 1.0 }).collect()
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
    let known = data.iter().all(|d| d.err.is_some_and(|e| e > 0.0));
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
    // Without known errors the residuals set the scale; with them, inflate only if needed.
    let scale = if known {
        chi2_dof.max(1.0)
    } else if dof > 0 {
        chi2_dof
    } else {
        0.0
    };
    let slope_var = scale / sxx;
    let intercept_var = scale * (1.0 / sw + mx * mx / sxx);
    Some(Line {
        slope,
        slope_err: slope_var.sqrt(),
        intercept,
        intercept_err: intercept_var.sqrt(),
        chi2_dof: if known { chi2_dof } else { 1.0 },
    })
}

/// A Herschel-Bulkley fit `gd = A (sigma - sigma_c)^beta`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HerschelBulkley {
    pub sigma_c: f64,
    pub sigma_c_err: f64,
    pub beta: f64,
    pub beta_err: f64,
    pub a: f64,
    pub chi2_dof: f64,
}

/// Best `sigma = sigma_c + c gd^n` for fixed `n`, as a line in `x = gd^n`.
fn hb_at(points: &[Datum], n: f64) -> Option<(Line, f64)> {
    let data: Vec<Datum> = points.iter().map(|d| Datum { x: d.x.powf(n), ..*d }).collect();
    let l = line(&data)?;
    let w = weights(points);
    let chi2 = data.iter().zip(&w).map(|(d, w)| w * (d.y - l.intercept - l.slope * d.x).powi(2)).sum();
    Some((l, chi2))
}

/// Fits flow-curve points `(gd, sigma ± err)` (`x = gd > 0`, `y = sigma`); needs 4 points.
///
/// The exponent `n = 1 / beta` is scanned over `[0.05, 2]` (log grid, then golden section); for
/// each `n` the model is linear in `(sigma_c, c)`. The exponent's error is where `chi2` rises by
/// one (times the reduced chi-square when the scatter exceeds the error bars).
pub fn herschel_bulkley(points: &[Datum]) -> Option<HerschelBulkley> {
    if points.len() < 4 || points.iter().any(|d| d.x.is_nan() || d.x <= 0.0 || !d.y.is_finite()) {
        return None;
    }
    let chi2 = |n: f64| hb_at(points, n).map_or(f64::INFINITY, |(_, c)| c);
    let grid: Vec<f64> = (0..=80).map(|i| 0.05 * (40.0f64).powf(i as f64 / 80.0)).collect();
    let best = grid.iter().copied().fold(grid[0], |b, n| if chi2(n) < chi2(b) { n } else { b });
    let (mut lo, mut hi) = (best / 1.05, (best * 1.05).min(2.0));
    let phi = 0.5 * (5f64.sqrt() - 1.0);
    for _ in 0..60 {
        let (a, b) = (hi - phi * (hi - lo), lo + phi * (hi - lo));
        if chi2(a) < chi2(b) {
            hi = b;
        } else {
            lo = a;
        }
    }
    let n = 0.5 * (lo + hi);
    let (fit, c_min) = hb_at(points, n)?;
    if fit.slope <= 0.0 {
        return None;
    }
    let dof = points.len() - 3;
    let chi2_dof = c_min / dof as f64;
    let known = points.iter().all(|d| d.err.is_some_and(|e| e > 0.0));
    let rise = if known { chi2_dof.max(1.0) } else { chi2_dof.max(f64::MIN_POSITIVE) };
    // Walk out from n until chi2 has risen by `rise` on each side.
    let bound = |dir: f64| {
        let mut step = 0.01 * n;
        let mut m = n;
        for _ in 0..200 {
            let next = (m + dir * step).clamp(1e-3, 5.0);
            if chi2(next) - c_min >= rise || next == m {
                return (next - n).abs();
            }
            m = next;
            step *= 1.2;
        }
        (m - n).abs()
    };
    let n_err = 0.5 * (bound(-1.0) + bound(1.0));
    let beta = 1.0 / n;
    Some(HerschelBulkley {
        sigma_c: fit.intercept,
        sigma_c_err: fit.intercept_err,
        beta,
        beta_err: beta * n_err / n,
        a: fit.slope.powf(-beta),
        chi2_dof,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_line_through_exact_points() {
        let data: Vec<Datum> = (0..5).map(|i| Datum { x: i as f64, y: 1.0 + 2.0 * i as f64, err: Some(0.1) }).collect();
        let l = line(&data).unwrap();
        assert!((l.slope - 2.0).abs() < 1e-12 && (l.intercept - 1.0).abs() < 1e-12);
        // chi2 = 0 < 1: errors come from the error bars alone.
        let expect = 0.1 / (10.0f64).sqrt();
        assert!((l.slope_err - expect).abs() < 1e-12, "{}", l.slope_err);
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
        assert!((f.sigma_c - sc).abs() < 3.0 * f.sigma_c_err.max(0.005), "{f:?}");
        assert!((f.beta - beta).abs() < 3.0 * f.beta_err.max(0.05), "{f:?}");
        assert!(f.sigma_c_err > 0.0 && f.beta_err > 0.0);
        assert!((f.a - a).abs() / a < 0.2, "{f:?}");
    }

    #[test]
    fn too_few_points_give_no_fit() {
        let p = Datum { x: 0.1, y: 1.0, err: None };
        assert!(herschel_bulkley(&[p, p, p]).is_none());
        assert!(line(&[p]).is_none());
    }
}
