//! `GET /metrics`: Prometheus text exposition (format 0.0.4), written by hand.
//!
//! Point counts by state and the histogram of done points' durations are read from the database
//! at each scrape, so they survive restarts. The counters (lease expiries, results, failures,
//! HTTP responses by status) live in memory and count since this process started.

use std::collections::BTreeMap;
use std::fmt::Write;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Mutex;

use axum::extract::{Request, State};
use axum::http::header;
use axum::middleware::Next;
use axum::response::{IntoResponse, Response};

use crate::http::error::ApiError;
use crate::http::routes::Routes;
use crate::store::status::PointStatus;
use crate::AppState;

/// Upper bounds of the duration histogram's buckets, in seconds (points run from milliseconds
/// to hours).
const DURATION_BUCKETS: [f64; 12] = [0.01, 0.1, 1.0, 10.0, 30.0, 60.0, 300.0, 600.0, 1800.0, 3600.0, 14400.0, 86400.0];

/// The point states as exported, with the database status each counts (`leased` is `running`).
const STATES: [(&str, PointStatus); 5] = [
    ("queued", PointStatus::Queued),
    ("running", PointStatus::Leased),
    ("done", PointStatus::Done),
    ("failed", PointStatus::Failed),
    ("cancelled", PointStatus::Cancelled),
];

/// The in-memory counters.
#[derive(Debug, Default)]
pub struct Metrics {
    lease_expiries: AtomicU64,
    results: AtomicU64,
    failures: AtomicU64,
    responses: Mutex<BTreeMap<u16, u64>>,
}

impl Metrics {
    pub fn leases_expired(&self, n: usize) {
        self.lease_expiries.fetch_add(n as u64, Ordering::Relaxed);
    }

    pub fn result_accepted(&self) {
        self.results.fetch_add(1, Ordering::Relaxed);
    }

    pub fn failure_reported(&self) {
        self.failures.fetch_add(1, Ordering::Relaxed);
    }

    fn response(&self, status: u16) {
        *self.responses.lock().expect("metrics lock").entry(status).or_default() += 1;
    }
}

pub fn routes() -> Routes {
    Routes::new().get("/metrics", scrape)
}

/// Counts every response by status (the outermost layer, so refusals count too).
pub async fn count_responses(State(state): State<AppState>, request: Request, next: Next) -> Response {
    let response = next.run(request).await;
    state.metrics.response(response.status().as_u16());
    response
}

#[utoipa::path(get, path = "/metrics", tag = "service",
    responses(
        (status = 200, description = "Prometheus text exposition (format 0.0.4)",
         content_type = "text/plain", body = String)))]
async fn scrape(State(state): State<AppState>) -> Result<Response, ApiError> {
    let by_status: Vec<(PointStatus, i64)> =
        sqlx::query_as("SELECT status, COUNT(*) FROM points GROUP BY status").fetch_all(&state.db.read).await?;
    let durations: Vec<(i64,)> =
        sqlx::query_as("SELECT finished_at - leased_at FROM points WHERE status = ? AND leased_at IS NOT NULL")
            .bind(PointStatus::Done)
            .fetch_all(&state.db.read)
            .await?;
    let durations: Vec<f64> = durations.into_iter().map(|(ms,)| ms.max(0) as f64 / 1000.0).collect();
    let text = render(&by_status, &durations, &state.metrics);
    Ok(([(header::CONTENT_TYPE, "text/plain; version=0.0.4; charset=utf-8")], text).into_response())
}

fn family(out: &mut String, name: &str, kind: &str, help: &str) {
    let _ = writeln!(out, "# HELP {name} {help}\n# TYPE {name} {kind}");
}

/// The exposition text of the database's figures and the counters.
fn render(by_status: &[(PointStatus, i64)], durations: &[f64], m: &Metrics) -> String {
    let mut out = String::new();
    family(&mut out, "yieldsweep_points", "gauge", "Points by state, from the database.");
    for (state, status) in STATES {
        let n: i64 = by_status.iter().filter(|(s, _)| *s == status).map(|(_, n)| n).sum();
        let _ = writeln!(out, "yieldsweep_points{{state=\"{state}\"}} {n}");
    }
    family(
        &mut out,
        "yieldsweep_point_duration_seconds",
        "histogram",
        "Run time of done points' successful attempt (lease to result), from the database.",
    );
    for le in DURATION_BUCKETS {
        let n = durations.iter().filter(|&&d| d <= le).count();
        let _ = writeln!(out, "yieldsweep_point_duration_seconds_bucket{{le=\"{le}\"}} {n}");
    }
    let _ = writeln!(out, "yieldsweep_point_duration_seconds_bucket{{le=\"+Inf\"}} {}", durations.len());
    let _ = writeln!(out, "yieldsweep_point_duration_seconds_sum {}", durations.iter().sum::<f64>());
    let _ = writeln!(out, "yieldsweep_point_duration_seconds_count {}", durations.len());
    for (name, help, counter) in [
        ("yieldsweep_lease_expiries_total", "Leases that expired without a report, since start.", &m.lease_expiries),
        ("yieldsweep_results_total", "Results accepted from workers, since start.", &m.results),
        ("yieldsweep_failures_total", "Failures reported by workers, since start.", &m.failures),
    ] {
        family(&mut out, name, "counter", help);
        let _ = writeln!(out, "{name} {}", counter.load(Ordering::Relaxed));
    }
    family(&mut out, "yieldsweep_http_requests_total", "counter", "HTTP responses by status, since start.");
    for (status, n) in m.responses.lock().expect("metrics lock").iter() {
        let _ = writeln!(out, "yieldsweep_http_requests_total{{status=\"{status}\"}} {n}");
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn exposition_has_every_state_cumulative_buckets_and_the_counters() {
        let m = Metrics::default();
        m.leases_expired(2);
        m.result_accepted();
        m.response(200);
        m.response(401);
        m.response(401);
        let text = render(&[(PointStatus::Leased, 3), (PointStatus::Done, 2)], &[0.05, 20.0], &m);
        for line in [
            "yieldsweep_points{state=\"queued\"} 0",
            "yieldsweep_points{state=\"running\"} 3",
            "yieldsweep_points{state=\"done\"} 2",
            "yieldsweep_point_duration_seconds_bucket{le=\"0.01\"} 0",
            "yieldsweep_point_duration_seconds_bucket{le=\"0.1\"} 1",
            "yieldsweep_point_duration_seconds_bucket{le=\"30\"} 2",
            "yieldsweep_point_duration_seconds_bucket{le=\"+Inf\"} 2",
            "yieldsweep_point_duration_seconds_sum 20.05",
            "yieldsweep_point_duration_seconds_count 2",
            "yieldsweep_lease_expiries_total 2",
            "yieldsweep_results_total 1",
            "yieldsweep_http_requests_total{status=\"401\"} 2",
            "# TYPE yieldsweep_point_duration_seconds histogram",
        ] {
            assert!(text.lines().any(|l| l == line), "no line {line:?} in\n{text}");
        }
    }
}
