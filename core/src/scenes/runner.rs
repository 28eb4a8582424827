//! The machinery every scene shares: the [`Dynamics`] a scene drives (the one-site model or a
//! lattice's replicas), and the [`Runner`] that steps them through a scene's phases, chunk by chunk,
//! into its [`Sink`], feeding progress, the decimated time series, cancellation and checkpoints to
//! the caller's [`Observer`].

use crate::lattice::{Lattice, StepError};
use crate::observe::{Checkpoint, Observer, Progress, SeriesRow};
use crate::one_site::OneSite;
use crate::params::{Drive, ParamError};
use crate::real::Real;
use crate::snapshot::{self, Reader, SnapshotError, Writer};
use crate::spec::Span;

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
    /// Whether the model is deterministic and its steady state a periodic stick-slip cycle (the
    /// one-site model with the smooth or cuspy potential), to be averaged over whole periods.
    fn periodic(&self) -> bool {
        false
    }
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
    fn periodic(&self) -> bool {
        self.params().potential.deterministic()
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
    /// How many of the rows at the front of `pending` (their mean over replicas) the observer
    /// already has: rows are handed out live, chunk by chunk, but kept (and thinned) only at the
    /// end of their phase, as before.
    forwarded: usize,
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
            forwarded: 0,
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
            // The observer sees the rows closed so far; they are kept only at the end of the
            // phase (as before chunks), because where the kept rows are thinned depends on when
            // they are kept.
            if left > 0 {
                self.forward_rows();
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

    /// How many rows every replica has closed.
    fn ready(&self) -> usize {
        self.pending.iter().map(|q| q.len()).min().unwrap_or(0)
    }

    /// The mean over replicas of their `i`-th pending row.
    fn mean_row(&self, i: usize) -> SeriesRow {
        let rows: Vec<SeriesRow> = self.pending.iter().map(|q| q[i]).collect();
        let n = rows.len() as f64;
        let mean = |f: fn(&SeriesRow) -> f64| rows.iter().map(f).sum::<f64>() / n;
        let jumps: u64 = rows.iter().map(|x| x.plastic_events).sum();
        SeriesRow {
            t: mean(|x| x.t),
            strain: mean(|x| x.strain),
            stress: mean(|x| x.stress),
            e1: mean(|x| x.e1),
            e3: mean(|x| x.e3),
            energy: mean(|x| x.energy),
            // Jumps per replica, so that a series reads the same for any replica count.
            plastic_events: (jumps + rows.len() as u64 / 2) / rows.len() as u64,
        }
    }

    /// Hands the observer the rows every replica has closed that it has not seen yet (while a
    /// phase goes on), keeping them pending.
    fn forward_rows(&mut self) {
        for i in self.forwarded..self.ready() {
            let row = self.mean_row(i);
            self.observer.series_row(&row);
        }
        self.forwarded = self.forwarded.max(self.ready());
    }

    /// Averages the rows every replica has closed into one, hands on those the observer has
    /// not seen and keeps them all; thins the kept rows pairwise (and doubles the row interval)
    /// when they outgrow `series_points`.
    fn emit_rows(&mut self) {
        for i in 0..self.ready() {
            let row = self.mean_row(i);
            if i >= self.forwarded {
                self.observer.series_row(&row);
            }
            self.rows.push(row);
        }
        let ready = self.ready();
        for q in &mut self.pending {
            q.drain(..ready);
        }
        self.forwarded = 0;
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
