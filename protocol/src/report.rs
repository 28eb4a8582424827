//! Reports under a lease (`POST /api/worker/points/{id}/...`): heartbeats while the point runs,
//! then a result, a failure or a release, each refused (409 for a lease that is not the point's
//! current one, 410 once it expired) without changing anything.

use serde::{Deserialize, Serialize};
use yieldsweep_core::observe::SeriesRow;
use yieldsweep_core::outcome::Outcome;

use crate::{PointStatus, Provenance};

/// `.../heartbeat`: the run's progress, and the series rows since the previous heartbeat.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
pub struct Heartbeat {
    pub lease_id: String,
    /// In [0, 1] (clamped; not a finite number counts as 0).
    pub progress: f64,
    /// The run's phase, e.g. `transient`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub phase: Option<String>,
    /// Series rows produced since the previous heartbeat.
    #[serde(default)]
    #[cfg_attr(feature = "openapi", schema(value_type = Vec<Object>))]
    pub series: Vec<SeriesRow>,
}

/// The reply to a heartbeat: the lease is renewed for `lease_ms`.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
pub struct HeartbeatReply {
    pub lease_ms: u64,
}

/// `.../result`: the point's outcome, for its spec and solver version, and where it came from.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
pub struct ResultReport {
    pub lease_id: String,
    #[cfg_attr(feature = "openapi", schema(value_type = Object))]
    pub outcome: Outcome,
    /// The build, machine and run behind the outcome; omitted by older workers.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub provenance: Option<Provenance>,
}

/// `.../failure`: the point could not be run.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
pub struct FailureReport {
    pub lease_id: String,
    pub reason: String,
    /// The failure may pass on another try (what the point starts from could not be
    /// downloaded...): counts as an attempt. Otherwise the point fails now (the solver is
    /// deterministic). Omitted when false.
    #[serde(default, skip_serializing_if = "is_false")]
    pub retry: bool,
}

fn is_false(b: &bool) -> bool {
    !b
}

/// `.../release`: the worker gives the point back (it was told to stop); queued again, the
/// attempt not counted.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
pub struct Release {
    pub lease_id: String,
}

/// The reply to a result, a failure or a release: the point's status now.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
pub struct StatusReply {
    pub status: PointStatus,
}
