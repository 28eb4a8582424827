//! The planner of goal sweeps (issue 32): from a flow curve's done points (each with its error
//! and what it cost) and a goal (`herschel_bulkley.sigma_c` to `0.5%`), the next round of points,
//! or why there is none. Pure: no IO, no clock; the server feeds it and stores what it says.
//!
//! One alpha group at a time. With fewer than four rates there is no fit: the initial design is
//! a few rates spaced over the range at a loose target. Then the core's Herschel-Bulkley fit
//! gives the goal's value and stated error; when that error is within the goal, the group is
//! `met`. Otherwise every candidate is scored by the expected reduction of the goal's variance
//! per core-second:
//!
//! - a new rate inside the range (on a grid of the range, away from the rates done), at the
//!   median error of the points done (and at half of it, where points take a target);
//! - more at a rate done, where points take a `target`: another point (a new seed) at that
//!   rate's error or at half of it (a tighter per-point `target`); the points at one rate
//!   combine by inverse variance.
//!
//! A target is never set below what the group's points that stopped at their strain budget
//! reached (the budget caps a run, so a tighter target buys no smaller error): the candidate is
//! asked for, and expected to reach, no less than that floor.
//!
//! The variance comes from the fit's Fisher matrix at its optimum ([`design`]), with each
//! point's variance scaled as the core scales it (by the reduced chi-square when the scatter
//! exceeds the error bars); the part of that scale the error bars do not explain is model misfit,
//! which more points at a rate cannot remove, so it stays in the rate's variance. The cost is the
//! server's prediction for the point ([`Levers`] takes it as a function). The round takes the
//! best candidates one after another (each updating the design) until the predicted error is
//! within the goal, the round is full, or the budget left cannot pay for the next. A round with
//! no candidate stops the group: `budget` when a candidate that would help costs more than is
//! left, else `no_candidate`.

pub mod bisection;
pub mod calibrate;
pub mod design;
pub mod kind;
pub mod mean;
pub mod sample;
pub mod slope;

use yieldsweep_core::analysis::fit::{self, Datum, HerschelBulkley};
use yieldsweep_core::spec::Tolerance;

use design::{Curve, Information};
use sample::{Levers, Pick, Plan};

/// The sweep-level results a goal may name, by scene: what `/api/schema` lists and a goal is
/// checked against ([`kind::Kind::of`] says what each is).
pub const GOALS: [(&str, &[&str]); 7] = [
    ("flow_curve", &["herschel_bulkley.sigma_c", "herschel_bulkley.beta"]),
    ("one_site_flow_curve", &["herschel_bulkley.sigma_c", "herschel_bulkley.beta"]),
    ("failure_envelope", &["envelope.sin_phi"]),
    ("local_friction", &["local_friction.sin_phi"]),
    ("slip_orientation", &["slip.slope"]),
    ("non_uniform_yielding", &["non_uniform.alpha_c"]),
    ("annealed", &["annealed.overshoot"]),
];

/// The goals a scene serves (none for a scene whose result is not fitted by a planner yet).
pub fn goals_of(scene: &str) -> &'static [&'static str] {
    GOALS.iter().find(|(s, _)| *s == scene).map_or(&[], |(_, g)| g)
}

/// Every goal's name, once each, sorted.
pub fn goal_names() -> Vec<&'static str> {
    let mut names: Vec<&str> = GOALS.iter().flat_map(|(_, goals)| goals.iter().copied()).collect();
    names.sort_unstable();
    names.dedup();
    names
}

/// The goals by scene, as a refusal says what is allowed: `flow_curve: herschel_bulkley.sigma_c, ...; ...`.
pub fn goals_by_scene() -> String {
    GOALS.iter().map(|(scene, goals)| format!("{scene}: {}", goals.join(", "))).collect::<Vec<_>>().join("; ")
}

/// The fitted parameter a goal is about.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Parameter {
    SigmaC,
    Beta,
}

