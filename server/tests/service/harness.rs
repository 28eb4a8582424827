//! Test scaffolding: an in-process app on a fresh temporary database, and requests to it.

use axum::body::Body;
use axum::http::{Request, StatusCode};
use axum::Router;
use http_body_util::BodyExt;
use serde_json::{json, Value};
use tower::ServiceExt;
use yieldsweep_server::{app, AppState, Config};

/// An app over its own temporary database (removed on drop).
pub struct TestApp {
    pub state: AppState,
    router: Router,
    _dir: tempfile::TempDir,
}

/// Logs are quiet unless `YIELDSWEEP_LOG` is set (to a tracing filter).
fn init_logs() {
    if let Ok(filter) = std::env::var("YIELDSWEEP_LOG") {
        let _ = tracing_subscriber::fmt().with_env_filter(filter).with_test_writer().try_init();
    }
}

pub async fn spawn_app_with(configure: impl FnOnce(&mut Config)) -> TestApp {
    init_logs();
    let dir = tempfile::tempdir().unwrap();
    let mut config = Config::for_tests(dir.path().to_path_buf());
    configure(&mut config);
    let state = AppState::open(config).await.unwrap();
    TestApp { router: app(state.clone()), state, _dir: dir }
}

pub async fn spawn_app() -> TestApp {
    spawn_app_with(|_| {}).await
}

impl TestApp {
    /// Sends a request; returns the status and the body (JSON if it parses, else a string).
    pub async fn send(&self, method: &str, uri: &str, body: Option<&str>) -> (StatusCode, Value) {
        let (status, bytes) = self.send_raw(method, uri, body).await;
        let value =
            serde_json::from_slice(&bytes).unwrap_or_else(|_| Value::String(String::from_utf8_lossy(&bytes).into()));
        (status, value)
    }

    pub async fn send_raw(&self, method: &str, uri: &str, body: Option<&str>) -> (StatusCode, Vec<u8>) {
        let request = Request::builder()
            .method(method)
            .uri(uri)
            .header("content-type", "application/json")
            .body(body.map_or_else(Body::empty, |b| Body::from(b.to_string())))
            .unwrap();
        let response = self.router.clone().oneshot(request).await.unwrap();
        let status = response.status();
        (status, response.into_body().collect().await.unwrap().to_bytes().to_vec())
    }

    pub async fn post(&self, uri: &str, body: &Value) -> (StatusCode, Value) {
        self.send("POST", uri, Some(&body.to_string())).await
    }

    pub async fn get(&self, uri: &str) -> (StatusCode, Value) {
        self.send("GET", uri, None).await
    }

    /// Row counts of every table, to check that a refused request wrote nothing.
    pub async fn row_counts(&self) -> Vec<i64> {
        let mut out = Vec::new();
        for table in ["sweeps", "points", "sweep_points", "partial_series", "maps"] {
            let (n,): (i64,) =
                sqlx::query_as(&format!("SELECT COUNT(*) FROM {table}")).fetch_one(&self.state.db.read).await.unwrap();
            out.push(n);
        }
        out
    }

    /// Leases the next point as worker `name`.
    pub async fn lease(&self, name: &str) -> (StatusCode, Value) {
        self.post("/api/worker/lease", &json!({ "worker": name, "solver_version": yieldsweep_core::SOLVER_VERSION }))
            .await
    }

    /// Runs a leased point with the core, as a worker would, and reports the result.
    pub async fn complete(&self, lease: &Value) -> (StatusCode, Value) {
        let spec: yieldsweep_core::spec::PointSpec = serde_json::from_value(lease["spec"].clone()).unwrap();
        let outcome = yieldsweep_core::run::run_point(&spec, &mut yieldsweep_core::observe::Silent).unwrap();
        let uri = format!("/api/worker/points/{}/result", lease["point_id"]);
        self.post(&uri, &json!({ "lease_id": lease["lease_id"], "outcome": outcome })).await
    }
}

/// A sweep of quick one-site points (milliseconds each).
pub fn tiny_sweep(alphas: &[f64], seeds: u64) -> Value {
    json!({
        "name": "tiny",
        "base": { "model": "one_site", "window_strain": 20, "transient_strain": 5, "series_points": 20 },
        "axes": { "alpha": alphas },
        "seeds": seeds,
    })
}
