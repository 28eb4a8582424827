//! What points cost: the site-steps a point will take (the least and the most of the core's
//! estimate, and the expected between them), the seconds per site-step measured on this server's
//! own recent done points of each kind of model (a default until there are some), and from them a
//! dry run's estimate of core-hours and wall time and a running sweep's time left. A running
//! point's own time left is measured instead: what is left of its progress at the rate its
//! heartbeats moved it (`store::points::measured_rate`).
//!
//! A done point's cost is the busy time of the worker that ran it: the union of the
//! `leased_at`..`finished_at` spans of each worker's points (a batching worker runs its one-site
//! points side by side on one core, so their spans overlap), one core per worker, over the
//! site-steps they took (the outcome's `steps` times the point's site-steps per step).

use std::collections::HashMap;

use serde::Serialize;
use sqlx::SqlitePool;
use yieldsweep_core::spec::{Point, Precision};

use crate::store::status::PointStatus;

/// Done points of each kind the cost per site-step is measured over: the most recent.
pub const RECENT: usize = 50;

/// Kinds of point whose cost per site-step differs: by orders of magnitude between one-site and
/// lattice points, and for lattices with their precision.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, utoipa::ToSchema)]
#[serde(rename_all = "snake_case")]
pub enum Kind {
    OneSite,
    LatticeF64,
    LatticeF32,
    /// Local friction by quasi-static yielding: no steps, counted as costing nothing.
    LocalYield,
}

impl Kind {
    pub fn of(point: &Point) -> Kind {
        match point.lattice_precision() {
            Some(Precision::F64) => Kind::LatticeF64,
            Some(Precision::F32) => Kind::LatticeF32,
            None if point.site_steps_per_step() > 0.0 => Kind::OneSite,
            None => Kind::LocalYield,
        }
    }

    /// Seconds per site-step until this server has done points of the kind: measured with
    /// `yieldsweep-worker run` on the development machine (2 shared cores of an AMD EPYC, load 1.5
    /// to 4): steady-state points at gd 0.1, dt 0.01, one-site 2e7 site-steps in 1.9 s (94 ns), lattices
    /// L = 32 and 64 in f64 29-36 ns, in f32 30-39 ns (at these sizes f32 saves nothing).
    pub fn default_seconds_per_site_step(self) -> f64 {
        match self {
            Kind::OneSite => 1e-7,
            Kind::LatticeF64 | Kind::LatticeF32 => 3e-8,
            Kind::LocalYield => 0.0,
        }
    }
}

/// A point's cost in site-steps as the core estimates it.
#[derive(Debug, Clone, Copy)]
pub struct PointCost {
    pub kind: Kind,
    /// A search for the steady state that ends after its first run.
    pub least: f64,
    /// A search that runs to its budget.
    pub most: f64,
}

impl PointCost {
    pub fn of(point: &Point) -> PointCost {
        PointCost { kind: Kind::of(point), least: point.least_site_steps(), most: point.site_steps() }
    }

    /// Of a stored (normalized) spec; `None` for one that no longer reads back.
    fn of_stored(spec_json: &str) -> Option<(Point, PointCost)> {
        let (_, point) = crate::store::points::stored_point(spec_json).ok()?.into_parts();
        let cost = PointCost::of(&point);
        Some((point, cost))
    }

    /// The site-steps expected: the least times the kind's measured search ratio, within the
    /// least and the most (a point without a search has them equal).
    pub fn expected(&self, rate: &Rate) -> f64 {
        (self.least * rate.search_ratio).min(self.most).max(self.least)
    }

    /// Its core-seconds at `rate`, for the expected site-steps.
    pub fn seconds(&self, rate: &Rate) -> f64 {
        self.expected(rate) * rate.seconds_per_site_step
    }
}

