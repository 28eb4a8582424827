//! Sweep-level fits and figures, recomputed from the done points on every request (so they follow
//! the sweep as points complete): `GET /api/sweeps/{id}/fits` (JSON), `/fits.csv`, and the
//! scene's paper figure with fits and theory lines (`yieldsweep-figure`) as data, `/figure.json`
//! (what the dashboard draws), and rendered, `/figure.svg`, `/figure.png`.
//!
//! The slip-angle theories use the friction angles measured in this same model: the newest
//! failure-envelope sweep gives `phi(alpha)`, the newest local-friction sweep `phi0(alpha)`; the
//! paper's `1.1 alpha` stands in until such sweeps exist (the `friction_used` rows say which).

use axum::extract::{Path, State};
use axum::http::header;
use axum::response::{IntoResponse, Response};
use axum::Json;
use serde_json::{json, Value};
use yieldsweep_core::analysis::sweep::{sweep_fits, FitRow, Friction, PointRow};
use yieldsweep_core::observe::SeriesRow;
use yieldsweep_core::outcome::Scalar;
use yieldsweep_core::spec::{PointSpec, SceneKind};

use yieldsweep_figure::model::Figure;
use yieldsweep_figure::plot;
use yieldsweep_figure::scenes::{self, FigurePoint};

use crate::error::ApiError;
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
async fn done_points(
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

fn rows(points: &[FigurePoint]) -> Vec<PointRow<'_>> {
    points.iter().map(|p| PointRow { spec: &p.spec, scalars: &p.scalars }).collect()
}

/// `d angle / d alpha` from the newest sweep of `scene` that has a fit for it.
async fn measured_slope(state: &AppState, scene: SceneKind, name: &str) -> Result<Option<f64>, ApiError> {
    let ids: Vec<(i64,)> =
        sqlx::query_as("SELECT id FROM sweeps WHERE json_extract(spec_json, '$.scene') = ? ORDER BY id DESC")
            .bind(scene.name())
            .fetch_all(&state.db.read)
            .await?;
    for (id,) in ids {
        let (_, points) = done_points(state, id, false).await?;
        let fits = sweep_fits(scene, &rows(&points), Friction::default());
        if let Some(f) = fits.iter().find(|f| f.name == name) {
            return Ok(Some(f.value));
        }
    }
    Ok(None)
}

/// A sweep's scene, its done points (with series when `for_figure` and the figure draws them)
/// and its fits.
pub(crate) async fn compute(
    state: &AppState,
    sweep_id: i64,
    for_figure: bool,
) -> Result<(SceneKind, Vec<FigurePoint>, Vec<FitRow>), ApiError> {
    let (scene, points) = done_points(state, sweep_id, for_figure).await?;
    let friction = if scene == SceneKind::SlipOrientation {
        Friction {
            phi_per_alpha: measured_slope(state, SceneKind::FailureEnvelope, "dphi_dalpha").await?,
            phi0_per_alpha: measured_slope(state, SceneKind::LocalFriction, "dphi0_dalpha").await?,
        }
    } else {
        Friction::default()
    };
    let fits = sweep_fits(scene, &rows(&points), friction);
    Ok((scene, points, fits))
}

fn fit_json(f: &FitRow) -> Value {
    json!({ "fit": f.fit, "alpha": f.alpha, "name": f.name, "value": f.value, "error": f.error, "points": f.points })
}

#[utoipa::path(get, path = "/api/sweeps/{id}/fits", tag = "sweeps",
    params(("id" = i64, Path, description = "The sweep's id")),
    responses((status = 200, description = "The sweep's fits, from its done points", body = Object)))]
async fn fits_json(State(state): State<AppState>, Path(id): Path<String>) -> Result<Json<Value>, ApiError> {
    let id = parse_id("sweep", &id)?;
    let (scene, points, fits) = compute(&state, id, false).await?;
    Ok(Json(json!({
        "sweep_id": id, "scene": scene.name(), "done_points": points.len(),
        "fits": fits.iter().map(fit_json).collect::<Vec<_>>(),
    })))
}

fn cell(v: Option<f64>) -> String {
    v.map(|x| x.to_string()).unwrap_or_default()
}

#[utoipa::path(get, path = "/api/sweeps/{id}/fits.csv", tag = "sweeps",
    params(("id" = i64, Path, description = "The sweep's id")),
    responses((status = 200, description = "The fits as a table", content_type = "text/csv", body = String)))]
async fn fits_csv(State(state): State<AppState>, Path(id): Path<String>) -> Result<Response, ApiError> {
    let id = parse_id("sweep", &id)?;
    let (_, _, fits) = compute(&state, id, false).await?;
    let mut text = String::from("fit,alpha,name,value,error,points\n");
    for f in &fits {
        text.push_str(&format!("{},{},{},{},{},{}\n", f.fit, cell(f.alpha), f.name, f.value, cell(f.error), f.points));
    }
    Ok(([(header::CONTENT_TYPE, "text/csv; charset=utf-8")], text).into_response())
}

async fn figure(state: &AppState, id: &str) -> Result<Figure, ApiError> {
    let id = parse_id("sweep", id)?;
    let (scene, points, fits) = compute(state, id, true).await?;
    Ok(scenes::figure(scene, &points, &fits))
}

#[utoipa::path(get, path = "/api/sweeps/{id}/figure.json", tag = "sweeps",
    params(("id" = i64, Path, description = "The sweep's id")),
    responses((status = 200, description = "The scene's figure as data: panels (title, axes with scale, range and \
        ticks), layers of points (x, y, error, point id) and lines (fits, theory), colours and legend labels; \
        `figure.svg` draws the same", body = Object)))]
async fn figure_json(State(state): State<AppState>, Path(id): Path<String>) -> Result<Json<Figure>, ApiError> {
    Ok(Json(figure(&state, &id).await?))
}

#[utoipa::path(get, path = "/api/sweeps/{id}/figure.svg", tag = "sweeps",
    params(("id" = i64, Path, description = "The sweep's id")),
    responses(
        (status = 200, description = "The scene's figure with fits and theory lines",
         content_type = "image/svg+xml", body = String)))]
async fn figure_svg(State(state): State<AppState>, Path(id): Path<String>) -> Result<Response, ApiError> {
    let svg = figure(&state, &id).await?.svg();
    Ok(([(header::CONTENT_TYPE, "image/svg+xml")], svg).into_response())
}

#[utoipa::path(get, path = "/api/sweeps/{id}/figure.png", tag = "sweeps",
    params(("id" = i64, Path, description = "The sweep's id")),
    responses((status = 200, description = "`figure.svg` as a PNG", content_type = "image/png", body = [u8])))]
async fn figure_png(State(state): State<AppState>, Path(id): Path<String>) -> Result<Response, ApiError> {
    let svg = figure(&state, &id).await?.svg();
    let png = tokio::task::spawn_blocking(move || plot::rasterize(&svg)).await.map_err(anyhow::Error::from)??;
    Ok(([(header::CONTENT_TYPE, "image/png")], png).into_response())
}
