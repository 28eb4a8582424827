//! Extending a finished point: `POST /api/points/{id}/extend` with tighter targets or a larger
//! budget (`{"target": {"sigma": "0.1%"}, "max_strain": 800}`) queues the extended point, which
//! a worker runs on from the final snapshot of the point it extends (kept when its sweep asked
//! to keep states) rather than from its start, with the result a run from its start would give.
//! The extended point is a point like any other (its key is its spec's), so asking twice, or
//! for a point already stored, gives the stored one.

use axum::body::Bytes;
use axum::extract::{Path, State};
use axum::http::StatusCode;
use axum::Json;
use serde_json::{json, Value};
use yieldsweep_core::spec::PointSpec;

use crate::db::now_ms;
use crate::expand::{parse_body, plan, SpecError};
use crate::http::error::ApiError;
use crate::http::routes::{parse_id, Routes};
use crate::store::files;
use crate::store::points::{self, Links};
use crate::store::status::PointStatus;
use crate::AppState;

/// The fields an extension may change.
const EXTENDED: [&str; 3] = ["target", "max_strain", "max_time"];

pub fn routes() -> Routes {
    Routes::new().post("/api/points/{id}/extend", extend)
}

#[utoipa::path(post, path = "/api/points/{id}/extend", tag = "points",
    params(("id" = i64, Path, description = "The point's id")),
    request_body(content = Object, description = "What changes: `target`, `max_strain`, `max_time`"),
    responses((status = 201, description = "The extended point, queued", body = Object),
              (status = 200, description = "The extended point, already stored", body = Object)))]
async fn extend(
    State(state): State<AppState>,
    Path(id): Path<String>,
    body: Bytes,
) -> Result<(StatusCode, Json<Value>), ApiError> {
    let id = parse_id("point", &id)?;
    let changes = parse_body(&body)?;
    let allowed = || format!("an object of {}", EXTENDED.join(", "));
    let Value::Object(changes) = changes else {
        return Err(SpecError::query("", "an extension is a JSON object", &allowed()).into());
    };
    if changes.is_empty() {
        return Err(SpecError::query("", "an extension changes the targets or the budget", &allowed()).into());
    }
    if let Some(k) = changes.keys().find(|k| !EXTENDED.contains(&k.as_str())) {
        return Err(SpecError::query(k, "not a field an extension changes", &allowed()).into());
    }
    let row: Option<(PointStatus, String, bool)> =
        sqlx::query_as("SELECT status, spec_json, keep_state FROM points WHERE id = ?")
            .bind(id)
            .fetch_optional(&state.db.read)
            .await?;
    let (status, spec, keep) = row.ok_or_else(|| ApiError::not_found("point", id))?;
    if status != PointStatus::Done {
        return Err(ApiError::Absent(format!("point {id} is {status}: a point is extended once it is done")));
    }
    if files::final_snapshot(&state.config.data_dir, id).is_none() {
        let why = if keep {
            "its worker did not deliver its final snapshot, or its scene keeps none (only lattice points that average until their targets are met do)"
        } else {
            "no sweep asked to keep its state: submit the sweep with \"keep_state\": true"
        };
        return Err(ApiError::Absent(format!("point {id} has no final snapshot to go on from: {why}")));
    }
    let mut extended: Value = serde_json::from_str(&spec).map_err(anyhow::Error::from)?;
    for (k, v) in changes {
        extended[k] = v;
    }
    let invalid = |e: yieldsweep_core::params::ParamError| SpecError::query(&e.field, e.reason.clone(), &e.reason);
    let old = points::stored_point(&spec)?;
    let new: PointSpec =
        serde_json::from_value(extended).map_err(|e| SpecError::query("target", e.to_string(), &allowed()))?;
    let new = new.point().map_err(invalid)?;
    old.check_extension(&new).map_err(invalid)?;
    let planned = plan(new);
    let now = now_ms();
    let mut tx = state.db.write.begin().await?;
    let existing = points::by_key(&mut tx, &planned.key).await?;
    let (point_id, status, new_point) = match existing {
        Some((point_id, status)) => (point_id, status, false),
        None => {
            let links = Links { extends_point: Some(id), ..Links::default() };
            let point_id = points::insert(&mut tx, &planned, now, links).await?;
            (point_id, PointStatus::Queued, true)
        }
    };
    tx.commit().await?;
    tracing::info!(point_id, extends = id, new_point, "extension asked");
    let code = if new_point { StatusCode::CREATED } else { StatusCode::OK };
    Ok((
        code,
        Json(json!({
            "point_id": point_id, "extends": id, "status": status, "new": new_point,
            "url": format!("/api/points/{point_id}"),
        })),
    ))
}
