//! Goal sweeps advanced (docs/ADAPTIVE.md): what a sweep's points tell the planner, the round
//! it plans, and the background task that refits each goal sweep as its points land, stops it
//! (cancelling what still waits once the goal is met) or queues its next round.
//!
//! Every decision is made again from the database on each pass, so a server killed at any
//! moment resumes where it was: a round is stored whole with its points or not at all
//! (`store::rounds`). The next round is planned once the last has landed, or earlier, while
//! the last round's final points still run, when workers would otherwise idle; never two
//! rounds ahead, and never at a value whose points are still waiting or running.
//!
//! One planner per kind of goal (`planner::kind`): the Herschel-Bulkley planner for flow
//! curves, the slope planner for envelopes, local friction and slip angles, the bisection for
//! a crossing. Each sees the group's done points as samples of its observable along its axis.

use std::collections::{HashMap, HashSet};
use std::time::Duration;

use serde_json::Value;
use yieldsweep_core::analysis::sweep::AlphaKey;
use yieldsweep_core::spec::{NormalizedPoint, Point, PointSpec, TargetValue};

use crate::db::now_ms;
use crate::expand::{expand, GoalSweep, PlannedPoint};
use crate::http::error::ApiError;
use crate::http::events::Event;
use crate::science::cost::{PointCost, Rates};
use crate::science::planner::kind::Planner;
use crate::science::planner::sample::{Levers, Plan, Sample};
use crate::science::planner::{self, bisection, mean, slope, Goal, Observation, Standing, Stop};
use crate::store::points::{self, Links};
use crate::store::status::{PointStatus, SweepStatus};
use crate::store::{rounds, sweeps};
use crate::AppState;

/// How often the background task looks at the running goal sweeps.
pub const TICK: Duration = Duration::from_millis(250);
/// Rates of the initial design of a flow curve, per alpha group.
pub const INITIAL_POINTS: usize = 5;
/// Values of the initial design of a slope or a crossing: the range's ends and its middle.
pub const INITIAL_VALUES: usize = 3;
/// The values of the initial design a goal's planner proposes per group.
pub fn initial_values(goal: &GoalSweep) -> usize {
    if matches!(goal.kind.planner, Planner::HerschelBulkley(_)) {
        INITIAL_POINTS
    } else {
        INITIAL_VALUES
    }
}

/// The initial design per group, as a refusal says it: `5 values of gd`, or for a mean
/// `4 seeds at each value of alpha`.
pub fn initial_design(goal: &GoalSweep) -> String {
    match goal.kind.planner {
        Planner::Mean => format!("{} seeds at each value of {}", mean::MIN_SEEDS, goal.kind.axis),
        _ => format!("{} values of {}", initial_values(goal), goal.kind.axis),
    }
}

/// Points a round adds at most, per alpha group.
pub const MAX_PER_ROUND: usize = 4;

/// A point of the sweep as stored.
#[derive(Debug, Clone)]
pub struct Stored {
    pub status: PointStatus,
    pub key: String,
    pub spec: PointSpec,
    /// The outcome (without series and maps) of a done point.
    pub result: Option<Value>,
}

/// A round the planner chose: per point its alpha group, the point and why.
#[derive(Debug, Clone)]
pub struct Round {
    pub points: Vec<(PlannedPoint, String)>,
    pub predicted_seconds: f64,
    /// Its points run as chains ([`GoalSweep::chained`]): each hands on its end state.
    pub chained: bool,
}

/// What the planner says for the whole sweep.
#[derive(Debug, Clone)]
pub enum Next {
    Round(Round),
    Stop(Stop),
}

/// The result of a planning pass: each group's standing, the core-seconds spent (done points
/// measured, waiting and running ones predicted), points waiting or running, and what is next.
#[derive(Debug, Clone)]
pub struct Pass {
    pub standings: Vec<Standing>,
    pub spent_seconds: f64,
    pub in_flight: usize,
    pub next: Next,
}

impl Pass {
    /// The standing of the group farthest from its goal (one without a fit first).
    pub fn worst(&self) -> Standing {
        let ratio = |s: &Standing| match (s.error, s.bound) {
            (Some(e), Some(b)) if b > 0.0 => e / b,
            _ => f64::INFINITY,
        };
        self.standings.iter().copied().max_by(|a, b| ratio(a).total_cmp(&ratio(b))).unwrap_or_default()
    }
}

/// The absolute target of `observable` a point was run to, if it had one.
fn target_of(spec: &PointSpec, observable: &str) -> Option<f64> {
    match spec.target.as_ref()?.get(observable)? {
        TargetValue::Absolute(a) => Some(*a),
        TargetValue::Text(_) => None,
    }
}

