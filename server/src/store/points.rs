//! The points table and its state machine: a point stored, leased, renewed, finished, failed,
//! released, expired, requeued, cancelled, its chain broken. Each status change is one function
//! here, named for its [`Transition`] and guarded by the statuses the transition leaves from.
//!
//! Every lease that ends leaves a row in `lease_endings` saying how, and whether it spent one of
//! the point's attempts; [`expire`] holds the rule that tells a dead worker or server from a
//! point that kills its workers.
//!
//! Everything that writes runs on the single writer connection (`Db::write`), so a
//! read-then-write (who gets the next queued point?) is never interleaved with another.

use serde::Serialize;
use sqlx::{Sqlite, SqliteConnection, SqlitePool, Transaction};
use yieldsweep_core::spec::{NormalizedPoint, PointSpec};
use yieldsweep_core::SOLVER_VERSION;

use crate::db::now_ms;
use crate::expand::PlannedPoint;
use crate::http::error::ApiError;
use crate::store::status::PointStatus;
use crate::store::Transition;

/// A point whose status changed: its id, its status now and its attempts, as announced.
pub type Changed = (i64, PointStatus, i64);

/// How a lease ended, as `lease_endings.ending` stores it (migration 0009 lists them).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, sqlx::Type)]
#[serde(rename_all = "snake_case")]
#[sqlx(rename_all = "snake_case")]
pub enum Ending {
    /// Its result was stored.
    Finished,
    /// Its result came without the end state the next point of its chain needs.
    NoEndState,
    /// Its worker reported a failure.
    Failed,
    /// Its worker gave the point back.
    Released,
    /// Its worker stopped sending heartbeats while the server ran.
    Expired,
    /// The server restarted and its worker never reported to the new one.
    Restarted,
    /// Its sweep was cancelled.
    Cancelled,
}

/// Records how the current lease of point `point_id` ended, before the transition clears it:
/// `spent` whether it took one of the point's attempts, with the progress its worker last
/// reported. Nothing for a point not leased.
async fn record_ending(
    conn: &mut SqliteConnection,
    point_id: i64,
    ending: Ending,
    spent: bool,
    reason: Option<&str>,
    now: i64,
) -> Result<(), sqlx::Error> {
    sqlx::query(
        "INSERT INTO lease_endings (point_id, lease_id, worker, leased_at, ended_at, ending, spent, progress, reason)
         SELECT id, lease_id, worker, leased_at, ?, ?, ?, progress, ? FROM points
         WHERE id = ? AND status = ? AND lease_id IS NOT NULL",
    )
    .bind(now)
    .bind(ending)
    .bind(spent)
    .bind(reason)
    .bind(point_id)
    .bind(PointStatus::Leased)
    .execute(conn)
    .await?;
    Ok(())
}

/// One lease's ending, as a point's page lists them.
#[derive(Debug, Clone, Serialize, sqlx::FromRow)]
pub struct LeaseEnding {
    pub lease_id: String,
    pub worker: Option<String>,
    pub leased_at: Option<i64>,
    pub ended_at: i64,
    pub ending: Ending,
    /// It spent one of the point's attempts.
    pub spent: bool,
    /// The fraction its worker last reported.
    pub progress: f64,
    pub reason: Option<String>,
}

/// How each lease of the point ended, oldest first.
pub async fn endings(pool: &SqlitePool, point_id: i64) -> Result<Vec<LeaseEnding>, sqlx::Error> {
    sqlx::query_as(
        "SELECT lease_id, worker, leased_at, ended_at, ending, spent, progress, reason FROM lease_endings
         WHERE point_id = ? ORDER BY rowid",
    )
    .bind(point_id)
    .fetch_all(pool)
    .await
}

/// What a new point is linked to: the point a chained one starts from, the point an extension
/// goes on from (and keeps its state to be extended again).
#[derive(Debug, Default, Clone, Copy)]
pub struct Links {
    pub after_point: Option<i64>,
    pub extends_point: Option<i64>,
}

