//! The planner of a crossing goal: the value of the axis where a measured `y` crosses a level,
//! by a noisy bisection. Non-uniform yielding's `alpha_c` is where the strain spread's window
//! exponent `nu` (`strain_cv_exponent`, MODEL.md section 3) crosses 1/4: above it the spread
//! dies out with the window (uniform flow), below it persists (docs/PAPER.md, Fig. 7).
//!
//! A value is on one side when its `y` is more than [`Z`] stated errors from the level, and
//! undecided otherwise. The bracket is `[lo, hi]`: `lo` the last value on the side of the
//! range's low end before `hi`, the first on the other side. The goal's value is the
//! bracket's middle and its stated error the bracket's half-width, a bound rather than a
//! standard error: the crossing lies in the bracket unless one of its ends was told wrong (a
//! chance of under 1 % for each value told at `Z = 2.5`). Where seeds differ, the values'
//! errors take the seeds' scatter where it is larger ([`super::sample::combine_seeds`]), and
//! the goal is met only once each end of the bracket has two seeds. A round proposes:
//!
//! - another seed at an undecided value inside the bracket whose side at most [`MAX_SEEDS`]
//!   seeds in all are predicted to tell (its combined error falls as `1 / sqrt(seeds)`; how far
//!   from the level it lies is the larger of what it measured and a line through the values
//!   done, where a line fits them: chi2/dof within two standard deviations of 1);
//! - a new value at the middle of each gap of the bracket between the values done wider than
//!   half the goal;
//! - where seeds differ, two new values 0.8 goal either side of where that line crosses the
//!   level (told, they make a bracket that meets the goal), unless a value done is next to one.
//!
//! Every value costs about the same, so the candidates are ranked by how much they are
//! expected to shrink the bracket per point (a value told moves one end to it; a seed counts
//! the seeds it still needs) and a round takes the best, one per value. A plain bisection adds
//! one value a round; undecided values split the bracket into gaps probed side by side. It stops `met` once the half-width is within the goal,
//! `no_candidate` when the range's ends lie on one side (no crossing in the range) or when no
//! gap is wide enough to narrow and no undecided value can be told, `budget` when what would
//! help costs more than is left.

use yieldsweep_core::analysis::fit::{self, Datum};
use yieldsweep_core::spec::Tolerance;

use super::sample::{combine_seeds as combine, initial, typical_error, Combined, Levers, Pick, Plan, Sample};
use super::{Standing, Stop};

/// Stated errors from the level that tell a value's side.
pub const Z: f64 = 2.5;
/// Seeds a value gets at most.
pub const MAX_SEEDS: usize = 16;

/// The side of the level a value lies on: `1` above, `-1` below, `0` undecided.
fn side(level: f64, d: &Combined) -> i8 {
    if (d.y - level).abs() <= Z * d.err {
        0
    } else if d.y > level {
        1
    } else {
        -1
    }
}

/// The seeds in all predicted to tell the side of a value `gap` from the level, at `one_seed`
/// error a seed (the combined error falls as `1 / sqrt(seeds)`).
fn seeds_needed(gap: f64, one_seed: f64) -> f64 {
    if gap > 0.0 {
        (Z * one_seed / gap).powi(2)
    } else {
        f64::INFINITY
    }
}

/// Where the goal stands on combined values: the bracket's ends, when there is one.
fn bracket(level: f64, data: &[Combined]) -> Option<(f64, f64)> {
    let low_side = side(level, data.first()?);
    if low_side == 0 {
        return None;
    }
    let hi = data.iter().position(|d| side(level, d) == -low_side)?;
    let lo = data[..hi].iter().rposition(|d| side(level, d) == low_side)?;
    Some((data[lo].x, data[hi].x))
}

fn standing_of(tolerance: Tolerance, bracket: Option<(f64, f64)>) -> Standing {
    match bracket {
        Some((lo, hi)) => {
            let value = 0.5 * (lo + hi);
            Standing { value: Some(value), error: Some(0.5 * (hi - lo)), bound: Some(tolerance.bound(value)) }
        }
        None => Standing::default(),
    }
}

