//! Sweeps: submitted, expanded into points (reusing identical points already stored), listed,
//! summarised and cancelled.

use std::collections::HashMap;

use axum::body::Bytes;
use axum::extract::{Path, Query, State};
use axum::http::StatusCode;
use axum::Json;
use serde_json::{json, Value};

use crate::db::now_ms;
use crate::expand::{expand, parse_body, GoalSweep, SpecError, Sweep};
use crate::http::error::ApiError;
use crate::http::events::Event;
use crate::http::routes::{parse_id, Routes};
use crate::science::cost::{self, PointCost, Rates};
use crate::science::forecast;
use crate::science::goals::{self, Next};
use crate::store::points::{self, Links};
use crate::store::status::{PointStatus, SweepStatus};
use crate::store::sweeps::{self, summary, Joined, Summary};
use crate::store::{files, rounds, tags};
use crate::AppState;

pub fn routes() -> Routes {
    Routes::new()
        .post("/api/sweeps", create)
        .get("/api/sweeps", list)
        .get("/api/sweeps/{id}", show)
        .post("/api/sweeps/{id}/cancel", cancel)
        .get("/api/sweeps/{id}/points", points)
}

/// `?dry_run=true`: the sweep's points as a submission would store them, written nowhere.
fn dry_run(query: &HashMap<String, String>) -> Result<bool, ApiError> {
    match query.get("dry_run").map(String::as_str) {
        None | Some("false") => Ok(false),
        Some("true") => Ok(true),
        // A bad query value is a malformed request (400), as `?archived=` is, not a bad spec.
        Some(v) => {
            Err(SpecError::malformed("dry_run", format!("must be true or false, got {v:?}"), "true, false").into())
        }
    }
}

/// What submitting `sweep` would do: each point's normalized spec, key, chain link and cost in
/// site-steps (at most, and if each search ends after its first run), and the status of the
/// point already stored under its key (`null` for a new one), with the totals; the points new
/// (and failed or cancelled ones run again), reused (done) and shared (queued or running for
/// another sweep); and the estimate of what the new ones cost ([`cost::estimate`]).
async fn plan_only(state: &AppState, sweep: &Sweep) -> Result<Value, ApiError> {
    let (mut most, mut least) = (0.0, 0.0);
    let (mut reused, mut shared) = (0, 0);
    let mut new = Vec::new();
    let mut points = Vec::with_capacity(sweep.points.len());
    for p in &sweep.points {
        let point = p.spec.point();
        let (at_most, at_least) = (point.site_steps(), point.least_site_steps());
        (most, least) = (most + at_most, least + at_least);
        let stored = points::by_key(&mut *state.db.read.acquire().await?, &p.key).await?.map(|(_, s)| s);
        match stored {
            Some(PointStatus::Done) => reused += 1,
            Some(PointStatus::Queued | PointStatus::Leased) => shared += 1,
            None | Some(PointStatus::Failed | PointStatus::Cancelled) => new.push((PointCost::of(point), 1.0)),
        }
        points.push(json!({
            "spec": p.spec, "key": p.key, "seed": p.seed, "after": p.after, "stored": stored,
            "site_steps": at_most, "site_steps_at_least": at_least,
        }));
    }
    let workers = state.live_workers.count(now_ms(), state.config.lease_ms());
    let estimate = cost::estimate(&new, &[], &Rates::measure(&state.db.read).await?, workers);
    Ok(json!({
        "dry_run": true, "name": sweep.name, "total": sweep.points.len(), "duplicates_collapsed": sweep.duplicates, "warnings": sweep.warnings,
        "keep_state": sweep.keep_state, "site_steps": most, "site_steps_at_least": least,
        "new": new.len(), "reused": reused, "shared": shared, "estimate": estimate, "points": points,
    }))
}

#[utoipa::path(post, path = "/api/sweeps", tag = "sweeps",
    params(("dry_run" = Option<bool>, Query, description = "`true`: plan the sweep and write nothing")),
    request_body(content = Object, description = "A sweep spec (docs/SPECS.md; its fields: GET /api/schema)"),
    responses(
        (status = 201,
         description = "Stored: the sweep's id and url, its points new, reused, running and requeued", body = Object),
        (status = 200,
         description = "A dry run: each point's spec, key, chain link, cost and stored status, the totals, the \
                        points new, reused and shared, and the estimate of the new ones (`estimate`: site-steps, \
                        core-hours, wall time on the workers connected now, the rates it used); for a goal sweep, \
                        its initial design and `goal.cost_range` (`CostRange`: the core-hours it is expected to \
                        take, low, likely and high, and how that was made)",
         body = Object)))]
async fn create(
    State(state): State<AppState>,
    Query(query): Query<HashMap<String, String>>,
    body: Bytes,
) -> Result<(StatusCode, Json<Value>), ApiError> {
    let spec = parse_body(&body)?;
    let sweep = expand(&spec, state.config.max_points)?;
    if let Some(goal) = &sweep.goal {
        return create_goal(&state, &spec, &sweep, goal, dry_run(&query)?).await;
    }
    if dry_run(&query)? {
        return Ok((StatusCode::OK, Json(plan_only(&state, &sweep).await?)));
    }
    let now = now_ms();
    let mut tx = state.db.write.begin().await?;
    let sweep_id = sweeps::insert(&mut tx, &sweep.name, &spec.to_string(), now).await?;
    let (mut new, mut reused, mut running, mut requeued) = (0, 0, 0, 0);
    // Per point of the sweep: its id, and whether it was done.
    let mut stored: Vec<(i64, bool)> = Vec::with_capacity(sweep.points.len());
    for (position, p) in sweep.points.iter().enumerate() {
        let links = Links { after_point: p.after.map(|a| stored[a].0), ..Links::default() };
        let (point_id, joined) = sweeps::join(&mut tx, p, now, links).await?;
        match joined {
            Joined::New => new += 1,
            Joined::Reused => reused += 1,
            Joined::Running => running += 1,
            Joined::Requeued => requeued += 1,
        }
        let was_done = joined == Joined::Reused;
        if sweep.keep_state && !was_done {
            points::keep_state(&mut tx, point_id).await?;
        }
        if let (Some(a), false) = (p.after, was_done) {
            if sweeps::link_after(&mut tx, &state.config.data_dir, sweep_id, stored[a], now).await? {
                stored[a].1 = false;
                (reused, requeued) = (reused - 1, requeued + 1);
            }
        }
        stored.push((point_id, was_done));
        sweeps::add_point(&mut tx, sweep_id, point_id, position, was_done).await?;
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
        "warnings": sweep.warnings,
        "url": format!("/api/sweeps/{sweep_id}"),
    });
    Ok((StatusCode::CREATED, Json(body)))
}

