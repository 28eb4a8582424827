//! Chains (`"continue_along"`): the points along an axis run one after another, each from the
//! end state of the one before, handed on through the server; a broken chain fails the rest.

use axum::http::StatusCode;
use serde_json::{json, Value};
use yieldsweep_core::observe::Observer;
use yieldsweep_core::outcome::Outcome;
use yieldsweep_core::spec::PointSpec;

use crate::harness::{spawn_app, TestApp};

fn chain_sweep() -> Value {
    json!({
        "scene": "flow_curve",
        "base": { "L": 16, "alpha": 0.2, "replicas": 1, "min_strain": 0.4, "max_strain": 0.8, "series_points": 0 },
        "axes": { "gd": [0.1, 0.3] },
        "seeds": [1, 2],
        "continue_along": "gd",
    })
}

/// Keeps the end state a run hands on.
#[derive(Default)]
struct EndState(Option<Vec<u8>>);

impl Observer for EndState {
    fn wants_end_state(&self) -> bool {
        true
    }
    fn end_state(&mut self, bytes: Vec<u8>) {
        self.0 = Some(bytes);
    }
}

/// Runs a leased point as a worker does: from the start state the lease names, handing on the
/// end state when asked (unless `hand_on` is false); returns the result's reply and the outcome.
async fn run_lease(app: &TestApp, lease: &Value, hand_on: bool) -> (StatusCode, Value, Outcome, Option<Vec<u8>>) {
    let id = lease["point_id"].as_i64().unwrap();
    let lease_id = lease["lease_id"].as_str().unwrap();
    let worker = format!("Bearer {}", app.token_for("/api/worker/"));
    let start = match lease["start_state"]["url"].as_str() {
        Some(url) => {
            let reply = app.request("GET", &format!("{url}?lease_id={lease_id}"), None, Some(&worker)).await;
            assert_eq!(reply.status, StatusCode::OK, "{}", String::from_utf8_lossy(&reply.body));
            Some(reply.body)
        }
        None => None,
    };
    let spec: PointSpec = serde_json::from_value(lease["spec"].clone()).unwrap();
    let mut end = EndState::default();
    let outcome = yieldsweep_core::run::run_point_continuing(
        &spec,
        &mut end,
        yieldsweep_core::lattice::Parallelism::Serial,
        None,
        start.as_deref(),
    )
    .unwrap();
    if hand_on && lease["hand_on"] == true {
        let put = format!("/api/worker/points/{id}/end-state?lease_id={lease_id}");
        let reply = app.request("PUT", &put, end.0.as_deref(), Some(&worker)).await;
        assert_eq!(reply.status, StatusCode::OK);
    }
    let uri = format!("/api/worker/points/{id}/result");
    let (status, body) = app.post(&uri, &json!({ "lease_id": lease_id, "outcome": outcome })).await;
    (status, body, outcome, start)
}

#[tokio::test]
async fn a_chain_runs_down_its_axis_from_each_end_state() {
    let app = spawn_app().await;
    let (status, sweep) = app.post("/api/sweeps", &chain_sweep()).await;
    assert_eq!((status, sweep["points"].as_i64()), (StatusCode::CREATED, Some(4)), "{sweep}");
    // The heads of both chains first (the fastest rate), their successors wait.
    let (_, a) = app.lease("a").await;
    let (_, b) = app.lease("b").await;
    for head in [&a, &b] {
        assert_eq!((head["spec"]["gd"].as_f64(), head["hand_on"].as_bool()), (Some(0.3), Some(true)), "{head}");
        assert!(head["start_state"].is_null() && head["spec"].get("start_from").is_none());
    }
    assert_eq!(app.lease("c").await.0, StatusCode::NO_CONTENT, "the rest wait for their heads");

    let (status, body, first, _) = run_lease(&app, &a, true).await;
    assert_eq!((status, body["status"].as_str()), (StatusCode::OK, Some("done")), "{body}");
    let a_id = a["point_id"].as_i64().unwrap();
    let end_file = app.dir.path().join("states").join(format!("{a_id}.end"));
    let handed = std::fs::read(&end_file).unwrap();
    let (_, next) = app.lease("c").await;
    assert_eq!(next["start_state"]["after_point"].as_i64(), Some(a_id), "{next}");
    assert_eq!(next["spec"]["gd"].as_f64(), Some(0.1));
    assert_eq!(next["spec"]["seed"], a["spec"]["seed"]);
    assert_eq!(next["hand_on"], false, "the chain ends here");
    let identity = yieldsweep_core::snapshot::identity_of(&first.spec.normalized().unwrap());
    assert_eq!(next["spec"]["start_from"].as_str(), Some(identity.as_str()));
    let (status, _, chained, start) = run_lease(&app, &next, true).await;
    assert_eq!(status, StatusCode::OK);
    assert!(start == Some(handed), "the successor starts from the end state handed on");
    assert!(!end_file.exists(), "no successor waits: the end state is gone");
    let (_, point) = app.get(&format!("/api/points/{}", next["point_id"])).await;
    assert_eq!((point["after_point"].as_i64(), point["result"]["convergence"].is_object()), (Some(a_id), true));
    let (_, head) = app.get(&format!("/api/points/{a_id}")).await;
    assert_eq!(head["next_points"], json!([next["point_id"]]));
    assert_eq!(chained.spec.start_from.as_deref(), Some(identity.as_str()));

    // A head that hands on nothing runs again (an attempt) until it does.
    let (status, body, _, _) = run_lease(&app, &b, false).await;
    assert_eq!((status, body["status"].as_str()), (StatusCode::OK, Some("queued")), "{body}");
    let (_, again) = app.lease("b").await;
    assert_eq!((again["point_id"].clone(), again["attempt"].as_i64()), (b["point_id"].clone(), Some(2)));
    // It fails for good: the rest of its chain fails with it.
    let uri = format!("/api/worker/points/{}/failure", b["point_id"]);
    let (_, body) = app.post(&uri, &json!({ "lease_id": again["lease_id"], "reason": "broken" })).await;
    assert_eq!(body["status"], "failed");
    let (_, points) = app.get(&format!("/api/sweeps/{}/points", sweep["id"])).await;
    let rows = points.as_array().or_else(|| points["points"].as_array()).unwrap().clone();
    let failed: Vec<&Value> = rows.iter().filter(|p| p["status"] == "failed").collect();
    assert_eq!(failed.len(), 2, "{points}");
    let (_, summary) = app.get(&format!("/api/sweeps/{}", sweep["id"])).await;
    assert_eq!(summary["status"], "done", "{summary}");

    // Submitted again, the failed chain queues again; the finished one is reused whole.
    let (_, again) = app.post("/api/sweeps", &chain_sweep()).await;
    assert_eq!((again["reused"].as_i64(), again["requeued"].as_i64()), (Some(2), Some(2)), "{again}");
}