/// Stores a new, queued point; returns its id, numbered above every point deleted.
pub async fn insert(conn: &mut SqliteConnection, p: &PlannedPoint, now: i64, links: Links) -> Result<i64, sqlx::Error> {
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

/// A stored point of this solver version (`points.spec_json`, its normalized spec) as the typed
/// point it was stored as: the one place a stored spec is read back for a run, a snapshot's
/// identity, an extension or a cost. A spec that does not read back (of another solver version,
/// whose normalization may differ) is an error naming why.
pub fn stored_point(spec_json: &str) -> anyhow::Result<NormalizedPoint> {
    NormalizedPoint::from_normalized(stored_spec(spec_json)?)
        .map_err(|e| anyhow::anyhow!("the stored spec does not read back: {e}"))
}

/// A stored spec as it is (normalized by the solver version that stored it, which may be another),
/// for what shows or sends it without running it: the results table, a figure, a lease's reply.
pub fn stored_spec(spec_json: &str) -> anyhow::Result<PointSpec> {
    Ok(serde_json::from_str(spec_json)?)
}

/// The point stored under `key`, and its status.
pub async fn by_key(conn: &mut SqliteConnection, key: &str) -> Result<Option<(i64, PointStatus)>, sqlx::Error> {
    sqlx::query_as("SELECT id, status FROM points WHERE key = ?").bind(key).fetch_optional(conn).await
}

/// [`Transition::Requeue`]: a failed or cancelled point asked for again gets a fresh start.
pub async fn requeue(conn: &mut SqliteConnection, point_id: i64, now: i64) -> Result<(), sqlx::Error> {
    sqlx::query(
        "UPDATE points SET status = ?, attempts = 0, last_error = NULL, progress = 0, finished_at = NULL, updated_at = ?
         WHERE id = ? AND status IN (SELECT value FROM json_each(?))",
    )
    .bind(PointStatus::Queued)
    .bind(now)
    .bind(point_id)
    .bind(Transition::Requeue.leaves_from_json())
    .execute(conn)
    .await?;
    Ok(())
}

/// [`Transition::Rerun`]: a done point runs again (same bits) to hand on its end state.
pub async fn rerun(conn: &mut SqliteConnection, point_id: i64, now: i64) -> Result<(), sqlx::Error> {
    sqlx::query(
        "UPDATE points SET status = ?, progress = 0, finished_at = NULL, updated_at = ?
         WHERE id = ? AND status IN (SELECT value FROM json_each(?))",
    )
    .bind(PointStatus::Queued)
    .bind(now)
    .bind(point_id)
    .bind(Transition::Rerun.leaves_from_json())
    .execute(conn)
    .await?;
    Ok(())
}

/// The point keeps its final state (its sweep asked).
pub async fn keep_state(conn: &mut SqliteConnection, point_id: i64) -> Result<(), sqlx::Error> {
    sqlx::query("UPDATE points SET keep_state = 1 WHERE id = ?").bind(point_id).execute(conn).await?;
    Ok(())
}

/// The point hands on its end state (`on`: a successor in a chain waits for it) or no longer.
pub async fn hand_on(conn: &mut SqliteConnection, point_id: i64, on: bool) -> Result<(), sqlx::Error> {
    sqlx::query("UPDATE points SET hand_on = ? WHERE id = ?").bind(on).bind(point_id).execute(conn).await?;
    Ok(())
}

/// A queued point a worker may take: its id, spec, attempts and model.
pub type Queued = (i64, String, i64, Option<String>);

/// The first queued point of `solver_version` (of `model`, if given) that can start: not of a
/// chain, or after a point that is done.
pub async fn next_queued(
    conn: &mut SqliteConnection,
    solver_version: &str,
    model: Option<&str>,
) -> Result<Option<Queued>, sqlx::Error> {
    sqlx::query_as(
        "SELECT id, spec_json, attempts, json_extract(spec_json, '$.model') FROM points
         WHERE status = ?3 AND solver_version = ?1 AND (?2 IS NULL OR json_extract(spec_json, '$.model') = ?2)
         AND (after_point IS NULL OR (SELECT q.status FROM points q WHERE q.id = points.after_point) = ?4)
         ORDER BY id LIMIT 1",
    )
    .bind(solver_version)
    .bind(model)
    .bind(PointStatus::Queued)
    .bind(PointStatus::Done)
    .fetch_optional(conn)
    .await
}

/// How many one-site points of `solver_version` are queued, and how many leased.
pub async fn one_site_waiting_and_running(
    conn: &mut SqliteConnection,
    solver_version: &str,
) -> Result<(i64, i64), sqlx::Error> {
    sqlx::query_as(
        "SELECT COALESCE(SUM(status = ?1), 0), COALESCE(SUM(status = ?2), 0) FROM points
         WHERE status IN (?1, ?2) AND solver_version = ?3 AND json_extract(spec_json, '$.model') = 'one_site'",
    )
    .bind(PointStatus::Queued)
    .bind(PointStatus::Leased)
    .bind(solver_version)
    .fetch_one(conn)
    .await
}

/// Up to `limit` more queued one-site points after point `after`: id, spec, attempts.
pub async fn more_one_site(
    conn: &mut SqliteConnection,
    solver_version: &str,
    after: i64,
    limit: i64,
) -> Result<Vec<(i64, String, i64)>, sqlx::Error> {
    sqlx::query_as(
        "SELECT id, spec_json, attempts FROM points WHERE status = ? AND solver_version = ?
         AND json_extract(spec_json, '$.model') = 'one_site' AND id > ? ORDER BY id LIMIT ?",
    )
    .bind(PointStatus::Queued)
    .bind(solver_version)
    .bind(after)
    .bind(limit)
    .fetch_all(conn)
    .await
}

/// What a lease of the point tells its worker of its links: whether it keeps its state, the
/// point it starts from, whether it hands on its end state, and the spec of the point it extends.
pub type LeaseLinks = (bool, Option<i64>, bool, Option<String>);

pub async fn lease_links(conn: &mut SqliteConnection, point_id: i64) -> Result<LeaseLinks, sqlx::Error> {
    sqlx::query_as(
        "SELECT p.keep_state, p.after_point, p.hand_on, o.spec_json FROM points p
         LEFT JOIN points o ON o.id = p.extends_point WHERE p.id = ?",
    )
    .bind(point_id)
    .fetch_one(conn)
    .await
}

/// A new lease of a point.
#[derive(Debug, Clone)]
pub struct NewLease<'a> {
    pub lease_id: &'a str,
    pub worker: &'a str,
    pub now: i64,
    pub lease_ms: i64,
    /// Where the lease starts: its snapshot's fraction, 0 without one.
    pub progress: f64,
    /// It resumes from a snapshot.
    pub resumed: bool,
    /// The series rows its snapshot follows (`snapshots.series_rows`): the live rows kept.
    pub series_rows: Option<i64>,
}

