//! The one-site model (MODEL.md §1): volume `e1` and shear `e2` of a single element,
//! overdamped, driven through a spring (strain control) or by a constant stress.
//!
//! ```text
//! de1/dt = -dV/de1 - p
//! de2/dt = -dV/de2 + k (gd t - e2)      (strain control; sigma = k (gd t - e2))
//! de2/dt = -dV/de2 + sigma              (stress control; the rate is measured)
//! V = B/2 e1^2 + A(e1) U2(e2),  A = 1 - tanh(alpha e1)
//! ```
//!
//! The arithmetic of a step is written once, for one *lane* (`Lane`, `LaneState`,
//! `advance`): branch-free, with the polynomial `sin`/`cos`/`tanh` of [`crate::forces`].
//! [`OneSite::step`] runs it on one lane, [`batch::OneSiteBatch`] on many in lockstep, so a point
//! gives the same bits alone or in any lane of any batch.

use std::f64::consts::PI;

use crate::basins;
use crate::coupling::Coupling;
use crate::forces::{amplitude_and_slope, basin_energy_and_force, round_fast};
use crate::integrator::Integrator;
use crate::lattice::StepError;
use crate::params::{limits, one_site_dt_bound, positive, Drive, Dt, Material, ParamError};
use crate::potential::PotentialKind;
use crate::rng::{solver_rng, SolverRng, Stream};

pub mod batch;
mod state;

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
    /// The smooth or cuspy potential's strain crossed into a neighbouring basin of `U2` (past
    /// `e2 = pi` mod `2 pi`, or a half-integer): a slip of its stick-slip cycle. (The stochastic
    /// potential's slips are its basin jumps, counted by [`relocate`].)
    pub slipped: bool,
}

/// A lane's constants: everything [`advance`] needs besides the state, as plain numbers so that
/// [`batch::OneSiteBatch`] can hold them as arrays. One model is one lane; the batch runs the
/// same arithmetic on many, which is what makes a point's bits independent of its batch.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Lane {
    pub coupling: Coupling,
    pub p: f64,
    pub strain_control: bool,
    pub k: f64,
    pub gd: f64,
    pub sigma: f64,
    pub dt: f64,
    pub cuspy: bool,
    pub heun: bool,
}

impl Lane {
    fn new(params: &OneSiteParams) -> Self {
        let (strain_control, gd, sigma) = match params.drive {
            Drive::Strain { gd } => (true, gd, 0.0),
            Drive::Stress { sigma } => (false, 0.0, sigma),
        };
        Self {
            coupling: params.material.coupling,
            p: params.material.p,
            strain_control,
            k: params.k,
            gd,
            sigma,
            dt: params.dt.get(),
            cuspy: params.potential == PotentialKind::Cuspy,
            heun: params.integrator == Integrator::Heun,
        }
    }
}

/// A lane's state. The shear potential is always a cosine basin `1 - cos(pi (e2 - e0) / D)`
/// evaluated by the polynomials of [`crate::forces`]: the stochastic potential's current basin,
/// or for the smooth one the fixed basin `e0 = 0`, `D = pi`, which is `1 - cos e2`, with an
/// infinite `reach` so it never moves. (The cuspy potential is selected instead of it.)
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct LaneState {
    pub e1: f64,
    pub e2: f64,
    pub t: f64,
    pub e0: f64,
    pub inv_d: f64,
    /// The basin's half-width `D` for the stochastic potential (the strain relocates it beyond
    /// `|e2 - e0| > D`), infinite for the others.
    pub reach: f64,
}

impl LaneState {
    /// `e1 = e2 = 0`, `t = 0`, in a basin centred at 0 (its half-width drawn from `rng`).
    fn new(kind: PotentialKind, rng: &mut SolverRng) -> Self {
        let (inv_d, reach) = match kind {
            PotentialKind::Smooth | PotentialKind::Cuspy => (1.0 / PI, f64::INFINITY),
            PotentialKind::Stochastic => {
                let d = basins::draw_half_width(rng);
                (1.0 / d, d)
            }
        };
        Self { e1: 0.0, e2: 0.0, t: 0.0, e0: 0.0, inv_d, reach }
    }
}

