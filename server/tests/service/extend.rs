//! Extensions (`POST /api/points/{id}/extend`): a done point whose sweep kept its state is
//! extended to a tighter target; the worker goes on from its final snapshot, and the result is
//! the one a run of the extended point from its start gives.

use axum::http::StatusCode;
use serde_json::{json, Value};
use yieldsweep_core::lattice::Parallelism;
use yieldsweep_core::observe::{Observer, Silent};
use yieldsweep_core::spec::PointSpec;

use crate::harness::spawn_app;

fn sweep(keep: bool) -> Value {
    json!({
        "scene": "flow_curve",
        "base": { "L": 16, "alpha": 0.3, "gd": 0.3, "replicas": 2, "min_strain": 1, "max_strain": 2,
                  "series_points": 20, "target": { "sigma": "2%", "e1": "5%" } },
        "seeds": [1],
        "keep_state": keep,
    })
}

/// Keeps the final snapshot a run hands over.
#[derive(Default)]
struct Final(Option<Vec<u8>>);

impl Observer for Final {
    fn wants_final_snapshot(&self) -> bool {
        true
    }
    fn final_snapshot(&mut self, bytes: Vec<u8>) {
        self.0 = Some(bytes);
    }
}

#[tokio::test]
async fn a_done_point_is_extended_from_its_final_snapshot() {
    let app = spawn_app().await;
    app.post("/api/sweeps", &sweep(true)).await;
    let (_, lease) = app.lease("a").await;
    let (id, lease_id) = (lease["point_id"].as_i64().unwrap(), lease["lease_id"].as_str().unwrap().to_string());
    let extend = format!("/api/points/{id}/extend");
    let tighter = json!({ "target": { "sigma": "0.3%", "e1": "5%" }, "max_strain": 8 });
    let (status, body) = app.post(&extend, &tighter).await;
    assert_eq!(status, StatusCode::NOT_FOUND, "not done yet: {body}");

    let spec: PointSpec = serde_json::from_value(lease["spec"].clone()).unwrap();
    let mut kept = Final::default();
    let outcome = yieldsweep_core::run::run_point_from(&spec, &mut kept, Parallelism::Serial, None).unwrap();
    let worker = format!("Bearer {}", app.token_for("/api/worker/"));
    let put = format!("/api/worker/points/{id}/final-snapshot?lease_id={lease_id}");
    let wrong = app.request("PUT", &put, Some(b"no snapshot"), Some(&worker)).await;
    assert_eq!(
        (wrong.status, wrong.json()["field"].as_str()),
        (StatusCode::UNPROCESSABLE_ENTITY, Some("final_snapshot"))
    );
    assert_eq!(app.request("PUT", &put, kept.0.as_deref(), Some(&worker)).await.status, StatusCode::OK);
    let result = format!("/api/worker/points/{id}/result");
    assert_eq!(app.post(&result, &json!({ "lease_id": lease_id, "outcome": outcome })).await.0, StatusCode::OK);

    // Refused: a looser target, another field, a smaller budget; nothing is written.
    let before = app.fingerprint().await;
    for (bad, field) in [
        (json!({ "target": { "sigma": "5%", "e1": "5%" } }), "target.sigma"),
        (json!({ "alpha": 0.2 }), "alpha"),
        (json!({ "max_strain": 1 }), "max_strain"),
        (json!({}), ""),
    ] {
        let (status, body) = app.post(&extend, &bad).await;
        assert_eq!((status, body["field"].as_str()), (StatusCode::UNPROCESSABLE_ENTITY, Some(field)), "{bad}: {body}");
    }
    assert_eq!(app.fingerprint().await, before);

    let (status, asked) = app.post(&extend, &tighter).await;
    assert_eq!(
        (status, asked["extends"].as_i64(), asked["new"].as_bool()),
        (StatusCode::CREATED, Some(id), Some(true))
    );
    let (status, again) = app.post(&extend, &tighter).await;
    assert_eq!(
        (status, again["point_id"].clone()),
        (StatusCode::OK, asked["point_id"].clone()),
        "asked twice, one point"
    );
    let (_, next) = app.lease("a").await;
    assert_eq!(next["point_id"], asked["point_id"]);
    assert_eq!(next["extends"]["spec"], lease["spec"], "{next}");
    let url = next["extends"]["url"].as_str().unwrap();
    let from = app
        .request("GET", &format!("{url}?lease_id={}", next["lease_id"].as_str().unwrap()), None, Some(&worker))
        .await;
    assert!(from.status == StatusCode::OK && Some(from.body.clone()) == kept.0, "the final snapshot as it was kept");
    let extended: PointSpec = serde_json::from_value(next["spec"].clone()).unwrap();
    let run =
        yieldsweep_core::run::run_point_extending(&extended, &mut Silent, Parallelism::Serial, &spec, &from.body, None)
            .unwrap();
    let fresh = yieldsweep_core::run::run_point_from(&extended, &mut Silent, Parallelism::Serial, None).unwrap();
    assert_eq!(run, fresh, "the extension ends as a run from its start");
    assert!(run.convergence.as_ref().unwrap().run > outcome.convergence.as_ref().unwrap().run);

    // Not kept: the reply says how to keep it.
    app.post("/api/sweeps", &json!({ "base": { "model": "lattice", "L": 16, "min_strain": 0.5, "max_strain": 1 } }))
        .await;
    let (_, plain) = app.lease("a").await;
    assert_eq!(app.complete(&plain).await.0, StatusCode::OK);
    let (status, body) = app.post(&format!("/api/points/{}/extend", plain["point_id"]), &tighter).await;
    assert_eq!(status, StatusCode::NOT_FOUND);
    assert!(body["error"].as_str().unwrap().contains("keep_state"), "{body}");
}
