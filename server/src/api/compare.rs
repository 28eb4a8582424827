//! Comparing sweeps: `GET /api/compare?sweeps=1,2[,...]` joins their results tables (each the
//! table of `results.json`, `views::results::table`) into one, `sweep_id` and `sweep_name` first, then the
//! union of their columns (empty where a sweep has no such column); `/api/compare.csv` is the
//! same as CSV. `/api/compare/figure.json` and `/figure.svg` lay the sweeps' figures, which must
//! be of one scene or draw a panel on the same axes, over each other
//! (`yieldsweep_figure::compare::overlay`).

use std::collections::HashMap;

use axum::extract::{Query, State};
use axum::http::header;
use axum::response::{IntoResponse, Response};
use axum::Json;
use serde_json::Value;
use yieldsweep_figure::compare::{overlay, share_axes, Compared};
use yieldsweep_figure::model::Figure;
use yieldsweep_figure::scenes;

use crate::expand::SpecError;
use crate::http::error::ApiError;
use crate::http::routes::Routes;
use crate::science::fits::{compute, with_notes};
use crate::science::friction::Choice;
use crate::store::sweeps::{summary, Summary};
use crate::views::results::{csv_response, json_rows, merge_columns, table, Table};
use crate::AppState;

/// A comparison takes 2 to this many sweeps.
pub const MAX_COMPARED: usize = 12;

pub fn routes() -> Routes {
    Routes::new()
        .get("/api/compare", compare_json)
        .get("/api/compare.csv", compare_csv)
        .get("/api/compare/figure.json", figure_json)
        .get("/api/compare/figure.svg", figure_svg)
}

/// A refused query: 400, naming the parameter.
fn bad(field: &str, reason: String, allowed: &str) -> ApiError {
    SpecError::malformed(field, reason, allowed).into()
}

/// The sweeps of `?sweeps=1,2[,...]`, in the order given: 2 to [`MAX_COMPARED`] distinct ids of
/// stored sweeps (400 for anything else in the query, 404 naming the ids not stored).
async fn compared(state: &AppState, query: &HashMap<String, String>) -> Result<Vec<Summary>, ApiError> {
    let allowed = format!("2 to {MAX_COMPARED} distinct sweep ids, comma-separated: sweeps=1,2");
    if let Some(k) = query.keys().find(|k| k.as_str() != "sweeps") {
        return Err(bad(k, format!("{k:?} is not a query parameter of a comparison"), "sweeps"));
    }
    let raw =
        query.get("sweeps").ok_or_else(|| bad("sweeps", "which sweeps to compare is missing".into(), &allowed))?;
    let mut ids: Vec<i64> = Vec::new();
    for part in raw.split(',').map(str::trim) {
        let id = part.parse().map_err(|_| bad("sweeps", format!("{part:?} is not a sweep id"), &allowed))?;
        if ids.contains(&id) {
            return Err(bad("sweeps", format!("sweep {id} is listed twice"), &allowed));
        }
        ids.push(id);
    }
    if !(2..=MAX_COMPARED).contains(&ids.len()) {
        return Err(bad(
            "sweeps",
            format!("a comparison takes 2 to {MAX_COMPARED} sweeps, got {}", ids.len()),
            &allowed,
        ));
    }
    let (mut found, mut missing) = (Vec::new(), Vec::new());
    for id in ids {
        match summary(&state.db.read, id).await {
            Ok(s) => found.push(s),
            Err(ApiError::NotFound { .. }) => missing.push(id.to_string()),
            Err(e) => return Err(e),
        }
    }
    if !missing.is_empty() {
        return Err(ApiError::not_found("sweeps", missing.join(", ")));
    }
    Ok(found)
}

/// The sweeps' results tables as one: `sweep_id`, `sweep_name`, then the union of their columns.
async fn joined(state: &AppState, sweeps: &[Summary]) -> Result<Table, ApiError> {
    let mut tables = Vec::with_capacity(sweeps.len());
    let mut columns: Vec<String> = Vec::new();
    for s in sweeps {
        let t = table(state, s.id).await?;
        merge_columns(&mut columns, t.columns.iter().cloned());
        tables.push(t);
    }
    let mut out = Table { columns: ["sweep_id", "sweep_name"].map(String::from).to_vec(), rows: Vec::new() };
    for (s, t) in sweeps.iter().zip(tables) {
        let at: Vec<Option<usize>> = columns.iter().map(|c| t.columns.iter().position(|x| x == c)).collect();
        for row in t.rows {
            let mut joined: Vec<Value> = vec![s.id.into(), s.name.clone().into()];
            joined.extend(at.iter().map(|i| i.map_or(Value::Null, |i| row[i].clone())));
            out.rows.push(joined);
        }
    }
    out.columns.extend(columns);
    Ok(out)
}