/// What one kind of point costs on this server.
#[derive(Debug, Clone, Serialize, PartialEq, utoipa::ToSchema)]
pub struct Rate {
    pub kind: Kind,
    /// Seconds of one worker's core per site-step.
    pub seconds_per_site_step: f64,
    /// Done points it was measured on (the most recent, at most 50); 0: the documented default.
    pub measured_on: usize,
    /// Site-steps the kind's searches for the steady state took over the least they could (their
    /// first run); 1 until a done point of the kind had a search.
    pub search_ratio: f64,
    /// Done points with a search the ratio was measured on.
    pub searches_measured_on: usize,
}

impl Rate {
    fn default_for(kind: Kind) -> Rate {
        Rate {
            kind,
            seconds_per_site_step: kind.default_seconds_per_site_step(),
            measured_on: 0,
            search_ratio: 1.0,
            searches_measured_on: 0,
        }
    }
}

/// The rate of every kind, measured now.
#[derive(Debug, Clone, Default)]
pub struct Rates(HashMap<Kind, Rate>);

/// A done point as the measurement reads it.
struct Done {
    worker: String,
    span: (i64, i64),
    site_steps: f64,
    least: f64,
    searched: bool,
}

impl Rates {
    /// From the most recent done points of each kind ([`RECENT`]).
    pub async fn measure(pool: &SqlitePool) -> Result<Rates, sqlx::Error> {
        let rows: Vec<(String, Option<String>, i64, i64, i64)> = sqlx::query_as(
            "SELECT spec_json, worker, leased_at, finished_at, CAST(json_extract(result_json, '$.steps') AS INTEGER)
             FROM points WHERE status = ? AND leased_at IS NOT NULL AND finished_at > leased_at
               AND json_extract(result_json, '$.steps') > 0
             ORDER BY finished_at DESC LIMIT ?",
        )
        .bind(PointStatus::Done)
        .bind((RECENT * 8) as i64)
        .fetch_all(pool)
        .await?;
        let mut by_kind: HashMap<Kind, Vec<Done>> = HashMap::new();
        for (spec_json, worker, leased_at, finished_at, steps) in rows {
            let Some((point, cost)) = PointCost::of_stored(&spec_json) else { continue };
            let done = by_kind.entry(cost.kind).or_default();
            if done.len() < RECENT && cost.kind != Kind::LocalYield {
                done.push(Done {
                    worker: worker.unwrap_or_default(),
                    span: (leased_at, finished_at),
                    site_steps: steps as f64 * point.site_steps_per_step(),
                    least: cost.least,
                    searched: cost.most > cost.least,
                });
            }
        }
        let rates = by_kind.into_iter().filter(|(_, done)| !done.is_empty()).map(|(kind, done)| {
            let site_steps: f64 = done.iter().map(|d| d.site_steps).sum();
            let seconds = busy_ms(&done) as f64 / 1000.0;
            let searches: Vec<&Done> = done.iter().filter(|d| d.searched && d.least > 0.0).collect();
            let mut rate = Rate::default_for(kind);
            if site_steps > 0.0 && seconds > 0.0 {
                (rate.seconds_per_site_step, rate.measured_on) = (seconds / site_steps, done.len());
            }
            if !searches.is_empty() {
                let ratio =
                    searches.iter().map(|d| d.site_steps).sum::<f64>() / searches.iter().map(|d| d.least).sum::<f64>();
                (rate.search_ratio, rate.searches_measured_on) = (ratio.max(1.0), searches.len());
            }
            (kind, rate)
        });
        Ok(Rates(rates.collect()))
    }

    /// The kind's rate: measured, or the default.
    pub fn get(&self, kind: Kind) -> Rate {
        self.0.get(&kind).cloned().unwrap_or_else(|| Rate::default_for(kind))
    }
}

