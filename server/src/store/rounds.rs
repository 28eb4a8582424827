//! Goal sweeps' rounds (migration 0010): where each goal stands, the rounds its planner chose,
//! and each point's round and why. A round is written whole, with its points, in the caller's
//! transaction ([`insert_round`]); its key `(sweep_id, number)` makes a second planning of the
//! same round fail rather than queue its points twice. Each group's standing over time (migration
//! 0012, [`record_history`]) is written in the transaction that records the standing.

use serde::Serialize;
use sqlx::{SqliteConnection, SqlitePool};

use crate::science::planner::{Standing, Stop};
use crate::store::status::PointStatus;

/// Where a goal sweep stands, as its JSON shows it (`goal` in the sweep's summary).
#[derive(Debug, Clone, Serialize, PartialEq, utoipa::ToSchema)]
pub struct GoalState {
    /// The goal as written, `{"herschel_bulkley.sigma_c": "0.5%"}`.
    #[schema(value_type = Object)]
    pub goal: serde_json::Value,
    /// The goal's stated error is within the goal (in every alpha group).
    pub met: bool,
    /// At the last fit, of the group farthest from its goal: the goal's value, stated error and
    /// the error it must reach (`null` until there is a fit).
    pub value: Option<f64>,
    pub error: Option<f64>,
    pub bound: Option<f64>,
    /// Rounds planned so far.
    pub rounds: i64,
    /// Core-hours its done points took, at the cost rates this server measured.
    pub core_hours: f64,
    /// The budget, core-hours.
    pub budget_core_hours: f64,
    /// Why it stopped: `met`, `budget` or `no_candidate`; `null` while the planner runs.
    pub reason: Option<Stop>,
}

/// A goal sweep starts: its row, before its first round.
pub async fn start(conn: &mut SqliteConnection, sweep_id: i64, now: i64) -> Result<(), sqlx::Error> {
    sqlx::query("INSERT INTO goal_sweeps (sweep_id, updated_at) VALUES (?, ?)")
        .bind(sweep_id)
        .bind(now)
        .execute(conn)
        .await?;
    Ok(())
}

/// Round `number` of the sweep, with its points (already in the sweep) and why each was chosen.
/// Fails on a round planned before (the key), so the caller's transaction writes nothing twice.
pub async fn insert_round(
    conn: &mut SqliteConnection,
    sweep_id: i64,
    number: i64,
    points: &[(i64, String)],
    predicted_core_hours: f64,
    now: i64,
) -> Result<(), sqlx::Error> {
    sqlx::query(
        "INSERT INTO rounds (sweep_id, number, planned, predicted_core_hours, planned_at) VALUES (?, ?, ?, ?, ?)",
    )
    .bind(sweep_id)
    .bind(number)
    .bind(points.len() as i64)
    .bind(predicted_core_hours)
    .bind(now)
    .execute(&mut *conn)
    .await?;
    for (point_id, why) in points {
        sqlx::query("INSERT INTO round_points (sweep_id, point_id, number, why) VALUES (?, ?, ?, ?)")
            .bind(sweep_id)
            .bind(point_id)
            .bind(number)
            .bind(why)
            .execute(&mut *conn)
            .await?;
    }
    Ok(())
}

/// The number of the sweep's last round (0 before its first).
pub async fn last(conn: &mut SqliteConnection, sweep_id: i64) -> Result<i64, sqlx::Error> {
    let (n,): (i64,) = sqlx::query_as("SELECT COALESCE(MAX(number), 0) FROM rounds WHERE sweep_id = ?")
        .bind(sweep_id)
        .fetch_one(conn)
        .await?;
    Ok(n)
}

/// The goal sweeps whose planner runs: not stopped, not cancelled.
pub async fn running(pool: &SqlitePool) -> Result<Vec<i64>, sqlx::Error> {
    let ids: Vec<(i64,)> = sqlx::query_as(
        "SELECT g.sweep_id FROM goal_sweeps g JOIN sweeps s ON s.id = g.sweep_id
         WHERE g.reason IS NULL AND s.cancelled_at IS NULL ORDER BY g.sweep_id",
    )
    .fetch_all(pool)
    .await?;
    Ok(ids.into_iter().map(|(id,)| id).collect())
}

/// Whether the sweep is a goal sweep whose planner has not stopped.
pub async fn planning(pool: &SqlitePool, sweep_id: i64) -> Result<bool, sqlx::Error> {
    let (n,): (i64,) = sqlx::query_as("SELECT COUNT(*) FROM goal_sweeps WHERE sweep_id = ? AND reason IS NULL")
        .bind(sweep_id)
        .fetch_one(pool)
        .await?;
    Ok(n > 0)
}

