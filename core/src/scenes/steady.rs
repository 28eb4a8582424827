//! Steady-state scenes: the steady state reached (a transient given, or detected) and averaged
//! (over a fixed window, or until the targets are met), by the replicas together
//! ([`super::averaging`]). Reports the mean stress (or rate under stress control), volume, shear
//! e3 and energy with errors that include the replicas' spread, the plastic rate, how the steady
//! state was reached, and the requested maps (of replica 0, over the fixed window);
//! `non_uniform_yielding` adds its non-uniformity numbers and how the spread of accumulated
//! strain depends on the window.

use super::averaging::Averager;
use super::{activity_since, scaled_difference, Fields};
use crate::analysis::{band, fit};
use crate::observe::Observer;
use crate::outcome::{Curve, FieldMap, Scalar, SceneResult};
use crate::params::Drive;
use crate::scenes::runner::{steps_for, Dynamics, Resume, RunError, Runner};
use crate::snapshot::{Reader, SnapshotError, Writer};
use crate::spec::{MapKind, Point, Protocol, SceneKind, Span};

/// Steps a plan expects for `protocol` before it knows how long its search lasts: the first run
/// (or the given spans) and a fixed window after it.
pub(crate) fn first_plan(protocol: &Protocol, steps: impl Fn(Span) -> u64) -> u64 {
    match (protocol.transient, protocol.window) {
        (Some(t), Some(w)) => steps(t) + steps(w),
        (_, w) => steps(protocol.first_run) + w.map_or(0, &steps),
    }
}

/// What the scene keeps of its window beside the averager, saved in its snapshots.
#[derive(Debug, Default)]
struct Kept {
    /// The window has been opened.
    opened: bool,
    /// Replica 0's e2 and jump counts when the window opened (when maps are asked for).
    start: Option<(Vec<f64>, Vec<u32>)>,
    start_strain: f64,
    /// Non-uniform yielding: e2 at the nested windows' ends, with their strains.
    snapshots: Vec<(f64, Vec<f64>)>,
}

impl Kept {
    fn save(&self) -> Vec<u8> {
        let mut w = Writer::new();
        w.u32(u32::from(self.opened));
        match &self.start {
            Some((e2, activity)) => {
                w.u32(1);
                w.f64s(e2);
                w.u32s(activity);
            }
            None => w.u32(0),
        }
        w.f64(self.start_strain);
        w.u64(self.snapshots.len() as u64);
        for (strain, e2) in &self.snapshots {
            w.f64(*strain);
            w.f64s(e2);
        }
        w.into_payload()
    }

    fn restore(bytes: &[u8]) -> Result<Self, SnapshotError> {
        let mut r = Reader::new(bytes);
        let opened = r.u32()? != 0;
        let start = match r.u32()? {
            0 => None,
            _ => Some((r.f64s()?, r.u32s()?)),
        };
        let start_strain = r.f64()?;
        let n = r.u64()?;
        let snapshots = (0..n).map(|_| Ok((r.f64()?, r.f64s()?))).collect::<Result<_, SnapshotError>>()?;
        r.finish()?;
        Ok(Self { opened, start, start_strain, snapshots })
    }
}

pub fn run<M: Dynamics + Fields>(
    models: Vec<M>,
    point: &Point,
    protocol: &Protocol,
    maps: &[MapKind],
    observer: &mut dyn Observer,
    resume: Resume<'_>,
) -> Result<SceneResult, RunError> {
    let (drive, dt, periodic) = (models[0].drive(), models[0].dt(), models[0].periodic());
    let steps = |sp: Span| steps_for(sp, drive, dt);
    let plan = first_plan(protocol, steps);
    let replicas = models.len();
    // A chained point (`start_from`) starts from its predecessor's state: its series count
    // strain from its own start, its ageing from the lattice's (the chain's) start.
    let age = match drive {
        Drive::Strain { .. } => models[0].strain(),
        Drive::Stress { .. } => models[0].time(),
    };
    let mut runner = Runner::new(models, observer, plan, plan, point.series_points);
    runner.strain_origin = runner.model().strain();
    let mut avg = Averager::new(protocol, drive, dt, replicas).aged(age).periodic(periodic);
    let mut kept = Kept { start_strain: runner.model().strain(), ..Kept::default() };
    runner.scene_state = kept.save();
    if let Some(mut r) = runner.resumable(resume)? {
        avg.restore_state(&mut r)?;
        r.finish()?;
        kept = Kept::restore(&runner.scene_state)?;
    }
    avg.transient(&mut runner, protocol.window)?;
    if protocol.window.is_none() {
        // A finished open-ended average: a point with tighter targets or a larger budget goes
        // on from here.
        runner.hand_over_final_snapshot(&avg);
    }
    if let Some(window) = protocol.window {
        let n_window = steps(window).max(1);
        if !kept.opened {
            kept.start =
                runner.model().fields().filter(|_| !maps.is_empty()).map(|(_, _, e2, act)| (e2.to_vec(), act.to_vec()));
            kept.start_strain = runner.model().strain();
            kept.opened = true;
            runner.scene_state = kept.save();
        }
        // Non-uniform yielding also snapshots e2 at 1/16, 1/8, ..., 1 of the window, to see
        // whether the spread of accumulated strain dies out with the window (uniform flow) or
        // persists.
        let nested = point.scene == SceneKind::NonUniformYielding && kept.start.is_some();
        let marks: Vec<u64> =
            if nested { NESTED_WINDOWS.iter().map(|d| (n_window / d).max(1)).collect() } else { vec![n_window] };
        for (i, mark) in marks.into_iter().enumerate() {
            avg.run_fixed(&mut runner, "window", mark.saturating_sub(avg.window_steps()))?;
            if let (true, Some((_, _, e2, _))) = (nested && kept.snapshots.len() == i, runner.model().fields()) {
                kept.snapshots.push((runner.model().strain() - kept.start_strain, e2.to_vec()));
                runner.scene_state = kept.save();
            }
        }
    }
    runner.hand_over_final_state(M::final_arrays);
    runner.hand_over_end_state();
    runner.flush_row();
    let fields = runner.model().fields();
    let sites = fields.map_or(1, |(l, ..)| l * l);
    let averages = avg.finish(sites, fields.is_some());
    let mut scalars = averages.scalars;
    let mut out_maps = Vec::new();
    let mut curves = Vec::new();
    let Kept { start, start_strain, snapshots, .. } = kept;
    if let (Some((l, e1, e2, activity)), Some((e2_start, act_start))) = (fields, start) {
        let strain = runner.model().strain() - start_strain;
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
    Ok(SceneResult {
        scalars,
        convergence: Some(averages.convergence),
        warnings: averages.warnings,
        steps: runner.steps(),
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
