//! Running a point: the steady-state scene (transient, then an averaging window) for either model,
//! reporting means with errors, a decimated time series and the requested maps.

use crate::lattice::{Lattice, StepError};
use crate::observe::{Observer, Progress, SeriesRow};
use crate::one_site::OneSite;
use crate::outcome::{FieldMap, Outcome, Scalar};
use crate::params::{Drive, ParamError};
use crate::spec::{MapKind, Point, PointSpec, Protocol, Span};
use crate::stats::{BlockAverager, Estimate};
use crate::SOLVER_VERSION;

/// Why a point produced no result.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum RunError {
    #[error("invalid point: {0}")]
    Invalid(#[from] ParamError),
    #[error(transparent)]
    Step(#[from] StepError),
    #[error("cancelled at {:.1}% of the run", 100.0 * fraction)]
    Cancelled { fraction: f64 },
    #[error("run produced a non-finite {what}; this is a bug, please report the point")]
    NonFiniteResult { what: String },
}

/// What a steady-state run needs from a model, so one driver serves both.
trait Dynamics {
    /// Advances one step; returns (stress, shear rate, jumps).
    fn advance(&mut self) -> Result<(f64, f64, u64), StepError>;
    fn time(&self) -> f64;
    fn strain(&self) -> f64;
    fn mean_e1(&self) -> f64;
    fn mean_e3(&self) -> f64;
    fn energy(&self) -> f64;
    fn dt(&self) -> f64;
    fn drive(&self) -> Drive;
}

impl Dynamics for OneSite {
    fn advance(&mut self) -> Result<(f64, f64, u64), StepError> {
        let before = self.jumps;
        let s = self.step();
        if !(self.e1.is_finite() && self.e2.is_finite()) {
            let field = if self.e1.is_finite() { "e2" } else { "e1" };
            return Err(StepError::NonFinite { field, t: self.t, step: (self.t / self.dt()) as u64, i: 0, j: 0 });
        }
        Ok((s.stress, s.rate, self.jumps - before))
    }
    fn time(&self) -> f64 {
        self.t
    }
    fn strain(&self) -> f64 {
        OneSite::strain(self)
    }
    fn mean_e1(&self) -> f64 {
        self.e1
    }
    fn mean_e3(&self) -> f64 {
        0.0
    }
    fn energy(&self) -> f64 {
        OneSite::energy(self)
    }
    fn dt(&self) -> f64 {
        self.params().dt.get()
    }
    fn drive(&self) -> Drive {
        self.params().drive
    }
}

impl Dynamics for Lattice {
    fn advance(&mut self) -> Result<(f64, f64, u64), StepError> {
        let s = self.step()?;
        Ok((s.stress, s.rate, s.jumps))
    }
    fn time(&self) -> f64 {
        self.t
    }
    fn strain(&self) -> f64 {
        Lattice::strain(self)
    }
    fn mean_e1(&self) -> f64 {
        self.means[0]
    }
    fn mean_e3(&self) -> f64 {
        self.means[2]
    }
    fn energy(&self) -> f64 {
        Lattice::energy(self)
    }
    fn dt(&self) -> f64 {
        self.params().dt.get()
    }
    fn drive(&self) -> Drive {
        self.params().drive
    }
}

fn steps_for(span: Span, drive: Drive, dt: f64) -> u64 {
    let time = match (span, drive) {
        (Span::Strain(x), Drive::Strain { gd }) => x / gd,
        (Span::Time(x), _) => x,
        (Span::Strain(_), Drive::Stress { .. }) => unreachable!("validated: stress control uses time spans"),
    };
    (time / dt).round() as u64
}

/// What the window measured.
struct Window {
    stress: BlockAverager,
    rate: BlockAverager,
    e1: BlockAverager,
    e3: BlockAverager,
    energy: Estimate,
    jumps: u64,
    strain: f64,
}

/// Steps `model` through the protocol, feeding the observer; `at_window` runs once when the
/// window starts (to snapshot maps).
fn drive_protocol<M: Dynamics>(
    model: &mut M,
    protocol: &Protocol,
    observer: &mut dyn Observer,
    mut at_window: impl FnMut(&M),
) -> Result<Window, RunError> {
    let drive = model.drive();
    let dt = model.dt();
    let n_transient = steps_for(protocol.transient, drive, dt);
    let n_window = steps_for(protocol.window, drive, dt).max(1);
    let total = n_transient + n_window;
    let every_row =
        if protocol.series_points == 0 { u64::MAX } else { total.div_ceil(u64::from(protocol.series_points)).max(1) };
    let every_report = total.div_ceil(1000).max(1);
    let mut w = Window {
        stress: BlockAverager::new(n_window),
        rate: BlockAverager::new(n_window),
        e1: BlockAverager::new(n_window),
        e3: BlockAverager::new(n_window),
        energy: Estimate { mean: 0.0, error: None },
        jumps: 0,
        strain: 0.0,
    };
    // Energy costs a pass over the sites: sample it at most ~1000 times in the window.
    let every_energy = n_window.div_ceil(1000).max(1);
    let mut energy = BlockAverager::new(n_window / every_energy + 1);
    let (mut row_stress, mut row_steps, mut row_jumps) = (0.0, 0u64, 0u64);
    let mut window_start_strain = 0.0;
    for step in 0..total {
        if step == n_transient {
            at_window(model);
            window_start_strain = model.strain();
        }
        let (stress, rate, jumps) = model.advance()?;
        row_stress += stress;
        row_steps += 1;
        row_jumps += jumps;
        if step >= n_transient {
            w.stress.push(stress);
            w.rate.push(rate);
            w.e1.push(model.mean_e1());
            w.e3.push(model.mean_e3());
            w.jumps += jumps;
            if (step - n_transient) % every_energy == 0 {
                energy.push(model.energy());
            }
        }
        let done = step + 1;
        if done % every_row == 0 || done == total && protocol.series_points > 0 {
            observer.series_row(&SeriesRow {
                t: model.time(),
                strain: model.strain(),
                stress: row_stress / row_steps as f64,
                e1: model.mean_e1(),
                e3: model.mean_e3(),
                energy: model.energy(),
                plastic_events: row_jumps,
            });
            (row_stress, row_steps, row_jumps) = (0.0, 0, 0);
        }
        if done % every_report == 0 || done == total {
            let phase = if step < n_transient { "transient" } else { "window" };
            observer.progress(&Progress {
                fraction: done as f64 / total as f64,
                phase,
                t: model.time(),
                strain: model.strain(),
            });
            if observer.cancelled() {
                return Err(RunError::Cancelled { fraction: done as f64 / total as f64 });
            }
        }
    }
    w.energy = energy.estimate();
    w.strain = model.strain() - window_start_strain;
    Ok(w)
}

/// Collects series rows while forwarding them to the caller's observer.
struct Recorder<'a> {
    inner: &'a mut dyn Observer,
    rows: Vec<SeriesRow>,
}

