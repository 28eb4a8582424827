//! Running many one-site points at once: their models step in lockstep as the lanes of one
//! [`OneSiteBatch`], while each point's scene — the same [`scenes::steady::run`] a point run
//! alone uses — runs on a scoped thread of its own and reads its lane's steps through a
//! [`Dynamics`] view.
//!
//! ```text
//! batch thread:  step all lanes CHUNK times, recording each lane's samples and states
//!                ──chunk──► lane thread k: steady::run(LaneView k) ... finish ──result──►
//!                a lane whose thread is gone (its scene ended) is removed; a free lane takes
//!                the source's next point
//! ```
//!
//! A lane's scene sees exactly the samples and states its model would produce alone, so its
//! outcome is the solo run's, bit for bit. The batch may compute up to two chunks past a lane's
//! last step before it notices the scene has ended; those steps are thrown away.

use std::num::NonZeroUsize;
use std::sync::mpsc::{self, Receiver, SyncSender};

use crate::lattice::Parallelism;
use crate::lattice::StepError;
use crate::observe::Observer;
use crate::one_site::batch::OneSiteBatch;
use crate::one_site::{self, Lane, LaneState, OneSite, OneSiteParams};
use crate::outcome::Outcome;
use crate::params::Drive;
use crate::run::{finish, run_prepared};
use crate::scenes::runner::{Dynamics, Resume, RunError, Sample};
use crate::scenes::{self, FieldView, Fields};
use crate::snapshot::{Reader, SnapshotError, Writer};
use crate::spec::{NormalizedPoint, PointRun, PointSpec};

/// Steps the batch takes between hand-overs to the lanes' scenes.
pub const CHUNK: usize = 256;

/// A point to run, with the observer of its progress, series and cancellation.
pub struct Job<'a, K> {
    /// The caller's name for the point, handed back with its result.
    pub key: K,
    /// The point, parsed already: a batch does not normalize or validate.
    pub point: NormalizedPoint,
    pub observer: Box<dyn Observer + 'a>,
}

impl<K: std::fmt::Debug> std::fmt::Debug for Job<'_, K> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Job").field("key", &self.key).field("point", &self.point).finish_non_exhaustive()
    }
}

/// Where a batch gets its points and sends their results.
pub trait Source<'a> {
    type Key: Send + 'a;
    /// The next point, or `None` for none now. With `wait` every lane is idle: block until a
    /// point comes, or return `None` to end the batch.
    fn next(&mut self, wait: bool) -> Option<Job<'a, Self::Key>>;
    /// A point's outcome, called on the batch's thread as each point ends.
    fn done(&mut self, key: Self::Key, result: Result<Outcome, RunError>);
}

/// One step of a lane, as its scene reads it.
#[derive(Debug, Clone, Copy)]
struct Record {
    sample: Sample,
    state: LaneState,
}

/// A lane's model as its scene sees it: the batch's records of that lane, one per step.
struct LaneView {
    params: OneSiteParams,
    lane: Lane,
    /// The state after the last step read.
    state: LaneState,
    chunk: std::vec::IntoIter<Record>,
    feed: Receiver<Vec<Record>>,
}

impl Dynamics for LaneView {
    fn advance(&mut self) -> Result<Sample, StepError> {
        let record = match self.chunk.next() {
            Some(r) => r,
            None => {
                // The batch feeds a lane until its scene drops this view.
                self.chunk = self.feed.recv().expect("the batch feeds every live lane").into_iter();
                self.chunk.next().expect("chunks are not empty")
            }
        };
        self.state = record.state;
        one_site::check_finite(&self.state, self.lane.dt)?;
        Ok(record.sample)
    }
    fn time(&self) -> f64 {
        self.state.t
    }
    fn strain(&self) -> f64 {
        one_site::strain(&self.lane, &self.state)
    }
    fn mean_e1(&self) -> f64 {
        self.state.e1
    }
    fn mean_e3(&self) -> f64 {
        0.0
    }
    fn energy(&self) -> f64 {
        one_site::energy(&self.lane, &self.state)
    }
    fn dt(&self) -> f64 {
        self.params.dt.get()
    }
    fn drive(&self) -> Drive {
        self.params.drive
    }
    fn sites(&self) -> usize {
        1
    }
    fn periodic(&self) -> bool {
        self.params.potential.deterministic()
    }
    /// A lane's generator is the batch's: a batch point takes no snapshots.
    fn save_state(&self, _w: &mut Writer) -> bool {
        false
    }
    fn restore_state(&mut self, _r: &mut Reader<'_>) -> Result<(), SnapshotError> {
        Err(SnapshotError::Mismatch("a lane of a one-site batch is not resumed".into()))
    }
}

