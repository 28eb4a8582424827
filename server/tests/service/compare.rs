//! Comparing sweeps in-process: the joined results table (JSON and CSV), the overlaid figure,
//! and the refusals of a bad selection.

use axum::http::StatusCode;
use serde_json::{json, Value};

use crate::harness::{spawn_app, tiny_sweep, TestApp};

/// A tiny sweep of two alphas at bulk modulus `b`.
fn at_b(b: f64) -> Value {
    let mut spec = tiny_sweep(&[0.1, 0.3], 1);
    spec["base"]["B"] = json!(b);
    spec
}

async fn submit(app: &TestApp, spec: &Value) -> i64 {
    let (status, created) = app.post("/api/sweeps", spec).await;
    assert_eq!(status, StatusCode::CREATED, "{created}");
    created["id"].as_i64().unwrap()
}

#[tokio::test]
async fn a_comparison_joins_the_results_and_overlays_the_figures() {
    let app = spawn_app().await;
    let (a, b) = (submit(&app, &at_b(5.0)).await, submit(&app, &at_b(20.0)).await);
    app.run_all().await;
    let (status, rows) = app.get(&format!("/api/compare?sweeps={b},{a}")).await;
    assert_eq!(status, StatusCode::OK, "{rows}");
    let rows = rows.as_array().unwrap();
    assert_eq!(rows.len(), 4);
    let (_, own) = app.get(&format!("/api/sweeps/{a}/results.json")).await;
    for (i, row) in rows.iter().enumerate() {
        let (sweep, k) = if i < 2 { (b, i) } else { (a, i - 2) };
        assert_eq!(row["sweep_id"], sweep);
        assert_eq!(row["sweep_name"], "tiny");
        if sweep == a {
            let mut expected = own[k].clone();
            expected["sweep_id"] = json!(a);
            expected["sweep_name"] = json!("tiny");
            assert_eq!(*row, expected, "the row of results.json, as it is");
        }
    }
    let (status, csv) = app.send_raw("GET", &format!("/api/compare.csv?sweeps={a},{b}"), None).await;
    let csv = String::from_utf8(csv).unwrap();
    assert_eq!(status, StatusCode::OK);
    assert!(csv.starts_with("sweep_id,sweep_name,point_id,status,"), "{csv}");
    assert_eq!(csv.lines().count(), 5);
    let (status, figure) = app.get(&format!("/api/compare/figure.json?sweeps={a},{b}")).await;
    assert_eq!(status, StatusCode::OK, "{figure}");
    let panel = &figure["panels"][0];
    let dots: Vec<(&str, &str, usize)> = panel["layers"]
        .as_array()
        .unwrap()
        .iter()
        .filter(|l| l["kind"] == "points")
        .map(|l| (l["label"].as_str().unwrap(), l["color"].as_str().unwrap(), l["points"].as_array().unwrap().len()))
        .collect();
    assert_eq!(
        dots.iter().map(|d| d.0).collect::<Vec<_>>(),
        [format!("#{a} B = 5 · points"), format!("#{b} B = 20 · points")]
    );
    assert_ne!(dots[0].1, dots[1].1, "each sweep its colour");
    assert_eq!(dots.iter().map(|d| d.2).sum::<usize>(), 4, "a dot per point");
    let (status, svg) = app.send_raw("GET", &format!("/api/compare/figure.svg?sweeps={a},{b}"), None).await;
    assert_eq!(status, StatusCode::OK);
    assert!(String::from_utf8(svg).unwrap().contains("B = 20 · points"));
}

#[tokio::test]
async fn a_bad_selection_is_refused_naming_it() {
    let app = spawn_app().await;
    let a = submit(&app, &tiny_sweep(&[0.1], 1)).await;
    let friction = json!({ "scene": "local_friction",
        "base": { "critical": "flow", "gd": 0.05, "transient_strain": 2, "window_strain": 50 }, "axes": { "alpha": [0] } });
    let other = submit(&app, &friction).await;
    for (query, field) in [
        (format!("sweeps={a}"), "sweeps"),
        (format!("sweeps={a},x"), "sweeps"),
        (format!("sweeps={a},{a}"), "sweeps"),
        (String::new(), "sweeps"),
        (format!("sweeps={a},{other}&colour=red"), "colour"),
    ] {
        let (status, reply) = app.get(&format!("/api/compare?{query}")).await;
        assert_eq!((status, reply["field"].as_str()), (StatusCode::BAD_REQUEST, Some(field)), "{query}: {reply}");
    }
    let (status, reply) = app.get(&format!("/api/compare?sweeps={a},998,999")).await;
    assert_eq!(status, StatusCode::NOT_FOUND, "{reply}");
    assert!(reply["error"].as_str().unwrap().contains("998, 999"), "{reply}");
    let (status, reply) = app.get(&format!("/api/compare/figure.json?sweeps={a},{other}")).await;
    assert_eq!(status, StatusCode::BAD_REQUEST, "{reply}");
    assert!(reply["error"].as_str().unwrap().contains("local_friction"), "{reply}");
    // The table joins sweeps of any scenes.
    assert_eq!(app.get(&format!("/api/compare?sweeps={a},{other}")).await.0, StatusCode::OK);
}
