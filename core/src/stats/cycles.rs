//! The steady state of a deterministic stick-slip cycle: the one-site model with the smooth or
//! cuspy potential, whose steady state under a constant drive is periodic, not noisy.
//!
//! The noise estimators ([`autocorr`], [`equilibration`]) misread a periodic series: its
//! "autocorrelation time" is its period, a window that holds a fraction of a period more or less
//! moves its mean by a fraction of the cycle's amplitude, and a detector looking for the end of
//! a noisy transient finds one at every slip. The honest mean of a periodic series is over whole
//! periods. A [`Cycles`] sums every step's observables and marks each slip (the strain crossing
//! into the next basin of `U2`, [`crate::one_site::StepSample::slipped`]); the slips are the
//! periods' ends, so the mean between two marks is over whole periods to the step.
//!
//! [`Cycles::analyse`] takes the periods after a given step and finds where they settle: the
//! earliest period from which every two successive periods' means agree within what the
//! sampling allows (a period of `L` steps whose values span `range` can shift its mean by about
//! `range / L` with where its ends fall between steps). The mean is over the settled periods;
//! its error combines the spread of their means (the standard error over the periods) and that
//! sampling at the ends of the averaged span. Fewer than two settled periods is not a steady
//! state.
//!
//! [`autocorr`]: super::autocorr
//! [`equilibration`]: super::equilibration

use crate::snapshot::{Reader, SnapshotError, Writer};

/// Observables summed: those of a track's step ([`super::track::StepValues`]) and the energy.
pub const OBSERVABLES: usize = 5;

/// Marks kept: a run with more slips keeps every other one (whole pairs of periods).
const CAPACITY: usize = 4096;

/// Below this a difference is round-off (as [`crate::scenes`]' averaging's negligible spread).
const NEGLIGIBLE: f64 = 1e-9;

/// The end of a period: the step a slip completed, and the sums of every step up to it.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Mark {
    step: u64,
    sums: [f64; OBSERVABLES],
    /// The span (max - min) of each observable over the period that ends here.
    range: [f64; OBSERVABLES],
}

/// Per-step sums of a run's observables and the steps its slips completed.
#[derive(Debug, Clone, PartialEq)]
pub struct Cycles {
    steps: u64,
    sums: [f64; OBSERVABLES],
    /// The least and greatest values since the last mark.
    low: [f64; OBSERVABLES],
    high: [f64; OBSERVABLES],
    marks: Vec<Mark>,
}

impl Default for Cycles {
    fn default() -> Self {
        Self {
            steps: 0,
            sums: [0.0; OBSERVABLES],
            low: [f64::INFINITY; OBSERVABLES],
            high: [f64::NEG_INFINITY; OBSERVABLES],
            marks: Vec::new(),
        }
    }
}

/// The periodic steady state of one observable.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Periodic {
    pub mean: f64,
    pub error: f64,
    /// Whole periods averaged.
    pub periods: usize,
    /// Steps per period, on average over those.
    pub period_steps: f64,
    /// The step the averaged periods start at (a slip).
    pub from: u64,
    /// The step they end at (the last slip).
    pub to: u64,
    /// Every two successive averaged periods agree, and there are at least two.
    pub settled: bool,
    /// The last two periods' means, later minus earlier (0 with fewer than two periods).
    pub last_change: f64,
}

impl Cycles {
    /// Adds a step's values; `slipped` when the step completed a slip.
    #[inline]
    pub fn push(&mut self, values: [f64; OBSERVABLES], slipped: bool) {
        self.steps += 1;
        for (k, v) in values.into_iter().enumerate() {
            self.sums[k] += v;
            self.low[k] = self.low[k].min(v);
            self.high[k] = self.high[k].max(v);
        }
        if slipped {
            let range = std::array::from_fn(|k| (self.high[k] - self.low[k]).max(0.0));
            self.marks.push(Mark { step: self.steps, sums: self.sums, range });
            self.low = [f64::INFINITY; OBSERVABLES];
            self.high = [f64::NEG_INFINITY; OBSERVABLES];
            if self.marks.len() == CAPACITY {
                self.thin();
            }
        }
    }

