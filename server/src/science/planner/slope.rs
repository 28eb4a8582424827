//! The planner of a slope goal: the slope of a straight line `y = a + b x` to a stated error,
//! as the core's sweep fits find it (`core::analysis::fit::line`): a failure envelope's
//! `sin phi` (`sigma` against `p`, per alpha), local friction's `sin phi0`, the slip angle's
//! slope against alpha.
//!
//! With fewer than two values done it proposes the initial design (the range's two ends and its
//! middle: three values, so that the line's misfit shows). Then the line's
//! stated slope error decides `met`; otherwise each candidate is scored by the slope variance
//! it removes per core-second. The variance is `(F^-1)_bb`, `F` the line's Fisher matrix
//! `sum_i w_i (1, x_i)(1, x_i)^T`; adding weight `dw` at `x` adds `dw (1, x)(1, x)^T`, so the
//! update is exact in three running sums. As in the Herschel-Bulkley planner, each value's
//! variance is scaled by `max(chi2/dof, 1)`, and the part of that scale its error bars do not
//! explain (misfit) stays in the value's variance whatever is added there. The candidates:
//!
//! - a new value on a grid of the range, away from the values done, at the median error of the
//!   points done (and tighter, down to 0.15 of it, where points take a target);
//! - more at a value done: a tighter target there (its error down to 0.15 of it), or, where
//!   points take no target but seeds differ, another seed.
//!
//! A round first looks for the cheapest one or two candidates that bring the predicted error
//! to its aim; only when none does it takes the one that removes the most variance per
//! core-second, and looks again.
//!
//! For a line the slope is best pinned by the ends of the range, so rounds mostly add there;
//! the middle of the initial design keeps the misfit in view.

use yieldsweep_core::analysis::fit::{self, Datum};
use yieldsweep_core::spec::Tolerance;

use super::sample::{combine, initial, typical_error, Combined, Levers, Pick, Plan, Sample};
use super::{Standing, Stop};

/// The targets a candidate may take, as fractions of the error it starts from (1 down to 0.15,
/// each 0.87 of the last): a point's transient is paid once, so one tight point can cost less
/// than several loose ones, and a fine ladder lets a round stop close to its aim.
fn tighter() -> impl Iterator<Item = f64> {
    (0..14).map(|i| 0.87f64.powi(i))
}

/// `sum w`, `sum w x`, `sum w x^2` of a design: the line's Fisher matrix.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Sums {
    s0: f64,
    s1: f64,
    s2: f64,
}

impl Sums {
    /// The design `(x_i, v_i)`, `v_i` each value's effective variance.
    pub fn of(design: &[(f64, f64)]) -> Sums {
        let mut sums = Sums::default();
        for &(x, v) in design {
            sums.add(x, 1.0 / v);
        }
        sums
    }

    /// The slope's variance (infinite while the design cannot determine it).
    pub fn variance(&self) -> f64 {
        let det = self.s0 * self.s2 - self.s1 * self.s1;
        if det > 1e-12 * self.s0 * self.s2 {
            self.s0 / det
        } else {
            f64::INFINITY
        }
    }

    /// The slope's variance once the weight at `x` grows by `dw`.
    pub fn variance_with(&self, x: f64, dw: f64) -> f64 {
        let mut more = *self;
        more.add(x, dw);
        more.variance()
    }

    pub fn add(&mut self, x: f64, dw: f64) {
        self.s0 += dw;
        self.s1 += dw * x;
        self.s2 += dw * x * x;
    }
}

/// The line fitted to the combined values, as the core fits it.
fn line(data: &[Combined]) -> Option<fit::Line> {
    let data: Vec<Datum> = data.iter().map(|d| Datum { x: d.x, y: d.y, err: Some(d.err) }).collect();
    fit::line(&data)
}

/// The goal's standing on the group's samples: the slope and its stated error (what a uniform
/// grid reaches, in the tests).
#[cfg(test)]
fn standing(tolerance: Tolerance, samples: &[Sample]) -> Standing {
    let data = combine(samples);
    match (data.len() >= 2).then(|| line(&data)).flatten() {
        Some(l) => Standing { value: Some(l.slope), error: Some(l.slope_err), bound: Some(tolerance.bound(l.slope)) },
        None => Standing::default(),
    }
}

