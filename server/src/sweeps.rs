//! Sweeps: submitted, expanded into points (reusing identical points already stored), listed,
//! summarised and cancelled.

use std::collections::HashMap;

use axum::body::Bytes;
use axum::extract::{Path, Query, State};
use axum::http::StatusCode;
use axum::Json;
use serde::Serialize;
use serde_json::{json, Value};
use sqlx::{SqliteConnection, SqlitePool};
use yieldsweep_core::SOLVER_VERSION;

use crate::cost::{self, PointCost, Rates};
use crate::db::now_ms;
use crate::error::ApiError;
use crate::events::Event;
use crate::expand::{expand, parse_body, PlannedPoint, SpecError};
use crate::routes::Routes;
use crate::status::{PointStatus, SweepStatus};
use crate::AppState;

pub fn routes() -> Routes {
    Routes::new()
        .post("/api/sweeps", create)
        .get("/api/sweeps", list)
        .get("/api/sweeps/{id}", show)
        .post("/api/sweeps/{id}/cancel", cancel)
        .get("/api/sweeps/{id}/points", points)
}

/// How many of a sweep's points are in each status, and how far it has got.
#[derive(Debug, Clone, Default, Serialize, PartialEq, utoipa::ToSchema)]
pub struct Counts {
    pub total: i64,
    pub queued: i64,
    pub leased: i64,
    pub done: i64,
    pub failed: i64,
    pub cancelled: i64,
    /// Fraction of the sweep's work done, counting running points by their progress.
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
            PointStatus::Queued => c.queued = n,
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
    let status = if cancelled_at.is_some() {
        SweepStatus::Cancelled
    } else if counts.finished() {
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
    })
}

/// What a new point is linked to: the point a chained one starts from, the point an extension
/// goes on from (and keeps its state to be extended again).
#[derive(Debug, Default, Clone, Copy)]
pub struct Links {
    pub after_point: Option<i64>,
    pub extends_point: Option<i64>,
}

/// Stores a new, queued point; returns its id.
pub async fn insert_point(
    conn: &mut SqliteConnection,
    p: &PlannedPoint,
    now: i64,
    links: Links,
) -> Result<i64, sqlx::Error> {
    let (id,): (i64,) = sqlx::query_as(
        "INSERT INTO points (id, key, spec_json, seed, solver_version, created_at, updated_at, after_point, extends_point,
                             keep_state)
         VALUES (max(COALESCE((SELECT MAX(id) FROM points), 0),
                     COALESCE((SELECT max_id FROM removed_ids WHERE tbl = 'points'), 0)) + 1,
                 ?, ?, ?, ?, ?, ?, ?, ?, ?) RETURNING id",
    )
    .bind(&p.key)
    .bind(&p.canonical)
    .bind(p.seed as i64)
    .bind(SOLVER_VERSION)
    .bind(now)
    .bind(now)
    .bind(links.after_point)
    .bind(links.extends_point)
    .bind(links.extends_point.is_some())
    .fetch_one(conn)
    .await?;
    Ok(id)
}

/// Parses `{id}` of a route, answering 404 for anything that is not an id.
pub fn parse_id(what: &'static str, raw: &str) -> Result<i64, ApiError> {
    raw.parse().map_err(|_| ApiError::not_found(what, raw))
}

/// `?dry_run=true`: the sweep's points as a submission would store them, written nowhere.
fn dry_run(query: &HashMap<String, String>) -> Result<bool, ApiError> {
    match query.get("dry_run").map(String::as_str) {
        None | Some("false") => Ok(false),
        Some("true") => Ok(true),
        Some(v) => Err(SpecError::query("dry_run", format!("must be true or false, got {v:?}"), "true, false").into()),
    }
}

