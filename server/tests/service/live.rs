//! What a running point shows while it runs: its live series rows and its progress survive a
//! lease that ends and one that resumes from a snapshot; the progress never goes back; a
//! running sweep's time left is measured from its points' heartbeats.

use std::time::Duration;

use axum::http::StatusCode;
use serde_json::{json, Value};
use yieldsweep_core::observe::{Checkpoint, Observer};
use yieldsweep_core::spec::PointSpec;

use crate::harness::{spawn_app, TestApp};

/// A lattice point long enough to be checkpointed.
fn lattice_sweep() -> Value {
    json!({ "base": { "model": "lattice", "L": 8, "window_strain": 0.4, "transient_strain": 0.1 } })
}

/// Keeps the first snapshot a run takes.
#[derive(Default)]
struct FirstCheckpoint(Option<Checkpoint>);

impl Observer for FirstCheckpoint {
    fn checkpoint_due(&mut self) -> bool {
        self.0.is_none()
    }
    fn checkpoint(&mut self, c: &Checkpoint) {
        self.0.get_or_insert_with(|| c.clone());
    }
}

/// A series row at strain `x`.
fn row(x: f64) -> Value {
    json!({ "t": x, "strain": x, "stress": 1.0, "e1": 0.0, "e3": 0.0, "energy": -1.0, "plastic_events": 0 })
}

async fn beat(app: &TestApp, lease: &Value, progress: f64, rows: &[f64]) -> StatusCode {
    let uri = format!("/api/worker/points/{}/heartbeat", lease["point_id"]);
    let series: Vec<Value> = rows.iter().map(|&x| row(x)).collect();
    app.post(&uri, &json!({ "lease_id": lease["lease_id"], "progress": progress, "series": series })).await.0
}

/// The strains of the point's live series rows, as `series.csv` gives them.
async fn live_strains(app: &TestApp, id: i64) -> Vec<f64> {
    let (status, body) = app.send_raw("GET", &format!("/api/points/{id}/series.csv"), None).await;
    assert_eq!(status, StatusCode::OK);
    let text = String::from_utf8(body).unwrap();
    let mut lines = text.lines();
    let strain = lines.next().unwrap().split(',').position(|c| c == "strain").expect("a strain column");
    lines.map(|l| l.split(',').nth(strain).unwrap().parse().unwrap()).collect()
}

async fn progress(app: &TestApp, id: i64) -> f64 {
    app.get(&format!("/api/points/{id}")).await.1["progress"].as_f64().unwrap()
}

