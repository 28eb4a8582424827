//! Local friction by quasi-static yielding (`local_friction` with `"critical": "quasi_static"`,
//! the default): the critical stress of a single element of the lattice, averaged over its basins.
//!
//! One site with the stochastic potential, under an applied shear stress `sigma` and pressure
//! `p`, sits at an equilibrium of `f1 = -B e1 + alpha sech^2(alpha e1) U(x) - p = 0` and
//! `sigma = A(e1) (pi / D) sin(pi x / D)` (`x = e2 - e0`). Raising `sigma` slowly moves it along
//! that branch until the branch folds: the basin's yield stress is the largest `sigma` on it,
//!
//! ```text
//! sigma_y(D, p) = max over x in [0, D] of A(e1(x)) (pi / D) sin(pi x / D),
//! ```
//!
//! and the element's critical stress is its mean over the half-widths the potential draws,
//! `sigma_c(p) = E[sigma_y(D, p)]` for `D` uniform in `[0.5, 1]` (2 pi ln 2 at alpha = 0). The mean
//! is a Gauss-Legendre quadrature, so the result is deterministic; its error is the difference
//! between 16 and 32 nodes. Nothing is integrated in time: this is the `dt -> 0`, `gd -> 0` limit
//! of the one-site model, free of the spring and rate a flow measurement needs (the `"flow"`
//! protocol, whose time average under a soft spring weights the strongest basins).

use std::f64::consts::PI;

use crate::basins::{D_MAX, D_MIN};
use crate::coupling::Coupling;
use crate::outcome::{Scalar, SceneResult};
use crate::params::Material;

/// The volume equilibrium `e1` at shear energy `u` (Newton from the small-alpha solution).
fn volume_equilibrium(c: Coupling, u: f64, p: f64) -> f64 {
    let mut e1 = (c.alpha * u - p) / c.b;
    for _ in 0..100 {
        let t = (c.alpha * e1).tanh();
        let sech2 = 1.0 - t * t;
        let g = -c.b * e1 + c.alpha * sech2 * u - p;
        let dg = -c.b - 2.0 * c.alpha * c.alpha * sech2 * t * u;
        let step = g / dg;
        e1 -= step;
        if step.abs() <= 1e-15 * (1.0 + e1.abs()) {
            break;
        }
    }
    e1
}

/// Stress and volume on the equilibrium branch of basin `d` at offset `x`.
fn branch(c: Coupling, d: f64, x: f64, p: f64) -> (f64, f64) {
    let w = PI / d;
    let (s, cos) = (w * x).sin_cos();
    let e1 = volume_equilibrium(c, 1.0 - cos, p);
    (c.amplitude(e1) * w * s, e1)
}

/// `(sigma_y, e1 at yield)` of one basin: a coarse scan, then golden-section refinement.
pub fn basin_yield(c: Coupling, d: f64, p: f64) -> (f64, f64) {
    const SCAN: usize = 64;
    let at = |x: f64| branch(c, d, x, p).0;
    let best = (0..=SCAN).map(|i| d * i as f64 / SCAN as f64).fold((0.0, f64::MIN), |b, x| {
        let s = at(x);
        if s > b.1 {
            (x, s)
        } else {
            b
        }
    });
    let h = d / SCAN as f64;
    let (mut lo, mut hi) = ((best.0 - h).max(0.0), (best.0 + h).min(d));
    let r = 0.5 * (5f64.sqrt() - 1.0);
    let (mut x1, mut x2) = (hi - r * (hi - lo), lo + r * (hi - lo));
    let (mut s1, mut s2) = (at(x1), at(x2));
    while hi - lo > 1e-13 * d {
        if s1 < s2 {
            lo = x1;
            (x1, s1) = (x2, s2);
            x2 = lo + r * (hi - lo);
            s2 = at(x2);
        } else {
            hi = x2;
            (x2, s2) = (x1, s1);
            x1 = hi - r * (hi - lo);
            s1 = at(x1);
        }
    }
    branch(c, d, 0.5 * (lo + hi), p)
}

/// Gauss-Legendre nodes and weights on `[-1, 1]` (Newton on the Legendre recurrence).
fn gauss_legendre(n: usize) -> Vec<(f64, f64)> {
    (0..n)
        .map(|i| {
            let mut x = (PI * (i as f64 + 0.75) / (n as f64 + 0.5)).cos();
            let mut dp = 0.0;
            for _ in 0..100 {
                let (mut p0, mut p1) = (1.0, x);
                for k in 2..=n {
                    let k = k as f64;
                    (p0, p1) = (p1, ((2.0 * k - 1.0) * x * p1 - (k - 1.0) * p0) / k);
                }
                dp = n as f64 * (x * p1 - p0) / (x * x - 1.0);
                let step = p1 / dp;
                x -= step;
                if step.abs() < 1e-16 {
                    break;
                }
            }
            (x, 2.0 / ((1.0 - x * x) * dp * dp))
        })
        .collect()
}

