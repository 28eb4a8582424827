//! Reaching a steady state and averaging it, shared by every scene that averages: the replicas'
//! block series ([`Track`]), the search for the end of the transient ([`equilibration`]), and the
//! means with errors that include the replicas' spread ([`replicas`]).
//!
//! A search runs every replica for the first run (`min_strain`), then checks, on the mean of the
//! replicas' series, each monitored observable (the measured stress or rate, and the volume):
//!
//! 1. where its transient ends (the marginal standard error rule, [`equilibration`]), which must
//!    lie in the first half of the run;
//! 2. whether the averaged part, from there on, still drifts: the means of its two halves,
//!    with the replicas' errors, must agree within [`DRIFT_Z`] errors of their difference;
//! 3. for an open-ended average, whether every target error is met.
//!
//! The averaged part is the second half of the final run (or the run after the detected start,
//! when that lies later and the point has not converged): points of the same parameters that
//! stop at the same strain share their window, whatever their detected starts.
//!
//! The lattice ages slowly (its flow stress falls by about 0.15 % per doubling of the strain at
//! alpha = 0, to a strain of 400 at least; docs/ACCURACY.md), so at the precision of several
//! replicas it is never quite stationary, and checks 1 and 2 alone would run every point to its
//! budget. The targets therefore also set the precision at which the steady state is judged: a
//! transient that outlasts the first half of the run is accepted when what is left of it after
//! the half moves the mean by less than half the observable's target, and a drift across the
//! averaged part when half of it is below the target. Both are reported. Without a target the
//! checks are statistical only.
//!
//! What the drift across the averaged part predicts a run twice as long would change is stated
//! as each monitored mean's systematic error ([`ageing`]), apart from its statistical error.
//! Another seed may stop one doubling from where this one did, and average an older or a younger
//! window: the statistical error includes what that mixture of windows adds ([`stopping`]).
//!
//! A run that fails a check doubles, up to the budget (`max_strain`). Doubling, rather than
//! growing a little at a time, makes points of the same parameters stop at the same strain, so
//! that a slow drift biases them alike instead of spreading them.
//!
//! [`Track`]: crate::stats::track::Track
//! [`equilibration`]: crate::stats::equilibration
//! [`replicas`]: crate::stats::replicas
//! [`ageing`]: crate::stats::ageing
//! [`stopping`]: crate::stats::stopping

use crate::observable::Observable;
use crate::outcome::{Convergence, Scalar};
use crate::params::Drive;
use crate::scenes::runner::{steps_for, Dynamics, RunError, Runner, Sample};
use crate::spec::{Protocol, Span, Target};
use crate::stats::ageing;
use crate::stats::autocorr::{self, Correlated};
use crate::stats::cycles::Cycles;
use crate::stats::equilibration;
use crate::stats::replicas::{self, Combined};
use crate::stats::stopping;
use crate::stats::track::Track;

mod periodic;
mod state;

/// Steps in a first block: the energy, one pass over the sites, is measured once a block.
const FIRST_BLOCK_STEPS: u64 = 10;
/// A spread or an error below this (in the observable's units) is round-off: `e1` at
/// `alpha = 0` (1e-20 under strain control, 1e-12 under stress control), the rate of an arrested
/// sample. Every observable here is of order 1e-3 or more when it is not zero, so no target is
/// finer.
const NEGLIGIBLE_SPREAD: f64 = 1e-9;
/// Errors of their difference within which the two halves of the averaged part agree.
pub const DRIFT_Z: f64 = 2.5;
/// Standard errors of difference within which a fixed window's mean agrees with the steady part's.
const CONSISTENT_Z: f64 = 3.0;
/// Replicas spreading this many times more than their own errors say are reported.
const SPREAD_WARNING: f64 = 2.0;

/// What the last check of a search found.
#[derive(Debug, Clone, PartialEq)]
struct Decision {
    /// Start of the steady part, in blocks of the run tracks.
    start: usize,
    /// Every monitored transient ends in the first half of the run.
    ended: bool,
    /// Monitored observables whose averaged part drifts beyond its errors, with the drift.
    drifting: Vec<(Observable, Drift)>,
    /// Of those, the ones whose drift exceeds their target (or that have none).
    too_drifting: bool,
    targets_met: Option<bool>,
}