/// [`Transition::Lease`]: the queued point is leased; its progress now, `None` if it was not
/// queued.
///
/// What its page showed stays: a lease that resumes from a snapshot keeps the progress the
/// point had shown (its run starts a little before it, where the snapshot was taken) and the
/// live series rows sent before the snapshot, whose run sends the later ones again; a lease that
/// starts afresh starts from 0 with no rows (the point's lease endings say it restarted).
pub async fn lease(conn: &mut SqliteConnection, point_id: i64, l: &NewLease<'_>) -> Result<Option<f64>, sqlx::Error> {
    let progress: Option<(f64,)> = sqlx::query_as(
        "UPDATE points SET status = ?, lease_id = ?, worker = ?, lease_expires_at = ?, leased_at = ?,
         progress = CASE WHEN ? THEN max(progress, ?) ELSE ? END, progress_rate = NULL, phase = NULL,
         updated_at = ?, resumes = resumes + ?
         WHERE id = ? AND status IN (SELECT value FROM json_each(?)) RETURNING progress",
    )
    .bind(PointStatus::Leased)
    .bind(l.lease_id)
    .bind(l.worker)
    .bind(l.now + l.lease_ms)
    .bind(l.now)
    .bind(l.resumed)
    .bind(l.progress)
    .bind(l.progress)
    .bind(l.now)
    .bind(i64::from(l.resumed))
    .bind(point_id)
    .bind(Transition::Lease.leaves_from_json())
    .fetch_optional(&mut *conn)
    .await?;
    if progress.is_some() {
        let kept = if l.resumed { l.series_rows.unwrap_or(0) } else { 0 };
        sqlx::query("DELETE FROM partial_series WHERE point_id = ? AND seq >= ?")
            .bind(point_id)
            .bind(kept)
            .execute(&mut *conn)
            .await?;
    }
    Ok(progress.map(|(p,)| p))
}

