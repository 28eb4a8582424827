//! Goal sweeps (docs/ADAPTIVE.md): refusals that name the field, rounds planned in-process
//! across a server restart with no point planned twice, and a one-site flow-curve goal run to
//! `met` by a real server and its workers.

use std::collections::HashSet;

use axum::http::StatusCode;
use serde_json::{json, Value};
use yieldsweep_server::http::events::Event;
use yieldsweep_server::science::goals::advance_all;
use yieldsweep_server::store::status::SweepStatus;

use crate::harness::{spawn_app, TestApp};
use crate::processes::{get, Server};

/// A one-site flow-curve goal: sigma_c per alpha to `error`, gd chosen in [0.01, 1].
pub fn one_site_goal(alphas: &[f64], error: &str) -> Value {
    json!({
        "name": "goal",
        "scene": "one_site_flow_curve",
        "base": { "preset": "draft" },
        "axes": { "alpha": alphas, "gd": { "range": [0.01, 1], "scale": "log" } },
        "goal": { "herschel_bulkley.sigma_c": error },
        "budget": { "core_hours": 0.5 },
    })
}

async fn points_of(app: &TestApp, id: i64) -> Vec<Value> {
    let (status, points) = app.get(&format!("/api/sweeps/{id}/points")).await;
    assert_eq!(status, StatusCode::OK);
    points.as_array().unwrap().clone()
}

#[tokio::test]
async fn a_goal_the_scene_cannot_serve_is_refused_naming_it_and_the_ones_it_serves() {
    let app = spawn_app().await;
    let before = app.row_counts().await;
    let mut spec = one_site_goal(&[0.0], "1%");
    spec["goal"] = json!({ "envelope.sin_phi": 0.02 });
    let (status, body) = app.post("/api/sweeps", &spec).await;
    assert_eq!(status, StatusCode::UNPROCESSABLE_ENTITY, "{body}");
    assert_eq!(body["field"], "goal.envelope.sin_phi");
    let allowed = body["allowed"].as_str().unwrap();
    assert!(allowed.contains("herschel_bulkley.sigma_c") && allowed.contains("herschel_bulkley.beta"), "{body}");
    let mut spec = one_site_goal(&[0.0], "1%");
    spec["axes"]["gd"] = json!({ "range": [0.01, 1], "scale": "cubic" });
    let (status, body) = app.post("/api/sweeps", &spec).await;
    assert_eq!(status, StatusCode::UNPROCESSABLE_ENTITY, "{body}");
    assert!(body["field"].as_str().unwrap().starts_with("axes.gd"), "{body}");
    assert!(body["allowed"].as_str().unwrap().contains("log"), "{body}");
    let mut spec = one_site_goal(&[0.0], "1%");
    spec["budget"] = json!({ "core_hours": 1e-9 });
    let (status, body) = app.post("/api/sweeps", &spec).await;
    assert_eq!((status, body["field"].as_str()), (StatusCode::UNPROCESSABLE_ENTITY, Some("budget.core_hours")));
    assert_eq!(app.row_counts().await, before, "a refusal writes nothing");
    let (_, schema) = app.get("/api/schema").await;
    assert_eq!(schema["goals"]["one_site_flow_curve"], json!(["herschel_bulkley.sigma_c", "herschel_bulkley.beta"]));
}

#[tokio::test]
async fn a_dry_run_shows_the_initial_design_and_writes_nothing() {
    let app = spawn_app().await;
    let before = app.row_counts().await;
    let (status, body) = app.post("/api/sweeps?dry_run=true", &one_site_goal(&[0.0, 0.5], "1%")).await;
    assert_eq!(status, StatusCode::OK, "{body}");
    assert_eq!(body["total"], 10, "5 rates per alpha: {body}");
    assert!(body["goal"]["initial_design_core_hours"].as_f64().unwrap() > 0.0, "{body}");
    assert_eq!(app.row_counts().await, before);
}

