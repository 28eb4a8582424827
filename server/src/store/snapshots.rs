//! The snapshots table: where a running point's newest kept snapshot was taken (its file is
//! [`files::snapshot_file`]). Both go when the point is done or fails for good.

use std::path::Path as FsPath;

use sqlx::SqliteConnection;
use yieldsweep_protocol::SnapshotInfo;

use crate::http::error::ApiError;
use crate::store::files;

/// What is known of a point's kept snapshot, for a lease reply and the point's page.
pub async fn info(conn: &mut SqliteConnection, point_id: i64) -> Result<Option<SnapshotInfo>, sqlx::Error> {
    type Row = (i64, f64, f64, i64, Option<String>, i64, Option<i64>);
    let row: Option<Row> = sqlx::query_as(
        "SELECT steps, strain, fraction, bytes, worker, saved_at, series_rows FROM snapshots WHERE point_id = ?",
    )
    .bind(point_id)
    .fetch_optional(&mut *conn)
    .await?;
    Ok(row.map(|(steps, strain, fraction, bytes, worker, saved_at, series_rows)| SnapshotInfo {
        steps,
        strain,
        fraction,
        bytes,
        worker,
        saved_at,
        series_rows,
    }))
}

/// Forgets a point's snapshot (done, or failed for good); a missing file is no error.
pub async fn forget(conn: &mut SqliteConnection, data_dir: &FsPath, point_id: i64) -> Result<(), ApiError> {
    sqlx::query("DELETE FROM snapshots WHERE point_id = ?").bind(point_id).execute(&mut *conn).await?;
    match std::fs::remove_file(files::snapshot_file(data_dir, point_id)) {
        Err(e) if e.kind() != std::io::ErrorKind::NotFound => {
            Err(anyhow::Error::from(e).context(format!("removing the snapshot of point {point_id}")).into())
        }
        _ => Ok(()),
    }
}

/// Where a kept snapshot was taken, and by whom.
#[derive(Debug)]
pub struct Kept<'a> {
    pub steps: i64,
    pub strain: f64,
    pub fraction: f64,
    pub bytes: i64,
    pub worker: &'a str,
    pub saved_at: i64,
    /// The series rows handed over before it was taken, if the worker said.
    pub series_rows: Option<i64>,
}

/// Notes the point's newest snapshot (its file written already), replacing the one before.
pub async fn keep(conn: &mut SqliteConnection, point_id: i64, k: &Kept<'_>) -> Result<(), sqlx::Error> {
    sqlx::query(
        "INSERT OR REPLACE INTO snapshots (point_id, steps, strain, fraction, bytes, worker, saved_at, series_rows)
         VALUES (?, ?, ?, ?, ?, ?, ?, ?)",
    )
    .bind(point_id)
    .bind(k.steps)
    .bind(k.strain)
    .bind(k.fraction)
    .bind(k.bytes)
    .bind(k.worker)
    .bind(k.saved_at)
    .bind(k.series_rows)
    .execute(conn)
    .await?;
    Ok(())
}