/// Core-seconds of a point: of its `steps` when done (at the kind's measured rate), else the
/// core's estimate.
fn point_seconds(point: &Point, steps: Option<f64>, rates: &Rates) -> f64 {
    let cost = PointCost::of(point);
    let rate = rates.get(cost.kind);
    match steps {
        Some(steps) => steps * point.site_steps_per_step() * rate.seconds_per_site_step,
        None => cost.seconds(&rate),
    }
}

/// [`point_seconds`] of a stored spec; `None` for one that no longer validates.
pub fn seconds_of(spec: &PointSpec, result: Option<&Value>, rates: &Rates) -> Option<f64> {
    let point = spec.normalized().ok()?.validate().ok()?;
    Some(point_seconds(&point, result.and_then(|r| r["steps"].as_f64()), rates))
}

/// A done point as the planners see it (its value of the goal's observable at its value of the
/// goal's axis, the target it was run to, whether it stopped at its strain budget and the window
/// it averaged), if it has that observable with a positive error.
fn observe(goal: &GoalSweep, stored: &Stored, rates: &Rates) -> Option<Observation> {
    let observable = goal.kind.observable;
    let scalar = stored.result.as_ref()?["scalars"].as_array()?.iter().find(|s| s["name"] == observable)?.clone();
    let (y, err) = (scalar["value"].as_f64()?, scalar["error"].as_f64()?);
    if !(err > 0.0 && err.is_finite() && y.is_finite()) {
        return None;
    }
    let seconds = seconds_of(&stored.spec, stored.result.as_ref(), rates)?;
    let x = goal.x_of(&stored.spec)?;
    // A point that stopped at its strain budget reached what it could, whatever its target.
    let convergence = &stored.result.as_ref()?["convergence"];
    let at_budget = convergence["stopped"] == "budget";
    let window = match (convergence["window"][0].as_f64(), convergence["window"][1].as_f64()) {
        (Some(from), Some(to)) => Some((to - from) * convergence["replicas"].as_f64().unwrap_or(1.0)),
        _ => None,
    };
    let target = target_of(&stored.spec, observable);
    Some(Observation { x, y, err, seconds, target, at_budget, window })
}

/// A point of a chained goal sweep (done, waiting or running) that a new point may start from.
#[derive(Debug, Clone)]
struct Link {
    group: usize,
    /// Its value of the goal's axis and its seed.
    x: f64,
    seed: u64,
    /// Its position in the sweep, and its identity (`yieldsweep_core::snapshot::identity_of`).
    position: usize,
    identity: String,
}

/// The points of a chained goal sweep a new point may start from (none for a sweep that does
/// not run as chains), and how a new point's seed and start are chosen.
struct Chains<'a> {
    goal: &'a GoalSweep,
    links: Vec<Link>,
}

impl Chains<'_> {
    /// Whether a point at `a` comes before one at `b` in a chain: `gd` from the fastest rate
    /// down (as a sweep's chains run), any other axis upwards.
    fn comes_before(&self, a: f64, b: f64) -> bool {
        self.order(a, b).is_lt()
    }

    /// The order of two values in a chain.
    fn order(&self, a: f64, b: f64) -> std::cmp::Ordering {
        if self.goal.kind.axis == "gd" {
            b.total_cmp(&a)
        } else {
            a.total_cmp(&b)
        }
    }

    /// The nearest point of `seed` in `group` before `x`: the one a new point there starts from.
    fn before(&self, group: usize, x: f64, seed: u64) -> Option<&Link> {
        let here = self.links.iter().filter(|l| l.group == group && l.seed == seed && self.comes_before(l.x, x));
        here.min_by(|a, b| (a.x - x).abs().total_cmp(&(b.x - x).abs()))
    }

    /// The seed of another point at `x` (`used` the seeds there already): in a chain, the lowest
    /// seed not there that has a point before it to start from, so that it need not start
    /// uniform; else (and without chains) the next after the `used.len()` there.
    fn another_seed(&self, group: usize, x: f64, used: &[u64]) -> u64 {
        let chained = self
            .links
            .iter()
            .filter(|l| l.group == group && !used.contains(&l.seed) && self.comes_before(l.x, x))
            .map(|l| l.seed)
            .min();
        chained.unwrap_or(self.goal.first_seed + used.len() as u64)
    }

    /// The point at `x` of `group` with `target`: at a new value of the first seed, as another
    /// (`another`, `used` the seeds at `x`) of [`Chains::another_seed`]; in a chain from the end
    /// state of [`Chains::before`] of its seed, when there is one, whose value it returns too.
    /// Without chains (no links) it is the point of the first seed or the next.
    fn point(
        &self,
        group: usize,
        x: f64,
        target: Option<f64>,
        another: Option<&[u64]>,
    ) -> Option<(PlannedPoint, Option<f64>)> {
        let seed = another.map(|used| self.another_seed(group, x, used));
        let from = self.before(group, x, seed.unwrap_or(self.goal.first_seed));
        match from {
            None => Some((self.goal.point(group, x, target, seed).ok()?, None)),
            Some(link) => {
                let mut point = self.goal.point_after(group, x, target, seed, &link.identity).ok()?;
                point.after = Some(link.position);
                Some((point, Some(link.x)))
            }
        }
    }

    /// A point of the sweep at `position`, to start later points from (of a chained goal only).
    fn add(&mut self, group: usize, position: usize, spec: &PointSpec) {
        if !self.goal.chained {
            return;
        }
        let (Some(x), Some(seed)) = (self.goal.x_of(spec), spec.seed) else { return };
        let Ok(normalized) = NormalizedPoint::from_normalized(spec.clone()) else { return };
        let identity = yieldsweep_core::snapshot::identity_of(&normalized);
        self.links.push(Link { group, x, seed, position, identity });
    }
}