/// A report's point, under a lease checked to be its current one: the report's transaction.
pub(crate) struct Report<'a> {
    pub point_id: i64,
    /// The worker the lease was given to.
    pub worker: String,
    pub tx: Transaction<'a, Sqlite>,
}

/// Starts the transaction of a report on point `point_id` under `lease_id`, refusing a stale
/// lease (409 not the point's current one, 410 the current one expired) without changing
/// anything.
pub(crate) async fn open_report<'a>(
    write: &'a SqlitePool,
    point_id: i64,
    lease_id: &str,
) -> Result<Report<'a>, ApiError> {
    let mut tx = write.begin().await?;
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

/// A heartbeat: the lease renewed for `lease_ms` from `now`, with the progress and phase the
/// worker reports and the series rows it brought (JSON, in order), appended to the point's
/// live rows; returns the attempts. The progress never goes back within a lease, and its rate
/// per second is measured ([`measured_rate`]).
pub async fn renew(
    conn: &mut SqliteConnection,
    point_id: i64,
    progress: f64,
    phase: Option<&str>,
    rows: &[String],
    now: i64,
    lease_ms: i64,
) -> Result<i64, sqlx::Error> {
    let (before, heard_at, rate): (f64, i64, Option<f64>) =
        sqlx::query_as("SELECT progress, updated_at, progress_rate FROM points WHERE id = ?")
            .bind(point_id)
            .fetch_one(&mut *conn)
            .await?;
    let progress = progress.max(before);
    let rate = measured_rate(rate, (before, heard_at), (progress, now));
    let (attempts,): (i64,) = sqlx::query_as(
        "UPDATE points SET progress = ?, progress_rate = ?, phase = ?, lease_expires_at = ?, updated_at = ?
         WHERE id = ? RETURNING attempts",
    )
    .bind(progress)
    .bind(rate)
    .bind(phase)
    .bind(now + lease_ms)
    .bind(now)
    .bind(point_id)
    .fetch_one(&mut *conn)
    .await?;
    if !rows.is_empty() {
        let (next,): (i64,) = sqlx::query_as("SELECT COALESCE(MAX(seq) + 1, 0) FROM partial_series WHERE point_id = ?")
            .bind(point_id)
            .fetch_one(&mut *conn)
            .await?;
        for (i, row) in rows.iter().enumerate() {
            sqlx::query("INSERT INTO partial_series (point_id, seq, row_json) VALUES (?, ?, ?)")
                .bind(point_id)
                .bind(next + i as i64)
                .bind(row)
                .execute(&mut *conn)
                .await?;
        }
    }
    Ok(attempts)
}

/// The progress per second of a lease after a heartbeat moved it from `before` to `after`
/// (each a fraction and a time in ms): the mean of the rate it had and this interval's, so that
/// one slow or quick interval (a phase that costs more per step, a search that doubles its run)
/// moves it halfway. Unchanged by a heartbeat that came at once or moved nothing measurable.
pub fn measured_rate(rate: Option<f64>, before: (f64, i64), after: (f64, i64)) -> Option<f64> {
    let seconds = (after.1 - before.1) as f64 / 1000.0;
    if seconds <= 0.0 {
        return rate;
    }
    let now = (after.0 - before.0).max(0.0) / seconds;
    Some(rate.map_or(now, |r| 0.5 * (r + now)))
}

/// What a result is checked against: the stored spec, its solver version and the attempts.
pub async fn identity(conn: &mut SqliteConnection, point_id: i64) -> Result<(String, String, i64), sqlx::Error> {
    sqlx::query_as("SELECT spec_json, solver_version, attempts FROM points WHERE id = ?")
        .bind(point_id)
        .fetch_one(conn)
        .await
}

