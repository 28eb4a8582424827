//! Resuming from snapshots: a run resumed from any of its snapshots ends with the outcome of the
//! run never stopped, bit for bit, at every stage of the steady scenes (the search and its
//! doublings, a given transient, the window and its nested marks, an open-ended average), of
//! slip orientation (any of its windows) and of annealed samples (preparation, annealing,
//! relaxation, loading).

use crate::lattice::Parallelism;
use crate::observe::{Checkpoint, Observer, SeriesRow, Silent};
use crate::outcome::Outcome;
use crate::run::{run_point_from, RunError};
use crate::snapshot::SnapshotError;
use crate::spec::{MapKind, ModelKind, PointSpec, SceneKind, TargetValue};

/// Takes a snapshot at every `every`-th poll and keeps them all, each with the number of series
/// rows handed out before it (as a worker uploads them).
#[derive(Default)]
struct Keeper {
    every: u64,
    polls: u64,
    kept: Vec<(Checkpoint, usize)>,
    rows: Vec<SeriesRow>,
}

impl Observer for Keeper {
    fn checkpoint_due(&mut self) -> bool {
        self.polls += 1;
        self.polls % self.every == 0
    }
    fn checkpoint(&mut self, checkpoint: &Checkpoint) {
        self.kept.push((checkpoint.clone(), self.rows.len()));
    }
    fn series_row(&mut self, row: &SeriesRow) {
        self.rows.push(*row);
    }
}

/// Only records the series rows.
#[derive(Default)]
struct Rows(Vec<SeriesRow>);

impl Observer for Rows {
    fn series_row(&mut self, row: &SeriesRow) {
        self.0.push(*row);
    }
}

fn lattice(scene: SceneKind) -> PointSpec {
    PointSpec {
        scene: Some(scene),
        model: Some(ModelKind::Lattice),
        l: Some(16),
        alpha: Some(0.3),
        gd: Some(0.3),
        replicas: Some(2),
        min_strain: Some(0.5),
        max_strain: Some(4.0),
        series_points: Some(40),
        ..Default::default()
    }
}

/// Runs `spec` once whole, taking snapshots every `every` polls, then resumes from each of
/// `picks` of them: the outcome is the whole run's, and the rows handed out before the snapshot
/// and after the resumption are the whole run's, none twice. Returns the snapshots' strains and
/// the rows handed out before each.
fn resumes_as_whole(spec: &PointSpec, every: u64, picks: usize) -> Vec<(f64, usize)> {
    let mut keeper = Keeper { every, ..Default::default() };
    let whole = run_point_from(spec, &mut keeper, Parallelism::Serial, None).unwrap();
    let plain: Outcome = run_point_from(spec, &mut Silent, Parallelism::Serial, None).unwrap();
    assert_eq!(whole, plain, "taking snapshots changes no number");
    let n = keeper.kept.len();
    assert!(n >= picks, "{n} snapshots");
    for k in (0..picks).map(|i| i * (n - 1) / (picks - 1).max(1)) {
        let (snap, before) = &keeper.kept[k];
        let mut after = Rows::default();
        let resumed = run_point_from(spec, &mut after, Parallelism::Serial, Some(&snap.bytes)).unwrap();
        assert_eq!(resumed, whole, "resumed from snapshot {k} of {n} (strain {:.3})", snap.strain);
        let rows = [&keeper.rows[..*before], &after.0[..]].concat();
        assert_eq!(rows, keeper.rows, "rows handed out around snapshot {k} of {n} ({before} before it)");
    }
    eprintln!(
        "{n} snapshots, run {:?}, steps {}, {} rows handed out",
        whole.convergence.as_ref().map(|c| (c.run, c.window, &c.stopped)),
        whole.steps,
        keeper.rows.len()
    );
    keeper.kept.iter().map(|(c, rows)| (c.strain, *rows)).collect()
}

