//! Final states of finished points: when a sweep asks for them (`"keep_state": true`), the
//! worker uploads its point's final fields as a NumPy `.npz` archive before its result
//! (`PUT /api/worker/points/{id}/state`), and a reader downloads them
//! (`GET /api/points/{id}/state.npz`, a route of `api::points`): `e1`, `e2`, `e3`, the basins' centres and half-widths of
//! `e2` and `e3`, the plastic events per site (`L x L`, axis 0 = x), the time and the strain of
//! the first replica (`yieldsweep_core::scenes::Fields::final_arrays`).
//!
//! The archive is a file beside the database, `<data-dir>/states/<point_id>.npz`, written
//! atomically; it stays as long as the database does.
//!
//! End states of chains: a point whose successor in a chain (`continue_along`) waits for it
//! hands on its replicas' end state, a sealed snapshot, before its result
//! (`PUT /api/worker/points/{id}/end-state`), kept as `<data-dir>/states/<point_id>.end` until
//! no successor waits; the successor's worker downloads it
//! (`GET /api/worker/points/{id}/start-state`, under the successor's lease).

use std::path::{Path as FsPath, PathBuf};

use axum::body::Bytes;
use axum::extract::{Path, Query, State};
use axum::http::header;
use axum::response::{IntoResponse, Response};
use axum::Json;
use yieldsweep_protocol::{LeaseQuery, StateKept};

use crate::expand::SpecError;
use crate::http::body_limit::BodyLimit;
use crate::http::error::ApiError;
use crate::http::routes::{parse_id, Routes};
use crate::store::files::{end_file, final_file, state_file};
use crate::store::points::{self, Report};
use crate::AppState;

pub fn routes(max_bytes: BodyLimit) -> Routes {
    Routes::new()
        .put("/api/worker/points/{id}/state", upload_final_state)
        .put("/api/worker/points/{id}/end-state", upload_end_state)
        .get("/api/worker/points/{id}/start-state", download_start_state)
        .put("/api/worker/points/{id}/final-snapshot", upload_final_snapshot)
        .get("/api/worker/points/{id}/extend-from", download_extended)
        .body_limit(max_bytes)
}

/// A documented handler uploading `$kind` at `$path`: the three uploads differ in nothing else.
// rustfmt re-indents an attribute inside a macro on every run.
#[rustfmt::skip]
macro_rules! upload_handler {
    ($name:ident, $kind:ident, $path:literal, $what:literal) => {
        #[utoipa::path(put, path = $path, tag = "worker",
            params(("id" = i64, Path, description = "The point's id"), LeaseQuery),
            request_body(content = [u8], description = $what),
            responses((status = 200, description = "Kept", body = StateKept)))]
        async fn $name(s: State<AppState>, p: Path<String>, q: Query<LeaseQuery>, b: Bytes) -> Uploaded {
            upload(&$kind, s, p, q, b).await
        }
    };
}
upload_handler!(
    upload_final_state,
    FINAL_STATE,
    "/api/worker/points/{id}/state",
    "The point's final state, an `.npz` archive"
);
upload_handler!(
    upload_end_state,
    END_STATE,
    "/api/worker/points/{id}/end-state",
    "The point's sealed end state, for the next point of its chain"
);
upload_handler!(
    upload_final_snapshot,
    FINAL_SNAPSHOT,
    "/api/worker/points/{id}/final-snapshot",
    "The point's sealed final snapshot, for a point that extends it"
);

/// The reply to an upload.
type Uploaded = Result<Json<StateKept>, ApiError>;

/// What a worker uploads for the point it leases, before the result.
struct Upload {
    /// The field a refusal names, and what the body must be.
    field: &'static str,
    allowed: &'static str,
    valid: fn(&[u8]) -> bool,
    path_of: fn(&FsPath, i64) -> PathBuf,
    /// What the log says when it is kept.
    kept: &'static str,
}

fn sealed_as(bytes: &[u8], prefix: &str) -> bool {
    yieldsweep_core::snapshot::identity_in(bytes).is_ok_and(|i| i.starts_with(prefix))
}

const FINAL_STATE: Upload = Upload {
    field: "state",
    allowed: "the point's final state as an .npz archive",
    // A zip archive begins with a local file header.
    valid: |b| b.starts_with(b"PK\x03\x04"),
    path_of: state_file,
    kept: "final state kept",
};
const END_STATE: Upload = Upload {
    field: "end_state",
    allowed: "the point's sealed end state",
    valid: |b| sealed_as(b, "end of "),
    path_of: end_file,
    kept: "end state kept",
};
const FINAL_SNAPSHOT: Upload = Upload {
    field: "final_snapshot",
    allowed: "the point's sealed final snapshot",
    valid: |b| sealed_as(b, "final of "),
    path_of: final_file,
    kept: "final snapshot kept",
};

