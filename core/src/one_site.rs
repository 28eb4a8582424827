//! The one-site model (MODEL.md §1): volume `e1` and shear `e2` of a single element,
//! overdamped, driven through a spring (strain control) or by a constant stress.
//!
//! ```text
//! de1/dt = -dV/de1 - p
//! de2/dt = -dV/de2 + k (gd t - e2)      (strain control; sigma = k (gd t - e2))
//! de2/dt = -dV/de2 + sigma              (stress control; the rate is measured)
//! V = B/2 e1^2 + A(e1) U2(e2),  A = 1 - tanh(alpha e1)
//! ```

use crate::integrator::Integrator;
use crate::params::{limits, one_site_dt_bound, positive, Drive, Dt, Material, ParamError};
use crate::potential::{Potential, PotentialKind};
use crate::rng::{solver_rng, SolverRng, Stream};

/// Validated parameters of a one-site run.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OneSiteParams {
    pub material: Material,
    pub potential: PotentialKind,
    pub drive: Drive,
    /// Spring stiffness for strain control (unused under stress control).
    pub k: f64,
    pub dt: Dt,
    pub integrator: Integrator,
}

impl OneSiteParams {
    pub fn new(
        material: Material,
        potential: PotentialKind,
        drive: Drive,
        k: f64,
        dt: f64,
        integrator: Integrator,
    ) -> Result<Self, ParamError> {
        let k = positive("k", k, limits::K_MAX)?;
        let c = material.coupling;
        let spring = if matches!(drive, Drive::Strain { .. }) { k } else { 0.0 };
        let bound = one_site_dt_bound(c.b, c.alpha, potential.bounds(), spring);
        let dt = Dt::new(dt, bound)?;
        Ok(Self { material, potential, drive, k, dt, integrator })
    }
}

/// What one step measured, at the state the step started from.
#[derive(Debug, Clone, Copy)]
pub struct StepSample {
    /// Stress: the spring force under strain control, `sigma` under stress control.
    pub stress: f64,
    /// Shear strain rate `de2/dt`.
    pub rate: f64,
}

/// The one-site model and its state.
#[derive(Debug, Clone)]
pub struct OneSite {
    params: OneSiteParams,
    pub e1: f64,
    pub e2: f64,
    /// Time elapsed.
    pub t: f64,
    potential: Potential,
    rng: SolverRng,
    /// Basin jumps so far (stochastic potential only).
    pub jumps: u64,
}

impl OneSite {
    /// Starts at `e1 = e2 = 0`, `t = 0`, in a basin centred at 0.
    pub fn new(params: OneSiteParams, seed: u64) -> Self {
        let mut rng = solver_rng(seed, Stream::Basins);
        let potential = Potential::new(params.potential, &mut rng);
        Self { params, e1: 0.0, e2: 0.0, t: 0.0, potential, rng, jumps: 0 }
    }

    pub fn params(&self) -> &OneSiteParams {
        &self.params
    }

    /// Rates `(de1/dt, de2/dt)` and the stress, at state `(e1, e2)` and time `t`.
    #[inline]
    fn rates(&self, e1: f64, e2: f64, t: f64) -> (f64, f64, f64) {
        let c = self.params.material.coupling;
        let (u2, f2) = self.potential.energy_and_force(e2);
        let (amp, slope) = c.amplitude_and_slope(e1);
        let r1 = -c.b * e1 + slope * u2 - self.params.material.p;
        let stress = match self.params.drive {
            Drive::Strain { gd } => self.params.k * (gd * t - e2),
            Drive::Stress { sigma } => sigma,
        };
        (r1, amp * f2 + stress, stress)
    }

    /// Advances one step of `dt`.
    #[inline]
    pub fn step(&mut self) -> StepSample {
        let dt = self.params.dt.get();
        let (r1, r2, stress) = self.rates(self.e1, self.e2, self.t);
        let (d1, d2) = match self.params.integrator {
            Integrator::Euler => (r1, r2),
            Integrator::Heun => {
                let (s1, s2, _) = self.rates(self.e1 + dt * r1, self.e2 + dt * r2, self.t + dt);
                (0.5 * (r1 + s1), 0.5 * (r2 + s2))
            }
        };
        self.e1 += dt * d1;
        self.e2 += dt * d2;
        self.t += dt;
        self.jumps += u64::from(self.potential.settle(self.e2, &mut self.rng));
        StepSample { stress, rate: r2 }
    }

    /// The imposed (strain control) or accumulated (stress control) shear strain.
    pub fn strain(&self) -> f64 {
        match self.params.drive {
            Drive::Strain { gd } => gd * self.t,
            Drive::Stress { .. } => self.e2,
        }
    }

    /// Local energy `V(e1, e2)` (without the spring or the pressure work).
    pub fn energy(&self) -> f64 {
        let c = self.params.material.coupling;
        let (u2, _) = self.potential.energy_and_force(self.e2);
        0.5 * c.b * self.e1 * self.e1 + c.amplitude(self.e1) * u2
    }

    /// `(-dV/de1, -dV/de2)` at the current state, without drive or pressure (for tests).
    pub fn local_forces(&self) -> (f64, f64) {
        let c = self.params.material.coupling;
        let (u2, f2) = self.potential.energy_and_force(self.e2);
        (c.volume_force(self.e1, u2, 0.0), c.amplitude(self.e1) * f2)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn params(kind: PotentialKind, alpha: f64) -> OneSiteParams {
        let m = Material::new(alpha, 1.0, 0.0).unwrap();
        OneSiteParams::new(m, kind, Drive::strain(0.1).unwrap(), 0.1, 0.01, Integrator::Euler).unwrap()
    }

    proptest! {
        #[test]
        fn forces_are_minus_the_gradient(e1 in -3.0f64..3.0, e2 in -0.45f64..0.45, alpha in -1.0f64..1.0,
                                         kind in prop_oneof![Just(PotentialKind::Smooth), Just(PotentialKind::Cuspy), Just(PotentialKind::Stochastic)]) {
            let mut m = OneSite::new(params(kind, alpha), 3);
            let h = 1e-6;
            let v = |m: &mut OneSite, a: f64, b: f64| { m.e1 = a; m.e2 = b; m.energy() };
            let g1 = -(v(&mut m, e1 + h, e2) - v(&mut m, e1 - h, e2)) / (2.0 * h);
            let g2 = -(v(&mut m, e1, e2 + h) - v(&mut m, e1, e2 - h)) / (2.0 * h);
            m.e1 = e1; m.e2 = e2;
            let (f1, f2) = m.local_forces();
            prop_assert!((f1 - g1).abs() < 1e-6 * (1.0 + g1.abs()), "f1 {f1} fd {g1}");
            prop_assert!((f2 - g2).abs() < 1e-6 * (1.0 + g2.abs()), "f2 {f2} fd {g2}");
        }
    }

    #[test]
    fn alpha_zero_keeps_volume_exactly_zero() {
        let mut m = OneSite::new(params(PotentialKind::Smooth, 0.0), 1);
        for _ in 0..100_000 {
            m.step();
        }
        assert_eq!(m.e1, 0.0);
        assert!(m.e2 > 0.0);
    }

    #[test]
    fn unstable_dt_is_refused() {
        let m = Material::new(0.0, 1.0, 0.0).unwrap();
        let e =
            OneSiteParams::new(m, PotentialKind::Stochastic, Drive::strain(0.1).unwrap(), 0.1, 0.05, Integrator::Euler)
                .unwrap_err();
        assert_eq!(e.field, "dt");
    }
}
