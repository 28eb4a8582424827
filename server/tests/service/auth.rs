//! Access: every state-changing route and every worker route refuses a request without its
//! token, with a wrong one or with the other kind (401, nothing changed) and accepts the right
//! one; token files; locked reads; the submit body limit.

use std::os::unix::fs::PermissionsExt;

use axum::http::{header, StatusCode};
use clap::Parser;
use serde_json::{json, Value};
use yieldsweep_server::{AppState, Config};

use crate::harness::{result_report, spawn_app, spawn_app_with, tiny_sweep, TestApp};

/// Sends `body` to `uri` under every wrong `Authorization`, expecting 401 and no change, then
/// under the right one; returns that reply's status and body.
async fn refused_then_accepted(app: &TestApp, uri: &str, body: &Value) -> (StatusCode, Value) {
    let right = app.token_for(uri).to_string();
    let other = if right == app.state.tokens.api.secret().expose() {
        app.state.tokens.worker.secret().expose().to_string()
    } else {
        app.state.tokens.api.secret().expose().to_string()
    };
    let needs = if uri.starts_with("/api/worker/") { "the worker token" } else { "the API token" };
    let wrong = [
        None,
        Some("Bearer".to_string()),
        Some("Bearer 0000000000000000000000000000000000000000000000000000000000000000".to_string()),
        Some(format!("Bearer {}", &right[..right.len() - 1])),
        Some(format!("Bearer {right}x")),
        Some(format!("Bearer {other}")),
        Some(format!("Basic {right}")),
        Some(right.clone()),
    ];
    let bytes = body.to_string().into_bytes();
    let before = app.fingerprint().await;
    for authorization in &wrong {
        let reply = app.request("POST", uri, Some(&bytes), authorization.as_deref()).await;
        assert_eq!(reply.status, StatusCode::UNAUTHORIZED, "POST {uri} with {authorization:?}");
        let challenge = reply.headers.get(header::WWW_AUTHENTICATE).and_then(|v| v.to_str().ok());
        assert!(challenge.is_some_and(|c| c.starts_with("Bearer")), "POST {uri}: challenge {challenge:?}");
        let error = reply.json();
        assert!(error["error"].as_str().is_some_and(|e| e.contains(needs)), "POST {uri}: {error}");
        assert_eq!(error["field"], "authorization");
        assert_eq!(app.fingerprint().await, before, "POST {uri} with {authorization:?} changed the database");
    }
    let reply = app.request("POST", uri, Some(&bytes), Some(&format!("Bearer {right}"))).await;
    (reply.status, reply.json())
}

#[tokio::test]
async fn every_state_changing_and_worker_route_needs_its_own_token() {
    let app = spawn_app().await;
    let (status, sweep) = refused_then_accepted(&app, "/api/sweeps", &tiny_sweep(&[0.1, 0.2, 0.3], 1)).await;
    assert_eq!(status, StatusCode::CREATED, "{sweep}");
    let lease_request = json!({ "worker": "w", "solver_version": yieldsweep_core::SOLVER_VERSION });
    let (status, first) = refused_then_accepted(&app, "/api/worker/lease", &lease_request).await;
    assert_eq!(status, StatusCode::OK, "{first}");
    let point = format!("/api/worker/points/{}", first["point_id"]);
    let beat = json!({ "lease_id": first["lease_id"], "progress": 0.5 });
    assert_eq!(refused_then_accepted(&app, &format!("{point}/heartbeat"), &beat).await.0, StatusCode::OK);
    let release = json!({ "lease_id": first["lease_id"] });
    assert_eq!(refused_then_accepted(&app, &format!("{point}/release"), &release).await.0, StatusCode::OK);
    let (_, second) = app.lease("w").await;
    let (uri, report) = result_report(&second);
    assert_eq!(refused_then_accepted(&app, &uri, &report).await.0, StatusCode::OK);
    // A result under someone else's lease, with the right token, is still refused.
    let (_, third) = app.lease("w").await;
    let (uri, mut foreign) = result_report(&third);
    foreign["lease_id"] = first["lease_id"].clone();
    let before = app.fingerprint().await;
    assert_eq!(app.post(&uri, &foreign).await.0, StatusCode::CONFLICT);
    assert_eq!(app.fingerprint().await, before, "a refused foreign report changed the database");
    let failure = json!({ "lease_id": third["lease_id"], "reason": "out of luck" });
    let uri = format!("/api/worker/points/{}/failure", third["point_id"]);
    assert_eq!(refused_then_accepted(&app, &uri, &failure).await.0, StatusCode::OK);
    let (status, summary) =
        refused_then_accepted(&app, &format!("/api/sweeps/{}/cancel", sweep["id"]), &json!({})).await;
    assert_eq!((status, summary["status"].as_str()), (StatusCode::OK, Some("cancelled")), "{summary}");
    // Any other method than GET is the API's, even where no route is.
    assert_eq!(app.request("DELETE", "/api/sweeps/1", None, None).await.status, StatusCode::UNAUTHORIZED);
    assert_eq!(app.request("POST", "/nowhere", None, None).await.status, StatusCode::UNAUTHORIZED);
}