/// What submitting `sweep` would do: each point's normalized spec, key, chain link and cost in
/// site-steps (at most, and if each search ends after its first run), and the status of the
/// point already stored under its key (`null` for a new one), with the totals; the points new
/// (and failed or cancelled ones run again), reused (done) and shared (queued or running for
/// another sweep); and the estimate of what the new ones cost ([`cost::estimate`]).
async fn plan_only(state: &AppState, sweep: &crate::expand::Sweep) -> Result<Value, ApiError> {
    let (mut most, mut least) = (0.0, 0.0);
    let (mut reused, mut shared) = (0, 0);
    let mut new = Vec::new();
    let mut points = Vec::with_capacity(sweep.points.len());
    for p in &sweep.points {
        let point = p.spec.validate().map_err(|e| anyhow::anyhow!("a planned point fails validation: {e}"))?;
        let (at_most, at_least) = (point.site_steps(), point.least_site_steps());
        (most, least) = (most + at_most, least + at_least);
        let stored: Option<(PointStatus,)> = sqlx::query_as("SELECT status FROM points WHERE key = ?")
            .bind(&p.key)
            .fetch_optional(&state.db.read)
            .await?;
        match stored {
            Some((PointStatus::Done,)) => reused += 1,
            Some((PointStatus::Queued | PointStatus::Leased,)) => shared += 1,
            None | Some((PointStatus::Failed | PointStatus::Cancelled,)) => new.push((PointCost::of(&point), 1.0)),
        }
        points.push(json!({
            "spec": p.spec, "key": p.key, "seed": p.seed, "after": p.after, "stored": stored.map(|(s,)| s),
            "site_steps": at_most, "site_steps_at_least": at_least,
        }));
    }
    let workers = state.live_workers.count(now_ms(), state.config.lease_ms());
    let estimate = cost::estimate(&new, &Rates::measure(&state.db.read).await?, workers);
    Ok(json!({
        "dry_run": true, "name": sweep.name, "total": sweep.points.len(), "duplicates_collapsed": sweep.duplicates,
        "keep_state": sweep.keep_state, "site_steps": most, "site_steps_at_least": least,
        "new": new.len(), "reused": reused, "shared": shared, "estimate": estimate, "points": points,
    }))
}

#[utoipa::path(post, path = "/api/sweeps", tag = "sweeps",
    params(("dry_run" = Option<bool>, Query, description = "`true`: plan the sweep and write nothing")),
    request_body(content = Object, description = "A sweep spec (README, \"Sweep specs\")"),
    responses(
        (status = 201,
         description = "Stored: the sweep's id and url, its points new, reused, running and requeued", body = Object),
        (status = 200,
         description = "A dry run: each point's spec, key, chain link, cost and stored status, the totals, the \
                        points new, reused and shared, and the estimate of the new ones (`estimate`: site-steps, \
                        core-hours, wall time on the workers connected now, the rates it used)",
         body = Object)))]
async fn create(
    State(state): State<AppState>,
    Query(query): Query<HashMap<String, String>>,
    body: Bytes,
) -> Result<(StatusCode, Json<Value>), ApiError> {
    let spec = parse_body(&body)?;
    let sweep = expand(&spec, state.config.max_points)?;
    if dry_run(&query)? {
        return Ok((StatusCode::OK, Json(plan_only(&state, &sweep).await?)));
    }
    let now = now_ms();
    let mut tx = state.db.write.begin().await?;
    let (sweep_id,): (i64,) =
        // Numbered above every sweep deleted (`removed_ids`), so an id is never given twice.
        sqlx::query_as(
            "INSERT INTO sweeps (id, name, spec_json, created_at)
             VALUES (max(COALESCE((SELECT MAX(id) FROM sweeps), 0),
                         COALESCE((SELECT max_id FROM removed_ids WHERE tbl = 'sweeps'), 0)) + 1, ?, ?, ?)
             RETURNING id",
        )
            .bind(&sweep.name)
            .bind(spec.to_string())
            .bind(now)
            .fetch_one(&mut *tx)
            .await?;
    let (mut new, mut reused, mut running, mut requeued) = (0, 0, 0, 0);
    // Per point of the sweep: its id, and whether it was done.
    let mut stored: Vec<(i64, bool)> = Vec::with_capacity(sweep.points.len());
    for (position, p) in sweep.points.iter().enumerate() {
        let existing: Option<(i64, PointStatus)> =
            sqlx::query_as("SELECT id, status FROM points WHERE key = ?").bind(&p.key).fetch_optional(&mut *tx).await?;
        let (point_id, was_done) = match existing {
            None => {
                let links = Links { after_point: p.after.map(|a| stored[a].0), ..Links::default() };
                let id = insert_point(&mut tx, p, now, links).await?;
                new += 1;
                (id, false)
            }
            Some((id, status)) => match status {
                PointStatus::Done => {
                    reused += 1;
                    (id, true)
                }
                PointStatus::Queued | PointStatus::Leased => {
                    running += 1;
                    (id, false)
                }
                PointStatus::Failed | PointStatus::Cancelled => {
                    // Failed or cancelled before: asked for again, it gets a fresh start.
                    sqlx::query(
                        "UPDATE points SET status = ?, attempts = 0, last_error = NULL, progress = 0,
                         finished_at = NULL, updated_at = ? WHERE id = ?",
                    )
                    .bind(PointStatus::Queued)
                    .bind(now)
                    .bind(id)
                    .execute(&mut *tx)
                    .await?;
                    requeued += 1;
                    (id, false)
                }
            },
        };
        if sweep.keep_state && !was_done {
            sqlx::query("UPDATE points SET keep_state = 1 WHERE id = ?").bind(point_id).execute(&mut *tx).await?;
        }
        if let (Some(a), false) = (p.after, was_done) {
            // The point before in the chain hands on its end state; done without one kept (it
            // was run before this chain asked), it runs again: same bits, and its end state.
            let (before, before_done) = stored[a];
            sqlx::query("UPDATE points SET hand_on = 1 WHERE id = ?").bind(before).execute(&mut *tx).await?;
            if before_done && crate::states::end_state(&state.config.data_dir, before).is_none() {
                sqlx::query(
                    "UPDATE points SET status = ?, progress = 0, finished_at = NULL, updated_at = ? WHERE id = ?",
                )
                .bind(PointStatus::Queued)
                .bind(now)
                .bind(before)
                .execute(&mut *tx)
                .await?;
                sqlx::query("UPDATE sweep_points SET reused = 0 WHERE sweep_id = ? AND point_id = ?")
                    .bind(sweep_id)
                    .bind(before)
                    .execute(&mut *tx)
                    .await?;
                stored[a].1 = false;
                (reused, requeued) = (reused - 1, requeued + 1);
            }
        }
        stored.push((point_id, was_done));
        sqlx::query("INSERT INTO sweep_points (sweep_id, point_id, position, reused) VALUES (?, ?, ?, ?)")
            .bind(sweep_id)
            .bind(point_id)
            .bind(position as i64)
            .bind(was_done)
            .execute(&mut *tx)
            .await?;
    }
    tx.commit().await?;
    tracing::info!(sweep_id, points = sweep.points.len(), new, reused, "sweep submitted");
    if new + running + requeued == 0 {
        state.events.send(Event::Sweep { sweep_id, status: SweepStatus::Done });
    }
    let body = json!({
        "id": sweep_id,
        "name": sweep.name,
        "points": sweep.points.len(),
        "new": new,
        "reused": reused,
        "already_running": running,
        "requeued": requeued,
        "duplicates_collapsed": sweep.duplicates,
        "url": format!("/api/sweeps/{sweep_id}"),
    });
    Ok((StatusCode::CREATED, Json(body)))
}

