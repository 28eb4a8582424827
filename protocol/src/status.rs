//! A point's status, as the server stores it, the API and the events name it, and a report's
//! reply says it (the lifecycle of ARCHITECTURE.md's server invariants).

use std::fmt;

use serde::{Deserialize, Serialize};

/// Where a point is in its lifecycle. Stored lowercase in `points.status`, whose CHECK
/// constraint (migration 0001) allows exactly these.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
#[cfg_attr(feature = "sqlx", derive(sqlx::Type), sqlx(rename_all = "lowercase"))]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
pub enum PointStatus {
    /// Waiting for a worker (again, after an expired lease or a release).
    Queued,
    /// A worker holds its lease.
    Leased,
    /// Its result is stored.
    Done,
    /// Failed `max_attempts` times, or its chain's predecessor failed for good.
    Failed,
    /// Its sweeps were cancelled before it ran.
    Cancelled,
}

impl PointStatus {
    pub const ALL: [PointStatus; 5] =
        [PointStatus::Queued, PointStatus::Leased, PointStatus::Done, PointStatus::Failed, PointStatus::Cancelled];

    pub fn as_str(self) -> &'static str {
        match self {
            PointStatus::Queued => "queued",
            PointStatus::Leased => "leased",
            PointStatus::Done => "done",
            PointStatus::Failed => "failed",
            PointStatus::Cancelled => "cancelled",
        }
    }

    /// Whether no worker will run the point again (unless it is submitted again).
    pub fn is_final(self) -> bool {
        matches!(self, PointStatus::Done | PointStatus::Failed | PointStatus::Cancelled)
    }
}

impl fmt::Display for PointStatus {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())
    }
}