impl Fields for LaneView {
    fn fields(&self) -> Option<FieldView<'_>> {
        None
    }
}

/// A live lane's side of the batch thread.
struct Feed {
    tx: SyncSender<Vec<Record>>,
    records: Vec<Record>,
}

/// Runs the points of `source`, up to `lanes` one-site models at a time, until `source` ends.
///
/// One-site points with dynamics (`one_site_flow_curve`, `steady_state`, `local_friction` with
/// `"critical": "flow"`...) become lanes; any other point (quasi-static `local_friction`, a
/// lattice) runs alone on this thread when its turn comes, a lattice's steps over
/// `parallelism`. Every point's outcome equals [`crate::run::run_point`]'s, bit for bit.
pub fn run_batch<'a, S: Source<'a>>(lanes: NonZeroUsize, parallelism: Parallelism, source: &mut S) {
    let lanes = lanes.get();
    let (results_tx, results) = mpsc::channel::<(S::Key, Result<Outcome, RunError>)>();
    std::thread::scope(|scope| {
        let mut batch = OneSiteBatch::with_capacity(lanes);
        let mut feeds: Vec<Feed> = Vec::with_capacity(lanes);
        // Scene threads started and not yet reported.
        let mut running = 0usize;
        let mut ended = false;
        loop {
            while let Ok((key, result)) = results.try_recv() {
                running -= 1;
                source.done(key, result);
            }
            if batch.is_empty() {
                // Let every scene report before waiting on the source, which may be waiting
                // for those reports to decide whether there is more.
                while running > 0 {
                    let (key, result) = results.recv().expect("scene threads report before they end");
                    running -= 1;
                    source.done(key, result);
                }
                if ended {
                    break;
                }
            }
            while !ended && batch.len() < lanes {
                let Some(job) = source.next(batch.is_empty()) else {
                    ended = batch.is_empty();
                    break;
                };
                let Job { key, point, mut observer } = job;
                let (normalized, point) = point.into_parts();
                let PointRun::OneSite { params, protocol } = point.run.clone() else {
                    let identity = crate::snapshot::identity_of(&normalized);
                    let resume = Resume { identity: &identity, from: None, opened_as: None };
                    let result = run_prepared(normalized, &point, &mut *observer, parallelism, resume, None);
                    source.done(key, result);
                    continue;
                };
                let model = OneSite::new(params, point.seed);
                let (tx, feed) = mpsc::sync_channel(1);
                let view =
                    LaneView { params, lane: model.lane, state: model.state, chunk: Vec::new().into_iter(), feed };
                batch.push(model);
                feeds.push(Feed { tx, records: Vec::with_capacity(CHUNK) });
                let results_tx = results_tx.clone();
                running += 1;
                scope.spawn(move || {
                    // A panic must still report, or the batch would wait for this lane forever
                    // (and a worker would keep its leases alive): the point fails instead.
                    let result = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
                        let resume = Resume { identity: "", from: None, opened_as: None };
                        scenes::steady::run(vec![view], &point, &protocol, &[], &mut *observer, resume)
                            .and_then(|r| finish(normalized, &point, r))
                    }))
                    .unwrap_or_else(|panic| Err(RunError::Panicked(panic_message(&*panic))));
                    // The receiver lives until every scene has reported.
                    let _ = results_tx.send((key, result));
                });
            }
            if batch.is_empty() {
                continue;
            }
            for _ in 0..CHUNK {
                batch.step();
                for (i, feed) in feeds.iter_mut().enumerate() {
                    let s = batch.sample(i);
                    let sample = Sample { stress: s.stress, rate: s.rate, jumps: u64::from(s.jumps) };
                    feed.records.push(Record { sample, state: batch.state(i) });
                }
            }
            // Backwards, so that a removal moves only lanes already handed their chunk.
            for i in (0..feeds.len()).rev() {
                let records = std::mem::replace(&mut feeds[i].records, Vec::with_capacity(CHUNK));
                if feeds[i].tx.send(records).is_err() {
                    batch.swap_remove(i);
                    feeds.swap_remove(i);
                }
            }
        }
    });
}

