//! Points: their status and result (with what made it), their time series (live while they run;
//! the rows are also what a sweep's `series.csv` joins), their maps.

use axum::extract::{Path, Query, State};
use axum::http::header;
use axum::response::{IntoResponse, Response};
use axum::Json;
use serde::Deserialize;
use serde_json::{json, Value};
use yieldsweep_core::observe::SERIES_COLUMNS;
use yieldsweep_core::outcome::FieldMap;

use crate::expand::SpecError;
use crate::http::error::ApiError;
use crate::http::routes::{parse_id, Routes};
use crate::store::status::PointStatus;
use crate::store::{files, points, snapshots};
use crate::views::colormap;
use crate::views::series::{series_line, series_rows};
use crate::AppState;

pub fn routes() -> Routes {
    Routes::new()
        .get("/api/points/{id}", show)
        .get("/api/points/{id}/series.csv", series_csv)
        .get("/api/points/{id}/maps/{name}", map)
        .get("/api/points/{id}/state.npz", download)
}

type PointRow = (
    String,
    PointStatus,
    i64,
    f64,
    Option<String>,
    Option<String>,
    Option<String>,
    Option<String>,
    i64,
    Option<i64>,
    String,
    i64,
);

#[utoipa::path(get, path = "/api/points/{id}", tag = "points", operation_id = "show_point",
    params(("id" = i64, Path, description = "The point's id")),
    responses((status = 200, description = "The point: status, spec, result, provenance, snapshot, how each lease ended, links", body = Object)))]
async fn show(State(state): State<AppState>, Path(id): Path<String>) -> Result<Json<Value>, ApiError> {
    let id = parse_id("point", &id)?;
    let row: Option<PointRow> = sqlx::query_as(
        "SELECT key, status, attempts, progress, phase, worker, last_error, result_json, created_at, finished_at, spec_json,
         resumes FROM points WHERE id = ?",
    )
    .bind(id)
    .fetch_optional(&state.db.read)
    .await?;
    let (key, status, attempts, progress, phase, worker, last_error, result, created_at, finished_at, spec, resumes) =
        row.ok_or_else(|| ApiError::not_found("point", id))?;
    let snapshot = snapshots::info(&mut *state.db.read.acquire().await?, id).await?;
    let sweeps: Vec<(i64,)> = sqlx::query_as("SELECT sweep_id FROM sweep_points WHERE point_id = ? ORDER BY sweep_id")
        .bind(id)
        .fetch_all(&state.db.read)
        .await?;
    let (after_point, extends_point, provenance): (Option<i64>, Option<i64>, Option<String>) =
        sqlx::query_as("SELECT after_point, extends_point, provenance_json FROM points WHERE id = ?")
            .bind(id)
            .fetch_one(&state.db.read)
            .await?;
    let next: Vec<(i64,)> = sqlx::query_as("SELECT id FROM points WHERE after_point = ? ORDER BY id")
        .bind(id)
        .fetch_all(&state.db.read)
        .await?;
    let parse = |s: &str| serde_json::from_str::<Value>(s).map_err(anyhow::Error::from);
    Ok(Json(json!({
        "id": id, "key": key, "status": status, "attempts": attempts, "progress": progress, "phase": phase,
        "worker": worker, "last_error": last_error, "created_at": created_at, "finished_at": finished_at,
        "spec": parse(&spec)?,
        "result": result.as_deref().map(parse).transpose()?,
        // The build, machine and run that made the result (protocol's `Provenance`; null for a
        // result from before workers sent it).
        "provenance": provenance.as_deref().map(parse).transpose()?,
        "sweeps": sweeps.into_iter().map(|(s,)| s).collect::<Vec<_>>(),
        // The newest snapshot kept while the point runs, and how many leases resumed from one.
        "snapshot": snapshot,
        "resumes": resumes,
        // How each lease ended, and whether it spent one of the attempts.
        "leases": points::endings(&state.db.read, id).await?,
        "series_url": format!("/api/points/{id}/series.csv"),
        // The final fields, when a sweep asked to keep them.
        "state": files::kept(&state.config.data_dir, id)
            .map(|bytes| json!({ "bytes": bytes, "url": format!("/api/points/{id}/state.npz") })),
        // Chains: the point whose end state this one started from, and those that start from
        // this one's.
        "after_point": after_point,
        "next_points": next.into_iter().map(|(n,)| n).collect::<Vec<_>>(),
        // An extension: the point whose final snapshot it went on from.
        "extends_point": extends_point,
    })))
}

/// The series: the full one once done, the rows heartbeats brought so far while running.
#[utoipa::path(get, path = "/api/points/{id}/series.csv", tag = "points", operation_id = "point_series_csv",
    params(("id" = i64, Path, description = "The point's id")),
    responses(
        (status = 200, description = "The point's time series (live while it runs)",
         content_type = "text/csv", body = String)))]
