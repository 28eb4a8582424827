//! What a sweep will cost before it is submitted (the dry run's estimate) and what is left of a
//! running one (its ETA), from the cost per site-step measured on the server's own done points.

use axum::http::StatusCode;
use serde_json::{json, Value};

use crate::harness::spawn_app;

/// One-site points long enough (tens of milliseconds) that their leases' spans are measurable.
fn sweep(alphas: &[f64]) -> Value {
    json!({
        "name": "costed",
        "base": { "model": "one_site", "window_strain": 3000, "transient_strain": 100, "series_points": 10 },
        "axes": { "alpha": alphas },
    })
}

#[tokio::test]
async fn a_dry_run_estimates_the_new_points_from_defaults_then_from_measured_done_points() {
    let app = spawn_app().await;
    let spec = sweep(&[0.0, 0.2]);
    let before = app.fingerprint().await;
    let (status, plan) = app.post("/api/sweeps?dry_run=true", &spec).await;
    assert_eq!(status, StatusCode::OK, "{plan}");
    assert_eq!(app.fingerprint().await, before, "a dry run changed the database");
    assert_eq!((plan["new"].as_i64(), plan["reused"].as_i64(), plan["shared"].as_i64()), (Some(2), Some(0), Some(0)));
    let e = &plan["estimate"];
    let rate = &e["rates"][0];
    assert_eq!((rate["kind"].as_str(), rate["measured_on"].as_i64()), (Some("one_site"), Some(0)), "{e}");
    let expected = e["site_steps"]["expected"].as_f64().unwrap();
    assert_eq!(expected, plan["site_steps"].as_f64().unwrap(), "fixed windows: the expected is the planned");
    let hours = expected * rate["seconds_per_site_step"].as_f64().unwrap() / 3600.0;
    assert!((e["core_hours"].as_f64().unwrap() / hours - 1.0).abs() < 1e-12, "{e}");
    assert!(e["wall_seconds"].is_null() && e["workers"] == 0, "no worker connected: {e}");

    let (_, created) = app.post("/api/sweeps", &spec).await;
    let (_, shared) = app.post("/api/sweeps?dry_run=true", &spec).await;
    assert_eq!((shared["new"].as_i64(), shared["shared"].as_i64()), (Some(0), Some(2)), "{shared}");
    app.run_all().await;
    let (_, done) = app.get(&format!("/api/sweeps/{}", created["id"])).await;
    assert_eq!(done["status"], "done");
    let (_, reused) = app.post("/api/sweeps?dry_run=true", &spec).await;
    assert_eq!((reused["new"].as_i64(), reused["reused"].as_i64()), (Some(0), Some(2)), "{reused}");
    assert_eq!(reused["estimate"]["core_hours"], 0.0);

    let (_, bigger) = app.post("/api/sweeps?dry_run=true", &sweep(&[0.1, 0.3, 0.4])).await;
    let e = &bigger["estimate"];
    assert_eq!((bigger["new"].as_i64(), e["workers"].as_i64()), (Some(3), Some(1)), "{bigger}");
    assert_eq!(e["rates"][0]["measured_on"], 2, "measured on the two done points: {e}");
    let (core, wall) = (e["core_hours"].as_f64().unwrap() * 3600.0, e["wall_seconds"].as_f64().unwrap());
    assert!(core > 0.0 && (wall / core - 1.0).abs() < 1e-9, "one worker: the wall time is the core time: {e}");
}

#[tokio::test]
async fn a_running_sweep_has_an_eta_a_queued_or_done_one_none() {
    let app = spawn_app().await;
    let (_, created) = app.post("/api/sweeps", &sweep(&[0.0, 0.1, 0.2])).await;
    let url = format!("/api/sweeps/{}", created["id"]);
    let (_, queued) = app.get(&url).await;
    assert!(queued["status"] == "queued" && queued["eta_seconds"].is_null(), "{queued}");
    let (_, lease) = app.lease("w").await;
    let (_, running) = app.get(&url).await;
    let eta = running["eta_seconds"].as_f64();
    assert!(running["status"] == "running" && eta.is_some_and(|s| s > 0.0), "{running}");
    let (_, list) = app.get("/api/sweeps").await;
    assert_eq!(list[0]["eta_seconds"].as_f64(), eta, "the list says the same: {list}");
    app.complete(&lease).await;
    app.run_all().await;
    let (_, done) = app.get(&url).await;
    assert!(done["status"] == "done" && done["eta_seconds"].is_null(), "{done}");
}