/// Rounds planned across a restart: the server that restarts with round 2 in flight plans
/// nothing until it lands, no point is in the sweep twice, and the rounds are numbered without
/// a gap; the goal ends `met` with its error within the goal.
#[tokio::test]
async fn a_restart_mid_round_plans_no_point_twice_and_the_goal_is_met() {
    let mut app = spawn_app().await;
    let (status, sweep) = app.post("/api/sweeps", &one_site_goal(&[0.0], "0.3%")).await;
    assert_eq!(status, StatusCode::CREATED, "{sweep}");
    let id = sweep["id"].as_i64().unwrap();
    assert_eq!(points_of(&app, id).await.len(), 5);
    assert!(points_of(&app, id).await.iter().all(|p| p["round"] == 1 && p["why"] == "initial design"));
    let mut rounds = 1;
    let summary = loop {
        let mut events = app.state.events.subscribe();
        app.run_all().await;
        // The round landed, but the planner has not stopped: no one is told the sweep is done.
        let mut told_done = false;
        while let Ok(event) = events.try_recv() {
            told_done |= matches!(event, Event::Sweep { status: SweepStatus::Done, .. });
        }
        assert!(!told_done, "a goal sweep between rounds was announced done");
        advance_all(&app.state).await.unwrap();
        let count = points_of(&app, id).await.len();
        app.restart().await;
        advance_all(&app.state).await.unwrap();
        assert_eq!(points_of(&app, id).await.len(), count, "a restart planned the same round again");
        let (_, summary) = app.get(&format!("/api/sweeps/{id}")).await;
        if !summary["goal"]["reason"].is_null() {
            break summary;
        }
        assert_eq!(summary["status"], "running", "between rounds the sweep runs: {summary}");
        rounds += 1;
        assert!(rounds <= 12, "{summary}");
    };
    let goal = &summary["goal"];
    eprintln!("measured: one-site sigma_c goal {goal}");
    assert_eq!((goal["reason"].as_str(), goal["met"].as_bool()), (Some("met"), Some(true)), "{summary}");
    assert!(goal["error"].as_f64().unwrap() <= goal["bound"].as_f64().unwrap(), "{goal}");
    assert!(goal["rounds"].as_i64().unwrap() >= 2, "the goal took more than the initial design: {goal}");
    assert_eq!(summary["status"], "done");
    let points = points_of(&app, id).await;
    let keys: HashSet<String> = points.iter().map(|p| p["spec"].to_string()).collect();
    assert_eq!(keys.len(), points.len(), "a point planned twice");
    let numbers: HashSet<i64> = points.iter().map(|p| p["round"].as_i64().unwrap()).collect();
    assert_eq!(numbers, (1..=goal["rounds"].as_i64().unwrap()).collect(), "rounds without a gap");
    assert!(points.iter().all(|p| p["status"] == "done"));
    // Deleting a goal sweep takes its rounds with it.
    assert_eq!(app.send("DELETE", &format!("/api/sweeps/{id}"), None).await.0, StatusCode::OK);
}

/// The real server and two of its workers run a two-alpha goal sweep to `met`: rounds planned
/// by the background task as points land, nothing left waiting.
#[test]
fn a_one_site_goal_sweep_runs_to_met_through_real_workers() {
    let dir = tempfile::tempdir().unwrap();
    let server = Server::start(dir.path(), 2, 5.0);
    let (status, sweep) = server.post("/api/sweeps", &one_site_goal(&[0.0, 0.5], "0.3%"));
    assert_eq!(status, 201, "{sweep}");
    let url = server.api(&format!("/api/sweeps/{}", sweep["id"]));
    let summary = yieldsweep_systest::wait_for(120, "the goal to stop", || {
        Some(get(&url)).filter(|s| !s["goal"]["reason"].is_null() && s["status"] == "done")
    });
    let goal = &summary["goal"];
    eprintln!("measured: two-alpha one-site goal through workers {goal}, counts {}", summary["counts"]);
    assert_eq!(goal["reason"], "met", "{summary}");
    assert!(goal["error"].as_f64().unwrap() <= goal["bound"].as_f64().unwrap(), "{goal}");
    assert!(goal["core_hours"].as_f64().unwrap() <= goal["budget_core_hours"].as_f64().unwrap());
    assert_eq!(summary["counts"]["queued"], 0);
    let fits = get(&format!("{url}/fits"));
    let sigma_cs = fits["fits"].as_array().unwrap().iter().filter(|f| f["name"] == "sigma_c").count();
    assert_eq!(sigma_cs, 2, "a fit per alpha: {fits}");
    assert!(server.terminate().success());
}

/// The goal met while some of a round's points still wait: they are cancelled, and the sweep is
/// done. The points of round 2 land one at a time, the server refitting after each.
#[tokio::test]
async fn a_goal_met_mid_round_cancels_what_still_waits() {
    let app = spawn_app().await;
    let (status, sweep) = app.post("/api/sweeps", &one_site_goal(&[0.0], "0.3%")).await;
    assert_eq!(status, StatusCode::CREATED, "{sweep}");
    let id = sweep["id"].as_i64().unwrap();
    app.run_all().await;
    advance_all(&app.state).await.unwrap();
    let planned = points_of(&app, id).await.len();
    assert!(planned > 6, "round 2 has more than one point: {planned}");
    let summary = loop {
        let (status, lease) = app.lease("w").await;
        assert_eq!(status, StatusCode::OK, "the goal stopped before its points ran out");
        assert_eq!(app.complete(&lease).await.0, StatusCode::OK);
        advance_all(&app.state).await.unwrap();
        let (_, summary) = app.get(&format!("/api/sweeps/{id}")).await;
        if !summary["goal"]["reason"].is_null() {
            break summary;
        }
    };
    assert_eq!(summary["goal"]["reason"], "met", "{summary}");
    let counts = &summary["counts"];
    eprintln!("measured: met with counts {counts}");
    assert!(counts["cancelled"].as_i64().unwrap() >= 1, "{counts}");
    assert_eq!((counts["queued"].as_i64(), summary["status"].as_str()), (Some(0), Some("done")), "{summary}");
}
