//! Random cosine basins (MODEL.md §2): at each site a centre `e0` and half-width `D` drawn
//! uniform in `[D_MIN, D_MAX]`, with `U = 1 - cos(pi (e - e0) / D)` while `|e - e0| <= D`.
//!
//! When a strain leaves its basin, a new half-width `D'` is drawn and the centre moves by
//! `D + D'` in the direction of travel, repeatedly while still outside. `U` and its derivative
//! are continuous across the jump (both basins have `U = 2`, `U' = 0` at the shared edge).
//! Every jump is counted: it is the plastic activity.

use rand::Rng;
use std::f64::consts::PI;

use crate::rng::SolverRng;

pub const D_MIN: f64 = 0.5;
pub const D_MAX: f64 = 1.0;

/// Draws a half-width uniform in `[D_MIN, D_MAX)`.
#[inline]
pub fn draw_half_width(rng: &mut SolverRng) -> f64 {
    D_MIN + (D_MAX - D_MIN) * rng.gen::<f64>()
}

/// Energy `1 - cos(pi x / d)` of a basin at offset `x = e - e0`.
#[inline]
pub fn energy(x: f64, d: f64) -> f64 {
    1.0 - (PI * x / d).cos()
}

/// Force `-dU/de = -(pi / d) sin(pi x / d)` at offset `x = e - e0`. Outside the basin this is the
/// periodic continuation, which matches the neighbouring basin's force to first order at the
/// edge; the integrators use it only for intermediate stages, before the jump is committed.
#[inline]
pub fn force(x: f64, d: f64) -> f64 {
    let w = PI / d;
    -w * (w * x).sin()
}

/// Energy and force together (one `sin_cos`).
#[inline]
pub fn energy_and_force(x: f64, d: f64) -> (f64, f64) {
    let w = PI / d;
    let (s, c) = (w * x).sin_cos();
    (1.0 - c, -w * s)
}

/// Moves the basin `(e0, d)` until `e` lies inside it; returns the number of jumps made.
#[inline]
pub fn relocate(e: f64, e0: &mut f64, d: &mut f64, rng: &mut SolverRng) -> u32 {
    let mut jumps = 0;
    while e - *e0 > *d {
        let new_d = draw_half_width(rng);
        *e0 += *d + new_d;
        *d = new_d;
        jumps += 1;
    }
    while e - *e0 < -*d {
        let new_d = draw_half_width(rng);
        *e0 -= *d + new_d;
        *d = new_d;
        jumps += 1;
    }
    jumps
}

/// The basins of one strain component over all sites (struct of arrays), with each half-width's
/// reciprocal kept beside it for the force loop, which would otherwise divide at every site.
#[derive(Debug, Clone)]
pub struct BasinField {
    /// The centres (public: annealing moves them, and `Lattice::wrap_basins` then brings each
    /// back to the period of its cosine that holds its strain).
    pub e0: Vec<f64>,
    d: Vec<f64>,
    inv_d: Vec<f64>,
}

impl BasinField {
    /// `n` basins centred at 0 with random half-widths.
    pub fn new(n: usize, rng: &mut SolverRng) -> Self {
        let d: Vec<f64> = (0..n).map(|_| draw_half_width(rng)).collect();
        let inv_d = d.iter().map(|d| 1.0 / d).collect();
        Self { e0: vec![0.0; n], d, inv_d }
    }

    /// The half-widths `D`.
    pub fn d(&self) -> &[f64] {
        &self.d
    }

    /// Sets the half-widths (and their reciprocals) to `d`; refuses another count, giving it.
    pub fn set_half_widths_from(&mut self, d: &[f64]) -> Result<(), usize> {
        if d.len() != self.d.len() {
            return Err(d.len());
        }
        self.d.copy_from_slice(d);
        for (inv, d) in self.inv_d.iter_mut().zip(d) {
            *inv = 1.0 / d;
        }
        Ok(())
    }

    /// The reciprocals `1 / D`.
    pub fn inv_d(&self) -> &[f64] {
        &self.inv_d
    }

