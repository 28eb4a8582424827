//! The worker protocol: lease a point (or, for a worker that batches one-site points, up to
//! `max_points` of them, each under its own lease), heartbeat with progress and partial series, then report
//! a result or a failure, or release the point. Every report carries the lease id and is refused
//! (409 for a lease that is not the point's current one, 410 for the current one once expired)
//! without changing anything. Expired leases go back to the queue with `attempts + 1`, and fail
//! for good after `max_attempts`.
//!
//! All of it runs on the single writer connection, so a read-then-write (who gets the next
//! queued point?) is never interleaved with another. Each step is logged with `point_id`,
//! `lease_id`, `worker` and (but for heartbeats, which log at debug level) `sweep_id`, the
//! first sweep that asked for the point.

use std::time::Duration;

use axum::extract::{Path, State};
use axum::http::StatusCode;
use axum::response::{IntoResponse, Response};
use axum::Json;
use serde_json::json;
use sqlx::{Sqlite, SqliteConnection, SqlitePool, Transaction};
use yieldsweep_core::spec::PointSpec;
use yieldsweep_protocol::{
    Extends, FailureReport, Heartbeat, HeartbeatReply, KeptSnapshot, Lease, LeaseReply, LeaseRequest, Leases, Release,
    ResultReport, StartState, StatusReply, MAX_BATCH,
};

use crate::db::now_ms;
use crate::error::ApiError;
use crate::events::Event;
use crate::expand::{canonical_json, SpecError};
use crate::routes::Routes;
use crate::status::{PointStatus, SweepStatus};
use crate::sweeps::{counts, parse_id};
use crate::AppState;
use crate::{snapshots, states};

pub fn routes() -> Routes {
    Routes::new()
        .post("/api/worker/lease", lease)
        .post("/api/worker/points/{id}/heartbeat", heartbeat)
        .post("/api/worker/points/{id}/result", result)
        .post("/api/worker/points/{id}/failure", failure)
        .post("/api/worker/points/{id}/release", release)
}

/// Workers that asked for points lately, so that a batching worker takes only its share of the
/// queue and leaves the rest to the others. In memory: after a restart, shares start from the
/// workers that ask again.
#[derive(Debug, Default)]
pub struct LiveWorkers(std::sync::Mutex<std::collections::HashMap<String, i64>>);

impl LiveWorkers {
    /// Notes `worker` at `now` and counts the workers seen within `window` ms (it included).
    fn seen(&self, worker: &str, now: i64, window: i64) -> i64 {
        let mut seen = self.0.lock().expect("lock");
        seen.insert(worker.to_string(), now);
        seen.retain(|_, at| now - *at <= window);
        seen.len() as i64
    }

    /// The workers seen within `window` ms of `now`, noting none.
    pub fn count(&self, now: i64, window: i64) -> i64 {
        self.0.lock().expect("lock").values().filter(|at| now - **at <= window).count() as i64
    }
}

/// A lease that expired, and what became of its point.
#[derive(Debug, Clone)]
pub struct Expired {
    pub point_id: i64,
    /// `queued` again, or `failed` after `max_attempts`.
    pub status: PointStatus,
    pub attempts: i64,
    pub lease_id: Option<String>,
    pub worker: Option<String>,
}

/// Returns expired leases to the queue (or fails them after `max_attempts`); returns the points
/// changed. Run on the writer connection: nothing can lease or report between its two statements.
pub async fn expire_leases(conn: &mut SqliteConnection, max_attempts: i64) -> Result<Vec<Expired>, sqlx::Error> {
    let now = now_ms();
    let leases: Vec<(i64, Option<String>, Option<String>)> =
        sqlx::query_as("SELECT id, lease_id, worker FROM points WHERE status = ? AND lease_expires_at < ?")
            .bind(PointStatus::Leased)
            .bind(now)
            .fetch_all(&mut *conn)
            .await?;
    if leases.is_empty() {
        return Ok(Vec::new());
    }
    let changed: Vec<(i64, PointStatus, i64)> = sqlx::query_as(
        "UPDATE points SET
             attempts = attempts + 1,
             status = CASE WHEN attempts + 1 >= ?1 THEN ?3 ELSE ?4 END,
             finished_at = CASE WHEN attempts + 1 >= ?1 THEN ?2 ELSE NULL END,
             last_error = 'lease expired: worker ' || COALESCE(worker, '?') || ' stopped sending heartbeats',
             lease_id = NULL, lease_expires_at = NULL, progress = 0, updated_at = ?2
         WHERE status = ?5 AND lease_expires_at < ?2
         RETURNING id, status, attempts",
    )
    .bind(max_attempts)
    .bind(now)
    .bind(PointStatus::Failed)
    .bind(PointStatus::Queued)
    .bind(PointStatus::Leased)
    .fetch_all(&mut *conn)
    .await?;
    let mut expired = Vec::with_capacity(changed.len());
    for (point_id, status, attempts) in changed {
        sqlx::query("DELETE FROM partial_series WHERE point_id = ?").bind(point_id).execute(&mut *conn).await?;
        let (lease_id, worker) = leases
            .iter()
            .find(|(id, _, _)| *id == point_id)
            .map(|(_, l, w)| (l.clone(), w.clone()))
            .unwrap_or_default();
        expired.push(Expired { point_id, status, attempts, lease_id, worker });
    }
    Ok(expired)
}