/// Rows reach the observer while a phase runs, not only at its end: a worker's live series
/// grows between any two snapshots (a second or so of work apart) once recording has begun.
#[test]
fn series_rows_are_handed_out_while_a_phase_runs() {
    let mut spec = lattice(SceneKind::FlowCurve);
    spec.replicas = Some(1);
    spec.window_strain = Some(2.0);
    spec.transient_strain = Some(1.0);
    spec.series_points = Some(400);
    let snaps = resumes_as_whole(&spec, 1, 4);
    let grew = snaps.windows(2).filter(|w| w[1].1 > w[0].1).count();
    eprintln!("rows before each snapshot: {:?}", snaps.iter().map(|s| s.1).collect::<Vec<_>>());
    assert!(grew + 3 >= snaps.len(), "the rows grew between {grew} of {} snapshots", snaps.len() - 1);
}

#[test]
fn a_searched_steady_state_resumes_at_every_stage() {
    let mut spec = lattice(SceneKind::NonUniformYielding);
    spec.replicas = Some(1);
    spec.window_strain = Some(1.0);
    spec.maps = Some(vec![MapKind::AccumulatedE2, MapKind::E1, MapKind::Activity]);
    let strains: Vec<f64> = resumes_as_whole(&spec, 1, 12).into_iter().map(|s| s.0).collect();
    let end = *strains.last().unwrap();
    assert!(strains.iter().any(|&s| s < 0.5) && strains.iter().any(|&s| s > end - 0.5), "{strains:?}");
}

#[test]
fn a_given_transient_and_an_open_ended_average_resume() {
    let mut spec = lattice(SceneKind::SteadyState);
    spec.transient_strain = Some(0.5);
    spec.min_strain = Some(1.0);
    spec.target = Some([("sigma".to_string(), TargetValue::Text("0.01%".into()))].into());
    let strains: Vec<f64> = resumes_as_whole(&spec, 2, 6).into_iter().map(|s| s.0).collect();
    assert!(strains.len() >= 6, "{strains:?}");
}

#[test]
fn a_slip_orientation_point_resumes_in_any_window() {
    let mut spec = lattice(SceneKind::SlipOrientation);
    spec.window_strain = Some(0.3);
    spec.windows = Some(4);
    let strains: Vec<f64> = resumes_as_whole(&spec, 1, 10).into_iter().map(|s| s.0).collect();
    assert!(strains.len() >= 10, "{strains:?}");
}

#[test]
fn an_annealed_point_resumes_in_any_stage() {
    let spec = PointSpec {
        scene: Some(SceneKind::Annealed),
        l: Some(16),
        alpha: Some(0.3),
        gd: Some(0.3),
        min_strain: Some(0.5),
        max_strain: Some(2.0),
        anneal_time: Some(1.0),
        anneal_uniform: Some(true),
        series_points: Some(40),
        ..Default::default()
    };
    // Snapshots in every stage: a few of the preparation's chunks, one after each of the 100
    // annealing steps, the relaxation's chunks, the loading's; every tenth is resumed from.
    let strains: Vec<f64> = resumes_as_whole(&spec, 1, 20).into_iter().map(|s| s.0).collect();
    assert!(strains.len() >= 150, "{}", strains.len());
}

#[test]
fn a_one_site_point_resumes() {
    let spec = PointSpec {
        model: Some(ModelKind::OneSite),
        alpha: Some(0.5),
        gd: Some(0.1),
        potential: Some(crate::potential::PotentialKind::Stochastic),
        ..Default::default()
    };
    resumes_as_whole(&spec, 1, 4);
}

#[test]
fn a_snapshot_of_another_point_or_scene_is_refused() {
    let spec = lattice(SceneKind::SteadyState);
    let mut keeper = Keeper { every: 1, ..Default::default() };
    run_point_from(&spec, &mut keeper, Parallelism::Serial, None).unwrap();
    let bytes = &keeper.kept[0].0.bytes;
    let mut other = spec.clone();
    other.seed = Some(2);
    let e = run_point_from(&other, &mut Silent, Parallelism::Serial, Some(bytes)).unwrap_err();
    assert!(matches!(e, RunError::Snapshot(SnapshotError::Identity { .. })), "{e}");
    let quasi_static = PointSpec { scene: Some(SceneKind::LocalFriction), ..PointSpec::default() };
    let e = run_point_from(&quasi_static, &mut Silent, Parallelism::Serial, Some(bytes)).unwrap_err();
    assert!(e.to_string().contains("nothing to resume"), "{e}");
}