    /// Moves basin `s` until `e` lies inside it ([`relocate`]); returns the jumps made.
    #[inline]
    pub fn relocate(&mut self, s: usize, e: f64, rng: &mut SolverRng) -> u32 {
        let jumps = relocate(e, &mut self.e0[s], &mut self.d[s], rng);
        if jumps > 0 {
            self.inv_d[s] = 1.0 / self.d[s];
        }
        jumps
    }

    /// Moves the centre of basin `s` by whole periods `2 D` of its cosine, keeping `D`, until `e`
    /// lies inside it; returns the periods crossed. The basin's energy and force at `e` do not
    /// change: `1 - cos(pi (e - e0) / D)` repeats every `2 D`.
    #[inline]
    pub fn wrap(&mut self, s: usize, e: f64) -> u32 {
        let period = 2.0 * self.d[s];
        let periods = ((e - self.e0[s]) / period).round();
        self.e0[s] += periods * period;
        periods.abs() as u32
    }

    /// Bytes held.
    pub fn buffer_bytes(&self) -> usize {
        (self.e0.len() + self.d.len() + self.inv_d.len()) * std::mem::size_of::<f64>()
    }

    /// Gives every basin the half-width `d`, for tests that need regular basins.
    #[cfg(test)]
    pub(crate) fn set_half_widths(&mut self, d: f64) {
        self.d.fill(d);
        self.inv_d.fill(1.0 / d);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::{solver_rng, Stream};

    #[test]
    fn energy_and_force_continuous_across_a_jump() {
        let mut rng = solver_rng(7, Stream::Basins);
        let (mut e0, mut d) = (0.0, 0.7);
        let edge = 0.7;
        let before = energy_and_force(edge - 1e-9 - e0, d);
        let jumps = relocate(edge + 1e-9, &mut e0, &mut d, &mut rng);
        assert_eq!(jumps, 1);
        let after = energy_and_force(edge + 1e-9 - e0, d);
        assert!((before.0 - after.0).abs() < 1e-8, "U jumps: {before:?} {after:?}");
        assert!((before.1 - after.1).abs() < 1e-7, "U' jumps: {before:?} {after:?}");
        assert!((D_MIN..=D_MAX).contains(&d));
        assert!((e0 - (0.7 + d)).abs() < 1e-15);
    }

    #[test]
    fn a_large_step_crosses_several_basins_each_way() {
        let mut rng = solver_rng(1, Stream::Basins);
        let (mut e0, mut d) = (0.0, 0.5);
        let n = relocate(5.0, &mut e0, &mut d, &mut rng);
        assert!(n >= 3, "only {n} jumps for a step of 5");
        assert!((5.0 - e0).abs() <= d);
        let m = relocate(-5.0, &mut e0, &mut d, &mut rng);
        assert!(m >= 5);
        assert!((-5.0 - e0).abs() <= d);
    }

    #[test]
    fn wrapping_keeps_the_half_width_energy_and_force() {
        let mut rng = solver_rng(3, Stream::Basins);
        let mut field = BasinField::new(1, &mut rng);
        let d = field.d()[0];
        for (k, expected) in [(0.3, 0), (1.2, 1), (-2.9, 1), (7.4, 4)] {
            let e = k * d;
            field.e0[0] = 0.0;
            let before = energy_and_force(e - field.e0[0], d);
            let periods = field.wrap(0, e);
            let after = energy_and_force(e - field.e0[0], d);
            assert!((e - field.e0[0]).abs() <= d && field.d()[0] == d, "e {e}: centre {}", field.e0[0]);
            assert!((before.0 - after.0).abs() < 1e-12 && (before.1 - after.1).abs() < 1e-11);
            assert_eq!(periods, expected, "e {e}");
        }
    }

    #[test]
    fn force_is_minus_the_derivative() {
        for &(x, d) in &[(0.1, 0.5), (-0.4, 0.9), (0.7, 0.8)] {
            let h = 1e-6;
            let fd = -(energy(x + h, d) - energy(x - h, d)) / (2.0 * h);
            assert!((fd - force(x, d)).abs() < 1e-7);
        }
    }
}
