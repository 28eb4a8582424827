//! Steady-state scenes: a transient, then an averaging window. Reports the mean stress (or rate
//! under stress control), volume, shear e3 and energy with block-averaging errors, the plastic
//! rate, a stationarity check, and the requested maps; `non_uniform_yielding` adds its
//! non-uniformity numbers and how the spread of accumulated strain depends on the window.

use super::{activity_since, scaled_difference, Fields};
use crate::analysis::{band, fit};
use crate::observe::Observer;
use crate::outcome::{Curve, FieldMap, Scalar, SceneResult};
use crate::params::Drive;
use crate::run::{steps_for, Dynamics, RunError, Runner};
use crate::spec::{MapKind, Point, Protocol, SceneKind};
use crate::stats::{BlockAverager, Estimate};

/// Averages over a window of known length.
pub(crate) struct WindowStats {
    pub stress: BlockAverager,
    pub rate: BlockAverager,
    pub e1: BlockAverager,
    pub e3: BlockAverager,
    energy: BlockAverager,
    every_energy: u64,
    steps: u64,
    pub jumps: u64,
}

impl WindowStats {
    pub fn new(n: u64) -> Self {
        // Energy costs a pass over the sites about as dear as the forces: sample it about a
        // thousand times, and at most every tenth step (samples closer than that are so
        // correlated that they add nothing to the block-averaged estimate).
        let every_energy = n.div_ceil(1000).max(10);
        Self {
            stress: BlockAverager::new(n),
            rate: BlockAverager::new(n),
            e1: BlockAverager::new(n),
            e3: BlockAverager::new(n),
            energy: BlockAverager::new(n / every_energy + 1),
            every_energy,
            steps: 0,
            jumps: 0,
        }
    }

    pub fn push<M: Dynamics>(&mut self, m: &M, s: crate::run::Sample) {
        self.stress.push(s.stress);
        self.rate.push(s.rate);
        self.e1.push(m.mean_e1());
        self.e3.push(m.mean_e3());
        if self.steps % self.every_energy == 0 {
            self.energy.push(m.energy());
        }
        self.steps += 1;
        self.jumps += s.jumps;
    }

    /// The common scalars: `sigma` (or `gd` under stress control), `e1`, `e3` (lattice),
    /// `energy`, `plastic_rate` (jumps per site per unit strain); and stationarity.
    pub fn scalars(&self, drive: Drive, lattice: bool, sites: usize, strain: f64) -> (Vec<Scalar>, Option<bool>) {
        let s = |name: &str, e: Estimate| Scalar::new(name, e.mean, e.error);
        let (mut out, stationary) = match drive {
            Drive::Strain { .. } => (vec![s("sigma", self.stress.estimate())], self.stress.stationary()),
            Drive::Stress { .. } => (vec![s("gd", self.rate.estimate())], self.rate.stationary()),
        };
        out.push(s("e1", self.e1.estimate()));
        if lattice {
            out.push(s("e3", self.e3.estimate()));
        }
        out.push(s("energy", self.energy.estimate()));
        let rate = if strain.abs() > 0.0 { self.jumps as f64 / sites as f64 / strain } else { 0.0 };
        out.push(Scalar::new("plastic_rate", rate, None));
        out.push(Scalar::new("window_strain_done", strain, None));
        (out, stationary)
    }
}

/// Warnings every averaging scene shares.
pub(crate) fn window_warnings(scalars: &[Scalar], stationary: Option<bool>) -> Vec<String> {
    let mut w = Vec::new();
    if stationary == Some(false) {
        w.push(
            "the two halves of the averaging window disagree beyond 3 standard errors: not yet stationary; lengthen the transient".into(),
        );
    }
    if scalars.iter().any(|s| s.error.is_none() && ["sigma", "gd", "e1"].contains(&s.name.as_str())) {
        w.push("window too short for an error estimate".into());
    }
    w
}