/// The planner of the goal's kind on one group's done points, its picks in one form.
fn plan_group(
    goal: &GoalSweep,
    group: usize,
    done: &[Observation],
    chains: &Chains,
    rates: &Rates,
    left: f64,
) -> (Standing, Plan) {
    let hb = matches!(goal.kind.planner, Planner::HerschelBulkley(_));
    // A time average's variance x core-seconds is fixed (for a flow curve, per unit of strain:
    // x the rate), from the points run to a target: what a target costs.
    let per = |x: f64| if hb { x } else { 1.0 };
    let mut kappas: Vec<f64> =
        done.iter().filter(|o| o.target.is_some()).map(|o| o.err * o.err * o.seconds * per(o.x)).collect();
    kappas.sort_by(f64::total_cmp);
    let kappa = kappas.get(kappas.len() / 2).copied();
    let cost = |x: f64, target: Option<f64>| {
        // In a chain, priced as the point it would be: another seed at a value done, starting
        // from a point before it where there is one.
        let used: Vec<u64> = chains.links.iter().filter(|l| l.group == group && l.x == x).map(|l| l.seed).collect();
        let point = chains.point(group, x, target, (!used.is_empty()).then_some(used.as_slice()));
        let point = point.and_then(|(p, _)| p.spec.validate().ok());
        let estimate = point.map_or(f64::INFINITY, |point| point_seconds(&point, None, rates));
        match (target, kappa) {
            (Some(t), Some(k)) => estimate.max(k / (per(x) * t * t)),
            _ => estimate,
        }
    };
    let samples: Vec<Sample> = done.iter().map(Observation::sample).collect();
    let levers = Levers {
        range: goal.range,
        axis: goal.kind.axis,
        targets: goal.targets,
        replicas: goal.replicas,
        initial_points: initial_values(goal),
        max_per_round: MAX_PER_ROUND,
        cost: &cost,
    };
    match goal.kind.planner {
        Planner::HerschelBulkley(parameter) => {
            planner::plan_group(&Goal { parameter, tolerance: goal.tolerance }, &levers, done, left)
        }
        Planner::Slope => slope::plan(goal.tolerance, &levers, &samples, left),
        Planner::Crossing { level } => bisection::plan(level, goal.tolerance, &levers, &samples, left),
        Planner::Mean => mean::plan(goal.tolerance, &levers, &goal.values, &samples, left),
    }
}