/// The point page showed 3-4 series rows at 47 % and "No series rows yet" at 67 %: a
/// release (or an expiry) deleted the live rows, and the lease that resumed from the snapshot
/// sent only those after it. Its progress also went back (0.712 -> 0.711) to the snapshot's.
#[tokio::test]
async fn a_resumed_point_keeps_the_rows_and_the_progress_it_showed() {
    let app = spawn_app().await;
    let (status, created) = app.post("/api/sweeps", &lattice_sweep()).await;
    assert_eq!(status, StatusCode::CREATED, "{created}");
    let (_, first) = app.lease("a").await;
    let id = first["point_id"].as_i64().unwrap();
    assert_eq!(beat(&app, &first, 0.40, &[0.1, 0.2, 0.3]).await, StatusCode::OK);
    assert_eq!(beat(&app, &first, 0.50, &[0.4]).await, StatusCode::OK);

    // A snapshot taken after those four rows, at 45 % of the run.
    let spec: PointSpec = serde_json::from_value(first["spec"].clone()).unwrap();
    let mut grab = FirstCheckpoint::default();
    yieldsweep_core::run::run_point(&spec, &mut grab).unwrap();
    let snapshot = grab.0.expect("a lattice run takes a snapshot when asked");
    let put = format!(
        "/api/worker/points/{id}/snapshot?lease_id={}&steps={}&strain={}&fraction=0.45&series_rows=4",
        first["lease_id"].as_str().unwrap(),
        snapshot.steps,
        snapshot.strain
    );
    let worker = format!("Bearer {}", app.token_for("/api/worker/"));
    let kept = app.request("PUT", &put, Some(&snapshot.bytes), Some(&worker)).await;
    assert_eq!(kept.status, StatusCode::OK, "{}", kept.json());
    assert_eq!(beat(&app, &first, 0.55, &[0.5, 0.6]).await, StatusCode::OK);

    // Its worker stops and gives it back: the page still shows what it had.
    let release = format!("/api/worker/points/{id}/release");
    assert_eq!(app.post(&release, &json!({ "lease_id": first["lease_id"] })).await.0, StatusCode::OK);
    assert_eq!(live_strains(&app, id).await, [0.1, 0.2, 0.3, 0.4, 0.5, 0.6], "the rows after a release");
    assert_eq!(progress(&app, id).await, 0.55, "the progress after a release");
    let (_, sweep) = app.get(&format!("/api/sweeps/{}", created["id"])).await;
    assert_eq!(sweep["counts"]["progress"], 0.55, "the sweep's progress after a release: {sweep}");

    // Another worker resumes from the snapshot: the rows before it stay, the later ones go (its
    // run sends them again), and the progress stays where it was shown.
    let (_, second) = app.lease("b").await;
    assert_eq!((second["point_id"].as_i64(), second["snapshot"]["series_rows"].as_i64()), (Some(id), Some(4)));
    assert_eq!(live_strains(&app, id).await, [0.1, 0.2, 0.3, 0.4], "the rows a resumed lease keeps");
    assert_eq!(progress(&app, id).await, 0.55, "the progress a resumed lease starts with");
    assert_eq!(beat(&app, &second, 0.47, &[0.5]).await, StatusCode::OK);
    assert_eq!(progress(&app, id).await, 0.55, "a resumed run behind what was shown does not move it back");
    assert_eq!(beat(&app, &second, 0.60, &[0.6, 0.7]).await, StatusCode::OK);
    assert_eq!(live_strains(&app, id).await, [0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7]);
    assert_eq!(progress(&app, id).await, 0.60);

    // Its worker dies; without a snapshot to resume from, the next lease starts afresh, and says so.
    let snapshot_file = app.dir.path().join("snapshots").join(format!("{id}.snap"));
    sqlx::query("DELETE FROM snapshots").execute(&app.state.db.write).await.unwrap();
    let _ = std::fs::remove_file(snapshot_file);
    let expire = "UPDATE points SET lease_expires_at = 0";
    sqlx::query(expire).execute(&app.state.db.write).await.unwrap();
    let (_, third) = app.lease("c").await;
    assert_eq!(third["point_id"].as_i64(), Some(id));
    assert!(third["snapshot"].is_null(), "{third}");
    assert_eq!((live_strains(&app, id).await.len(), progress(&app, id).await), (0, 0.0), "a fresh start");
    let (_, point) = app.get(&format!("/api/points/{id}")).await;
    let endings: Vec<&str> =
        point["leases"].as_array().unwrap().iter().map(|l| l["ending"].as_str().unwrap()).collect();
    assert_eq!((endings, point["resumes"].as_i64()), (vec!["released", "expired"], Some(1)), "{point}");
}

/// The running ETA said 9 s with 27 s left: it came from the cost model's expected
/// site-steps, not from how fast the point moved.
#[tokio::test]
async fn a_running_sweeps_time_left_is_measured_from_its_heartbeats() {
    let app = spawn_app().await;
    let (_, created) = app.post("/api/sweeps", &lattice_sweep()).await;
    let url = format!("/api/sweeps/{}", created["id"]);
    let (_, lease) = app.lease("a").await;
    let modelled = app.get(&url).await.1["eta_seconds"].as_f64().unwrap();
    // 10 % every 300 ms: a third of the run per second, 2.4 s left at 20 %.
    for progress in [0.1, 0.2] {
        tokio::time::sleep(Duration::from_millis(300)).await;
        assert_eq!(beat(&app, &lease, progress, &[]).await, StatusCode::OK);
    }
    let eta = app.get(&url).await.1["eta_seconds"].as_f64().unwrap();
    assert!((1.5..2.6).contains(&eta), "measured: {eta} s left (the cost model said {modelled} s)");
    let (_, list) = app.get("/api/sweeps").await;
    assert_eq!(list[0]["eta_seconds"].as_f64(), Some(eta), "the list says the same: {list}");
}