/// Keeps what a worker uploads for the point it leases, written atomically; refused (422,
/// naming the field) when it is not what `kind` takes.
async fn upload(
    kind: &'static Upload,
    State(state): State<AppState>,
    Path(id): Path<String>,
    Query(q): Query<LeaseQuery>,
    body: Bytes,
) -> Uploaded {
    let report = open_report(&state, &id, &q.lease_id).await?;
    let point_id = report.point_id;
    drop(report);
    if !(kind.valid)(&body) {
        return Err(SpecError::query(kind.field, format!("not {}", kind.allowed), kind.allowed).into());
    }
    let path = (kind.path_of)(&state.config.data_dir, point_id);
    yieldsweep_core::snapshot::write_file(&path, &body)
        .map_err(|e| anyhow::Error::from(e).context(format!("writing {}", path.display())))?;
    tracing::info!(point_id, lease_id = q.lease_id, bytes = body.len(), "{}", kind.kept);
    Ok(Json(StateKept { kept: true, bytes: body.len() as u64 }))
}

/// The final snapshot a leased extension goes on from: that of the point it extends.
#[utoipa::path(get, path = "/api/worker/points/{id}/extend-from", tag = "worker",
    params(("id" = i64, Path, description = "The point's id"), LeaseQuery),
    responses(
        (status = 200, description = "The final snapshot of the point the leased extension goes on from",
         body = [u8])))]
async fn download_extended(
    State(state): State<AppState>,
    Path(id): Path<String>,
    Query(q): Query<LeaseQuery>,
) -> Result<Response, ApiError> {
    serve_linked(&state, &id, &q, Link::Extends).await
}

/// The point a leased point goes on from, and what of it the lease downloads.
#[derive(Clone, Copy)]
enum Link {
    /// A chained point: its predecessor's end state.
    After,
    /// An extension: the final snapshot of the point it extends.
    Extends,
}

/// Serves, under the lease of point `id`, the file of the point it is linked to.
async fn serve_linked(state: &AppState, id: &str, q: &LeaseQuery, link: Link) -> Result<Response, ApiError> {
    let mut report = open_report(state, id, &q.lease_id).await?;
    let query = match link {
        Link::After => "SELECT after_point FROM points WHERE id = ?",
        Link::Extends => "SELECT extends_point FROM points WHERE id = ?",
    };
    let (linked,): (Option<i64>,) = sqlx::query_as(query).bind(report.point_id).fetch_one(&mut *report.tx).await?;
    let point_id = report.point_id;
    drop(report);
    let (none, path_of, what): (String, fn(&FsPath, i64) -> PathBuf, &str) = match link {
        Link::After => (
            format!("point {point_id} starts from the uniform state, not from another point"),
            end_file,
            "starts from, kept no end state",
        ),
        Link::Extends => {
            (format!("point {point_id} extends no other point"), final_file, "extends, kept no final snapshot")
        }
    };
    let Some(other) = linked else { return Err(ApiError::Absent(none)) };
    serve_file(&path_of(&state.config.data_dir, other), || format!("point {other}, which point {point_id} {what}"))
}

/// A kept file's bytes, or 404 with `absent` as the reason.
fn serve_file(path: &FsPath, absent: impl FnOnce() -> String) -> Result<Response, ApiError> {
    match std::fs::read(path) {
        Ok(bytes) => Ok(([(header::CONTENT_TYPE, "application/octet-stream")], bytes).into_response()),
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => Err(ApiError::Absent(absent())),
        Err(e) => Err(anyhow::Error::from(e).context(format!("reading {}", path.display())).into()),
    }
}

/// The end state a leased point of a chain starts from: its predecessor's.
#[utoipa::path(get, path = "/api/worker/points/{id}/start-state", tag = "worker",
    params(("id" = i64, Path, description = "The point's id"), LeaseQuery),
    responses(
        (status = 200, description = "The end state of the point before the leased one in its chain", body = [u8])))]
async fn download_start_state(
    State(state): State<AppState>,
    Path(id): Path<String>,
    Query(q): Query<LeaseQuery>,
) -> Result<Response, ApiError> {
    serve_linked(&state, &id, &q, Link::After).await
}

/// Opens the report on point `id` (as the path gives it) under `lease_id`.
async fn open_report<'a>(state: &'a AppState, id: &str, lease_id: &str) -> Result<Report<'a>, ApiError> {
    points::open_report(&state.db.write, parse_id("point", id)?, lease_id).await
}
