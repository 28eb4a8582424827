//! The planner of a mean goal: the mean over seeds of an observable at each value of a list, each
//! to the goal's error. The annealed samples' stress overshoot (Fig. 8-10, `annealed.overshoot`)
//! is one run's peak over the flow stress, a sample of the disorder and not a time average: its
//! spread over seeds is what the mean's error is, and seeds are the only lever (the paper's
//! figure is a mean over samples at each alpha; the core's sweep fit is the same mean).
//!
//! A value's error is the larger of its seeds' scatter over `sqrt(seeds)` and their stated
//! errors combined (as the core's sweep fits average replicas), and it counts only from
//! [`MIN_SEEDS`] seeds on (one seed says nothing of the scatter). A value is met when its error
//! is within the goal (a relative goal of its mean's magnitude). Each round gives every value
//! not met the seeds its error predicts it needs (the error falls as `1 / sqrt(seeds)`), aimed a
//! little inside the goal, at least one and at most the round's share, up to [`MAX_SEEDS`]
//! a value. It stops `met` when every value is, `budget` when the seeds that would help cost
//! more than is left, and `no_candidate` when a value not met has [`MAX_SEEDS`] seeds.
//!
//! The goal's standing is the value farthest from its goal (the largest error over bound).

use yieldsweep_core::spec::Tolerance;

use super::sample::{Levers, Pick, Plan, Sample};
use super::Standing;

/// Seeds a value needs before its error counts: a scatter needs two.
pub const MIN_SEEDS: usize = 4;
/// Seeds a value needs before it is met: its deviation is then of the seeds after the first
/// [`MIN_SEEDS`], which did not decide how many of them to run. (Met on its first four, a value
/// was met where those came out close: 3 of 50 repeats missed the truth by 3.2-4.8 errors.)
pub const MET_SEEDS: usize = 2 * MIN_SEEDS;
/// Seeds a value gets at most.
pub const MAX_SEEDS: usize = 64;
/// The error a round aims at, as a fraction of the goal: a scatter over a few seeds is itself
/// uncertain, and a round aimed at the goal itself would fall short about half the time.
const AIM: f64 = 0.9;

/// A value's mean over its seeds.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Mean {
    pub x: f64,
    pub y: f64,
    /// The larger of the scatter over `sqrt(seeds)` and the stated errors combined (from
    /// [`MIN_SEEDS`] seeds; before, the stated error alone).
    pub err: f64,
    pub seeds: usize,
    /// The seeds' standard deviation (from [`MIN_SEEDS`] seeds).
    pub sd: Option<f64>,
    /// The seeds' stated errors combined, `sqrt(sum err^2) / seeds`.
    pub stated: f64,
}

/// The samples' mean at each value, in the order of `values`; `None` for a value without one.
pub fn means(values: &[f64], samples: &[Sample]) -> Vec<Option<Mean>> {
    values
        .iter()
        .map(|&x| {
            let here: Vec<&Sample> = samples.iter().filter(|s| s.x == x).collect();
            if here.is_empty() {
                return None;
            }
            let n = here.len() as f64;
            let y = here.iter().map(|s| s.y).sum::<f64>() / n;
            let stated = here.iter().map(|s| s.err * s.err).sum::<f64>().sqrt() / n;
            // The scatter over sqrt(seeds), times sqrt((n - 1) / (n - 3)): the mean's deviation
            // over it is then t-distributed with n - 1 degrees of freedom, whose standard
            // deviation that is (at 4 seeds the plain ratio misses the truth by more than 2 in
            // 14 % of draws, not 5 %).
            // The seeds' standard deviation: of the seeds after the first MIN_SEEDS once there
            // are MIN_SEEDS of those. The first seeds decided how many more to run; where they
            // came out close, few more were run, and a deviation taken over them would state
            // those few small errors (the answers then missed the truth by 1.3-1.4 times
            // their stated errors).
            let later = if here.len() >= MET_SEEDS { &here[MIN_SEEDS..] } else { &here[..] };
            let sd = (here.len() >= MIN_SEEDS).then(|| {
                let m = later.iter().map(|s| s.y).sum::<f64>() / later.len() as f64;
                (later.iter().map(|s| (s.y - m).powi(2)).sum::<f64>() / (later.len() as f64 - 1.0)).sqrt()
            });
            let k = later.len() as f64;
            let scatter = sd.map_or(0.0, |sd| sd / n.sqrt() * ((k - 1.0) / (k - 3.0)).sqrt());
            Some(Mean { x, y, err: stated.max(scatter), seeds: here.len(), sd, stated })
        })
        .collect()
}

