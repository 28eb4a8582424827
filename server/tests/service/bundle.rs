//! A whole sweep in one request: `series.csv` (every point's series, `point_id` first) and
//! `bundle.zip`, read back with the `zip` crate: every file, each the bytes of its own route.

use std::io::Read;

use axum::http::StatusCode;
use serde_json::{json, Value};

use crate::harness::{spawn_app, tiny_sweep, TestApp};

async fn raw(app: &TestApp, uri: &str) -> Vec<u8> {
    let (status, body) = app.send_raw("GET", uri, None).await;
    assert_eq!(status, StatusCode::OK, "{uri}");
    body
}

async fn text(app: &TestApp, uri: &str) -> String {
    String::from_utf8(raw(app, uri).await).unwrap()
}

#[tokio::test]
async fn a_sweeps_series_is_its_points_series_one_after_another() {
    let app = spawn_app().await;
    let (_, sweep) = app.post("/api/sweeps", &tiny_sweep(&[0.0, 0.3, 0.5], 1)).await;
    // Two of the three done: the third has no series yet, so no rows.
    for _ in 0..2 {
        let (_, lease) = app.lease("w").await;
        assert_eq!(app.complete(&lease).await.0, StatusCode::OK);
    }
    let (_, points) = app.get(&format!("/api/sweeps/{}/points", sweep["id"])).await;
    let mut expected = String::from("point_id,t,strain,stress,e1,e3,energy,plastic_events\n");
    for point in points.as_array().unwrap() {
        let own = text(&app, &format!("/api/points/{}/series.csv", point["id"])).await;
        for line in own.lines().skip(1) {
            expected.push_str(&format!("{},{line}\n", point["id"]));
        }
    }
    let all = text(&app, &format!("/api/sweeps/{}/series.csv", sweep["id"])).await;
    assert_eq!(all, expected);
    let ids: std::collections::BTreeSet<&str> = all.lines().skip(1).map(|l| l.split(',').next().unwrap()).collect();
    assert_eq!(ids.len(), 2, "the done points' rows only");
}

#[tokio::test]
async fn a_bundle_holds_every_file_as_its_route_serves_it() {
    let app = spawn_app().await;
    let spec = json!({ "base": { "model": "lattice", "L": 8, "window_strain": 0.2, "transient_strain": 0.1,
                                 "maps": ["e1", "activity"], "series_points": 8 } });
    let (status, sweep) = app.post("/api/sweeps", &spec).await;
    assert_eq!(status, StatusCode::CREATED, "{sweep}");
    let (_, lease) = app.lease("w").await;
    assert_eq!(app.complete(&lease).await.0, StatusCode::OK);
    let (id, point) = (sweep["id"].as_i64().unwrap(), lease["point_id"].as_i64().unwrap());
    let (status, zipped) = app.send_raw("GET", &format!("/api/sweeps/{id}/bundle.zip"), None).await;
    assert_eq!(status, StatusCode::OK);
    let mut archive = zip::ZipArchive::new(std::io::Cursor::new(zipped)).unwrap();
    let names: Vec<String> = archive.file_names().map(String::from).collect();
    let maps = [format!("maps/{point}_activity.npy"), format!("maps/{point}_e1.npy")];
    let mut expected: Vec<String> =
        ["README.txt", "spec.json", "results.csv", "fits.json", "series.csv"].map(String::from).to_vec();
    expected.extend(maps.iter().cloned());
    expected.extend(["provenance.json", "figure.svg"].map(String::from));
    assert_eq!(names, expected);
    let mut file = |name: &str| {
        let mut bytes = Vec::new();
        archive.by_name(name).unwrap().read_to_end(&mut bytes).unwrap();
        bytes
    };
    assert_eq!(file("results.csv"), raw(&app, &format!("/api/sweeps/{id}/results.csv")).await);
    assert_eq!(file("series.csv"), raw(&app, &format!("/api/sweeps/{id}/series.csv")).await);
    assert_eq!(file("figure.svg"), raw(&app, &format!("/api/sweeps/{id}/figure.svg")).await);
    for (map, name) in maps.iter().zip(["activity", "e1"]) {
        assert_eq!(file(map), raw(&app, &format!("/api/points/{point}/maps/{name}.npy")).await, "{map}");
    }
    let json = |bytes: Vec<u8>| serde_json::from_slice::<Value>(&bytes).unwrap();
    assert_eq!(json(file("fits.json")), app.get(&format!("/api/sweeps/{id}/fits")).await.1);
    assert_eq!(json(file("spec.json")), spec);
    let provenance = json(file("provenance.json"));
    let stored = app.get(&format!("/api/points/{point}")).await.1;
    assert_eq!(
        provenance["points"],
        json!([{ "point_id": point, "key": stored["key"], "solver_version": yieldsweep_core::SOLVER_VERSION,
                 "provenance": stored["provenance"] }])
    );
    assert_eq!(provenance["solver_version"], yieldsweep_core::SOLVER_VERSION);
    let readme = String::from_utf8(file("README.txt")).unwrap();
    for name in &names[1..] {
        assert!(readme.contains(name.split('/').next().unwrap()), "README.txt names {name}");
    }
}
