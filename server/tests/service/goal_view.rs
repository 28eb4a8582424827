//! What a goal sweep shows as it runs (docs/ADAPTIVE.md, "Seen"): `GET /api/sweeps/{id}/goal`'s
//! history of each group's error against core-hours and its rounds, and the dry run's expected
//! cost range.

use axum::http::StatusCode;
use serde_json::{json, Value};
use yieldsweep_server::science::goals::advance_all;

use crate::goals::one_site_goal;
use crate::harness::{spawn_app, tiny_sweep};

/// Each round landed and refitted: per group a history whose core-hours never go back and
/// whose errors are finite and positive, its last row the standing the sweep shows, the rounds
/// beginning in order where their rows begin, and a panel with each group's error and goal.
#[tokio::test]
async fn the_goal_history_follows_each_group_to_its_stop() {
    let app = spawn_app().await;
    let (status, sweep) = app.post("/api/sweeps", &one_site_goal(&[0.0, 0.5], "0.3%")).await;
    assert_eq!(status, StatusCode::CREATED, "{sweep}");
    let id = sweep["id"].as_i64().unwrap();
    let url = format!("/api/sweeps/{id}/goal");
    let (status, view) = app.get(&url).await;
    assert_eq!(status, StatusCode::OK, "{view}");
    assert_eq!((view["history"].as_array().unwrap().len(), &view["panel"]), (0, &Value::Null), "nothing landed yet");
    for _ in 0..12 {
        app.run_all().await;
        advance_all(&app.state).await.unwrap();
        if !app.get(&format!("/api/sweeps/{id}")).await.1["goal"]["reason"].is_null() {
            break;
        }
    }
    let (_, summary) = app.get(&format!("/api/sweeps/{id}")).await;
    let (status, view) = app.get(&url).await;
    assert_eq!(status, StatusCode::OK, "{view}");
    let goal = &summary["goal"];
    assert_eq!(goal["reason"], "met", "{summary}");
    assert_eq!(view["standing"], *goal);
    let groups = view["groups"].as_array().unwrap();
    assert_eq!(groups.iter().map(|g| g["label"].as_str().unwrap()).collect::<Vec<_>>(), ["α = 0", "α = 0.5"]);
    let history = view["history"].as_array().unwrap();
    let mut last_errors = Vec::new();
    for g in 0..2 {
        let rows: Vec<&Value> = history.iter().filter(|h| h["group"] == g).collect();
        let hours: Vec<f64> = rows.iter().map(|h| h["core_hours"].as_f64().unwrap()).collect();
        assert!(hours.windows(2).all(|w| w[0] <= w[1]), "core-hours went back: {hours:?}");
        // All done, priced at the rates the standing was: the last row is what the goal spent.
        let spent = goal["core_hours"].as_f64().unwrap();
        assert!((hours[hours.len() - 1] - spent).abs() <= 1e-9 * spent, "{hours:?} against {spent}");
        let rounds: Vec<i64> = rows.iter().map(|h| h["round"].as_i64().unwrap()).collect();
        assert!(rounds.windows(2).all(|w| w[0] <= w[1]), "{rounds:?}");
        let fitted: Vec<&&Value> = rows.iter().filter(|h| !h["error"].is_null()).collect();
        assert!(fitted.len() >= 2, "group {g}: {rows:?}");
        assert!(fitted.iter().all(|h| h["error"].as_f64().is_some_and(|e| e.is_finite() && e > 0.0)));
        let first = fitted[0]["error"].as_f64().unwrap();
        let last = fitted.last().unwrap();
        eprintln!(
            "measured: group {g}: first fit's error {first:.3e}, last {} of bound {}",
            last["error"], last["bound"]
        );
        assert!(last["error"].as_f64().unwrap() <= last["bound"].as_f64().unwrap(), "group {g} met: {last}");
        last_errors.push(last["error"].as_f64().unwrap());
    }
    // The standing is the group farthest from its goal.
    assert!(last_errors.iter().any(|e| Some(*e) == goal["error"].as_f64()), "{last_errors:?} {goal}");
    let rounds = view["rounds"].as_array().unwrap();
    assert_eq!(rounds.len() as i64, goal["rounds"].as_i64().unwrap());
    let initial = rounds[0]["predicted_core_hours"].as_f64().unwrap();
    eprintln!(
        "measured: {} core-hours spent, {:.2} times the initial design's estimate",
        goal["core_hours"],
        goal["core_hours"].as_f64().unwrap() / initial
    );
    let starts: Vec<f64> = rounds.iter().map(|r| r["core_hours"].as_f64().unwrap()).collect();
    assert_eq!(starts[0], 0.0, "round 1 begins before anything is spent");
    assert!(starts.windows(2).all(|w| w[0] < w[1]), "{starts:?}");
    assert!(rounds.iter().all(|r| r["state"] == "landed"));
    let layers = view["panel"]["layers"].as_array().unwrap();
    let labels: Vec<&str> = layers.iter().map(|l| l["label"].as_str().unwrap()).collect();
    assert_eq!(labels, ["α = 0: error", "α = 0: goal", "α = 0.5: error", "α = 0.5: goal"]);
    assert_eq!(layers.iter().map(|l| l["dashed"] == true).collect::<Vec<_>>(), [false, true, false, true]);
    assert!(view["panel"]["y"]["log"] == true && view["panel"]["y"]["ticks"].as_array().unwrap().len() >= 2);
    // The history leaves with its sweep.
    assert_eq!(app.send("DELETE", &format!("/api/sweeps/{id}"), None).await.0, StatusCode::OK);
    let (n,): (i64,) = sqlx::query_as("SELECT COUNT(*) FROM goal_history").fetch_one(&app.state.db.read).await.unwrap();
    assert_eq!(n, 0);
}

