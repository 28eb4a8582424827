//! The worker protocol in-process: leases, refusals, expiry, attempts, release.

use std::time::Duration;

use axum::http::StatusCode;
use serde_json::{json, Value};

use crate::harness::{spawn_app, spawn_app_with, tiny_sweep};

#[tokio::test]
async fn reports_under_a_foreign_or_expired_lease_are_refused_and_change_nothing() {
    let app = spawn_app_with(|c| c.lease_seconds = 0.3).await;
    app.post("/api/sweeps", &tiny_sweep(&[0.1], 1)).await;
    let (status, first) = app.lease("a").await;
    assert_eq!(status, StatusCode::OK);
    let id = first["point_id"].as_i64().unwrap();
    let beat = |lease: &str| json!({ "lease_id": lease, "progress": 0.5 });
    let hb = format!("/api/worker/points/{id}/heartbeat");
    assert_eq!(app.post(&hb, &beat("not-mine")).await.0, StatusCode::CONFLICT);
    assert_eq!(app.post(&hb, &beat(first["lease_id"].as_str().unwrap())).await.0, StatusCode::OK);
    tokio::time::sleep(Duration::from_millis(400)).await;
    // Expired but not yet swept: 410, and the point is untouched.
    let (status, body) = app.post(&hb, &beat(first["lease_id"].as_str().unwrap())).await;
    assert_eq!(status, StatusCode::GONE, "{body}");
    assert_eq!(app.get(&format!("/api/points/{id}")).await.1["status"], "leased");
    // The next lease request sweeps the expired lease: same point, for worker b, and still its
    // first attempt (a point's first expiry spends none: one dead worker says nothing of it).
    let (_, second) = app.lease("b").await;
    assert_eq!((second["point_id"].as_i64(), second["attempt"].as_i64()), (Some(id), Some(1)));
    assert_eq!(app.complete(&first).await.0, StatusCode::CONFLICT, "a's late result is refused");
    let (_, point) = app.get(&format!("/api/points/{id}")).await;
    assert_eq!((point["status"].as_str(), point["worker"].as_str()), (Some("leased"), Some("b")));
    assert_eq!(app.complete(&second).await.0, StatusCode::OK);
    let (_, point) = app.get(&format!("/api/points/{id}")).await;
    assert_eq!((point["status"].as_str(), point["attempts"].as_i64()), (Some("done"), Some(0)));
    assert_eq!(app.complete(&second).await.0, StatusCode::CONFLICT, "a second result is refused");
}

/// How each lease of point `id` ended: `(ending, spent)`, oldest first.
async fn endings(app: &crate::harness::TestApp, id: i64) -> Vec<(String, bool)> {
    let (_, point) = app.get(&format!("/api/points/{id}")).await;
    let leases = point["leases"].as_array().unwrap_or_else(|| panic!("no leases in {point}"));
    leases.iter().map(|l| (l["ending"].as_str().unwrap().to_string(), l["spent"] == true)).collect()
}

/// A poison point: it kills every worker that takes it, at the same place (here before any
/// heartbeat). The first death is free, each one after spends an attempt: failed for good after
/// `max_attempts` more, with the reason.
#[tokio::test]
async fn a_point_that_kills_every_worker_fails_for_good_after_max_attempts() {
    let app = spawn_app_with(|c| {
        c.lease_seconds = 0.1;
        c.max_attempts = 2;
    })
    .await;
    app.post("/api/sweeps", &tiny_sweep(&[0.1], 1)).await;
    for _ in 0..3 {
        assert_eq!(app.lease("dies").await.0, StatusCode::OK);
        tokio::time::sleep(Duration::from_millis(150)).await;
    }
    assert_eq!(app.lease("late").await.0, StatusCode::NO_CONTENT);
    let (_, point) = app.get("/api/points/1").await;
    assert_eq!((point["status"].as_str(), point["attempts"].as_i64()), (Some("failed"), Some(2)));
    assert!(point["last_error"].as_str().unwrap().contains("lease expired"), "{point}");
    let expired = |spent| ("expired".to_string(), spent);
    assert_eq!(endings(&app, 1).await, [expired(false), expired(true), expired(true)]);
}

