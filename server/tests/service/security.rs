//! The security headers on every kind of response, and the Host check against DNS rebinding.

use axum::body::Body;
use axum::http::{header, Request, StatusCode};
use clap::Parser;
use http_body_util::BodyExt;
use serde_json::Value;
use tower::ServiceExt;
use yieldsweep_server::http::security::CONTENT_SECURITY_POLICY;
use yieldsweep_server::{app as router, Config};

use crate::harness::{spawn_app, spawn_app_with, tiny_sweep, TestApp};

/// A request as a browser sends it, with `Host: host`; the status, headers and JSON body.
async fn from_host(
    app: &TestApp,
    method: &str,
    uri: &str,
    host: &str,
    body: &str,
) -> (StatusCode, header::HeaderMap, Value) {
    let request = Request::builder()
        .method(method)
        .uri(uri)
        .header(header::HOST, host)
        .header(header::CONTENT_TYPE, "application/json")
        .header(header::AUTHORIZATION, format!("Bearer {}", app.token_for(uri)))
        .body(if body.is_empty() { Body::empty() } else { Body::from(body.to_owned()) })
        .unwrap();
    let response = router(app.state.clone()).oneshot(request).await.unwrap();
    let (status, headers) = (response.status(), response.headers().clone());
    let bytes = response.into_body().collect().await.unwrap().to_bytes();
    (status, headers, serde_json::from_slice(&bytes).unwrap_or(Value::Null))
}

#[tokio::test]
async fn every_kind_of_response_carries_the_security_headers() {
    let app = spawn_app().await;
    let (status, created) = app.post("/api/sweeps", &tiny_sweep(&[0.1], 1)).await;
    assert_eq!(status, StatusCode::CREATED, "{created}");
    let id = created["id"].as_i64().unwrap();
    let figure = format!("/api/sweeps/{id}/figure.svg");
    for (uri, status, kind) in [
        ("/", StatusCode::OK, "text/html"),
        ("/assets/app.js", StatusCode::OK, "text/javascript"),
        ("/api/sweeps", StatusCode::OK, "application/json"),
        (figure.as_str(), StatusCode::OK, "image/svg+xml"),
        ("/api/sweeps/999", StatusCode::NOT_FOUND, "application/json"),
    ] {
        let reply = app.request("GET", uri, None, Some(&format!("Bearer {}", app.token_for(uri)))).await;
        assert_eq!(reply.status, status, "{uri}");
        let h = |name: header::HeaderName| reply.headers.get(name).map(|v| v.to_str().unwrap().to_owned());
        assert!(h(header::CONTENT_TYPE).unwrap().starts_with(kind), "{uri}: {:?}", h(header::CONTENT_TYPE));
        assert_eq!(h(header::CONTENT_SECURITY_POLICY).as_deref(), Some(CONTENT_SECURITY_POLICY), "{uri}");
        assert_eq!(h(header::X_CONTENT_TYPE_OPTIONS).as_deref(), Some("nosniff"), "{uri}");
        assert_eq!(h(header::X_FRAME_OPTIONS).as_deref(), Some("DENY"), "{uri}");
        assert_eq!(h(header::REFERRER_POLICY).as_deref(), Some("no-referrer"), "{uri}");
    }
    // A refused write says so too.
    let reply = app.request("POST", "/api/sweeps", Some(b"{}"), None).await;
    assert_eq!(reply.status, StatusCode::UNAUTHORIZED);
    assert!(reply.headers.contains_key(header::CONTENT_SECURITY_POLICY));
    // The policy lets no inline or foreign script run, and no other site frame the pages.
    for part in ["script-src 'self';", "frame-ancestors 'none'", "object-src 'none'", "base-uri 'none'"] {
        assert!(CONTENT_SECURITY_POLICY.contains(part), "{part}");
    }
    assert!(!CONTENT_SECURITY_POLICY.contains("unsafe-eval"));
    assert!(!CONTENT_SECURITY_POLICY.split(';').any(|d| d.contains("script-src") && d.contains("unsafe-inline")));
}

#[tokio::test]
async fn a_loopback_server_answers_only_to_loopback_names_and_the_allowed_hosts() {
    let app = spawn_app_with(|c| c.allowed_hosts = vec!["lab.example".into()]).await;
    for host in ["localhost:8080", "127.0.0.1:1234", "[::1]:9", "LocalHost", "lab.example:8080"] {
        let (status, headers, body) = from_host(&app, "GET", "/api/sweeps", host, "").await;
        assert_eq!(status, StatusCode::OK, "{host}: {body}");
        assert!(headers.contains_key(header::CONTENT_SECURITY_POLICY));
    }
    // A rebinding page's name reads nothing and writes nothing, whatever its token.
    let before = app.row_counts().await;
    let spec = tiny_sweep(&[0.1], 1).to_string();
    for (method, uri, body) in [("GET", "/api/sweeps", ""), ("GET", "/", ""), ("POST", "/api/sweeps", spec.as_str())] {
        let (status, headers, reply) = from_host(&app, method, uri, "attacker.example:8080", body).await;
        assert_eq!(status, StatusCode::FORBIDDEN, "{method} {uri}: {reply}");
        assert_eq!(reply["field"], "host");
        assert_eq!(reply["allowed"], "127.0.0.1, ::1, lab.example, localhost");
        assert!(reply["error"].as_str().unwrap().contains("\"attacker.example:8080\""), "{reply}");
        assert!(reply["error"].as_str().unwrap().contains("--allowed-hosts"), "{reply}");
        assert_eq!(headers.get(header::X_FRAME_OPTIONS).unwrap(), "DENY");
    }
    assert_eq!(app.row_counts().await, before, "nothing written");
}

#[tokio::test]
async fn a_server_bound_to_all_addresses_checks_the_host_only_when_hosts_are_given() {
    let open = spawn_app_with(|c| c.bind = "0.0.0.0:0".parse().unwrap()).await;
    let (status, _, _) = from_host(&open, "GET", "/api/sweeps", "lab.example", "").await;
    assert_eq!(status, StatusCode::OK);
    let checked = spawn_app_with(|c| {
        c.bind = "0.0.0.0:0".parse().unwrap();
        c.allowed_hosts = vec!["lab.example".into()];
    })
    .await;
    assert_eq!(from_host(&checked, "GET", "/api/sweeps", "lab.example:80", "").await.0, StatusCode::OK);
    assert_eq!(from_host(&checked, "GET", "/api/sweeps", "other.example", "").await.0, StatusCode::FORBIDDEN);
}

#[test]
fn allowed_hosts_are_a_comma_separated_flag() {
    let config = Config::parse_from(["yieldsweep-server", "--allowed-hosts", "a.example,b.example:8080"]);
    assert_eq!(config.allowed_hosts, ["a.example", "b.example:8080"]);
    assert!(Config::parse_from(["yieldsweep-server"]).allowed_hosts.is_empty());
}