async fn series_csv(State(state): State<AppState>, Path(id): Path<String>) -> Result<Response, ApiError> {
    let id = parse_id("point", &id)?;
    let rows = series_rows(&state.db.read, id).await?.ok_or_else(|| ApiError::not_found("point", id))?;
    let mut text = SERIES_COLUMNS.join(",");
    text.push('\n');
    for row in &rows {
        text.push_str(&series_line(row));
        text.push('\n');
    }
    Ok(([(header::CONTENT_TYPE, "text/csv; charset=utf-8")], text).into_response())
}

#[derive(Debug, Deserialize)]
struct MapQuery {
    /// `png` (default) or `npy`.
    format: Option<String>,
}

/// `maps/NAME` (PNG, viridis), `maps/NAME?format=npy` or `maps/NAME.npy` (float64 `.npy`).
#[utoipa::path(get, path = "/api/points/{id}/maps/{name}", tag = "points",
    params(
        ("id" = i64, Path, description = "The point's id"),
        ("name" = String, Path, description = "A map's name; `NAME.npy` for the `.npy`"),
        ("format" = Option<String>, Query, description = "`png` (default) or `npy`")),
    responses(
        (status = 200, description = "The map: a viridis PNG, or float64 `.npy`",
         content(([u8] = "image/png"), ([u8] = "application/octet-stream")))))]
async fn map(
    State(state): State<AppState>,
    Path((id, name)): Path<(String, String)>,
    Query(q): Query<MapQuery>,
) -> Result<Response, ApiError> {
    let id = parse_id("point", &id)?;
    let (name, format) = match name.strip_suffix(".npy") {
        Some(stem) => (stem.to_string(), "npy".to_string()),
        None => match name.strip_suffix(".png") {
            Some(stem) => (stem.to_string(), "png".to_string()),
            None => (name, q.format.unwrap_or_else(|| "png".into())),
        },
    };
    let stored: Option<(i64, Vec<u8>)> = sqlx::query_as("SELECT l, npy FROM maps WHERE point_id = ? AND name = ?")
        .bind(id)
        .bind(&name)
        .fetch_optional(&state.db.read)
        .await?;
    let (l, npy) = stored.ok_or_else(|| ApiError::not_found("map", format!("{name} of point {id}")))?;
    match format.as_str() {
        "npy" => Ok(([(header::CONTENT_TYPE, "application/octet-stream")], npy).into_response()),
        "png" => {
            let map = FieldMap { name, l: l as usize, values: decode_npy_values(&npy)? };
            Ok(([(header::CONTENT_TYPE, "image/png")], colormap::png(&map)).into_response())
        }
        other => Err(SpecError::query("format", format!("unknown format {other:?}"), "png, npy").into()),
    }
}

/// The float64 values of an `.npy` written by `yieldsweep_core::npy::encode`.
fn decode_npy_values(npy: &[u8]) -> Result<Vec<f64>, ApiError> {
    let header_len = npy.get(8..10).map(|b| u16::from_le_bytes([b[0], b[1]]) as usize);
    let data = header_len.and_then(|h| npy.get(10 + h..)).ok_or_else(|| anyhow::anyhow!("stored map is not .npy"))?;
    Ok(data.chunks_exact(8).map(|c| f64::from_le_bytes(c.try_into().expect("8 bytes"))).collect())
}

#[utoipa::path(get, path = "/api/points/{id}/state.npz", tag = "points", operation_id = "download_state",
    params(("id" = i64, Path, description = "The point's id")),
    responses(
        (status = 200, description = "The point's final state, an `.npz` archive (kept when its sweep asked)",
         body = [u8])))]
async fn download(State(state): State<AppState>, Path(id): Path<String>) -> Result<Response, ApiError> {
    let point_id = parse_id("point", &id)?;
    let row: Option<(PointStatus, bool, String)> =
        sqlx::query_as("SELECT status, keep_state, json_extract(spec_json, '$.model') FROM points WHERE id = ?")
            .bind(point_id)
            .fetch_optional(&state.db.read)
            .await?;
    let (status, keep, model) = row.ok_or_else(|| ApiError::not_found("point", point_id))?;
    let path = files::state_file(&state.config.data_dir, point_id);
    let bytes = match std::fs::read(&path) {
        Ok(b) => b,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => {
            let why = if model != "lattice" {
                "it is a one-site point, which has no fields".to_string()
            } else if !keep {
                "no sweep asked to keep it: submit the sweep with \"keep_state\": true (a point done before \
                 that is not run again)"
                    .to_string()
            } else if status != PointStatus::Done {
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