/// After expiring leases: forgets the snapshots of points that failed for good, logs each,
/// counts them, announces the changes.
async fn expired(state: &AppState, expired: &[Expired]) -> Result<(), sqlx::Error> {
    for e in expired.iter().filter(|e| e.status == PointStatus::Failed) {
        let mut conn = state.db.write.acquire().await?;
        if let Err(err) = snapshots::forget(&mut conn, &state.config.data_dir, e.point_id).await {
            tracing::error!(point_id = e.point_id, error = %err, "forgetting a snapshot");
        }
    }
    for e in expired {
        let sweep_id = first_sweep(&state.db.read, e.point_id).await;
        tracing::warn!(
            point_id = e.point_id,
            lease_id = e.lease_id,
            worker = e.worker,
            sweep_id,
            status = %e.status,
            attempts = e.attempts,
            "lease expired"
        );
    }
    state.metrics.leases_expired(expired.len());
    let changed: Vec<(i64, PointStatus, i64)> = expired.iter().map(|e| (e.point_id, e.status, e.attempts)).collect();
    announce(state, &changed).await?;
    for e in expired.iter().filter(|e| e.status == PointStatus::Failed) {
        fail_successors(state, e.point_id).await?;
    }
    Ok(())
}

/// The first sweep that asked for a point, for the logs (a point may be shared by several).
async fn first_sweep(pool: &SqlitePool, point_id: i64) -> Option<i64> {
    sqlx::query_as::<_, (Option<i64>,)>("SELECT MIN(sweep_id) FROM sweep_points WHERE point_id = ?")
        .bind(point_id)
        .fetch_one(pool)
        .await
        .ok()
        .and_then(|(s,)| s)
}

/// Announces status changes, and the sweeps they finished.
pub async fn announce(state: &AppState, changed: &[(i64, PointStatus, i64)]) -> Result<(), sqlx::Error> {
    for &(point_id, status, attempts) in changed {
        let progress = if status == PointStatus::Done { 1.0 } else { 0.0 };
        state.events.send(Event::Point { point_id, status, progress, attempts });
        if !status.is_final() {
            continue;
        }
        let sweeps: Vec<(i64, Option<i64>)> = sqlx::query_as(
            "SELECT s.id, s.cancelled_at FROM sweep_points sp JOIN sweeps s ON s.id = sp.sweep_id WHERE sp.point_id = ?",
        )
        .bind(point_id)
        .fetch_all(&state.db.read)
        .await?;
        for (sweep_id, cancelled_at) in sweeps {
            if cancelled_at.is_none() && counts(&state.db.read, sweep_id).await?.finished() {
                state.events.send(Event::Sweep { sweep_id, status: SweepStatus::Done });
            }
        }
    }
    Ok(())
}

/// Expires leases every quarter lease, so a dead worker's point is back in the queue within
/// about 1.25 lease durations even when no worker asks for work.
pub async fn expiry_loop(state: AppState) {
    let period = Duration::from_millis((state.config.lease_ms() / 4).max(50) as u64);
    loop {
        tokio::time::sleep(period).await;
        let changed = match state.db.write.acquire().await {
            Ok(mut conn) => expire_leases(&mut conn, state.config.max_attempts).await,
            Err(e) => Err(e),
        };
        match changed {
            Ok(changed) => {
                if let Err(e) = expired(&state, &changed).await {
                    tracing::error!(error = %e, "announcing expired leases");
                }
            }
            Err(e) => tracing::error!(error = %e, "expiring leases"),
        }
    }
}