impl Observer for Recorder<'_> {
    fn progress(&mut self, p: &Progress) {
        self.inner.progress(p);
    }
    fn series_row(&mut self, row: &SeriesRow) {
        self.rows.push(*row);
        self.inner.series_row(row);
    }
    fn cancelled(&mut self) -> bool {
        self.inner.cancelled()
    }
}

fn scalar(name: &str, e: Estimate) -> Scalar {
    Scalar { name: name.to_string(), value: e.mean, error: e.error }
}

/// Validates and runs a point.
pub fn run_point(spec: &PointSpec, observer: &mut dyn Observer) -> Result<Outcome, RunError> {
    let normalized = spec.normalized()?;
    let point = normalized.validate()?;
    let mut recorder = Recorder { inner: observer, rows: Vec::new() };
    let (protocol, window, maps, steps) = match &point {
        Point::OneSite { params, protocol } => {
            let mut model = OneSite::new(*params, protocol.seed);
            let w = drive_protocol(&mut model, protocol, &mut recorder, |_| {})?;
            (protocol, w, Vec::new(), (model.t / model.params().dt.get()).round() as u64)
        }
        Point::Lattice { params, protocol, maps } => {
            let mut model = Lattice::new(*params, protocol.seed);
            let mut start: Option<(Vec<f64>, Vec<u32>)> = None;
            let w = drive_protocol(&mut model, protocol, &mut recorder, |m| {
                if !maps.is_empty() {
                    start = Some((m.e[1].clone(), m.activity.clone()));
                }
            })?;
            let out = lattice_maps(&model, maps, start, w.strain);
            (protocol, w, out, model.steps)
        }
    };
    let mut scalars = Vec::new();
    let mut warnings = Vec::new();
    let stationary = match spec_control(&point) {
        Drive::Strain { .. } => {
            scalars.push(scalar("sigma", window.stress.estimate()));
            window.stress.stationary()
        }
        Drive::Stress { .. } => {
            scalars.push(scalar("gd", window.rate.estimate()));
            window.rate.stationary()
        }
    };
    scalars.push(scalar("e1", window.e1.estimate()));
    if matches!(point, Point::Lattice { .. }) {
        scalars.push(scalar("e3", window.e3.estimate()));
    }
    scalars.push(scalar("energy", window.energy));
    let sites = match &point {
        Point::OneSite { .. } => 1.0,
        Point::Lattice { params, .. } => params.size.sites() as f64,
    };
    let per_strain = if window.strain.abs() > 0.0 { window.jumps as f64 / sites / window.strain } else { 0.0 };
    scalars.push(Scalar { name: "plastic_rate".into(), value: per_strain, error: None });
    scalars.push(Scalar { name: "window_strain_done".into(), value: window.strain, error: None });
    if stationary == Some(false) {
        warnings.push(
            "the two halves of the averaging window disagree beyond 3 standard errors: not yet stationary; lengthen transient".into(),
        );
    }
    if scalars.iter().any(|s| s.error.is_none() && ["sigma", "gd", "e1"].contains(&s.name.as_str())) {
        warnings.push("window too short for an error estimate".into());
    }
    let outcome = Outcome {
        solver_version: SOLVER_VERSION.to_string(),
        spec: normalized,
        seed: protocol.seed,
        scalars,
        stationary,
        warnings,
        steps,
        series: recorder.rows,
        maps,
    };
    if !outcome.all_finite() {
        return Err(RunError::NonFiniteResult { what: "observable".into() });
    }
    Ok(outcome)
}