#[tokio::test]
async fn token_files_are_private_generated_once_and_reused() {
    let app = spawn_app().await;
    let dir = app.dir.path().to_path_buf();
    let mut seen = Vec::new();
    for file in ["yieldsweep.db", "yieldsweep.db-wal", "yieldsweep.db-shm"] {
        let mode = std::fs::metadata(dir.join(file)).unwrap().permissions().mode() & 0o777;
        assert_eq!(mode, 0o600, "{file} has mode {mode:o}");
    }
    for file in ["api.token", "worker.token"] {
        let path = dir.join(file);
        let mode = std::fs::metadata(&path).unwrap().permissions().mode() & 0o777;
        assert_eq!(mode, 0o600, "{file} has mode {mode:o}");
        let text = std::fs::read_to_string(&path).unwrap();
        let token = text.strip_suffix('\n').expect("a newline at the end");
        assert!(token.len() == 64 && token.bytes().all(|b| b.is_ascii_hexdigit()), "{file}: {text:?}");
        seen.push(token.to_string());
    }
    assert_ne!(seen[0], seen[1], "the two tokens differ");
    assert_eq!(app.state.tokens.api.secret().expose(), seen[0]);
    assert_eq!(app.state.tokens.worker.secret().expose(), seen[1]);
    // A second start reads them, and says where they are without printing them.
    let (again, notes) = AppState::open_noting(Config::for_tests(dir.clone())).await.unwrap();
    assert_eq!(again.tokens.api.secret().expose(), seen[0]);
    assert_eq!(again.tokens.worker.secret().expose(), seen[1]);
    assert_eq!(notes.len(), 2);
    assert!(notes.iter().all(|n| n.contains(".token") && !seen.iter().any(|t| n.contains(t))), "{notes:?}");
    // The first start printed each once, in full.
    let fresh = tempfile::tempdir().unwrap();
    let (state, notes) = AppState::open_noting(Config::for_tests(fresh.path().to_path_buf())).await.unwrap();
    assert!(notes[0].starts_with("api token (saved in ") && notes[0].ends_with(state.tokens.api.secret().expose()));
    assert!(
        notes[1].starts_with("worker token (saved in ") && notes[1].ends_with(state.tokens.worker.secret().expose())
    );
}

#[tokio::test]
async fn tokens_given_by_flag_write_no_file_and_short_ones_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    let args = |api: &str| {
        ["yieldsweep-server", "--workers", "0", "--api-token", api, "--worker-token", "worker-token-0123456789"]
            .map(String::from)
    };
    let mut config = Config::try_parse_from(args("api-token-0123456789")).unwrap();
    config.data_dir = dir.path().to_path_buf();
    let (state, notes) = AppState::open_noting(config).await.unwrap();
    assert_eq!(state.tokens.api.secret().expose(), "api-token-0123456789");
    assert!(!dir.path().join("api.token").exists() && !dir.path().join("worker.token").exists());
    assert!(notes.iter().all(|n| n.contains("given by") && !n.contains("0123456789")), "{notes:?}");
    let error = Config::try_parse_from(args("too-short")).unwrap_err().to_string();
    assert!(error.contains("--api-token") && error.contains("at least 16 characters"), "{error}");
    // A token file too short is refused at start, naming the file.
    let short = tempfile::tempdir().unwrap();
    std::fs::write(short.path().join("api.token"), "abc\n").unwrap();
    let error = AppState::open(Config::for_tests(short.path().to_path_buf())).await.unwrap_err().to_string();
    assert!(error.contains("api.token") && error.contains("at least 16"), "{error}");
}

