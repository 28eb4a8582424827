//! Goal sweeps (docs/ADAPTIVE.md): refusals that name the field, rounds planned in-process
//! across a server restart with no point planned twice, a round planned ahead (a local-friction
//! slope goal), and a one-site flow-curve goal and Fig. 7's crossing run by a real server and
//! its workers.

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

/// A local-friction goal: `sin phi0` to 0.05 at alpha 0.3, p chosen in [0, 1], one-site points
/// with the stochastic potential at a fixed rate (a few seconds each; their seeds differ).
fn local_friction_goal() -> Value {
    json!({
        "name": "sin phi0 to 0.05",
        "scene": "local_friction",
        "base": { "preset": "draft", "critical": "flow", "alpha": 0.3 },
        "axes": { "p": { "range": [0, 1] } },
        "goal": { "local_friction.sin_phi": 0.05 },
        "budget": { "core_hours": 0.5 },
    })
}

/// Waits until the goal sweep's planner has stopped and its points have ended: its URL and
/// summary.
fn wait_stopped(server: &Server, sweep: &Value, seconds: u64) -> (String, Value) {
    let url = server.api(&format!("/api/sweeps/{}", sweep["id"]));
    let summary = yieldsweep_systest::wait_for(seconds, "the goal to stop", || {
        Some(get(&url)).filter(|s| !s["goal"]["reason"].is_null() && s["status"] == "done")
    });
    (url, summary)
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
    let (url, summary) = wait_stopped(&server, &sweep, 120);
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

/// The real server and two workers run a flow-curve goal as chains (`continue_along: "gd"`,
/// tiny L = 16 points) to its stop: points of later rounds start from the end states of earlier
/// ones, every point ran once (no point ran again to hand on an end state a later round
/// needed), and once the goal stopped no end state is left kept.
#[test]
fn a_chained_goal_sweep_starts_later_rounds_from_kept_end_states() {
    let dir = tempfile::tempdir().unwrap();
    let server = Server::start(dir.path(), 2, 5.0);
    let spec = json!({
        "name": "chained sigma_c",
        "scene": "flow_curve",
        "base": { "preset": "draft", "L": 16, "series_points": 0 },
        "axes": { "gd": { "range": [0.05, 1], "scale": "log" } },
        "continue_along": "gd",
        "goal": { "herschel_bulkley.sigma_c": "1%" },
        "budget": { "core_hours": 0.05 },
    });
    // The dry run shows the initial design as one chain down the rates, and a cost range.
    let (status, dry) = server.post("/api/sweeps?dry_run=true", &spec);
    assert_eq!(status, 200, "{dry}");
    let afters: Vec<Value> = dry["points"].as_array().unwrap().iter().map(|p| p["after"].clone()).collect();
    assert_eq!(afters, [json!(null), json!(0), json!(1), json!(2), json!(3)], "{dry}");
    let range = &dry["goal"]["cost_range"];
    let (low, high) = (range["low_core_hours"].as_f64().unwrap(), range["high_core_hours"].as_f64().unwrap());
    assert!(low > 0.0 && high >= low && range["runs"].as_u64() > Some(0), "{range}");
    let (status, sweep) = server.post("/api/sweeps", &spec);
    assert_eq!((status, sweep["points"].as_i64()), (201, Some(5)), "{sweep}");
    let (url, summary) = wait_stopped(&server, &sweep, 300);
    let goal = &summary["goal"];
    eprintln!("measured: chained goal through workers {goal}, counts {}, dry run's range {range}", summary["counts"]);
    assert!(["met", "budget", "no_candidate"].contains(&goal["reason"].as_str().unwrap()), "{summary}");
    assert!(goal["rounds"].as_i64().unwrap() >= 2, "{goal}");
    let points = get(&format!("{url}/points"));
    let points = points.as_array().unwrap();
    let (mut later, mut chained_later) = (0, 0);
    for p in points.iter().filter(|p| p["status"] == "done") {
        let page = get(&server.api(&format!("/api/points/{}", p["id"])));
        let leases = page["leases"].as_array().unwrap();
        assert_eq!(leases.len(), 1, "point {} ran {} times: {leases:?}", p["id"], leases.len());
        let from = p["spec"]["start_from"].as_str();
        assert_eq!(from.is_some(), !page["after_point"].is_null(), "{page}");
        if p["round"].as_i64() > Some(1) {
            later += 1;
            chained_later += usize::from(from.is_some());
        }
    }
    eprintln!("measured: {chained_later} of {later} points of later rounds started from an earlier point");
    assert!(chained_later > 0, "no later point was chained");
    let kept: Vec<_> = std::fs::read_dir(dir.path().join("states"))
        .map(|d| {
            d.filter_map(Result::ok).map(|e| e.file_name()).filter(|n| n.to_string_lossy().ends_with(".end")).collect()
        })
        .unwrap_or_default();
    assert!(kept.is_empty(), "end states left after the goal stopped: {kept:?}");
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

/// The real server and two workers run Fig. 7's crossing (`non_uniform.alpha_c` to 0.05 over
/// alpha in [0, 0.5], lattice points of L = 32 at a fifth of a second each) until its planner
/// stops: `met`, or `no_candidate` with its bracket stated; never two points alike, every
/// round's points ended, and each point saying why it was chosen.
#[test]
fn a_crossing_goal_runs_to_its_stop_through_real_workers() {
    let dir = tempfile::tempdir().unwrap();
    let server = Server::start(dir.path(), 2, 5.0);
    let spec = json!({
        "name": "alpha_c to 0.05",
        "scene": "non_uniform_yielding",
        "base": { "preset": "draft", "L": 32, "gd": 0.1 },
        "axes": { "alpha": { "range": [0, 0.5] } },
        "goal": { "non_uniform.alpha_c": 0.05 },
        "budget": { "core_hours": 0.5 },
    });
    let (status, sweep) = server.post("/api/sweeps", &spec);
    assert_eq!((status, sweep["points"].as_i64()), (201, Some(3)), "the range's ends and middle: {sweep}");
    let (url, summary) = wait_stopped(&server, &sweep, 300);
    let goal = &summary["goal"];
    eprintln!("measured: alpha_c goal through workers {goal}, counts {}", summary["counts"]);
    let (value, error) = (goal["value"].as_f64().unwrap(), goal["error"].as_f64().unwrap());
    assert!(["met", "no_candidate"].contains(&goal["reason"].as_str().unwrap()), "{summary}");
    assert!((0.0..=0.5).contains(&value) && error > 0.0 && goal["rounds"].as_i64().unwrap() >= 2, "{goal}");
    assert_eq!(goal["met"], goal["reason"] == "met");
    let points = get(&format!("{url}/points"));
    let points = points.as_array().unwrap();
    let keys: HashSet<String> = points.iter().map(|p| p["spec"].to_string()).collect();
    assert_eq!(keys.len(), points.len(), "a point planned twice");
    assert!(points.iter().all(|p| ["done", "cancelled"].contains(&p["status"].as_str().unwrap())), "{points:?}");
    assert!(points.iter().all(|p| p["why"].as_str().is_some_and(|w| !w.is_empty())), "{points:?}");
    assert!(server.terminate().success());
}

/// The real server and two workers run the annealed overshoot's mean (`annealed.overshoot` to
/// ±0.05 at alpha 0 and 0.4, tiny lattice samples of a tenth of a second each) to `met`: every
/// alpha with its seeds all different, its mean within the goal as the sweep's own fits state
/// it, and every point saying why it was chosen.
#[test]
fn an_annealed_overshoot_goal_gives_each_alpha_its_seeds_until_met() {
    let dir = tempfile::tempdir().unwrap();
    let server = Server::start(dir.path(), 2, 5.0);
    let spec = json!({
        "name": "overshoot to 0.05",
        "scene": "annealed",
        "base": { "L": 16, "gd": 0.01, "prep_strain": 0.2, "anneal_time": 1, "anneal_diffusion": 0.2,
                  "load_strain": 0.3, "map_window": 0.05 },
        "axes": { "alpha": [0, 0.4] },
        "goal": { "annealed.overshoot": 0.05 },
        "budget": { "core_hours": 0.1 },
    });
    let (status, sweep) = server.post("/api/sweeps", &spec);
    assert_eq!((status, sweep["points"].as_i64()), (201, Some(8)), "four seeds at each alpha: {sweep}");
    let (url, summary) = wait_stopped(&server, &sweep, 300);
    let goal = &summary["goal"];
    eprintln!("measured: overshoot goal through workers {goal}, counts {}", summary["counts"]);
    assert_eq!(goal["reason"], "met", "{summary}");
    assert!(goal["error"].as_f64().unwrap() <= 0.05, "{goal}");
    let points = get(&format!("{url}/points"));
    let points = points.as_array().unwrap();
    for alpha in [0.0, 0.4] {
        let here: Vec<&Value> = points.iter().filter(|p| p["spec"]["alpha"].as_f64() == Some(alpha)).collect();
        let seeds: HashSet<i64> = here.iter().map(|p| p["spec"]["seed"].as_i64().unwrap()).collect();
        assert!(seeds.len() == here.len() && here.len() >= 8, "alpha {alpha}: seeds {seeds:?}");
    }
    assert!(points.iter().all(|p| p["why"].as_str().is_some_and(|w| !w.is_empty())), "{points:?}");
    let fits = get(&format!("{url}/fits"));
    let overshoot: Vec<&Value> = fits["fits"].as_array().unwrap().iter().filter(|f| f["name"] == "overshoot").collect();
    assert_eq!(overshoot.len(), 2, "{fits}");
    assert!(overshoot.iter().all(|f| f["error"].as_f64().unwrap() <= 0.05), "{overshoot:?}");
    assert!(server.terminate().success());
}

/// With one worker and round 1's last point running, the next round is planned ahead (the
/// worker would idle otherwise); a restart then plans nothing again, and the planner stops with
/// no point in the sweep twice. A local-friction slope goal (a few seconds a point): two of its
/// three initial values do not meet it, while four rates of a one-site flow curve can.
#[tokio::test]
async fn a_round_is_planned_ahead_of_the_last_point_and_not_again_after_a_restart() {
    let mut app = spawn_app().await;
    let (status, sweep) = app.post("/api/sweeps", &local_friction_goal()).await;
    assert_eq!(status, StatusCode::CREATED, "{sweep}");
    let id = sweep["id"].as_i64().unwrap();
    for _ in 0..2 {
        let (status, lease) = app.lease("w").await;
        assert_eq!(status, StatusCode::OK);
        assert_eq!(app.complete(&lease).await.0, StatusCode::OK);
        advance_all(&app.state).await.unwrap();
        assert_eq!(points_of(&app, id).await.len(), 3, "planned ahead while points of round 1 still wait");
    }
    let (status, last) = app.lease("w").await;
    let statuses: Vec<Value> = points_of(&app, id).await.iter().map(|p| p["status"].clone()).collect();
    assert_eq!(status, StatusCode::OK, "{statuses:?}");
    advance_all(&app.state).await.unwrap();
    let points = points_of(&app, id).await;
    assert!(points.len() > 3, "round 2 not planned while the last point of round 1 runs");
    assert!(points.iter().any(|p| p["round"] == 1 && p["status"] == "leased"), "{points:?}");
    assert!(points.iter().all(|p| p["round"] != 3), "two rounds ahead");
    let planned = points.len();
    advance_all(&app.state).await.unwrap();
    assert_eq!(points_of(&app, id).await.len(), planned, "a second pass planned again");
    drop(last);
    app.restart().await;
    advance_all(&app.state).await.unwrap();
    assert_eq!(points_of(&app, id).await.len(), planned, "a restart planned again");
    let summary = loop {
        app.run_all().await;
        advance_all(&app.state).await.unwrap();
        let (_, summary) = app.get(&format!("/api/sweeps/{id}")).await;
        if !summary["goal"]["reason"].is_null() {
            break summary;
        }
    };
    let goal = &summary["goal"];
    eprintln!("measured: planned ahead, then {goal}");
    let points = points_of(&app, id).await;
    let keys: HashSet<String> = points.iter().map(|p| p["spec"].to_string()).collect();
    assert_eq!(keys.len(), points.len(), "a point planned twice");
    assert!(points.iter().any(|p| p["why"].as_str().is_some_and(|w| w.contains("p = "))), "{points:?}");
    // The goal's slope is the one /fits serves, within its error.
    if goal["reason"] == "met" {
        let (_, fits) = app.get(&format!("/api/sweeps/{id}/fits")).await;
        let fit = fits["fits"].as_array().unwrap().iter().find(|f| f["name"] == "sin_phi").cloned().unwrap();
        let (value, error) = (goal["value"].as_f64().unwrap(), goal["error"].as_f64().unwrap());
        assert!((fit["value"].as_f64().unwrap() - value).abs() < 2.0 * error, "{fit} against {goal}");
    }
}
