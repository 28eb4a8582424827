//! Deleting a sweep: `DELETE /api/sweeps/{id}` removes the sweep and the points no other sweep
//! uses (`crate::store::removal` says which, and what stays), then their files under the data
//! directory: snapshot, kept final state, end state, final snapshot.

use axum::extract::{Path, State};
use axum::Json;
use serde::Serialize;
use serde_json::json;

use crate::http::error::ApiError;
use crate::http::events::Event;
use crate::http::routes::{parse_id, Routes};
use crate::store::files;
use crate::store::removal::remove_sweep;
use crate::store::status::PointStatus;
use crate::AppState;

pub fn routes() -> Routes {
    Routes::new().delete("/api/sweeps/{id}", remove)
}

/// What a deletion removed and kept.
#[derive(Debug, Serialize, utoipa::ToSchema)]
pub struct Removed {
    pub id: i64,
    /// Points removed: those no other sweep uses, and extensions of them that belong to no sweep.
    pub points_removed: usize,
    /// Of those, points that were running and were cancelled.
    pub points_cancelled: usize,
    /// Files removed from the data directory (snapshots, final and end states, final snapshots).
    pub files_removed: usize,
    /// Points kept because another sweep uses them.
    pub points_shared: usize,
    /// Points only this sweep used, kept because a kept point starts from or extends them.
    pub points_linked: usize,
}

#[utoipa::path(delete, path = "/api/sweeps/{id}", tag = "sweeps",
    params(("id" = i64, Path, description = "The sweep's id")),
    responses((status = 200, description = "Deleted: how many points and files were removed, and kept", body = Removed)))]
async fn remove(State(state): State<AppState>, Path(id): Path<String>) -> Result<Json<Removed>, ApiError> {
    let id = parse_id("sweep", &id)?;
    let r = remove_sweep(&state.db.write, id).await?.ok_or_else(|| ApiError::not_found("sweep", id))?;
    let dir = &state.config.data_dir;
    let mut paths = Vec::new();
    for &p in &r.removed {
        paths.extend([
            files::snapshot_file(dir, p),
            files::state_file(dir, p),
            files::end_file(dir, p),
            files::final_file(dir, p),
        ]);
    }
    paths.extend(r.done_with.iter().map(|p| files::end_file(dir, *p)));
    let mut files_removed = 0;
    for file in paths {
        match std::fs::remove_file(&file) {
            Ok(()) => files_removed += 1,
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => {}
            Err(e) => tracing::error!(file = %file.display(), error = %e, "removing a file of a deleted sweep"),
        }
    }
    for &(point_id, _, attempts) in &r.cancelled {
        state.events.send(Event::Point { point_id, status: PointStatus::Cancelled, progress: 0.0, attempts });
    }
    state.events.send(Event::SweepChanged { sweep_id: id, deleted: true });
    let reply = Removed {
        id,
        points_removed: r.removed.len(),
        points_cancelled: r.cancelled.len(),
        files_removed,
        points_shared: r.shared,
        points_linked: r.linked,
    };
    tracing::info!(sweep_id = id, reply = %json!(reply), "sweep deleted");
    Ok(Json(reply))
}
