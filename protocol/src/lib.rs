//! The worker protocol: every message a worker and the server exchange, request and reply, as
//! types both sides compile against (`server` parses and builds them, `worker` builds and parses
//! them). A worker leases points ([`LeaseRequest`] → [`LeaseReply`]), sends
//! [`Heartbeat`]s, uploads and downloads bytes under its lease ([`LeaseQuery`],
//! [`SnapshotQuery`]), and ends each lease with a [`ResultReport`], a [`FailureReport`] or a
//! [`Release`], each answered with a [`StatusReply`]; a result carries its [`Provenance`].
//!
//! The JSON is the wire format: a field's name, and whether an absent optional field is omitted
//! or `null`, are part of the protocol (the round-trip tests pin both). Requests refuse unknown
//! fields; replies accept them, so a worker reads a newer server's reply.
//!
//! A point's identity crosses the same boundary: [`key`] is its canonical JSON and key, which
//! the server stores points under and a worker's result is checked against.
//!
//! With the `sqlx` feature [`PointStatus`] is a `sqlx::Type`; with `openapi` every message is a
//! `utoipa::ToSchema`. Depends on `yieldsweep-core` (the spec, the outcome, the series rows it
//! carries) and nothing else of the workspace.

pub mod key;
mod lease;
mod provenance;
mod report;
mod status;
mod upload;

pub use lease::{Extends, KeptSnapshot, Lease, LeaseReply, LeaseRequest, Leases, SnapshotInfo, StartState, MAX_BATCH};
pub use provenance::Provenance;
pub use report::{FailureReport, Heartbeat, HeartbeatReply, Release, ResultReport, StatusReply};
pub use status::PointStatus;
pub use upload::{LeaseQuery, SnapshotKept, SnapshotQuery, StateKept};
