//! Sweep-level fits (Herschel-Bulkley, slip slope, envelope slopes...): computed by the core's
//! `analysis::sweep::sweep_fits` from the points of the sweep done so far, on request, so they
//! grow as points complete.

use axum::extract::{Path, State};
use axum::routing::get;
use axum::{Json, Router};
use serde_json::{json, Value};
use yieldsweep_core::analysis::sweep::{sweep_fits, Friction, PointRow};
use yieldsweep_core::outcome::Scalar;
use yieldsweep_core::spec::PointSpec;

use crate::error::ApiError;
use crate::sweeps::{parse_id, summary};
use crate::AppState;

pub fn router() -> Router<AppState> {
    Router::new().route("/api/sweeps/{id}/fits", get(fits))
}

async fn fits(State(state): State<AppState>, Path(id): Path<String>) -> Result<Json<Value>, ApiError> {
    let id = parse_id("sweep", &id)?;
    summary(&state.db.read, id).await?;
    let rows: Vec<(String, String)> = sqlx::query_as(
        "SELECT p.spec_json, p.result_json FROM sweep_points sp JOIN points p ON p.id = sp.point_id
         WHERE sp.sweep_id = ? AND p.status = 'done' ORDER BY sp.position",
    )
    .bind(id)
    .fetch_all(&state.db.read)
    .await?;
    let mut done: Vec<(PointSpec, Vec<Scalar>)> = Vec::with_capacity(rows.len());
    for (spec, result) in rows {
        let spec: PointSpec = serde_json::from_str(&spec).map_err(anyhow::Error::from)?;
        let mut result: Value = serde_json::from_str(&result).map_err(anyhow::Error::from)?;
        let scalars: Vec<Scalar> = serde_json::from_value(result["scalars"].take()).map_err(anyhow::Error::from)?;
        done.push((spec, scalars));
    }
    let Some(scene) = done.first().and_then(|(s, _)| s.scene) else {
        return Ok(Json(json!({ "scene": null, "points": 0, "fits": [] })));
    };
    let rows: Vec<PointRow> = done.iter().map(|(spec, scalars)| PointRow { spec, scalars }).collect();
    let fits = sweep_fits(scene, &rows, Friction::default());
    Ok(Json(json!({ "scene": scene, "points": rows.len(), "fits": fits })))
}