/// What a result stores.
#[derive(Debug)]
pub struct Finished<'a> {
    /// The outcome without its series and maps (JSON).
    pub result_json: &'a str,
    pub series_json: &'a str,
    pub provenance_json: Option<&'a str>,
    /// Each map's name, side and `.npy` bytes.
    pub maps: Vec<(&'a str, i64, Vec<u8>)>,
}

/// [`Transition::Finish`]: the leased point is done, with its result and maps; its partial
/// series goes.
pub async fn finish(conn: &mut SqliteConnection, point_id: i64, f: &Finished<'_>, now: i64) -> Result<(), sqlx::Error> {
    record_ending(&mut *conn, point_id, Ending::Finished, false, None, now).await?;
    sqlx::query(
        "UPDATE points SET status = ?, result_json = ?, series_json = ?, provenance_json = ?, progress = 1,
         phase = NULL, lease_id = NULL, lease_expires_at = NULL, last_error = NULL, finished_at = ?, updated_at = ?
         WHERE id = ? AND status IN (SELECT value FROM json_each(?))",
    )
    .bind(PointStatus::Done)
    .bind(f.result_json)
    .bind(f.series_json)
    .bind(f.provenance_json)
    .bind(now)
    .bind(now)
    .bind(point_id)
    .bind(Transition::Finish.leaves_from_json())
    .execute(&mut *conn)
    .await?;
    sqlx::query("DELETE FROM partial_series WHERE point_id = ?").bind(point_id).execute(&mut *conn).await?;
    for (name, l, npy) in &f.maps {
        sqlx::query("INSERT OR REPLACE INTO maps (point_id, name, l, npy) VALUES (?, ?, ?, ?)")
            .bind(point_id)
            .bind(name)
            .bind(l)
            .bind(npy)
            .execute(&mut *conn)
            .await?;
    }
    Ok(())
}

/// The point's chain links: whether it hands on its end state, and the point it starts from.
pub async fn chain(conn: &mut SqliteConnection, point_id: i64) -> Result<(bool, Option<i64>), sqlx::Error> {
    sqlx::query_as("SELECT hand_on, after_point FROM points WHERE id = ?").bind(point_id).fetch_one(conn).await
}

/// [`Transition::Redo`]: a done point that handed on no end state, which the next point of its
/// chain needs, runs again as an attempt (failed after `max_attempts`).
pub async fn redo(
    conn: &mut SqliteConnection,
    point_id: i64,
    max_attempts: i64,
    now: i64,
) -> Result<Changed, sqlx::Error> {
    sqlx::query(
        "UPDATE lease_endings SET ending = ?, spent = 1
         WHERE rowid = (SELECT MAX(rowid) FROM lease_endings WHERE point_id = ?) AND ending = ?",
    )
    .bind(Ending::NoEndState)
    .bind(point_id)
    .bind(Ending::Finished)
    .execute(&mut *conn)
    .await?;
    let (status, attempts): (PointStatus, i64) = sqlx::query_as(
        "UPDATE points SET attempts = attempts + 1,
             status = CASE WHEN attempts + 1 >= ?1 THEN ?4 ELSE ?5 END,
             finished_at = CASE WHEN attempts + 1 >= ?1 THEN ?2 ELSE NULL END,
             progress = 0, last_error = 'its worker handed on no end state, which the next point of its chain needs'
         WHERE id = ?3 AND status IN (SELECT value FROM json_each(?6)) RETURNING status, attempts",
    )
    .bind(max_attempts)
    .bind(now)
    .bind(point_id)
    .bind(PointStatus::Failed)
    .bind(PointStatus::Queued)
    .bind(Transition::Redo.leaves_from_json())
    .fetch_one(&mut *conn)
    .await?;
    Ok((point_id, status, attempts))
}

/// How many points other than `except` wait (queued or leased) to start from point `before`.
pub async fn waiting_on(conn: &mut SqliteConnection, before: i64, except: i64) -> Result<i64, sqlx::Error> {
    let (waiting,): (i64,) =
        sqlx::query_as("SELECT COUNT(*) FROM points WHERE after_point = ? AND id != ? AND status IN (?, ?)")
            .bind(before)
            .bind(except)
            .bind(PointStatus::Queued)
            .bind(PointStatus::Leased)
            .fetch_one(conn)
            .await?;
    Ok(waiting)
}