#[utoipa::path(post, path = "/api/worker/lease", tag = "worker", request_body = LeaseRequest,
    responses(
        (status = 200, description = "The leased point, or with `max_points` the leased points", body = LeaseReply),
              (status = 204, description = "No point to run")))]
async fn lease(State(state): State<AppState>, Json(req): Json<LeaseRequest>) -> Result<Response, ApiError> {
    let max_points = match req.max_points {
        None => 1,
        Some(n @ 1..=MAX_BATCH) => n as i64,
        Some(n) => {
            return Err(
                SpecError::query("max_points", format!("must be in [1, {MAX_BATCH}], got {n}"), "1..=1024").into()
            )
        }
    };
    if let Some(model) = req.model.as_deref().filter(|m| !["one_site", "lattice"].contains(m)) {
        return Err(SpecError::query(
            "model",
            format!("must be one_site or lattice, got {model:?}"),
            "one_site, lattice",
        )
        .into());
    }
    let lease_ms = state.config.lease_ms();
    let live = state.live_workers.seen(&req.worker, now_ms(), lease_ms);
    let mut tx = state.db.write.begin().await?;
    let stale = expire_leases(&mut tx, state.config.max_attempts).await?;
    let first: Option<(i64, String, i64, Option<String>)> = sqlx::query_as(
        "SELECT id, spec_json, attempts, json_extract(spec_json, '$.model') FROM points
         WHERE status = ?3 AND solver_version = ?1 AND (?2 IS NULL OR json_extract(spec_json, '$.model') = ?2)
         AND (after_point IS NULL OR (SELECT q.status FROM points q WHERE q.id = points.after_point) = ?4)
         ORDER BY id LIMIT 1",
    )
    .bind(&req.solver_version)
    .bind(&req.model)
    .bind(PointStatus::Queued)
    .bind(PointStatus::Done)
    .fetch_optional(&mut *tx)
    .await?;
    let Some(first) = first else {
        tx.commit().await?;
        expired(&state, &stale).await?;
        return Ok(StatusCode::NO_CONTENT.into_response());
    };
    let mut points = vec![(first.0, first.1, first.2)];
    if max_points > 1 && first.3.as_deref() == Some("one_site") {
        // The worker's share: the queued one-site points split among the workers asking.
        let (queued,): (i64,) = sqlx::query_as(
            "SELECT COUNT(*) FROM points WHERE status = ? AND solver_version = ?
             AND json_extract(spec_json, '$.model') = 'one_site'",
        )
        .bind(PointStatus::Queued)
        .bind(&req.solver_version)
        .fetch_one(&mut *tx)
        .await?;
        let share = max_points.min((queued + live - 1) / live);
        let more: Vec<(i64, String, i64)> = sqlx::query_as(
            "SELECT id, spec_json, attempts FROM points WHERE status = ? AND solver_version = ?
             AND json_extract(spec_json, '$.model') = 'one_site' AND id > ? ORDER BY id LIMIT ?",
        )
        .bind(PointStatus::Queued)
        .bind(&req.solver_version)
        .bind(first.0)
        .bind(share - 1)
        .fetch_all(&mut *tx)
        .await?;
        points.extend(more);
    }
    let now = now_ms();
    let mut leases = Vec::with_capacity(points.len());
    for (point_id, spec, attempts) in points {
        let lease_id = uuid::Uuid::new_v4().to_string();
        let snapshot = snapshots::info(&mut tx, point_id).await?;
        let hand: (bool, Option<i64>, bool, Option<String>) = sqlx::query_as(
            "SELECT p.keep_state, p.after_point, p.hand_on, o.spec_json FROM points p
             LEFT JOIN points o ON o.id = p.extends_point WHERE p.id = ?",
        )
        .bind(point_id)
        .fetch_one(&mut *tx)
        .await?;
        // A resumed lease starts where its snapshot was taken.
        let progress = snapshot.as_ref().map_or(0.0, |s| s.fraction);
        sqlx::query(
            "UPDATE points SET status = ?, lease_id = ?, worker = ?, lease_expires_at = ?, leased_at = ?,
             progress = ?, phase = NULL, updated_at = ?, resumes = resumes + ? WHERE id = ?",
        )
        .bind(PointStatus::Leased)
        .bind(&lease_id)
        .bind(&req.worker)
        .bind(now + lease_ms)
        .bind(now)
        .bind(progress)
        .bind(now)
        .bind(i64::from(snapshot.is_some()))
        .bind(point_id)
        .execute(&mut *tx)
        .await?;
        leases.push((point_id, lease_id, spec, attempts, snapshot, hand));
    }
    tx.commit().await?;
    expired(&state, &stale).await?;
    let mut replies = Vec::with_capacity(leases.len());
    for (point_id, lease_id, spec, attempts, snapshot, (keep_state, after_point, hand_on, extends)) in leases {
        let progress = snapshot.as_ref().map_or(0.0, |s| s.fraction);
        state.events.send(Event::Point { point_id, status: PointStatus::Leased, progress, attempts });
        let sweep_id = first_sweep(&state.db.read, point_id).await;
        let resume_steps = snapshot.as_ref().map(|s| s.steps);
        tracing::info!(
            point_id,
            lease_id,
            worker = req.worker,
            sweep_id,
            attempt = attempts + 1,
            resume_steps,
            "leased"
        );
        let spec: PointSpec = serde_json::from_str(&spec).map_err(anyhow::Error::from)?;
        let extends = match extends.filter(|_| snapshot.is_none()) {
            Some(old) => Some(Extends {
                spec: serde_json::from_str(&old).map_err(anyhow::Error::from)?,
                url: format!("/api/worker/points/{point_id}/extend-from"),
            }),
            None => None,
        };
        replies.push(Lease {
            point_id,
            lease_id,
            spec,
            attempt: attempts + 1,
            lease_ms: lease_ms.unsigned_abs(),
            heartbeat_ms: (lease_ms / 3).unsigned_abs(),
            snapshot: snapshot
                .map(|info| KeptSnapshot { info, url: format!("/api/worker/points/{point_id}/snapshot") }),
            keep_state,
            start_state: after_point.map(|before| StartState {
                url: format!("/api/worker/points/{point_id}/start-state"),
                after_point: before,
            }),
            hand_on,
            extends,
        });
    }
    let reply = match req.max_points {
        None => LeaseReply::One(Box::new(replies.swap_remove(0))),
        Some(_) => LeaseReply::Batch(Leases { leases: replies }),
    };
    Ok(Json(reply).into_response())
}