/// The same, dying at the same progress after heartbeats: as far as the last death is no
/// progress.
#[tokio::test]
async fn a_point_that_kills_its_workers_at_the_same_progress_fails_after_its_attempts() {
    let app = spawn_app_with(|c| {
        c.lease_seconds = 0.2;
        c.max_attempts = 2;
    })
    .await;
    app.post("/api/sweeps", &tiny_sweep(&[0.1], 1)).await;
    for _ in 0..3 {
        let (_, lease) = app.lease("dies").await;
        let beat = json!({ "lease_id": lease["lease_id"], "progress": 0.4 });
        assert_eq!(app.post("/api/worker/points/1/heartbeat", &beat).await.0, StatusCode::OK);
        tokio::time::sleep(Duration::from_millis(250)).await;
    }
    assert_eq!(app.lease("late").await.0, StatusCode::NO_CONTENT);
    let (_, point) = app.get("/api/points/1").await;
    assert_eq!((point["status"].as_str(), point["attempts"].as_i64()), (Some("failed"), Some(2)));
}

/// Workers killed under a good point, each further along than the last: no attempt spent, however
/// many (here twice `max_attempts`), and the point is done.
#[tokio::test]
async fn workers_killed_ever_further_along_spend_no_attempt() {
    let app = spawn_app_with(|c| {
        c.lease_seconds = 0.2;
        c.max_attempts = 2;
    })
    .await;
    app.post("/api/sweeps", &tiny_sweep(&[0.1], 1)).await;
    for k in 1..=4 {
        let (_, lease) = app.lease("killed").await;
        assert_eq!(lease["attempt"].as_i64(), Some(1), "{lease}");
        let beat = json!({ "lease_id": lease["lease_id"], "progress": 0.2 * f64::from(k) });
        assert_eq!(app.post("/api/worker/points/1/heartbeat", &beat).await.0, StatusCode::OK);
        tokio::time::sleep(Duration::from_millis(250)).await;
    }
    let (_, lease) = app.lease("survives").await;
    assert_eq!(app.complete(&lease).await.0, StatusCode::OK);
    let (_, point) = app.get("/api/points/1").await;
    assert_eq!((point["status"].as_str(), point["attempts"].as_i64()), (Some("done"), Some(0)));
    let mut expected = vec![("expired".to_string(), false); 4];
    expected.push(("finished".to_string(), false));
    assert_eq!(endings(&app, 1).await, expected);
}

/// A lease whose worker never reported to the restarted server was lost to the restart: its
/// expiry spends no attempt, even with a single attempt allowed.
#[tokio::test]
async fn a_lease_lost_to_a_server_restart_spends_no_attempt() {
    let mut app = spawn_app_with(|c| {
        c.lease_seconds = 0.2;
        c.max_attempts = 1;
    })
    .await;
    app.post("/api/sweeps", &tiny_sweep(&[0.1], 1)).await;
    for _ in 0..2 {
        let (_, lease) = app.lease("local").await;
        assert_eq!(lease["point_id"].as_i64(), Some(1), "{lease}");
        let beat = json!({ "lease_id": lease["lease_id"], "progress": 0.5 });
        assert_eq!(app.post("/api/worker/points/1/heartbeat", &beat).await.0, StatusCode::OK);
        // The server dies with its local workers, and comes back on the same data directory, a
        // few ms later: times are ms, and a restart in the heartbeat's own ms reads as heard by
        // the new server (it failed so in 2 of 3 runs of the whole suite on a loaded machine).
        tokio::time::sleep(Duration::from_millis(5)).await;
        app.restart().await;
        tokio::time::sleep(Duration::from_millis(250)).await;
    }
    let (_, lease) = app.lease("after").await;
    assert_eq!(lease["attempt"].as_i64(), Some(1), "{lease}");
    let (_, point) = app.get("/api/points/1").await;
    assert!(point["last_error"].as_str().unwrap().contains("the server restarted"), "{point}");
    let restarted = ("restarted".to_string(), false);
    assert_eq!(endings(&app, 1).await, [restarted.clone(), restarted]);
}