impl Decision {
    fn steady(&self) -> bool {
        self.ended && !self.too_drifting
    }
}

/// Where one monitored observable's steady state starts.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Start {
    observable: Observable,
    /// In blocks of the run tracks.
    block: usize,
    /// Whether the start lies in the first half of the run (or is accepted there).
    ended: bool,
    /// When accepted at the half of the run: what is left of the transient after it.
    relaxing: Option<Relaxing>,
}

/// How much what is left of a transient after the half of the run moves the mean.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Relaxing {
    /// The mean from the half minus the mean from the detected start.
    left: f64,
    /// Its noise, from the spread of the replicas' own (`None` for one replica).
    noise: Option<f64>,
}

/// The change of a mean between the halves of the averaged part.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Drift {
    /// Second half's mean minus the first's.
    change: f64,
    error: f64,
}

impl Drift {
    fn significant(&self) -> bool {
        self.change.abs() > DRIFT_Z * self.error
    }
}

/// The replicas' series of one phase and what is known of their steady state.
#[derive(Debug)]
pub(crate) struct Averager {
    protocol: Protocol,
    drive: Drive,
    dt: f64,
    /// Per replica, from the start of the phase.
    run: Vec<Track>,
    /// Per replica, from the start of the averaged part when it is fixed (a given transient, or
    /// a fixed window after the search).
    window: Option<Vec<Track>>,
    /// Steps of the run tracks before the window tracks began.
    window_start: u64,
    /// Steps of the run tracks the search's current run lasts (0 before a search), so that a
    /// resumed search goes on with the run it was in.
    search_length: u64,
    decision: Option<Decision>,
    stopped_by_budget: bool,
    /// Strain (or time) the replicas had already run when the phase began (a chained point's
    /// predecessors'), from which the lattice's ageing counts.
    age: f64,
    /// The whole periods of a deterministic stick-slip cycle (the one-site model, one replica,
    /// with the smooth or cuspy potential), which replace the noise estimators ([`periodic`]).
    cycles: Option<Cycles>,
}

/// The averages of a phase: scalars, and how the steady state was reached.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct Averages {
    pub scalars: Vec<Scalar>,
    pub convergence: Convergence,
    pub warnings: Vec<String>,
    /// The measured observable's scalar (the flow stress under strain control), for scenes that
    /// use it (annealed).
    pub measured: Scalar,
}

/// Tracks and the block their averaged part starts at.
struct Region<'a> {
    tracks: &'a [Track],
    from: usize,
}

impl Region<'_> {
    fn blocks(&self) -> usize {
        self.tracks[0].blocks().len().saturating_sub(self.from)
    }

    /// The second half of the region, and the first.
    fn halves(&self) -> (Region<'_>, (usize, usize)) {
        let mid = self.from + self.blocks() / 2;
        (Region { tracks: self.tracks, from: mid }, (self.from, mid))
    }
}

impl Averager {
    /// An averager for `replicas` replicas starting now.
    pub fn new(protocol: &Protocol, drive: Drive, dt: f64, replicas: usize) -> Self {
        Self {
            protocol: protocol.clone(),
            drive,
            dt,
            run: (0..replicas).map(|_| Track::new(FIRST_BLOCK_STEPS)).collect(),
            window: None,
            window_start: 0,
            search_length: 0,
            decision: None,
            stopped_by_budget: false,
            age: 0.0,
            cycles: None,
        }
    }

    /// The averager of a deterministic model, whose steady state is periodic: averaged over
    /// whole periods ([`periodic`]).
    pub fn periodic(self, periodic: bool) -> Self {
        Self { cycles: periodic.then(Cycles::default), ..self }
    }

    /// The averager of replicas that had run a strain (or time) `age` before the phase.
    pub fn aged(self, age: f64) -> Self {
        Self { age, ..self }
    }