/// The next round at `values`, given the core-seconds of the budget still left.
pub fn plan(
    tolerance: Tolerance,
    levers: &Levers,
    values: &[f64],
    samples: &[Sample],
    budget_left: f64,
) -> (Standing, Plan) {
    let means = means(values, samples);
    let ratio = |m: &Mean| m.err / tolerance.bound(m.y);
    let standing = means
        .iter()
        .flatten()
        .max_by(|a, b| ratio(a).total_cmp(&ratio(b)))
        .map(|m| Standing { value: Some(m.y), error: Some(m.err), bound: Some(tolerance.bound(m.y)) })
        .unwrap_or_default();
    let (mut round, mut left, mut priced_out, mut stuck) = (Vec::new(), budget_left, false, false);
    for (&x, mean) in values.iter().zip(&means) {
        let (seeds, wanted, why) = match mean {
            None => (0, MIN_SEEDS, format!("initial design: {MIN_SEEDS} seeds")),
            Some(m) if m.seeds >= MET_SEEDS && m.err <= tolerance.bound(m.y) => continue,
            Some(m) if m.seeds >= MAX_SEEDS => {
                stuck = true;
                continue;
            }
            Some(m) => {
                let bound = tolerance.bound(m.y);
                // Seeds n with sd / sqrt(n) x sqrt((n - 1) / (n - 3)) at the aim: about
                // (sd / aim)^2 + 2; or as many as the stated errors alone need.
                let by_scatter = m.sd.map_or(0.0, |sd| (sd / (AIM * bound)).powi(2) + 2.0);
                let by_stated = m.seeds as f64 * (m.stated / (AIM * bound)).powi(2);
                let predicted = by_scatter.max(by_stated).ceil() as usize;
                let wanted = predicted.clamp(MET_SEEDS.max(m.seeds + 1), MAX_SEEDS);
                let why = format!(
                    "more seeds at {} = {x:.4} (its mean {:.4} ± {:.4} of {} seeds, the goal {bound:.4}): {wanted} predicted to meet it",
                    levers.axis, m.y, m.err, m.seeds
                );
                (m.seeds, wanted, why)
            }
        };
        // The whole batch the scatter predicts, at once: a goal checked after every few seeds
        // stops on the draws whose scatter came out small (checked after every 8 seeds, the
        // answers spread 1.25-1.37 times their stated errors where 20-40 seeds were needed).
        for k in 0..wanted - seeds {
            let seconds = (levers.cost)(x, None);
            if !(seconds.is_finite() && seconds <= left) {
                priced_out = true;
                break;
            }
            left -= seconds;
            round.push(Pick { x, target: None, another: seeds + k > 0, why: why.clone(), seconds });
        }
    }
    if round.is_empty() && !priced_out && !stuck {
        return (standing, Plan::Stop(super::Stop::Met));
    }
    (standing, Plan::of(round, priced_out))
}

#[cfg(test)]
mod tests {
    use super::super::tests::Normal;
    use super::super::{Range, Scale, Stop};
    use super::*;

    const SECONDS: f64 = 10.0;

