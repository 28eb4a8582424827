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

use std::path::{Path as FsPath, PathBuf};

use axum::body::Bytes;
use axum::extract::{Path, Query, State};
use axum::http::header;
use axum::response::{IntoResponse, Response};
use axum::Json;
use sqlx::SqliteConnection;
use yieldsweep_core::spec::PointSpec;
use yieldsweep_protocol::{LeaseQuery, SnapshotInfo, SnapshotKept, SnapshotQuery};

use crate::body_limit::BodyLimit;
use crate::db::now_ms;
use crate::error::ApiError;
use crate::expand::SpecError;
use crate::lease::open_report;
use crate::routes::Routes;
use crate::AppState;

pub fn routes(max_bytes: BodyLimit) -> Routes {
    Routes::new()
        .put("/api/worker/points/{id}/snapshot", upload)
        .get("/api/worker/points/{id}/snapshot", download)
        .body_limit(max_bytes)
}

/// What an upload must be.
const OWN: &str = "a snapshot of this point by this solver version";

/// Where a point's snapshot is kept.
pub fn file(data_dir: &FsPath, point_id: i64) -> PathBuf {
    data_dir.join("snapshots").join(format!("{point_id}.snap"))
}

/// What is known of a point's kept snapshot, for a lease reply and the point's page.
pub async fn info(conn: &mut SqliteConnection, point_id: i64) -> Result<Option<SnapshotInfo>, sqlx::Error> {
    let row: Option<(i64, f64, f64, i64, Option<String>, i64)> =
        sqlx::query_as("SELECT steps, strain, fraction, bytes, worker, saved_at FROM snapshots WHERE point_id = ?")
            .bind(point_id)
            .fetch_optional(&mut *conn)
            .await?;
    Ok(row.map(|(steps, strain, fraction, bytes, worker, saved_at)| SnapshotInfo {
        steps,
        strain,
        fraction,
        bytes,
        worker,
        saved_at,
    }))
}

/// Forgets a point's snapshot (done, or failed for good); a missing file is no error.
pub async fn forget(conn: &mut SqliteConnection, data_dir: &FsPath, point_id: i64) -> Result<(), ApiError> {
    sqlx::query("DELETE FROM snapshots WHERE point_id = ?").bind(point_id).execute(&mut *conn).await?;
    match std::fs::remove_file(file(data_dir, point_id)) {
        Err(e) if e.kind() != std::io::ErrorKind::NotFound => {
            Err(anyhow::Error::from(e).context(format!("removing the snapshot of point {point_id}")).into())
        }
        _ => Ok(()),
    }
}

/// The identity the solver seals a point's snapshots with.
fn identity(spec_json: &str) -> Result<String, ApiError> {
    let spec: PointSpec = serde_json::from_str(spec_json).map_err(anyhow::Error::from)?;
    let normalized = spec.normalized().map_err(|e| anyhow::anyhow!("the stored spec does not normalise: {e}"))?;
    Ok(yieldsweep_core::snapshot::identity_of(&normalized))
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
    let (spec_json, version): (String, String) =
        sqlx::query_as("SELECT spec_json, solver_version FROM points WHERE id = ?")
            .bind(point_id)
            .fetch_one(&mut *report.tx)
            .await?;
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
    let path = file(&state.config.data_dir, point_id);
    yieldsweep_core::snapshot::write_file(&path, &body)
        .map_err(|e| anyhow::Error::from(e).context(format!("writing {}", path.display())))?;
    sqlx::query(
        "INSERT OR REPLACE INTO snapshots (point_id, steps, strain, fraction, bytes, worker, saved_at)
         VALUES (?, ?, ?, ?, ?, ?, ?)",
    )
    .bind(point_id)
    .bind(q.steps as i64)
    .bind(q.strain)
    .bind(q.fraction.clamp(0.0, 1.0))
    .bind(body.len() as i64)
    .bind(&report.worker)
    .bind(now_ms())
    .execute(&mut *report.tx)
    .await?;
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

#[utoipa::path(get, path = "/api/worker/points/{id}/snapshot", tag = "worker",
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
    let path = file(&state.config.data_dir, point_id);
    let bytes = match std::fs::read(&path) {
        Ok(b) => b,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => {
            return Err(ApiError::not_found("snapshot of point", point_id))
        }
        Err(e) => return Err(anyhow::Error::from(e).context(format!("reading {}", path.display())).into()),
    };
    Ok(([(header::CONTENT_TYPE, "application/octet-stream")], bytes).into_response())
}