/// A report's point, under a lease checked to be its current one.
pub(crate) struct Report<'a> {
    pub point_id: i64,
    /// The worker the lease was given to.
    pub worker: String,
    pub tx: Transaction<'a, Sqlite>,
}

/// Starts the transaction of a report on point `id` under `lease_id`, refusing a stale lease.
pub(crate) async fn open_report<'a>(state: &'a AppState, id: &str, lease_id: &str) -> Result<Report<'a>, ApiError> {
    let point_id = parse_id("point", id)?;
    let mut tx = state.db.write.begin().await?;
    let worker = check_lease(&mut tx, point_id, lease_id).await.inspect_err(|e| {
        tracing::warn!(point_id, lease_id, error = %e, "report refused");
    })?;
    Ok(Report { point_id, worker, tx })
}

/// Checks that `lease_id` is the point's current, unexpired lease; returns its worker.
async fn check_lease(tx: &mut Transaction<'_, Sqlite>, point_id: i64, lease_id: &str) -> Result<String, ApiError> {
    type LeaseRow = (PointStatus, Option<String>, Option<i64>, Option<String>);
    let row: Option<LeaseRow> =
        sqlx::query_as("SELECT status, lease_id, lease_expires_at, worker FROM points WHERE id = ?")
            .bind(point_id)
            .fetch_optional(&mut **tx)
            .await?;
    let (status, current, expires, worker) = row.ok_or_else(|| ApiError::not_found("point", point_id))?;
    if status != PointStatus::Leased || current.as_deref() != Some(lease_id) {
        return Err(ApiError::ForeignLease(format!(
            "lease {lease_id} is not the current lease of point {point_id} (now {status}); report refused"
        )));
    }
    if expires.is_none_or(|e| e < now_ms()) {
        return Err(ApiError::ExpiredLease(format!("lease {lease_id} of point {point_id} expired; report refused")));
    }
    Ok(worker.unwrap_or_default())
}