/// Plans from the sweep's stored points (none for the initial design). Pure, and CPU work: the
/// background task runs it off the async runtime. A pick at a value whose points still wait
/// or run is left out: the planner does not see them, and would repeat what they will tell.
pub fn plan(goal: &GoalSweep, stored: &[Stored], rates: &Rates) -> Pass {
    let alphas = goal.group_alphas();
    let group_of = |spec: &PointSpec| {
        if !goal.kind.groups_by_alpha() {
            return Some(0);
        }
        let key = AlphaKey::of(spec.alpha.unwrap_or_default());
        alphas.iter().position(|a| AlphaKey::of(*a) == key)
    };
    let mut observations: Vec<Vec<Observation>> = vec![Vec::new(); alphas.len()];
    let mut busy: Vec<Vec<f64>> = vec![Vec::new(); alphas.len()];
    let (mut spent, mut in_flight) = (0.0, 0);
    for s in stored {
        match s.status {
            PointStatus::Done => {
                spent += seconds_of(&s.spec, s.result.as_ref(), rates).unwrap_or_default();
                if let (Some(g), Some(o)) = (group_of(&s.spec), observe(goal, s, rates)) {
                    observations[g].push(o);
                }
            }
            PointStatus::Queued | PointStatus::Leased => {
                in_flight += 1;
                spent += seconds_of(&s.spec, None, rates).unwrap_or_default();
                if let (Some(g), Some(x)) = (group_of(&s.spec), goal.x_of(&s.spec)) {
                    busy[g].push(x);
                }
            }
            PointStatus::Failed | PointStatus::Cancelled => {}
        }
    }
    let keys: HashSet<&str> = stored.iter().map(|s| s.key.as_str()).collect();
    let mut chains = Chains { goal, links: Vec::new() };
    for (position, s) in stored.iter().enumerate() {
        let live = matches!(s.status, PointStatus::Done | PointStatus::Queued | PointStatus::Leased);
        if let (true, Some(g)) = (live, group_of(&s.spec)) {
            chains.add(g, position, &s.spec);
        }
    }
    let mut left = goal.budget_core_hours * 3600.0 - spent;
    let (mut standings, mut stops) = (Vec::new(), Vec::new());
    let mut round = Round { points: Vec::new(), predicted_seconds: 0.0, chained: goal.chained };
    for (g, done) in observations.iter().enumerate() {
        let (standing, decision) = plan_group(goal, g, done, &chains, rates, left);
        standings.push(standing);
        match decision {
            Plan::Stop(stop) => stops.push(stop),
            Plan::Round(mut picks) => {
                if goal.chained {
                    // In the order a chain runs, so that each can start from the one before.
                    picks.sort_by(|a, b| chains.order(a.x, b.x));
                }
                for p in picks.into_iter().filter(|p| !busy[g].contains(&p.x)) {
                    // More at a value done is another seed there (the seeds in use are
                    // first_seed.. and one per point at that value, stored or in this round).
                    let here = |spec: &PointSpec| group_of(spec) == Some(g) && goal.x_of(spec) == Some(p.x);
                    let used: Vec<u64> = stored
                        .iter()
                        .map(|s| &s.spec)
                        .chain(round.points.iter().map(|(q, _)| &**q.spec))
                        .filter(|spec| here(spec))
                        .map(|spec| spec.seed.unwrap_or(goal.first_seed))
                        .collect();
                    let Some((point, from)) = chains.point(g, p.x, p.target, p.another.then_some(used.as_slice()))
                    else {
                        continue;
                    };
                    if keys.contains(point.key.as_str()) || round.points.iter().any(|(q, _)| q.key == point.key) {
                        continue;
                    }
                    chains.add(g, stored.len() + round.points.len(), &point.spec);
                    let why = match from {
                        Some(x) => format!("{}; from the end state at {} = {:.4}", p.why, goal.kind.axis, x),
                        None if goal.chained => format!("{}; from the uniform start", p.why),
                        None => p.why,
                    };
                    left -= p.seconds;
                    round.predicted_seconds += p.seconds;
                    round.points.push((point, why));
                }
            }
        }
    }
    // Met only when every group is: a group whose picks are all in the sweep already (its
    // round still in flight) is not.
    let next = if !round.points.is_empty() {
        Next::Round(round)
    } else if stops.len() == alphas.len() && stops.iter().all(|s| *s == Stop::Met) {
        Next::Stop(Stop::Met)
    } else if stops.contains(&Stop::Budget) {
        Next::Stop(Stop::Budget)
    } else {
        Next::Stop(Stop::NoCandidate)
    };
    Pass { standings, spent_seconds: spent, in_flight, next }
}

/// Adds a round's points to the sweep after its `existing` points, and the round's row, in the
/// caller's transaction; returns the points newly queued. A point of a chain (`after`, a
/// position in the sweep) waits for the point it starts from, and every new point of a chained
/// goal sweep hands on its end state: a later round may start a point from it
/// (`rounds::keeps_end_state` keeps it while the goal runs).
pub async fn store_round(
    conn: &mut sqlx::SqliteConnection,
    data_dir: &std::path::Path,
    sweep_id: i64,
    number: i64,
    round: &Round,
    existing: usize,
    now: i64,
) -> Result<usize, sqlx::Error> {
    // This round's points: id, and whether done.
    let mut stored: Vec<(i64, bool)> = Vec::with_capacity(round.points.len());
    let mut queued = 0;
    for (i, (p, _)) in round.points.iter().enumerate() {
        let before = match p.after {
            None => None,
            Some(at) if at >= existing => Some(stored[at - existing]),
            Some(at) => Some(sweeps::point_at(&mut *conn, sweep_id, at).await?),
        };
        let links = Links { after_point: before.map(|b| b.0), ..Links::default() };
        let (point_id, joined) = sweeps::join(&mut *conn, p, now, links).await?;
        let reused = joined == sweeps::Joined::Reused;
        queued += usize::from(!reused);
        sweeps::add_point(&mut *conn, sweep_id, point_id, existing + i, reused).await?;
        if let (Some(before), false) = (before, reused) {
            if sweeps::link_after(&mut *conn, data_dir, sweep_id, before, now).await? {
                queued += 1;
                if let Some(b) = stored.iter_mut().find(|b| b.0 == before.0) {
                    b.1 = false;
                }
            }
        }
        if round.chained && !reused {
            points::hand_on(&mut *conn, point_id, true).await?;
        }
        stored.push((point_id, reused));
    }
    let rows: Vec<(i64, String)> =
        stored.iter().zip(&round.points).map(|(&(id, _), (_, why))| (id, why.clone())).collect();
    rounds::insert_round(conn, sweep_id, number, &rows, round.predicted_seconds / 3600.0, now).await?;
    Ok(queued)
}