/// The goal's standing at the last fit, and what its done points cost.
pub async fn record(
    conn: &mut SqliteConnection,
    sweep_id: i64,
    standing: (Option<f64>, Option<f64>, Option<f64>),
    core_hours: f64,
    now: i64,
) -> Result<(), sqlx::Error> {
    sqlx::query(
        "UPDATE goal_sweeps SET value = ?, error = ?, bound = ?, core_hours = ?, updated_at = ? WHERE sweep_id = ?",
    )
    .bind(standing.0)
    .bind(standing.1)
    .bind(standing.2)
    .bind(core_hours)
    .bind(now)
    .bind(sweep_id)
    .execute(conn)
    .await?;
    Ok(())
}

/// The sweep's rounds whose points have all ended are landed.
pub async fn land(conn: &mut SqliteConnection, sweep_id: i64) -> Result<(), sqlx::Error> {
    sqlx::query(
        "UPDATE rounds SET state = 'landed' WHERE sweep_id = ?1 AND state = 'running'
           AND NOT EXISTS (SELECT 1 FROM round_points rp JOIN points p ON p.id = rp.point_id
                           WHERE rp.sweep_id = ?1 AND rp.number = rounds.number AND p.status IN (?2, ?3))",
    )
    .bind(sweep_id)
    .bind(PointStatus::Queued)
    .bind(PointStatus::Leased)
    .execute(conn)
    .await?;
    Ok(())
}

/// The goal stops (once): the reason on its row and on its last round.
pub async fn stop(conn: &mut SqliteConnection, sweep_id: i64, reason: Stop, now: i64) -> Result<bool, sqlx::Error> {
    let changed =
        sqlx::query("UPDATE goal_sweeps SET reason = ?, updated_at = ? WHERE sweep_id = ? AND reason IS NULL")
            .bind(reason.name())
            .bind(now)
            .bind(sweep_id)
            .execute(&mut *conn)
            .await?
            .rows_affected();
    sqlx::query(
        "UPDATE rounds SET reason = ? WHERE sweep_id = ? AND number = (SELECT MAX(number) FROM rounds WHERE sweep_id = ?)",
    )
    .bind(reason.name())
    .bind(sweep_id)
    .bind(sweep_id)
    .execute(&mut *conn)
    .await?;
    Ok(changed == 1)
}

/// Whether point `?1` is of a goal sweep that runs as chains and has not stopped: a later round
/// may start a point from its end state, which is therefore kept.
const KEPT_FOR_A_ROUND: &str = "EXISTS (SELECT 1 FROM sweep_points k JOIN goal_sweeps g ON g.sweep_id = k.sweep_id
       JOIN sweeps s ON s.id = k.sweep_id
       WHERE k.point_id = ?1 AND g.reason IS NULL AND s.cancelled_at IS NULL
         AND json_extract(s.spec_json, '$.continue_along') IS NOT NULL)";

/// Whether the point's end state is kept for a later round of a chained goal sweep
/// ([`KEPT_FOR_A_ROUND`]), though no successor waits for it now.
pub async fn keeps_end_state(conn: &mut SqliteConnection, point_id: i64) -> Result<bool, sqlx::Error> {
    let (kept,): (bool,) = sqlx::query_as(&format!("SELECT {KEPT_FOR_A_ROUND}")).bind(point_id).fetch_one(conn).await?;
    Ok(kept)
}

/// A chained goal sweep stopped, or a sweep was cancelled: its points hand on their end states
/// no longer, except to a successor that still waits or for another running chained goal sweep.
/// Returns the points whose end state can go.
pub async fn release_end_states(conn: &mut SqliteConnection, sweep_id: i64) -> Result<Vec<i64>, sqlx::Error> {
    let kept = KEPT_FOR_A_ROUND.replace("?1", "points.id");
    let released: Vec<(i64,)> = sqlx::query_as(&format!(
        "UPDATE points SET hand_on = 0 WHERE hand_on = 1
           AND id IN (SELECT point_id FROM sweep_points WHERE sweep_id = ?1)
           AND NOT EXISTS (SELECT 1 FROM points q WHERE q.after_point = points.id AND q.status IN (?2, ?3))
           AND NOT {kept}
         RETURNING id"
    ))
    .bind(sweep_id)
    .bind(PointStatus::Queued)
    .bind(PointStatus::Leased)
    .fetch_all(conn)
    .await?;
    Ok(released.into_iter().map(|(id,)| id).collect())
}