#[utoipa::path(post, path = "/api/worker/points/{id}/heartbeat", tag = "worker",
    params(("id" = i64, Path, description = "The point's id")),
    request_body = Heartbeat, responses((status = 200, description = "The lease is renewed", body = HeartbeatReply)))]
async fn heartbeat(
    State(state): State<AppState>,
    Path(id): Path<String>,
    Json(hb): Json<Heartbeat>,
) -> Result<Json<HeartbeatReply>, ApiError> {
    let Report { point_id, worker, mut tx } = open_report(&state, &id, &hb.lease_id).await?;
    let progress = if hb.progress.is_finite() { hb.progress.clamp(0.0, 1.0) } else { 0.0 };
    let now = now_ms();
    let (attempts,): (i64,) = sqlx::query_as(
        "UPDATE points SET progress = ?, phase = ?, lease_expires_at = ?, updated_at = ? WHERE id = ? RETURNING attempts",
    )
    .bind(progress)
    .bind(&hb.phase)
    .bind(now + state.config.lease_ms())
    .bind(now)
    .bind(point_id)
    .fetch_one(&mut *tx)
    .await?;
    if !hb.series.is_empty() {
        let (next,): (i64,) = sqlx::query_as("SELECT COALESCE(MAX(seq) + 1, 0) FROM partial_series WHERE point_id = ?")
            .bind(point_id)
            .fetch_one(&mut *tx)
            .await?;
        for (i, row) in hb.series.iter().enumerate() {
            sqlx::query("INSERT INTO partial_series (point_id, seq, row_json) VALUES (?, ?, ?)")
                .bind(point_id)
                .bind(next + i as i64)
                .bind(serde_json::to_string(row).map_err(anyhow::Error::from)?)
                .execute(&mut *tx)
                .await?;
        }
    }
    tx.commit().await?;
    tracing::debug!(point_id, lease_id = hb.lease_id, worker, progress, rows = hb.series.len(), "heartbeat");
    state.events.send(Event::Point { point_id, status: PointStatus::Leased, progress, attempts });
    Ok(Json(HeartbeatReply { lease_ms: state.config.lease_ms().unsigned_abs() }))
}

#[utoipa::path(post, path = "/api/worker/points/{id}/result", tag = "worker",
    params(("id" = i64, Path, description = "The point's id")),
    request_body = ResultReport,
    responses(
        (status = 200, description = "Stored: the point is done (or queued again to hand on its end state)",
         body = StatusReply)))]
async fn result(
    State(state): State<AppState>,
    Path(id): Path<String>,
    Json(report): Json<ResultReport>,
) -> Result<Json<StatusReply>, ApiError> {
    let Report { point_id, worker, mut tx } = open_report(&state, &id, &report.lease_id).await?;
    let outcome = report.outcome;
    let (spec, version, attempts): (String, String, i64) =
        sqlx::query_as("SELECT spec_json, solver_version, attempts FROM points WHERE id = ?")
            .bind(point_id)
            .fetch_one(&mut *tx)
            .await?;
    let reported = canonical_json(&serde_json::to_value(&outcome.spec).map_err(anyhow::Error::from)?);
    if reported != spec || outcome.solver_version != version {
        return Err(ApiError::ForeignLease(format!(
            "the result is for another point or solver version ({} {reported}); report refused",
            outcome.solver_version
        )));
    }
    let summary = json!({
        "solver_version": outcome.solver_version,
        "seed": outcome.seed,
        "scalars": outcome.scalars,
        "convergence": outcome.convergence,
        "warnings": outcome.warnings,
        "steps": outcome.steps,
        "maps": outcome.maps.iter().map(|m| &m.name).collect::<Vec<_>>(),
        "curves": outcome.curves,
    });
    let now = now_ms();
    sqlx::query(
        "UPDATE points SET status = ?, result_json = ?, series_json = ?, provenance_json = ?, progress = 1,
         phase = NULL, lease_id = NULL, lease_expires_at = NULL, last_error = NULL, finished_at = ?, updated_at = ?
         WHERE id = ?",
    )
    .bind(PointStatus::Done)
    .bind(summary.to_string())
    .bind(serde_json::to_string(&outcome.series).map_err(anyhow::Error::from)?)
    .bind(report.provenance.as_ref().map(serde_json::to_string).transpose().map_err(anyhow::Error::from)?)
    .bind(now)
    .bind(now)
    .bind(point_id)
    .execute(&mut *tx)
    .await?;
    sqlx::query("DELETE FROM partial_series WHERE point_id = ?").bind(point_id).execute(&mut *tx).await?;
    snapshots::forget(&mut tx, &state.config.data_dir, point_id).await?;
    let (status, attempts, handed_on) = chain_links(&mut tx, &state.config, point_id, attempts, now).await?;
    for map in &outcome.maps {
        sqlx::query("INSERT OR REPLACE INTO maps (point_id, name, l, npy) VALUES (?, ?, ?, ?)")
            .bind(point_id)
            .bind(&map.name)
            .bind(map.l as i64)
            .bind(yieldsweep_core::npy::encode(map))
            .execute(&mut *tx)
            .await?;
    }
    tx.commit().await?;
    if let Some(before) = handed_on {
        if let Err(e) = states::forget_end_state(&state.config.data_dir, before) {
            tracing::error!(point_id = before, error = %e, "removing an end state");
        }
    }
    state.metrics.result_accepted();
    let sweep_id = first_sweep(&state.db.read, point_id).await;
    tracing::info!(point_id, lease_id = report.lease_id, worker, sweep_id, %status, "done");
    announce(&state, &[(point_id, status, attempts)]).await?;
    if status == PointStatus::Failed {
        fail_successors(&state, point_id).await?;
    }
    Ok(Json(StatusReply { status }))
}