/// The sweep's points as stored.
async fn stored_points(state: &AppState, sweep_id: i64) -> Result<Vec<Stored>, ApiError> {
    let rows: Vec<(PointStatus, String, String, Option<String>)> = sqlx::query_as(
        "SELECT p.status, p.key, p.spec_json, p.result_json FROM sweep_points sp JOIN points p ON p.id = sp.point_id
         WHERE sp.sweep_id = ? ORDER BY sp.position",
    )
    .bind(sweep_id)
    .fetch_all(&state.db.read)
    .await?;
    let mut out = Vec::with_capacity(rows.len());
    for (status, key, spec, result) in rows {
        let spec: PointSpec = serde_json::from_str(&spec).map_err(anyhow::Error::from)?;
        let result = result.as_deref().map(serde_json::from_str).transpose().map_err(anyhow::Error::from)?;
        out.push(Stored { status, key, spec, result });
    }
    Ok(out)
}

/// One pass over a goal sweep: refit; stop it when its goal is met (cancelling what still waits)
/// or its planner has no round left; else, once its last round has landed, queue the next, or
/// before it has landed when fewer of its points wait than workers are live and
/// `rounds::may_plan_ahead` allows (one round ahead at most, after one of the last has ended).
/// `activity` and `workers` are the sweep's [`rounds::Activity`] and the live workers, as the
/// caller just read them.
async fn advance(state: &AppState, sweep_id: i64, activity: rounds::Activity, workers: i64) -> Result<(), ApiError> {
    let spec: Value =
        serde_json::from_str(&sweeps::spec_json(&state.db.read, sweep_id).await?).map_err(anyhow::Error::from)?;
    let goal = match expand(&spec, state.config.max_points) {
        Ok(sweep) => sweep.goal,
        Err(e) => {
            tracing::error!(sweep_id, error = %e, "a stored goal sweep no longer expands");
            None
        }
    };
    let stored = stored_points(state, sweep_id).await?;
    let rates = Rates::measure(&state.db.read).await?;
    let existing = stored.len();
    let pass = match goal {
        Some(goal) => {
            tokio::task::spawn_blocking(move || plan(&goal, &stored, &rates)).await.map_err(anyhow::Error::from)?
        }
        None => Pass { standings: Vec::new(), spent_seconds: 0.0, in_flight: 0, next: Next::Stop(Stop::NoCandidate) },
    };
    let worst = pass.worst();
    let met = matches!(pass.next, Next::Stop(Stop::Met));
    let core_hours = pass.spent_seconds / 3600.0;
    let mut ahead = false;
    if !met && pass.in_flight > 0 {
        ahead = matches!(pass.next, Next::Round(_))
            && activity.queued < workers
            && rounds::may_plan_ahead(&state.db.read, sweep_id).await?;
        // Nothing landed since the last pass (the same standing and spend): nothing to write.
        let stored = rounds::goal(&state.db.read, sweep_id).await?;
        if !ahead
            && stored.is_some_and(|g| {
                (g.value, g.error, g.bound, g.core_hours) == (worst.value, worst.error, worst.bound, core_hours)
            })
        {
            return Ok(());
        }
    }
    let now = now_ms();
    let mut tx = state.db.write.begin().await?;
    rounds::land(&mut tx, sweep_id).await?;
    rounds::record(&mut tx, sweep_id, (worst.value, worst.error, worst.bound), core_hours, now).await?;
    let mut cancelled = Vec::new();
    let mut stopped = false;
    let mut queued = 0;
    if met {
        stopped = rounds::stop(&mut tx, sweep_id, Stop::Met, now).await?;
        cancelled = points::cancel_in_sweep(&mut tx, sweep_id, now).await?;
    } else if pass.in_flight == 0 || ahead {
        match &pass.next {
            Next::Stop(reason) if pass.in_flight == 0 => {
                stopped = rounds::stop(&mut tx, sweep_id, *reason, now).await?
            }
            Next::Stop(_) => {}
            Next::Round(round) => {
                let number = rounds::last(&mut tx, sweep_id).await? + 1;
                queued = store_round(&mut tx, &state.config.data_dir, sweep_id, number, round, existing, now).await?;
                tracing::info!(sweep_id, round = number, points = round.points.len(), ahead, "goal round planned");
            }
        }
    }
    rounds::record_history(&mut tx, sweep_id, &pass.standings, now).await?;
    // A chained goal kept its points' end states for later rounds: there are none now.
    let released = if stopped { rounds::release_end_states(&mut tx, sweep_id).await? } else { Vec::new() };
    tx.commit().await?;
    crate::store::files::forget_end_states(&state.config.data_dir, released);
    for (point_id, _, attempts) in cancelled {
        state.events.send(Event::Point { point_id, status: PointStatus::Cancelled, progress: 0.0, attempts });
    }
    if stopped {
        tracing::info!(sweep_id, error = worst.error, "goal sweep stopped");
        state.events.send(Event::Sweep { sweep_id, status: SweepStatus::Done });
    }
    if queued > 0 {
        state.events.send(Event::Sweep { sweep_id, status: SweepStatus::Running });
    }
    Ok(())
}