/// The next round, given the core-seconds of the budget still left.
pub fn plan(
    level: f64,
    tolerance: Tolerance,
    levers: &Levers,
    samples: &[Sample],
    budget_left: f64,
) -> (Standing, Plan) {
    let data = combine(samples);
    let range = levers.range;
    let has = |x: f64| data.iter().any(|d| range.near(d.x, x));
    if !(has(range.lo) && has(range.hi)) {
        return (Standing::default(), initial(levers, &data.iter().map(|d| d.x).collect::<Vec<_>>(), budget_left));
    }
    let another = |d: &Combined| Pick {
        x: d.x,
        target: None,
        another: true,
        why: format!(
            "another seed at {} = {:.4} ({:.3} ± {:.3} against {level}): to tell its side",
            levers.axis, d.x, d.y, d.err
        ),
        seconds: (levers.cost)(d.x, None),
    };
    let found = bracket(level, &data);
    let standing = standing_of(tolerance, found);
    let mut candidates = Vec::new();
    match found {
        Some((lo, hi)) => {
            // Where seeds differ, an end told on one seed is told on its stated error alone,
            // blind to how realisations differ: another seed there first.
            let single_ends: Vec<&Combined> =
                data.iter().filter(|d| (d.x == lo || d.x == hi) && d.count < 2 && levers.replicas).collect();
            if standing.error <= standing.bound && single_ends.is_empty() {
                return (standing, Plan::Stop(Stop::Met));
            }
            let bound = standing.bound.unwrap_or_default();
            let inside: Vec<&Combined> = data.iter().filter(|d| lo < d.x && d.x < hi).collect();
            // How far from the level a value is expected to lie: the larger of what it measured
            // and a line through the values done, where a line fits them (a noisy value near
            // the crossing can measure closer to the level than it lies; a step fits no line).
            let all: Vec<Datum> = data.iter().map(|d| Datum { x: d.x, y: d.y, err: Some(d.err) }).collect();
            let dof = data.len().saturating_sub(2).max(1) as f64;
            let local = fit::line(&all)
                .filter(|l| l.slope != 0.0 && l.slope.is_finite() && l.chi2_dof <= 1.0 + 2.0 * (2.0 / dof).sqrt());
            let expected_gap = |x: f64| local.map_or(0.0, |l| (l.intercept + l.slope * x - level).abs());
            // Scored by the bracket's expected shrink per point: a value told on the low side
            // moves `lo` to it, on the high side `hi`; not knowing which, the smaller.
            let shrink = |x: f64| (x - lo).min(hi - x);
            let one_seed = typical_error(samples);
            let mut scored: Vec<(f64, Pick)> = Vec::new();
            if standing.error <= standing.bound {
                candidates.extend(single_ends.into_iter().map(another));
            } else if levers.replicas {
                for d in &inside {
                    let gap = (d.y - level).abs().max(expected_gap(d.x));
                    let needed = seeds_needed(gap, d.err * (d.count as f64).sqrt());
                    if d.count < MAX_SEEDS && needed <= MAX_SEEDS as f64 {
                        let more = (needed - d.count as f64).max(1.0);
                        scored.push((shrink(d.x) / more, another(d)));
                    }
                }
                // Where the line says the crossing is, two values just inside the goal either
                // side: told, they make a bracket that meets it. Not next to a value done
                // (seeds there are the lever then).
                if let Some(l) = local {
                    let crossing = (level - l.intercept) / l.slope;
                    for x in [crossing - 0.8 * bound, crossing + 0.8 * bound] {
                        let needed = seeds_needed(expected_gap(x), one_seed);
                        let taken = data.iter().any(|d| (d.x - x).abs() < 0.25 * bound);
                        if lo < x && x < hi && !taken && needed <= MAX_SEEDS as f64 {
                            let why = format!(
                                "next to the crossing a line puts at {crossing:.4}: the crossing lies in [{lo:.4}, {hi:.4}]"
                            );
                            let pick = Pick { x, target: None, another: false, why, seconds: (levers.cost)(x, None) };
                            scored.push((shrink(x) / needed.max(1.0), pick));
                        }
                    }
                }
            }
            let mut nodes: Vec<f64> = inside.iter().map(|d| d.x).collect();
            nodes.insert(0, lo);
            nodes.push(hi);
            let narrow = standing.error > standing.bound;
            for w in nodes.windows(2).filter(|w| narrow && w[1] - w[0] > 0.5 * bound) {
                let (a, b) = (w[0], w[1]);
                let x = 0.5 * (a + b);
                let why = format!("bisect [{a:.4}, {b:.4}]: the crossing lies in [{lo:.4}, {hi:.4}]");
                let pick = Pick { x, target: None, another: false, why, seconds: (levers.cost)(x, None) };
                scored.push((shrink(x), pick));
            }
            scored.sort_by(|a, b| b.0.total_cmp(&a.0));
            for (_, pick) in scored {
                if !candidates.iter().any(|c: &Pick| (c.x - pick.x).abs() < 1e-12) {
                    candidates.push(pick);
                }
            }
        }
        None => {
            // No bracket: an end of the range is undecided, or both ends lie on one side.
            for d in [&data[0], &data[data.len() - 1]] {
                let needed = seeds_needed((d.y - level).abs(), d.err * (d.count as f64).sqrt());
                if levers.replicas && side(level, d) == 0 && d.count < MAX_SEEDS && needed <= MAX_SEEDS as f64 {
                    candidates.push(another(d));
                }
            }
        }
    }
    candidates.retain(|c| c.seconds.is_finite() && c.seconds > 0.0);
    let (mut round, mut left, mut priced_out) = (Vec::new(), budget_left, false);
    for c in candidates {
        if round.len() == levers.max_per_round {
            break;
        }
        if c.seconds > left {
            priced_out = true;
            continue;
        }
        left -= c.seconds;
        round.push(c);
    }
    (standing, Plan::of(round, priced_out))
}