/// A point's links in a chain when its result comes: a point whose successor waits must have
/// handed on its end state (else it runs again, as an attempt, to hand it on); the end state it
/// started from is no longer needed once no other successor of that point waits. Returns the
/// point's status now, its attempts, and the point whose end state can go.
async fn chain_links(
    tx: &mut SqliteConnection,
    config: &crate::config::Config,
    point_id: i64,
    attempts: i64,
    now: i64,
) -> Result<(PointStatus, i64, Option<i64>), sqlx::Error> {
    let (hand_on, after): (bool, Option<i64>) = sqlx::query_as("SELECT hand_on, after_point FROM points WHERE id = ?")
        .bind(point_id)
        .fetch_one(&mut *tx)
        .await?;
    let mut now_status = (PointStatus::Done, attempts);
    if hand_on && states::end_state(&config.data_dir, point_id).is_none() {
        now_status = sqlx::query_as(
            "UPDATE points SET attempts = attempts + 1,
                 status = CASE WHEN attempts + 1 >= ?1 THEN ?4 ELSE ?5 END,
                 finished_at = CASE WHEN attempts + 1 >= ?1 THEN ?2 ELSE NULL END,
                 progress = 0, last_error = 'its worker handed on no end state, which the next point of its chain needs'
             WHERE id = ?3 RETURNING status, attempts",
        )
        .bind(config.max_attempts)
        .bind(now)
        .bind(point_id)
        .bind(PointStatus::Failed)
        .bind(PointStatus::Queued)
        .fetch_one(&mut *tx)
        .await?;
    }
    let mut done_with = None;
    if let Some(before) = after {
        let (waiting,): (i64,) =
            sqlx::query_as("SELECT COUNT(*) FROM points WHERE after_point = ? AND id != ? AND status IN (?, ?)")
                .bind(before)
                .bind(point_id)
                .bind(PointStatus::Queued)
                .bind(PointStatus::Leased)
                .fetch_one(&mut *tx)
                .await?;
        if waiting == 0 && now_status.0 == PointStatus::Done {
            sqlx::query("UPDATE points SET hand_on = 0 WHERE id = ?").bind(before).execute(&mut *tx).await?;
            done_with = Some(before);
        }
    }
    Ok((now_status.0, now_status.1, done_with))
}

