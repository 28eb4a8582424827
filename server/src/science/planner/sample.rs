//! What the planners share: the levers a planner may pull, the points it picks (a round, or why
//! it stops) and the initial design, for every planner; and for the planners of the goals other
//! than the Herschel-Bulkley fit ([`super::slope`], [`super::bisection`], [`super::mean`]) a
//! done point as one number `y` measured at the axis value `x` the planner chooses.

use std::fmt;

use super::{Range, Stop};

/// A done point of the goal's fit: `y` (with its stated error) at the axis value `x`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sample {
    pub x: f64,
    pub y: f64,
    /// Its stated error (positive).
    pub err: f64,
    /// Core-seconds it took.
    pub seconds: f64,
}

/// The samples at one `x`, combined by inverse variance.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Combined {
    pub x: f64,
    pub y: f64,
    pub err: f64,
    /// Samples combined.
    pub count: usize,
}

/// The samples combined per `x` by inverse variance, in increasing `x`.
pub fn combine(samples: &[Sample]) -> Vec<Combined> {
    let mut xs: Vec<f64> = samples.iter().map(|s| s.x).collect();
    xs.sort_by(f64::total_cmp);
    xs.dedup();
    xs.into_iter()
        .map(|x| {
            let (sw, swy, count) = samples.iter().filter(|s| s.x == x).fold((0.0, 0.0, 0), |(sw, swy, n), s| {
                let w = 1.0 / (s.err * s.err);
                (sw + w, swy + w * s.y, n + 1)
            });
            Combined { x, y: swy / sw, err: sw.sqrt().recip(), count }
        })
        .collect()
}

/// [`combine`] for samples that differ by seed alone (no target of their own), each value's
/// error the larger of its own and the seeds' scatter over `sqrt(count)`.
///
/// The scatter is pooled over every value with several samples (`sum (y - mean)^2 / sum (n - 1)`)
/// and applies to every value, one sample or many: a run's stated error is of its time average
/// and cannot see how disorder realisations differ, which on a small lattice is the larger part
/// (`strain_cv_exponent` at L = 32: seeds 0.03 apart where each states 0.01). Without a value of
/// several samples the stated errors stand.
pub fn combine_seeds(samples: &[Sample]) -> Vec<Combined> {
    let means = combine(samples);
    let (squares, dof) = means.iter().filter(|m| m.count > 1).fold((0.0, 0usize), |(sq, dof), m| {
        let here: f64 = samples.iter().filter(|s| s.x == m.x).map(|s| (s.y - m.y).powi(2)).sum();
        (sq + here, dof + m.count - 1)
    });
    let scatter = if dof > 0 { squares / dof as f64 } else { 0.0 };
    means.into_iter().map(|m| Combined { err: m.err.max((scatter / m.count as f64).sqrt()), ..m }).collect()
}

/// The median of the samples' own errors: what a new point is expected to reach.
pub fn typical_error(samples: &[Sample]) -> f64 {
    let mut errs: Vec<f64> = samples.iter().map(|s| s.err).collect();
    errs.sort_by(f64::total_cmp);
    errs[errs.len() / 2]
}

/// What a planner may choose, and what a point costs.
pub struct Levers<'a> {
    /// The values of the axis it chooses from.
    pub range: Range,
    /// The axis's field (`p`, `alpha`), for the reasons it gives.
    pub axis: &'static str,
    /// Whether points take a per-point `target` of `y` (lattice points of a time-averaged `y`).
    pub targets: bool,
    /// Whether another seed at a value done is another measurement (a lattice, or a one-site
    /// point with the stochastic potential; the smooth one-site potential draws no random number).
    pub replicas: bool,
    /// Values of the initial design.
    pub initial_points: usize,
    /// Points a round adds at most (per group).
    pub max_per_round: usize,
    /// Predicted core-seconds of a point at `x` run to an absolute error `target` of `y`.
    pub cost: &'a dyn Fn(f64, Option<f64>) -> f64,
}

