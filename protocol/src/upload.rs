//! The query parameters of the byte uploads and downloads under a lease
//! (`/api/worker/points/{id}/...`: `snapshot`, `state`, `end-state`, `final-snapshot`,
//! `start-state`, `extend-from`), and the replies to the uploads.

use serde::{Deserialize, Serialize};

/// The query of every upload and download under a lease but a snapshot's upload.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema, utoipa::IntoParams), into_params(parameter_in = Query))]
pub struct LeaseQuery {
    pub lease_id: String,
}

/// The query of `PUT .../snapshot`: where the run was when the snapshot was taken.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema, utoipa::IntoParams), into_params(parameter_in = Query))]
pub struct SnapshotQuery {
    pub lease_id: String,
    /// Steps per replica done.
    pub steps: u64,
    /// The strain of the first replica (finite).
    pub strain: f64,
    /// The run's progress, in [0, 1] (finite; clamped).
    pub fraction: f64,
    /// The series rows the point's leases had handed over in heartbeats when it was taken,
    /// counting those of the runs it resumed from: a lease that resumes from it keeps that many
    /// of the point's live rows, and its run sends the later ones again. Absent: none are kept.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub series_rows: Option<u64>,
}

/// The reply to a kept snapshot.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
pub struct SnapshotKept {
    pub kept: bool,
    pub steps: u64,
}

/// The reply to a kept final state, end state or final snapshot.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
pub struct StateKept {
    pub kept: bool,
    pub bytes: u64,
}
