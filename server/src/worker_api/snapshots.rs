//! Snapshots of running points: a worker uploads its point's state every few minutes and before
//! it hands the point back (`PUT /api/worker/points/{id}/snapshot`), and a new lease of the
//! point downloads it (`GET`, the same path) and resumes where the last one stopped.
//!
//! The server keeps the newest valid snapshot per point: one that opens as the point's own (its
//! checksum, solver version and identity checked, `yieldsweep_core::snapshot::open`). The bytes
//! are a file beside the database, `<data-dir>/snapshots/<point_id>.snap`, written to a
//! temporary file, synced and renamed over the old one, so a crash mid-write loses only the
//! newest; the `snapshots` table says where the run was. Both go when the point is done or
//! fails for good.

use axum::body::Bytes;
use axum::extract::{Path, Query, State};
use axum::http::header;
use axum::response::{IntoResponse, Response};
use axum::Json;
use yieldsweep_protocol::{LeaseQuery, SnapshotKept, SnapshotQuery};

use crate::db::now_ms;
use crate::expand::SpecError;
use crate::http::body_limit::BodyLimit;
use crate::http::error::ApiError;
use crate::http::routes::{parse_id, Routes};
use crate::store::files::snapshot_file;
use crate::store::points::{self, Report};
use crate::store::snapshots::{self, Kept};
use crate::AppState;

pub fn routes(max_bytes: BodyLimit) -> Routes {
    Routes::new()
        .put("/api/worker/points/{id}/snapshot", upload)
        .get("/api/worker/points/{id}/snapshot", download)
        .body_limit(max_bytes)
}

/// What an upload must be.
const OWN: &str = "a snapshot of this point by this solver version";

/// The identity the solver seals a point's snapshots with.
fn identity(spec_json: &str) -> Result<String, ApiError> {
    Ok(yieldsweep_core::snapshot::identity_of(points::stored_point(spec_json)?.spec()))
}

#[utoipa::path(put, path = "/api/worker/points/{id}/snapshot", tag = "worker",
    params(("id" = i64, Path, description = "The point's id"), SnapshotQuery),
    request_body(content = [u8], description = "A sealed snapshot of the point by this solver version"),
    responses((status = 200, description = "Kept: the point's newest snapshot", body = SnapshotKept)))]
async fn upload(
    State(state): State<AppState>,
    Path(id): Path<String>,
    Query(q): Query<SnapshotQuery>,
    body: Bytes,
) -> Result<Json<SnapshotKept>, ApiError> {
    let mut report = open_report(&state, &id, &q.lease_id).await?;
    let point_id = report.point_id;
    let (spec_json, version, _) = points::identity(&mut report.tx, point_id).await?;
    if version != yieldsweep_core::SOLVER_VERSION {
        let why =
            format!("point {point_id} is of solver {version}, this server reads {}", yieldsweep_core::SOLVER_VERSION);
        return Err(SpecError::query("snapshot", why, OWN).into());
    }
    if let Err(e) = yieldsweep_core::snapshot::open(&body, &identity(&spec_json)?) {
        tracing::warn!(point_id, lease_id = q.lease_id, error = %e, "snapshot refused");
        return Err(SpecError::query("snapshot", format!("not a snapshot of point {point_id}: {e}"), OWN).into());
    }
    if !(q.strain.is_finite() && q.fraction.is_finite()) {
        return Err(SpecError::query("strain", "strain and fraction must be finite numbers", "finite").into());
    }
    let path = snapshot_file(&state.config.data_dir, point_id);
    yieldsweep_core::snapshot::write_file(&path, &body)
        .map_err(|e| anyhow::Error::from(e).context(format!("writing {}", path.display())))?;
    let kept = Kept {
        steps: q.steps as i64,
        strain: q.strain,
        fraction: q.fraction.clamp(0.0, 1.0),
        bytes: body.len() as i64,
        worker: &report.worker,
        saved_at: now_ms(),
        series_rows: q.series_rows.map(|n| i64::try_from(n).unwrap_or(i64::MAX)),
    };
    snapshots::keep(&mut report.tx, point_id, &kept).await?;
    report.tx.commit().await?;
    tracing::info!(
        point_id,
        lease_id = q.lease_id,
        worker = report.worker,
        steps = q.steps,
        bytes = body.len(),
        "snapshot kept"
    );
    Ok(Json(SnapshotKept { kept: true, steps: q.steps }))
}

#[utoipa::path(get, path = "/api/worker/points/{id}/snapshot", tag = "worker", operation_id = "download_snapshot",
    params(("id" = i64, Path, description = "The point's id"), LeaseQuery),
    responses((status = 200, description = "The snapshot the lease resumes from", body = [u8])))]
async fn download(
    State(state): State<AppState>,
    Path(id): Path<String>,
    Query(q): Query<LeaseQuery>,
) -> Result<Response, ApiError> {
    let report = open_report(&state, &id, &q.lease_id).await?;
    let point_id = report.point_id;
    drop(report);
    let path = snapshot_file(&state.config.data_dir, point_id);
    let bytes = match std::fs::read(&path) {
        Ok(b) => b,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => {
            return Err(ApiError::not_found("snapshot of point", point_id))
        }
        Err(e) => return Err(anyhow::Error::from(e).context(format!("reading {}", path.display())).into()),
    };
    Ok(([(header::CONTENT_TYPE, "application/octet-stream")], bytes).into_response())
}

/// Opens the report on point `id` (as the path gives it) under `lease_id`.
async fn open_report<'a>(state: &'a AppState, id: &str, lease_id: &str) -> Result<Report<'a>, ApiError> {
    points::open_report(&state.db.write, parse_id("point", id)?, lease_id).await
}