#[tokio::test]
async fn a_sweep_without_a_goal_has_no_goal_view() {
    let app = spawn_app().await;
    let (_, sweep) = app.post("/api/sweeps", &tiny_sweep(&[0.0], 1)).await;
    let (status, body) = app.get(&format!("/api/sweeps/{}/goal", sweep["id"])).await;
    assert_eq!(status, StatusCode::NOT_FOUND, "{body}");
    assert!(body["error"].as_str().unwrap().contains("has no goal"), "{body}");
    assert_eq!(app.get("/api/sweeps/99/goal").await.0, StatusCode::NOT_FOUND);
}

/// The dry run's cost range: ordered, from the initial design's estimate, within the budget,
/// saying how it was made; a small budget caps it.
#[tokio::test]
async fn a_dry_run_gives_the_goals_cost_range_capped_at_the_budget() {
    let app = spawn_app().await;
    let before = app.row_counts().await;
    let (status, body) = app.post("/api/sweeps?dry_run=true", &one_site_goal(&[0.0, 0.5], "0.3%")).await;
    assert_eq!(status, StatusCode::OK, "{body}");
    let range = &body["goal"]["cost_range"];
    eprintln!("measured: one-site 0.3 % cost range {range}");
    let [low, likely, high] = ["low", "likely", "high"].map(|k| range[format!("{k}_core_hours")].as_f64().unwrap());
    assert_eq!(low, body["goal"]["initial_design_core_hours"].as_f64().unwrap());
    assert!(0.0 < low && low <= likely && likely <= high && high <= 0.5, "{range}");
    assert!(range["how"].as_str().unwrap().contains("capped at the budget"), "{range}");
    assert_eq!(app.row_counts().await, before, "a dry run writes nothing");
    // A budget the initial design fits in but the rounds after it do not: the range stops there.
    let mut tight = one_site_goal(&[0.0, 0.5], "0.05%");
    tight["budget"] = json!({ "core_hours": low * 1.5 });
    let (status, body) = app.post("/api/sweeps?dry_run=true", &tight).await;
    assert_eq!(status, StatusCode::OK, "{body}");
    let range = &body["goal"]["cost_range"];
    assert!(range["high_core_hours"].as_f64().unwrap() <= low * 1.5, "{range}");
}
