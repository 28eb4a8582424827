//! Observers: what a run hands out while it goes, kept out of the step loop's concerns.
//!
//! A scene calls [`Observer::progress`] and [`Observer::series_row`] at decimated intervals and
//! polls [`Observer::cancelled`] there; an implementation may forward to a channel, a file or a
//! server. Nothing here does IO.

/// Columns of the decimated time series, in row order.
pub const SERIES_COLUMNS: [&str; 7] = ["t", "strain", "stress", "e1", "e3", "energy", "plastic_events"];

/// One row of the time series: the state at time `t`, with `stress` averaged over the steps
/// since the previous row and `plastic_events` the basin jumps since then.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize, serde::Deserialize))]
pub struct SeriesRow {
    pub t: f64,
    pub strain: f64,
    pub stress: f64,
    pub e1: f64,
    pub e3: f64,
    pub energy: f64,
    pub plastic_events: u64,
}

impl SeriesRow {
    /// The row as numbers, in [`SERIES_COLUMNS`] order.
    pub fn values(&self) -> [f64; 7] {
        [self.t, self.strain, self.stress, self.e1, self.e3, self.energy, self.plastic_events as f64]
    }
}

/// A named array of float64s in C order; an empty shape is a scalar. A run hands its final
/// state out as these ([`Observer::final_state`]); [`crate::npy`] writes them as NumPy files.
#[derive(Debug, Clone, PartialEq)]
pub struct Array {
    pub name: String,
    pub shape: Vec<usize>,
    pub values: Vec<f64>,
}

/// How far a run has got.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Progress {
    /// Fraction of the planned steps done, in `[0, 1]`.
    pub fraction: f64,
    /// Name of the current phase (`"transient"`, `"window"`...).
    pub phase: &'static str,
    pub t: f64,
    pub strain: f64,
}

/// Receives what a run reports while it goes.
pub trait Observer: Send {
    fn progress(&mut self, _progress: &Progress) {}
    fn series_row(&mut self, _row: &SeriesRow) {}
    /// Polled at every progress report; `true` stops the run with [`crate::run::RunError::Cancelled`].
    fn cancelled(&mut self) -> bool {
        false
    }
    /// Polled between chunks of steps (a fraction of a second of work, whatever the size, or
    /// after each annealing step); `true` has the run hand [`Observer::checkpoint`] a snapshot
    /// of its state there. Points that run no steps (local friction by quasi-static yielding)
    /// never ask.
    fn checkpoint_due(&mut self) -> bool {
        false
    }
    /// A snapshot of the run's complete state, to resume from
    /// ([`crate::run::run_point_from`]).
    fn checkpoint(&mut self, _checkpoint: &Checkpoint) {}
    /// Whether the run hands [`Observer::final_state`] its first replica's state when its
    /// stepping ends (a copy of every field: ask only when it is kept).
    fn wants_final_state(&self) -> bool {
        false
    }
    /// The first replica's state at the end of the run, as arrays
    /// ([`crate::scenes::Fields::final_arrays`]; none for the one-site model), e.g. for
    /// [`crate::npy::archive`].
    fn final_state(&mut self, _arrays: Vec<Array>) {}
    /// Whether the run hands [`Observer::end_state`] its replicas' state when its stepping
    /// ends, for a point that continues from it (`start_from`; lattice steady-state scenes).
    fn wants_end_state(&self) -> bool {
        false
    }
    /// The replicas' sealed end state ([`crate::run::run_point_continuing`] takes it).
    fn end_state(&mut self, _bytes: Vec<u8>) {}
    /// Whether the run hands [`Observer::final_snapshot`] the snapshot of its finished search
    /// (lattice steady-state scenes with an open-ended average), for a point that extends it.
    fn wants_final_snapshot(&self) -> bool {
        false
    }
    /// The sealed final snapshot ([`crate::run::run_point_extending`] takes it).
    fn final_snapshot(&mut self, _bytes: Vec<u8>) {}
}

/// A snapshot handed out by a run, with where it was taken.
#[derive(Debug, Clone, PartialEq)]
pub struct Checkpoint {
    /// The sealed snapshot ([`crate::snapshot`]).
    pub bytes: Vec<u8>,
    /// Steps per replica done.
    pub steps: u64,
    /// The run's progress then, as [`Progress::fraction`].
    pub fraction: f64,
    /// The strain of the first replica then.
    pub strain: f64,
}

/// An observer that ignores everything.
#[derive(Debug, Default, Clone, Copy)]
pub struct Silent;

impl Observer for Silent {}
