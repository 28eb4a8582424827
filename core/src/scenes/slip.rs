//! Slip orientation (Fig. 4-5): after a transient, consecutive strain windows; in each, the map of
//! accumulated e2 and its angles of maximum correlation near ±45° (rays out to `L/4`). Reports the
//! angles and the deviation `delta` with their standard errors over windows, the flow averages,
//! the last window's map and the window-averaged autocorrelation.

use super::scaled_difference;
use super::steady::{window_warnings, WindowStats};
use crate::analysis::correlation::{autocorrelation, slip_angles};
use crate::lattice::Lattice;
use crate::observe::Observer;
use crate::outcome::{Curve, FieldMap, Scalar, SceneResult};
use crate::real::Real;
use crate::run::{steps_for, Dynamics, RunError, Runner};
use crate::spec::{Point, Protocol};
use crate::stats::blocking_error_with;

/// Fewest blocks a blocking level over the windows may keep: consecutive windows are correlated
/// (the deviation drifts over strains of several windows), so the error of their mean is the
/// largest standard error over blocking levels down to this many blocks (docs/ACCURACY.md §6).
const MIN_WINDOW_BLOCKS: usize = 4;

/// Mean and its standard error over windows (no error for fewer than two windows).
fn mean_and_error(x: &[f64]) -> (f64, Option<f64>) {
    let n = x.len() as f64;
    let m = x.iter().sum::<f64>() / n;
    (m, blocking_error_with(x, MIN_WINDOW_BLOCKS.min(x.len())))
}

pub fn run<R: Real>(
    model: Lattice<R>,
    point: &Point,
    protocol: &Protocol,
    windows: u32,
    observer: &mut dyn Observer,
) -> Result<SceneResult, RunError> {
    let (drive, dt) = (model.drive(), model.dt());
    let l = model.size();
    let n_transient = steps_for(protocol.transient, drive, dt);
    let n_window = steps_for(protocol.window, drive, dt).max(1);
    let total = n_transient + u64::from(windows) * n_window;
    let mut runner = Runner::new(model, observer, total, total, point.series_points);
    runner.run("transient", n_transient, |_, _| {})?;
    let radius = l as f64 / 4.0;
    let mut stats = WindowStats::new(u64::from(windows) * n_window);
    let start_strain = runner.model.strain();
    let (mut plus, mut minus, mut delta) = (Vec::new(), Vec::new(), Vec::new());
    let mut mean_corr = vec![0.0; l * l];
    let mut last_map = Vec::new();
    for _ in 0..windows {
        let e2_start = runner.model.e[1].clone();
        let s0 = runner.model.strain();
        runner.run("windows", n_window, |m, s| stats.push(m, s))?;
        let done = runner.model.strain() - s0;
        let map = scaled_difference(&runner.model.e[1], &e2_start, 1.0 / done);
        let a = slip_angles(&map, l, radius);
        plus.push(a.theta_plus);
        minus.push(a.theta_minus);
        delta.push(a.delta);
        for (acc, c) in mean_corr.iter_mut().zip(autocorrelation(&map, l)) {
            *acc += c / f64::from(windows);
        }
        last_map = map;
    }
    runner.flush_row();
    let strain = runner.model.strain() - start_strain;
    let (mut scalars, stationary) = stats.scalars(drive, true, l * l, strain);
    for (name, values) in [("theta_plus", &plus), ("theta_minus", &minus), ("delta", &delta)] {
        let (m, e) = mean_and_error(values);
        scalars.push(Scalar::new(name, m, e));
    }
    let mut warnings = window_warnings(&scalars, stationary);
    if plus.iter().chain(&minus).any(|t| t.abs() < 2.0 || t.abs() > 88.0) {
        warnings.push("an angle hit the edge of the search range: the window shows no clear slip lines".into());
    }
    Ok(SceneResult {
        scalars,
        stationary,
        warnings,
        steps: total,
        series: std::mem::take(&mut runner.rows),
        maps: vec![
            FieldMap { name: "accumulated_e2".into(), l, values: last_map },
            FieldMap { name: "correlation".into(), l, values: mean_corr },
        ],
        curves: vec![Curve {
            name: "delta_by_window".into(),
            x: "window".into(),
            y: "delta_deg".into(),
            points: delta.iter().enumerate().map(|(i, d)| [i as f64, *d]).collect(),
        }],
    })
}
