//! What a goal sweep is expected to cost, for its dry run (docs/ADAPTIVE.md): the initial design
//! (the least it costs, if its fit already meets the goal), and the planner's own rounds run to
//! their stop against synthetic flow curves, each round's points landing at their predicted cost
//! with the error they would state. Pure (no IO, no clock), and CPU work: the dry run runs it off
//! the async runtime.
//!
//! The synthetic curve is the scene's Herschel-Bulkley fit at alpha = 0 as docs/PAPER.md measured
//! it, for every group. A point's error is what it would state: its target of sigma (a lattice
//! point's), or the one-site model's tiny error bars; and each point departs from the curve's form
//! by [`MISFIT`] of sigma, as measured curves do (a one-site curve's stated error is set by that
//! departure, not by its error bars). The *likely* cost is the median of the runs, the *high* one
//! the largest; each is capped at the budget.

use rand::{Rng, SeedableRng};
use serde::Serialize;
use serde_json::json;
use yieldsweep_core::rng::SolverRng;
use yieldsweep_core::spec::{PointSpec, SceneKind};

use crate::expand::GoalSweep;
use crate::science::cost::Rates;
use crate::science::goals::{plan, Next, Round, Stored};
use crate::store::status::PointStatus;

/// Runs (seeds 1..=RUNS).
pub const RUNS: u64 = 7;
/// The departure from the Herschel-Bulkley form in the runs, as a fraction of sigma (one
/// standard deviation per point, independent between points). With it the runs of a one-site
/// sigma_c goal to 0.3 % at alpha 0 and 0.5 cost 1.7 (median) to 2.1 (largest) times the initial
/// design's estimate; the same goal run through the service took 1.5 times
/// (`tests/service/goal_view.rs`); at 0.1 % no run went past the initial design.
pub const MISFIT: f64 = 3e-3;
/// The relative error bar of a one-site point (docs/ADAPTIVE.md measured 1e-7; rounded up).
const ONE_SITE_ERROR: f64 = 1e-6;
/// Rounds a run may take before it is counted as not stopping (its cost so far is its cost).
const MAX_ROUNDS: usize = 40;

/// The dry run's cost range of a goal sweep (`goal.cost_range` of `POST /api/sweeps?dry_run=true`).
#[derive(Debug, Clone, Serialize, PartialEq, utoipa::ToSchema)]
pub struct CostRange {
    /// The initial design's predicted core-hours: the least the goal costs.
    pub low_core_hours: f64,
    /// The median of the runs, capped at the budget.
    pub likely_core_hours: f64,
    /// The largest of the runs, capped at the budget.
    pub high_core_hours: f64,
    pub budget_core_hours: f64,
    /// Runs made, and how many of them met the goal within the budget.
    pub runs: u64,
    pub runs_met: u64,
    /// How the range was made, in a sentence.
    pub how: String,
}

/// `sigma = sigma_c + a gd^(1/beta)`.
#[derive(Debug, Clone, Copy)]
struct Curve {
    sigma_c: f64,
    beta: f64,
    a: f64,
}

impl Curve {
    /// The scene's fit at alpha = 0 (docs/PAPER.md, figures 2 and 3; `a` from sigma at gd = 1).
    fn of(scene: Option<SceneKind>) -> Curve {
        match scene {
            Some(SceneKind::OneSiteFlowCurve) => Curve { sigma_c: 0.76, beta: 1.41, a: 0.7 },
            _ => Curve { sigma_c: 3.69, beta: 2.32, a: 1.3 },
        }
    }

    fn sigma(&self, gd: f64) -> f64 {
        self.sigma_c + self.a * gd.powf(1.0 / self.beta)
    }
}

/// A standard normal draw (Box-Muller).
fn normal(rng: &mut SolverRng) -> f64 {
    let u: f64 = 1.0 - rng.gen::<f64>();
    (-2.0 * u.ln()).sqrt() * (std::f64::consts::TAU * rng.gen::<f64>()).cos()
}

/// One run from the initial design `first` to the planner's stop: the core-seconds it spent and
/// whether it met the goal.
fn run(goal: &GoalSweep, rates: &Rates, first: &Round, misfit: f64, seed: u64) -> (f64, bool) {
    let mut rng = SolverRng::seed_from_u64(seed);
    let mut stored: Vec<Stored> = Vec::new();
    let mut round = first.clone();
    for _ in 0..MAX_ROUNDS {
        for (p, _) in &round.points {
            let curve = Curve::of(p.spec.scene);
            let gd = p.spec.gd.unwrap_or(1.0);
            let truth = curve.sigma(gd);
            let own = p.spec.target.as_ref().and_then(|t| t.get("sigma")).and_then(|t| t.tolerance().ok());
            let err = own.map_or(ONE_SITE_ERROR * truth, |t| t.bound(truth));
            let sigma = truth + err * normal(&mut rng) + misfit * truth * normal(&mut rng);
            // No `steps`: a done point costs what the core estimated, as the planner predicted.
            let result = json!({ "scalars": [{ "name": "sigma", "value": sigma, "error": err }] });
            stored.push(Stored {
                status: PointStatus::Done,
                key: p.key.clone(),
                spec: PointSpec::clone(&p.spec),
                result: Some(result),
            });
        }
        let pass = plan(goal, &stored, rates);
        match pass.next {
            Next::Round(next) => round = next,
            Next::Stop(stop) => return (pass.spent_seconds, stop == crate::science::planner::Stop::Met),
        }
    }
    (plan(goal, &stored, rates).spent_seconds, false)
}

