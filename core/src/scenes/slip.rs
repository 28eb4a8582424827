//! Slip orientation (Fig. 4-5): the steady state reached (detected, or after a given transient),
//! then consecutive strain windows of every replica; in each, the map of accumulated e2 and its
//! angles of maximum correlation near ±45° (rays out to `L/4`). Reports the angles and the
//! deviation `delta` with errors over windows and replicas, the flow averages, the last window's
//! map (replica 0) and the autocorrelation averaged over windows and replicas.

use super::averaging::Averager;
use super::scaled_difference;
use super::steady::first_plan;
use super::Fields;
use crate::analysis::correlation::{autocorrelation, slip_angles};
use crate::lattice::Lattice;
use crate::observe::Observer;
use crate::outcome::{Curve, FieldMap, Scalar, SceneResult};
use crate::real::Real;
use crate::scenes::runner::{steps_for, Dynamics, Resume, RunError, Runner};
use crate::snapshot::{Reader, SnapshotError, Writer};
use crate::spec::{Point, Protocol, Span};
use crate::stats::autocorr::{self, Correlated};
use crate::stats::replicas;

/// A window series' mean with its error over windows and replicas: each replica's windows are
/// correlated (the deviation drifts over strains of several windows), so each replica's error
/// is its autocorrelation-aware one, and the replicas' spread covers what one run cannot see.
fn over_windows(name: &str, per_replica: &[Vec<f64>]) -> Scalar {
    let analyses: Option<Vec<Correlated>> = per_replica
        .iter()
        .map(|x| {
            autocorr::analyse(x).or_else(|| {
                let mean = x.iter().sum::<f64>() / x.len().max(1) as f64;
                Some(Correlated { mean, variance: 0.0, tau: 0.5, n_eff: 1.0, error: 0.0, settled: false })
            })
        })
        .collect();
    let n = per_replica.first().map_or(0, Vec::len);
    match analyses.and_then(|a| replicas::combine(&a, n)) {
        Some(c) if n >= 2 || per_replica.len() >= 2 => {
            Scalar { n_eff: Some(c.n_eff), ..Scalar::new(name, c.mean, Some(c.error)) }
        }
        Some(c) => Scalar::new(name, c.mean, None),
        None => Scalar::new(name, f64::NAN, None),
    }
}

/// What the scene keeps of its windows beside the averager, saved in its snapshots: per replica
/// the current window's starting e2 and strain (empty between windows), the angles of the
/// windows done, and the accumulated correlation and last map.
#[derive(Debug)]
struct Kept {
    starts: Vec<(Vec<f64>, f64)>,
    plus: Vec<Vec<f64>>,
    minus: Vec<Vec<f64>>,
    delta: Vec<Vec<f64>>,
    mean_corr: Vec<f64>,
    last_map: Vec<f64>,
}

impl Kept {
    fn save(&self) -> Vec<u8> {
        let mut w = Writer::new();
        w.u64(self.starts.len() as u64);
        for (e2, strain) in &self.starts {
            w.f64s(e2);
            w.f64(*strain);
        }
        for series in [&self.plus, &self.minus, &self.delta] {
            w.u64(series.len() as u64);
            for x in series {
                w.f64s(x);
            }
        }
        w.f64s(&self.mean_corr);
        w.f64s(&self.last_map);
        w.into_payload()
    }

    fn restore(bytes: &[u8]) -> Result<Self, SnapshotError> {
        let mut r = Reader::new(bytes);
        let n = r.u64()?;
        let starts = (0..n).map(|_| Ok((r.f64s()?, r.f64()?))).collect::<Result<_, SnapshotError>>()?;
        let mut series = || -> Result<Vec<Vec<f64>>, SnapshotError> {
            let n = r.u64()?;
            (0..n).map(|_| r.f64s()).collect()
        };
        let (plus, minus, delta) = (series()?, series()?, series()?);
        let (mean_corr, last_map) = (r.f64s()?, r.f64s()?);
        r.finish()?;
        Ok(Self { starts, plus, minus, delta, mean_corr, last_map })
    }
}