/// What changes when a goal sweep's points land or start: how many of them have ended and the
/// latest change among those, how many wait, and how many there are. The advance loop passes
/// over a sweep again only when this (or the live workers) changed.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Activity {
    pub ended: i64,
    pub last_ended_at: i64,
    pub queued: i64,
    pub points: i64,
}

/// The sweep's [`Activity`].
pub async fn activity(pool: &SqlitePool, sweep_id: i64) -> Result<Activity, sqlx::Error> {
    let (ended, last_ended_at, queued, points): (i64, i64, i64, i64) = sqlx::query_as(
        "SELECT COALESCE(SUM(p.status NOT IN (?1, ?2)), 0),
                COALESCE(MAX(CASE WHEN p.status NOT IN (?1, ?2) THEN p.updated_at END), 0),
                COALESCE(SUM(p.status = ?1), 0), COUNT(*)
         FROM sweep_points sp JOIN points p ON p.id = sp.point_id WHERE sp.sweep_id = ?3",
    )
    .bind(PointStatus::Queued)
    .bind(PointStatus::Leased)
    .bind(sweep_id)
    .fetch_one(pool)
    .await?;
    Ok(Activity { ended, last_ended_at, queued, points })
}

/// Whether the planner may plan the sweep's next round before its last has landed: only the
/// last round still has points waiting or running, and at least one of its points has ended
/// (so the next round learns from something). A second round ahead is never planned.
pub async fn may_plan_ahead(pool: &SqlitePool, sweep_id: i64) -> Result<bool, sqlx::Error> {
    let (unlanded, last, last_ended): (i64, i64, i64) = sqlx::query_as(
        "SELECT (SELECT COUNT(DISTINCT rp.number) FROM round_points rp JOIN points p ON p.id = rp.point_id
                 WHERE rp.sweep_id = ?1 AND p.status IN (?2, ?3)),
                (SELECT COALESCE(MAX(number), 0) FROM rounds WHERE sweep_id = ?1),
                (SELECT COUNT(*) FROM round_points rp JOIN points p ON p.id = rp.point_id
                 WHERE rp.sweep_id = ?1 AND p.status NOT IN (?2, ?3)
                   AND rp.number = (SELECT MAX(number) FROM rounds WHERE sweep_id = ?1))",
    )
    .bind(sweep_id)
    .bind(PointStatus::Queued)
    .bind(PointStatus::Leased)
    .fetch_one(pool)
    .await?;
    if unlanded != 1 || last_ended == 0 {
        return Ok(false);
    }
    // The round in flight is the last one.
    let (in_last,): (i64,) = sqlx::query_as(
        "SELECT COUNT(*) FROM round_points rp JOIN points p ON p.id = rp.point_id
         WHERE rp.sweep_id = ? AND rp.number = ? AND p.status IN (?, ?)",
    )
    .bind(sweep_id)
    .bind(last)
    .bind(PointStatus::Queued)
    .bind(PointStatus::Leased)
    .fetch_one(pool)
    .await?;
    Ok(in_last > 0)
}

/// The goal of a sweep, if it has one (`goal` and `budget` are read from its spec).
pub async fn goal(pool: &SqlitePool, sweep_id: i64) -> Result<Option<GoalState>, sqlx::Error> {
    type Row = (Option<String>, Option<f64>, Option<f64>, Option<f64>, f64, i64, String);
    let row: Option<Row> = sqlx::query_as(
        "SELECT g.reason, g.value, g.error, g.bound, g.core_hours,
                (SELECT COUNT(*) FROM rounds r WHERE r.sweep_id = g.sweep_id), s.spec_json
         FROM goal_sweeps g JOIN sweeps s ON s.id = g.sweep_id WHERE g.sweep_id = ?",
    )
    .bind(sweep_id)
    .fetch_optional(pool)
    .await?;
    Ok(row.map(|(reason, value, error, bound, core_hours, rounds, spec)| {
        let spec: serde_json::Value = serde_json::from_str(&spec).unwrap_or_default();
        let reason = reason.as_deref().and_then(Stop::from_name);
        GoalState {
            goal: spec["goal"].clone(),
            met: reason == Some(Stop::Met),
            value,
            error,
            bound,
            rounds,
            core_hours,
            budget_core_hours: spec["budget"]["core_hours"].as_f64().unwrap_or_default(),
            reason,
        }
    }))
}