    fn levers(cost: &dyn Fn(f64, Option<f64>) -> f64) -> Levers<'_> {
        Levers {
            range: Range { lo: 0.0, hi: 0.4, scale: Scale::Linear },
            axis: "alpha",
            targets: false,
            replicas: true,
            initial_points: 3,
            max_per_round: 8,
            cost,
        }
    }

    /// Overshoots like the draft lattice's at L = 64 (docs/PAPER.md: 0.155, 0.233 and 0.615 at
    /// alpha 0, 0.2 and 0.4), each seed scattering by `spread` and stating a tenth of it.
    fn run(tolerance: Tolerance, budget: f64, seed: u64) -> (Standing, Stop, Vec<Mean>) {
        let values = [0.0, 0.2, 0.4];
        let truth = [0.155, 0.233, 0.615];
        let spread = [0.04, 0.02, 0.06];
        let cost = |_: f64, _: Option<f64>| SECONDS;
        let levers = levers(&cost);
        let mut noise = Normal(seed);
        let mut done: Vec<Sample> = Vec::new();
        for _ in 0..100 {
            let left = budget - done.len() as f64 * SECONDS;
            let (standing, plan) = plan(tolerance, &levers, &values, &done, left);
            match plan {
                Plan::Stop(stop) => {
                    return (standing, stop, means(&values, &done).into_iter().flatten().collect());
                }
                Plan::Round(picks) => {
                    for p in picks {
                        let i = values.iter().position(|v| *v == p.x).unwrap();
                        let y = truth[i] + spread[i] * noise.next();
                        done.push(Sample { x: p.x, y, err: spread[i] / 10.0, seconds: SECONDS });
                    }
                }
            }
        }
        panic!("the planner never stops");
    }

    /// Each value to ±0.01, 50 repeats: met every time, each value given the seeds its scatter
    /// needs (16 at a scatter of 0.04, 36 at 0.06, 4 at 0.02; more, since the deviation is
    /// itself uncertain and is taken after the first seeds, and at least [`MET_SEEDS`]), the
    /// answers missing the truth by 0.8-1.25 times their stated errors (root mean square), the
    /// truth within 2 stated errors in 90 % of them.
    #[test]
    fn a_mean_goal_gives_each_value_the_seeds_its_scatter_needs() {
        const REPEATS: usize = 50;
        let truth = [0.155, 0.233, 0.615];
        let mut within = 0;
        let (mut seeds, mut pulls) = ([0usize; 3], vec![Vec::new(); 3]);
        for seed in 1..=REPEATS as u64 {
            let (standing, stop, means) = run(Tolerance::Absolute(0.01), 1e9, seed);
            assert_eq!(stop, Stop::Met, "{standing:?}");
            for (i, m) in means.iter().enumerate() {
                assert!(m.err <= 0.01 && m.seeds >= MIN_SEEDS, "{m:?}");
                within += usize::from((m.y - truth[i]).abs() < 2.0 * m.err);
                seeds[i] += m.seeds;
                pulls[i].push((m.y - truth[i]) / m.err);
            }
        }
        let n = REPEATS as f64;
        let mean_seeds = seeds.map(|s| s as f64 / n);
        // Each answer's deviation from the truth over its own stated error: its root mean square
        // is 1 for honest errors (the seeds, and so the errors, differ from repeat to repeat).
        let ratios: Vec<f64> = pulls.iter().map(|p| (p.iter().map(|z| z * z).sum::<f64>() / n).sqrt()).collect();
        eprintln!(
            "measured: mean goal ±0.01 over {REPEATS} repeats: seeds per value {mean_seeds:?}, rms of (answer - truth) / stated error {ratios:.2?}, \
             truth within 2 errors {within} of {}",
            3 * REPEATS
        );
        assert!(within as f64 >= 0.9 * 3.0 * n, "{within}");
        assert!(ratios.iter().all(|r| (0.8..=1.25).contains(r)), "{ratios:?}");
        assert!((16.0..=36.0).contains(&mean_seeds[0]) && (36.0..=64.0).contains(&mean_seeds[2]), "{mean_seeds:?}");
        assert!((MET_SEEDS as f64..=14.0).contains(&mean_seeds[1]), "{mean_seeds:?}");
    }

    #[test]
    fn a_mean_goal_out_of_the_budgets_reach_says_budget_and_one_beyond_the_seeds_no_candidate() {
        let (standing, stop, _) = run(Tolerance::Absolute(0.01), 200.0, 1);
        assert_eq!(stop, Stop::Budget, "{standing:?}");
        let (standing, stop, means) = run(Tolerance::Absolute(0.001), 1e9, 1);
        assert_eq!(stop, Stop::NoCandidate, "{standing:?}");
        assert!(means.iter().any(|m| m.seeds == MAX_SEEDS), "{means:?}");
    }
}