    fn steps(&self, span: Span) -> u64 {
        steps_for(span, self.drive, self.dt)
    }

    /// The run's unit (strain or time) per step.
    fn unit_per_step(&self) -> f64 {
        match self.drive {
            Drive::Strain { gd } => gd * self.dt,
            Drive::Stress { .. } => self.dt,
        }
    }

    fn unit(&self) -> &'static str {
        match self.drive {
            Drive::Strain { .. } => "strain",
            Drive::Stress { .. } => "time",
        }
    }

    fn measured(&self) -> Observable {
        match self.drive {
            Drive::Strain { .. } => Observable::Stress,
            Drive::Stress { .. } => Observable::Rate,
        }
    }

    /// Adds replica `r`'s step.
    #[inline]
    pub fn push<M: Dynamics>(&mut self, r: usize, m: &M, s: Sample) {
        let values = [s.stress, s.rate, m.mean_e1(), m.mean_e3()];
        self.run[r].push(values, s.jumps, || m.energy());
        if let Some(c) = &mut self.cycles {
            c.push([values[0], values[1], values[2], values[3], m.energy()], s.jumps > 0);
        }
        if let Some(w) = &mut self.window {
            w[r].push(values, s.jumps, || m.energy());
        }
    }

    /// Runs `n` steps of `phase`, recording them.
    pub fn run_fixed<M: Dynamics>(
        &mut self,
        runner: &mut Runner<'_, M>,
        phase: &'static str,
        n: u64,
    ) -> Result<(), RunError> {
        runner.run_into(phase, n, self)
    }

    /// Steps of the window tracks so far (0 before a window is opened).
    pub fn window_steps(&self) -> u64 {
        self.window.as_ref().map_or(0, |w| w[0].steps())
    }

    /// Starts the fixed averaged part here (after a given transient, or a search).
    pub fn open_window(&mut self) {
        self.window_start = self.run[0].steps();
        self.window = Some((0..self.run.len()).map(|_| Track::new(FIRST_BLOCK_STEPS)).collect());
    }

    /// The transient: the given one, or a search for the steady state. An open-ended average
    /// (no fixed `window` to follow) also runs until its targets are met. A restored averager
    /// goes on where it was.
    pub fn transient<M: Dynamics>(&mut self, runner: &mut Runner<'_, M>, window: Option<Span>) -> Result<(), RunError> {
        let then = window.map_or(0, |w| self.steps(w));
        match self.protocol.transient {
            Some(t) => {
                if self.window.is_none() {
                    let left = self.steps(t).saturating_sub(self.run[0].steps());
                    self.run_fixed(runner, "transient", left)?;
                    self.open_window();
                }
                if window.is_none() {
                    // An open-ended window after a given transient: a search whose averaged part
                    // is the window.
                    self.search(runner, true, 0, "window")?;
                }
            }
            None if self.window.is_none() => {
                self.search(runner, window.is_none(), then, "equilibrate")?;
                if window.is_some() {
                    self.open_window();
                }
            }
            None => {}
        }
        Ok(())
    }

    /// Runs the first run and its doublings until the checks pass or the budget is spent;
    /// `open_ended` for an average that also runs to its targets, `then` steps to follow (for
    /// the plan).
    pub fn search<M: Dynamics>(
        &mut self,
        runner: &mut Runner<'_, M>,
        open_ended: bool,
        then: u64,
        phase: &'static str,
    ) -> Result<(), RunError> {
        let budget = self.steps(self.protocol.budget).max(1);
        let mut length = match self.search_length {
            0 => self.steps(self.protocol.first_run).clamp(1, budget),
            resumed => resumed,
        };
        loop {
            self.search_length = length;
            runner.plan(length + then);
            let done = self.run[0].steps();
            self.run_fixed(runner, phase, length.saturating_sub(done))?;
            let d = self.decide(open_ended);
            let finished = d.steady() && d.targets_met != Some(false);
            self.decision = Some(d);
            if finished || length >= budget {
                self.stopped_by_budget = !finished;
                return Ok(());
            }
            length = (2 * length).min(budget);
        }
    }

    /// Where the steady state of each monitored observable starts: the detected start when it
    /// lies in the first half of the run, or the half when what is left of the transient after
    /// it moves the mean by less than half the observable's target.
    fn starts(&self) -> Vec<Start> {
        let half = self.run[0].blocks().len() / 2;
        [self.measured(), Observable::E1]
            .into_iter()
            .filter_map(|o| {
                let mean = self.mean_series(o);
                let (lo, hi) = mean.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &x| (a.min(x), b.max(x)));
                if hi - lo < NEGLIGIBLE_SPREAD {
                    return None;
                }
                let detection = equilibration::detect(&mean)?;
                if detection.equilibrated() {
                    return Some(Start { observable: o, block: detection.start, ended: true, relaxing: None });
                }
                let mean_from = |from: usize| self.combined(o, &Region { tracks: &self.run, from }).map(|c| c.mean);
                let (Some(late), Some(from_half)) = (mean_from(detection.start), mean_from(half)) else {
                    return Some(Start { observable: o, block: detection.start, ended: false, relaxing: None });
                };
                let left = from_half - late;
                let within = self.target_of(o).is_some_and(|t| left.abs() <= 0.5 * t.tolerance.bound(late));
                Some(if within {
                    let lefts: Vec<f64> =
                        self.run.iter().map(|t| t.mean_from(o, half) - t.mean_from(o, detection.start)).collect();
                    let relaxing = Relaxing { left, noise: replicas::spread_error(&lefts) };
                    Start { observable: o, block: half, ended: true, relaxing: Some(relaxing) }
                } else {
                    Start { observable: o, block: detection.start, ended: false, relaxing: None }
                })
            })
            .collect()
    }

    fn target_of(&self, o: Observable) -> Option<&Target> {
        self.protocol.targets.iter().find(|t| t.observable == o)
    }

    /// The block the averaged part of a search starts at: the second half of the run, or the
    /// detected start when that lies later (a run that has not equilibrated).
    ///
    /// Averaging from the half rather than from the detected start gives every point of the
    /// same parameters that stops at the same strain the same window, so that the slow ageing
    /// of the lattice biases them alike. From the detected start, a point's value followed the
    /// age of its window (solver 0.10.0, alpha = 0, L = 32, gd = 0.03: correlation -0.56 between
    /// value and start, seeds spreading 1.45 times their errors; from the half, 1.1 times:
    /// docs/ACCURACY.md §4).
    fn averaged_from(&self, start: usize) -> usize {
        start.max(self.run[0].blocks().len() / 2)
    }

    fn decide(&self, open_ended: bool) -> Decision {
        let starts = self.starts();
        let start = starts.iter().map(|s| s.block).max().unwrap_or(0);
        let ended = starts.iter().all(|s| s.ended) && !self.run[0].blocks().is_empty();
        let region = self.region(self.averaged_from(start));
        let mut drifting = Vec::new();
        let mut too_drifting = false;
        for s in &starts {
            let Some(drift) = self.drift(s.observable, &region) else { continue };
            if drift.significant() {
                // A drift the target does not care about is reported, not chased.
                let mean = self.combined(s.observable, &region).map_or(0.0, |c| c.mean);
                too_drifting |=
                    self.target_of(s.observable).is_none_or(|t| 0.5 * drift.change.abs() > t.tolerance.bound(mean));
                drifting.push((s.observable, drift));
            }
        }
        let targets_met = (open_ended && !self.protocol.targets.is_empty()).then(|| {
            self.protocol.targets.iter().all(|t| self.combined(t.observable, &region).is_some_and(|c| met(t, &c)))
        });
        Decision { start, ended, drifting, too_drifting, targets_met }
    }

    /// The chance that a search of the same parameters and another seed stops at another
    /// doubling than this one did: that one of the checks its last run passed fails, each with
    /// the chance its statistic's noise carries it across the threshold. Zero for a run that
    /// stopped at its budget, did not search, or did not pass. `drifts` are the region's.
    fn stopping_chance(&self, starts: &[Start], region: &Region, drifts: &[(Observable, Drift)]) -> f64 {
        let Some(decision) = self.decision.as_ref().filter(|d| d.steady()) else { return 0.0 };
        if self.stopped_by_budget || self.search_length >= self.steps(self.protocol.budget) {
            return 0.0;
        }
        let mut chances = Vec::new();
        for s in starts {
            let Some(c) = self.combined(s.observable, region) else { continue };
            let tolerance = self.target_of(s.observable).map(|t| t.tolerance.bound(c.mean));
            // What is left of the transient, the difference of two nested means (from the half
            // and from the detected start): its noise is the replicas' spread of theirs, which
            // the slow modes common to both means leave out (with one replica, the error of the
            // longer mean, that of a difference of nested means half as long).
            if let (Some(r), Some(t)) = (s.relaxing, tolerance) {
                chances.push(stopping::fails(r.left.abs(), 0.5 * t, r.noise.unwrap_or(c.error)));
            }
            if let Some((_, drift)) = drifts.iter().find(|(x, _)| *x == s.observable) {
                let threshold = tolerance.map_or(0.0, |t| 2.0 * t).max(DRIFT_Z * drift.error);
                chances.push(stopping::fails(drift.change.abs(), threshold, drift.error));
            }
        }
        if decision.targets_met.is_some() {
            // An error from R replicas is uncertain by about 1 / sqrt(2 (R - 1)) of itself.
            let relative = 1.0 / (2.0 * (self.run.len().max(2) - 1) as f64).sqrt();
            for t in &self.protocol.targets {
                let Some(c) = self.combined(t.observable, region) else { continue };
                chances.push(stopping::fails(
                    c.error,
                    t.tolerance.bound(c.mean).max(NEGLIGIBLE_SPREAD),
                    relative * c.error,
                ));
            }
        }
        stopping::any(chances)
    }

    /// The replicas' mean series of `o` over the run tracks.
    fn mean_series(&self, o: Observable) -> Vec<f64> {
        let n = self.run[0].blocks().len();
        let r = self.run.len() as f64;
        (0..n).map(|i| self.run.iter().map(|t| t.blocks()[i].get(o)).sum::<f64>() / r).collect()
    }

    /// The averaged part: the window tracks when a window was opened, else the run tracks from
    /// block `start`.
    fn region(&self, start: usize) -> Region<'_> {
        match &self.window {
            Some(w) => Region { tracks: w, from: 0 },
            None => Region { tracks: &self.run, from: start },
        }
    }

    /// Per replica, the analysis of `o` over blocks `[from, to)` (its mean over every step when
    /// the range runs to the end).
    fn analyses(&self, o: Observable, tracks: &[Track], from: usize, to: Option<usize>) -> Option<Vec<Correlated>> {
        tracks
            .iter()
            .map(|t| {
                let blocks = t.blocks();
                let end = to.unwrap_or(blocks.len()).min(blocks.len());
                let series: Vec<f64> = blocks[from.min(end)..end].iter().map(|b| b.get(o)).collect();
                let mut c = autocorr::analyse(&series)?;
                if to.is_none() {
                    c.mean = t.mean_from(o, from);
                }
                Some(c)
            })
            .collect()
    }

    fn combined(&self, o: Observable, region: &Region) -> Option<Combined> {
        let per = self.analyses(o, region.tracks, region.from, None)?;
        replicas::combine(&per, region.blocks())
    }

    /// The change of `o`'s mean from the first half of `region` to the second.
    fn drift(&self, o: Observable, region: &Region) -> Option<Drift> {
        let (late, (from, mid)) = region.halves();
        let early = replicas::combine(&self.analyses(o, region.tracks, from, Some(mid))?, mid - from)?;
        let late = replicas::combine(&self.analyses(o, late.tracks, late.from, None)?, late.blocks())?;
        Some(Drift { change: late.mean - early.mean, error: early.error.hypot(late.error) })
    }

    /// The averages with their errors, how the steady state was reached, and the warnings a
    /// reader needs; `sites` per replica for the plastic rate, `lattice` for `e3` and the
    /// systematic errors.
    pub fn finish(&self, sites: usize, lattice: bool) -> Averages {
        match &self.cycles {
            Some(cycles) => self.finish_periodic(cycles),
            None => self.finish_noisy(sites, lattice),
        }
    }

    /// [`Averager::finish`] by the noise estimators.
    fn finish_noisy(&self, sites: usize, lattice: bool) -> Averages {
        let starts = self.starts();
        let t0 = starts.iter().map(|s| s.block).max().unwrap_or(0);
        let block = self.run[0].block_steps();
        let from = self.averaged_from(t0);
        let region = self.region(from);
        let per_step = self.unit_per_step();
        let unit = self.unit();
        let at = |steps: u64| steps as f64 * per_step;
        let region_start = match &self.window {
            Some(_) => self.window_start,
            None => from as u64 * block,
        };
        let total = self.run[0].steps();
        let mut warnings = Vec::new();

        let block_unit = region.tracks[0].block_steps() as f64 * per_step;
        let window = [at(region_start), at(total)];
        // How much the monitored means still move across the averaged part, and, for a lattice
        // (which ages; one site renews itself at every jump and does not), what that predicts
        // for a run twice as long.
        let drifts: Vec<(Observable, Drift)> = [self.measured(), Observable::E1]
            .into_iter()
            .filter_map(|o| self.drift(o, &region).map(|d| (o, d)))
            .collect();
        let systematic = |o: Observable| {
            let (_, d) = drifts.iter().find(|(x, _)| *x == o).filter(|_| lattice)?;
            Some(ageing::next_doubling(window, self.age, d.change).abs())
        };
        // What stopping at another doubling would change, with the chance of it.
        let chance = if lattice { self.stopping_chance(&starts, &region, &drifts) } else { 0.0 };
        let per_drift = ageing::next_doubling(window, self.age, 1.0);
        let mixture = |o: Observable| {
            let (_, d) = drifts.iter().find(|(x, _)| *x == o).filter(|_| chance > 0.0)?;
            Some(stopping::mixture_error(chance, per_drift * d.change, per_drift.abs() * d.error))
        };
        let mut observables = vec![self.measured(), Observable::E1];
        if lattice {
            observables.push(Observable::E3);
        }
        observables.push(Observable::Energy);
        let mut scalars = Vec::new();
        for o in observables {
            let name = o.name();
            match self.combined(o, &region) {
                Some(c) => scalars.push(Scalar {
                    name: name.into(),
                    value: c.mean,
                    error: Some(mixture(o).map_or(c.error, |m| c.error.hypot(m))),
                    tau: Some(c.tau * block_unit),
                    n_eff: Some(c.n_eff),
                    systematic: systematic(o),
                }),
                None => {
                    scalars.push(Scalar::new(name, region.tracks[0].mean_from(o, region.from), None));
                    if matches!(o, Observable::Stress | Observable::Rate | Observable::E1) {
                        warnings.push(format!("the averaged part is too short for an error of {name}"));
                    }
                }
            }
        }
        for (o, d) in &drifts {
            scalars.push(Scalar::new(&format!("{}_drift", o.name()), d.change, Some(d.error)));
        }
        let region_steps = region.tracks[0].steps_from(region.from);
        let strain_done = match self.drive {
            Drive::Strain { gd } => region_steps as f64 * gd * self.dt,
            // Under stress control the strain done is the mean rate times the time.
            Drive::Stress { .. } => scalars[0].value * region_steps as f64 * self.dt,
        };
        let jumps: u64 = region.tracks.iter().map(|t| t.jumps_from(region.from)).sum();
        let per_replica = jumps as f64 / region.tracks.len() as f64;
        let rate = if strain_done.abs() > 0.0 { per_replica / sites as f64 / strain_done } else { 0.0 };
        scalars.push(Scalar::new("plastic_rate", rate, None));
        scalars.push(Scalar::new("window_strain_done", strain_done, None));

        // Converged: the search found a steady state (or none was searched for), it lasted to
        // the end of the run, and the averaged part does not reach back into the transient far
        // enough to bias its mean.
        let budget = match self.protocol.budget {
            Span::Strain(x) | Span::Time(x) => x,
        };
        let found = self.decision.as_ref().is_none_or(Decision::steady);
        if let Some(d) = self.decision.as_ref().filter(|d| !d.steady()) {
            let why = if !d.ended {
                let still: Vec<&str> = starts.iter().filter(|s| !s.ended).map(|s| s.observable.name()).collect();
                format!("{} still relaxing at {unit} {:.4}", still.join(" and "), at(total))
            } else {
                let drifts: Vec<String> = d
                    .drifting
                    .iter()
                    .map(|(o, x)| format!("{} by {:+.3e} ± {:.1e}", o.name(), x.change, x.error))
                    .collect();
                format!("drifting across the averaged part: {}", drifts.join(", "))
            };
            warnings.push(format!(
                "not converged: no steady state {} within max_{unit} = {budget} ({why}); the averages are over the run after {unit} {:.4}; raise max_{unit}",
                if self.protocol.transient.is_some() { "after the given transient" } else { "detected" },
                at(region_start)
            ));
        } else if let Some(d) = &self.decision {
            for s in &starts {
                if let Some(Relaxing { left, .. }) = s.relaxing {
                    warnings.push(format!(
                        "{} still relaxes after the first half of the run, by less than half its target: averaged from the half ({unit} {:.4}), where what is left of the transient moves the mean by {left:+.3e}",
                        s.observable.name(),
                        at(s.block as u64 * block)
                    ));
                }
            }
            for (o, x) in &d.drifting {
                warnings.push(format!(
                    "{} drifts slowly, by {:+.3e} ± {:.1e} between the halves of the averaged part: below its target, so the run stopped; a run twice as long would move its mean by about {:+.3e}{}",
                    o.name(),
                    x.change,
                    x.error,
                    ageing::next_doubling(window, self.age, x.change),
                    if lattice { " (stated as its systematic error)" } else { "" }
                ));
            }
        }
        let lasted = starts.iter().all(|s| s.ended);
        if found && !lasted {
            let moved: Vec<&str> = starts.iter().filter(|s| !s.ended).map(|s| s.observable.name()).collect();
            warnings.push(format!(
                "not converged: {} relaxed again after the steady state was found; the detected start moved to {unit} {:.4} of {:.4}",
                moved.join(" and "),
                at(t0 as u64 * block),
                at(total)
            ));
        }
        let mut consistent = true;
        if self.window.is_some() && region_start < t0 as u64 * block {
            let steady = Region { tracks: &self.run, from: t0 };
            for o in starts.iter().map(|s| s.observable) {
                let (Some(a), Some(b)) = (self.combined(o, &region), self.combined(o, &steady)) else { continue };
                // Nested means: the variance of their difference is the difference of variances.
                let diff_err = (b.error * b.error - a.error * a.error).abs().sqrt().max(f64::MIN_POSITIVE);
                let z = (a.mean - b.mean).abs() / diff_err;
                if z > CONSISTENT_Z {
                    consistent = false;
                    warnings.push(format!(
                        "not converged: the averaged part starts at {unit} {:.4}, before the steady state detected at {:.4}, and its {} differs from the steady part's by {z:.1} errors; lengthen the transient",
                        at(region_start),
                        at(t0 as u64 * block),
                        o.name()
                    ));
                }
            }
        }
        let converged = found && lasted && consistent;

        // Judged on the averaged part whatever fixed it (a search, or a given window): a window
        // too short for the targets says so as a search at its budget does.
        let misses: Vec<String> = self
            .protocol
            .targets
            .iter()
            .filter_map(|t| {
                let c = self.combined(t.observable, &region);
                let (error, bound) = match c {
                    Some(c) if met(t, &c) => return None,
                    Some(c) => (format!("{:.3e}", c.error), t.tolerance.bound(c.mean)),
                    None => ("none (too short for an error)".into(), t.tolerance.bound(scalars[0].value)),
                };
                let within = match self.protocol.window {
                    Some(w) => format!("in the fixed window ({} = {})", window_field(w), span_value(w)),
                    None => format!("within max_{unit} = {budget}"),
                };
                Some(format!("target error of {} not met {within}: {error} against {bound:.3e}", t.observable.name()))
            })
            .collect();
        let targets_met = (!self.protocol.targets.is_empty()).then_some(misses.is_empty());
        warnings.extend(misses);
        for o in [self.measured(), Observable::E1] {
            let Some(c) = self.combined(o, &region) else { continue };
            let name = o.name();
            if let Some(between) = c.between.filter(|&b| self.run.len() >= 3 && b > SPREAD_WARNING * c.within) {
                warnings.push(format!(
                    "the replicas' {name} spread {:.1}x more than each run's own error says: slow or metastable states; the error stated is the spread",
                    between / c.within.max(f64::MIN_POSITIVE)
                ));
            }
            if self.run.len() == 1 && !c.settled {
                warnings.push(format!(
                    "the autocorrelation of {name} outlasts the averaged part: its error is a lower bound (use replicas or a longer run)"
                ));
            }
        }
        let stopped = if self.decision.is_none() {
            "fixed"
        } else if self.stopped_by_budget {
            "budget"
        } else {
            "steady"
        };
        let convergence = Convergence {
            converged,
            unit: unit.into(),
            equilibration: at((t0 as u64 * block).min(total)),
            run: at(total),
            budget,
            replicas: self.run.len() as u32,
            window,
            target_met: targets_met,
            stopped: stopped.into(),
            stop_chance: chance,
        };
        let measured = scalars[0].clone();
        Averages { scalars, convergence, warnings, measured }
    }
}

