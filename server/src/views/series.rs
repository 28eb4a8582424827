//! A point's time series as rows and as CSV lines: the full series once it is done, the rows its
//! heartbeats brought so far while it runs (`/api/points/{id}/series.csv`, and a sweep's
//! `series.csv` and bundle, which join them).

use sqlx::SqlitePool;
use yieldsweep_core::observe::SeriesRow;

use crate::http::error::ApiError;

/// A point's series rows: the full series once done, the rows heartbeats brought so far while
/// it runs; `None` when there is no such point.
pub async fn series_rows(db: &SqlitePool, id: i64) -> Result<Option<Vec<SeriesRow>>, ApiError> {
    let stored: Option<(Option<String>,)> =
        sqlx::query_as("SELECT series_json FROM points WHERE id = ?").bind(id).fetch_optional(db).await?;
    let Some((series,)) = stored else { return Ok(None) };
    let rows = match series {
        Some(s) => serde_json::from_str(&s).map_err(anyhow::Error::from)?,
        None => {
            let partial: Vec<(String,)> =
                sqlx::query_as("SELECT row_json FROM partial_series WHERE point_id = ? ORDER BY seq")
                    .bind(id)
                    .fetch_all(db)
                    .await?;
            partial.iter().map(|(r,)| serde_json::from_str(r)).collect::<Result<_, _>>().map_err(anyhow::Error::from)?
        }
    };
    Ok(Some(rows))
}

/// A series row as a CSV line (no newline): its values in `SERIES_COLUMNS` order.
pub fn series_line(row: &SeriesRow) -> String {
    row.values().iter().map(f64::to_string).collect::<Vec<_>>().join(",")
}
