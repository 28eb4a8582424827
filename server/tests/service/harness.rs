//! Test scaffolding: an in-process app on a fresh temporary database, and requests to it.
//! Requests carry the token their route needs unless a test says otherwise (`request`).

use axum::body::Body;
use axum::http::{header, HeaderMap, Request, StatusCode};
use axum::Router;
use http_body_util::BodyExt;
use serde_json::{json, Value};
use tower::ServiceExt;
use yieldsweep_server::{app, AppState, Config};

/// An app over its own temporary database (removed on drop).
pub struct TestApp {
    pub state: AppState,
    router: Router,
    pub dir: tempfile::TempDir,
}

/// A response: status, headers, body bytes.
pub struct Reply {
    pub status: StatusCode,
    pub headers: HeaderMap,
    pub body: Vec<u8>,
}

impl Reply {
    pub fn json(&self) -> Value {
        serde_json::from_slice(&self.body).unwrap_or_else(|_| Value::String(String::from_utf8_lossy(&self.body).into()))
    }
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
    TestApp { router: app(state.clone()), state, dir }
}

pub async fn spawn_app() -> TestApp {
    spawn_app_with(|_| {}).await
}

impl TestApp {
    /// The server restarted on the same data directory (a new state, as a new process opens it).
    pub async fn restart(&mut self) {
        self.state = AppState::open((*self.state.config).clone()).await.unwrap();
        self.router = app(self.state.clone());
    }

    /// Sends a request; returns the status and the body (JSON if it parses, else a string).
    pub async fn send(&self, method: &str, uri: &str, body: Option<&str>) -> (StatusCode, Value) {
        let reply = self.send_with_token(method, uri, body).await;
        (reply.status, reply.json())
    }

    pub async fn send_raw(&self, method: &str, uri: &str, body: Option<&str>) -> (StatusCode, Vec<u8>) {
        let reply = self.send_with_token(method, uri, body).await;
        (reply.status, reply.body)
    }

    async fn send_with_token(&self, method: &str, uri: &str, body: Option<&str>) -> Reply {
        let authorization = format!("Bearer {}", self.token_for(uri));
        self.request(method, uri, body.map(str::as_bytes), Some(&authorization)).await
    }

    /// The token a route needs: the worker token for `/api/worker/*`, else the API token.
    pub fn token_for(&self, uri: &str) -> &str {
        let tokens = &self.state.tokens;
        let token = if uri.starts_with("/api/worker/") { &tokens.worker } else { &tokens.api };
        token.secret().expose()
    }

    /// Sends a request with the `Authorization` header given, if any.
    pub async fn request(&self, method: &str, uri: &str, body: Option<&[u8]>, authorization: Option<&str>) -> Reply {
        let mut request = Request::builder().method(method).uri(uri).header("content-type", "application/json");
        if let Some(a) = authorization {
            request = request.header(header::AUTHORIZATION, a);
        }
        let request = request.body(body.map_or_else(Body::empty, |b| Body::from(b.to_vec()))).unwrap();
        let response = self.router.clone().oneshot(request).await.unwrap();
        let (status, headers) = (response.status(), response.headers().clone());
        Reply { status, headers, body: response.into_body().collect().await.unwrap().to_bytes().to_vec() }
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

    /// The status of a request, without reading the body (an event stream never ends).
    pub async fn status(&self, uri: &str, authorization: Option<&str>) -> StatusCode {
        let mut request = Request::builder().uri(uri);
        if let Some(a) = authorization {
            request = request.header(header::AUTHORIZATION, a);
        }
        self.router.clone().oneshot(request.body(Body::empty()).unwrap()).await.unwrap().status()
    }

    /// Row counts and every point's and sweep's state, to check that a refused request changed
    /// nothing, not even a row in place (a heartbeat's progress, a cancellation).
    pub async fn fingerprint(&self) -> String {
        let (points,): (Option<String>,) = sqlx::query_as(
            "SELECT group_concat(id || ':' || status || ':' || attempts || ':' || progress || ':' || COALESCE(lease_id, '-')
             || ':' || COALESCE(lease_expires_at, '-') || ':' || updated_at, ' ') FROM points",
        )
        .fetch_one(&self.state.db.read)
        .await
        .unwrap();
        let (sweeps,): (Option<String>,) =
            sqlx::query_as("SELECT group_concat(id || ':' || COALESCE(cancelled_at, '-'), ' ') FROM sweeps")
                .fetch_one(&self.state.db.read)
                .await
                .unwrap();
        format!(
            "{:?} points [{}] sweeps [{}]",
            self.row_counts().await,
            points.unwrap_or_default(),
            sweeps.unwrap_or_default()
        )
    }

    /// Leases the next point as worker `name`.
    pub async fn lease(&self, name: &str) -> (StatusCode, Value) {
        self.post("/api/worker/lease", &json!({ "worker": name, "solver_version": yieldsweep_core::SOLVER_VERSION }))
            .await
    }

    /// Leases and completes points until none is left to lease.
    pub async fn run_all(&self) {
        loop {
            let (status, lease) = self.lease("w").await;
            if status != StatusCode::OK || lease.get("point_id").is_none() {
                break;
            }
            let (status, body) = self.complete(&lease).await;
            assert_eq!(status, StatusCode::OK, "{body}");
        }
    }

    /// Runs a leased point with the core, as a worker would, and reports the result.
    pub async fn complete(&self, lease: &Value) -> (StatusCode, Value) {
        let (uri, body) = result_report(lease);
        self.post(&uri, &body).await
    }
}

/// The result route and report of a leased point, run with the core as a worker would.
pub fn result_report(lease: &Value) -> (String, Value) {
    let spec: yieldsweep_core::spec::PointSpec = serde_json::from_value(lease["spec"].clone()).unwrap();
    let outcome = yieldsweep_core::run::run_point(&spec, &mut yieldsweep_core::observe::Silent).unwrap();
    let uri = format!("/api/worker/points/{}/result", lease["point_id"]);
    (uri, json!({ "lease_id": lease["lease_id"], "outcome": outcome }))
}

/// A sweep of quick one-site points (milliseconds each), of the stochastic potential, whose
/// seeds matter.
pub fn tiny_sweep(alphas: &[f64], seeds: u64) -> Value {
    json!({
        "name": "tiny",
        "base": { "model": "one_site", "potential": "stochastic", "window_strain": 20, "transient_strain": 5,
                  "series_points": 20 },
        "axes": { "alpha": alphas },
        "seeds": seeds,
    })
}