/// Means over `D` uniform in `[D_MIN, D_MAX]` of `(sigma_y, e1 at yield)` with `n` nodes.
fn mean_yield(c: Coupling, p: f64, n: usize) -> (f64, f64) {
    let (mid, half) = (0.5 * (D_MIN + D_MAX), 0.5 * (D_MAX - D_MIN));
    gauss_legendre(n).into_iter().fold((0.0, 0.0), |acc, (x, w)| {
        let (s, e1) = basin_yield(c, mid + half * x, p);
        (acc.0 + 0.5 * w * s, acc.1 + 0.5 * w * e1)
    })
}

/// The scene: `sigma` is the element's critical stress `sigma_c(p)`, with the quadrature error.
pub fn run(material: Material) -> SceneResult {
    let c = material.coupling;
    let p = material.p;
    let (sigma, e1) = mean_yield(c, p, 32);
    let (coarse, _) = mean_yield(c, p, 16);
    let error = (sigma - coarse).abs().max(1e-12 * sigma.abs());
    SceneResult {
        scalars: vec![
            Scalar::new("sigma", sigma, Some(error)),
            Scalar::new("e1", e1, None),
            Scalar::new("sigma_weakest_basin", basin_yield(c, D_MAX, p).0, None),
            Scalar::new("sigma_strongest_basin", basin_yield(c, D_MIN, p).0, None),
        ],
        ..Default::default()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn coupling(alpha: f64, b: f64) -> Coupling {
        Coupling { alpha, b }
    }

    #[test]
    fn without_coupling_the_mean_yield_is_2_pi_ln_2() {
        let (s, e1) = mean_yield(coupling(0.0, 4.0), 0.0, 32);
        assert!((s - 2.0 * PI * 2f64.ln()).abs() < 1e-12, "{s}");
        assert_eq!(e1, 0.0);
        // Pressure alone changes nothing without coupling.
        assert!((mean_yield(coupling(0.0, 4.0), 1.0, 32).0 - s).abs() < 1e-12);
    }

    #[test]
    fn pressure_strengthens_by_about_alpha_sigma_c_over_b() {
        // sigma_c(p) ~ sigma_c(0) (1 + alpha p / B) to first order: sin(phi0) ~ alpha 4.355 / B.
        let c = coupling(0.1, 4.0);
        let slope = (mean_yield(c, 0.5, 32).0 - mean_yield(c, -0.5, 32).0) / 1.0;
        let first_order = 0.1 * 2.0 * PI * 2f64.ln() / 4.0;
        assert!((slope / first_order - 1.0).abs() < 0.05, "slope {slope} vs {first_order}");
    }

    #[test]
    fn quadrature_is_converged() {
        let c = coupling(0.4, 4.0);
        let (a, b) = (mean_yield(c, 1.0, 16).0, mean_yield(c, 1.0, 32).0);
        assert!((a - b).abs() < 1e-10, "{a} {b}");
    }

    /// Relaxes one basin under stress `sigma` with the model's own forces (Euler); true if the
    /// site leaves the basin (`x > d`).
    fn escapes(c: Coupling, d: f64, p: f64, sigma: f64) -> bool {
        let (mut e1, mut x) = (0.0, 0.0);
        let dt = 1e-3;
        for _ in 0..2_000_000 {
            let (u, f) = crate::basins::energy_and_force(x, d);
            let (amp, _) = c.amplitude_and_slope(e1);
            e1 += dt * c.volume_force(e1, u, p);
            x += dt * (amp * f + sigma);
            if x > d {
                return true;
            }
        }
        false
    }

    #[test]
    fn the_dynamics_escapes_just_above_the_yield_stress_and_not_below() {
        for (alpha, p, d) in [(0.0, 0.0, 0.7), (0.4, 1.0, 0.55), (0.4, -0.5, 0.95), (-0.3, 0.5, 0.8)] {
            let c = coupling(alpha, 4.0);
            let (s, _) = basin_yield(c, d, p);
            assert!(!escapes(c, d, p, s * (1.0 - 1e-3)), "alpha {alpha} p {p} d {d}: escaped below {s}");
            assert!(escapes(c, d, p, s * (1.0 + 1e-3)), "alpha {alpha} p {p} d {d}: stayed above {s}");
        }
    }
}