/// The cost range of `goal`, whose initial design is `first`, at `rates`; `None` for a goal that
/// is not on a Herschel-Bulkley fit, whose curve these runs do not know.
pub fn cost_range(goal: &GoalSweep, rates: &Rates, first: &Round) -> Option<CostRange> {
    if !goal.name.starts_with("herschel_bulkley.") {
        return None;
    }
    let budget = goal.budget_core_hours;
    let hours = |seconds: f64| (seconds / 3600.0).min(budget);
    let mut met = 0;
    let mut costs: Vec<f64> = (1..=RUNS)
        .map(|seed| {
            let (seconds, ok) = run(goal, rates, first, MISFIT, seed);
            met += u64::from(ok);
            hours(seconds)
        })
        .collect();
    costs.sort_by(f64::total_cmp);
    let low = hours(first.predicted_seconds);
    let likely = costs[costs.len() / 2].max(low);
    let high = costs[costs.len() - 1].max(likely);
    let how = format!(
        "low: the initial design; likely and high: the median and the largest of {RUNS} runs of this planner \
         to its stop on a synthetic flow curve (the scene's Herschel-Bulkley fit at alpha = 0, docs/PAPER.md) \
         whose points scatter by the errors they would state and depart from the curve by {} % of sigma; \
         at this server's cost rates, capped at the budget",
        MISFIT * 100.0
    );
    Some(CostRange {
        low_core_hours: low,
        likely_core_hours: likely,
        high_core_hours: high,
        budget_core_hours: budget,
        runs: RUNS,
        runs_met: met,
        how,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::expand::expand;

    fn goal(scene: &str, base: serde_json::Value, error: &str, budget: f64) -> GoalSweep {
        let spec = json!({
            "scene": scene, "base": base,
            "axes": { "alpha": [0, 0.5], "gd": { "range": [0.01, 1], "scale": "log" } },
            "goal": { "herschel_bulkley.sigma_c": error }, "budget": { "core_hours": budget },
        });
        expand(&spec, 10).unwrap().goal.unwrap()
    }

    fn first(goal: &GoalSweep) -> Round {
        match plan(goal, &[], &Rates::default()).next {
            Next::Round(r) => r,
            Next::Stop(s) => panic!("no initial design: {s:?}"),
        }
    }

    /// The range is ordered, starts at the initial design, ends within the budget; a loose goal
    /// on one-site curves is met by the initial design alone, a tight one takes more rounds when
    /// the curve departs from the fit's form.
    #[test]
    fn the_range_runs_from_the_initial_design_to_at_most_the_budget() {
        let loose = goal("one_site_flow_curve", json!({ "preset": "draft" }), "5%", 0.5);
        let r = cost_range(&loose, &Rates::default(), &first(&loose)).unwrap();
        eprintln!("measured: one-site 5 %: {r:?}");
        assert!(r.low_core_hours > 0.0 && r.low_core_hours == r.likely_core_hours, "{r:?}");
        assert_eq!(r.runs_met, r.runs, "{r:?}");
        let tight = goal("one_site_flow_curve", json!({ "preset": "draft" }), "0.3%", 0.5);
        let r = cost_range(&tight, &Rates::default(), &first(&tight)).unwrap();
        eprintln!("measured: one-site 0.3 %: {r:?}");
        assert!(r.low_core_hours < r.likely_core_hours && r.likely_core_hours <= r.high_core_hours, "{r:?}");
        assert!(r.high_core_hours <= r.budget_core_hours && r.how.contains("capped at the budget"), "{r:?}");
        let lattice = goal("flow_curve", json!({ "preset": "draft", "L": 16 }), "1%", 0.05);
        let r = cost_range(&lattice, &Rates::default(), &first(&lattice)).unwrap();
        eprintln!("measured: lattice L = 16, 1 %: {r:?}");
        assert!(r.low_core_hours <= r.likely_core_hours && r.likely_core_hours <= r.high_core_hours, "{r:?}");
        assert!(r.high_core_hours <= 0.05, "{r:?}");
        let mut beta = goal("one_site_flow_curve", json!({ "preset": "draft" }), "1%", 0.5);
        beta.kind.planner =
            crate::science::planner::kind::Planner::HerschelBulkley(crate::science::planner::Parameter::Beta);
        let r = cost_range(&beta, &Rates::default(), &first(&beta)).unwrap();
        eprintln!("measured: one-site beta 1 %: {r:?}");
        assert!(r.low_core_hours <= r.likely_core_hours && r.high_core_hours <= 0.5, "{r:?}");
    }
}
