//! Sweep-level fits and figures, recomputed from the done points on every request (so they follow
//! the sweep as points complete): `GET /api/sweeps/{id}/fits` (JSON), `/fits.csv`, and the
//! scene's paper figure with fits and theory lines (`yieldsweep-figure`) as data, `/figure.json`
//! (what the dashboard draws), and rendered, `/figure.svg`, `/figure.png`.
//!
//! The slip-angle theories use the friction angles measured in this same model, from sweeps of the
//! same material, or the paper's, as the query chooses ([`crate::friction`]); `fits.json` says
//! which sweep each came from (`friction`), the figure says it under the plot, and the
//! `friction_used` rows give the values.

use std::collections::HashMap;

use axum::extract::{Path, Query, State};
use axum::http::header;
use axum::response::{IntoResponse, Response};
use axum::Json;
use serde_json::{json, Value};
use yieldsweep_core::analysis::sweep::{sweep_fits, FitRow, PointRow};
use yieldsweep_core::observe::SeriesRow;
use yieldsweep_core::outcome::Scalar;
use yieldsweep_core::spec::{PointSpec, SceneKind};

use yieldsweep_figure::model::Figure;
use yieldsweep_figure::plot;
use yieldsweep_figure::scenes::{self, FigurePoint};

use crate::error::ApiError;
use crate::friction::{self, Choice, Sources};
use crate::routes::Routes;
use crate::status::PointStatus;
use crate::sweeps::{parse_id, summary};
use crate::AppState;

pub fn routes() -> Routes {
    Routes::new()
        .get("/api/sweeps/{id}/fits", fits_json)
        .get("/api/sweeps/{id}/fits.csv", fits_csv)
        .get("/api/sweeps/{id}/figure.json", figure_json)
        .get("/api/sweeps/{id}/figure.svg", figure_svg)
        .get("/api/sweeps/{id}/figure.png", figure_png)
}

/// A sweep's scene (from its stored spec) and its done points, with their series when `for_figure`
/// and the scene's figure draws them.
pub(crate) async fn done_points(
    state: &AppState,
    sweep_id: i64,
    for_figure: bool,
) -> Result<(SceneKind, Vec<FigurePoint>), ApiError> {
    summary(&state.db.read, sweep_id).await?;
    let (spec_json,): (String,) =
        sqlx::query_as("SELECT spec_json FROM sweeps WHERE id = ?").bind(sweep_id).fetch_one(&state.db.read).await?;
    let spec: Value = serde_json::from_str(&spec_json).map_err(anyhow::Error::from)?;
    let scene: SceneKind = serde_json::from_value(spec.get("scene").cloned().unwrap_or(json!("steady_state")))
        .map_err(anyhow::Error::from)?;
    let with_series = for_figure && scenes::draws_series(scene);
    let rows: Vec<(i64, String, Option<String>, Option<String>)> = sqlx::query_as(
        "SELECT p.id, p.spec_json, p.result_json, CASE WHEN ? THEN p.series_json END FROM sweep_points sp
         JOIN points p ON p.id = sp.point_id WHERE sp.sweep_id = ? AND p.status = ? ORDER BY sp.position",
    )
    .bind(with_series)
    .bind(sweep_id)
    .bind(PointStatus::Done)
    .fetch_all(&state.db.read)
    .await?;
    let mut points = Vec::with_capacity(rows.len());
    for (id, spec, result, series) in rows {
        let spec: PointSpec = serde_json::from_str(&spec).map_err(anyhow::Error::from)?;
        let result: Value = result
            .as_deref()
            .map(serde_json::from_str)
            .transpose()
            .map_err(anyhow::Error::from)?
            .unwrap_or(Value::Null);
        let scalars: Vec<Scalar> =
            serde_json::from_value(result.get("scalars").cloned().unwrap_or(json!([]))).map_err(anyhow::Error::from)?;
        let series: Vec<SeriesRow> =
            series.as_deref().map(serde_json::from_str).transpose().map_err(anyhow::Error::from)?.unwrap_or_default();
        points.push(FigurePoint { id, spec, scalars, series });
    }
    Ok((scene, points))
}

pub(crate) fn rows(points: &[FigurePoint]) -> Vec<PointRow<'_>> {
    points.iter().map(|p| PointRow { spec: &p.spec, scalars: &p.scalars }).collect()
}

/// A sweep's scene, done points and fits; for a slip sweep also where its friction angles came
/// from.
pub(crate) struct Computed {
    pub scene: SceneKind,
    pub points: Vec<FigurePoint>,
    pub fits: Vec<FitRow>,
    pub friction: Option<Sources>,
}

/// A sweep's scene, its done points (with series when `for_figure` and the figure draws them),
/// its fits and, for a slip sweep, where its friction angles came from.
pub(crate) async fn compute(
    state: &AppState,
    sweep_id: i64,
    for_figure: bool,
    choice: &Choice,
) -> Result<Computed, ApiError> {
    let (scene, points) = done_points(state, sweep_id, for_figure).await?;
    let friction = if scene == SceneKind::SlipOrientation {
        Some(friction::sources(state, sweep_id, choice).await?)
    } else {
        None
    };
    let fits = sweep_fits(scene, &rows(&points), friction.as_ref().map(Sources::friction).unwrap_or_default());
    Ok(Computed { scene, points, fits, friction })
}

fn fit_json(f: &FitRow) -> Value {
    json!({ "fit": f.fit, "alpha": f.alpha, "name": f.name, "value": f.value, "error": f.error, "points": f.points })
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

/// What `/fits` answers (also the bundle's `fits.json`).
pub async fn fits_value(state: &AppState, sweep_id: i64, choice: &Choice) -> Result<Value, ApiError> {
    let c = compute(state, sweep_id, false, choice).await?;
    let mut body = json!({
        "sweep_id": sweep_id, "scene": c.scene.name(), "done_points": c.points.len(),
        "fits": c.fits.iter().map(fit_json).collect::<Vec<_>>(),
    });
    if let Some(f) = &c.friction {
        body["friction"] = f.json();
    }
    Ok(body)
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

/// The sweep's figure (`figure.svg` draws it; so does the bundle's).
pub async fn figure(state: &AppState, sweep_id: i64, choice: &Choice) -> Result<Figure, ApiError> {
    let c = compute(state, sweep_id, true, choice).await?;
    Ok(with_notes(scenes::figure(c.scene, &c.points, &c.fits), &c))
}

/// The figure a request asks for: sweep `id` (as the path gives it), friction from the query.
async fn asked_figure(state: &AppState, id: &str, query: &HashMap<String, String>) -> Result<Figure, ApiError> {
    figure(state, parse_id("sweep", id)?, &Choice::from_query(query)?).await
}

/// `figure` with the notes of what its theory lines took (a slip sweep's friction sources).
pub(crate) fn with_notes(mut figure: Figure, c: &Computed) -> Figure {
    if let Some(f) = &c.friction {
        figure.notes = vec![f.phi.caption(), f.phi0.caption()];
    }
    figure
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
