//! `/metrics` after a small sweep has run through the protocol, with one lease expired, one
//! failure and one cancellation.

use std::time::Duration;

use axum::http::{header, StatusCode};
use serde_json::json;

use crate::harness::{spawn_app_with, tiny_sweep};

/// The value of the exposition line `name` (with its labels), if there is one.
fn sample(text: &str, name: &str) -> Option<f64> {
    text.lines().find_map(|l| l.strip_prefix(name)?.strip_prefix(' ')?.parse().ok())
}

#[tokio::test]
async fn metrics_count_points_by_state_expiries_results_and_durations() {
    let app = spawn_app_with(|c| c.lease_seconds = 0.2).await;
    app.post("/api/sweeps", &tiny_sweep(&[0.0, 0.1, 0.2, 0.3], 1)).await;
    let (_, cancelled) = app.post("/api/sweeps", &tiny_sweep(&[0.5], 1)).await;
    // Point 1 is leased by a worker that dies; its lease expires and it runs again.
    assert_eq!(app.lease("dies").await.0, StatusCode::OK);
    tokio::time::sleep(Duration::from_millis(300)).await;
    for _ in 0..3 {
        let (_, lease) = app.lease("w").await;
        assert_eq!(app.complete(&lease).await.0, StatusCode::OK);
    }
    let (_, doomed) = app.lease("w").await;
    let failure = json!({ "lease_id": doomed["lease_id"], "reason": "no" });
    assert_eq!(
        app.post(&format!("/api/worker/points/{}/failure", doomed["point_id"]), &failure).await.0,
        StatusCode::OK
    );
    assert_eq!(app.post(&format!("/api/sweeps/{}/cancel", cancelled["id"]), &json!({})).await.0, StatusCode::OK);
    app.post("/api/sweeps", &tiny_sweep(&[0.7], 1)).await;
    assert_eq!(app.lease("slow").await.0, StatusCode::OK);
    app.post("/api/sweeps", &tiny_sweep(&[0.9], 1)).await;

    let reply = app.request("GET", "/metrics", None, None).await;
    assert_eq!(reply.status, StatusCode::OK);
    assert_eq!(reply.headers[header::CONTENT_TYPE], "text/plain; version=0.0.4; charset=utf-8");
    let text = String::from_utf8(reply.body).unwrap();
    println!("{text}");
    for (name, want) in [
        ("yieldsweep_points{state=\"queued\"}", 1.0),
        ("yieldsweep_points{state=\"running\"}", 1.0),
        ("yieldsweep_points{state=\"done\"}", 3.0),
        ("yieldsweep_points{state=\"failed\"}", 1.0),
        ("yieldsweep_points{state=\"cancelled\"}", 1.0),
        ("yieldsweep_lease_expiries_total", 1.0),
        ("yieldsweep_results_total", 3.0),
        ("yieldsweep_failures_total", 1.0),
        ("yieldsweep_point_duration_seconds_count", 3.0),
        ("yieldsweep_point_duration_seconds_bucket{le=\"+Inf\"}", 3.0),
        ("yieldsweep_http_requests_total{status=\"201\"}", 4.0),
    ] {
        assert_eq!(sample(&text, name), Some(want), "{name} in\n{text}");
    }
    // Points of milliseconds: all in the 10 s bucket; the sum is their total run time.
    assert_eq!(sample(&text, "yieldsweep_point_duration_seconds_bucket{le=\"10\"}"), Some(3.0));
    let sum = sample(&text, "yieldsweep_point_duration_seconds_sum").unwrap();
    assert!((0.0..30.0).contains(&sum), "{sum}");
}