/// What a pass over `sweep_id` depends on that can change between ticks: its points'
/// [`rounds::Activity`] and the live workers.
async fn activity(state: &AppState, sweep_id: i64) -> Result<(rounds::Activity, i64), ApiError> {
    let workers = state.live_workers.count(now_ms(), state.config.lease_ms());
    Ok((rounds::activity(&state.db.read, sweep_id).await?, workers))
}

/// Advances every running goal sweep once.
pub async fn advance_all(state: &AppState) -> Result<(), ApiError> {
    for sweep_id in rounds::running(&state.db.read).await? {
        let (activity, workers) = activity(state, sweep_id).await?;
        advance(state, sweep_id, activity, workers).await?;
    }
    Ok(())
}

/// Each running goal sweep's [`activity`] at its last pass.
type Seen = HashMap<i64, (rounds::Activity, i64)>;

/// Advances each running goal sweep whose points or live workers changed since its last pass
/// in `seen` (a cheap count per sweep first; a refit reads every done point's result).
pub async fn advance_changed(state: &AppState, seen: &mut Seen) -> Result<(), ApiError> {
    let running = rounds::running(&state.db.read).await?;
    seen.retain(|id, _| running.contains(id));
    for sweep_id in running {
        let now = activity(state, sweep_id).await?;
        if seen.get(&sweep_id) == Some(&now) {
            continue;
        }
        advance(state, sweep_id, now.0, now.1).await?;
        // What the pass itself changed (a round queued, points cancelled) brings one more pass.
        seen.insert(sweep_id, now);
    }
    Ok(())
}

