//! Running a point: validation, dispatch to its scene, and the machinery every scene shares — a
//! [`Runner`] that steps a model through phases while feeding progress, the decimated time series
//! and cancellation to the caller's [`Observer`].

use crate::lattice::{Lattice, Parallelism, StepError};
use crate::observe::{Checkpoint, Observer, Progress, SeriesRow};
use crate::one_site::OneSite;
use crate::outcome::{Outcome, SceneResult};
use crate::params::{Drive, ParamError};
use crate::real::{Precision, Real};
use crate::scenes;
use crate::snapshot::{self, Reader, SnapshotError, Writer};
use crate::spec::{NormalizedSpec, Point, PointRun, PointSpec, Span};
use crate::SOLVER_VERSION;

pub mod batch;
#[cfg(test)]
mod chain_tests;
#[cfg(test)]
mod extend_tests;
#[cfg(test)]
mod resume_tests;
mod state;

/// Why a point produced no result.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum RunError {
    /// (Not a `#[source]`: the message already carries it, and chains would print it twice.)
    #[error("invalid point: {0}")]
    Invalid(ParamError),
    #[error(transparent)]
    Step(#[from] StepError),
    #[error("cancelled at {:.1}% of the run", 100.0 * fraction)]
    Cancelled { fraction: f64 },
    #[error("run produced a non-finite {what}; this is a bug, please report the point")]
    NonFiniteResult { what: String },
    #[error("the solver panicked: {0}; this is a bug, please report the point")]
    Panicked(String),
    #[error("cannot resume from this snapshot: {0}")]
    Snapshot(#[from] SnapshotError),
}

impl From<ParamError> for RunError {
    fn from(e: ParamError) -> Self {
        Self::Invalid(e)
    }
}

/// What one step measured.
#[derive(Debug, Clone, Copy)]
pub struct Sample {
    /// Macroscopic stress (measured under strain control, imposed under stress control).
    pub stress: f64,
    /// Rate of the mean shear strain.
    pub rate: f64,
    /// Basin jumps during the step.
    pub jumps: u64,
}

/// What the runner needs from a model, so one driver serves both.
pub trait Dynamics {
    fn advance(&mut self) -> Result<Sample, StepError>;
    fn time(&self) -> f64;
    fn strain(&self) -> f64;
    fn mean_e1(&self) -> f64;
    fn mean_e3(&self) -> f64;
    fn energy(&self) -> f64;
    fn dt(&self) -> f64;
    fn drive(&self) -> Drive;
    /// Sites stepped per step (1 for the one-site model).
    fn sites(&self) -> usize;
    /// Appends the model's state to a snapshot payload; `false` for a model whose state is not
    /// its own to save (a lane of a one-site batch).
    fn save_state(&self, w: &mut Writer) -> bool;
    /// Replaces the model's state by the one [`Dynamics::save_state`] wrote.
    fn restore_state(&mut self, r: &mut Reader<'_>) -> Result<(), SnapshotError>;
}

impl Dynamics for OneSite {
    fn advance(&mut self) -> Result<Sample, StepError> {
        let before = self.jumps;
        let s = self.step();
        self.check_finite()?;
        Ok(Sample { stress: s.stress, rate: s.rate, jumps: self.jumps - before })
    }
    fn time(&self) -> f64 {
        self.t()
    }
    fn strain(&self) -> f64 {
        OneSite::strain(self)
    }
    fn mean_e1(&self) -> f64 {
        self.e1()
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
    fn sites(&self) -> usize {
        1
    }
    fn save_state(&self, w: &mut Writer) -> bool {
        OneSite::save_state(self, w);
        true
    }
    fn restore_state(&mut self, r: &mut Reader<'_>) -> Result<(), SnapshotError> {
        OneSite::restore_state(self, r)
    }
}

impl<R: Real> Dynamics for Lattice<R> {
    fn advance(&mut self) -> Result<Sample, StepError> {
        let s = self.step()?;
        Ok(Sample { stress: s.stress, rate: s.rate, jumps: s.jumps })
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
    fn sites(&self) -> usize {
        self.size() * self.size()
    }
    fn save_state(&self, w: &mut Writer) -> bool {
        Lattice::save_state(self, w);
        true
    }
    fn restore_state(&mut self, r: &mut Reader<'_>) -> Result<(), SnapshotError> {
        Lattice::restore_state(self, r)
    }
}

/// What a scene's steps feed: its accumulators, saved in the snapshots taken while it runs.
pub trait Sink<M> {
    fn push(&mut self, r: usize, m: &M, s: Sample);
    /// Whether the accumulators can be saved (no snapshot is taken while they cannot).
    fn saves(&self) -> bool {
        true
    }
    /// Appends the accumulators' state to a snapshot payload.
    fn save(&self, w: &mut Writer);
}

/// A sink of nothing: for steps whose samples the scene does not keep, between its own polls
/// for a checkpoint ([`Runner::checkpoint`]).
#[derive(Debug)]
pub struct Nothing;

impl<M> Sink<M> for Nothing {
    fn push(&mut self, _r: usize, _m: &M, _s: Sample) {}
    fn save(&self, _w: &mut Writer) {}
}

/// A step callback as a [`Sink`] that cannot be saved.
struct Unsaved<F>(F);

impl<M, F: FnMut(usize, &M, Sample)> Sink<M> for Unsaved<F> {
    fn push(&mut self, r: usize, m: &M, s: Sample) {
        (self.0)(r, m, s);
    }
    fn saves(&self) -> bool {
        false
    }
    fn save(&self, _w: &mut Writer) {}
}

/// Site-steps of every replica between two polls for a checkpoint: a fraction of a second.
#[cfg(not(test))]
const CHUNK_SITE_STEPS: u64 = 1 << 22;
/// Small chunks in unit tests, so that a short run takes many snapshots.
#[cfg(test)]
const CHUNK_SITE_STEPS: u64 = 1 << 14;

/// How a scene that can be resumed seals its snapshots, and the snapshot it resumes from (sealed
/// as `opened_as` when that is given: the final snapshot of a point it extends).
#[derive(Debug, Clone, Copy)]
pub struct Resume<'a> {
    pub identity: &'a str,
    pub from: Option<&'a [u8]>,
    pub opened_as: Option<&'a str>,
}

/// Steps a span lasts under `drive` with step `dt`.
pub fn steps_for(span: Span, drive: Drive, dt: f64) -> u64 {
    let time = match (span, drive) {
        (Span::Strain(x), Drive::Strain { gd }) if gd > 0.0 => x / gd,
        (Span::Strain(_), _) => 0.0,
        (Span::Time(x), _) => x,
    };
    (time / dt).round() as u64
}

/// Steps the replicas of a point through the phases of a scene, each replica the same number of
/// steps in turn, reporting progress over the plan, series rows every `every_row` steps (while
/// recording; the mean over replicas), polling for cancellation, and, for a scene that can be
/// resumed, for checkpoints between chunks of steps.
///
/// A snapshot's payload is the runner's state, its models', the scene's own state
/// ([`Runner::scene_state`], which the scene keeps up to date at its stage boundaries) and its
/// sink's. The replicas are independent and every accumulator is per replica, so stepping them
/// chunk by chunk rather than one whole phase after another changes no number.
pub struct Runner<'a, M> {
    /// The replicas (one for the one-site model and the single-sample scenes).
    pub models: Vec<M>,
    observer: &'a mut dyn Observer,
    /// Steps per replica the plan expects (raised by [`Runner::plan`] as a search goes on).
    planned: u64,
    /// Steps per replica done, and replica-steps done.
    steps: u64,
    done: u64,
    every_report: u64,
    every_row: u64,
    series_points: u32,
    /// Per replica: the row being summed (stress sum, steps, jumps) and rows summed but not yet
    /// averaged with the other replicas'.
    partial: Vec<(f64, u64, u64)>,
    pending: Vec<std::collections::VecDeque<SeriesRow>>,
    /// Series rows kept for the outcome: at most `series_points`, thinned pairwise as the run
    /// outgrows its plan.
    pub rows: Vec<SeriesRow>,
    /// Whether steps feed the series; the strain of rows is measured from `strain_origin`.
    pub recording: bool,
    pub strain_origin: f64,
    /// Steps per replica between polls for a checkpoint.
    chunk: u64,
    /// What snapshots are sealed as, when the scene can be resumed.
    identity: Option<String>,
    /// The scene's state between its runs (its stage and what it keeps of earlier stages).
    pub scene_state: Vec<u8>,
}

impl<M> std::fmt::Debug for Runner<'_, M> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Runner").field("steps", &self.steps).field("planned", &self.planned).finish_non_exhaustive()
    }
}

