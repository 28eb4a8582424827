//! Many one-site models stepped in lockstep: one *lane* per model, every constant and state
//! variable an array over lanes (struct of arrays), so the step's loop over lanes is branch-free
//! and compiles to packed instructions.
//!
//! Each lane runs exactly the arithmetic of [`OneSite::step`] (`advance`), so a model
//! gives the same bits in any lane of any batch as alone. The rare stochastic basin relocation,
//! which draws random numbers from the lane's own stream, is a scalar fix-up pass over the lanes
//! the vector pass flagged, as in the lattice.
//!
//! Lanes are added with [`OneSiteBatch::push`] and removed with [`OneSiteBatch::swap_remove`],
//! which keeps the live lanes contiguous: a finished model costs nothing.

use super::{advance, relocate, Lane, LaneState, OneSite, StepSample};
use crate::coupling::Coupling;
use crate::rng::SolverRng;

/// What one step of a lane measured (the lane's [`crate::run::Sample`] before the state check).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LaneSample {
    pub stress: f64,
    pub rate: f64,
    /// Slips during the step (basin jumps, or crossings into a neighbouring fixed basin).
    pub jumps: u32,
}

/// N one-site models in structure-of-arrays layout.
#[derive(Debug, Clone, Default)]
pub struct OneSiteBatch {
    // Constants of each lane (the fields of `Lane`).
    alpha: Vec<f64>,
    b: Vec<f64>,
    p: Vec<f64>,
    strain_control: Vec<bool>,
    k: Vec<f64>,
    gd: Vec<f64>,
    sigma: Vec<f64>,
    dt: Vec<f64>,
    cuspy: Vec<bool>,
    heun: Vec<bool>,
    // State (the fields of `LaneState`).
    e1: Vec<f64>,
    e2: Vec<f64>,
    t: Vec<f64>,
    e0: Vec<f64>,
    inv_d: Vec<f64>,
    reach: Vec<f64>,
    rng: Vec<SolverRng>,
    // The last step's measurements, and its flags for the fix-up pass.
    stress: Vec<f64>,
    rate: Vec<f64>,
    left: Vec<bool>,
    jumps: Vec<u32>,
    /// Lanes integrating with Heun: the predictor stage runs only when there is one.
    heun_lanes: usize,
}

impl OneSiteBatch {
    /// An empty batch with room for `lanes` lanes.
    pub fn with_capacity(lanes: usize) -> Self {
        let f = || Vec::with_capacity(lanes);
        let b = || Vec::with_capacity(lanes);
        Self {
            alpha: f(),
            b: f(),
            p: f(),
            strain_control: b(),
            k: f(),
            gd: f(),
            sigma: f(),
            dt: f(),
            cuspy: b(),
            heun: b(),
            e1: f(),
            e2: f(),
            t: f(),
            e0: f(),
            inv_d: f(),
            reach: f(),
            rng: Vec::with_capacity(lanes),
            stress: f(),
            rate: f(),
            left: b(),
            jumps: Vec::with_capacity(lanes),
            heun_lanes: 0,
        }
    }

    /// Number of lanes.
    pub fn len(&self) -> usize {
        self.e1.len()
    }

    pub fn is_empty(&self) -> bool {
        self.e1.is_empty()
    }

    /// Adds `model` (in whatever state it is) as the last lane; returns its index.
    pub fn push(&mut self, model: OneSite) -> usize {
        let OneSite { lane, state, rng, .. } = model;
        self.alpha.push(lane.coupling.alpha);
        self.b.push(lane.coupling.b);
        self.p.push(lane.p);
        self.strain_control.push(lane.strain_control);
        self.k.push(lane.k);
        self.gd.push(lane.gd);
        self.sigma.push(lane.sigma);
        self.dt.push(lane.dt);
        self.cuspy.push(lane.cuspy);
        self.heun.push(lane.heun);
        self.heun_lanes += usize::from(lane.heun);
        self.e1.push(state.e1);
        self.e2.push(state.e2);
        self.t.push(state.t);
        self.e0.push(state.e0);
        self.inv_d.push(state.inv_d);
        self.reach.push(state.reach);
        self.rng.push(rng);
        self.stress.push(0.0);
        self.rate.push(0.0);
        self.left.push(false);
        self.jumps.push(0);
        self.len() - 1
    }

    /// Removes lane `i`; the last lane takes its index.
    pub fn swap_remove(&mut self, i: usize) {
        self.heun_lanes -= usize::from(self.heun[i]);
        for v in [
            &mut self.alpha,
            &mut self.b,
            &mut self.p,
            &mut self.k,
            &mut self.gd,
            &mut self.sigma,
            &mut self.dt,
            &mut self.e1,
            &mut self.e2,
            &mut self.t,
            &mut self.e0,
            &mut self.inv_d,
            &mut self.reach,
            &mut self.stress,
            &mut self.rate,
        ] {
            v.swap_remove(i);
        }
        for v in [&mut self.strain_control, &mut self.cuspy, &mut self.heun, &mut self.left] {
            v.swap_remove(i);
        }
        self.rng.swap_remove(i);
        self.jumps.swap_remove(i);
    }

    /// Lane `i`'s state after the last step.
    pub(crate) fn state(&self, i: usize) -> LaneState {
        LaneState {
            e1: self.e1[i],
            e2: self.e2[i],
            t: self.t[i],
            e0: self.e0[i],
            inv_d: self.inv_d[i],
            reach: self.reach[i],
        }
    }

    /// What the last step measured in lane `i`.
    pub fn sample(&self, i: usize) -> LaneSample {
        LaneSample { stress: self.stress[i], rate: self.rate[i], jumps: self.jumps[i] }
    }