impl fmt::Debug for Levers<'_> {
    fn fmt(&self, f: &mut fmt::Formatter) -> fmt::Result {
        f.debug_struct("Levers")
            .field("range", &self.range)
            .field("axis", &self.axis)
            .field("targets", &self.targets)
            .field("replicas", &self.replicas)
            .field("initial_points", &self.initial_points)
            .field("max_per_round", &self.max_per_round)
            .finish_non_exhaustive()
    }
}

/// A point to run.
#[derive(Debug, Clone, PartialEq)]
pub struct Pick {
    pub x: f64,
    /// Its per-point target, an absolute error of `y` (`None`: the preset's).
    pub target: Option<f64>,
    /// Another point at a value done: it needs a seed of its own.
    pub another: bool,
    /// Why it was chosen, as the sweep's points show it.
    pub why: String,
    /// Core-seconds the planner expects it to cost.
    pub seconds: f64,
}

/// What a planner says for a group.
#[derive(Debug, Clone, PartialEq)]
pub enum Plan {
    Stop(Stop),
    Round(Vec<Pick>),
}

impl Plan {
    /// A round of the points chosen; with none, `budget` when one that would help was priced
    /// out, else `no_candidate`.
    pub fn of(round: Vec<Pick>, priced_out: bool) -> Plan {
        match (round.is_empty(), priced_out) {
            (false, _) => Plan::Round(round),
            (true, true) => Plan::Stop(Stop::Budget),
            (true, false) => Plan::Stop(Stop::NoCandidate),
        }
    }
}

/// The initial design: `levers.initial_points` values spaced over the range, away from the
/// values `done`, or `budget` when the budget cannot pay for them.
pub fn initial(levers: &Levers, done: &[f64], budget_left: f64) -> Plan {
    let mut round = Vec::new();
    let mut left = budget_left;
    for x in levers.range.grid(levers.initial_points) {
        if done.iter().any(|&d| levers.range.near(d, x)) {
            continue;
        }
        let seconds = (levers.cost)(x, None);
        if !(seconds.is_finite() && seconds <= left) {
            return Plan::Stop(Stop::Budget);
        }
        left -= seconds;
        round.push(Pick { x, target: None, another: false, why: "initial design".into(), seconds });
    }
    if round.is_empty() {
        Plan::Stop(Stop::NoCandidate)
    } else {
        Plan::Round(round)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn samples_at_one_value_combine_by_inverse_variance() {
        let s = |x: f64, y: f64, err: f64| Sample { x, y, err, seconds: 1.0 };
        let c = combine_seeds(&[s(0.5, 4.0, 0.2), s(0.0, 1.0, 0.1), s(0.5, 3.9, 0.1)]);
        assert_eq!((c.len(), c[0].x, c[1].count), (2, 0.0, 2));
        assert!((c[1].y - (4.0 * 0.2 + 3.9 * 0.8)).abs() < 1e-12, "{c:?}");
        // Weights 25 and 100; the two seeds' scatter (0.0032 / 2 seeds) is smaller.
        assert!((c[1].err - 125f64.sqrt().recip()).abs() < 1e-12, "{c:?}");
    }

    /// Seeds that scatter beyond their stated errors: the scatter, pooled, is every value's
    /// floor, a value of one seed included.
    #[test]
    fn the_seeds_scatter_floors_every_values_error() {
        let s = |x: f64, y: f64| Sample { x, y, err: 0.001, seconds: 1.0 };
        let c = combine_seeds(&[s(0.0, 1.0), s(0.0, 1.2), s(0.5, 2.0), s(1.0, 3.0), s(1.0, 3.2)]);
        // Pooled: (0.02 + 0.02) / 2 = 0.02 a seed.
        assert!((c[0].err - 0.01f64.sqrt()).abs() < 1e-12, "{c:?}");
        assert!((c[1].err - 0.02f64.sqrt()).abs() < 1e-12, "{c:?}");
    }
}