/// Submits a goal sweep (docs/ADAPTIVE.md): its initial design is its first round, stored with
/// the sweep; the background task (`science::goals`) plans the rest. A dry run shows the initial
/// design as any dry run shows a sweep's points, and the goal's expected cost range
/// (`goal.cost_range`, [`forecast::cost_range`]).
async fn create_goal(
    state: &AppState,
    spec: &Value,
    sweep: &Sweep,
    goal: &GoalSweep,
    dry_run: bool,
) -> Result<(StatusCode, Json<Value>), ApiError> {
    let rates = Rates::measure(&state.db.read).await?;
    let Next::Round(round) = goals::plan(goal, &[], &rates).next else {
        let reason = format!(
            "the initial design ({} per group) is predicted to cost more than the budget",
            goals::initial_design(goal)
        );
        return Err(SpecError::new("budget.core_hours", reason)
            .allowed(format!("a larger budget, a narrower range of {} or a smaller system", goal.kind.axis))
            .into());
    };
    let goal_json = json!({
        "goal": spec["goal"], "budget_core_hours": goal.budget_core_hours, "rounds": 1,
        "initial_design_core_hours": round.predicted_seconds / 3600.0,
    });
    if dry_run {
        let design = Sweep { points: round.points.iter().map(|(p, _)| p.clone()).collect(), ..sweep.clone() };
        let mut body = plan_only(state, &design).await?;
        // The planner's rounds run on synthetic curves: CPU work, off the async runtime.
        let (goal, first) = (goal.clone(), round.clone());
        let range = tokio::task::spawn_blocking(move || forecast::cost_range(&goal, &rates, &first))
            .await
            .map_err(anyhow::Error::from)?;
        body["goal"] = goal_json;
        body["goal"]["cost_range"] = json!(range);
        return Ok((StatusCode::OK, Json(body)));
    }
    let now = now_ms();
    let mut tx = state.db.write.begin().await?;
    let sweep_id = sweeps::insert(&mut tx, &sweep.name, &spec.to_string(), now).await?;
    rounds::start(&mut tx, sweep_id, now).await?;
    let queued = goals::store_round(&mut tx, &state.config.data_dir, sweep_id, 1, &round, 0, now).await?;
    tx.commit().await?;
    tracing::info!(sweep_id, points = round.points.len(), queued, "goal sweep submitted");
    let body = json!({
        "id": sweep_id, "name": sweep.name, "points": round.points.len(), "new": queued,
        "reused": round.points.len() - queued, "goal": goal_json, "url": format!("/api/sweeps/{sweep_id}"),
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
        tags::check_tag("tag", t).map_err(|e| ApiError::from(SpecError { malformed: true, ..e }))?;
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
    let ids = sweeps::list(&state.db.read, archived, tag.as_deref()).await?;
    let mut out = Vec::with_capacity(ids.len());
    for id in ids {
        out.push(summary(&state.db.read, id).await?);
    }
    Ok(Json(with_etas(&state, out).await?))
}

#[utoipa::path(get, path = "/api/sweeps/{id}", tag = "sweeps", operation_id = "show_sweep",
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
    sweeps::mark_cancelled(&mut tx, id, now).await?;
    let cancelled = points::cancel_in_sweep(&mut tx, id, now).await?;
    // End states kept for successors that no longer wait (nor a later round of a goal).
    let released = rounds::release_end_states(&mut tx, id).await?;
    tx.commit().await?;
    files::forget_end_states(&state.config.data_dir, released);
    let cancelled_count = cancelled.len();
    for (point_id, _, attempts) in cancelled {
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
    round: Option<i64>,
    why: Option<String>,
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
        "SELECT p.id, p.status, p.attempts, p.progress, p.worker, p.spec_json, p.last_error, sp.reused,
                rp.number AS round, rp.why
         FROM sweep_points sp JOIN points p ON p.id = sp.point_id
         LEFT JOIN round_points rp ON rp.sweep_id = sp.sweep_id AND rp.point_id = sp.point_id
         WHERE sp.sweep_id = ? ORDER BY sp.position",
    )
    .bind(id)
    .fetch_all(&state.db.read)
    .await?;
    let out = rows
        .into_iter()
        .map(|r| {
            let mut point = json!({
                "id": r.id, "status": r.status, "attempts": r.attempts, "progress": r.progress, "worker": r.worker,
                "spec": serde_json::from_str::<Value>(&r.spec_json).unwrap_or(Value::Null),
                "last_error": r.last_error, "reused": r.reused, "url": format!("/api/points/{}", r.id),
            });
            // A goal sweep's points say which round chose them, and why.
            if let Some(round) = r.round {
                point["round"] = json!(round);
                point["why"] = json!(r.why);
            }
            point
        })
        .collect();
    Ok(Json(out))
}
