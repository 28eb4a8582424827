//! Running a point: validation, dispatch to its scene (which steps its models through a
//! [`Runner`](crate::scenes::runner::Runner)), resuming from a snapshot, continuing a chain and
//! extending a finished search.

use crate::lattice::{Lattice, Parallelism};
use crate::observe::Observer;
use crate::one_site::OneSite;
use crate::outcome::{Outcome, SceneResult};
use crate::real::{Precision, Real};
use crate::scenes;
use crate::snapshot::{self, Reader, SnapshotError};
use crate::spec::{AsPoint, NormalizedSpec, Point, PointRun, PointSpec};
use crate::SOLVER_VERSION;

pub mod batch;
#[cfg(test)]
mod chain_tests;
#[cfg(test)]
mod extend_tests;
#[cfg(test)]
mod resume_tests;

use crate::scenes::runner::Resume;
pub use crate::scenes::runner::RunError;

/// `$body` with the type `$r` bound to the [`Real`] of `$precision`.
macro_rules! in_precision {
    ($precision:expr, |$r:ident| $body:expr) => {
        match $precision {
            Precision::F64 => {
                type $r = f64;
                $body
            }
            Precision::F32 => {
                type $r = f32;
                $body
            }
        }
    };
}

/// A point's spec with every default filled in, and the validated point (a spec as written is
/// normalized and validated here; a [`crate::spec::NormalizedPoint`] is taken as it is).
pub(crate) fn prepare(spec: &(impl AsPoint + ?Sized)) -> Result<(NormalizedSpec, Point), RunError> {
    Ok(spec.as_point()?.into_owned().into_parts())
}

/// Validates and runs a point, on one thread.
pub fn run_point(spec: &(impl AsPoint + ?Sized), observer: &mut dyn Observer) -> Result<Outcome, RunError> {
    run_point_with(spec, observer, Parallelism::Serial)
}

/// Validates and runs a point; a lattice point spreads each step over `parallelism` threads
/// (same bits for any count, so the thread count is not part of the point).
pub fn run_point_with(
    spec: &(impl AsPoint + ?Sized),
    observer: &mut dyn Observer,
    parallelism: Parallelism,
) -> Result<Outcome, RunError> {
    run_point_from(spec, observer, parallelism, None)
}

/// [`run_point_with`], resuming from `snapshot` (handed out by [`Observer::checkpoint`] of a
/// run of the same point by the same solver version) when given: the outcome is the one the run
/// would have had without the interruption, bit for bit. A snapshot of another point, another
/// solver version or damaged bytes is refused, naming which.
pub fn run_point_from(
    spec: &(impl AsPoint + ?Sized),
    observer: &mut dyn Observer,
    parallelism: Parallelism,
    snapshot: Option<&[u8]>,
) -> Result<Outcome, RunError> {
    run_point_continuing(spec, observer, parallelism, snapshot, None)
}

/// [`run_point_from`] for a point that may start from another's end state: `start` is the end
/// state that [`Observer::end_state`] handed out at the end of the point its `start_from`
/// names (needed whenever it names one and does not resume from a snapshot). An end state of
/// another point, or one given to a point that names none, is refused.
pub fn run_point_continuing(
    spec: &(impl AsPoint + ?Sized),
    observer: &mut dyn Observer,
    parallelism: Parallelism,
    snapshot: Option<&[u8]>,
    start: Option<&[u8]>,
) -> Result<Outcome, RunError> {
    let (normalized, point) = prepare(spec)?;
    let identity = snapshot::identity_of(&normalized);
    let resume = Resume { identity: &identity, from: snapshot, opened_as: None };
    run_prepared(normalized, &point, observer, parallelism, resume, start)
}

/// Runs `spec`, a point that extends the finished point `old` (the same point with tighter
/// targets or a larger budget, [`NormalizedSpec::check_extension`]), from `old`'s final snapshot
/// ([`Observer::final_snapshot`]) instead of from its start: the outcome is the one a run of
/// `spec` from its start would have, bit for bit. `start` as for [`run_point_continuing`] (the
/// end state a chained point started from). A final snapshot of another point is refused.
pub fn run_point_extending(
    spec: &(impl AsPoint + ?Sized),
    observer: &mut dyn Observer,
    parallelism: Parallelism,
    old: &(impl AsPoint + ?Sized),
    final_snapshot: &[u8],
    start: Option<&[u8]>,
) -> Result<Outcome, RunError> {
    let (normalized, point) = prepare(spec)?;
    let old = old.as_point()?;
    old.check_extension(&normalized)?;
    let identity = snapshot::identity_of(&normalized);
    let sealed = snapshot::final_identity(&snapshot::identity_of(&old));
    let resume = Resume { identity: &identity, from: Some(final_snapshot), opened_as: Some(&sealed) };
    run_prepared(normalized, &point, observer, parallelism, resume, start)
}

/// The payload of the end state a point starts from: required when it names a `start_from` and
/// does not resume from a snapshot (which holds the state), refused when it names none.
fn start_payload<'s>(
    normalized: &PointSpec,
    start: Option<&'s [u8]>,
    resuming: bool,
) -> Result<Option<&'s [u8]>, SnapshotError> {
    match (&normalized.start_from, start) {
        (Some(from), Some(bytes)) => Ok(Some(snapshot::open(bytes, &snapshot::end_identity(from))?)),
        (Some(_), None) if resuming => Ok(None),
        (Some(from), None) => Err(SnapshotError::Mismatch(format!(
            "the point starts from {from} (start_from): give that point's end state"
        ))),
        (None, Some(_)) => {
            Err(SnapshotError::Mismatch("an end state was given, but the point names no start_from".into()))
        }
        (None, None) => Ok(None),
    }
}