/// Which fixed basin of `U2` the strain `e2` lies in, for the smooth (`1 - cos e2`: period
/// `2 pi`) and the cuspy (period 1) potentials: `round(e2 / period)`.
#[inline(always)]
fn fixed_basin(lane: &Lane, e2: f64) -> f64 {
    let per_period = if lane.cuspy { 1.0 } else { 0.5 / PI };
    round_fast(e2 * per_period)
}

/// `(U2(e2), -U2'(e2))`. Both candidates are computed and one selected, so a loop over lanes of
/// mixed potentials has no branch.
#[inline(always)]
fn shear(lane: &Lane, e2: f64, e0: f64, inv_d: f64) -> (f64, f64) {
    let (u_basin, f_basin) = basin_energy_and_force(e2 - e0, inv_d);
    let y = e2 - round_fast(e2);
    if lane.cuspy {
        (0.5 * y * y, -y)
    } else {
        (u_basin, f_basin)
    }
}

/// Rates `(de1/dt, de2/dt)` and the stress at `(e1, e2, t)` in the basin of `s`.
#[inline(always)]
fn rates(lane: &Lane, s: &LaneState, e1: f64, e2: f64, t: f64) -> (f64, f64, f64) {
    let (u2, f2) = shear(lane, e2, s.e0, s.inv_d);
    let (amp, slope) = amplitude_and_slope(&lane.coupling, e1);
    let r1 = -lane.coupling.b * e1 + slope * u2 - lane.p;
    let spring = lane.k * (lane.gd * t - e2);
    let stress = if lane.strain_control { spring } else { lane.sigma };
    (r1, amp * f2 + stress, stress)
}

/// One step of the lane, but for the basin relocation: returns the sample and whether the
/// strain left its basin (then [`relocate`] must follow). `second_stage` evaluates Heun's
/// predictor, used by Heun lanes only: an Euler lane gives the same bits either way.
#[inline(always)]
pub(crate) fn advance(lane: &Lane, s: &mut LaneState, second_stage: bool) -> (StepSample, bool) {
    let dt = lane.dt;
    let basin = fixed_basin(lane, s.e2);
    let (r1, r2, stress) = rates(lane, s, s.e1, s.e2, s.t);
    let (mut d1, mut d2) = (r1, r2);
    if second_stage {
        let (q1, q2, _) = rates(lane, s, s.e1 + dt * r1, s.e2 + dt * r2, s.t + dt);
        let (h1, h2) = (0.5 * (r1 + q1), 0.5 * (r2 + q2));
        if lane.heun {
            (d1, d2) = (h1, h2);
        }
    }
    s.e1 += dt * d1;
    s.e2 += dt * d2;
    s.t += dt;
    let left = (s.e2 - s.e0).abs() > s.reach;
    // The fixed basins of the deterministic potentials have an infinite reach.
    let slipped = s.reach == f64::INFINITY && fixed_basin(lane, s.e2) != basin;
    (StepSample { stress, rate: r2, slipped }, left)
}

crate::simd::dispatch! {
    /// [`advance`] for a model on its own, through the copy with hardware fused multiply-add
    /// (the baseline's `mul_add` is a libm call, which made a lone model three times slower).
    fn advance_one(lane: &Lane, s: &mut LaneState, second_stage: bool) -> (StepSample, bool) => advance
}

/// Moves the stochastic basin of `s` until `e2` lies inside it; returns the jumps made. (A
/// non-finite strain is left alone: the step's check reports it.)
#[inline(never)]
pub(crate) fn relocate(s: &mut LaneState, rng: &mut SolverRng) -> u32 {
    if !s.e2.is_finite() {
        return 0;
    }
    let jumps = basins::relocate(s.e2, &mut s.e0, &mut s.reach, rng);
    s.inv_d = 1.0 / s.reach;
    jumps
}

/// Local energy `V(e1, e2)` of the lane's state (without the spring or the pressure work).
pub(crate) fn energy(lane: &Lane, s: &LaneState) -> f64 {
    let (u2, _) = shear(lane, s.e2, s.e0, s.inv_d);
    let (amp, _) = amplitude_and_slope(&lane.coupling, s.e1);
    0.5 * lane.coupling.b * s.e1 * s.e1 + amp * u2
}