#[tokio::test]
async fn release_requeues_without_counting_an_attempt_and_failures_are_recorded() {
    let app = spawn_app_with(|c| c.max_attempts = 3).await;
    app.post("/api/sweeps", &tiny_sweep(&[0.1, 0.2], 1)).await;
    let (_, lease) = app.lease("a").await;
    let id = lease["point_id"].as_i64().unwrap();
    let release = format!("/api/worker/points/{id}/release");
    assert_eq!(app.post(&release, &json!({ "lease_id": lease["lease_id"] })).await.0, StatusCode::OK);
    let (_, point) = app.get(&format!("/api/points/{id}")).await;
    assert_eq!((point["status"].as_str(), point["attempts"].as_i64()), (Some("queued"), Some(0)));
    let (_, again) = app.lease("a").await;
    assert_eq!(again["point_id"].as_i64(), Some(id));
    let failure = format!("/api/worker/points/{id}/failure");
    let (status, reply) =
        app.post(&failure, &json!({ "lease_id": again["lease_id"], "reason": "solver blew up" })).await;
    assert_eq!((status, reply["status"].as_str()), (StatusCode::OK, Some("failed")));
    let (_, point) = app.get(&format!("/api/points/{id}")).await;
    assert_eq!(point["last_error"], "solver blew up");
    let (_, summary) = app.get("/api/sweeps/1").await;
    assert_eq!((summary["counts"]["failed"].as_i64(), summary["counts"]["queued"].as_i64()), (Some(1), Some(1)));
}

#[tokio::test]
async fn heartbeats_store_progress_and_live_series() {
    let app = spawn_app_with(|_| {}).await;
    app.post("/api/sweeps", &tiny_sweep(&[0.1], 1)).await;
    let (_, lease) = app.lease("a").await;
    let row =
        json!({ "t": 1.0, "strain": 0.1, "stress": 0.2, "e1": 0.0, "e3": 0.0, "energy": 0.3, "plastic_events": 2 });
    let body = json!({ "lease_id": lease["lease_id"], "progress": 0.25, "phase": "transient", "series": [row, row] });
    assert_eq!(app.post("/api/worker/points/1/heartbeat", &body).await.0, StatusCode::OK);
    let (_, point) = app.get("/api/points/1").await;
    assert_eq!((point["progress"].as_f64(), point["phase"].as_str()), (Some(0.25), Some("transient")));
    let (_, csv) = app.send_raw("GET", "/api/points/1/series.csv", None).await;
    assert_eq!(String::from_utf8(csv).unwrap().lines().count(), 3);
    let (_, summary) = app.get("/api/sweeps/1").await;
    assert_eq!(summary["counts"]["progress"], 0.25);
}

/// `max_points`: a batching worker takes several one-site points, each under its own lease, but
/// only its share of the queue among the workers asking; bad values are refused by name.
#[tokio::test]
async fn a_batch_lease_takes_a_fair_share_of_one_site_points_each_with_its_own_lease() {
    let app = spawn_app().await;
    app.post("/api/sweeps", &tiny_sweep(&[0.0, 0.1, 0.2, 0.3, 0.4, 0.5], 1)).await;
    let version = yieldsweep_core::SOLVER_VERSION;
    let ask = |worker: &str, n: u32| json!({ "worker": worker, "solver_version": version, "max_points": n });
    let (status, a) = app.post("/api/worker/lease", &ask("a", 4)).await;
    assert_eq!(status, StatusCode::OK, "{a}");
    let a = a["leases"].as_array().unwrap().clone();
    assert_eq!(a.len(), 4, "alone, a worker takes up to max_points");
    let ids: std::collections::HashSet<_> = a.iter().map(|l| l["lease_id"].as_str().unwrap().to_string()).collect();
    assert_eq!(ids.len(), 4, "one lease id per point");
    // Two workers now ask: b's share of the six waiting and running is three, and two are left.
    // (Half of what a left, one, once had b idle while a ran its four and the rest.)
    let (_, b) = app.post("/api/worker/lease", &ask("b", 16)).await;
    assert_eq!(b["leases"].as_array().unwrap().len(), 2, "{b}");
    for lease in &a {
        assert_eq!(app.complete(lease).await.0, StatusCode::OK);
    }
    let only_lattice = json!({ "worker": "b", "solver_version": version, "max_points": 2, "model": "lattice" });
    assert_eq!(app.post("/api/worker/lease", &only_lattice).await.0, StatusCode::NO_CONTENT);
    for (body, field) in [
        (json!({ "worker": "c", "solver_version": version, "max_points": 0 }), "max_points"),
        (json!({ "worker": "c", "solver_version": version, "max_points": 2000 }), "max_points"),
        (json!({ "worker": "c", "solver_version": version, "model": "both" }), "model"),
    ] {
        let (status, reply) = app.post("/api/worker/lease", &body).await;
        assert_eq!((status, reply["field"].as_str()), (StatusCode::UNPROCESSABLE_ENTITY, Some(field)), "{reply}");
    }
    let (status, rest) = app.post("/api/worker/lease", &ask("a", 16)).await;
    assert_eq!(status, StatusCode::NO_CONTENT, "b has the rest: {rest}");
}

