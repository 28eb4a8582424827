//! The API's edges a first hour with it found (issue 34): a formula in a CSV cell, a PATCH's
//! `null`, NUL characters and body limit, one status for a bad query value, the dry run without
//! a token, and the error body its OpenAPI schema describes.

use axum::http::StatusCode;
use serde_json::json;

use crate::harness::{spawn_app, spawn_app_with, tiny_sweep};

#[tokio::test]
async fn a_formula_in_a_name_is_quoted_in_every_csv_and_numbers_are_not() {
    let app = spawn_app().await;
    let mut sweep = tiny_sweep(&[0.1, -0.2], 1);
    sweep["name"] = json!("=HYPERLINK(\"http://evil\",\"x\")");
    let (status, a) = app.post("/api/sweeps", &sweep).await;
    assert_eq!(status, StatusCode::CREATED, "{a}");
    let (_, b) = app.post("/api/sweeps", &json!({ "name": "plain", "base": { "model": "one_site" } })).await;
    app.run_all().await;
    let (status, csv) = app.send_raw("GET", &format!("/api/compare.csv?sweeps={},{}", a["id"], b["id"]), None).await;
    assert_eq!(status, StatusCode::OK);
    let csv = String::from_utf8(csv).unwrap();
    assert!(csv.contains("'=HYPERLINK("), "{csv}");
    assert!(!csv.contains(",=HYPERLINK(") && !csv.contains("\"=HYPERLINK("), "an unquoted formula: {csv}");
    // A negative number stays a number.
    assert!(csv.lines().any(|l| l.contains(",-0.2,")), "{csv}");
    assert!(!csv.contains("'-0.2"), "{csv}");
}

#[tokio::test]
async fn a_patch_clears_with_null_refuses_nul_and_names_its_own_limit() {
    let app = spawn_app().await;
    app.post("/api/sweeps", &tiny_sweep(&[0.1], 1)).await;
    let (status, body) = app.send("PATCH", "/api/sweeps/1", Some(r#"{"note": "keep", "tags": ["a"]}"#)).await;
    assert_eq!(status, StatusCode::OK, "{body}");
    let (status, body) = app.send("PATCH", "/api/sweeps/1", Some(r#"{"note": null, "tags": null}"#)).await;
    assert_eq!(status, StatusCode::OK, "{body}");
    assert_eq!((body["note"].as_str(), body["tags"].clone()), (Some(""), json!([])), "{body}");
    let before = app.fingerprint().await;
    for (patch, field) in [
        (r#"{"note": "a\u0000b"}"#, "note"),
        (r#"{"tags": ["a\u0000"]}"#, "tags[0]"),
        (r#"{"archived": null}"#, "archived"),
    ] {
        let (status, body) = app.send("PATCH", "/api/sweeps/1", Some(patch)).await;
        assert_eq!(
            (status, body["field"].as_str()),
            (StatusCode::UNPROCESSABLE_ENTITY, Some(field)),
            "{patch}: {body}"
        );
    }
    let mut named = tiny_sweep(&[0.1], 1);
    named["name"] = json!("a\u{0}b");
    let (status, body) = app.post("/api/sweeps", &named).await;
    assert_eq!((status, body["field"].as_str()), (StatusCode::UNPROCESSABLE_ENTITY, Some("name")), "{body}");
    let big = json!({ "note": "x".repeat(20_000) }).to_string();
    let (status, body) = app.send("PATCH", "/api/sweeps/1", Some(&big)).await;
    assert_eq!(status, StatusCode::PAYLOAD_TOO_LARGE, "{body}");
    let allowed = body["allowed"].as_str().unwrap();
    assert!(allowed.contains("16 KiB") && !allowed.contains("--max-spec-kib"), "{body}");
    assert_eq!(app.fingerprint().await, before, "a refused PATCH wrote");
}

#[tokio::test]
async fn a_bad_query_value_is_400_naming_it_and_its_values() {
    let app = spawn_app().await;
    let (status, body) = app.get("/api/sweeps?archived=maybe").await;
    assert_eq!((status, body["field"].as_str()), (StatusCode::BAD_REQUEST, Some("archived")), "{body}");
    let (status, body) = app.post("/api/sweeps?dry_run=yes", &tiny_sweep(&[0.1], 1)).await;
    assert_eq!((status, body["field"].as_str()), (StatusCode::BAD_REQUEST, Some("dry_run")), "{body}");
    assert_eq!(body["allowed"], "true, false");
}

#[tokio::test]
async fn the_dry_run_is_open_as_reads_are() {
    let body = tiny_sweep(&[0.1], 1).to_string();
    let open = spawn_app().await;
    let before = open.row_counts().await;
    let reply = open.request("POST", "/api/sweeps?dry_run=true", Some(body.as_bytes()), None).await;
    assert_eq!(reply.status, StatusCode::OK, "{}", reply.json());
    assert_eq!(reply.json()["dry_run"], true);
    assert_eq!(open.row_counts().await, before, "a dry run wrote");
    // A submission still needs the token.
    let reply = open.request("POST", "/api/sweeps", Some(body.as_bytes()), None).await;
    assert_eq!(reply.status, StatusCode::UNAUTHORIZED);
    let locked = spawn_app_with(|c| c.lock_reads = true).await;
    let reply = locked.request("POST", "/api/sweeps?dry_run=true", Some(body.as_bytes()), None).await;
    assert_eq!(reply.status, StatusCode::UNAUTHORIZED, "locked reads lock the dry run");
}

#[tokio::test]
async fn an_error_body_is_flat_as_documented() {
    let app = spawn_app().await;
    let (status, body) = app.get("/api/sweeps/44228803732").await;
    assert_eq!(status, StatusCode::NOT_FOUND);
    assert_eq!(body, json!({ "error": "sweep 44228803732 not found" }));
    let (status, body) = app.post("/api/sweeps", &json!({ "base": { "model": "one_site", "gd": -1 } })).await;
    assert_eq!(status, StatusCode::UNPROCESSABLE_ENTITY);
    let keys: Vec<&str> = body.as_object().unwrap().keys().map(String::as_str).collect();
    assert_eq!(keys, ["allowed", "error", "field"], "{body}");
}
