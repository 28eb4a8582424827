//! The REST API in-process: validation, reuse, export, maps, unknown ids.

use axum::http::StatusCode;
use serde_json::{json, Value};

use crate::harness::{result_report, spawn_app, tiny_sweep};

/// Twenty kinds of bad spec, each with the field its refusal must name.
fn bad_specs() -> Vec<(&'static str, String, &'static str)> {
    let one_site = |extra: Value| {
        let mut base = json!({ "model": "one_site", "window_strain": 20 });
        base.as_object_mut().unwrap().extend(extra.as_object().unwrap().clone());
        json!({ "base": base }).to_string()
    };
    vec![
        ("wrong type", one_site(json!({ "alpha": "big" })), "base.alpha"),
        ("NaN literal", r#"{"base": {"model": "one_site", "alpha": NaN}}"#.into(), "alpha"),
        ("NaN as a string", one_site(json!({ "B": "NaN" })), "base.B"),
        ("alpha out of range", one_site(json!({ "alpha": 7 })), "base.alpha"),
        ("negative L", json!({ "base": { "model": "lattice", "L": -16 } }).to_string(), "base.L"),
        ("odd L", json!({ "base": { "model": "lattice" }, "axes": { "L": [16, 17] } }).to_string(), "axes.L[1]"),
        ("dt above the bound", json!({ "base": { "model": "lattice", "dt": 0.5 } }).to_string(), "base.dt"),
        ("empty axis", json!({ "base": { "model": "one_site" }, "axes": { "alpha": [] } }).to_string(), "axes.alpha"),
        ("huge grid", json!({ "base": { "model": "one_site" }, "axes": { "alpha": { "linspace": [0, 1, 200] }, "gd": { "logspace": [-2, 0, 200] } } }).to_string(), "axes"),
        ("unknown scene", json!({ "scene": "flow_curvez", "base": { "model": "one_site" } }).to_string(), "scene"),
        ("unknown point field", one_site(json!({ "temperature": 1 })), "base.temperature"),
        ("unknown sweep field", json!({ "base": { "model": "one_site" }, "grid": {} }).to_string(), "grid"),
        ("missing model", json!({ "base": { "alpha": 0.1 } }).to_string(), "base.model"),
        ("unknown model", json!({ "base": { "model": "three_site" } }).to_string(), "base.model"),
        ("field of the other model", one_site(json!({ "L": 32 })), "base.L"),
        ("logspace to infinity", json!({ "base": { "model": "one_site" }, "axes": { "gd": { "logspace": [0, 400, 2] } } }).to_string(), "axes.gd.logspace"),
        ("linspace with a bad count", json!({ "base": { "model": "one_site" }, "axes": { "p": { "linspace": [0, 1, 0] } } }).to_string(), "axes.p.linspace"),
        ("axis value out of range", json!({ "base": { "model": "one_site" }, "axes": { "gd": [0.1, -1] } }).to_string(), "axes.gd[1]"),
        ("negative seeds", json!({ "base": { "model": "one_site" }, "seeds": -2 }).to_string(), "seeds"),
        ("seed listed twice", json!({ "base": { "model": "one_site" }, "seeds": [3, 3] }).to_string(), "seeds[1]"),
        ("base not an object", json!({ "base": [1, 2] }).to_string(), "base"),
        ("trailing comma", "{\"base\": {\"model\": \"one_site\",}".into(), "model"),
    ]
}

#[tokio::test]
async fn bad_specs_are_refused_naming_the_field_and_write_nothing() {
    let app = spawn_app().await;
    let (status, _) = app.post("/api/sweeps", &tiny_sweep(&[0.1], 1)).await;
    assert_eq!(status, StatusCode::CREATED);
    let before = app.row_counts().await;
    let cases = bad_specs();
    assert!(cases.len() >= 20);
    for (what, body, field) in cases {
        let (status, reply) = app.send("POST", "/api/sweeps", Some(&body)).await;
        assert!(status.is_client_error(), "{what}: status {status}, {reply}");
        assert_eq!(reply["field"], field, "{what}: {reply}");
        assert!(reply["error"].as_str().is_some_and(|e| !e.is_empty()), "{what}: {reply}");
        assert!(!reply["allowed"].is_null(), "{what}: no allowed values in {reply}");
        assert_eq!(app.row_counts().await, before, "{what}: the database changed");
    }
}

/// A dry run answers how a sweep expands and what it would cost, and writes nothing; a
/// submission after it stores exactly the points it named.
#[tokio::test]
async fn a_dry_run_expands_and_writes_nothing() {
    let app = spawn_app().await;
    let spec = json!({
        "name": "planned",
        "base": { "model": "one_site", "potential": "stochastic", "window_strain": 20, "transient_strain": 5 },
        "axes": { "gd": { "logspace": [-2, 0, 3] }, "alpha": { "linspace": [0, 0.4, 1] } }, "seeds": 2,
    });
    let before = app.row_counts().await;
    let (status, plan) = app.post("/api/sweeps?dry_run=true", &spec).await;
    assert_eq!(status, StatusCode::OK, "{plan}");
    assert_eq!(app.row_counts().await, before, "a dry run wrote to the database");
    assert_eq!((plan["dry_run"].as_bool(), plan["total"].as_i64()), (Some(true), Some(6)), "{plan}");
    let points = plan["points"].as_array().unwrap();
    // A linspace of one value is its start; a logspace runs over decades.
    let gds: Vec<f64> = points.iter().map(|p| p["spec"]["gd"].as_f64().unwrap()).collect();
    assert!(points.iter().all(|p| p["spec"]["alpha"] == 0.0 && p["stored"].is_null()), "{plan}");
    for want in [0.01, 0.1, 1.0] {
        assert_eq!(gds.iter().filter(|g| (*g / want - 1.0).abs() < 1e-12).count(), 2, "{gds:?}");
    }
    let cost: f64 = points.iter().map(|p| p["site_steps"].as_f64().unwrap()).sum();
    assert!(cost > 0.0 && (plan["site_steps"].as_f64().unwrap() - cost).abs() <= 1e-9 * cost, "{plan}");
    let (status, stored) = app.post("/api/sweeps", &spec).await;
    assert_eq!((status, stored["new"].as_i64()), (StatusCode::CREATED, Some(6)), "{stored}");
    let (_, again) = app.post("/api/sweeps?dry_run=true", &spec).await;
    assert!(again["points"].as_array().unwrap().iter().all(|p| p["stored"] == "queued"), "{again}");
    let keys = |v: &Value| v["points"].as_array().unwrap().iter().map(|p| p["key"].clone()).collect::<Vec<_>>();
    assert_eq!(keys(&plan), keys(&again));
    let after = app.row_counts().await;
    for (query, field) in [("dry_run=yes", "dry_run"), ("dryrun=true", "dryrun")] {
        let (status, reply) = app.post(&format!("/api/sweeps?{query}"), &spec).await;
        assert!(status.is_client_error() && reply["field"] == field, "{query}: {status} {reply}");
        assert!(!reply["allowed"].is_null(), "{reply}");
    }
    assert_eq!(app.row_counts().await, after, "a refused dry run wrote to the database");
}

#[tokio::test]
async fn identical_points_are_reused_not_rerun() {
    let app = spawn_app().await;
    let spec = tiny_sweep(&[0.0, 0.4], 2);
    let (status, first) = app.post("/api/sweeps", &spec).await;
    assert_eq!(status, StatusCode::CREATED);
    assert_eq!(
        (first["points"].as_i64(), first["new"].as_i64(), first["reused"].as_i64()),
        (Some(4), Some(4), Some(0))
    );
    // A second sweep while the first is queued shares its points rather than queueing twins.
    let (_, shared) = app.post("/api/sweeps", &spec).await;
    assert_eq!(shared["already_running"], 4);
    for _ in 0..4 {
        let (_, lease) = app.lease("w").await;
        assert_eq!(app.complete(&lease).await.0, StatusCode::OK);
    }
    assert_eq!(app.lease("w").await.0, StatusCode::NO_CONTENT);
    let (status, again) = app.post("/api/sweeps", &spec).await;
    assert_eq!(status, StatusCode::CREATED);
    assert_eq!((again["new"].as_i64(), again["reused"].as_i64()), (Some(0), Some(4)), "{again}");
    let (_, summary) = app.get(&format!("/api/sweeps/{}", again["id"])).await;
    assert_eq!(summary["status"], "done", "{summary}");
    assert_eq!(summary["reused"], 4);
    // tiny_sweep names no scene: the default.
    assert_eq!(summary["scene"], "steady_state", "{summary}");
    assert_eq!(app.lease("w").await.0, StatusCode::NO_CONTENT, "nothing to rerun");
    assert_eq!(app.row_counts().await[1], 4, "four points stored once");
}

#[tokio::test]
async fn results_have_a_column_per_parameter_and_scalar() {
    let app = spawn_app().await;
    let (_, sweep) = app.post("/api/sweeps", &tiny_sweep(&[0.0, 0.3], 1)).await;
    let (_, lease) = app.lease("w").await;
    app.complete(&lease).await;
    let (status, csv) = app.send_raw("GET", &format!("/api/sweeps/{}/results.csv", sweep["id"]), None).await;
    assert_eq!(status, StatusCode::OK);
    let mut reader = csv::Reader::from_reader(csv.as_slice());
    let header: Vec<String> = reader.headers().unwrap().iter().map(String::from).collect();
    for column in ["point_id", "status", "alpha", "B", "gd", "seed", "solver_version", "sigma", "sigma_err", "e1_err"] {
        assert!(header.iter().any(|h| h == column), "no column {column} in {header:?}");
    }
    let rows: Vec<csv::StringRecord> = reader.records().map(Result::unwrap).collect();
    assert_eq!(rows.len(), 2);
    let col = |name: &str| header.iter().position(|h| h == name).unwrap();
    assert_eq!((&rows[0][col("status")], &rows[1][col("status")]), ("done", "queued"));
    assert_eq!(&rows[1][col("alpha")], "0.3");
    assert!(rows[0][col("sigma")].parse::<f64>().is_ok());
    assert_eq!(&rows[1][col("sigma")], "");
    let (_, json_rows) = app.get(&format!("/api/sweeps/{}/results.json", sweep["id"])).await;
    assert_eq!(json_rows[0]["sigma"].as_f64().unwrap().to_string(), rows[0][col("sigma")]);
}

/// A result keeps the provenance its worker sent (build, machine, run), in the export's last
/// columns and in the point; one from an older worker, without, has empty cells. A scalar
/// without an error in any row has no `_err` column.
#[tokio::test]
async fn results_say_what_made_them_and_write_no_empty_error_columns() {
    let app = spawn_app().await;
    let (_, sweep) = app.post("/api/sweeps", &tiny_sweep(&[0.0, 0.3], 1)).await;
    let made = json!({
        "git_commit": "905cfe0d0c2f61b7fd0f4ea8f9d2b1c0a1b2c3d4", "git_dirty": false, "build_profile": "release",
        "opt_level": "3", "cpu_model": "Test CPU, 2 cores", "isa": "avx2", "host": "node-1", "wall_seconds": 0.5,
        "site_steps": 1234, "finished_at": 1700000000000_i64,
    });
    let (_, lease) = app.lease("w").await;
    let (uri, mut report) = result_report(&lease);
    report["provenance"] = made.clone();
    assert_eq!(app.post(&uri, &report).await.0, StatusCode::OK);
    let (_, old) = app.lease("w").await;
    assert_eq!(app.complete(&old).await.0, StatusCode::OK);
    let (_, rows) = app.get(&format!("/api/sweeps/{}/results.json", sweep["id"])).await;
    let rows = rows.as_array().unwrap();
    for (name, value) in made.as_object().unwrap() {
        assert_eq!((&rows[0][name], &rows[1][name]), (value, &Value::Null), "{name}");
    }
    let (_, point) = app.get(&format!("/api/points/{}", lease["point_id"])).await;
    assert_eq!(point["provenance"], made);
    let (_, point) = app.get(&format!("/api/points/{}", old["point_id"])).await;
    assert!(point["provenance"].is_null() && point["result"].is_object(), "{point}");
    let columns: Vec<&String> = rows[0].as_object().unwrap().keys().collect();
    assert!(columns.iter().any(|c| *c == "sigma_err"), "{columns:?}");
    for never in ["window_strain_done_err", "plastic_rate_err"] {
        assert!(!columns.iter().any(|c| *c == never), "{never} in {columns:?}");
    }
    let (_, csv) = app.send_raw("GET", &format!("/api/sweeps/{}/results.csv", sweep["id"]), None).await;
    let mut reader = csv::Reader::from_reader(csv.as_slice());
    let header: Vec<String> = reader.headers().unwrap().iter().map(String::from).collect();
    // Last, in the order the export's own test pins.
    let mut last: Vec<&str> =
        header[header.len() - made.as_object().unwrap().len()..].iter().map(|h| h.as_str()).collect();
    last.sort_unstable();
    assert_eq!(last, made.as_object().unwrap().keys().map(String::as_str).collect::<Vec<_>>());
    let first = reader.records().next().unwrap().unwrap();
    assert_eq!(&first[header.iter().position(|h| h == "cpu_model").unwrap()], "Test CPU, 2 cores");
}

/// A result says how it was computed: its preset and the lattice precision the preset chose, its
/// replicas, and how it reached its steady state, each a column of the export; a time average
/// says the correlation behind its error.
#[tokio::test]
async fn results_record_preset_precision_and_convergence() {
    let app = spawn_app().await;
    let fixed = json!({ "model": "lattice", "L": 8, "window_strain": 0.2, "transient_strain": 0.1 });
    let spec = json!({ "base": fixed, "axes": { "preset": ["draft", "standard"] } });
    let (_, sweep) = app.post("/api/sweeps", &spec).await;
    for _ in 0..2 {
        let (_, lease) = app.lease("w").await;
        assert_eq!(app.complete(&lease).await.0, StatusCode::OK);
    }
    let (_, rows) = app.get(&format!("/api/sweeps/{}/results.json", sweep["id"])).await;
    let rows = rows.as_array().unwrap();
    assert_eq!(rows.len(), 2);
    for r in rows {
        let preset = r["preset"].as_str().unwrap();
        let (precision, replicas) = if preset == "draft" { ("f32", 2) } else { ("f64", 4) };
        assert_eq!((r["precision"].as_str().unwrap(), r["replicas"].as_i64().unwrap()), (precision, replicas), "{r}");
        assert_eq!(r["stopped"], "fixed", "{r}");
        // A fixed window is judged against its targets too (issue 34: it read null).
        assert!(r["converged"].is_boolean() && r["target_met"].is_boolean(), "{r}");
        assert!(r["sigma_tau"].as_f64().unwrap() > 0.0 && r["sigma_n_eff"].as_f64().unwrap() > 0.0, "{r}");
        assert!(r["sigma_sys"].as_f64().unwrap() >= 0.0 && r["e1_sys"].as_f64().is_some(), "{r}");
        assert!(r["window_start_strain"].as_f64().unwrap() > 0.09, "the window starts after the transient: {r}");
    }
    // An open-ended average: detected equilibration, targets, a budget.
    let adaptive = json!({ "scene": "flow_curve", "base": { "L": 8, "preset": "draft", "series_points": 0 } });
    let (status, sweep) = app.post("/api/sweeps", &adaptive).await;
    assert_eq!(status, StatusCode::CREATED, "{sweep}");
    let (_, lease) = app.lease("w").await;
    assert_eq!(app.complete(&lease).await.0, StatusCode::OK);
    let (_, rows) = app.get(&format!("/api/sweeps/{}/results.json", sweep["id"])).await;
    let r = &rows[0];
    assert!(["steady", "budget"].contains(&r["stopped"].as_str().unwrap()), "{r}");
    assert!(r["converged"].is_boolean() && r["target_met"].is_boolean(), "{r}");
    let (eq, run) = (r["equilibration_strain"].as_f64().unwrap(), r["run_strain"].as_f64().unwrap());
    assert!(eq >= 0.0 && run >= 20.0 && eq <= run, "{r}");
    assert_eq!(r["target"], json!({ "e1": "5%", "sigma": "1%" }), "the preset's targets: {r}");
}

#[tokio::test]
async fn lattice_maps_are_served_as_png_and_npy() {
    let app = spawn_app().await;
    let spec = json!({ "base": { "model": "lattice", "L": 8, "window_strain": 0.2, "transient_strain": 0.1, "maps": ["e1"] } });
    let (_, sweep) = app.post("/api/sweeps", &spec).await;
    let (_, lease) = app.lease("w").await;
    assert_eq!(app.complete(&lease).await.0, StatusCode::OK);
    let id = lease["point_id"].as_i64().unwrap();
    let (status, png) = app.send_raw("GET", &format!("/api/points/{id}/maps/e1"), None).await;
    assert_eq!(status, StatusCode::OK);
    assert_eq!(&png[1..4], b"PNG");
    let (status, npy) = app.send_raw("GET", &format!("/api/points/{id}/maps/e1.npy"), None).await;
    assert_eq!(status, StatusCode::OK);
    assert_eq!(&npy[..6], b"\x93NUMPY");
    let (_, same) = app.send_raw("GET", &format!("/api/points/{id}/maps/e1?format=npy"), None).await;
    assert_eq!(same, npy);
    assert_eq!(app.get(&format!("/api/points/{id}/maps/e3")).await.0, StatusCode::NOT_FOUND);
    let (status, series) = app.send_raw("GET", &format!("/api/points/{id}/series.csv"), None).await;
    assert_eq!(status, StatusCode::OK);
    assert!(String::from_utf8(series).unwrap().starts_with("t,strain,stress,e1,e3,energy,plastic_events\n"));
    assert_eq!(app.get(&format!("/api/sweeps/{}", sweep["id"])).await.1["status"], "done");
}

#[tokio::test]
async fn unknown_ids_are_404() {
    let app = spawn_app().await;
    for uri in [
        "/api/sweeps/9",
        "/api/sweeps/x",
        "/api/sweeps/9/points",
        "/api/sweeps/9/results.csv",
        "/api/sweeps/9/series.csv",
        "/api/sweeps/9/bundle.zip",
        "/api/points/9",
        "/api/points/9/series.csv",
    ] {
        let (status, body) = app.get(uri).await;
        assert_eq!(status, StatusCode::NOT_FOUND, "{uri}");
        assert!(body["error"].is_string(), "{uri}: {body}");
    }
    assert_eq!(app.post("/api/sweeps/9/cancel", &json!({})).await.0, StatusCode::NOT_FOUND);
    assert_eq!(app.get("/healthz").await.0, StatusCode::OK);
}

#[tokio::test]
async fn cancelling_stops_the_sweeps_points_but_not_shared_ones() {
    let app = spawn_app().await;
    let (_, a) = app.post("/api/sweeps", &tiny_sweep(&[0.0, 0.1], 1)).await;
    let (_, b) = app.post("/api/sweeps", &tiny_sweep(&[0.1, 0.2], 1)).await;
    let (_, lease) = app.lease("w").await;
    let (status, summary) = app.post(&format!("/api/sweeps/{}/cancel", a["id"]), &json!({})).await;
    assert_eq!(status, StatusCode::OK);
    assert_eq!(summary["status"], "cancelled");
    assert_eq!(summary["counts"]["cancelled"], 1, "alpha 0.1 is shared with a live sweep: {summary}");
    // The running point was alpha 0 (first queued): its worker's next report is refused.
    assert_eq!(app.complete(&lease).await.0, StatusCode::CONFLICT);
    let (_, b_summary) = app.get(&format!("/api/sweeps/{}", b["id"])).await;
    assert_eq!(b_summary["counts"]["queued"], 2, "{b_summary}");
}

#[tokio::test]
async fn sweep_fits_cover_the_done_points() {
    let app = spawn_app().await;
    let spec = json!({
        "base": { "model": "one_site", "window_strain": 20, "transient_strain": 5 },
        "axes": { "gd": { "logspace": [-2, 0, 4] } },
    });
    let (_, sweep) = app.post("/api/sweeps", &spec).await;
    for _ in 0..4 {
        let (_, lease) = app.lease("w").await;
        let (status, body) = app.complete(&lease).await;
        assert_eq!(status, StatusCode::OK, "{lease}: {body}");
    }
    let (status, fits) = app.get(&format!("/api/sweeps/{}/fits", sweep["id"])).await;
    assert_eq!(status, StatusCode::OK);
    assert_eq!((fits["scene"].as_str(), fits["done_points"].as_i64()), (Some("steady_state"), Some(4)), "{fits}");
    assert!(fits["fits"].is_array());
}

/// The README's first example ran seeds 1 and 2 of the one-site smooth potential, which draws no
/// random numbers: bit-identical results, twice the work, overlapping dots. Such seeds collapse
/// into one point at expansion, and the reply says so.
#[tokio::test]
async fn the_seeds_of_a_point_that_draws_no_random_numbers_collapse_with_a_warning() {
    let app = spawn_app().await;
    let smooth = json!({
        "base": { "model": "one_site", "window_strain": 20, "transient_strain": 5 },
        "axes": { "alpha": [0, 0.25] }, "seeds": [3, 4, 5],
    });
    let (status, plan) = app.post("/api/sweeps?dry_run=true", &smooth).await;
    assert_eq!(status, StatusCode::OK, "{plan}");
    assert_eq!((plan["total"].as_i64(), plan["duplicates_collapsed"].as_i64()), (Some(2), Some(4)), "{plan}");
    let seeds: Vec<i64> = plan["points"].as_array().unwrap().iter().map(|p| p["seed"].as_i64().unwrap()).collect();
    assert_eq!(seeds, [3, 3], "the first seed's points");
    let warning = plan["warnings"][0].as_str().unwrap_or_default();
    assert!(warning.starts_with("seeds:") && warning.contains("seeds 4, 5 give the same bits as seed 3"), "{plan}");
    let (status, created) = app.post("/api/sweeps", &smooth).await;
    assert_eq!(status, StatusCode::CREATED, "{created}");
    assert_eq!((created["points"].as_i64(), created["warnings"][0].as_str()), (Some(2), Some(warning)), "{created}");

    // The stochastic potential draws its basins: every seed is a point of its own.
    let mut stochastic = smooth.clone();
    stochastic["base"]["potential"] = json!("stochastic");
    let (_, plan) = app.post("/api/sweeps?dry_run=true", &stochastic).await;
    assert_eq!((plan["total"].as_i64(), plan["warnings"].as_array().map(Vec::len)), (Some(6), Some(0)), "{plan}");
}