/// A sweep that asks to keep its points' final states: the lease says so, the worker's archive
/// is kept and served at `/api/points/{id}/state.npz` and named on the point's page; without the
/// ask, or before the upload, the download says why there is none; a bad ask, an upload that is
/// no archive and one under another lease are refused.
#[tokio::test]
async fn final_states_are_kept_on_request_and_served() {
    use yieldsweep_core::npy::{archive, Array};
    let app = spawn_app().await;
    let lattice = |seed: u64, keep: Value| {
        let base = json!({ "model": "lattice", "L": 16, "transient_strain": 0.2, "window_strain": 0.2, "replicas": 1 });
        let mut sweep = json!({ "base": base, "seeds": [seed] });
        if !keep.is_null() {
            sweep["keep_state"] = keep;
        }
        sweep
    };
    let (status, body) = app.post("/api/sweeps", &lattice(1, json!("yes"))).await;
    assert_eq!((status, body["field"].as_str()), (StatusCode::UNPROCESSABLE_ENTITY, Some("keep_state")), "{body}");
    assert_eq!(app.post("/api/sweeps", &lattice(1, json!(true))).await.0, StatusCode::CREATED);
    let (_, lease) = app.lease("a").await;
    assert_eq!(lease["keep_state"], true, "{lease}");
    let id = lease["point_id"].as_i64().unwrap();
    let state = format!("/api/points/{id}/state.npz");
    let (status, body) = app.get(&state).await;
    assert_eq!(status, StatusCode::NOT_FOUND);
    assert!(body["error"].as_str().unwrap().contains("it is leased"), "{body}");

    let worker = format!("Bearer {}", app.token_for("/api/worker/"));
    let put = |lease_id: &str| format!("/api/worker/points/{id}/state?lease_id={lease_id}");
    let npz = archive(&[Array { name: "e1".into(), shape: vec![2], values: vec![1.0, 2.0] }]);
    let own = lease["lease_id"].as_str().unwrap();
    assert_eq!(app.request("PUT", &put("not-mine"), Some(&npz), Some(&worker)).await.status, StatusCode::CONFLICT);
    let not_zip = app.request("PUT", &put(own), Some(b"not an archive"), Some(&worker)).await;
    assert_eq!((not_zip.status, not_zip.json()["field"].as_str()), (StatusCode::UNPROCESSABLE_ENTITY, Some("state")));
    assert_eq!(app.request("PUT", &put(own), Some(&npz), Some(&worker)).await.status, StatusCode::OK);
    assert_eq!(app.complete(&lease).await.0, StatusCode::OK);
    let api = format!("Bearer {}", app.token_for("/api/points/"));
    let reply = app.request("GET", &state, None, Some(&api)).await;
    assert_eq!(reply.status, StatusCode::OK);
    assert_eq!(reply.body, npz, "the archive as the worker sent it");
    let disposition = reply.headers["content-disposition"].to_str().unwrap();
    assert!(disposition.contains(&format!("point-{id}-state.npz")), "{disposition}");
    let (_, point) = app.get(&format!("/api/points/{id}")).await;
    assert_eq!(
        (point["state"]["url"].as_str(), point["state"]["bytes"].as_u64()),
        (Some(state.as_str()), Some(npz.len() as u64))
    );

    // Not asked for: the lease does not ask, and the download says how to ask.
    assert_eq!(app.post("/api/sweeps", &lattice(2, Value::Null)).await.0, StatusCode::CREATED);
    let (_, lease) = app.lease("a").await;
    assert_eq!(lease["keep_state"], false);
    assert_eq!(app.complete(&lease).await.0, StatusCode::OK);
    let (status, body) = app.get(&format!("/api/points/{}/state.npz", lease["point_id"])).await;
    assert_eq!(status, StatusCode::NOT_FOUND);
    assert!(body["error"].as_str().unwrap().contains("\"keep_state\": true"), "{body}");
    assert!(point["state"].is_object() && app.get("/api/points/99/state.npz").await.0 == StatusCode::NOT_FOUND);
}