/// Which sweeps the list shows: `?archived=` `false` (the default: those not archived), `true`
/// (archived ones too), `only` (archived ones only); `?tag=NAME` those tagged `NAME` (other
/// parameters never get here: `query::guard`).
fn list_filter(query: &HashMap<String, String>) -> Result<(Option<bool>, Option<String>), ApiError> {
    let bad = |field: &str, reason: String, allowed: &str| ApiError::from(SpecError::malformed(field, reason, allowed));
    let archived = match query.get("archived").map(String::as_str) {
        None | Some("false") => Some(false),
        Some("true") => None,
        Some("only") => Some(true),
        Some(v) => return Err(bad("archived", format!("must be false, true or only, got {v:?}"), "false, true, only")),
    };
    let tag = query.get("tag").cloned();
    if let Some(t) = &tag {
        crate::lifecycle::check_tag("tag", t).map_err(|e| ApiError::from(SpecError { malformed: true, ..e }))?;
    }
    Ok((archived, tag))
}

#[utoipa::path(get, path = "/api/sweeps", tag = "sweeps",
    params(
        ("archived" = Option<String>, Query,
         description = "`false` (default): sweeps not archived; `true`: archived ones too; `only`: archived ones only"),
        ("tag" = Option<String>, Query, description = "Only the sweeps with this tag")),
    responses((status = 200, description = "The sweeps, oldest first", body = Vec<Summary>)))]
async fn list(
    State(state): State<AppState>,
    Query(query): Query<HashMap<String, String>>,
) -> Result<Json<Vec<Summary>>, ApiError> {
    let (archived, tag) = list_filter(&query)?;
    let ids: Vec<(i64,)> = sqlx::query_as(
        "SELECT id FROM sweeps s
         WHERE (?1 IS NULL OR (archived_at IS NOT NULL) = ?1)
           AND (?2 IS NULL OR EXISTS (SELECT 1 FROM json_each(s.tags_json) WHERE value = ?2))
         ORDER BY id",
    )
    .bind(archived)
    .bind(tag)
    .fetch_all(&state.db.read)
    .await?;
    let mut out = Vec::with_capacity(ids.len());
    for (id,) in ids {
        out.push(summary(&state.db.read, id).await?);
    }
    Ok(Json(with_etas(&state, out).await?))
}

#[utoipa::path(get, path = "/api/sweeps/{id}", tag = "sweeps",
    params(("id" = i64, Path, description = "The sweep's id")),
    responses((status = 200, description = "The sweep", body = Summary)))]
async fn show(State(state): State<AppState>, Path(id): Path<String>) -> Result<Json<Summary>, ApiError> {
    let summary = summary(&state.db.read, parse_id("sweep", &id)?).await?;
    Ok(Json(with_etas(&state, vec![summary]).await?.remove(0)))
}