/// The error of a step that produced a non-finite strain, if it did.
pub(crate) fn check_finite(s: &LaneState, dt: f64) -> Result<(), StepError> {
    if s.e1.is_finite() && s.e2.is_finite() {
        return Ok(());
    }
    let field = if s.e1.is_finite() { "e2" } else { "e1" };
    Err(StepError::NonFinite { field, t: s.t, step: (s.t / dt) as u64, i: 0, j: 0 })
}

/// The one-site model and its state.
#[derive(Debug, Clone)]
pub struct OneSite {
    params: OneSiteParams,
    pub(crate) lane: Lane,
    pub(crate) state: LaneState,
    rng: SolverRng,
    /// Slips so far: the stochastic potential's basin jumps, or the deterministic potentials'
    /// crossings into a neighbouring basin ([`StepSample::slipped`]).
    pub jumps: u64,
}

impl OneSite {
    /// Starts at `e1 = e2 = 0`, `t = 0`, in a basin centred at 0.
    pub fn new(params: OneSiteParams, seed: u64) -> Self {
        let mut rng = solver_rng(seed, Stream::Basins);
        let state = LaneState::new(params.potential, &mut rng);
        Self { params, lane: Lane::new(&params), state, rng, jumps: 0 }
    }

    pub fn params(&self) -> &OneSiteParams {
        &self.params
    }

    /// Volume strain.
    pub fn e1(&self) -> f64 {
        self.state.e1
    }

    /// Shear strain.
    pub fn e2(&self) -> f64 {
        self.state.e2
    }

    /// Time elapsed.
    pub fn t(&self) -> f64 {
        self.state.t
    }

    /// Puts the element at `(e1, e2)` (the basin stays where it is), for tests and probes.
    pub fn set_strains(&mut self, e1: f64, e2: f64) {
        (self.state.e1, self.state.e2) = (e1, e2);
    }

    /// Advances one step of `dt`.
    #[inline]
    pub fn step(&mut self) -> StepSample {
        let (sample, left) = advance_one(&self.lane, &mut self.state, self.lane.heun);
        self.jumps += u64::from(sample.slipped);
        if left {
            self.jumps += u64::from(relocate(&mut self.state, &mut self.rng));
        }
        sample
    }

    /// The imposed (strain control) or accumulated (stress control) shear strain.
    pub fn strain(&self) -> f64 {
        strain(&self.lane, &self.state)
    }

    /// Local energy `V(e1, e2)` (without the spring or the pressure work).
    pub fn energy(&self) -> f64 {
        energy(&self.lane, &self.state)
    }

    /// `(-dV/de1, -dV/de2)` at the current state, without drive or pressure (for tests).
    pub fn local_forces(&self) -> (f64, f64) {
        let s = &self.state;
        let (u2, f2) = shear(&self.lane, s.e2, s.e0, s.inv_d);
        let (amp, slope) = amplitude_and_slope(&self.lane.coupling, s.e1);
        (-self.lane.coupling.b * s.e1 + slope * u2, amp * f2)
    }

    /// Checks the state after a step.
    pub(crate) fn check_finite(&self) -> Result<(), StepError> {
        check_finite(&self.state, self.lane.dt)
    }
}

/// The imposed (strain control) or accumulated (stress control) shear strain of a lane.
pub(crate) fn strain(lane: &Lane, s: &LaneState) -> f64 {
    if lane.strain_control {
        lane.gd * s.t
    } else {
        s.e2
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
            let v = |m: &mut OneSite, a: f64, b: f64| { m.set_strains(a, b); m.energy() };
            let g1 = -(v(&mut m, e1 + h, e2) - v(&mut m, e1 - h, e2)) / (2.0 * h);
            let g2 = -(v(&mut m, e1, e2 + h) - v(&mut m, e1, e2 - h)) / (2.0 * h);
            m.set_strains(e1, e2);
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
        assert_eq!(m.e1(), 0.0);
        assert!(m.e2() > 0.0);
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