impl Parameter {
    /// From a goal's name (`herschel_bulkley.sigma_c`).
    pub fn of(name: &str) -> Option<Parameter> {
        match name {
            "herschel_bulkley.sigma_c" => Some(Parameter::SigmaC),
            "herschel_bulkley.beta" => Some(Parameter::Beta),
            _ => None,
        }
    }

    fn value_and_error(self, hb: &HerschelBulkley) -> (f64, f64) {
        match self {
            Parameter::SigmaC => (hb.sigma_c, hb.sigma_c_err),
            Parameter::Beta => (hb.beta, hb.beta_err),
        }
    }

    /// Its gradient in `(sigma_c, c, n)`: `beta = 1 / n`.
    fn gradient(self, curve: &Curve) -> [f64; 3] {
        match self {
            Parameter::SigmaC => [1.0, 0.0, 0.0],
            Parameter::Beta => [0.0, 0.0, -1.0 / (curve.n * curve.n)],
        }
    }
}

/// A goal: a parameter and the error it must reach.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Goal {
    pub parameter: Parameter,
    pub tolerance: Tolerance,
}

/// How the range's values are spaced.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Scale {
    Log,
    Linear,
}

/// The rates the planner may choose from: `[lo, hi]`, `lo > 0`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Range {
    pub lo: f64,
    pub hi: f64,
    pub scale: Scale,
}

impl Range {
    /// `count` values spaced over the range, both ends included.
    pub fn grid(&self, count: usize) -> Vec<f64> {
        let t = |i: usize| if count == 1 { 0.0 } else { i as f64 / (count - 1) as f64 };
        (0..count)
            .map(|i| match self.scale {
                Scale::Log => (self.lo.ln() + (self.hi.ln() - self.lo.ln()) * t(i)).exp(),
                Scale::Linear => self.lo + (self.hi - self.lo) * t(i),
            })
            .collect()
    }

    /// Whether two rates are too close to be told apart in a design (1/50 of the range).
    fn near(&self, a: f64, b: f64) -> bool {
        match self.scale {
            Scale::Log => (a.ln() - b.ln()).abs() < (self.hi.ln() - self.lo.ln()) / 50.0,
            Scale::Linear => (a - b).abs() < (self.hi - self.lo) / 50.0,
        }
    }
}

/// A done point of the goal's fit: its value `y` of the goal's observable at its value `x` of
/// the goal's axis (for a flow curve, sigma at the rate gd).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Observation {
    pub x: f64,
    pub y: f64,
    /// Its stated error (positive).
    pub err: f64,
    /// Core-seconds it took.
    pub seconds: f64,
    /// The absolute error of sigma it was asked to reach, if it took a target.
    pub target: Option<f64>,
    /// Whether its run stopped at its strain budget (`max_strain`): its error is then what the
    /// budget gives, whatever its target.
    pub at_budget: bool,
    /// The strain (or time) its mean is averaged over, summed over its replicas, if it says
    /// ([`calibrate`]).
    pub window: Option<f64>,
}

impl Observation {
    /// It as the other planners see a done point.
    pub fn sample(&self) -> sample::Sample {
        sample::Sample { x: self.x, y: self.y, err: self.err, seconds: self.seconds }
    }
}

/// Why a goal stopped.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, utoipa::ToSchema)]
#[serde(rename_all = "snake_case")]
pub enum Stop {
    /// The goal's stated error is within the goal.
    Met,
    /// A point that would help costs more than the budget has left.
    Budget,
    /// No point the planner can choose would reduce the goal's error.
    NoCandidate,
}

impl Stop {
    pub fn name(self) -> &'static str {
        match self {
            Stop::Met => "met",
            Stop::Budget => "budget",
            Stop::NoCandidate => "no_candidate",
        }
    }

    pub fn from_name(name: &str) -> Option<Stop> {
        [Stop::Met, Stop::Budget, Stop::NoCandidate].into_iter().find(|s| s.name() == name)
    }
}

/// Where a group's goal stands: its value and stated error (once there is a fit), and the error
/// it must reach.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Standing {
    pub value: Option<f64>,
    pub error: Option<f64>,
    pub bound: Option<f64>,
}