/// [`Transition::Fail`]: the worker reported a failure: an attempt spent; queued again when it
/// asks to `retry` and attempts are left, else failed. Its progress and live series rows stay,
/// as its page showed them, until a new lease starts ([`lease`]).
pub async fn fail(
    conn: &mut SqliteConnection,
    point_id: i64,
    retry: bool,
    reason: &str,
    max_attempts: i64,
    now: i64,
) -> Result<Changed, sqlx::Error> {
    record_ending(&mut *conn, point_id, Ending::Failed, true, Some(reason), now).await?;
    let (status, attempts): (PointStatus, i64) = sqlx::query_as(
        "UPDATE points SET attempts = attempts + 1,
             status = CASE WHEN ?1 AND attempts + 1 < ?2 THEN ?6 ELSE ?7 END,
             finished_at = CASE WHEN ?1 AND attempts + 1 < ?2 THEN NULL ELSE ?3 END,
             last_error = ?4, lease_id = NULL, lease_expires_at = NULL, updated_at = ?3
         WHERE id = ?5 AND status IN (SELECT value FROM json_each(?8)) RETURNING status, attempts",
    )
    .bind(retry)
    .bind(max_attempts)
    .bind(now)
    .bind(reason)
    .bind(point_id)
    .bind(PointStatus::Queued)
    .bind(PointStatus::Failed)
    .bind(Transition::Fail.leaves_from_json())
    .fetch_one(&mut *conn)
    .await?;
    Ok((point_id, status, attempts))
}

/// [`Transition::Release`]: the worker gave the point back (it was told to stop): queued again,
/// no attempt spent. Its progress and live series rows stay until a new lease starts.
pub async fn release(conn: &mut SqliteConnection, point_id: i64, now: i64) -> Result<Changed, sqlx::Error> {
    record_ending(&mut *conn, point_id, Ending::Released, false, None, now).await?;
    let (attempts,): (i64,) = sqlx::query_as(
        "UPDATE points SET status = ?, lease_id = NULL, lease_expires_at = NULL, phase = NULL,
         updated_at = ? WHERE id = ? AND status IN (SELECT value FROM json_each(?)) RETURNING attempts",
    )
    .bind(PointStatus::Queued)
    .bind(now)
    .bind(point_id)
    .bind(Transition::Release.leaves_from_json())
    .fetch_one(&mut *conn)
    .await?;
    Ok((point_id, PointStatus::Queued, attempts))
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
    /// `expired` (its worker died) or `restarted` (the server did).
    pub ending: Ending,
    /// It spent one of the point's attempts.
    pub spent: bool,
}

/// Whether an expired lease spends one of its point's attempts, the expiry policy. Attempts are
/// meant for points that fail or kill their worker again and again, not for a worker or a
/// server that died under a good point, so:
///
/// - a lease its worker never renewed under the server running now (`heard_at` before
///   `started_at`) lost its worker to the server's restart (the worker gave up, or died with
///   its server, as local workers do): never spent;
/// - a point's first expiry is not spent: one dead worker says nothing of the point;
/// - a later one is spent only when the lease got no further (`progress`, as its worker last
///   reported it) than the lease before it that expired: a point that kills its worker at the
///   same place every time spends an attempt each time after the first and fails after
///   `max_attempts`, while a point whose workers are killed at random is caught ever further
///   along. A point that kills its worker before it reports any progress makes none; one whose
///   last heartbeat before the crash lands a little earlier or later each time spends one
///   whenever a lease gets no further than the one before: about every other lease when the
///   jitter is random, so it fails within about `2 * max_attempts + 1` leases.
///
/// Progress is compared with the last expiry only, not with releases or restarts, which say
/// nothing of where a point kills its worker.
fn spends_attempt(heard_at: i64, started_at: i64, progress: f64, last_expired: Option<f64>) -> (Ending, bool) {
    if heard_at < started_at {
        return (Ending::Restarted, false);
    }
    (Ending::Expired, last_expired.is_some_and(|before| progress <= before))
}

