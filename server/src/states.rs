//! Final states of finished points: when a sweep asks for them (`"keep_state": true`), the
//! worker uploads its point's final fields as a NumPy `.npz` archive before its result
//! (`PUT /api/worker/points/{id}/state`), and a reader downloads them
//! (`GET /api/points/{id}/state.npz`): `e1`, `e2`, `e3`, the basins' centres and half-widths of
//! `e2` and `e3`, the plastic events per site (`L x L`, axis 0 = x), the time and the strain of
//! the first replica (`yieldsweep_core::scenes::Fields::final_arrays`).
//!
//! The archive is a file beside the database, `<data-dir>/states/<point_id>.npz`, written
//! atomically; it stays as long as the database does.
//!
//! End states of chains: a point whose successor in a chain (`continue_along`) waits for it
//! hands on its replicas' end state, a sealed snapshot, before its result
//! (`PUT /api/worker/points/{id}/end-state`), kept as `<data-dir>/states/<point_id>.end` until
//! no successor waits; the successor's worker downloads it
//! (`GET /api/worker/points/{id}/start-state`, under the successor's lease).

use std::path::{Path as FsPath, PathBuf};

use axum::body::Bytes;
use axum::extract::{DefaultBodyLimit, Path, Query, State};
use axum::http::header;
use axum::response::{IntoResponse, Response};
use axum::routing::{get, put};
use axum::{Json, Router};
use serde_json::{json, Value};

use crate::error::ApiError;
use crate::expand::SpecError;
use crate::lease::open_report;
use crate::snapshots::LeaseQuery;
use crate::sweeps::parse_id;
use crate::AppState;

pub fn router(max_bytes: usize) -> Router<AppState> {
    Router::new()
        .route("/api/worker/points/{id}/state", put(upload))
        .route("/api/worker/points/{id}/end-state", put(upload_end_state))
        .route("/api/worker/points/{id}/start-state", get(download_start_state))
        .route("/api/points/{id}/state.npz", get(download))
        .layer(DefaultBodyLimit::max(max_bytes))
}

/// Where a point's final state is kept.
pub fn file(data_dir: &FsPath, point_id: i64) -> PathBuf {
    data_dir.join("states").join(format!("{point_id}.npz"))
}

/// The size of a point's kept final state, if there is one.
pub fn kept(data_dir: &FsPath, point_id: i64) -> Option<u64> {
    std::fs::metadata(file(data_dir, point_id)).ok().map(|m| m.len())
}

/// Where a point's end state is kept for its successors in a chain.
pub fn end_file(data_dir: &FsPath, point_id: i64) -> PathBuf {
    data_dir.join("states").join(format!("{point_id}.end"))
}

/// The size of a point's kept end state, if there is one.
pub fn end_state(data_dir: &FsPath, point_id: i64) -> Option<u64> {
    std::fs::metadata(end_file(data_dir, point_id)).ok().map(|m| m.len())
}

/// Removes a point's end state once no successor waits for it.
pub fn forget_end_state(data_dir: &FsPath, point_id: i64) -> std::io::Result<()> {
    match std::fs::remove_file(end_file(data_dir, point_id)) {
        Err(e) if e.kind() != std::io::ErrorKind::NotFound => Err(e),
        _ => Ok(()),
    }
}

async fn upload_end_state(
    State(state): State<AppState>,
    Path(id): Path<String>,
    Query(q): Query<LeaseQuery>,
    body: Bytes,
) -> Result<Json<Value>, ApiError> {
    let sealed = yieldsweep_core::snapshot::identity_in(&body).ok();
    let valid = sealed
        .is_some_and(|i| i.starts_with("end of "))
        .then_some(())
        .ok_or_else(|| SpecError::query("end_state", "not an end state", "the point's sealed end state"));
    keep_upload(&state, &id, &q, &body, valid, end_file, "end state kept").await
}

