//! Validated parameters: types that cannot hold a bad value, and the stability bound on `dt`.
//!
//! Every refusal is a [`ParamError`] naming the field and the allowed range, so a caller can put
//! the message beside the offending input.

use std::fmt;

/// A parameter outside its allowed range, or of the wrong kind.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{field}: {reason}")]
pub struct ParamError {
    /// The field's name as a user writes it (`"alpha"`, `"L"`, `"dt"`...).
    pub field: String,
    /// What is wrong and what is allowed.
    pub reason: String,
}

impl ParamError {
    pub fn new(field: impl Into<String>, reason: impl Into<String>) -> Self {
        Self { field: field.into(), reason: reason.into() }
    }
}

/// Checks that `value` is finite and within `[lo, hi]`.
pub fn in_range(field: &str, value: f64, lo: f64, hi: f64) -> Result<f64, ParamError> {
    if !value.is_finite() {
        return Err(ParamError::new(field, format!("must be a finite number in [{lo}, {hi}], got {value}")));
    }
    if value < lo || value > hi {
        return Err(ParamError::new(field, format!("must be in [{lo}, {hi}], got {value}")));
    }
    Ok(value)
}

/// Checks that `value` is finite and within `(0, hi]`.
pub fn positive(field: &str, value: f64, hi: f64) -> Result<f64, ParamError> {
    if !value.is_finite() || value <= 0.0 || value > hi {
        return Err(ParamError::new(field, format!("must be a finite number in (0, {hi}], got {value}")));
    }
    Ok(value)
}

/// Allowed ranges, in one place so that validation and documentation agree.
pub mod limits {
    pub const ALPHA: (f64, f64) = (-2.0, 2.0);
    pub const B_MAX: f64 = 100.0;
    pub const B_MIN: f64 = 0.01;
    pub const P: (f64, f64) = (-10.0, 10.0);
    pub const GD_MAX: f64 = 100.0;
    pub const SIGMA: (f64, f64) = (-100.0, 100.0);
    pub const K_MAX: f64 = 100.0;
    pub const L: (usize, usize) = (4, 4096);
}

/// Linear size of the periodic `L x L` lattice: even, in `[4, 4096]`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct SystemSize(usize);

impl SystemSize {
    pub fn new(l: i64) -> Result<Self, ParamError> {
        let (lo, hi) = limits::L;
        if l < lo as i64 || l > hi as i64 || l % 2 != 0 {
            return Err(ParamError::new("L", format!("must be an even integer in [{lo}, {hi}], got {l}")));
        }
        Ok(Self(l as usize))
    }
    pub fn get(self) -> usize {
        self.0
    }
    /// Number of sites, `L^2`.
    pub fn sites(self) -> usize {
        self.0 * self.0
    }
}

/// A time step known to be below the stability bound of the model it was checked against.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Dt(f64);

impl Dt {
    /// `dt` in `(0, bound]`; `bound` comes from [`lattice_dt_bound`] or [`one_site_dt_bound`].
    pub fn new(dt: f64, bound: f64) -> Result<Self, ParamError> {
        if !dt.is_finite() || dt <= 0.0 || dt > bound {
            return Err(ParamError::new(
                "dt",
                format!(
                    "must be in (0, {bound:.4}] (explicit stability bound 2/lambda_max for these B and alpha), got {dt}"
                ),
            ));
        }
        Ok(Self(dt))
    }
    /// A step *above* the bound, for measuring where instability sets in (examples, tests).
    /// Runs still watch for the instability signature and stop with an error.
    pub fn beyond_bound_for_measurement(dt: f64) -> Self {
        assert!(dt.is_finite() && dt > 0.0, "dt must be positive and finite");
        Self(dt)
    }
    pub fn get(self) -> f64 {
        self.0
    }
}

impl fmt::Display for Dt {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        self.0.fmt(f)
    }
}

/// Largest of `sech^2(x) tanh(x)`, i.e. `2 / (3 sqrt 3)`: bounds `|A''(e1)| / (2 alpha^2)`.
const MAX_SECH2_TANH: f64 = 0.384_900_179_459_750_5;