/// The group's fit data: per rate, its points combined by inverse variance (a tight point and a
/// loose one at one rate are one better measurement, not two replicas of equal weight).
pub fn fit_data(observations: &[Observation]) -> Vec<Datum> {
    let mut rates: Vec<f64> = observations.iter().map(|o| o.x).collect();
    rates.sort_by(f64::total_cmp);
    rates.dedup();
    rates
        .into_iter()
        .map(|gd| {
            let here = observations.iter().filter(|o| o.x == gd);
            let (sw, swy) = here.fold((0.0, 0.0), |(sw, swy), o| {
                let w = 1.0 / (o.err * o.err);
                (sw + w, swy + w * o.y)
            });
            Datum { x: gd, y: swy / sw, err: Some(sw.sqrt().recip()) }
        })
        .collect()
}

/// The smallest error of sigma a point reaches when asked for less: its run stops at the
/// point's strain budget (`max_strain`) whatever its target, so a target below what that budget
/// gives buys the budget's error, not the target's. Learnt from the group's points that stopped
/// at their budget: at a rate, the median error of those near it, else of all of them. (Not from
/// the points that missed their target: those are the ones whose error came out high, and a
/// floor from them climbs round after round.) Without such points nothing is assumed.
#[derive(Debug, Clone)]
struct Reach {
    /// `(gd, error)` of each point that stopped at its budget.
    capped: Vec<(f64, f64)>,
    range: Range,
}

impl Reach {
    fn of(observations: &[Observation], range: &Range) -> Reach {
        let capped = observations.iter().filter(|o| o.at_budget).map(|o| (o.x, o.err)).collect();
        Reach { capped, range: *range }
    }

    fn floor(&self, gd: f64) -> Option<f64> {
        let median = |mut v: Vec<f64>| {
            v.sort_by(f64::total_cmp);
            v.get(v.len() / 2).copied()
        };
        let here: Vec<f64> = self.capped.iter().filter(|m| self.range.near(m.0, gd)).map(|m| m.1).collect();
        median(here).or_else(|| median(self.capped.iter().map(|m| m.1).collect()))
    }

    /// The target to ask for `wanted` at `gd`, and the error the planner then expects: no less
    /// than the floor there.
    fn target(&self, gd: f64, wanted: f64) -> f64 {
        self.floor(gd).map_or(wanted, |floor| wanted.max(floor))
    }
}

/// A candidate point before it is chosen.
#[derive(Debug, Clone, Copy)]
struct Candidate {
    gd: f64,
    target: Option<f64>,
    /// The weight it adds at `gd` (`1 / variance`, less what a replaced point had).
    weight: f64,
    seconds: f64,
    /// For one more at a rate done, the error the rate had.
    more_of: Option<f64>,
}