    /// Keeps the first mark and every other one after it: periods merge pairwise (each pair
    /// keeping the larger range), a last odd one stays as it is.
    fn thin(&mut self) {
        let mut kept = vec![self.marks[0]];
        for pair in self.marks[1..].chunks(2) {
            let last = pair[pair.len() - 1];
            let range = std::array::from_fn(|k| pair.iter().map(|m| m.range[k]).fold(0.0, f64::max));
            kept.push(Mark { range, ..last });
        }
        self.marks = kept;
    }

    /// Steps pushed.
    pub fn steps(&self) -> u64 {
        self.steps
    }

    /// Slips marked (fewer than happened once the marks were thinned).
    pub fn marks(&self) -> usize {
        self.marks.len()
    }

    /// The first slip completed at or after step `from`.
    pub fn first_slip(&self, from: u64) -> Option<u64> {
        self.marks.iter().map(|m| m.step).find(|&s| s >= from)
    }

    /// The periodic steady state of observable `k` over the whole periods that start at or after
    /// step `from`; `None` without two slips there.
    pub fn analyse(&self, k: usize, from: u64) -> Option<Periodic> {
        let marks: Vec<&Mark> = self.marks.iter().filter(|m| m.step >= from).collect();
        if marks.len() < 2 {
            return None;
        }
        let means: Vec<f64> =
            marks.windows(2).map(|w| (w[1].sums[k] - w[0].sums[k]) / (w[1].step - w[0].step) as f64).collect();
        // What the sampling of a period's ends can move its mean by.
        let sampling = |i: usize| marks[i + 1].range[k] / (marks[i + 1].step - marks[i].step) as f64;
        let agree = |i: usize| (means[i + 1] - means[i]).abs() <= 2.0 * (sampling(i) + sampling(i + 1)) + NEGLIGIBLE;
        let mut first = means.len() - 1;
        while first > 0 && agree(first - 1) {
            first -= 1;
        }
        let settled = first + 1 < means.len();
        let (start, end) = (marks[first], marks[marks.len() - 1]);
        let steps = (end.step - start.step) as f64;
        let mean = (end.sums[k] - start.sums[k]) / steps;
        let kept = &means[first..];
        let n = kept.len() as f64;
        let spread = if kept.len() > 1 {
            let m = kept.iter().sum::<f64>() / n;
            (kept.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (n - 1.0) / n).sqrt()
        } else {
            0.0
        };
        let ends = marks[first + 1..].iter().map(|m| m.range[k]).fold(0.0, f64::max) / steps;
        let last_change = if means.len() > 1 { means[means.len() - 1] - means[means.len() - 2] } else { 0.0 };
        Some(Periodic {
            mean,
            error: spread.hypot(ends),
            periods: kept.len(),
            period_steps: steps / n,
            from: start.step,
            to: end.step,
            settled,
            last_change,
        })
    }

    /// Appends the state to `w`.
    pub fn save_state(&self, w: &mut Writer) {
        w.u64(self.steps);
        for x in self.sums.iter().chain(&self.low).chain(&self.high) {
            w.f64(*x);
        }
        w.u64(self.marks.len() as u64);
        for m in &self.marks {
            w.u64(m.step);
            for x in m.sums.iter().chain(&m.range) {
                w.f64(*x);
            }
        }
    }

    /// The cycles [`Cycles::save_state`] wrote.
    pub fn restore_state(r: &mut Reader<'_>) -> Result<Self, SnapshotError> {
        let steps = r.u64()?;
        let (sums, low, high) = (read_values(r)?, read_values(r)?, read_values(r)?);
        let n = r.u64()?;
        if n >= CAPACITY as u64 {
            return Err(SnapshotError::Mismatch(format!("{n} slips marked")));
        }
        let marks = (0..n)
            .map(|_| Ok(Mark { step: r.u64()?, sums: read_values(r)?, range: read_values(r)? }))
            .collect::<Result<_, SnapshotError>>()?;
        Ok(Self { steps, sums, low, high, marks })
    }
}