/// Puts the end state of the point a chained point continues from (its payload) into the
/// chained point's replicas, each keeping its own drive and parameters.
fn continue_from<R: Real>(replicas: &mut [Lattice<R>], payload: &[u8]) -> Result<(), SnapshotError> {
    let mut r = Reader::new(payload);
    let n = r.u64()?;
    if n != replicas.len() as u64 {
        return Err(SnapshotError::Mismatch(format!("an end state of {n} replicas, not {}", replicas.len())));
    }
    for lattice in replicas {
        let drive = lattice.params().drive;
        lattice.restore_state(&mut r)?;
        lattice.set_drive(drive);
    }
    r.finish()
}

/// Runs a prepared point alone.
pub(crate) fn run_prepared(
    normalized: NormalizedSpec,
    point: &Point,
    observer: &mut dyn Observer,
    parallelism: Parallelism,
    resume: Resume<'_>,
    start: Option<&[u8]>,
) -> Result<Outcome, RunError> {
    let start = start_payload(&normalized, start, resume.from.is_some())?;
    if resume.from.is_some() && matches!(point.run, PointRun::LocalYield { .. }) {
        let why =
            format!("{} points by quasi-static yielding run no steps: there is nothing to resume", point.scene.name());
        return Err(SnapshotError::Mismatch(why).into());
    }
    let result = match &point.run {
        PointRun::OneSite { params, protocol } => {
            scenes::steady::run(vec![OneSite::new(*params, point.seed)], point, protocol, &[], observer, resume)?
        }
        PointRun::LocalYield { material } => scenes::local_yield::run(*material),
        PointRun::Lattice { params, protocol, maps } => in_precision!(params.precision, |R| {
            let mut replicas = Lattice::<R>::replicas(*params, point.seed, parallelism, protocol.replicas);
            if let Some(payload) = start {
                continue_from(&mut replicas, payload)?;
            }
            Lattice::replicas_with_own_threads(replicas, |lat| {
                scenes::steady::run(lat, point, protocol, maps, observer, resume)
            })?
        }),
        PointRun::Slip { params, protocol, windows } => in_precision!(params.precision, |R| {
            let replicas = Lattice::<R>::replicas(*params, point.seed, parallelism, protocol.replicas);
            Lattice::replicas_with_own_threads(replicas, |lat| {
                scenes::slip::run(lat, point, protocol, *windows, observer, resume)
            })?
        }),
        PointRun::Annealed { params, protocol } => in_precision!(params.precision, |R| {
            Lattice::<R>::with_parallelism(*params, point.seed, parallelism)
                .with_own_threads(|lat| scenes::annealed::run(lat, point, protocol, observer, resume))?
        }),
    };
    finish(normalized, point, result)
}

/// The outcome of a point from its scene's result: adds the spec, seed and version, and refuses
/// a non-finite number.
pub(crate) fn finish(normalized: NormalizedSpec, point: &Point, result: SceneResult) -> Result<Outcome, RunError> {
    let scalars = result.scalars;
    let outcome = Outcome {
        solver_version: SOLVER_VERSION.to_string(),
        spec: normalized.into_spec(),
        seed: point.seed,
        scalars,
        convergence: result.convergence,
        warnings: result.warnings,
        steps: result.steps,
        series: result.series,
        maps: result.maps,
        curves: result.curves,
    };
    if !outcome.all_finite() {
        return Err(RunError::NonFiniteResult { what: "observable".into() });
    }
    Ok(outcome)
}
#[cfg(test)]
mod tests {
    use super::*;
    use crate::observe::Silent;
    use crate::params::ParamError;
    use crate::spec::{Control, MapKind, ModelKind};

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

    /// Single-precision rates change the trajectory beyond a small strain (the dynamics is
    /// chaotic) but not the statistics; the point records its precision.
    #[test]
    fn single_precision_agrees_with_double_in_the_mean() {
        let spec = |precision| PointSpec {
            model: Some(ModelKind::Lattice),
            l: Some(32),
            alpha: Some(0.2),
            transient_strain: Some(1.0),
            window_strain: Some(2.0),
            precision,
            ..Default::default()
        };
        let f64_run = run_point(&spec(None), &mut Silent).unwrap();
        let f32_run = run_point(&spec(Some(Precision::F32)), &mut Silent).unwrap();
        assert_eq!(f64_run.spec.precision, Some(Precision::F64));
        assert_eq!(f32_run.spec.precision, Some(Precision::F32));
        assert_ne!(f32_run.scalars, f64_run.scalars);
        for name in ["sigma", "e1"] {
            let (a, b) = (f64_run.scalar(name).unwrap(), f32_run.scalar(name).unwrap());
            let err = (a.error.unwrap().powi(2) + b.error.unwrap().powi(2)).sqrt();
            eprintln!(
                "measured: {name} f64 {:.4} +- {:.4}, f32 {:.4} +- {:.4}",
                a.value,
                a.error.unwrap(),
                b.value,
                b.error.unwrap()
            );
            assert!((a.value - b.value).abs() < 4.0 * err, "{name}: f64 {a:?} vs f32 {b:?}");
        }
        let mut one = one_site(0.1, 0.1);
        one.precision = Some(Precision::F32);
        assert!(matches!(run_point(&one, &mut Silent), Err(RunError::Invalid(e)) if e.field == "precision"));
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
        assert!(matches!(s.normalized().and_then(|n| n.validate()), Err(e) if e.field == "window_strain"));
    }
}