/// [`Transition::Expire`]: returns the points whose lease expired to the queue, spending an
/// attempt as [`spends_attempt`] says and failing them once `max_attempts` are spent; records
/// each ending; their progress and live series rows stay until a new lease starts.
/// `started_at` is when this server started. Run on the
/// writer connection (a transaction): nothing can lease or report between its statements.
pub async fn expire(
    conn: &mut SqliteConnection,
    max_attempts: i64,
    started_at: i64,
) -> Result<Vec<Expired>, sqlx::Error> {
    let now = now_ms();
    type Lapsed = (i64, Option<String>, Option<String>, i64, f64, Option<f64>);
    let lapsed: Vec<Lapsed> = sqlx::query_as(
        "SELECT id, lease_id, worker, updated_at, progress,
                (SELECT e.progress FROM lease_endings e WHERE e.point_id = points.id AND e.ending = ?
                 ORDER BY e.rowid DESC LIMIT 1)
         FROM points WHERE status IN (SELECT value FROM json_each(?)) AND lease_expires_at < ?",
    )
    .bind(Ending::Expired)
    .bind(Transition::Expire.leaves_from_json())
    .bind(now)
    .fetch_all(&mut *conn)
    .await?;
    let mut expired = Vec::with_capacity(lapsed.len());
    for (point_id, lease_id, worker, heard_at, progress, last_expired) in lapsed {
        let (ending, spent) = spends_attempt(heard_at, started_at, progress, last_expired);
        let who = worker.as_deref().unwrap_or("?");
        let reason = match ending {
            Ending::Restarted => format!("lease lost: the server restarted and worker {who} did not report to it"),
            _ => format!("lease expired: worker {who} stopped sending heartbeats"),
        };
        record_ending(&mut *conn, point_id, ending, spent, Some(&reason), now).await?;
        let (status, attempts): (PointStatus, i64) = sqlx::query_as(
            "UPDATE points SET
                 attempts = attempts + ?1,
                 status = CASE WHEN ?1 AND attempts + 1 >= ?2 THEN ?4 ELSE ?5 END,
                 finished_at = CASE WHEN ?1 AND attempts + 1 >= ?2 THEN ?3 ELSE NULL END,
                 last_error = ?6, lease_id = NULL, lease_expires_at = NULL, updated_at = ?3
             WHERE id = ?7 RETURNING status, attempts",
        )
        .bind(spent)
        .bind(max_attempts)
        .bind(now)
        .bind(PointStatus::Failed)
        .bind(PointStatus::Queued)
        .bind(&reason)
        .bind(point_id)
        .fetch_one(&mut *conn)
        .await?;
        expired.push(Expired { point_id, status, attempts, lease_id, worker, ending, spent });
    }
    Ok(expired)
}

/// [`Transition::Cancel`] for a cancelled sweep: its waiting and running points, except those
/// another live sweep also asked for. Running points stop at their worker's next heartbeat.
pub async fn cancel_in_sweep(
    conn: &mut SqliteConnection,
    sweep_id: i64,
    now: i64,
) -> Result<Vec<Changed>, sqlx::Error> {
    sqlx::query(
        "INSERT INTO lease_endings (point_id, lease_id, worker, leased_at, ended_at, ending, spent, progress)
         SELECT id, lease_id, worker, leased_at, ?1, ?2, 0, progress FROM points
         WHERE status = ?3 AND lease_id IS NOT NULL AND id IN (SELECT point_id FROM sweep_points WHERE sweep_id = ?4)
           AND NOT EXISTS (SELECT 1 FROM sweep_points sp JOIN sweeps s ON s.id = sp.sweep_id
                           WHERE sp.point_id = points.id AND s.id != ?4 AND s.cancelled_at IS NULL)",
    )
    .bind(now)
    .bind(Ending::Cancelled)
    .bind(PointStatus::Leased)
    .bind(sweep_id)
    .execute(&mut *conn)
    .await?;
    let cancelled: Vec<(i64, i64)> = sqlx::query_as(
        "UPDATE points SET status = ?1, lease_id = NULL, lease_expires_at = NULL, finished_at = ?2, updated_at = ?2
         WHERE status IN (SELECT value FROM json_each(?3))
           AND id IN (SELECT point_id FROM sweep_points WHERE sweep_id = ?4)
           AND NOT EXISTS (SELECT 1 FROM sweep_points sp JOIN sweeps s ON s.id = sp.sweep_id
                           WHERE sp.point_id = points.id AND s.id != ?4 AND s.cancelled_at IS NULL)
         RETURNING id, attempts",
    )
    .bind(PointStatus::Cancelled)
    .bind(now)
    .bind(Transition::Cancel.leaves_from_json())
    .bind(sweep_id)
    .fetch_all(&mut *conn)
    .await?;
    Ok(cancelled.into_iter().map(|(id, attempts)| (id, PointStatus::Cancelled, attempts)).collect())
}