/// The summaries with their ETAs, for the running sweeps while a worker is connected; the cost
/// rates are measured once for them all.
async fn with_etas(state: &AppState, mut summaries: Vec<Summary>) -> Result<Vec<Summary>, ApiError> {
    let workers = state.live_workers.count(now_ms(), state.config.lease_ms());
    if workers == 0 || !summaries.iter().any(|s| s.status == SweepStatus::Running) {
        return Ok(summaries);
    }
    let rates = Rates::measure(&state.db.read).await?;
    for summary in summaries.iter_mut().filter(|s| s.status == SweepStatus::Running) {
        summary.eta_seconds = cost::left_in_sweep(&state.db.read, summary.id, &rates, workers).await?.wall_seconds;
    }
    Ok(summaries)
}

/// Marks the sweep cancelled and cancels its waiting and running points, except those another
/// live sweep also asked for. Running points stop at their worker's next heartbeat.
#[utoipa::path(post, path = "/api/sweeps/{id}/cancel", tag = "sweeps",
    params(("id" = i64, Path, description = "The sweep's id")),
    responses((status = 200, description = "The sweep, cancelled", body = Summary)))]
async fn cancel(State(state): State<AppState>, Path(id): Path<String>) -> Result<Json<Summary>, ApiError> {
    let id = parse_id("sweep", &id)?;
    summary(&state.db.read, id).await?;
    let now = now_ms();
    let mut tx = state.db.write.begin().await?;
    sqlx::query("UPDATE sweeps SET cancelled_at = COALESCE(cancelled_at, ?) WHERE id = ?")
        .bind(now)
        .bind(id)
        .execute(&mut *tx)
        .await?;
    let cancelled: Vec<(i64, i64)> = sqlx::query_as(
        "UPDATE points SET status = ?1, lease_id = NULL, lease_expires_at = NULL, finished_at = ?2, updated_at = ?2
         WHERE status IN (?3, ?4)
           AND id IN (SELECT point_id FROM sweep_points WHERE sweep_id = ?5)
           AND NOT EXISTS (SELECT 1 FROM sweep_points sp JOIN sweeps s ON s.id = sp.sweep_id
                           WHERE sp.point_id = points.id AND s.id != ?5 AND s.cancelled_at IS NULL)
         RETURNING id, attempts",
    )
    .bind(PointStatus::Cancelled)
    .bind(now)
    .bind(PointStatus::Queued)
    .bind(PointStatus::Leased)
    .bind(id)
    .fetch_all(&mut *tx)
    .await?;
    tx.commit().await?;
    let cancelled_count = cancelled.len();
    for (point_id, attempts) in cancelled {
        state.events.send(Event::Point { point_id, status: PointStatus::Cancelled, progress: 0.0, attempts });
    }
    tracing::info!(sweep_id = id, points_cancelled = cancelled_count, "sweep cancelled");
    state.events.send(Event::Sweep { sweep_id: id, status: SweepStatus::Cancelled });
    Ok(Json(summary(&state.db.read, id).await?))
}

#[derive(Debug, sqlx::FromRow)]
struct PointListRow {
    id: i64,
    status: PointStatus,
    attempts: i64,
    progress: f64,
    worker: Option<String>,
    spec_json: String,
    last_error: Option<String>,
    reused: bool,
}

#[utoipa::path(get, path = "/api/sweeps/{id}/points", tag = "sweeps",
    params(("id" = i64, Path, description = "The sweep's id")),
    responses(
        (status = 200,
         description = "The sweep's points: id, status, attempts, progress, worker, spec, last error",
         body = Vec<Object>)))]
async fn points(State(state): State<AppState>, Path(id): Path<String>) -> Result<Json<Vec<Value>>, ApiError> {
    let id = parse_id("sweep", &id)?;
    summary(&state.db.read, id).await?;
    let rows: Vec<PointListRow> = sqlx::query_as(
        "SELECT p.id, p.status, p.attempts, p.progress, p.worker, p.spec_json, p.last_error, sp.reused
         FROM sweep_points sp JOIN points p ON p.id = sp.point_id WHERE sp.sweep_id = ? ORDER BY sp.position",
    )
    .bind(id)
    .fetch_all(&state.db.read)
    .await?;
    let out = rows
        .into_iter()
        .map(|r| {
            json!({
                "id": r.id, "status": r.status, "attempts": r.attempts, "progress": r.progress, "worker": r.worker,
                "spec": serde_json::from_str::<Value>(&r.spec_json).unwrap_or(Value::Null),
                "last_error": r.last_error, "reused": r.reused, "url": format!("/api/points/{}", r.id),
            })
        })
        .collect();
    Ok(Json(out))
}