/// Bound on the largest curvature of the local energy, from Gershgorin's theorem on its Hessian.
/// `u_max`, `du_max`, `ddu_max` bound `U2`, `|U2'|`, `|U2''|`; `extra_e2` adds a spring.
fn curvature_bound(b: f64, alpha: f64, u_max: f64, du_max: f64, ddu_max: f64, extra_e2: f64) -> f64 {
    let cross = alpha.abs() * du_max; // |d2V / de1 de2| <= |alpha| sech^2 |U2'|
    let e1 = b + 2.0 * alpha * alpha * MAX_SECH2_TANH * u_max + cross;
    let e2 = 2.0 * ddu_max + extra_e2 + cross; // A(e1) < 2
    e1.max(e2)
}

/// Stability bound for the lattice (Euler and Heun share the real-axis interval `[-2, 0]`):
/// `2 / lambda_max`, with basins of half-width `>= 0.5`, so `|U''| <= (pi / 0.5)^2`. The
/// projection is orthogonal, so it cannot raise the largest curvature.
pub fn lattice_dt_bound(b: f64, alpha: f64) -> f64 {
    let pi_over_d = std::f64::consts::PI / crate::basins::D_MIN;
    let lam = curvature_bound(b, alpha, 2.0, pi_over_d, pi_over_d * pi_over_d, 0.0).max(pi_over_d * pi_over_d);
    2.0 / lam
}

/// Stability bound for the one-site model with the given potential bounds and spring `k`.
pub fn one_site_dt_bound(b: f64, alpha: f64, bounds: crate::potential::Bounds, k: f64) -> f64 {
    2.0 / curvature_bound(b, alpha, bounds.u_max, bounds.du_max, bounds.ddu_max, k)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn size_must_be_even_and_in_range() {
        assert!(SystemSize::new(32).is_ok());
        assert!(SystemSize::new(4).is_ok());
        for bad in [-4, 0, 2, 31, 8192] {
            let e = SystemSize::new(bad).unwrap_err();
            assert_eq!(e.field, "L");
            assert!(e.reason.contains("even integer in [4, 4096]"), "{e}");
        }
    }

    #[test]
    fn dt_refused_above_bound_and_for_nan() {
        let bound = lattice_dt_bound(4.0, 0.3);
        assert!(bound > 0.02 && bound < 0.026, "bound {bound}");
        assert!(Dt::new(0.01, bound).is_ok());
        for bad in [0.0, -0.01, 0.03, f64::NAN, f64::INFINITY] {
            let e = Dt::new(bad, bound).unwrap_err();
            assert_eq!(e.field, "dt");
        }
    }

    #[test]
    fn stiff_bulk_lowers_the_bound() {
        assert!(lattice_dt_bound(100.0, 0.0) < lattice_dt_bound(4.0, 0.0));
        assert!((lattice_dt_bound(100.0, 0.0) - 0.02).abs() < 1e-12);
    }

    #[test]
    fn range_messages_name_the_field() {
        let e = in_range("alpha", 3.0, -2.0, 2.0).unwrap_err();
        assert_eq!(e.to_string(), "alpha: must be in [-2, 2], got 3");
        assert!(positive("B", f64::NAN, 100.0).is_err());
    }
}

/// How the sample is driven along `e2`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Drive {
    /// Strain control: the mean shear strain grows at rate `gd`; the stress is measured.
    Strain { gd: f64 },
    /// Stress control: a constant stress `sigma` is applied; the strain rate is measured.
    Stress { sigma: f64 },
}

impl Drive {
    pub fn strain(gd: f64) -> Result<Self, ParamError> {
        Ok(Self::Strain { gd: in_range("gd", gd, 0.0, limits::GD_MAX)? })
    }
    pub fn stress(sigma: f64) -> Result<Self, ParamError> {
        Ok(Self::Stress { sigma: in_range("sigma", sigma, limits::SIGMA.0, limits::SIGMA.1)? })
    }
}

/// Material constants shared by both models, validated: `alpha`, `B` and pressure `p`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Material {
    pub coupling: crate::coupling::Coupling,
    /// Compressive pressure; enters the volume force as `-p`.
    pub p: f64,
}

impl Material {
    pub fn new(alpha: f64, b: f64, p: f64) -> Result<Self, ParamError> {
        let alpha = in_range("alpha", alpha, limits::ALPHA.0, limits::ALPHA.1)?;
        let b = in_range("B", b, limits::B_MIN, limits::B_MAX)?;
        let p = in_range("p", p, limits::P.0, limits::P.1)?;
        Ok(Self { coupling: crate::coupling::Coupling { alpha, b }, p })
    }
}
