//! Leasing: what a worker asks for, and the points it is given.

use serde::{Deserialize, Serialize};
use yieldsweep_core::spec::PointSpec;

/// Most points one lease request may take.
pub const MAX_BATCH: u32 = 1024;

/// `POST /api/worker/lease`: a worker asks for work.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
pub struct LeaseRequest {
    /// Who asks (shown in the API; `host:pid` by default).
    pub worker: String,
    /// The worker's `SOLVER_VERSION`: it is only given points of that version.
    pub solver_version: String,
    /// Points the worker can take at once (1 to [`MAX_BATCH`]). Given, the reply is
    /// [`Leases`]: the oldest queued point, and if it is a one-site point, up to
    /// `max_points - 1` more one-site points, never more than the worker's fair share of the
    /// queue (lattice points always come alone). Absent, the reply is one [`Lease`].
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub max_points: Option<u32>,
    /// Only points of this model (`one_site` or `lattice`), e.g. to refill a batch.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub model: Option<String>,
}

/// The reply to a [`LeaseRequest`]: one [`Lease`] without `max_points`, [`Leases`] with it.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(untagged)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
pub enum LeaseReply {
    One(Box<Lease>),
    Batch(Leases),
}

impl LeaseReply {
    /// The leased points, whichever the form.
    pub fn into_leases(self) -> Vec<Lease> {
        match self {
            LeaseReply::One(lease) => vec![*lease],
            LeaseReply::Batch(batch) => batch.leases,
        }
    }
}

/// The reply to a [`LeaseRequest`] with `max_points`: one lease per point.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
pub struct Leases {
    pub leases: Vec<Lease>,
}

/// One leased point: what to run, how often to report, and what it starts from or hands on.
/// Absent links are `null`.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
pub struct Lease {
    pub point_id: i64,
    /// Every report and upload on the point carries it.
    pub lease_id: String,
    /// The point's normalized spec.
    #[cfg_attr(feature = "openapi", schema(value_type = Object))]
    pub spec: PointSpec,
    /// 1 for the first run of the point.
    pub attempt: i64,
    /// How long the lease lasts without a heartbeat.
    pub lease_ms: u64,
    /// How often to send heartbeats (a third of `lease_ms`).
    pub heartbeat_ms: u64,
    /// Where the point resumes: the snapshot the server keeps, downloaded from its `url`.
    #[serde(default)]
    pub snapshot: Option<KeptSnapshot>,
    /// A sweep asked to keep the point's final state: upload it
    /// (`PUT /api/worker/points/{id}/state`, and the final snapshot) before the result.
    #[serde(default)]
    pub keep_state: bool,
    /// A point of a chain starts from the end state of the one before.
    #[serde(default)]
    pub start_state: Option<StartState>,
    /// A later point of a chain waits: upload the end state
    /// (`PUT /api/worker/points/{id}/end-state`) before the result.
    #[serde(default)]
    pub hand_on: bool,
    /// An extension with no snapshot of its own goes on from the final snapshot of the point it
    /// extends.
    #[serde(default)]
    pub extends: Option<Extends>,
}

/// What is known of a point's kept snapshot (also shown on the point's page).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
pub struct SnapshotInfo {
    /// Steps per replica done when it was taken.
    pub steps: i64,
    pub strain: f64,
    /// The run's progress then, in [0, 1].
    pub fraction: f64,
    /// Its size.
    pub bytes: i64,
    /// The worker that uploaded it.
    pub worker: Option<String>,
    /// When, in ms since the Unix epoch.
    pub saved_at: i64,
    /// The series rows handed over before it was taken (`SnapshotQuery::series_rows`): a run
    /// resumed from it counts its rows on from here. Absent: unknown, counted from 0.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub series_rows: Option<i64>,
}

/// A lease's snapshot to resume from: download it from `url` with the lease id.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
pub struct KeptSnapshot {
    #[serde(flatten)]
    pub info: SnapshotInfo,
    pub url: String,
}

/// A chained point's start: the end state of `after_point`, downloaded from `url`.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
pub struct StartState {
    pub url: String,
    pub after_point: i64,
}

/// An extension's start: the final snapshot of the point of `spec`, downloaded from `url`.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
pub struct Extends {
    #[cfg_attr(feature = "openapi", schema(value_type = Object))]
    pub spec: PointSpec,
    pub url: String,
}