#[tokio::test]
async fn reads_are_open_by_default_and_locked_with_lock_reads() {
    let open = spawn_app().await;
    for uri in ["/api/sweeps", "/api/schema", "/metrics", "/healthz", "/", "/assets/app.js", "/api/events"] {
        assert_eq!(open.status(uri, None).await, StatusCode::OK, "{uri} without a token");
    }
    let app = spawn_app_with(|c| c.lock_reads = true).await;
    app.post("/api/sweeps", &tiny_sweep(&[0.1], 1)).await;
    let api = format!("Bearer {}", app.state.tokens.api.secret().expose());
    let worker = format!("Bearer {}", app.state.tokens.worker.secret().expose());
    for uri in [
        "/api/sweeps",
        "/api/sweeps/1",
        "/api/sweeps/1/points",
        "/api/sweeps/1/results.csv",
        "/api/sweeps/1/results.json",
        "/api/sweeps/1/fits",
        "/api/sweeps/1/figure.svg",
        "/api/sweeps/1/figure.json",
        "/api/points/1",
        "/api/points/1/series.csv",
        "/api/events",
        "/api/schema",
        "/metrics",
    ] {
        assert_eq!(app.status(uri, None).await, StatusCode::UNAUTHORIZED, "{uri} without a token");
        assert_eq!(app.status(uri, Some(&worker)).await, StatusCode::UNAUTHORIZED, "{uri} with the worker token");
        assert_eq!(app.status(uri, Some(&api)).await, StatusCode::OK, "{uri} with the API token");
    }
    for uri in ["/healthz", "/", "/sweeps/1", "/submit", "/assets/app.js", "/examples"] {
        assert_eq!(app.status(uri, None).await, StatusCode::OK, "{uri} stays open");
    }
    // The event stream, and it alone, also takes the token in its query (EventSource sends no headers).
    let token = app.state.tokens.api.secret().expose();
    assert_eq!(app.status(&format!("/api/events?token={token}"), None).await, StatusCode::OK);
    assert_eq!(app.status("/api/events?token=wrong-token-0123456789", None).await, StatusCode::UNAUTHORIZED);
    assert_eq!(app.status(&format!("/api/sweeps?token={token}"), None).await, StatusCode::UNAUTHORIZED);
}

#[tokio::test]
async fn a_spec_over_the_submit_limit_is_413_and_writes_nothing_while_worker_routes_keep_theirs() {
    let app = spawn_app_with(|c| c.max_spec_kib = 1).await;
    let mut spec = tiny_sweep(&[0.1], 1);
    spec["name"] = json!("x".repeat(700));
    assert_eq!(app.post("/api/sweeps", &spec).await.0, StatusCode::CREATED, "under the limit");
    let before = app.fingerprint().await;
    spec["name"] = json!("x".repeat(2000));
    let (status, refused) = app.post("/api/sweeps", &spec).await;
    assert_eq!(status, StatusCode::PAYLOAD_TOO_LARGE);
    assert_eq!(
        (refused["field"].as_str(), refused["allowed"].as_str()),
        (Some("body"), Some("at most 1 KiB (--max-spec-kib)"))
    );
    assert_eq!(app.fingerprint().await, before, "a spec over the limit changed the database");
    // A heartbeat bigger than the spec limit is still taken (worker routes have --max-body-mib).
    let (_, lease) = app.lease("w").await;
    let row =
        json!({ "t": 1.0, "strain": 0.1, "stress": 0.2, "e1": 0.0, "e3": 0.0, "energy": 0.3, "plastic_events": 2 });
    let beat = json!({ "lease_id": lease["lease_id"], "progress": 0.1, "series": vec![row; 40] });
    assert!(beat.to_string().len() > 2048);
    let (status, reply) = app.post(&format!("/api/worker/points/{}/heartbeat", lease["point_id"]), &beat).await;
    assert_eq!(status, StatusCode::OK, "{reply}");
}

#[tokio::test]
async fn a_body_over_the_general_limit_is_a_json_413_naming_it() {
    let app = spawn_app_with(|c| c.max_body_mib = 1).await;
    let before = app.fingerprint().await;
    let big = format!("{{\"worker\": \"{}\"}}", "w".repeat(1024 * 1024 + 1));
    let (status, refused) = app.send("POST", "/api/worker/lease", Some(&big)).await;
    assert_eq!(status, StatusCode::PAYLOAD_TOO_LARGE, "{refused}");
    assert_eq!(refused["field"], "body");
    assert_eq!(refused["allowed"], "at most 1 MiB (--max-body-mib)");
    assert!(refused["error"].as_str().unwrap().contains("over the limit"), "{refused}");
    assert_eq!(app.fingerprint().await, before);
}