/// [`Transition::Cancel`] for the leased ones of points about to be deleted (`ids`, a JSON
/// array), so that their workers' next heartbeat or report is refused.
pub async fn cancel_leased(conn: &mut SqliteConnection, ids_json: &str) -> Result<Vec<Changed>, sqlx::Error> {
    let cancelled: Vec<(i64, i64)> = sqlx::query_as(
        "UPDATE points SET status = ?, lease_id = NULL, lease_expires_at = NULL
         WHERE status = ? AND id IN (SELECT value FROM json_each(?)) RETURNING id, attempts",
    )
    .bind(PointStatus::Cancelled)
    .bind(PointStatus::Leased)
    .bind(ids_json)
    .fetch_all(conn)
    .await?;
    Ok(cancelled.into_iter().map(|(id, attempts)| (id, PointStatus::Cancelled, attempts)).collect())
}

/// [`Transition::BreakChain`]: fails, for good, the queued points of the chains that wait for
/// `point_id`, which failed: they can never start. A new sweep asking for them queues them
/// again, with the point they wait for.
pub async fn break_chain(conn: &mut SqliteConnection, point_id: i64, now: i64) -> Result<Vec<Changed>, sqlx::Error> {
    sqlx::query_as(
        "WITH RECURSIVE chain(id) AS (
             SELECT id FROM points WHERE after_point = ?1
             UNION SELECT p.id FROM points p JOIN chain c ON p.after_point = c.id)
         UPDATE points SET status = ?3, finished_at = ?2, updated_at = ?2,
             last_error = 'point ' || ?1 || ', earlier in its chain, failed: this point cannot start'
         WHERE id IN (SELECT id FROM chain) AND status IN (SELECT value FROM json_each(?4))
         RETURNING id, status, attempts",
    )
    .bind(point_id)
    .bind(now)
    .bind(PointStatus::Failed)
    .bind(Transition::BreakChain.leaves_from_json())
    .fetch_all(conn)
    .await
}

/// The first sweep that asked for a point, for the logs (a point may be shared by several).
pub async fn first_sweep(pool: &SqlitePool, point_id: i64) -> Option<i64> {
    sqlx::query_as::<_, (Option<i64>,)>("SELECT MIN(sweep_id) FROM sweep_points WHERE point_id = ?")
        .bind(point_id)
        .fetch_one(pool)
        .await
        .ok()
        .and_then(|(s,)| s)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn only_a_point_that_dies_where_it_died_before_spends_an_attempt() {
        let started = 1_000;
        // Not heard from since the server started: the restart's, whatever the progress.
        assert_eq!(spends_attempt(999, started, 0.0, Some(0.5)), (Ending::Restarted, false));
        // A first death is free, even before any progress.
        assert_eq!(spends_attempt(1_000, started, 0.0, None), (Ending::Expired, false));
        // Further than the last death: free; as far or less: spent.
        assert_eq!(spends_attempt(2_000, started, 0.6, Some(0.5)), (Ending::Expired, false));
        assert_eq!(spends_attempt(2_000, started, 0.5, Some(0.5)), (Ending::Expired, true));
        assert_eq!(spends_attempt(2_000, started, 0.0, Some(0.0)), (Ending::Expired, true));
    }
}
