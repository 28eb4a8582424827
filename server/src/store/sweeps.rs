//! The sweeps table: a sweep stored, listed, summarised from its points, edited (tags, note,
//! archive) and cancelled. A sweep's status is not stored: it follows from its points and its
//! `cancelled_at` ([`summary`]).

use serde::Serialize;
use sqlx::{SqliteConnection, SqlitePool};

use crate::expand::PlannedPoint;
use crate::http::error::ApiError;
use crate::store::points::{self, Links};
use crate::store::rounds::{self, GoalState};
use crate::store::status::{PointStatus, SweepStatus};

/// How many of a sweep's points are in each status, and how far it has got.
#[derive(Debug, Clone, Default, Serialize, PartialEq, utoipa::ToSchema)]
pub struct Counts {
    pub total: i64,
    pub queued: i64,
    pub leased: i64,
    pub done: i64,
    pub failed: i64,
    pub cancelled: i64,
    /// Fraction of the sweep's work done, counting running and queued points by their progress.
    pub progress: f64,
}

impl Counts {
    /// No point of the sweep is waiting or running.
    pub fn finished(&self) -> bool {
        self.queued + self.leased == 0
    }
}

#[derive(Debug, Serialize, utoipa::ToSchema)]
pub struct Summary {
    pub id: i64,
    pub name: String,
    /// The scene every point of the sweep runs.
    pub scene: String,
    pub created_at: i64,
    pub cancelled_at: Option<i64>,
    /// `queued`, `running`, `done` (no point left to run) or `cancelled`.
    pub status: SweepStatus,
    pub counts: Counts,
    /// Points that were already done when the sweep was submitted (not rerun).
    pub reused: i64,
    /// Seconds until its points are done, on the workers connected now at this server's measured
    /// cost per site-step (`cost.rs`), counting running points by their progress; `null` unless
    /// running (with a worker connected).
    pub eta_seconds: Option<f64>,
    /// Its tags and note (`PATCH /api/sweeps/{id}`).
    pub tags: Vec<String>,
    pub note: String,
    /// When it was archived (left out of the list unless `?archived=` asks), if it is.
    pub archived_at: Option<i64>,
    /// A goal sweep's goal: where it stands and why it stopped (docs/ADAPTIVE.md); left out of
    /// other sweeps.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub goal: Option<GoalState>,
}

pub async fn counts(pool: &SqlitePool, sweep_id: i64) -> Result<Counts, sqlx::Error> {
    let rows: Vec<(PointStatus, i64, f64)> = sqlx::query_as(
        "SELECT p.status, COUNT(*), COALESCE(SUM(p.progress), 0) FROM sweep_points sp
         JOIN points p ON p.id = sp.point_id WHERE sp.sweep_id = ? GROUP BY p.status",
    )
    .bind(sweep_id)
    .fetch_all(pool)
    .await?;
    let mut c = Counts::default();
    let mut work = 0.0;
    for (status, n, progress) in rows {
        c.total += n;
        match status {
            // A queued point keeps the progress its last lease showed (a new lease resumes from
            // its snapshot, or starts afresh from 0).
            PointStatus::Queued => {
                c.queued = n;
                work += progress;
            }
            PointStatus::Leased => {
                c.leased = n;
                work += progress;
            }
            PointStatus::Done => c.done = n,
            PointStatus::Failed => c.failed = n,
            PointStatus::Cancelled => c.cancelled = n,
        }
    }
    work += (c.done + c.failed + c.cancelled) as f64;
    c.progress = if c.total > 0 { work / c.total as f64 } else { 1.0 };
    Ok(c)
}

