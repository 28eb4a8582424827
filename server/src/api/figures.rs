//! Sweep-level fits and figures, recomputed from the done points on every request (so they follow
//! the sweep as points complete; `crate::science::fits` computes them): `GET
//! /api/sweeps/{id}/fits` (JSON), `/fits.csv`, and the scene's paper figure with fits and theory
//! lines (`yieldsweep-figure`) as data, `/figure.json` (what the dashboard draws), and rendered,
//! `/figure.svg`, `/figure.png`.
//!
//! The slip-angle theories use the friction angles measured in this same model, from sweeps of the
//! same material, or the paper's, as the query chooses ([`crate::science::friction`]); `fits.json` says
//! which sweep each came from (`friction`), the figure says it under the plot, and the
//! `friction_used` rows give the values.

use std::collections::HashMap;

use axum::extract::{Path, Query, State};
use axum::http::header;
use axum::response::{IntoResponse, Response};
use axum::Json;
use serde_json::Value;
use yieldsweep_figure::model::Figure;
use yieldsweep_figure::plot;

use crate::http::error::ApiError;
use crate::http::routes::{parse_id, Routes};
use crate::science::fits::{compute, figure, fits_value};
use crate::science::friction::Choice;
use crate::AppState;

pub fn routes() -> Routes {
    Routes::new()
        .get("/api/sweeps/{id}/fits", fits_json)
        .get("/api/sweeps/{id}/fits.csv", fits_csv)
        .get("/api/sweeps/{id}/figure.json", figure_json)
        .get("/api/sweeps/{id}/figure.svg", figure_svg)
        .get("/api/sweeps/{id}/figure.png", figure_png)
}

#[utoipa::path(get, path = "/api/sweeps/{id}/fits", tag = "sweeps",
    params(("id" = i64, Path, description = "The sweep's id"), FrictionParams),
    responses((status = 200, description = "The sweep's fits, from its done points; for a slip sweep also \
        `friction`: where `phi` and `phi0` came from (a sweep, with its id, name, B and L, or the paper) and why",
        body = Object)))]
async fn fits_json(
    State(state): State<AppState>,
    Path(id): Path<String>,
    Query(query): Query<HashMap<String, String>>,
) -> Result<Json<Value>, ApiError> {
    let choice = Choice::from_query(&query)?;
    Ok(Json(fits_value(&state, parse_id("sweep", &id)?, &choice).await?))
}

fn cell(v: Option<f64>) -> String {
    v.map(|x| x.to_string()).unwrap_or_default()
}

#[utoipa::path(get, path = "/api/sweeps/{id}/fits.csv", tag = "sweeps",
    params(("id" = i64, Path, description = "The sweep's id"), FrictionParams),
    responses((status = 200, description = "The fits as a table", content_type = "text/csv", body = String)))]
async fn fits_csv(
    State(state): State<AppState>,
    Path(id): Path<String>,
    Query(query): Query<HashMap<String, String>>,
) -> Result<Response, ApiError> {
    let choice = Choice::from_query(&query)?;
    let id = parse_id("sweep", &id)?;
    let c = compute(&state, id, false, &choice).await?;
    let mut text = String::from("fit,alpha,name,value,error,points\n");
    for f in &c.fits {
        text.push_str(&format!("{},{},{},{},{},{}\n", f.fit, cell(f.alpha), f.name, f.value, cell(f.error), f.points));
    }
    Ok(([(header::CONTENT_TYPE, "text/csv; charset=utf-8")], text).into_response())
}

/// The figure a request asks for: sweep `id` (as the path gives it), friction from the query.
async fn asked_figure(state: &AppState, id: &str, query: &HashMap<String, String>) -> Result<Figure, ApiError> {
    figure(state, parse_id("sweep", id)?, &Choice::from_query(query)?).await
}

/// The query of the fits and figure routes: where a slip sweep's theories take their friction
/// angles from (ignored by other scenes).
#[derive(utoipa::IntoParams)]
#[into_params(parameter_in = Query)]
#[allow(dead_code)] // Documents the query only; the handlers parse it with `friction::Choice`.
struct FrictionParams {
    /// `matched` (default): from the failure-envelope and local-friction sweeps of the same `B`;
    /// `paper`: the paper's `phi = phi0 = 1.1 alpha`.
    friction: Option<String>,
    /// Take `phi` from this failure-envelope sweep.
    phi_sweep: Option<i64>,
    /// Take `phi0` from this local-friction sweep.
    phi0_sweep: Option<i64>,
}

#[utoipa::path(get, path = "/api/sweeps/{id}/figure.json", tag = "sweeps",
    params(("id" = i64, Path, description = "The sweep's id"), FrictionParams),
    responses((status = 200, description = "The scene's figure as data: panels (title, axes with scale, range and \
        ticks), layers of points (x, y, error, point id) and lines (fits, theory), colours and legend labels; \
        `figure.svg` draws the same", body = Object)))]
async fn figure_json(
    State(state): State<AppState>,
    Path(id): Path<String>,
    Query(query): Query<HashMap<String, String>>,
) -> Result<Json<Figure>, ApiError> {
    Ok(Json(asked_figure(&state, &id, &query).await?))
}

#[utoipa::path(get, path = "/api/sweeps/{id}/figure.svg", tag = "sweeps",
    params(("id" = i64, Path, description = "The sweep's id"), FrictionParams),
    responses(
        (status = 200, description = "The scene's figure with fits and theory lines",
         content_type = "image/svg+xml", body = String)))]
async fn figure_svg(
    State(state): State<AppState>,
    Path(id): Path<String>,
    Query(query): Query<HashMap<String, String>>,
) -> Result<Response, ApiError> {
    let svg = asked_figure(&state, &id, &query).await?.svg();
    Ok(([(header::CONTENT_TYPE, "image/svg+xml")], svg).into_response())
}

#[utoipa::path(get, path = "/api/sweeps/{id}/figure.png", tag = "sweeps",
    params(("id" = i64, Path, description = "The sweep's id"), FrictionParams),
    responses((status = 200, description = "`figure.svg` as a PNG", content_type = "image/png", body = [u8])))]
async fn figure_png(
    State(state): State<AppState>,
    Path(id): Path<String>,
    Query(query): Query<HashMap<String, String>>,
) -> Result<Response, ApiError> {
    let svg = asked_figure(&state, &id, &query).await?.svg();
    let png = tokio::task::spawn_blocking(move || plot::rasterize(&svg)).await.map_err(anyhow::Error::from)??;
    Ok(([(header::CONTENT_TYPE, "image/png")], png).into_response())
}