    /// Volume strain of lane `i`.
    pub fn e1(&self, i: usize) -> f64 {
        self.e1[i]
    }

    /// Shear strain of lane `i`.
    pub fn e2(&self, i: usize) -> f64 {
        self.e2[i]
    }

    /// Advances every lane by one step of its own `dt`.
    pub fn step(&mut self) {
        let second_stage = self.heun_lanes > 0;
        vector_pass(self, second_stage);
        for i in 0..self.len() {
            if self.left[i] {
                let mut s = self.state(i);
                self.jumps[i] = relocate(&mut s, &mut self.rng[i]);
                (self.e0[i], self.inv_d[i], self.reach[i]) = (s.e0, s.inv_d, s.reach);
            }
        }
    }
}

crate::simd::dispatch! {
    /// The branch-free pass: [`advance`] on every lane, flags for the fix-up; Heun's predictor
    /// only if `second_stage` (loop-invariant, so the compiler keeps two loops).
    fn vector_pass(batch: &mut OneSiteBatch, second_stage: bool) => vector_pass_body
}

#[inline(always)]
fn vector_pass_body(batch: &mut OneSiteBatch, second_stage: bool) {
    let n = batch.len();
    // Equal lengths up front let the compiler drop the bounds checks and vectorise.
    let (alpha, b, p, k, gd, sigma, dt) = (
        &batch.alpha[..n],
        &batch.b[..n],
        &batch.p[..n],
        &batch.k[..n],
        &batch.gd[..n],
        &batch.sigma[..n],
        &batch.dt[..n],
    );
    let (strain_control, cuspy, heun) = (&batch.strain_control[..n], &batch.cuspy[..n], &batch.heun[..n]);
    let (e1, e2, t) = (&mut batch.e1[..n], &mut batch.e2[..n], &mut batch.t[..n]);
    let (e0, inv_d, reach) = (&batch.e0[..n], &batch.inv_d[..n], &batch.reach[..n]);
    let (stress, rate, left) = (&mut batch.stress[..n], &mut batch.rate[..n], &mut batch.left[..n]);
    let jumps = &mut batch.jumps[..n];
    for i in 0..n {
        let lane = Lane {
            coupling: Coupling { alpha: alpha[i], b: b[i] },
            p: p[i],
            strain_control: strain_control[i],
            k: k[i],
            gd: gd[i],
            sigma: sigma[i],
            dt: dt[i],
            cuspy: cuspy[i],
            heun: heun[i],
        };
        let mut s = LaneState { e1: e1[i], e2: e2[i], t: t[i], e0: e0[i], inv_d: inv_d[i], reach: reach[i] };
        let (StepSample { stress: st, rate: r, slipped }, l) = advance(&lane, &mut s, second_stage);
        (e1[i], e2[i], t[i]) = (s.e1, s.e2, s.t);
        (stress[i], rate[i], left[i], jumps[i]) = (st, r, l, u32::from(slipped));
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::integrator::Integrator;
    use crate::one_site::OneSiteParams;
    use crate::params::{Drive, Material};
    use crate::potential::PotentialKind;

    fn model(i: u64) -> OneSite {
        let kinds = [PotentialKind::Smooth, PotentialKind::Cuspy, PotentialKind::Stochastic];
        let m = Material::new(-0.5 + 0.2 * (i % 6) as f64, 1.0 + (i % 3) as f64, 0.1 * (i % 4) as f64).unwrap();
        let drive =
            if i % 5 == 4 { Drive::stress(0.9).unwrap() } else { Drive::strain(0.05 * (1 + i % 7) as f64).unwrap() };
        let integrator = if i % 2 == 0 { Integrator::Euler } else { Integrator::Heun };
        let params = OneSiteParams::new(m, kinds[(i % 3) as usize], drive, 1.0, 0.01, integrator).unwrap();
        OneSite::new(params, i)
    }

    /// Every lane follows its model's solo trajectory bit for bit, across removals that move
    /// lanes to other indices, with Euler and Heun lanes mixed, under every vector copy.
    #[test]
    fn lanes_follow_their_solo_runs_exactly() {
        for isa in crate::simd::Isa::available() {
            crate::simd::with_isa(isa, lanes_follow_their_solo_runs);
        }
    }

    fn lanes_follow_their_solo_runs() {
        let mut solo: Vec<OneSite> = (0..11).map(model).collect();
        let mut batch = OneSiteBatch::with_capacity(11);
        let mut ids: Vec<usize> = (0..11).collect();
        for m in &solo {
            batch.push(m.clone());
        }
        for step in 0..20_000 {
            if step % 5000 == 4999 {
                batch.swap_remove(1);
                ids.swap_remove(1);
            }
            batch.step();
            let samples: Vec<(StepSample, u64)> = solo
                .iter_mut()
                .map(|m| {
                    let before = m.jumps;
                    (m.step(), m.jumps - before)
                })
                .collect();
            for (lane, &id) in ids.iter().enumerate() {
                let (want, jumps) = samples[id];
                let got = batch.sample(lane);
                assert_eq!((got.stress.to_bits(), got.rate.to_bits()), (want.stress.to_bits(), want.rate.to_bits()));
                assert_eq!(u64::from(got.jumps), jumps);
                assert_eq!(batch.state(lane), solo[id].state, "model {id} at step {step}");
            }
        }
        let jumps: u64 = solo.iter().map(|m| m.jumps).sum();
        assert!(jumps > 10, "the stochastic lanes relocated their basins ({jumps} jumps)");
    }
}
