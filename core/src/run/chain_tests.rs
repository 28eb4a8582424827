//! Chains: a point that names another's end state (`start_from`) starts from it, exactly, and
//! resumes from its own snapshots as a point that starts uniform does; an end state that is not
//! the one it names is refused.

use crate::lattice::Parallelism;
use crate::observe::{Checkpoint, Observer, Silent};
use crate::outcome::Outcome;
use crate::run::{run_point_continuing, RunError};
use crate::snapshot::{self, SnapshotError};
use crate::spec::{ModelKind, PointSpec, SceneKind};

/// Keeps the end state, and a snapshot at every poll.
#[derive(Default)]
struct Keeper {
    end: Option<Vec<u8>>,
    kept: Vec<Checkpoint>,
    snapshots: bool,
}

impl Observer for Keeper {
    fn checkpoint_due(&mut self) -> bool {
        self.snapshots
    }
    fn checkpoint(&mut self, checkpoint: &Checkpoint) {
        self.kept.push(checkpoint.clone());
    }
    fn wants_end_state(&self) -> bool {
        true
    }
    fn end_state(&mut self, bytes: Vec<u8>) {
        self.end = Some(bytes);
    }
}

fn flow(gd: f64, seed: u64) -> PointSpec {
    PointSpec {
        scene: Some(SceneKind::FlowCurve),
        model: Some(ModelKind::Lattice),
        l: Some(16),
        alpha: Some(0.3),
        gd: Some(gd),
        seed: Some(seed),
        replicas: Some(2),
        min_strain: Some(1.0),
        max_strain: Some(4.0),
        series_points: Some(40),
        ..Default::default()
    }
}

fn run(spec: &PointSpec, observer: &mut dyn Observer, start: Option<&[u8]>) -> Result<Outcome, RunError> {
    run_point_continuing(spec, observer, Parallelism::Serial, None, start)
}

/// The end state of `spec`, and the spec of the point at `gd` that continues from it.
fn link(spec: &PointSpec, gd: f64) -> (Outcome, Vec<u8>, PointSpec) {
    let mut keeper = Keeper::default();
    let outcome = run(spec, &mut keeper, None).unwrap();
    let next = PointSpec {
        gd: Some(gd),
        start_from: Some(snapshot::identity_of(&spec.normalized().unwrap())),
        ..spec.clone()
    };
    (outcome, keeper.end.expect("an end state"), next)
}

#[test]
fn a_chained_point_starts_where_its_predecessor_ended() {
    let (first, end, next) = link(&flow(0.3, 1), 0.1);
    let fresh = run(&PointSpec { start_from: None, ..next.clone() }, &mut Silent, None).unwrap();
    let chained = run(&next, &mut Silent, Some(&end)).unwrap();
    assert_eq!(chained, run(&next, &mut Silent, Some(&end)).unwrap(), "same inputs, same bits");
    assert_eq!(chained.spec.start_from, next.start_from, "the result records where it started");
    // The predecessor's dilated state is there from the first row on; a uniform start has none.
    let e1_end = first.series.last().unwrap().e1;
    let (e1_chained, e1_fresh) = (chained.series[0].e1, fresh.series[0].e1);
    assert!(e1_end > 0.01 && (e1_chained - e1_end).abs() < 0.2 * e1_end, "{e1_chained} against {e1_end}");
    assert!(e1_fresh < 0.2 * e1_end, "{e1_fresh}");
    assert_eq!(chained.series[0].strain.round(), 0.0, "its series counts strain from its own start");
}

#[test]
fn a_chained_point_resumes_from_its_snapshots() {
    let (_, end, next) = link(&flow(0.3, 2), 0.1);
    let mut keeper = Keeper { snapshots: true, ..Keeper::default() };
    let whole = run(&next, &mut keeper, Some(&end)).unwrap();
    assert!(keeper.kept.len() >= 3, "{} snapshots", keeper.kept.len());
    for snap in [&keeper.kept[0], &keeper.kept[keeper.kept.len() / 2], keeper.kept.last().unwrap()] {
        let resumed = run_point_continuing(&next, &mut Silent, Parallelism::Serial, Some(&snap.bytes), Some(&end));
        assert_eq!(resumed.unwrap(), whole, "resumed at strain {:.3}", snap.strain);
        // The snapshot holds the state: the end state is not needed to resume.
        let resumed = run_point_continuing(&next, &mut Silent, Parallelism::Serial, Some(&snap.bytes), None);
        assert_eq!(resumed.unwrap(), whole, "resumed at strain {:.3} without the end state", snap.strain);
    }
}

#[test]
fn an_end_state_that_is_not_the_named_one_is_refused() {
    let (_, end, next) = link(&flow(0.3, 3), 0.1);
    let (_, other, _) = link(&flow(0.3, 4), 0.1);
    let e = run(&next, &mut Silent, Some(&other)).unwrap_err();
    assert!(matches!(e, RunError::Snapshot(SnapshotError::Identity { .. })), "{e}");
    let e = run(&next, &mut Silent, None).unwrap_err().to_string();
    assert!(e.contains("start_from") && e.contains("end state"), "{e}");
    let e = run(&flow(0.1, 3), &mut Silent, Some(&end)).unwrap_err().to_string();
    assert!(e.contains("names no start_from"), "{e}");
    let more_replicas = PointSpec { replicas: Some(3), ..next };
    let e = run(&more_replicas, &mut Silent, Some(&end)).unwrap_err().to_string();
    assert!(e.contains("2 replicas, not 3"), "{e}");
}

#[test]
fn only_lattice_steady_state_points_chain() {
    let from = Some("point 0123456789abcdef".to_string());
    for scene in
        [SceneKind::SlipOrientation, SceneKind::Annealed, SceneKind::OneSiteFlowCurve, SceneKind::LocalFriction]
    {
        let spec = PointSpec { scene: Some(scene), start_from: from.clone(), ..Default::default() };
        let e = spec.normalized().and_then(|n| n.validate()).unwrap_err();
        assert_eq!(e.field, "start_from", "{scene:?}: {e}");
    }
    let bad = PointSpec { start_from: Some("point 12".into()), ..flow(0.1, 1) };
    let e = bad.normalized().and_then(|n| n.validate()).unwrap_err();
    assert!(e.field == "start_from" && e.to_string().contains("16 hex digits"), "{e}");
    assert!(PointSpec { start_from: from.clone(), ..flow(0.1, 1) }.normalized().and_then(|n| n.validate()).is_ok());
    // A chained point's first run is a quarter of the preset's, below the alpha of long-lived
    // states; the whole of it from there on.
    let chained = |alpha: f64| {
        let spec = PointSpec {
            start_from: from.clone(),
            alpha: Some(alpha),
            min_strain: None,
            max_strain: None,
            ..flow(0.1, 1)
        };
        spec.normalized().unwrap().min_strain
    };
    assert_eq!(
        (chained(0.0), chained(0.2), chained(0.3), chained(0.4)),
        (Some(25.0), Some(25.0), Some(100.0), Some(100.0))
    );
}