/// The background task: [`advance_changed`] every [`TICK`].
pub async fn advance_loop(state: AppState) {
    let mut seen = Seen::new();
    loop {
        tokio::time::sleep(TICK).await;
        if let Err(e) = advance_changed(&state, &mut seen).await {
            tracing::error!(error = ?e, "advancing goal sweeps");
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde_json::json;

    fn lattice_goal() -> GoalSweep {
        let spec = json!({
            "scene": "flow_curve", "base": { "preset": "draft", "L": 16 },
            "axes": { "gd": { "range": [0.01, 1] } },
            "goal": { "herschel_bulkley.sigma_c": "0.5%" }, "budget": { "core_hours": 10 },
        });
        expand(&spec, 10).unwrap().goal.unwrap()
    }

    /// A planned point as stored once done, with sigma on `sigma_c + gd^0.45` at error `err`.
    fn done(p: &PlannedPoint, err: f64) -> Stored {
        let gd = p.spec.gd.unwrap();
        let result = json!({
            "steps": 1e6 / gd,
            "scalars": [{ "name": "sigma", "value": 3.4 + gd.powf(0.45), "error": err }],
        });
        let spec = serde_json::from_value(serde_json::to_value(&p.spec).unwrap()).unwrap();
        Stored { status: PointStatus::Done, key: p.key.clone(), spec, result: Some(result) }
    }

    /// A chained goal's rounds: the initial design is one chain of the first seed down the
    /// rates; after it every point starts from the nearest faster point of its seed, and only a
    /// point with none starts uniform, its seed a fresh one.
    #[test]
    fn a_chained_goal_starts_each_point_from_the_nearest_faster_one_of_its_seed() {
        let spec = json!({
            "scene": "flow_curve", "base": { "preset": "draft", "L": 16 },
            "axes": { "gd": { "range": [0.01, 1] } }, "continue_along": "gd",
            "goal": { "herschel_bulkley.sigma_c": "0.5%" }, "budget": { "core_hours": 10 },
        });
        let goal = expand(&spec, 10).unwrap().goal.unwrap();
        let Next::Round(first) = plan(&goal, &[], &Rates::default()).next else { panic!("no initial design") };
        assert!(first.chained);
        let gds: Vec<f64> = first.points.iter().map(|(p, _)| p.spec.gd.unwrap()).collect();
        assert!(gds.windows(2).all(|w| w[0] > w[1]), "from the fastest rate down: {gds:?}");
        let afters: Vec<Option<usize>> = first.points.iter().map(|(p, _)| p.after).collect();
        assert_eq!(afters, [None, Some(0), Some(1), Some(2), Some(3)]);
        let mut stored: Vec<Stored> = first.points.iter().map(|(p, _)| done(p, 0.02)).collect();
        let identity = |s: &Stored| {
            yieldsweep_core::snapshot::identity_of(&NormalizedPoint::from_normalized(s.spec.clone()).unwrap())
        };
        let (mut chained, mut heads) = (0, 0);
        for _ in 0..4 {
            let Next::Round(round) = plan(&goal, &stored, &Rates::default()).next else { break };
            for (p, why) in &round.points {
                let (gd, seed) = (p.spec.gd.unwrap(), p.seed);
                // Points before it in the sweep (stored or earlier in this round) of its seed, faster.
                let faster: Vec<(usize, f64)> = stored
                    .iter()
                    .map(|s| (s.spec.gd.unwrap(), s.spec.seed.unwrap()))
                    .chain(round.points.iter().map(|(q, _)| (q.spec.gd.unwrap(), q.seed)))
                    .enumerate()
                    .filter(|&(_, (g, s))| s == seed && g > gd)
                    .map(|(i, (g, _))| (i, g))
                    .collect();
                match p.after {
                    Some(at) => {
                        chained += 1;
                        let nearest = faster.iter().map(|f| f.1).fold(f64::INFINITY, f64::min);
                        let from = stored.get(at).map(identity);
                        let from = from.unwrap_or_else(|| {
                            let q = &round.points[at - stored.len()].0;
                            yieldsweep_core::snapshot::identity_of(&q.spec)
                        });
                        assert_eq!(p.spec.start_from.as_deref(), Some(from.as_str()), "{why}");
                        assert!(why.contains(&format!("; from the end state at gd = {:.4}", nearest)), "{why}");
                        assert!(
                            faster.iter().any(|&(i, g)| i == at && g == nearest),
                            "{why}: after {at} of {faster:?}"
                        );
                    }
                    None => {
                        heads += 1;
                        assert!(faster.is_empty() && p.spec.start_from.is_none(), "{why}: {faster:?}");
                        assert!(why.ends_with("; from the uniform start"), "{why}");
                    }
                }
            }
            stored.extend(round.points.iter().map(|(p, _)| done(p, 0.02)));
        }
        eprintln!("measured: {chained} chained points and {heads} heads after the initial design");
        assert!(chained > 0, "no later point started from an earlier one");
    }

    /// An envelope goal chained along p runs upwards: its initial design at each alpha is one
    /// chain 0 -> 0.5 -> 1, each point naming the one before as it starts.
    #[test]
    fn a_chained_envelope_goal_runs_up_in_p() {
        let spec = json!({
            "scene": "failure_envelope", "base": { "preset": "draft", "L": 16 },
            "axes": { "alpha": [0.2, 0.4], "p": { "range": [0, 1] } }, "continue_along": "p",
            "goal": { "envelope.sin_phi": 0.005 }, "budget": { "core_hours": 10 },
        });
        let goal = expand(&spec, 10).unwrap().goal.unwrap();
        let Next::Round(first) = plan(&goal, &[], &Rates::default()).next else { panic!("no initial design") };
        let shown: Vec<(f64, f64, Option<usize>)> =
            first.points.iter().map(|(p, _)| (p.spec.alpha.unwrap(), p.spec.p.unwrap(), p.after)).collect();
        assert_eq!(
            shown,
            [
                (0.2, 0.0, None),
                (0.2, 0.5, Some(0)),
                (0.2, 1.0, Some(1)),
                (0.4, 0.0, None),
                (0.4, 0.5, Some(3)),
                (0.4, 1.0, Some(4))
            ]
        );
        for (p, why) in &first.points[1..3] {
            assert!(p.spec.start_from.is_some() && why.contains("from the end state at p = "), "{why}");
        }
    }

    /// An envelope goal's rounds: the initial design at both ends of p and its middle per
    /// alpha, then targets of sigma at the values the slope needs, none planned twice.
    #[test]
    fn an_envelope_round_adds_where_the_slope_needs_it() {
        let spec = json!({
            "scene": "failure_envelope", "base": { "preset": "draft", "L": 16 },
            "axes": { "alpha": [0.2, 0.4], "p": { "range": [0, 1] } },
            "goal": { "envelope.sin_phi": 0.005 }, "budget": { "core_hours": 10 },
        });
        let goal = expand(&spec, 10).unwrap().goal.unwrap();
        let Next::Round(first) = plan(&goal, &[], &Rates::default()).next else { panic!("no initial design") };
        let ps: Vec<(f64, f64)> =
            first.points.iter().map(|(p, _)| (p.spec.alpha.unwrap(), p.spec.p.unwrap())).collect();
        assert_eq!(ps, [(0.2, 0.0), (0.2, 0.5), (0.2, 1.0), (0.4, 0.0), (0.4, 0.5), (0.4, 1.0)]);
        let done = |p: &PlannedPoint, err: f64| {
            let (alpha, x) = (p.spec.alpha.unwrap(), p.spec.p.unwrap());
            let result =
                json!({ "steps": 1e6, "scalars": [{ "name": "sigma", "value": 3.6 + alpha * x, "error": err }] });
            let spec = serde_json::from_value(serde_json::to_value(&p.spec).unwrap()).unwrap();
            Stored { status: PointStatus::Done, key: p.key.clone(), spec, result: Some(result) }
        };
        let mut stored: Vec<Stored> = first.points.iter().map(|(p, _)| done(p, 0.02)).collect();
        let pass = plan(&goal, &stored, &Rates::default());
        let worst = pass.worst();
        assert!((worst.error.unwrap() - 0.02 * 2f64.sqrt()).abs() < 1e-6, "{worst:?}");
        let Next::Round(round) = pass.next else { panic!("stopped: {:?}", pass.next) };
        for (p, why) in &round.points {
            assert!(stored.iter().all(|s| s.key != p.key), "{why}: planned twice");
            assert!(matches!(p.spec.target.as_ref().and_then(|t| t.get("sigma")), Some(TargetValue::Absolute(_))));
            assert!(why.contains("p = "), "{why}");
        }
        // The round's points in flight: the next pass plans none at their values.
        stored.extend(round.points.iter().map(|(p, _)| {
            let mut s = done(p, 0.01);
            s.status = PointStatus::Queued;
            s.result = None;
            s
        }));
        let pass = plan(&goal, &stored, &Rates::default());
        assert_eq!(pass.in_flight, round.points.len());
        if let Next::Round(ahead) = pass.next {
            for (p, why) in &ahead.points {
                let busy = round.points.iter().any(|(q, _)| q.spec.alpha == p.spec.alpha && q.spec.p == p.spec.p);
                assert!(!busy, "{why}: at a value still in flight");
            }
        }
    }

    /// A lattice goal's second round: new points with targets of sigma, more at a rate done as
    /// another seed, none already in the sweep, all priced.
    #[test]
    fn a_lattice_round_sets_targets_and_new_seeds_and_repeats_no_point() {
        let goal = lattice_goal();
        let Next::Round(first) = plan(&goal, &[], &Rates::default()).next else { panic!("no initial design") };
        assert_eq!(first.points.len(), INITIAL_POINTS);
        assert!(first
            .points
            .iter()
            .all(|(p, why)| p.spec.target.as_ref().is_some_and(|t| !t.is_empty()) && why == "initial design"));
        let mut stored: Vec<Stored> = first.points.iter().map(|(p, _)| done(p, 0.02)).collect();
        for _ in 0..3 {
            let pass = plan(&goal, &stored, &Rates::default());
            assert_eq!(pass.in_flight, 0);
            let worst = pass.worst();
            assert!(worst.error.unwrap() > worst.bound.unwrap(), "{worst:?}");
            let Next::Round(round) = pass.next else { panic!("stopped: {:?}", pass.next) };
            assert!(round.predicted_seconds.is_finite() && round.predicted_seconds > 0.0);
            for (p, why) in &round.points {
                assert!(stored.iter().all(|s| s.key != p.key), "{why}: planned twice");
                let target = p.spec.target.as_ref().and_then(|t| t.get("sigma"));
                assert!(matches!(target, Some(TargetValue::Absolute(_))), "{why}: {target:?}");
                if why.starts_with("more at this rate") {
                    assert!(p.seed >= 2, "{why}: seed {}", p.seed);
                }
            }
            stored.extend(round.points.iter().map(|(p, _)| done(p, 0.02)));
        }
    }
}
