//! A sweep's lifecycle in-process: tags, note and archiving (`PATCH`), the list's filters, and
//! deletion (`DELETE`), which keeps the points another sweep shares and cancels the running ones.

use axum::http::StatusCode;
use serde_json::{json, Value};

use crate::harness::{spawn_app, tiny_sweep, TestApp};

async fn submit(app: &TestApp, spec: &Value) -> i64 {
    let (status, created) = app.post("/api/sweeps", spec).await;
    assert_eq!(status, StatusCode::CREATED, "{created}");
    created["id"].as_i64().unwrap()
}

async fn patch(app: &TestApp, id: i64, body: &Value) -> (StatusCode, Value) {
    app.send("PATCH", &format!("/api/sweeps/{id}"), Some(&body.to_string())).await
}

/// The ids of `GET uri`'s sweeps.
async fn listed(app: &TestApp, uri: &str) -> Vec<i64> {
    let (status, list) = app.get(uri).await;
    assert_eq!(status, StatusCode::OK, "{uri}: {list}");
    list.as_array().unwrap().iter().map(|s| s["id"].as_i64().unwrap()).collect()
}

#[tokio::test]
async fn bad_edits_are_refused_naming_the_field_and_change_nothing() {
    let app = spawn_app().await;
    let id = submit(&app, &tiny_sweep(&[0.1], 1)).await;
    let (_, before) = app.get(&format!("/api/sweeps/{id}")).await;
    let many: Vec<String> = (0..21).map(|i| format!("t{i}")).collect();
    let cases = [
        (json!({ "tags": ["ok", "not ok"] }), "tags[1]"),
        (json!({ "tags": [""] }), "tags[0]"),
        (json!({ "tags": ["x".repeat(41)] }), "tags[0]"),
        (json!({ "tags": many }), "tags"),
        (json!({ "tags": "paper" }), "tags"),
        (json!({ "note": "n".repeat(4097) }), "note"),
        (json!({ "archived": "yes" }), "archived"),
        (json!({ "colour": "red" }), "colour"),
    ];
    for (body, field) in cases {
        let (status, reply) = patch(&app, id, &body).await;
        assert!(status.is_client_error(), "{body}: {status} {reply}");
        assert_eq!(reply["field"], field, "{body}: {reply}");
        assert!(!reply["allowed"].is_null(), "{body}: {reply}");
        assert_eq!(app.get(&format!("/api/sweeps/{id}")).await.1, before, "{body}: the sweep changed");
    }
    assert_eq!(patch(&app, 999, &json!({ "note": "x" })).await.0, StatusCode::NOT_FOUND);
    // Twenty distinct tags are allowed, and duplicates collapse before they are counted.
    let mut twenty: Vec<String> = (0..20).map(|i| format!("t{i}")).collect();
    twenty.push("t0".into());
    let (status, edited) = patch(&app, id, &json!({ "tags": twenty })).await;
    assert_eq!((status, edited["tags"].as_array().unwrap().len()), (StatusCode::OK, 20), "{edited}");
    let (status, edited) = patch(&app, id, &json!({ "tags": ["paper", "L:64", "paper"], "note": "draft run" })).await;
    assert_eq!(status, StatusCode::OK, "{edited}");
    assert_eq!((edited["tags"].clone(), edited["note"].clone()), (json!(["paper", "L:64"]), json!("draft run")));
    // An absent field stays as it was.
    let (_, edited) = patch(&app, id, &json!({ "archived": true })).await;
    assert_eq!((edited["tags"].clone(), edited["note"].clone()), (json!(["paper", "L:64"]), json!("draft run")));
    assert!(edited["archived_at"].is_i64(), "{edited}");
}

#[tokio::test]
async fn the_list_hides_archived_sweeps_and_filters_by_tag() {
    let app = spawn_app().await;
    let a = submit(&app, &tiny_sweep(&[0.1], 1)).await;
    let b = submit(&app, &tiny_sweep(&[0.2], 1)).await;
    let c = submit(&app, &tiny_sweep(&[0.3], 1)).await;
    assert_eq!(patch(&app, a, &json!({ "tags": ["paper"] })).await.0, StatusCode::OK);
    assert_eq!(patch(&app, b, &json!({ "tags": ["paper", "draft"], "archived": true })).await.0, StatusCode::OK);
    assert_eq!(listed(&app, "/api/sweeps").await, [a, c]);
    assert_eq!(listed(&app, "/api/sweeps?archived=false").await, [a, c]);
    assert_eq!(listed(&app, "/api/sweeps?archived=true").await, [a, b, c]);
    assert_eq!(listed(&app, "/api/sweeps?archived=only").await, [b]);
    assert_eq!(listed(&app, "/api/sweeps?tag=paper").await, [a]);
    assert_eq!(listed(&app, "/api/sweeps?tag=paper&archived=true").await, [a, b]);
    assert_eq!(listed(&app, "/api/sweeps?tag=nothing").await, Vec::<i64>::new());
    let (status, sweep) = app.get(&format!("/api/sweeps/{b}")).await;
    assert_eq!((status, sweep["tags"].clone()), (StatusCode::OK, json!(["paper", "draft"])), "archived, still served");
    assert_eq!(patch(&app, b, &json!({ "archived": false })).await.1["archived_at"], Value::Null);
    assert_eq!(listed(&app, "/api/sweeps").await, [a, b, c]);
    for (uri, field) in [
        ("/api/sweeps?archived=maybe", "archived"),
        ("/api/sweeps?tag=a%20b", "tag"),
        ("/api/sweeps?colour=red", "colour"),
    ] {
        let (status, reply) = app.get(uri).await;
        assert_eq!((status, reply["field"].as_str()), (StatusCode::BAD_REQUEST, Some(field)), "{uri}: {reply}");
    }
}