/// The message of a caught panic, when it carried one.
fn panic_message(panic: &(dyn std::any::Any + Send)) -> String {
    panic
        .downcast_ref::<&str>()
        .map(|m| m.to_string())
        .or_else(|| panic.downcast_ref::<String>().cloned())
        .unwrap_or_else(|| "no message".into())
}

/// A [`Source`] over a list of points, collecting their outcomes in order (for tests and
/// benches; the worker feeds a batch from its leases instead).
pub struct ListSource<'a> {
    jobs: std::vec::IntoIter<Job<'a, usize>>,
    pub results: Vec<Option<Result<Outcome, RunError>>>,
}

impl std::fmt::Debug for ListSource<'_> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("ListSource").field("results", &self.results).finish_non_exhaustive()
    }
}

impl<'a> ListSource<'a> {
    /// The points of `specs`, each with `observer()`; a spec that does not validate has its
    /// error as its result at once.
    pub fn new(specs: &[PointSpec], mut observer: impl FnMut() -> Box<dyn Observer + 'a>) -> Self {
        let mut results = vec![None; specs.len()];
        let mut jobs = Vec::with_capacity(specs.len());
        for (key, spec) in specs.iter().enumerate() {
            let observer = observer();
            match spec.point() {
                Ok(point) => jobs.push(Job { key, point, observer }),
                Err(e) => results[key] = Some(Err(e.into())),
            }
        }
        Self { results, jobs: jobs.into_iter() }
    }
}

impl<'a> Source<'a> for ListSource<'a> {
    type Key = usize;
    fn next(&mut self, _wait: bool) -> Option<Job<'a, usize>> {
        self.jobs.next()
    }
    fn done(&mut self, key: usize, result: Result<Outcome, RunError>) {
        self.results[key] = Some(result);
    }
}