pub fn run<M: Dynamics + Fields>(
    model: M,
    point: &Point,
    protocol: &Protocol,
    maps: &[MapKind],
    observer: &mut dyn Observer,
) -> Result<SceneResult, RunError> {
    let (drive, dt) = (model.drive(), model.dt());
    let n_transient = steps_for(protocol.transient, drive, dt);
    let n_window = steps_for(protocol.window, drive, dt).max(1);
    let total = n_transient + n_window;
    let mut runner = Runner::new(model, observer, total, total, point.series_points);
    runner.run("transient", n_transient, |_, _| {})?;
    let start = runner.model.fields().filter(|_| !maps.is_empty()).map(|(_, _, e2, act)| (e2.to_vec(), act.to_vec()));
    let start_strain = runner.model.strain();
    let mut stats = WindowStats::new(n_window);
    // Non-uniform yielding also snapshots e2 at 1/16, 1/8, ..., 1 of the window, to see whether the
    // spread of accumulated strain dies out with the window (uniform flow) or persists.
    let nested = point.scene == SceneKind::NonUniformYielding && start.is_some();
    let marks: Vec<u64> =
        if nested { NESTED_WINDOWS.iter().map(|d| (n_window / d).max(1)).collect() } else { vec![n_window] };
    let mut snapshots = Vec::new();
    let mut done = 0;
    for mark in marks {
        runner.run("window", mark - done, |m, s| stats.push(m, s))?;
        done = mark;
        if let (true, Some((_, _, e2, _))) = (nested, runner.model.fields()) {
            snapshots.push((runner.model.strain() - start_strain, e2.to_vec()));
        }
    }
    runner.flush_row();
    let strain = runner.model.strain() - start_strain;
    let fields = runner.model.fields();
    let sites = fields.map_or(1, |(l, ..)| l * l);
    let (mut scalars, stationary) = stats.scalars(drive, fields.is_some(), sites, strain);
    let mut out_maps = Vec::new();
    let mut curves = Vec::new();
    if let (Some((l, e1, e2, activity)), Some((e2_start, act_start))) = (fields, start) {
        let norm = if strain.abs() > 0.0 { 1.0 / strain } else { 1.0 };
        for kind in maps {
            let values = match kind {
                MapKind::AccumulatedE2 => scaled_difference(e2, &e2_start, norm),
                MapKind::E1 => e1.to_vec(),
                MapKind::Activity => activity_since(activity, &act_start),
            };
            out_maps.push(FieldMap { name: kind.name().to_string(), l, values });
        }
        if point.scene == SceneKind::NonUniformYielding {
            scalars.extend(non_uniformity(&out_maps));
            let (exponent, curve) = persistence(&snapshots, &e2_start);
            scalars.extend(exponent);
            curves.push(curve);
        }
    }
    let warnings = window_warnings(&scalars, stationary);
    Ok(SceneResult {
        scalars,
        stationary,
        warnings,
        steps: total,
        series: std::mem::take(&mut runner.rows),
        maps: out_maps,
        curves,
    })
}

/// Divisors of the window at which non-uniform yielding snapshots e2 (nested windows from its start).
const NESTED_WINDOWS: [u64; 5] = [16, 8, 4, 2, 1];

/// How the spread of accumulated strain depends on the window `w`: `CV(w) ~ w^-nu`. Uniform flow
/// accumulates independent plastic events, so its spread grows as `sqrt(w)` against a mean `w`
/// and `nu >= 1/2`; strain that localises in persistent regions keeps its spread, `nu ~ 0`.
/// Returns `strain_cv_exponent` (`nu`, with the fit's error) and the curve `CV(w)`.
fn persistence(snapshots: &[(f64, Vec<f64>)], e2_start: &[f64]) -> (Option<Scalar>, Curve) {
    let points: Vec<[f64; 2]> = snapshots
        .iter()
        .filter(|(w, _)| *w > 0.0)
        .map(|(w, e2)| [*w, band::coefficient_of_variation(&scaled_difference(e2, e2_start, 1.0 / w))])
        .collect();
    let exponent = fit::power_law(&points).map(|l| Scalar::new("strain_cv_exponent", -l.slope, Some(l.slope_err)));
    let curve = Curve { name: "strain_cv_by_window".into(), x: "window_strain".into(), y: "strain_cv".into(), points };
    (exponent, curve)
}

/// Fig. 7's numbers: the fraction of sites with no plastic event in the window, the spread of
/// accumulated strain (coefficient of variation; 0 for perfectly uniform flow), its participation
/// fraction, and the correlation of accumulated strain with the final volume field.
fn non_uniformity(maps: &[FieldMap]) -> Vec<Scalar> {
    let get = |name: &str| maps.iter().find(|m| m.name == name).map(|m| m.values.as_slice());
    let mut out = Vec::new();
    if let Some(act) = get("activity") {
        out.push(Scalar::new("frozen_fraction", band::frozen_fraction(act), None));
    }
    if let Some(acc) = get("accumulated_e2") {
        out.push(Scalar::new("strain_cv", band::coefficient_of_variation(acc), None));
        out.push(Scalar::new("strain_participation", band::participation(acc), None));
        if let Some(e1) = get("e1") {
            out.push(Scalar::new("strain_e1_correlation", band::correlation(acc, e1), None));
        }
    }
    out
}