fn read_values(r: &mut Reader<'_>) -> Result<[f64; OBSERVABLES], SnapshotError> {
    let mut a = [0.0; OBSERVABLES];
    for x in &mut a {
        *x = r.f64()?;
    }
    Ok(a)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A sawtooth of period `period` steps (not an integer), rising from 0 to 1 and slipping
    /// back, plus a transient `a exp(-step / decay)`: its steady mean is 1/2.
    fn sawtooth(steps: u64, period: f64, a: f64, decay: f64) -> Cycles {
        let mut c = Cycles::default();
        let mut phase_before = 0.0;
        for i in 0..steps {
            let x = i as f64 / period;
            let phase = x - x.floor();
            let v = phase + a * (-(i as f64) / decay).exp();
            c.push([v, 1.0, 0.0, 0.0, 2.0 * v], phase < phase_before);
            phase_before = phase;
        }
        c
    }

    #[test]
    fn whole_periods_of_a_sawtooth_give_its_mean_within_the_error() {
        let c = sawtooth(20_000, 628.3, 0.0, 1.0);
        let p = c.analyse(0, 0).unwrap();
        assert!(p.settled);
        assert_eq!(p.periods, 30);
        assert!((p.period_steps - 628.3).abs() < 1.0, "{}", p.period_steps);
        // Samples at every phase of the ramp (the period is no whole number of steps) average 1/2.
        assert!((p.mean - 0.5).abs() <= 2.0 * p.error, "{} ± {}", p.mean, p.error);
        assert!(p.error < 2e-3, "error {}", p.error);
        // From the middle of a period on: the whole periods after the next slip, as exact.
        let late = c.analyse(0, 5_000).unwrap();
        assert!(late.from >= 5_000 && late.periods == 23, "{late:?}");
        assert!((late.mean - 0.5).abs() <= 2.0 * late.error, "{late:?}");
        assert_eq!(c.analyse(4, 0).unwrap().mean, 2.0 * p.mean);
    }

    #[test]
    fn a_transient_is_left_out_of_the_settled_periods() {
        let c = sawtooth(40_000, 500.0, 0.5, 2_000.0);
        let p = c.analyse(0, 0).unwrap();
        assert!(p.settled);
        // Successive periods' means differ by 0.5 (1 - e^-1/4) e^-(step / 2000), below the
        // sampling bound 2 (1/500 + 1/500) from step 5 300 on.
        assert!(p.from > 5_000 && p.from < 6_500, "settled from step {}", p.from);
        assert!((p.mean - 0.5).abs() <= 2.0 * p.error, "{p:?}");
        // A series still relaxing at its end has not settled.
        let c = sawtooth(3_000, 500.0, 0.5, 20_000.0);
        assert!(!c.analyse(0, 0).unwrap().settled);
    }

    #[test]
    fn without_two_slips_there_is_no_period() {
        let c = sawtooth(700, 500.0, 0.0, 1.0);
        assert_eq!(c.analyse(0, 0), None);
    }

    #[test]
    fn thinned_marks_keep_whole_periods_and_a_restored_state_goes_on() {
        let c = sawtooth((CAPACITY as u64 + 10) * 20, 20.0, 0.0, 1.0);
        assert!(c.marks() < CAPACITY);
        let p = c.analyse(0, 0).unwrap();
        assert!(p.period_steps > 35.0 && p.period_steps <= 40.0, "pairs of periods: {}", p.period_steps);
        assert!((p.mean - (0.5 - 0.5 / 20.0)).abs() < 1e-9, "{}", p.mean);
        let mut w = Writer::new();
        c.save_state(&mut w);
        let payload = w.into_payload();
        let mut r = Reader::new(&payload);
        let back = Cycles::restore_state(&mut r).unwrap();
        r.finish().unwrap();
        assert_eq!(back, c);
    }
}