/// Runs `specs` in a batch of `lanes` lanes, silently; their outcomes in order.
pub fn run_points(specs: &[PointSpec], lanes: NonZeroUsize) -> Vec<Result<Outcome, RunError>> {
    let mut source = ListSource::new(specs, || Box::new(crate::observe::Silent));
    run_batch(lanes, Parallelism::Serial, &mut source);
    source.results.into_iter().map(|r| r.expect("every point reports")).collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::integrator::Integrator;
    use crate::observe::Silent;
    use crate::potential::PotentialKind;
    use crate::run::run_point;
    use crate::spec::{Control, Critical, ModelKind, SceneKind};

    /// Points that differ in everything a one-site point can: alpha, B, p, gd, potential, seed,
    /// integrator, control, scene and length; plus a quasi-static point and a bad one.
    fn mixed_points() -> Vec<PointSpec> {
        let base = |alpha: f64, gd: f64, potential: PotentialKind, seed: u64| PointSpec {
            model: Some(ModelKind::OneSite),
            alpha: Some(alpha),
            gd: Some(gd),
            potential: Some(potential),
            seed: Some(seed),
            transient_strain: Some(1.0 + seed as f64),
            window_strain: Some(3.0 + 2.0 * seed as f64),
            series_points: Some(40),
            // A stiff spring loads past the basins' yield stress (about 4) within these windows.
            k: Some(1.0),
            ..Default::default()
        };
        let mut points = vec![
            base(0.0, 0.1, PotentialKind::Smooth, 1),
            base(0.5, 0.3, PotentialKind::Stochastic, 2),
            base(-0.3, 1.0, PotentialKind::Cuspy, 3),
            base(1.0, 0.05, PotentialKind::Stochastic, 4),
            PointSpec { integrator: Some(Integrator::Heun), ..base(0.25, 0.2, PotentialKind::Smooth, 5) },
            PointSpec { b: Some(3.0), p: Some(0.5), ..base(0.4, 0.5, PotentialKind::Stochastic, 6) },
            PointSpec {
                control: Some(Control::Stress),
                sigma: Some(1.1),
                k: None,
                gd: None,
                transient_strain: None,
                window_strain: None,
                transient_time: Some(20.0),
                window_time: Some(150.0),
                ..base(0.2, 0.1, PotentialKind::Smooth, 7)
            },
            PointSpec {
                scene: Some(SceneKind::LocalFriction),
                critical: Some(Critical::Flow),
                gd: Some(0.05),
                potential: None,
                transient_strain: Some(2.0),
                window_strain: Some(20.0),
                ..base(0.3, 0.1, PotentialKind::Stochastic, 8)
            },
            PointSpec {
                scene: Some(SceneKind::LocalFriction),
                gd: None,
                potential: None,
                transient_strain: None,
                window_strain: None,
                series_points: None,
                k: None,
                p: Some(0.5),
                ..base(0.2, 0.1, PotentialKind::Stochastic, 9)
            },
            PointSpec { dt: Some(0.5), ..base(0.1, 0.1, PotentialKind::Stochastic, 10) },
        ];
        points.extend(
            (11..15).map(|seed| base(0.1 * seed as f64 - 1.0, 0.02 * seed as f64, PotentialKind::Stochastic, seed)),
        );
        points
    }

    #[test]
    fn a_batch_gives_every_point_the_bits_of_its_solo_run() {
        let points = mixed_points();
        let solo: Vec<_> = points.iter().map(|p| run_point(p, &mut Silent)).collect();
        assert!(matches!(&solo[9], Err(RunError::Invalid(e)) if e.field == "dt"), "{:?}", solo[9]);
        assert!(solo.iter().filter(|r| r.is_ok()).count() == points.len() - 1);
        let jumps = |r: &Result<Outcome, RunError>| r.as_ref().unwrap().scalar("plastic_rate").unwrap().value;
        assert!(jumps(&solo[1]) > 0.0 && jumps(&solo[7]) > 0.0, "the stochastic points relocate basins");
        // Fewer lanes than points (lanes refilled as points end), one lane, and more lanes than
        // points; and the points in reverse order, so each runs in other lanes beside others.
        for lanes in [3, 1, 64] {
            let lanes = NonZeroUsize::new(lanes).unwrap();
            assert_eq!(run_points(&points, lanes), solo, "{lanes} lanes");
        }
        let reversed: Vec<PointSpec> = points.iter().rev().cloned().collect();
        let mut back = run_points(&reversed, NonZeroUsize::new(4).unwrap());
        back.reverse();
        assert_eq!(back, solo, "reversed");
    }

    /// A bug that panics inside one lane's scene fails that point and no other; the batch does
    /// not wait for it.
    #[test]
    fn a_panicking_lane_fails_alone() {
        struct PanicAt(f64);
        impl Observer for PanicAt {
            fn progress(&mut self, p: &crate::observe::Progress) {
                assert!(p.fraction < self.0, "injected fault");
            }
        }
        let points = &mixed_points()[..4];
        let mut n = 0;
        let mut source = ListSource::new(points, || {
            n += 1;
            Box::new(PanicAt(if n == 3 { 0.5 } else { 2.0 }))
        });
        run_batch(NonZeroUsize::new(4).unwrap(), Parallelism::Serial, &mut source);
        for (i, r) in source.results.into_iter().enumerate() {
            let r = r.unwrap();
            if i == 2 {
                assert!(matches!(&r, Err(RunError::Panicked(m)) if m.contains("injected fault")), "{r:?}");
            } else {
                assert_eq!(r, run_point(&points[i], &mut Silent));
            }
        }
    }

    #[test]
    fn a_cancelled_lane_stops_alone() {
        struct CancelAt(f64, bool);
        impl Observer for CancelAt {
            fn progress(&mut self, p: &crate::observe::Progress) {
                self.1 |= p.fraction >= self.0;
            }
            fn cancelled(&mut self) -> bool {
                self.1
            }
        }
        let points = &mixed_points()[..4];
        let mut n = 0;
        let mut source = ListSource::new(points, || {
            n += 1;
            Box::new(CancelAt(if n == 2 { 0.3 } else { 2.0 }, false))
        });
        run_batch(NonZeroUsize::new(4).unwrap(), Parallelism::Serial, &mut source);
        for (i, r) in source.results.into_iter().enumerate() {
            let r = r.unwrap();
            if i == 1 {
                assert!(matches!(r, Err(RunError::Cancelled { fraction }) if (0.3..0.4).contains(&fraction)), "{r:?}");
            } else {
                assert_eq!(r, run_point(&points[i], &mut Silent));
            }
        }
    }
}