fn spec_control(point: &Point) -> Drive {
    match point {
        Point::OneSite { params, .. } => params.drive,
        Point::Lattice { params, .. } => params.drive,
    }
}

fn lattice_maps(model: &Lattice, maps: &[MapKind], start: Option<(Vec<f64>, Vec<u32>)>, strain: f64) -> Vec<FieldMap> {
    let Some((e2_start, activity_start)) = start else { return Vec::new() };
    let l = model.size();
    let norm = if strain.abs() > 0.0 { 1.0 / strain } else { 1.0 };
    maps.iter()
        .map(|kind| {
            let values = match kind {
                MapKind::AccumulatedE2 => model.e[1].iter().zip(&e2_start).map(|(a, b)| (a - b) * norm).collect(),
                MapKind::E1 => model.e[0].clone(),
                MapKind::Activity => {
                    model.activity.iter().zip(&activity_start).map(|(a, b)| f64::from(a - b)).collect()
                }
            };
            FieldMap { name: kind.name().to_string(), l, values }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::observe::Silent;
    use crate::spec::{Control, ModelKind};

    fn one_site(alpha: f64, gd: f64) -> PointSpec {
        PointSpec {
            model: Some(ModelKind::OneSite),
            alpha: Some(alpha),
            gd: Some(gd),
            series_points: Some(0),
            ..Default::default()
        }
    }

    fn value(o: &Outcome, name: &str) -> (f64, f64) {
        let s = o.scalar(name).unwrap();
        (s.value, s.error.unwrap())
    }

    /// MODEL.md §1: for alpha > 0, <e1> rises with gd and sigma(gd) falls with alpha.
    #[test]
    fn one_site_dilates_with_rate_and_softens_with_alpha() {
        let mut by_alpha = Vec::new();
        for alpha in [0.0, 0.5, 1.0] {
            let row: Vec<Outcome> =
                [0.02, 0.1, 0.5].iter().map(|&gd| run_point(&one_site(alpha, gd), &mut Silent).unwrap()).collect();
            by_alpha.push(row);
        }
        for (a, row) in by_alpha.iter().enumerate().skip(1) {
            let e1: Vec<(f64, f64)> = row.iter().map(|o| value(o, "e1")).collect();
            for w in e1.windows(2) {
                assert!(w[1].0 > w[0].0 + 2.0 * (w[0].1 + w[1].1), "alpha #{a}: e1 not rising with gd: {e1:?}");
            }
        }
        for g in 0..3 {
            let s: Vec<(f64, f64)> = by_alpha.iter().map(|row| value(&row[g], "sigma")).collect();
            for w in s.windows(2) {
                assert!(w[1].0 < w[0].0 - 2.0 * (w[0].1 + w[1].1), "gd #{g}: sigma not falling with alpha: {s:?}");
            }
        }
        for o in by_alpha[0].iter() {
            assert_eq!(o.scalar("e1").unwrap().value, 0.0, "alpha = 0 must leave e1 = 0 exactly");
        }
    }

    #[test]
    fn same_point_same_bits() {
        let spec = PointSpec {
            model: Some(ModelKind::Lattice),
            l: Some(16),
            alpha: Some(0.2),
            transient_strain: Some(0.2),
            window_strain: Some(0.3),
            maps: Some(vec![MapKind::AccumulatedE2, MapKind::E1]),
            ..Default::default()
        };
        let a = run_point(&spec, &mut Silent).unwrap();
        let b = run_point(&spec, &mut Silent).unwrap();
        assert_eq!(a, b);
        assert_eq!(a.solver_version, SOLVER_VERSION);
        assert_eq!(a.spec.seed, Some(1));
        let mut other = spec.clone();
        other.seed = Some(2);
        assert_ne!(run_point(&other, &mut Silent).unwrap().scalars, a.scalars);
    }

    #[test]
    fn accumulated_map_averages_to_one() {
        let spec = PointSpec {
            model: Some(ModelKind::Lattice),
            l: Some(16),
            transient_strain: Some(0.2),
            window_strain: Some(0.5),
            maps: Some(vec![MapKind::AccumulatedE2, MapKind::Activity]),
            ..Default::default()
        };
        let o = run_point(&spec, &mut Silent).unwrap();
        let m = o.map("accumulated_e2").unwrap();
        let mean = m.values.iter().sum::<f64>() / m.values.len() as f64;
        assert!((mean - 1.0).abs() < 1e-9, "mean accumulated strain {mean}");
        let act = o.map("activity").unwrap();
        assert!(act.values.iter().sum::<f64>() > 0.0);
    }

    /// Stress control: above the flow stress the sample flows, below it arrests.
    #[test]
    fn stress_control_flows_above_and_arrests_below() {
        let spec = |sigma: f64| PointSpec {
            model: Some(ModelKind::OneSite),
            control: Some(Control::Stress),
            sigma: Some(sigma),
            transient_time: Some(50.0),
            window_time: Some(500.0),
            ..Default::default()
        };
        // Smooth potential at alpha = 0: the threshold is max |U2'| = 1.
        let fast = run_point(&spec(1.2), &mut Silent).unwrap();
        let stuck = run_point(&spec(0.8), &mut Silent).unwrap();
        let gd_fast = fast.scalar("gd").unwrap().value;
        let gd_stuck = stuck.scalar("gd").unwrap().value;
        // Adler: mean rate sqrt(sigma^2 - 1) for the overdamped washboard.
        assert!((gd_fast - (1.2f64 * 1.2 - 1.0).sqrt()).abs() < 0.02, "gd {gd_fast}");
        assert!(gd_stuck.abs() < 1e-6, "gd {gd_stuck}");
    }

    #[test]
    fn cancellation_stops_the_run() {
        struct StopAtOnce;
        impl Observer for StopAtOnce {
            fn cancelled(&mut self) -> bool {
                true
            }
        }
        let err = run_point(&one_site(0.1, 0.1), &mut StopAtOnce).unwrap_err();
        assert!(matches!(err, RunError::Cancelled { .. }));
    }

    #[test]
    fn misplaced_fields_are_refused_by_name() {
        let mut s = one_site(0.1, 0.1);
        s.l = Some(32);
        assert_eq!(
            run_point(&s, &mut Silent).unwrap_err(),
            RunError::Invalid(ParamError::new("L", "not a parameter of model one_site; remove it"))
        );
        let mut s = one_site(0.1, 0.1);
        s.sigma = Some(1.0);
        assert!(matches!(run_point(&s, &mut Silent), Err(RunError::Invalid(e)) if e.field == "sigma"));
        let s = PointSpec {
            model: Some(ModelKind::Lattice),
            l: Some(64),
            gd: Some(1e-4),
            window_strain: Some(1e4),
            ..Default::default()
        };
        assert!(matches!(s.validate(), Err(e) if e.field == "window_strain"));
    }
}