/// Milliseconds the points' workers were busy: each worker's spans merged where they overlap.
fn busy_ms(done: &[Done]) -> i64 {
    let mut by_worker: HashMap<&str, Vec<(i64, i64)>> = HashMap::new();
    for d in done {
        by_worker.entry(&d.worker).or_default().push(d.span);
    }
    let mut busy = 0;
    for spans in by_worker.values_mut() {
        spans.sort_unstable();
        let mut current: Option<(i64, i64)> = None;
        for &(start, end) in spans.iter() {
            current = match current {
                Some((s, e)) if start <= e => Some((s, e.max(end))),
                Some((s, e)) => {
                    busy += e - s;
                    Some((start, end))
                }
                None => Some((start, end)),
            };
        }
        busy += current.map_or(0, |(s, e)| e - s);
    }
    busy
}

/// Site-steps of a set of points.
#[derive(Debug, Clone, Default, Serialize, PartialEq, utoipa::ToSchema)]
pub struct SiteSteps {
    /// Every search ends after its first run.
    pub least: f64,
    /// Every search runs to its budget.
    pub most: f64,
    /// What the estimate uses: per point the least times its kind's search ratio (within the two).
    pub expected: f64,
}

/// What running points will cost.
#[derive(Debug, Clone, Serialize, PartialEq, utoipa::ToSchema)]
pub struct Estimate {
    pub site_steps: SiteSteps,
    /// Core-hours of the expected site-steps at the measured (or default) rates.
    pub core_hours: f64,
    /// Wall time on the workers connected now: the core time shared among them, but no less
    /// than the longest point; `null` when no worker is connected.
    pub wall_seconds: Option<f64>,
    /// Workers that asked for points or sent a heartbeat within the last lease period.
    pub workers: i64,
    /// The rate of each kind of point the estimate counts.
    pub rates: Vec<Rate>,
}

/// The estimate for `points` (each with the fraction of it still to run) on `workers` workers,
/// with `running`: the points running now whose time left was measured, each with its kind and
/// seconds left. Those end after their seconds left, in parallel; a running lattice point holds
/// its worker's cores until then, a batched one-site point shares them with its batch.
pub fn estimate(points: &[(PointCost, f64)], running: &[(Kind, f64)], rates: &Rates, workers: i64) -> Estimate {
    let mut used: Vec<Rate> = Vec::new();
    let (mut steps, mut seconds, mut longest) = (SiteSteps::default(), 0.0, 0.0_f64);
    for (cost, left) in points {
        let rate = rates.get(cost.kind);
        steps.least += cost.least * left;
        steps.most += cost.most * left;
        steps.expected += cost.expected(&rate) * left;
        let point_seconds = cost.seconds(&rate) * left;
        (seconds, longest) = (seconds + point_seconds, longest.max(point_seconds));
        if !used.iter().any(|r| r.kind == cost.kind) {
            used.push(rate);
        }
    }
    for &(kind, left) in running {
        longest = longest.max(left);
        if kind != Kind::OneSite {
            seconds += left;
        }
    }
    let wall_seconds = (workers > 0).then(|| (seconds / workers as f64).max(longest));
    Estimate { site_steps: steps, core_hours: seconds / 3600.0, wall_seconds, workers, rates: used }
}

/// A running point's seconds left at its measured rate of progress, if it has one.
fn measured_left(progress: f64, rate: Option<f64>) -> Option<f64> {
    rate.filter(|r| *r > 0.0).map(|r| (1.0 - progress).max(0.0) / r)
}