/// Where one group's goal stood at one moment: a row of [`history`].
#[derive(Debug, Clone, Serialize, PartialEq, sqlx::FromRow, utoipa::ToSchema)]
pub struct HistoryRow {
    /// The group, by its place in the goal's groups (the alpha axis's values, in order).
    pub group: i64,
    /// The last round planned then.
    pub round: i64,
    /// The sweep's points done then: the first that many of [`done_in_order`].
    pub done_points: i64,
    /// Core-hours those points took, at the cost rates measured now (priced by the reader, so
    /// every row of a history is priced alike; 0 as the store reads it).
    #[sqlx(skip)]
    pub core_hours: f64,
    /// The group's goal value, stated error and the error it must reach (`null` before a fit).
    pub value: Option<f64>,
    pub error: Option<f64>,
    pub bound: Option<f64>,
    /// When (Unix milliseconds).
    pub at: i64,
}

/// A round as planned, and how it ended.
#[derive(Debug, Clone, Serialize, PartialEq, sqlx::FromRow, utoipa::ToSchema)]
pub struct RoundRow {
    pub number: i64,
    /// Points it planned.
    pub planned: i64,
    /// Core-hours the planner expected its points to cost.
    pub predicted_core_hours: f64,
    /// `running` (some of its points wait or run) or `landed`.
    pub state: String,
    /// Why the goal stopped after it (the last round only).
    #[schema(value_type = Option<Stop>)]
    pub reason: Option<String>,
    /// When it was planned (Unix milliseconds).
    pub planned_at: i64,
}

/// Adds to the sweep's history, per group, where its goal stands now, the sweep's done points and
/// the last round planned, when any of them changed since the group's last row; in the caller's
/// transaction, the one recording the standing.
pub async fn record_history(
    conn: &mut SqliteConnection,
    sweep_id: i64,
    standings: &[Standing],
    now: i64,
) -> Result<(), sqlx::Error> {
    let round = last(&mut *conn, sweep_id).await?.max(1);
    let (done,): (i64,) = sqlx::query_as(
        "SELECT COUNT(*) FROM sweep_points sp JOIN points p ON p.id = sp.point_id WHERE sp.sweep_id = ? AND p.status = ?",
    )
    .bind(sweep_id)
    .bind(PointStatus::Done)
    .fetch_one(&mut *conn)
    .await?;
    for (group, s) in standings.iter().enumerate() {
        let group = group as i64;
        type Last = (i64, i64, Option<f64>, Option<f64>, Option<f64>);
        let previous: Option<Last> = sqlx::query_as(
            "SELECT round, done_points, value, error, bound FROM goal_history WHERE sweep_id = ? AND grp = ?
             ORDER BY id DESC LIMIT 1",
        )
        .bind(sweep_id)
        .bind(group)
        .fetch_optional(&mut *conn)
        .await?;
        if previous == Some((round, done, s.value, s.error, s.bound)) {
            continue;
        }
        sqlx::query(
            "INSERT INTO goal_history (sweep_id, grp, round, done_points, value, error, bound, at)
             VALUES (?, ?, ?, ?, ?, ?, ?, ?)",
        )
        .bind(sweep_id)
        .bind(group)
        .bind(round)
        .bind(done)
        .bind(s.value)
        .bind(s.error)
        .bind(s.bound)
        .bind(now)
        .execute(&mut *conn)
        .await?;
    }
    Ok(())
}

/// The sweep's history, oldest first.
pub async fn history(pool: &SqlitePool, sweep_id: i64) -> Result<Vec<HistoryRow>, sqlx::Error> {
    sqlx::query_as(
        "SELECT grp AS \"group\", round, done_points, value, error, bound, at FROM goal_history
         WHERE sweep_id = ? ORDER BY id",
    )
    .bind(sweep_id)
    .fetch_all(pool)
    .await
}

/// The sweep's done points in the order they finished, as `(spec_json, result_json)`: what the
/// history's `done_points` count.
pub async fn done_in_order(pool: &SqlitePool, sweep_id: i64) -> Result<Vec<(String, Option<String>)>, sqlx::Error> {
    sqlx::query_as(
        "SELECT p.spec_json, p.result_json FROM sweep_points sp JOIN points p ON p.id = sp.point_id
         WHERE sp.sweep_id = ? AND p.status = ? ORDER BY p.finished_at, p.id",
    )
    .bind(sweep_id)
    .bind(PointStatus::Done)
    .fetch_all(pool)
    .await
}

/// The sweep's rounds, in order.
pub async fn rounds_of(pool: &SqlitePool, sweep_id: i64) -> Result<Vec<RoundRow>, sqlx::Error> {
    sqlx::query_as(
        "SELECT number, planned, predicted_core_hours, state, reason, planned_at FROM rounds
         WHERE sweep_id = ? ORDER BY number",
    )
    .bind(sweep_id)
    .fetch_all(pool)
    .await
}