#[tokio::test]
async fn deleting_a_sweep_keeps_the_point_it_shares_and_its_result() {
    let app = spawn_app().await;
    let a = submit(&app, &tiny_sweep(&[0.1, 0.2], 1)).await;
    let b = submit(&app, &tiny_sweep(&[0.2, 0.3], 1)).await;
    app.run_all().await;
    let (_, points) = app.get(&format!("/api/sweeps/{a}/points")).await;
    let ids: Vec<i64> = points.as_array().unwrap().iter().map(|p| p["id"].as_i64().unwrap()).collect();
    let (own, shared) = (ids[0], ids[1]);
    let (_, before) = app.get(&format!("/api/sweeps/{b}/results.json")).await;
    let (status, removed) = app.send("DELETE", &format!("/api/sweeps/{a}"), None).await;
    assert_eq!(status, StatusCode::OK, "{removed}");
    assert_eq!(
        (removed["points_removed"].as_i64(), removed["points_shared"].as_i64()),
        (Some(1), Some(1)),
        "{removed}"
    );
    assert_eq!(removed["points_cancelled"], 0);
    assert_eq!(app.get(&format!("/api/sweeps/{a}")).await.0, StatusCode::NOT_FOUND);
    assert_eq!(app.get(&format!("/api/points/{own}")).await.0, StatusCode::NOT_FOUND);
    let (status, point) = app.get(&format!("/api/points/{shared}")).await;
    assert_eq!((status, point["status"].as_str()), (StatusCode::OK, Some("done")), "{point}");
    assert_eq!(app.get(&format!("/api/sweeps/{b}/results.json")).await.1, before, "the other sweep's results");
    assert_eq!(listed(&app, "/api/sweeps?archived=true").await, [b]);
    // sweeps, points, sweep_points, partial_series, maps
    assert_eq!(app.row_counts().await, [1, 2, 2, 0, 0]);
    assert_eq!(app.send("DELETE", &format!("/api/sweeps/{a}"), None).await.0, StatusCode::NOT_FOUND);
    // The ids of the deleted sweep and point are never given again.
    let c = submit(&app, &tiny_sweep(&[0.4], 1)).await;
    assert_eq!(app.send("DELETE", &format!("/api/sweeps/{c}"), None).await.0, StatusCode::OK);
    let d = submit(&app, &tiny_sweep(&[0.4], 1)).await;
    assert_eq!(d, c + 1);
    let (_, points) = app.get(&format!("/api/sweeps/{d}/points")).await;
    assert!(points[0]["id"].as_i64().unwrap() > shared + 1, "{points}");
}

#[tokio::test]
async fn deleting_a_sweep_cancels_its_running_point_and_refuses_the_workers_report() {
    let app = spawn_app().await;
    let id = submit(&app, &tiny_sweep(&[0.1], 1)).await;
    let (status, lease) = app.lease("w").await;
    assert_eq!(status, StatusCode::OK, "{lease}");
    let point = lease["point_id"].as_i64().unwrap();
    let heartbeat = format!("/api/worker/points/{point}/heartbeat");
    let beat = json!({ "lease_id": lease["lease_id"], "progress": 0.5,
        "series": [{ "t": 0.0, "strain": 0.0, "stress": 0.0, "e1": 0.0, "e3": 0.0, "energy": 0.0, "plastic_events": 0 }] });
    assert_eq!(app.post(&heartbeat, &beat).await.0, StatusCode::OK);
    // A snapshot the worker left under the data directory goes with the point.
    let snapshot = app.dir.path().join("snapshots").join(format!("{point}.snap"));
    std::fs::create_dir_all(snapshot.parent().unwrap()).unwrap();
    std::fs::write(&snapshot, b"snapshot").unwrap();
    let (status, removed) = app.send("DELETE", &format!("/api/sweeps/{id}"), None).await;
    assert_eq!(status, StatusCode::OK, "{removed}");
    assert_eq!(
        (removed["points_removed"].as_i64(), removed["points_cancelled"].as_i64(), removed["files_removed"].as_i64()),
        (Some(1), Some(1), Some(1)),
        "{removed}"
    );
    assert!(!snapshot.exists());
    assert_eq!(app.row_counts().await, [0, 0, 0, 0, 0]);
    let (status, reply) = app.post(&heartbeat, &beat).await;
    assert_eq!(status, StatusCode::NOT_FOUND, "{reply}");
    let (status, reply) = app.complete(&lease).await;
    assert_eq!(status, StatusCode::NOT_FOUND, "{reply}");
    assert_eq!(app.row_counts().await, [0, 0, 0, 0, 0], "the refused report stored nothing");
}
