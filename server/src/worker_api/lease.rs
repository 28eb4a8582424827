//! The worker protocol: lease a point (or, for a worker that batches one-site points, up to
//! `max_points` of them, each under its own lease), heartbeat with progress and partial series, then report
//! a result or a failure, or release the point. Every report carries the lease id and is refused
//! (409 for a lease that is not the point's current one, 410 for the current one once expired)
//! without changing anything. Expired leases go back to the queue, spending one of the point's
//! `max_attempts` only when the point looks like it kills its workers (the store's expiry
//! policy, `crate::store::points::expire`); the status changes are the store's, and
//! what they announce is here. Each step is logged with `point_id`,
//! `lease_id`, `worker` and (but for heartbeats, which log at debug level) `sweep_id`, the
//! first sweep that asked for the point.

use std::time::Duration;

use axum::extract::{Path, State};
use axum::http::StatusCode;
use axum::response::{IntoResponse, Response};
use axum::Json;
use serde_json::json;
use yieldsweep_protocol::key::canonical_json;
use yieldsweep_protocol::{
    Extends, FailureReport, Heartbeat, HeartbeatReply, KeptSnapshot, Lease, LeaseReply, LeaseRequest, Leases, Release,
    ResultReport, StartState, StatusReply, MAX_BATCH,
};

use crate::db::now_ms;
use crate::expand::SpecError;
use crate::http::error::ApiError;
use crate::http::events::Event;
use crate::http::routes::{parse_id, Routes};
use crate::store::points::{self, first_sweep, Changed, Expired, Finished, NewLease, Report};
use crate::store::status::{PointStatus, SweepStatus};
use crate::store::{files, rounds, snapshots, sweeps};
use crate::AppState;

pub fn routes() -> Routes {
    Routes::new()
        .post("/api/worker/lease", lease)
        .post("/api/worker/points/{id}/heartbeat", heartbeat)
        .post("/api/worker/points/{id}/result", result)
        .post("/api/worker/points/{id}/failure", failure)
        .post("/api/worker/points/{id}/release", release)
}

/// Workers that asked for points or sent a heartbeat lately, so that a batching worker takes only
/// its share of the queue and leaves the rest to the others, and an estimate counts the workers
/// connected. In memory: after a restart, shares start from the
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