/// Keeps what a worker uploads for the point it leases (refused unless `valid`), written
/// atomically where `path_of` puts it.
async fn keep_upload(
    state: &AppState,
    id: &str,
    q: &LeaseQuery,
    body: &[u8],
    valid: Result<(), SpecError>,
    path_of: fn(&FsPath, i64) -> PathBuf,
    what: &'static str,
) -> Result<Json<Value>, ApiError> {
    let report = open_report(state, id, &q.lease_id).await?;
    let point_id = report.point_id;
    drop(report);
    valid?;
    let path = path_of(&state.config.data_dir, point_id);
    yieldsweep_core::snapshot::write_file(&path, body)
        .map_err(|e| anyhow::Error::from(e).context(format!("writing {}", path.display())))?;
    tracing::info!(point_id, lease_id = q.lease_id, bytes = body.len(), "{what}");
    Ok(Json(json!({ "kept": true, "bytes": body.len() })))
}

/// The end state a leased point of a chain starts from: its predecessor's.
async fn download_start_state(
    State(state): State<AppState>,
    Path(id): Path<String>,
    Query(q): Query<LeaseQuery>,
) -> Result<Response, ApiError> {
    let mut report = open_report(&state, &id, &q.lease_id).await?;
    let (after,): (Option<i64>,) = sqlx::query_as("SELECT after_point FROM points WHERE id = ?")
        .bind(report.point_id)
        .fetch_one(&mut *report.tx)
        .await?;
    let point_id = report.point_id;
    drop(report);
    let Some(before) = after else {
        return Err(ApiError::Absent(format!(
            "point {point_id} starts from the uniform state, not from another point"
        )));
    };
    let path = end_file(&state.config.data_dir, before);
    match std::fs::read(&path) {
        Ok(bytes) => Ok(([(header::CONTENT_TYPE, "application/octet-stream")], bytes).into_response()),
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => {
            Err(ApiError::Absent(format!("point {before}, which point {point_id} starts from, kept no end state")))
        }
        Err(e) => Err(anyhow::Error::from(e).context(format!("reading {}", path.display())).into()),
    }
}

async fn upload(
    State(state): State<AppState>,
    Path(id): Path<String>,
    Query(q): Query<LeaseQuery>,
    body: Bytes,
) -> Result<Json<Value>, ApiError> {
    // A zip archive begins with a local file header.
    let valid = body
        .starts_with(b"PK\x03\x04")
        .then_some(())
        .ok_or_else(|| SpecError::query("state", "not an .npz archive", "the point's final state as an .npz archive"));
    keep_upload(&state, &id, &q, &body, valid, file, "final state kept").await
}

async fn download(State(state): State<AppState>, Path(id): Path<String>) -> Result<Response, ApiError> {
    let point_id = parse_id("point", &id)?;
    let row: Option<(String, bool, String)> =
        sqlx::query_as("SELECT status, keep_state, json_extract(spec_json, '$.model') FROM points WHERE id = ?")
            .bind(point_id)
            .fetch_optional(&state.db.read)
            .await?;
    let (status, keep, model) = row.ok_or_else(|| ApiError::not_found("point", point_id))?;
    let path = file(&state.config.data_dir, point_id);
    let bytes = match std::fs::read(&path) {
        Ok(b) => b,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => {
            let why = if model != "lattice" {
                "it is a one-site point, which has no fields".to_string()
            } else if !keep {
                "no sweep asked to keep it: submit the sweep with \"keep_state\": true (a point done before \
                 that is not run again)"
                    .to_string()
            } else if status != "done" {
                format!("it is {status}: the state is kept when the point is done")
            } else {
                "its worker did not deliver it (see the worker's log)".to_string()
            };
            return Err(ApiError::Absent(format!("point {point_id} has no final state: {why}")));
        }
        Err(e) => return Err(anyhow::Error::from(e).context(format!("reading {}", path.display())).into()),
    };
    let name = format!("attachment; filename=\"point-{point_id}-state.npz\"");
    Ok(([(header::CONTENT_TYPE, "application/octet-stream".to_string()), (header::CONTENT_DISPOSITION, name)], bytes)
        .into_response())
}