#[tokio::test]
async fn a_chain_reuses_a_done_head_by_running_it_again_for_its_end_state() {
    let app = spawn_app().await;
    // The head alone, as an ordinary point: done, with no end state kept.
    let mut head = chain_sweep();
    head["axes"] = json!({ "gd": [0.3] });
    head["seeds"] = json!([1]);
    head.as_object_mut().unwrap().remove("continue_along");
    app.post("/api/sweeps", &head).await;
    let (_, lease) = app.lease("a").await;
    assert_eq!(lease["hand_on"], false);
    assert_eq!(run_lease(&app, &lease, true).await.0, StatusCode::OK);
    let mut chain = chain_sweep();
    chain["seeds"] = json!([1]);
    let (_, sweep) = app.post("/api/sweeps", &chain).await;
    assert_eq!(
        (sweep["reused"].as_i64(), sweep["requeued"].as_i64(), sweep["new"].as_i64()),
        (Some(0), Some(1), Some(1))
    );
    let (_, rerun) = app.lease("a").await;
    assert_eq!((rerun["point_id"].clone(), rerun["hand_on"].as_bool()), (lease["point_id"].clone(), Some(true)));
}

#[tokio::test]
async fn chain_specs_are_checked() {
    let app = spawn_app().await;
    let before = app.fingerprint().await;
    let mut bad = chain_sweep();
    bad["continue_along"] = json!("alpha");
    let (status, body) = app.post("/api/sweeps", &bad).await;
    assert_eq!((status, body["field"].as_str()), (StatusCode::UNPROCESSABLE_ENTITY, Some("continue_along")), "{body}");
    assert!(body["allowed"].as_str().unwrap().contains("gd"), "{body}");
    let mut slip = chain_sweep();
    slip["scene"] = json!("slip_orientation");
    let (status, body) = app.post("/api/sweeps", &slip).await;
    assert_eq!((status, body["field"].as_str()), (StatusCode::UNPROCESSABLE_ENTITY, Some("continue_along")), "{body}");
    let mut named = chain_sweep();
    named["base"]["start_from"] = json!("point 0123456789abcdef");
    let (status, body) = app.post("/api/sweeps", &named).await;
    assert_eq!((status, body["field"].as_str()), (StatusCode::UNPROCESSABLE_ENTITY, Some("base.start_from")), "{body}");
    assert_eq!(app.fingerprint().await, before, "a refused sweep writes nothing");
}

/// A chain cancelled after its head handed on its end state: no successor waits any more, so
/// the end state goes with the cancel, not with the database.
#[tokio::test]
async fn a_cancelled_chain_lets_its_end_states_go() {
    let app = spawn_app().await;
    let (_, sweep) = app.post("/api/sweeps", &chain_sweep()).await;
    let (_, head) = app.lease("a").await;
    assert_eq!(run_lease(&app, &head, true).await.0, StatusCode::OK);
    let end_file = app.dir.path().join("states").join(format!("{}.end", head["point_id"]));
    assert!(end_file.exists(), "kept for the successor that waits");
    let (status, summary) = app.post(&format!("/api/sweeps/{}/cancel", sweep["id"]), &json!({})).await;
    assert_eq!(status, StatusCode::OK, "{summary}");
    assert!(!end_file.exists(), "no successor waits: the end state is gone");
    let (_, point) = app.get(&format!("/api/points/{}", head["point_id"])).await;
    assert_eq!(point["status"], "done", "the head keeps its result");
}