/// Expires the leases that lapsed (`store::points::expire`, whose rule says which spend an
/// attempt), in the caller's transaction.
async fn expire(state: &AppState, conn: &mut sqlx::SqliteConnection) -> Result<Vec<Expired>, sqlx::Error> {
    points::expire(conn, state.config.max_attempts, state.started_at).await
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
            ending = ?e.ending,
            spent = e.spent,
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

/// Announces status changes, and the sweeps they finished.
pub async fn announce(state: &AppState, changed: &[Changed]) -> Result<(), sqlx::Error> {
    for &(point_id, status, attempts) in changed {
        let progress = if status == PointStatus::Done { 1.0 } else { 0.0 };
        state.events.send(Event::Point { point_id, status, progress, attempts });
        if !status.is_final() {
            continue;
        }
        for (sweep_id, cancelled_at) in sweeps::of_point(&state.db.read, point_id).await? {
            // A goal sweep between rounds is not finished: its planner announces when it stops.
            if cancelled_at.is_none()
                && sweeps::counts(&state.db.read, sweep_id).await?.finished()
                && !rounds::planning(&state.db.read, sweep_id).await?
            {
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
        let changed = async {
            let mut tx = state.db.write.begin().await?;
            let changed = expire(&state, &mut tx).await?;
            tx.commit().await?;
            Ok::<_, sqlx::Error>(changed)
        }
        .await;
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
    let stale = expire(&state, &mut tx).await?;
    let first = points::next_queued(&mut tx, &req.solver_version, req.model.as_deref()).await?;
    let Some(first) = first else {
        tx.commit().await?;
        expired(&state, &stale).await?;
        return Ok(StatusCode::NO_CONTENT.into_response());
    };
    let mut chosen = vec![(first.0, first.1, first.2)];
    if max_points > 1 && first.3.as_deref() == Some("one_site") {
        // The worker's share: the one-site points waiting and running split among the workers
        // asking. Counting the running ones matters: a worker that asked second once got half
        // of what the first left (8 of 32), idled after 9 s while the first ran its 16 lanes and
        // the rest for 23 s, and the sweep took 1.5 times the dry run's estimate.
        let (queued, running) = points::one_site_waiting_and_running(&mut tx, &req.solver_version).await?;
        let share = max_points.min((queued + running + live - 1) / live).min(queued).max(1);
        chosen.extend(points::more_one_site(&mut tx, &req.solver_version, first.0, share - 1).await?);
    }
    let now = now_ms();
    let mut leases = Vec::with_capacity(chosen.len());
    for (point_id, spec, attempts) in chosen {
        let lease_id = uuid::Uuid::new_v4().to_string();
        let snapshot = snapshots::info(&mut tx, point_id).await?;
        let hand = points::lease_links(&mut tx, point_id).await?;
        // A resumed lease starts where its snapshot was taken.
        let new = NewLease {
            lease_id: &lease_id,
            worker: &req.worker,
            now,
            lease_ms,
            progress: snapshot.as_ref().map_or(0.0, |s| s.fraction),
            resumed: snapshot.is_some(),
            series_rows: snapshot.as_ref().and_then(|s| s.series_rows),
        };
        let progress = points::lease(&mut tx, point_id, &new).await?.unwrap_or(0.0);
        leases.push((point_id, lease_id, spec, attempts, snapshot, hand, progress));
    }
    tx.commit().await?;
    expired(&state, &stale).await?;
    let mut replies = Vec::with_capacity(leases.len());
    for (point_id, lease_id, spec, attempts, snapshot, (keep_state, after_point, hand_on, extends), progress) in leases
    {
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
        let spec = points::stored_spec(&spec)?;
        let extends = match extends.filter(|_| snapshot.is_none()) {
            Some(old) => Some(Extends {
                spec: points::stored_spec(&old)?,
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

/// Opens the report on point `id` (as the path gives it) under `lease_id`.
async fn open_report<'a>(state: &'a AppState, id: &str, lease_id: &str) -> Result<Report<'a>, ApiError> {
    points::open_report(&state.db.write, parse_id("point", id)?, lease_id).await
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
    let rows: Vec<String> =
        hb.series.iter().map(serde_json::to_string).collect::<Result<_, _>>().map_err(anyhow::Error::from)?;
    let lease_ms = state.config.lease_ms();
    let now = now_ms();
    let attempts = points::renew(&mut tx, point_id, progress, hb.phase.as_deref(), &rows, now, lease_ms).await?;
    tx.commit().await?;
    // A busy worker asks for no points, it heartbeats: it is live too (the ETA of a sweep whose
    // workers were all busy on long points read `null`, as if none were connected).
    state.live_workers.seen(&worker, now, lease_ms);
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
    let (spec, version, attempts) = points::identity(&mut tx, point_id).await?;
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
    let (summary, series) = (summary.to_string(), serde_json::to_string(&outcome.series).map_err(anyhow::Error::from)?);
    let provenance = report.provenance.as_ref().map(serde_json::to_string).transpose().map_err(anyhow::Error::from)?;
    let finished = Finished {
        result_json: &summary,
        series_json: &series,
        provenance_json: provenance.as_deref(),
        maps: outcome.maps.iter().map(|m| (m.name.as_str(), m.l as i64, yieldsweep_core::npy::encode(m))).collect(),
    };
    points::finish(&mut tx, point_id, &finished, now).await?;
    snapshots::forget(&mut tx, &state.config.data_dir, point_id).await?;
    let (status, attempts, handed_on) = chain_links(&mut tx, &state.config, point_id, attempts, now).await?;
    tx.commit().await?;
    files::forget_end_states(&state.config.data_dir, handed_on);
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
    tx: &mut sqlx::SqliteConnection,
    config: &crate::config::Config,
    point_id: i64,
    attempts: i64,
    now: i64,
) -> Result<(PointStatus, i64, Option<i64>), sqlx::Error> {
    let (hand_on, after) = points::chain(tx, point_id).await?;
    let mut now_status = (PointStatus::Done, attempts);
    if hand_on && files::end_state(&config.data_dir, point_id).is_none() {
        let (_, status, attempts) = points::redo(tx, point_id, config.max_attempts, now).await?;
        now_status = (status, attempts);
    }
    let mut done_with = None;
    if let Some(before) = after {
        if points::waiting_on(tx, before, point_id).await? == 0
            && now_status.0 == PointStatus::Done
            && !rounds::keeps_end_state(tx, before).await?
        {
            points::hand_on(tx, before, false).await?;
            done_with = Some(before);
        }
    }
    Ok((now_status.0, now_status.1, done_with))
}

/// Fails, for good, the points of the chains that wait for `point_id`, which failed: they can
/// never start. A new sweep asking for them queues them again, with the point they wait for.
pub async fn fail_successors(state: &AppState, point_id: i64) -> Result<(), sqlx::Error> {
    let changed = points::break_chain(&mut *state.db.write.acquire().await?, point_id, now_ms()).await?;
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
    let max_attempts = state.config.max_attempts;
    let (_, status, attempts) =
        points::fail(&mut tx, point_id, report.retry, &report.reason, max_attempts, now_ms()).await?;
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
    let (_, _, attempts) = points::release(&mut tx, point_id, now_ms()).await?;
    tx.commit().await?;
    let sweep_id = first_sweep(&state.db.read, point_id).await;
    tracing::info!(point_id, lease_id = report.lease_id, worker, sweep_id, "released");
    announce(&state, &[(point_id, PointStatus::Queued, attempts)]).await?;
    Ok(Json(StatusReply { status: PointStatus::Queued }))
}