/// A candidate point before it is chosen.
#[derive(Debug, Clone, Copy)]
struct Candidate {
    x: f64,
    target: Option<f64>,
    weight: f64,
    seconds: f64,
    /// For more at a value done, the error the value had.
    more_of: Option<f64>,
}

/// The next round for one group, given the core-seconds of the budget still left.
pub fn plan(tolerance: Tolerance, levers: &Levers, samples: &[Sample], budget_left: f64) -> (Standing, Plan) {
    let data = combine(samples);
    if data.len() < 2 {
        return (Standing::default(), initial(levers, &data.iter().map(|d| d.x).collect::<Vec<_>>(), budget_left));
    }
    let Some(l) = line(&data) else { return (Standing::default(), Plan::Stop(Stop::NoCandidate)) };
    let bound = tolerance.bound(l.slope);
    let standing = Standing { value: Some(l.slope), error: Some(l.slope_err), bound: Some(bound) };
    if l.slope_err <= bound {
        return (standing, Plan::Stop(Stop::Met));
    }
    let scale = l.chi2_dof.max(1.0);
    // Misfit only when the scatter is clearly beyond the error bars (chi2/dof two standard
    // deviations above 1): a reduced chi-square of a few degrees of freedom scatters widely,
    // and counting that noise as misfit would send every new point to a new value.
    let dof = data.len().saturating_sub(2).max(1) as f64;
    let misfit_share = if scale > 1.0 + 2.0 * (2.0 / dof).sqrt() { scale - 1.0 } else { 0.0 };
    let misfit = |e: f64| e * e * misfit_share;
    let mut sums = Sums::of(&data.iter().map(|d| (d.x, d.err * d.err * scale)).collect::<Vec<_>>());
    let typical = typical_error(samples);
    let mut candidates = Vec::new();
    for x in levers.range.grid(33) {
        if data.iter().any(|d| levers.range.near(d.x, x)) {
            continue;
        }
        let targets: Vec<Option<f64>> =
            if levers.targets { tighter().map(|f| Some(typical * f)).collect() } else { vec![None] };
        for target in targets {
            let e = target.unwrap_or(typical);
            let weight = 1.0 / (e * e + misfit(typical));
            candidates.push(Candidate { x, target, weight, seconds: (levers.cost)(x, target), more_of: None });
        }
    }
    for d in &data {
        let more: Vec<(Option<f64>, f64)> = if levers.targets {
            tighter().map(|f| (Some(d.err * f), d.err * f)).collect()
        } else if levers.replicas {
            vec![(None, typical)]
        } else {
            Vec::new()
        };
        for (target, e) in more {
            let combined = 1.0 / (1.0 / (d.err * d.err) + 1.0 / (e * e));
            let weight = 1.0 / (combined + misfit(d.err)) - 1.0 / (d.err * d.err * scale);
            let seconds = (levers.cost)(d.x, target);
            candidates.push(Candidate { x: d.x, target, weight, seconds, more_of: Some(d.err) });
        }
    }
    // A point the server cannot price (one the core refuses) is no candidate.
    candidates.retain(|c| c.seconds.is_finite() && c.seconds > 0.0 && c.weight > 0.0);
    let aim = (0.85 * bound).powi(2);
    let (mut round, mut left, mut priced_out) = (Vec::new(), budget_left, false);
    while round.len() < levers.max_per_round && sums.variance() > aim {
        let now = sums.variance();
        let room = levers.max_per_round - round.len();
        // The cheapest one or two candidates that reach the aim; else the best single one by
        // variance removed per core-second. Greedy alone would creep up on the aim in small
        // steps (a variance falls as 1 / weight, so the first bit of weight is the most useful
        // per core-second), each paying a point's transient.
        // The cheapest finish (its core-seconds and candidates), the best step (score, candidate).
        let mut finish: Option<(f64, Vec<usize>)> = None;
        let mut best: Option<(f64, usize)> = None;
        for (i, c) in candidates.iter().enumerate() {
            if c.seconds > left {
                priced_out |= sums.variance_with(c.x, c.weight) < now * (1.0 - 1e-3);
                continue;
            }
            let after = sums.variance_with(c.x, c.weight);
            if after <= aim {
                if finish.as_ref().is_none_or(|(s, _)| c.seconds < *s) {
                    finish = Some((c.seconds, vec![i]));
                }
            } else if now - after > 1e-3 * now {
                let score = (now - after) / c.seconds;
                if best.is_none_or(|(s, _)| score > s) {
                    best = Some((score, i));
                }
            }
            if room < 2 {
                continue;
            }
            for (j, d) in candidates.iter().enumerate().skip(i + 1) {
                let seconds = c.seconds + d.seconds;
                if d.x == c.x || seconds > left || finish.as_ref().is_some_and(|(s, _)| seconds >= *s) {
                    continue;
                }
                let mut both = sums;
                both.add(c.x, c.weight);
                both.add(d.x, d.weight);
                if both.variance() <= aim {
                    finish = Some((seconds, vec![i, j]));
                }
            }
        }
        let chosen = match (finish, best) {
            (Some((_, chosen)), _) => chosen,
            (None, Some((_, i))) => vec![i],
            (None, None) => break,
        };
        for i in chosen.iter().copied() {
            let c = candidates[i];
            sums.add(c.x, c.weight);
            left -= c.seconds;
            let (axis, predicted) = (levers.axis, sums.variance().sqrt());
            let why = match c.more_of {
                Some(had) => format!(
                    "more at {axis} = {:.4} (its error was {had:.3e}): goal error predicted {predicted:.3e}",
                    c.x
                ),
                None => format!("new {axis} = {:.4}: goal error predicted {predicted:.3e}", c.x),
            };
            round.push(Pick { x: c.x, target: c.target, another: c.more_of.is_some(), why, seconds: c.seconds });
        }
        // One choice per value a round: another at the same value would be a replica of it.
        let xs: Vec<f64> = chosen.iter().map(|&i| candidates[i].x).collect();
        candidates.retain(|o| !xs.contains(&o.x));
    }
    (standing, Plan::of(round, priced_out))
}