pub async fn summary(pool: &SqlitePool, id: i64) -> Result<Summary, ApiError> {
    type Row = (String, String, i64, Option<i64>, i64, String, String, Option<i64>);
    let row: Option<Row> = sqlx::query_as(
        "SELECT name, COALESCE(json_extract(spec_json, '$.scene'), 'steady_state'), created_at, cancelled_at,
                (SELECT COUNT(*) FROM sweep_points WHERE sweep_id = s.id AND reused = 1), tags_json, note, archived_at
         FROM sweeps s WHERE id = ?",
    )
    .bind(id)
    .fetch_optional(pool)
    .await?;
    let (name, scene, created_at, cancelled_at, reused, tags, note, archived_at) =
        row.ok_or_else(|| ApiError::not_found("sweep", id))?;
    let tags = serde_json::from_str(&tags).map_err(anyhow::Error::from)?;
    let counts = counts(pool, id).await?;
    let goal = rounds::goal(pool, id).await?;
    // A goal sweep between rounds has no point waiting, but its planner has not stopped.
    let planning = goal.as_ref().is_some_and(|g| g.reason.is_none());
    let status = if cancelled_at.is_some() {
        SweepStatus::Cancelled
    } else if counts.finished() && !planning {
        SweepStatus::Done
    } else if counts.leased + counts.done + counts.failed > 0 {
        SweepStatus::Running
    } else {
        SweepStatus::Queued
    };
    Ok(Summary {
        id,
        name,
        scene,
        created_at,
        cancelled_at,
        status,
        counts,
        reused,
        eta_seconds: None,
        tags,
        note,
        archived_at,
        goal,
    })
}

/// Stores a new sweep; returns its id, numbered above every sweep deleted (`removed_ids`), so an
/// id is never given twice.
pub async fn insert(conn: &mut SqliteConnection, name: &str, spec_json: &str, now: i64) -> Result<i64, sqlx::Error> {
    let (sweep_id,): (i64,) = sqlx::query_as(
        "INSERT INTO sweeps (id, name, spec_json, created_at)
         VALUES (max(COALESCE((SELECT MAX(id) FROM sweeps), 0),
                     COALESCE((SELECT max_id FROM removed_ids WHERE tbl = 'sweeps'), 0)) + 1, ?, ?, ?)
         RETURNING id",
    )
    .bind(name)
    .bind(spec_json)
    .bind(now)
    .fetch_one(conn)
    .await?;
    Ok(sweep_id)
}

/// How a planned point joined a sweep.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Joined {
    /// Stored now, queued.
    New,
    /// Already done: not rerun.
    Reused,
    /// Already queued or running for another sweep: shared.
    Running,
    /// Failed or cancelled before: asked for again, it gets a fresh start.
    Requeued,
}

/// The point stored under `p`'s key, or stored now (queued, with `links`), and how it joined.
pub async fn join(
    conn: &mut SqliteConnection,
    p: &PlannedPoint,
    now: i64,
    links: Links,
) -> Result<(i64, Joined), sqlx::Error> {
    Ok(match points::by_key(&mut *conn, &p.key).await? {
        None => (points::insert(&mut *conn, p, now, links).await?, Joined::New),
        Some((id, PointStatus::Done)) => (id, Joined::Reused),
        Some((id, PointStatus::Queued | PointStatus::Leased)) => (id, Joined::Running),
        Some((id, PointStatus::Failed | PointStatus::Cancelled)) => {
            points::requeue(&mut *conn, id, now).await?;
            (id, Joined::Requeued)
        }
    })
}

/// Adds point `point_id` to the sweep at `position` (`reused`: it was done when asked for).
pub async fn add_point(
    conn: &mut SqliteConnection,
    sweep_id: i64,
    point_id: i64,
    position: usize,
    reused: bool,
) -> Result<(), sqlx::Error> {
    sqlx::query("INSERT INTO sweep_points (sweep_id, point_id, position, reused) VALUES (?, ?, ?, ?)")
        .bind(sweep_id)
        .bind(point_id)
        .bind(position as i64)
        .bind(reused)
        .execute(conn)
        .await?;
    Ok(())
}

/// The sweep's point `point_id` is not reused after all: it runs again for this sweep.
pub async fn not_reused(conn: &mut SqliteConnection, sweep_id: i64, point_id: i64) -> Result<(), sqlx::Error> {
    sqlx::query("UPDATE sweep_points SET reused = 0 WHERE sweep_id = ? AND point_id = ?")
        .bind(sweep_id)
        .bind(point_id)
        .execute(conn)
        .await?;
    Ok(())
}