/// Whether a mean meets its target; a mean that is round-off (`e1` at `alpha = 0`) always does.
fn met(t: &Target, c: &Combined) -> bool {
    c.error <= t.tolerance.bound(c.mean).max(NEGLIGIBLE_SPREAD)
}

/// The field that fixed a window of `span`.
fn window_field(span: Span) -> &'static str {
    match span {
        Span::Strain(_) => "window_strain",
        Span::Time(_) => "window_time",
    }
}

fn span_value(span: Span) -> f64 {
    match span {
        Span::Strain(x) | Span::Time(x) => x,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::spec::Tolerance;

    /// A lattice point of the draft preset with a fixed `window_strain: 1` read `converged: yes`,
    /// `target_met: null` with a statistical error 15 times its target: a fixed window is judged
    /// against its targets too.
    #[test]
    fn a_fixed_window_that_misses_its_target_says_so() {
        let protocol = Protocol {
            transient: Some(Span::Strain(1.0)),
            window: Some(Span::Strain(1.0)),
            first_run: Span::Strain(1.0),
            budget: Span::Strain(2.0),
            targets: vec![Target { observable: Observable::Stress, tolerance: Tolerance::Relative(0.01) }],
            replicas: 2,
        };
        let outcome = |noise: f64| {
            let mut avg = Averager::new(&protocol, Drive::Strain { gd: 0.1 }, 0.01, 2);
            avg.open_window();
            for i in 0..4000u64 {
                for r in 0..2 {
                    let wobble = noise * (((i * 7919 + r as u64 * 104_729) % 1000) as f64 / 500.0 - 1.0);
                    let v = [1.0 + wobble, 0.1, 0.01, 0.0];
                    avg.run[r].push(v, 0, || 0.5);
                    avg.window.as_mut().unwrap()[r].push(v, 0, || 0.5);
                }
            }
            avg.finish(16, true)
        };
        let missed = outcome(5.0);
        assert_eq!(missed.convergence.target_met, Some(false), "{:?}", missed.scalars[0]);
        assert!(
            missed
                .warnings
                .iter()
                .any(|w| w.contains("target error of sigma not met in the fixed window (window_strain = 1)")),
            "{:?}",
            missed.warnings
        );
        let met = outcome(1e-4);
        assert_eq!(met.convergence.target_met, Some(true), "{:?}", met.scalars[0]);
    }
}