/// Fails, for good, the points of the chains that wait for `point_id`, which failed: they can
/// never start. A new sweep asking for them queues them again, with the point they wait for.
pub async fn fail_successors(state: &AppState, point_id: i64) -> Result<(), sqlx::Error> {
    let now = now_ms();
    let changed: Vec<(i64, PointStatus, i64)> = sqlx::query_as(
        "WITH RECURSIVE chain(id) AS (
             SELECT id FROM points WHERE after_point = ?1
             UNION SELECT p.id FROM points p JOIN chain c ON p.after_point = c.id)
         UPDATE points SET status = ?3, finished_at = ?2, updated_at = ?2,
             last_error = 'point ' || ?1 || ', earlier in its chain, failed: this point cannot start'
         WHERE id IN (SELECT id FROM chain) AND status = ?4
         RETURNING id, status, attempts",
    )
    .bind(point_id)
    .bind(now)
    .bind(PointStatus::Failed)
    .bind(PointStatus::Queued)
    .fetch_all(&state.db.write)
    .await?;
    if !changed.is_empty() {
        tracing::warn!(point_id, points = changed.len(), "a chain broke: its later points failed");
    }
    announce(state, &changed).await
}

#[utoipa::path(post, path = "/api/worker/points/{id}/failure", tag = "worker",
    params(("id" = i64, Path, description = "The point's id")),
    request_body = FailureReport,
    responses((status = 200, description = "Queued again (`retry`, attempts left) or failed", body = StatusReply)))]
async fn failure(
    State(state): State<AppState>,
    Path(id): Path<String>,
    Json(report): Json<FailureReport>,
) -> Result<Json<StatusReply>, ApiError> {
    let Report { point_id, worker, mut tx } = open_report(&state, &id, &report.lease_id).await?;
    let now = now_ms();
    let (status, attempts): (PointStatus, i64) = sqlx::query_as(
        "UPDATE points SET attempts = attempts + 1,
             status = CASE WHEN ?1 AND attempts + 1 < ?2 THEN ?6 ELSE ?7 END,
             finished_at = CASE WHEN ?1 AND attempts + 1 < ?2 THEN NULL ELSE ?3 END,
             last_error = ?4, lease_id = NULL, lease_expires_at = NULL, progress = 0, updated_at = ?3
         WHERE id = ?5 RETURNING status, attempts",
    )
    .bind(report.retry)
    .bind(state.config.max_attempts)
    .bind(now)
    .bind(&report.reason)
    .bind(point_id)
    .bind(PointStatus::Queued)
    .bind(PointStatus::Failed)
    .fetch_one(&mut *tx)
    .await?;
    sqlx::query("DELETE FROM partial_series WHERE point_id = ?").bind(point_id).execute(&mut *tx).await?;
    if status == PointStatus::Failed {
        snapshots::forget(&mut tx, &state.config.data_dir, point_id).await?;
    }
    tx.commit().await?;
    state.metrics.failure_reported();
    let sweep_id = first_sweep(&state.db.read, point_id).await;
    tracing::warn!(
        point_id,
        lease_id = report.lease_id,
        worker,
        sweep_id,
        reason = report.reason,
        %status,
        "point failed"
    );
    announce(&state, &[(point_id, status, attempts)]).await?;
    if status == PointStatus::Failed {
        fail_successors(&state, point_id).await?;
    }
    Ok(Json(StatusReply { status }))
}

/// The worker gives the point back (it was told to stop): queued again, the attempt not counted.
#[utoipa::path(post, path = "/api/worker/points/{id}/release", tag = "worker",
    params(("id" = i64, Path, description = "The point's id")),
    request_body = Release,
    responses((status = 200, description = "Queued again, the attempt not counted", body = StatusReply)))]
async fn release(
    State(state): State<AppState>,
    Path(id): Path<String>,
    Json(report): Json<Release>,
) -> Result<Json<StatusReply>, ApiError> {
    let Report { point_id, worker, mut tx } = open_report(&state, &id, &report.lease_id).await?;
    let (attempts,): (i64,) = sqlx::query_as(
        "UPDATE points SET status = ?, lease_id = NULL, lease_expires_at = NULL, progress = 0, phase = NULL,
         updated_at = ? WHERE id = ? RETURNING attempts",
    )
    .bind(PointStatus::Queued)
    .bind(now_ms())
    .bind(point_id)
    .fetch_one(&mut *tx)
    .await?;
    sqlx::query("DELETE FROM partial_series WHERE point_id = ?").bind(point_id).execute(&mut *tx).await?;
    tx.commit().await?;
    let sweep_id = first_sweep(&state.db.read, point_id).await;
    tracing::info!(point_id, lease_id = report.lease_id, worker, sweep_id, "released");
    announce(&state, &[(point_id, PointStatus::Queued, attempts)]).await?;
    Ok(Json(StatusReply { status: PointStatus::Queued }))
}