/// The estimate for a sweep's queued and running points: a running point by its measured time
/// left, once its heartbeats measured one; the others by the cost model, for the part of them
/// their progress leaves.
pub async fn left_in_sweep(
    pool: &SqlitePool,
    sweep_id: i64,
    rates: &Rates,
    workers: i64,
) -> Result<Estimate, sqlx::Error> {
    let rows: Vec<(String, PointStatus, f64, Option<f64>)> = sqlx::query_as(
        "SELECT p.spec_json, p.status, p.progress, p.progress_rate FROM sweep_points sp
         JOIN points p ON p.id = sp.point_id WHERE sp.sweep_id = ? AND p.status IN (?, ?)",
    )
    .bind(sweep_id)
    .bind(PointStatus::Queued)
    .bind(PointStatus::Leased)
    .fetch_all(pool)
    .await?;
    let (mut points, mut running) = (Vec::new(), Vec::new());
    for (spec, status, progress, rate) in &rows {
        let Some((_, cost)) = PointCost::of_stored(spec) else { continue };
        match measured_left(*progress, *rate).filter(|_| *status == PointStatus::Leased) {
            Some(left) => running.push((cost.kind, left)),
            None => points.push((cost, (1.0 - progress).clamp(0.0, 1.0))),
        }
    }
    Ok(estimate(&points, &running, rates, workers))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn done(worker: &str, span: (i64, i64)) -> Done {
        Done { worker: worker.into(), span, site_steps: 1.0, least: 1.0, searched: false }
    }

    /// A batching worker's overlapping spans count once; two workers' spans add up.
    #[test]
    fn busy_time_merges_each_workers_overlapping_spans() {
        let points = [done("a", (0, 10)), done("a", (5, 20)), done("a", (30, 40)), done("b", (0, 10))];
        assert_eq!(busy_ms(&points), 20 + 10 + 10);
    }

    #[test]
    fn the_expected_site_steps_stay_within_the_least_and_the_most() {
        let cost = PointCost { kind: Kind::LatticeF64, least: 10.0, most: 80.0 };
        let mut rate = Rate::default_for(Kind::LatticeF64);
        assert_eq!(cost.expected(&rate), 10.0);
        rate.search_ratio = 3.0;
        assert_eq!(cost.expected(&rate), 30.0);
        rate.search_ratio = 20.0;
        assert_eq!(cost.expected(&rate), 80.0);
    }

    #[test]
    fn the_wall_time_is_the_core_time_shared_but_no_less_than_the_longest_point() {
        let rates = Rates::default();
        let per = Kind::LatticeF64.default_seconds_per_site_step();
        let cost = |n: f64| (PointCost { kind: Kind::LatticeF64, least: n / per, most: n / per }, 1.0);
        let e = estimate(&[cost(10.0), cost(2.0), cost(2.0)], &[], &rates, 2);
        assert!((e.core_hours * 3600.0 - 14.0).abs() < 1e-9, "{e:?}");
        assert!((e.wall_seconds.unwrap() - 10.0).abs() < 1e-9, "{e:?}");
        let e = estimate(&[cost(4.0), cost(4.0), cost(4.0)], &[], &rates, 2);
        assert!((e.wall_seconds.unwrap() - 6.0).abs() < 1e-9, "{e:?}");
        assert_eq!(estimate(&[cost(4.0)], &[], &rates, 0).wall_seconds, None);
    }

    /// A running point counts by its measured time left; a batched one-site lane holds no core
    /// of its own, so only the longest of them counts.
    #[test]
    fn running_points_count_by_their_measured_time_left() {
        let rates = Rates::default();
        let per = Kind::LatticeF64.default_seconds_per_site_step();
        let queued = (PointCost { kind: Kind::LatticeF64, least: 4.0 / per, most: 4.0 / per }, 1.0);
        let e = estimate(&[queued], &[(Kind::LatticeF64, 10.0)], &rates, 1);
        assert!((e.wall_seconds.unwrap() - 14.0).abs() < 1e-9, "{e:?}");
        let e = estimate(&[], &[(Kind::OneSite, 3.0), (Kind::OneSite, 2.0)], &rates, 1);
        assert!((e.wall_seconds.unwrap() - 3.0).abs() < 1e-9, "{e:?}");
        assert_eq!(measured_left(0.75, Some(0.05)), Some(5.0));
        assert_eq!((measured_left(0.5, None), measured_left(0.5, Some(0.0))), (None, None));
    }
}
