//! A sweep's results table (`crate::views::results` says its columns):
//! `GET /api/sweeps/{id}/results.csv` for papers and spreadsheets, `results.json` for programs.

use axum::extract::{Path, State};
use axum::response::Response;
use axum::Json;
use serde_json::Value;

use crate::http::error::ApiError;
use crate::http::routes::{parse_id, Routes};
use crate::views::results::{csv_response, json_rows, table};
use crate::AppState;

pub fn routes() -> Routes {
    Routes::new().get("/api/sweeps/{id}/results.csv", csv_results).get("/api/sweeps/{id}/results.json", json_results)
}

#[utoipa::path(get, path = "/api/sweeps/{id}/results.csv", tag = "sweeps",
    params(("id" = i64, Path, description = "The sweep's id")),
    responses(
        (status = 200,
         description = "One row per point (the module doc of `export.rs` lists the columns)",
         content_type = "text/csv", body = String)))]
async fn csv_results(State(state): State<AppState>, Path(id): Path<String>) -> Result<Response, ApiError> {
    let id = parse_id("sweep", &id)?;
    csv_response(&table(&state, id).await?)
}

#[utoipa::path(get, path = "/api/sweeps/{id}/results.json", tag = "sweeps",
    params(("id" = i64, Path, description = "The sweep's id")),
    responses((status = 200, description = "The rows of `results.csv` as objects", body = Vec<Object>)))]
async fn json_results(State(state): State<AppState>, Path(id): Path<String>) -> Result<Json<Vec<Value>>, ApiError> {
    let id = parse_id("sweep", &id)?;
    Ok(Json(json_rows(table(&state, id).await?)))
}