impl<'a, M: Dynamics> Runner<'a, M> {
    /// A runner of `models` for a plan of `planned` steps per replica, recording `series_points`
    /// rows over the first `recorded` of them (a longer run thins its rows to stay within
    /// `series_points`).
    pub fn new(
        models: Vec<M>,
        observer: &'a mut dyn Observer,
        planned: u64,
        recorded: u64,
        series_points: u32,
    ) -> Self {
        let r = models.len();
        assert!(r > 0, "a run has at least one replica");
        let every_row = if series_points == 0 { u64::MAX } else { recorded.div_ceil(u64::from(series_points)).max(1) };
        let site_steps = (models[0].sites() * r) as u64;
        let mut runner = Self {
            models,
            observer,
            planned: 0,
            steps: 0,
            done: 0,
            every_report: 1,
            every_row,
            series_points,
            partial: vec![(0.0, 0, 0); r],
            pending: vec![Default::default(); r],
            rows: Vec::new(),
            recording: true,
            strain_origin: 0.0,
            chunk: (CHUNK_SITE_STEPS / site_steps.max(1)).max(1),
            identity: None,
            scene_state: Vec::new(),
        };
        runner.plan(planned);
        runner
    }

    /// Lets the runner take snapshots sealed as `identity` when the observer asks; resumes from
    /// `resume`, if given, and returns the reader of its sink's state (the caller restores the
    /// sink, then [`Reader::finish`]es).
    pub fn resumable<'s>(&mut self, resume: Resume<'s>) -> Result<Option<Reader<'s>>, SnapshotError> {
        self.identity = Some(resume.identity.to_string());
        let Some(bytes) = resume.from else { return Ok(None) };
        let mut r = Reader::new(snapshot::open(bytes, resume.opened_as.unwrap_or(resume.identity))?);
        self.restore_state(&mut r)?;
        for m in &mut self.models {
            m.restore_state(&mut r)?;
        }
        self.scene_state = r.bytes()?.to_vec();
        Ok(Some(r))
    }

    /// Hands the observer a snapshot if it asks for one and the scene can be resumed: between
    /// chunks of [`Runner::run_into`], and where a scene that steps through [`Runner::run`]
    /// knows its state is whole.
    pub fn checkpoint(&mut self, sink: &dyn Sink<M>) {
        let Some(identity) = &self.identity else { return };
        if !sink.saves() || !self.observer.checkpoint_due() {
            return;
        }
        let Some(payload) = self.payload(sink) else { return };
        let total = self.planned * self.models.len() as u64;
        self.observer.checkpoint(&Checkpoint {
            bytes: snapshot::seal(identity, &payload),
            steps: self.steps,
            fraction: (self.done as f64 / total as f64).min(1.0),
            strain: self.models[0].strain(),
        });
    }

    /// Hands the observer the first replica's state as `arrays` give it, if it asks for it (at
    /// the end of a scene's stepping).
    pub fn hand_over_final_state(&mut self, arrays: impl FnOnce(&M) -> Vec<crate::npy::Array>) {
        if self.observer.wants_final_state() {
            let arrays = arrays(&self.models[0]);
            self.observer.final_state(arrays);
        }
    }

    /// A snapshot's payload: the runner's state, its models', the scene's and its sink's (`None`
    /// when a model's state is not its own to save).
    fn payload(&self, sink: &dyn Sink<M>) -> Option<Vec<u8>> {
        let mut w = Writer::new();
        self.save_state(&mut w);
        for m in &self.models {
            if !m.save_state(&mut w) {
                return None;
            }
        }
        w.bytes(&self.scene_state);
        sink.save(&mut w);
        Some(w.into_payload())
    }

    /// Hands the observer, if it asks, the snapshot of a finished search (sealed as the final
    /// snapshot of this point), from which a point that extends it (a tighter target, a larger
    /// budget) goes on instead of running again ([`run_point_extending`]).
    pub fn hand_over_final_snapshot(&mut self, sink: &dyn Sink<M>) {
        let Some(identity) = &self.identity else { return };
        if !self.observer.wants_final_snapshot() {
            return;
        }
        if let Some(payload) = self.payload(sink) {
            let bytes = snapshot::seal(&snapshot::final_identity(identity), &payload);
            self.observer.final_snapshot(bytes);
        }
    }

    /// Hands the observer the replicas' state, sealed as the end state of this point for a
    /// point that continues from it (`start_from`), if it asks for it (at the end of a scene
    /// that can be resumed).
    pub fn hand_over_end_state(&mut self) {
        let Some(identity) = &self.identity else { return };
        if !self.observer.wants_end_state() {
            return;
        }
        let mut w = Writer::new();
        w.u64(self.models.len() as u64);
        for m in &self.models {
            if !m.save_state(&mut w) {
                return;
            }
        }
        let bytes = snapshot::seal(&snapshot::end_identity(identity), &w.into_payload());
        self.observer.end_state(bytes);
    }

    /// The first replica.
    pub fn model(&self) -> &M {
        &self.models[0]
    }

    /// Steps per replica done so far.
    pub fn steps(&self) -> u64 {
        self.steps
    }

    /// Sets the steps per replica the run now expects in all (for progress; never below what
    /// is done).
    pub fn plan(&mut self, steps: u64) {
        self.planned = steps.max(self.steps).max(1);
        let total = self.planned * self.models.len() as u64;
        self.every_report = total.div_ceil(1000).max(1);
    }

    /// Runs `n` steps of `phase` on every replica, handing each step's sample to `on_step` with
    /// the replica's index; no snapshot is taken meanwhile.
    pub fn run(&mut self, phase: &'static str, n: u64, on_step: impl FnMut(usize, &M, Sample)) -> Result<(), RunError> {
        self.run_into(phase, n, &mut Unsaved(on_step))
    }

    /// Runs `n` steps of `phase` on every replica, handing each step's sample to `sink`, chunk
    /// by chunk, with a snapshot between chunks when the observer asks for one.
    pub fn run_into(&mut self, phase: &'static str, n: u64, sink: &mut impl Sink<M>) -> Result<(), RunError> {
        if n == 0 {
            // Nothing to step, so nothing to emit: a resumed scene passes the stages it had
            // finished with no steps, and rows the snapshot held pending must wait for the end
            // of the phase they belong to, as they did in the run that was never interrupted.
            return Ok(());
        }
        if self.steps + n > self.planned {
            self.plan(self.steps + n);
        }
        let mut left = n;
        while left > 0 {
            let k = left.min(self.chunk);
            for r in 0..self.models.len() {
                for _ in 0..k {
                    let sample = self.models[r].advance()?;
                    sink.push(r, &self.models[r], sample);
                    self.done += 1;
                    if self.recording {
                        let p = &mut self.partial[r];
                        p.0 += sample.stress;
                        p.1 += 1;
                        p.2 += sample.jumps;
                        if p.1 == self.every_row {
                            self.close_row(r);
                        }
                    }
                    if self.done % self.every_report == 0 {
                        self.report(phase)?;
                    }
                }
            }
            self.steps += k;
            left -= k;
            // Rows wait for the end of the phase (as they did before chunks): where the kept
            // rows are thinned depends on when they are emitted.
            if left > 0 {
                self.checkpoint(sink);
            }
        }
        self.emit_rows();
        self.checkpoint(sink);
        Ok(())
    }

    /// Ends every replica's partial row (at the end of a recorded phase) and emits them.
    pub fn flush_row(&mut self) {
        for r in 0..self.models.len() {
            if self.partial[r].1 > 0 && self.every_row != u64::MAX {
                self.close_row(r);
            }
        }
        self.emit_rows();
    }

    fn close_row(&mut self, r: usize) {
        let (stress, steps, jumps) = std::mem::take(&mut self.partial[r]);
        let m = &self.models[r];
        self.pending[r].push_back(SeriesRow {
            t: m.time(),
            strain: m.strain() - self.strain_origin,
            stress: stress / steps as f64,
            e1: m.mean_e1(),
            e3: m.mean_e3(),
            energy: m.energy(),
            plastic_events: jumps,
        });
    }

    /// Averages the rows every replica has closed into one and hands them on; thins the kept
    /// rows pairwise (and doubles the row interval) when they outgrow `series_points`.
    fn emit_rows(&mut self) {
        let ready = self.pending.iter().map(|q| q.len()).min().unwrap_or(0);
        for _ in 0..ready {
            let rows: Vec<SeriesRow> = self.pending.iter_mut().map(|q| q.pop_front().expect("counted")).collect();
            let n = rows.len() as f64;
            let mean = |f: fn(&SeriesRow) -> f64| rows.iter().map(f).sum::<f64>() / n;
            let jumps: u64 = rows.iter().map(|x| x.plastic_events).sum();
            let row = SeriesRow {
                t: mean(|x| x.t),
                strain: mean(|x| x.strain),
                stress: mean(|x| x.stress),
                e1: mean(|x| x.e1),
                e3: mean(|x| x.e3),
                energy: mean(|x| x.energy),
                // Jumps per replica, so that a series reads the same for any replica count.
                plastic_events: (jumps + rows.len() as u64 / 2) / rows.len() as u64,
            };
            self.observer.series_row(&row);
            self.rows.push(row);
        }
        if self.series_points > 0 && self.rows.len() > self.series_points as usize {
            self.rows = self
                .rows
                .chunks(2)
                .map(|p| match p {
                    [a, b] => SeriesRow {
                        stress: 0.5 * (a.stress + b.stress),
                        plastic_events: a.plastic_events + b.plastic_events,
                        ..*b
                    },
                    [a] => *a,
                    _ => unreachable!("chunks of two"),
                })
                .collect();
            self.every_row = self.every_row.saturating_mul(2);
        }
    }

    fn report(&mut self, phase: &'static str) -> Result<(), RunError> {
        // The fraction of the current plan: a search that doubles its run halves it, which is
        // what a reader of the bar needs to know.
        let total = self.planned * self.models.len() as u64;
        let fraction = (self.done as f64 / total as f64).min(1.0);
        let m = &self.models[0];
        self.observer.progress(&Progress { fraction, phase, t: m.time(), strain: m.strain() });
        if self.observer.cancelled() {
            return Err(RunError::Cancelled { fraction });
        }
        Ok(())
    }
}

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

/// A point's spec with every default filled in, and the validated point.
pub(crate) fn prepare(spec: &PointSpec) -> Result<(NormalizedSpec, Point), RunError> {
    let normalized = spec.normalized()?;
    let point = normalized.validate()?;
    Ok((normalized, point))
}

/// Validates and runs a point, on one thread.
pub fn run_point(spec: &PointSpec, observer: &mut dyn Observer) -> Result<Outcome, RunError> {
    run_point_with(spec, observer, Parallelism::Serial)
}

/// Validates and runs a point; a lattice point spreads each step over `parallelism` threads
/// (same bits for any count, so the thread count is not part of the point).
pub fn run_point_with(
    spec: &PointSpec,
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
    spec: &PointSpec,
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
    spec: &PointSpec,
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
    spec: &PointSpec,
    observer: &mut dyn Observer,
    parallelism: Parallelism,
    old: &PointSpec,
    final_snapshot: &[u8],
    start: Option<&[u8]>,
) -> Result<Outcome, RunError> {
    let (normalized, point) = prepare(spec)?;
    let old = old.normalized()?;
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