#[utoipa::path(get, path = "/api/compare", tag = "sweeps",
    params(("sweeps" = String, Query, description = "2 to 12 sweep ids, comma-separated: `1,2`")),
    responses((status = 200,
        description = "The rows of each sweep's `results.json`, with `sweep_id` and `sweep_name` first",
        body = Vec<Object>)))]
async fn compare_json(
    State(state): State<AppState>,
    Query(query): Query<HashMap<String, String>>,
) -> Result<Json<Vec<Value>>, ApiError> {
    let sweeps = compared(&state, &query).await?;
    Ok(Json(json_rows(joined(&state, &sweeps).await?)))
}

#[utoipa::path(get, path = "/api/compare.csv", tag = "sweeps",
    params(("sweeps" = String, Query, description = "2 to 12 sweep ids, comma-separated: `1,2`")),
    responses((status = 200, description = "`/api/compare` as CSV: the union of the sweeps' columns",
        content_type = "text/csv", body = String)))]
async fn compare_csv(
    State(state): State<AppState>,
    Query(query): Query<HashMap<String, String>>,
) -> Result<Response, ApiError> {
    let sweeps = compared(&state, &query).await?;
    csv_response(&joined(&state, &sweeps).await?)
}

/// The sweeps' figures laid over each other; sweeps of different scenes that draw no panel with
/// the same axes are refused (400).
async fn figure(state: &AppState, query: &HashMap<String, String>) -> Result<Figure, ApiError> {
    let sweeps = compared(state, query).await?;
    let mut computed = Vec::with_capacity(sweeps.len());
    for s in &sweeps {
        computed.push(compute(state, s.id, true, &Choice::default()).await?);
    }
    let figures: Vec<Compared> = sweeps
        .iter()
        .zip(&computed)
        .map(|(s, c)| Compared {
            id: s.id,
            name: &s.name,
            points: &c.points,
            figure: with_notes(scenes::figure(c.scene, &c.points, &c.fits), c),
        })
        .collect();
    if !share_axes(&figures) {
        let scenes: Vec<String> = sweeps.iter().map(|s| format!("#{} {}", s.id, s.scene)).collect();
        let reason = format!("these sweeps draw no panel on the same axes: {}", scenes.join(", "));
        return Err(bad("sweeps", reason, "sweeps of one scene, or of scenes that plot the same axes"));
    }
    Ok(overlay(&figures))
}

#[utoipa::path(get, path = "/api/compare/figure.json", tag = "sweeps", operation_id = "compare_figure_json",
    params(("sweeps" = String, Query, description = "2 to 12 sweep ids of one scene, comma-separated: `1,2`")),
    responses((status = 200, description = "The sweeps' figures on shared axes, as `figure.json`: each sweep in \
        a colour family of its own, its legend entries named `#id` and what sets it apart", body = Object)))]
async fn figure_json(
    State(state): State<AppState>,
    Query(query): Query<HashMap<String, String>>,
) -> Result<Json<Figure>, ApiError> {
    Ok(Json(figure(&state, &query).await?))
}

#[utoipa::path(get, path = "/api/compare/figure.svg", tag = "sweeps", operation_id = "compare_figure_svg",
    params(("sweeps" = String, Query, description = "2 to 12 sweep ids of one scene, comma-separated: `1,2`")),
    responses((status = 200, description = "`/api/compare/figure.json` drawn", content_type = "image/svg+xml",
        body = String)))]
async fn figure_svg(
    State(state): State<AppState>,
    Query(query): Query<HashMap<String, String>>,
) -> Result<Response, ApiError> {
    let svg = figure(&state, &query).await?.svg();
    Ok(([(header::CONTENT_TYPE, "image/svg+xml")], svg).into_response())
}