/// Links a new point of a chain to the point before it, `before` (`done` if it is): that point
/// hands on its end state; done without one kept (it ran before a chain asked for it), it runs
/// again (same bits, and its end state), and the sweep counts it as not reused. Returns whether
/// it runs again.
pub async fn link_after(
    conn: &mut SqliteConnection,
    data_dir: &std::path::Path,
    sweep_id: i64,
    (before, done): (i64, bool),
    now: i64,
) -> Result<bool, sqlx::Error> {
    points::hand_on(&mut *conn, before, true).await?;
    if done && crate::store::files::end_state(data_dir, before).is_none() {
        points::rerun(&mut *conn, before, now).await?;
        not_reused(conn, sweep_id, before).await?;
        return Ok(true);
    }
    Ok(false)
}

/// The point at `position` in the sweep, and whether it is done.
pub async fn point_at(conn: &mut SqliteConnection, sweep_id: i64, position: usize) -> Result<(i64, bool), sqlx::Error> {
    let (id, status): (i64, PointStatus) = sqlx::query_as(
        "SELECT p.id, p.status FROM sweep_points sp JOIN points p ON p.id = sp.point_id
         WHERE sp.sweep_id = ? AND sp.position = ?",
    )
    .bind(sweep_id)
    .bind(position as i64)
    .fetch_one(conn)
    .await?;
    Ok((id, status == PointStatus::Done))
}

/// The ids of the sweeps the list shows, oldest first: `archived` `Some(false)` those not
/// archived, `Some(true)` archived ones only, `None` all; with `tag`, those tagged so.
pub async fn list(pool: &SqlitePool, archived: Option<bool>, tag: Option<&str>) -> Result<Vec<i64>, sqlx::Error> {
    let ids: Vec<(i64,)> = sqlx::query_as(
        "SELECT id FROM sweeps s
         WHERE (?1 IS NULL OR (archived_at IS NOT NULL) = ?1)
           AND (?2 IS NULL OR EXISTS (SELECT 1 FROM json_each(s.tags_json) WHERE value = ?2))
         ORDER BY id",
    )
    .bind(archived)
    .bind(tag)
    .fetch_all(pool)
    .await?;
    Ok(ids.into_iter().map(|(id,)| id).collect())
}

/// Marks the sweep cancelled (keeping the first time it was).
pub async fn mark_cancelled(conn: &mut SqliteConnection, sweep_id: i64, now: i64) -> Result<(), sqlx::Error> {
    sqlx::query("UPDATE sweeps SET cancelled_at = COALESCE(cancelled_at, ?) WHERE id = ?")
        .bind(now)
        .bind(sweep_id)
        .execute(conn)
        .await?;
    Ok(())
}

/// Sets what is `Some` of the sweep's tags (JSON), note and archiving (`true` archives at `now`
/// unless archived already, `false` brings it back).
pub async fn edit(
    pool: &SqlitePool,
    sweep_id: i64,
    tags_json: Option<String>,
    note: Option<String>,
    archived: Option<bool>,
    now: i64,
) -> Result<(), sqlx::Error> {
    sqlx::query(
        "UPDATE sweeps SET tags_json = COALESCE(?, tags_json), note = COALESCE(?, note),
             archived_at = CASE WHEN ? IS NULL THEN archived_at WHEN ? THEN COALESCE(archived_at, ?) END
         WHERE id = ?",
    )
    .bind(tags_json)
    .bind(note)
    .bind(archived)
    .bind(archived)
    .bind(now)
    .bind(sweep_id)
    .execute(pool)
    .await?;
    Ok(())
}

/// The sweep's spec as submitted (JSON).
pub async fn spec_json(pool: &SqlitePool, sweep_id: i64) -> Result<String, sqlx::Error> {
    let (spec,): (String,) =
        sqlx::query_as("SELECT spec_json FROM sweeps WHERE id = ?").bind(sweep_id).fetch_one(pool).await?;
    Ok(spec)
}

/// The sweeps that asked for point `point_id`, and when each was cancelled (if it was).
pub async fn of_point(pool: &SqlitePool, point_id: i64) -> Result<Vec<(i64, Option<i64>)>, sqlx::Error> {
    sqlx::query_as(
        "SELECT s.id, s.cancelled_at FROM sweep_points sp JOIN sweeps s ON s.id = sp.sweep_id WHERE sp.point_id = ?",
    )
    .bind(point_id)
    .fetch_all(pool)
    .await
}