#[cfg(test)]
mod tests {
    //! The planner on a synthetic failure envelope with a known slope: `sigma = 3.6 + 0.3 p`
    //! over `p` in [0, 1], a point's error shrinking as its cost grows (a time average's).

    use super::super::tests::Normal;
    use super::super::{Range, Scale};
    use super::*;

    const SLOPE: f64 = 0.3;
    /// Core-seconds of a point run to error `e`: a transient `T` and the averaging `K / e^2`.
    const K: f64 = 1e-2;
    const T: f64 = 5.0;
    /// The error of a point without a target of its own (the initial design's).
    const LOOSE: f64 = 0.03;

    fn cost(_p: f64, target: Option<f64>) -> f64 {
        let e = target.unwrap_or(LOOSE);
        T + K / (e * e)
    }

    fn levers(cost: &dyn Fn(f64, Option<f64>) -> f64) -> Levers<'_> {
        Levers {
            range: Range { lo: 0.0, hi: 1.0, scale: Scale::Linear },
            axis: "p",
            targets: true,
            replicas: true,
            initial_points: 3,
            max_per_round: 4,
            cost,
        }
    }

    /// Why a goal stopped, its standing then, and the rounds and core-seconds it took.
    fn run(tolerance: Tolerance, budget: f64, seed: u64) -> (Stop, Standing, usize, f64) {
        let mut noise = Normal(seed);
        let levers = levers(&cost);
        let mut done: Vec<Sample> = Vec::new();
        let mut rounds = 0;
        loop {
            let spent: f64 = done.iter().map(|s| s.seconds).sum();
            match plan(tolerance, &levers, &done, budget - spent) {
                (standing, Plan::Stop(stop)) => return (stop, standing, rounds, spent),
                (_, Plan::Round(picks)) => {
                    rounds += 1;
                    assert!(rounds < 60, "the planner never stops");
                    for p in picks {
                        let err = p.target.unwrap_or(LOOSE);
                        let y = 3.6 + SLOPE * p.x + err * noise.next();
                        done.push(Sample { x: p.x, y, err, seconds: cost(p.x, p.target) });
                    }
                }
            }
        }
    }

    /// The cheapest uniform grid (values spaced over [0, 1], all at one error) whose stated
    /// slope error is within `bound` in 9 of 10 noisy repeats, found by trying 3 to 20 values
    /// at 61 errors in order of cost.
    fn cheapest_uniform(bound: f64) -> (f64, usize, f64) {
        let range = levers(&cost).range;
        let mut grids: Vec<(f64, usize, f64)> = (3..=20)
            .flat_map(|count| (0..=60).map(move |step| (count, 1e-3 * 10f64.powf(step as f64 / 30.0))))
            .map(|(count, e)| (count as f64 * cost(0.0, Some(e)), count, e))
            .collect();
        grids.sort_by(|a, b| a.0.total_cmp(&b.0));
        let passes = |count: usize, e: f64| {
            let met = (1..=10)
                .filter(|&seed| {
                    let mut noise = Normal(1000 + seed);
                    let samples: Vec<Sample> = range
                        .grid(count)
                        .into_iter()
                        .map(|x| Sample { x, y: 3.6 + SLOPE * x + e * noise.next(), err: e, seconds: 0.0 })
                        .collect();
                    standing(Tolerance::Absolute(bound), &samples).error.is_some_and(|err| err <= bound)
                })
                .count();
            met >= 9
        };
        grids.into_iter().find(|&(_, count, e)| passes(count, e)).expect("some grid reaches the goal")
    }

    /// Over ten repeats the slope goal is met, within three stated errors of the truth, for
    /// about what the cheapest uniform grid costs that reaches the same error. For a line that
    /// grid is three values, close to the best design already (the middle value is the waste);
    /// a user finds it only by trying grids, the goal sweep without trying.
    #[test]
    fn a_slope_goal_is_met_for_about_the_cheapest_uniform_grid() {
        let bound = 0.01;
        let (uniform, count, e) = cheapest_uniform(bound);
        let mut costs = Vec::new();
        for seed in 1..=10 {
            let (stop, standing, rounds, seconds) = run(Tolerance::Absolute(bound), 1e9, seed);
            assert_eq!(stop, Stop::Met, "seed {seed}: {standing:?}");
            let (value, error) = (standing.value.unwrap(), standing.error.unwrap());
            assert!(error <= bound && (value - SLOPE).abs() < 3.0 * error, "seed {seed}: {value} ± {error}");
            eprintln!("seed {seed}: {rounds} rounds, {seconds:.0} core-s, slope {value:.4} ± {error:.4}");
            costs.push(seconds);
        }
        let mean = costs.iter().sum::<f64>() / costs.len() as f64;
        eprintln!(
            "measured: slope goal {mean:.0} core-s on average against the cheapest uniform grid {uniform:.0} core-s \
             ({count} values at error {e:.2e}): {:.2} times its cost",
            mean / uniform
        );
        assert!(mean < 1.25 * uniform, "goal {mean:.0} core-s, uniform {uniform:.0} core-s");
    }

    #[test]
    fn a_slope_goal_out_of_the_budgets_reach_stops_saying_budget() {
        let (stop, standing, _, seconds) = run(Tolerance::Absolute(1e-4), 2000.0, 4);
        assert_eq!(stop, Stop::Budget, "{standing:?}");
        assert!(seconds <= 2000.0, "spent {seconds} of 2000 core-s");
        assert!(standing.error.unwrap() > standing.bound.unwrap());
    }

    #[test]
    fn the_sums_give_the_core_lines_slope_error() {
        let mut noise = Normal(5);
        let samples: Vec<Sample> = [0.0, 0.3, 0.5, 1.0]
            .map(|x| Sample { x, y: 1.0 + x + 0.01 * noise.next(), err: 0.01, seconds: 1.0 })
            .into();
        let data = combine(&samples);
        let l = line(&data).unwrap();
        let scale = l.chi2_dof.max(1.0);
        let sums = Sums::of(&data.iter().map(|d| (d.x, d.err * d.err * scale)).collect::<Vec<_>>());
        assert!((sums.variance().sqrt() / l.slope_err - 1.0).abs() < 1e-9, "{} {}", sums.variance(), l.slope_err);
        assert!(Sums::of(&[(0.5, 1.0), (0.5, 2.0)]).variance().is_infinite());
    }
}
