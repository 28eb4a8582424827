//! The JSON of every message, as the server and workers of 0.13 wrote it: each parses into its
//! type and serializes back to the same JSON, optional fields omitted or `null` as before.

use serde::de::DeserializeOwned;
use serde::Serialize;
use serde_json::{json, Value};
use yieldsweep_protocol::*;

/// `wire` read as a `T` and written again is `wire`; returns the `T`.
fn round_trip<T: Serialize + DeserializeOwned>(wire: Value) -> T {
    let message: T = serde_json::from_value(wire.clone()).expect("the wire JSON parses");
    assert_eq!(serde_json::to_value(&message).unwrap(), wire);
    message
}

fn spec() -> Value {
    json!({ "model": "one_site", "scene": "steady_state", "alpha": 0.2, "seed": 7 })
}

#[test]
fn lease_requests_omit_what_they_do_not_ask() {
    let one: LeaseRequest = round_trip(json!({ "worker": "host:1", "solver_version": "0.13.0" }));
    assert_eq!((one.max_points, one.model), (None, None));
    let refill: LeaseRequest =
        round_trip(json!({ "worker": "host:1", "solver_version": "0.13.0", "max_points": 16, "model": "one_site" }));
    assert_eq!((refill.max_points, refill.model.as_deref()), (Some(16), Some("one_site")));
    let unknown = json!({ "worker": "w", "solver_version": "v", "max_point": 2 });
    assert!(serde_json::from_value::<LeaseRequest>(unknown).is_err(), "a misspelt field is refused");
}

#[test]
fn a_lease_says_null_for_each_absent_link() {
    let lease = json!({
        "point_id": 3, "lease_id": "l-3", "spec": spec(), "attempt": 1, "lease_ms": 30000,
        "heartbeat_ms": 10000, "snapshot": null, "keep_state": false, "start_state": null,
        "hand_on": false, "extends": null,
    });
    let read: Lease = round_trip(lease.clone());
    assert_eq!(read.spec.alpha, Some(0.2));
    let leases: Leases = round_trip(json!({ "leases": [lease.clone(), lease.clone()] }));
    assert_eq!(leases.leases.len(), 2);
    let one: LeaseReply = round_trip(lease.clone());
    assert!(matches!(one, LeaseReply::One(_)));
    let batch: LeaseReply = round_trip(json!({ "leases": [lease] }));
    assert!(matches!(&batch, LeaseReply::Batch(b) if b.leases.len() == 1));
    assert_eq!(batch.into_leases()[0].point_id, 3);
}

#[test]
fn a_lease_carries_what_its_point_starts_from() {
    let lease: Lease = round_trip(json!({
        "point_id": 4, "lease_id": "l-4", "spec": spec(), "attempt": 2, "lease_ms": 30000,
        "heartbeat_ms": 10000,
        "snapshot": { "steps": 500, "strain": 0.25, "fraction": 0.5, "bytes": 4096, "worker": "host:2",
                      "saved_at": 1700000000000_i64, "series_rows": 40, "url": "/api/worker/points/4/snapshot" },
        "keep_state": true,
        "start_state": { "url": "/api/worker/points/4/start-state", "after_point": 2 },
        "hand_on": true,
        "extends": { "spec": spec(), "url": "/api/worker/points/4/extend-from" },
    }));
    let snapshot = lease.snapshot.expect("a snapshot");
    assert_eq!((snapshot.info.steps, snapshot.info.worker.as_deref()), (500, Some("host:2")));
    assert_eq!(snapshot.info.series_rows, Some(40));
    assert_eq!(lease.start_state.map(|s| s.after_point), Some(2));
    let unknown: Lease = serde_json::from_value(json!({
        "point_id": 4, "lease_id": "l-4", "spec": spec(), "attempt": 1, "lease_ms": 3, "heartbeat_ms": 1,
        "a_later_field": true,
    }))
    .expect("a reply may carry more than this worker knows");
    assert!(!unknown.keep_state && unknown.snapshot.is_none());
}

#[test]
fn heartbeats_and_their_replies() {
    let hb: Heartbeat = round_trip(json!({
        "lease_id": "l", "progress": 0.5, "phase": "window",
        "series": [{ "t": 1.0, "strain": 0.01, "stress": 0.2, "e1": 0.0, "e3": 0.1, "energy": -1.5,
                     "plastic_events": 3 }],
    }));
    assert_eq!(hb.series[0].plastic_events, 3);
    let bare: Heartbeat = round_trip(json!({ "lease_id": "l", "progress": 0.0, "series": [] }));
    assert_eq!(bare.phase, None);
    round_trip::<HeartbeatReply>(json!({ "lease_ms": 30000 }));
}

#[test]
fn results_failures_and_releases() {
    let outcome = json!({
        "solver_version": "0.13.0", "spec": spec(), "seed": 7,
        "scalars": [{ "name": "stress", "value": 0.31, "error": 0.01, "tau": 2.5 }],
        "convergence": null, "warnings": [], "steps": 1000, "series": [], "maps": [], "curves": [],
    });
    let result: ResultReport = round_trip(json!({ "lease_id": "l", "outcome": outcome }));
    assert_eq!(result.outcome.seed, 7);
    assert_eq!(result.provenance, None, "an older worker's result has no provenance");
    let provenance = json!({
        "git_commit": "905cfe0", "git_dirty": null, "build_profile": "release", "opt_level": "3",
        "cpu_model": "AMD EPYC 7B13", "isa": "avx2", "host": "node-3", "wall_seconds": 1.25,
        "site_steps": 4096000, "finished_at": 1700000000000_i64,
    });
    let made: ResultReport =
        round_trip(json!({ "lease_id": "l", "outcome": outcome, "provenance": provenance.clone() }));
    let made = made.provenance.expect("a provenance");
    assert_eq!((made.git_dirty, made.site_steps, made.isa.as_str()), (None, 4_096_000, "avx2"));
    let mut misspelt = provenance;
    misspelt["hostname"] = json!("node-3");
    assert!(serde_json::from_value::<Provenance>(misspelt).is_err(), "a misspelt field is refused");
    let failure: FailureReport = round_trip(json!({ "lease_id": "l", "reason": "out of memory" }));
    assert!(!failure.retry, "retry is omitted when false");
    assert!(round_trip::<FailureReport>(json!({ "lease_id": "l", "reason": "no end state", "retry": true })).retry);
    round_trip::<Release>(json!({ "lease_id": "l" }));
    assert!(serde_json::from_value::<Release>(json!({ "lease_id": "l", "why": "x" })).is_err());
    for status in PointStatus::ALL {
        let reply: StatusReply = round_trip(json!({ "status": status.as_str() }));
        assert_eq!(reply.status, status);
    }
}

#[test]
fn upload_queries_and_replies() {
    round_trip::<LeaseQuery>(json!({ "lease_id": "l" }));
    let q: SnapshotQuery = round_trip(json!({ "lease_id": "l", "steps": 10, "strain": 0.1, "fraction": 0.25 }));
    assert_eq!((q.steps, q.series_rows), (10, None));
    let q: SnapshotQuery =
        round_trip(json!({ "lease_id": "l", "steps": 10, "strain": 0.1, "fraction": 0.25, "series_rows": 7 }));
    assert_eq!(q.series_rows, Some(7));
    round_trip::<SnapshotKept>(json!({ "kept": true, "steps": 10 }));
    round_trip::<StateKept>(json!({ "kept": true, "bytes": 4096 }));
}