#[cfg(test)]
mod tests {
    //! The bisection on synthetic exponents with a known crossing: a step in alpha (0.35 below
    //! `ALPHA_C`, 0.15 above) and a gradual fall through 1/4, as the lattice's `nu` falls.

    use super::super::tests::Normal;
    use super::super::{Range, Scale};
    use super::*;

    const ALPHA_C: f64 = 0.2731;
    const LEVEL: f64 = 0.25;
    /// Core-seconds of one point, whatever its alpha.
    const SECONDS: f64 = 10.0;

    fn cost(_alpha: f64, _target: Option<f64>) -> f64 {
        SECONDS
    }

    fn levers(cost: &dyn Fn(f64, Option<f64>) -> f64) -> Levers<'_> {
        Levers {
            range: Range { lo: 0.0, hi: 0.5, scale: Scale::Linear },
            axis: "alpha",
            targets: false,
            replicas: true,
            initial_points: 3,
            max_per_round: 4,
            cost,
        }
    }

    /// Why the bisection stopped, its standing, and the points it ran.
    fn run(nu: &dyn Fn(f64) -> f64, err: f64, bound: f64, budget: f64, seed: u64) -> (Stop, Standing, usize) {
        let mut noise = Normal(seed);
        let levers = levers(&cost);
        let mut done: Vec<Sample> = Vec::new();
        for _ in 0..60 {
            let spent = done.len() as f64 * SECONDS;
            match plan(LEVEL, Tolerance::Absolute(bound), &levers, &done, budget - spent) {
                (standing, Plan::Stop(stop)) => return (stop, standing, done.len()),
                (_, Plan::Round(picks)) => {
                    for p in picks {
                        done.push(Sample { x: p.x, y: nu(p.x) + err * noise.next(), err, seconds: SECONDS });
                    }
                }
            }
        }
        panic!("the bisection never stops");
    }

    fn step(alpha: f64) -> f64 {
        if alpha < ALPHA_C {
            0.35
        } else {
            0.15
        }
    }

    /// A clean step: the initial design (3 values: a bracket of half-width 0.125), three
    /// halvings to 0.0156 and a second seed at each end of the bracket, 8 points, the crossing
    /// inside the stated bracket every time.
    #[test]
    fn a_step_in_alpha_is_bisected_to_the_goal_in_eight_points() {
        for seed in 1..=10 {
            let (stop, standing, points) = run(&step, 0.01, 0.02, 1e9, seed);
            assert_eq!((stop, points), (Stop::Met, 8), "seed {seed}: {standing:?}");
            let (value, error) = (standing.value.unwrap(), standing.error.unwrap());
            assert!(error <= 0.02 && (value - ALPHA_C).abs() <= error, "seed {seed}: {value} ± {error}");
        }
    }

    /// A gradual crossing, `nu = 1/4 - 0.6 (alpha - ALPHA_C)`, with errors of 0.01 a point (the
    /// lattice's at the draft preset, and about its slope, docs/PAPER.md): the values near the
    /// crossing need more seeds to tell. Met every time, the crossing inside the stated bracket
    /// in at least 9 of 10 repeats, in at most 80 points.
    #[test]
    fn a_noisy_gradual_crossing_is_met_with_more_seeds_near_it() {
        let nu = |alpha: f64| LEVEL - 0.6 * (alpha - ALPHA_C);
        let (mut inside, mut points) = (0, Vec::new());
        for seed in 1..=10 {
            let (stop, standing, n) = run(&nu, 0.01, 0.02, 1e9, seed);
            assert_eq!(stop, Stop::Met, "seed {seed}: {standing:?}");
            let (value, error) = (standing.value.unwrap(), standing.error.unwrap());
            inside += usize::from((value - ALPHA_C).abs() <= error);
            points.push(n);
        }
        eprintln!("measured: gradual crossing met in {points:?} points, crossing inside the bracket {inside}/10");
        assert!(inside >= 9, "{inside}/10");
        assert!(points.iter().all(|&n| n <= 80), "{points:?}");
    }

    #[test]
    fn a_crossing_goal_out_of_the_budgets_reach_stops_saying_budget() {
        let (stop, standing, points) = run(&step, 0.01, 0.001, 60.0, 1);
        assert_eq!((stop, points), (Stop::Budget, 6), "{standing:?}");
        assert!(standing.error.unwrap() > standing.bound.unwrap());
    }

    #[test]
    fn no_crossing_in_the_range_stops_saying_no_candidate() {
        let (stop, standing, points) = run(&|_| 0.4, 0.01, 0.02, 1e9, 1);
        assert_eq!((stop, points, standing), (Stop::NoCandidate, 3, Standing::default()));
    }
}