/// The next round for one group, given the core-seconds of the sweep's budget still left.
pub fn plan_group(goal: &Goal, settings: &Levers, observations: &[Observation], budget_left: f64) -> (Standing, Plan) {
    // What a point reaches at its strain budget is its stated error, which its target is held to.
    let reach = Reach::of(observations, &settings.range);
    // Errors of points that draw no random numbers (the smooth one-site potential) are not
    // estimates of a scatter over seeds, and their scatter about the fit is the form's misfit.
    let observations = &if settings.replicas { calibrate::calibrated(observations) } else { observations.to_vec() };
    let data = fit_data(observations);
    if data.len() < 4 {
        let done: Vec<f64> = data.iter().map(|d| d.x).collect();
        return (Standing::default(), sample::initial(settings, &done, budget_left));
    }
    let Some(hb) = fit::herschel_bulkley(&data) else {
        return (Standing::default(), Plan::Stop(Stop::NoCandidate));
    };
    let (value, error) = goal.parameter.value_and_error(&hb);
    let bound = goal.tolerance.bound(value);
    let standing = Standing { value: Some(value), error: Some(error), bound: Some(bound) };
    if error <= bound {
        return (standing, Plan::Stop(Stop::Met));
    }
    let curve = Curve::from_fit(hb.sigma_c, hb.beta, hb.a);
    // The core scales the covariance by max(chi2/dof, 1); the part beyond the error bars is misfit.
    let scale = hb.chi2_dof.max(1.0);
    let errs: Vec<f64> = data.iter().map(|d| d.err.expect("fit data carry errors")).collect();
    let design: Vec<(f64, f64)> = data.iter().zip(&errs).map(|(d, e)| (d.x, e * e * scale)).collect();
    let Some(mut info) = Information::new(curve, goal.parameter.gradient(&curve), &design) else {
        return (standing, Plan::Stop(Stop::NoCandidate));
    };
    let misfit = |e: f64| e * e * (scale - 1.0);
    let mut sorted = errs.clone();
    sorted.sort_by(f64::total_cmp);
    let typical = sorted[sorted.len() / 2];
    let mut candidates = Vec::new();
    for gd in settings.range.grid(33) {
        if data.iter().any(|d| settings.range.near(d.x, gd)) {
            continue;
        }
        let targets: Vec<Option<f64>> = if settings.targets {
            vec![Some(reach.target(gd, typical)), Some(reach.target(gd, typical / 2.0))]
        } else {
            vec![None]
        };
        for target in targets {
            let e = target.unwrap_or(typical);
            let weight = 1.0 / (e * e + misfit(typical));
            let seconds = (settings.cost)(gd, target);
            candidates.push(Candidate { gd, target, weight, seconds, more_of: None });
        }
    }
    if settings.targets {
        for (d, &e) in data.iter().zip(&errs) {
            for target in [reach.target(d.x, e), reach.target(d.x, e / 2.0)] {
                let combined = 1.0 / (1.0 / (e * e) + 1.0 / (target * target));
                let weight = 1.0 / (combined + misfit(e)) - 1.0 / (e * e * scale);
                let seconds = (settings.cost)(d.x, Some(target));
                candidates.push(Candidate { gd: d.x, target: Some(target), weight, seconds, more_of: Some(e) });
            }
        }
    }
    // Two targets raised to one floor are one candidate.
    candidates.dedup_by(|a, b| a.gd == b.gd && a.target == b.target);
    // A point the server cannot price (one the core refuses) is no candidate.
    candidates.retain(|c| c.seconds.is_finite() && c.seconds > 0.0);
    // Predicted error to aim a round at: a little inside the goal, as the stated error of a fit
    // to new noisy points scatters about its prediction.
    let aim = (0.85 * bound).powi(2);
    let (mut round, mut left, mut priced_out) = (Vec::new(), budget_left, false);
    while round.len() < settings.max_per_round && info.variance() > aim {
        let now = info.variance();
        let mut best: Option<(usize, f64, f64)> = None;
        for (i, c) in candidates.iter().enumerate() {
            let after = info.variance_with(c.gd, c.weight);
            let gain = now - after;
            if gain <= 1e-3 * now {
                continue;
            }
            if c.seconds > left {
                priced_out = true;
                continue;
            }
            let score = gain / c.seconds;
            if best.is_none_or(|(_, s, _)| score > s) {
                best = Some((i, score, after));
            }
        }
        let Some((i, _, after)) = best else { break };
        let c = candidates[i];
        info.add(c.gd, c.weight);
        left -= c.seconds;
        let predicted_error = after.sqrt();
        let why = match c.more_of {
            Some(had) => {
                format!("more at this rate (its error was {had:.3e}): goal error predicted {predicted_error:.3e}")
            }
            None => format!("new rate: goal error predicted {predicted_error:.3e}"),
        };
        let another = c.more_of.is_some();
        round.push(Pick { x: c.gd, target: c.target, another, why, seconds: c.seconds });
        // One choice per rate a round: another at the same rate would be a replica of this one.
        candidates.retain(|o| o.gd != c.gd);
    }
    (standing, Plan::of(round, priced_out))
}

#[cfg(test)]
mod tests;
