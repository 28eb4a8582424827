//! Extensions: a point with tighter targets or a larger budget, run from the final snapshot of
//! the point it extends, ends with the outcome of a run of it from its start, bit for bit; what
//! is not an extension is refused.

use std::collections::BTreeMap;

use crate::lattice::Parallelism;
use crate::observe::{Observer, Silent};
use crate::outcome::Outcome;
use crate::run::{run_point_extending, run_point_from, RunError};
use crate::snapshot::SnapshotError;
use crate::spec::{ModelKind, PointSpec, SceneKind, TargetValue};

/// Keeps the final snapshot.
#[derive(Default)]
struct Final(Option<Vec<u8>>);

impl Observer for Final {
    fn wants_final_snapshot(&self) -> bool {
        true
    }
    fn final_snapshot(&mut self, bytes: Vec<u8>) {
        self.0 = Some(bytes);
    }
}

fn flow(sigma_target: &str, max_strain: f64) -> PointSpec {
    PointSpec {
        scene: Some(SceneKind::FlowCurve),
        model: Some(ModelKind::Lattice),
        l: Some(16),
        alpha: Some(0.3),
        gd: Some(0.3),
        replicas: Some(2),
        min_strain: Some(1.0),
        max_strain: Some(max_strain),
        series_points: Some(40),
        target: Some(BTreeMap::from([
            ("sigma".to_string(), TargetValue::Text(sigma_target.into())),
            ("e1".to_string(), TargetValue::Text("5%".into())),
        ])),
        ..Default::default()
    }
}

/// Runs `old` keeping its final snapshot; returns it and the outcome.
fn finished(old: &PointSpec) -> (Outcome, Vec<u8>) {
    let mut keeper = Final::default();
    let outcome = run_point_from(old, &mut keeper, Parallelism::Serial, None).unwrap();
    (outcome, keeper.0.expect("a final snapshot"))
}

fn extend(new: &PointSpec, old: &PointSpec, bytes: &[u8]) -> Result<Outcome, RunError> {
    run_point_extending(new, &mut Silent, Parallelism::Serial, old, bytes, None)
}

#[test]
fn an_extended_point_ends_as_one_run_from_its_start() {
    let old = flow("2%", 2.0);
    let (first, bytes) = finished(&old);
    for new in [flow("0.3%", 8.0), flow("2%", 8.0), flow("2%", 2.0)] {
        let fresh = run_point_from(&new, &mut Silent, Parallelism::Serial, None).unwrap();
        let extended = extend(&new, &old, &bytes).unwrap();
        assert_eq!(extended, fresh, "extended to {:?}", new.target);
        eprintln!(
            "{:?} budget {:?}: run {} -> {}",
            new.target.as_ref().map(|t| &t["sigma"]),
            new.max_strain,
            first.convergence.as_ref().unwrap().run,
            fresh.convergence.as_ref().unwrap().run
        );
    }
    let longer = run_point_from(&flow("0.3%", 8.0), &mut Silent, Parallelism::Serial, None).unwrap();
    assert!(longer.convergence.unwrap().run > first.convergence.unwrap().run, "the tighter target runs longer");
}

#[test]
fn what_is_not_an_extension_is_refused() {
    let old = flow("1%", 4.0);
    let (_, bytes) = finished(&old);
    let field = |new: &PointSpec| match extend(new, &old, &bytes).unwrap_err() {
        RunError::Invalid(e) => e.field,
        e => panic!("{e}"),
    };
    assert_eq!(field(&flow("2%", 4.0)), "target.sigma", "looser");
    assert_eq!(field(&flow("1%", 2.0)), "max_strain", "a smaller budget");
    let mut absolute = flow("1%", 4.0);
    absolute.target.as_mut().unwrap().insert("sigma".into(), TargetValue::Absolute(1e-3));
    assert_eq!(field(&absolute), "target.sigma", "another kind");
    let mut fewer = flow("1%", 4.0);
    fewer.target.as_mut().unwrap().remove("e1");
    assert_eq!(field(&fewer), "target", "another set of observables");
    assert_eq!(field(&PointSpec { alpha: Some(0.2), ..flow("1%", 8.0) }), "target", "another point");
    let windowed = PointSpec { window_strain: Some(1.0), ..old.clone() };
    let e = extend(&PointSpec { max_strain: Some(8.0), ..windowed.clone() }, &windowed, &bytes).unwrap_err();
    assert!(e.to_string().contains("no fixed window"), "{e}");
    // The final snapshot of another point.
    let other = PointSpec { seed: Some(9), ..old.clone() };
    let e = extend(&PointSpec { seed: Some(9), ..flow("0.5%", 4.0) }, &other, &bytes).unwrap_err();
    assert!(matches!(e, RunError::Snapshot(SnapshotError::Identity { .. })), "{e}");
}