pub fn run<R: Real>(
    models: Vec<Lattice<R>>,
    point: &Point,
    protocol: &Protocol,
    windows: u32,
    observer: &mut dyn Observer,
    resume: Resume<'_>,
) -> Result<SceneResult, RunError> {
    let (drive, dt) = (models[0].drive(), models[0].dt());
    let l = models[0].size();
    let window = protocol.window.expect("validated: slip windows are fixed");
    let n_window = steps_for(window, drive, dt).max(1);
    let all_windows = match window {
        Span::Strain(w) => Span::Strain(w * f64::from(windows)),
        Span::Time(w) => Span::Time(w * f64::from(windows)),
    };
    let plan = first_plan(&Protocol { window: Some(all_windows), ..protocol.clone() }, |sp| steps_for(sp, drive, dt));
    let replicas = models.len();
    let mut runner = Runner::new(models, observer, plan, plan, point.series_points);
    let mut avg = Averager::new(protocol, drive, dt, replicas);
    let mut kept = Kept {
        starts: Vec::new(),
        plus: vec![Vec::new(); replicas],
        minus: vec![Vec::new(); replicas],
        delta: vec![Vec::new(); replicas],
        mean_corr: vec![0.0; l * l],
        last_map: Vec::new(),
    };
    runner.scene_state = kept.save();
    if let Some(mut r) = runner.resumable(resume)? {
        avg.restore_state(&mut r)?;
        r.finish()?;
        kept = Kept::restore(&runner.scene_state)?;
    }
    avg.transient(&mut runner, Some(all_windows))?;
    let radius = l as f64 / 4.0;
    let share = 1.0 / (f64::from(windows) * replicas as f64);
    for k in kept.plus[0].len() as u64..u64::from(windows) {
        if kept.starts.is_empty() {
            kept.starts = runner.models.iter().map(|m| (m.e[1].clone(), m.strain())).collect();
            runner.scene_state = kept.save();
        }
        avg.run_fixed(&mut runner, "windows", ((k + 1) * n_window).saturating_sub(avg.window_steps()))?;
        let starts = std::mem::take(&mut kept.starts);
        for (r, (m, (e2_start, s0))) in runner.models.iter().zip(&starts).enumerate() {
            let map = scaled_difference(&m.e[1], e2_start, 1.0 / (m.strain() - s0));
            let a = slip_angles(&map, l, radius);
            kept.plus[r].push(a.theta_plus);
            kept.minus[r].push(a.theta_minus);
            kept.delta[r].push(a.delta);
            for (acc, c) in kept.mean_corr.iter_mut().zip(autocorrelation(&map, l)) {
                *acc += c * share;
            }
            if r == 0 {
                kept.last_map = map;
            }
        }
        runner.scene_state = kept.save();
    }
    let Kept { plus, minus, delta, mean_corr, last_map, .. } = kept;
    runner.hand_over_final_state(Lattice::final_arrays);
    runner.flush_row();
    let averages = avg.finish(l * l, true);
    let mut scalars = averages.scalars;
    for (name, values) in [("theta_plus", &plus), ("theta_minus", &minus), ("delta", &delta)] {
        scalars.push(over_windows(name, values));
    }
    let mut warnings = averages.warnings;
    if plus.iter().chain(&minus).flatten().any(|t| t.abs() < 2.0 || t.abs() > 88.0) {
        warnings.push("an angle hit the edge of the search range: the window shows no clear slip lines".into());
    }
    let delta_by_window: Vec<[f64; 2]> =
        (0..windows as usize).map(|w| [w as f64, delta.iter().map(|d| d[w]).sum::<f64>() / replicas as f64]).collect();
    Ok(SceneResult {
        scalars,
        convergence: Some(averages.convergence),
        warnings,
        steps: runner.steps(),
        series: std::mem::take(&mut runner.rows),
        maps: vec![
            FieldMap { name: "accumulated_e2".into(), l, values: last_map },
            FieldMap { name: "correlation".into(), l, values: mean_corr },
        ],
        curves: vec![Curve {
            name: "delta_by_window".into(),
            x: "window".into(),
            y: "delta_deg".into(),
            points: delta_by_window,
        }],
    })
}
