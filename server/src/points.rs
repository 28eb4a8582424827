//! Points: their status and result (with what made it), their time series (live while they run;
//! the rows are also what a sweep's `series.csv` joins), their maps.

use axum::extract::{Path, Query, State};
use axum::http::header;
use axum::response::{IntoResponse, Response};
use axum::Json;
use serde::Deserialize;
use serde_json::{json, Value};
use sqlx::SqlitePool;
use yieldsweep_core::observe::{SeriesRow, SERIES_COLUMNS};
use yieldsweep_core::outcome::FieldMap;

use crate::colormap;
use crate::error::ApiError;
use crate::routes::Routes;
use crate::status::PointStatus;
use crate::sweeps::parse_id;
use crate::AppState;

pub fn routes() -> Routes {
    Routes::new()
        .get("/api/points/{id}", show)
        .get("/api/points/{id}/series.csv", series_csv)
        .get("/api/points/{id}/maps/{name}", map)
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

#[utoipa::path(get, path = "/api/points/{id}", tag = "points",
    params(("id" = i64, Path, description = "The point's id")),
    responses((status = 200, description = "The point: status, spec, result, provenance, snapshot, links", body = Object)))]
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
    let snapshot = crate::snapshots::info(&mut *state.db.read.acquire().await?, id).await?;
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
        "series_url": format!("/api/points/{id}/series.csv"),
        // The final fields, when a sweep asked to keep them.
        "state": crate::states::kept(&state.config.data_dir, id)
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
#[utoipa::path(get, path = "/api/points/{id}/series.csv", tag = "points",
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

/// A point's series rows: the full series once done, the rows heartbeats brought so far while
/// it runs; `None` when there is no such point.
pub async fn series_rows(db: &SqlitePool, id: i64) -> Result<Option<Vec<SeriesRow>>, ApiError> {
    let stored: Option<(Option<String>,)> =
        sqlx::query_as("SELECT series_json FROM points WHERE id = ?").bind(id).fetch_optional(db).await?;
    let Some((series,)) = stored else { return Ok(None) };
    let rows = match series {
        Some(s) => serde_json::from_str(&s).map_err(anyhow::Error::from)?,
        None => {
            let partial: Vec<(String,)> =
                sqlx::query_as("SELECT row_json FROM partial_series WHERE point_id = ? ORDER BY seq")
                    .bind(id)
                    .fetch_all(db)
                    .await?;
            partial.iter().map(|(r,)| serde_json::from_str(r)).collect::<Result<_, _>>().map_err(anyhow::Error::from)?
        }
    };
    Ok(Some(rows))
}

/// A series row as a CSV line (no newline): its values in [`SERIES_COLUMNS`] order.
pub fn series_line(row: &SeriesRow) -> String {
    row.values().iter().map(f64::to_string).collect::<Vec<_>>().join(",")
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
        other => Err(crate::expand::SpecError::query("format", format!("unknown format {other:?}"), "png, npy").into()),
    }
}

/// The float64 values of an `.npy` written by `yieldsweep_core::npy::encode`.
fn decode_npy_values(npy: &[u8]) -> Result<Vec<f64>, ApiError> {
    let header_len = npy.get(8..10).map(|b| u16::from_le_bytes([b[0], b[1]]) as usize);
    let data = header_len.and_then(|h| npy.get(10 + h..)).ok_or_else(|| anyhow::anyhow!("stored map is not .npy"))?;
    Ok(data.chunks_exact(8).map(|c| f64::from_le_bytes(c.try_into().expect("8 bytes"))).collect())
}
