//! Sweep-level fits and figures, in-process: points are run through the lease protocol with the
//! core, as a worker would, then the fits and the figure are read back.

use axum::http::StatusCode;
use serde_json::{json, Value};

use crate::harness::spawn_app;

#[tokio::test]
async fn flow_curve_sweep_gets_herschel_bulkley_fits_and_a_figure() {
    let app = spawn_app().await;
    let spec = json!({
        "name": "fig 2 mini", "scene": "one_site_flow_curve",
        "base": { "transient_strain": 5, "window_strain": 60, "series_points": 0 },
        "axes": { "alpha": [0, 0.5], "gd": { "logspace": [-1.5, 0, 5] } }, "seeds": 1
    });
    let (status, created) = app.post("/api/sweeps", &spec).await;
    assert_eq!(status, StatusCode::CREATED, "{created}");
    let id = created["id"].as_i64().unwrap();
    // Before any point is done the fits are empty, not an error.
    let (status, fits) = app.get(&format!("/api/sweeps/{id}/fits")).await;
    assert_eq!(status, StatusCode::OK);
    assert_eq!(fits["done_points"], 0);
    app.run_all().await;
    let (_, fits) = app.get(&format!("/api/sweeps/{id}/fits")).await;
    assert_eq!(fits["scene"], "one_site_flow_curve");
    let rows = fits["fits"].as_array().unwrap();
    let sigma_c: Vec<&Value> =
        rows.iter().filter(|f| f["fit"] == "herschel_bulkley" && f["name"] == "sigma_c").collect();
    assert_eq!(sigma_c.len(), 2, "{fits}");
    for f in &sigma_c {
        assert!(f["value"].as_f64().unwrap().is_finite() && f["error"].as_f64().unwrap() >= 0.0);
    }
    // A has an error now, and sigma_c's correlation with beta is served beside them.
    let hb = |name: &'static str| rows.iter().filter(move |f| f["fit"] == "herschel_bulkley" && f["name"] == name);
    assert_eq!(hb("A").filter(|f| f["error"].as_f64().is_some_and(|e| e >= 0.0)).count(), 2, "{fits}");
    let corr: Vec<f64> = hb("corr_sigma_c_beta").filter_map(|f| f["value"].as_f64()).collect();
    assert!(corr.len() == 2 && corr.iter().all(|c| (-1.0..=1.0).contains(c)), "{fits}");
    let (status, csv) = app.send_raw("GET", &format!("/api/sweeps/{id}/fits.csv"), None).await;
    assert_eq!(status, StatusCode::OK);
    let csv = String::from_utf8(csv).unwrap();
    assert!(csv.starts_with("fit,alpha,name,value,error,points\n") && csv.lines().count() == rows.len() + 1);
    let (status, svg) = app.send_raw("GET", &format!("/api/sweeps/{id}/figure.svg"), None).await;
    assert_eq!(status, StatusCode::OK);
    let svg = String::from_utf8(svg).unwrap();
    // Ten points per panel, two panels, plus legend markers.
    assert!(svg.matches("<circle").count() >= 20, "{svg}");
    assert!(svg.contains("Flow curves") && svg.contains("HB: σc = "));
    // figure.json is the data figure.svg draws: per alpha the points (each naming its point) and
    // the Herschel-Bulkley curve; the axes with the SVG's ticks.
    let (status, figure) = app.get(&format!("/api/sweeps/{id}/figure.json")).await;
    assert_eq!(status, StatusCode::OK);
    assert_eq!(figure["scene"], "one_site_flow_curve");
    let flow = &figure["panels"][0];
    assert_eq!(flow["id"], "flow");
    assert_eq!(flow["x"]["log"], true);
    assert!(flow["x"]["ticks"].as_array().unwrap().len() >= 2, "{flow}");
    let layers = flow["layers"].as_array().unwrap();
    let of = |kind: &str| layers.iter().filter(|l| l["kind"] == kind).collect::<Vec<_>>();
    assert_eq!(of("points").iter().map(|l| l["label"].as_str().unwrap()).collect::<Vec<_>>(), ["α = 0", "α = 0.5"]);
    assert!(of("points").iter().all(|l| l["points"].as_array().unwrap().iter().all(|p| p["point_id"].is_i64())));
    assert!(of("line").iter().all(|l| l["dashed"] == true && l["points"].as_array().unwrap().len() == 41), "{flow}");
    assert_eq!(of("line").len(), 2, "{flow}");
    let (status, png) = app.send_raw("GET", &format!("/api/sweeps/{id}/figure.png"), None).await;
    assert_eq!(status, StatusCode::OK);
    assert_eq!(&png[..8], b"\x89PNG\r\n\x1a\n");
}

#[tokio::test]
async fn unknown_sweep_has_no_fits() {
    let app = spawn_app().await;
    let (status, _) = app.get("/api/sweeps/999/fits").await;
    assert_eq!(status, StatusCode::NOT_FOUND);
    for figure in ["figure.svg", "figure.json"] {
        let (status, _) = app.get(&format!("/api/sweeps/999/{figure}")).await;
        assert_eq!(status, StatusCode::NOT_FOUND);
    }
}

/// Submits `spec`, runs every queued point, returns the sweep's id.
async fn sweep_done(app: &crate::harness::TestApp, spec: Value) -> i64 {
    let (status, created) = app.post("/api/sweeps", &spec).await;
    assert_eq!(status, StatusCode::CREATED, "{created}");
    app.run_all().await;
    created["id"].as_i64().unwrap()
}

fn friction_spec(scene: &str, b: f64) -> Value {
    let mut base = json!({ "preset": "draft", "B": b });
    if scene == "local_friction" {
        base["critical"] = json!("quasi_static");
    } else {
        base = json!({ "preset": "draft", "B": b, "L": 16, "gd": 0.1, "transient_strain": 1, "window_strain": 1,
                       "replicas": 1, "series_points": 0 });
    }
    json!({ "name": format!("{scene} B={b}"), "scene": scene, "base": base,
            "axes": { "alpha": [0.1, 0.3], "p": [0, 1] }, "seeds": 1 })
}

#[tokio::test]
async fn slip_theories_take_friction_from_sweeps_of_the_same_b_and_say_which() {
    let app = spawn_app().await;
    let slip = sweep_done(
        &app,
        json!({ "name": "slip", "scene": "slip_orientation",
                "base": { "preset": "draft", "B": 4, "L": 16, "gd": 0.1, "transient_strain": 1, "window_strain": 0.2,
                          "windows": 2, "replicas": 1, "series_points": 0 },
                "axes": { "alpha": [0, 0.2] }, "seeds": 1 }),
    )
    .await;
    let friction = |fits: &Value, angle: &str| fits["friction"][angle].clone();
    let used = |fits: &Value, name: &str| {
        fits["fits"].as_array().unwrap().iter().find(|f| f["fit"] == "friction_used" && f["name"] == name).unwrap()
            ["value"]
            .as_f64()
            .unwrap()
    };
    // Nothing to match yet: the paper's values, saying why.
    let (_, fits) = app.get(&format!("/api/sweeps/{slip}/fits")).await;
    for angle in ["phi", "phi0"] {
        let f = friction(&fits, angle);
        assert_eq!(f["source"], "paper", "{fits}");
        assert!(f["reason"].as_str().unwrap().contains("at B = 4"), "{f}");
    }
    let local4 = sweep_done(&app, friction_spec("local_friction", 4.0)).await;
    let envelope4 = sweep_done(&app, friction_spec("failure_envelope", 4.0)).await;
    // Newer, but another material: the old rule ("the newest") would have taken it.
    let local2 = sweep_done(&app, friction_spec("local_friction", 2.0)).await;
    let slope = |id: i64, name: &'static str| {
        let app = &app;
        async move {
            let (_, fits) = app.get(&format!("/api/sweeps/{id}/fits")).await;
            fits["fits"].as_array().unwrap().iter().find(|f| f["name"] == name).unwrap()["value"].as_f64().unwrap()
        }
    };
    let (_, fits) = app.get(&format!("/api/sweeps/{slip}/fits")).await;
    let (phi, phi0) = (friction(&fits, "phi"), friction(&fits, "phi0"));
    assert_eq!((phi["source"].as_str(), phi["sweep"]["id"].as_i64()), (Some("sweep"), Some(envelope4)), "{phi}");
    assert_eq!((phi0["source"].as_str(), phi0["sweep"]["id"].as_i64()), (Some("sweep"), Some(local4)), "{phi0}");
    assert_eq!(phi["sweep"]["B"], json!([4.0]));
    assert_eq!(phi["sweep"]["L"], json!([16]), "{phi}");
    assert!(phi["reason"].as_str().unwrap().contains("same L"), "{phi}");
    assert_eq!(used(&fits, "phi_per_alpha"), slope(envelope4, "dphi_dalpha").await);
    assert_eq!(used(&fits, "phi0_per_alpha"), slope(local4, "dphi0_dalpha").await);
    // The figure says it under the plot, in JSON and in the SVG.
    let (_, figure) = app.get(&format!("/api/sweeps/{slip}/figure.json")).await;
    let notes = figure["notes"].as_array().unwrap();
    assert!(notes[0].as_str().unwrap().contains(&format!("#{envelope4}")), "{notes:?}");
    assert!(notes[1].as_str().unwrap().contains(&format!("#{local4}")), "{notes:?}");
    let (_, svg) = app.send_raw("GET", &format!("/api/sweeps/{slip}/figure.svg"), None).await;
    assert!(String::from_utf8(svg).unwrap().contains(&format!("from #{local4} ")));
    // The paper's values on request; a sweep pinned by the user, its other B said.
    let (_, fits) = app.get(&format!("/api/sweeps/{slip}/fits?friction=paper")).await;
    assert_eq!((friction(&fits, "phi")["source"].as_str(), used(&fits, "phi0_per_alpha")), (Some("paper"), 1.1));
    let (_, fits) = app.get(&format!("/api/sweeps/{slip}/fits?phi0_sweep={local2}")).await;
    let phi0 = friction(&fits, "phi0");
    assert_eq!(phi0["sweep"]["id"].as_i64(), Some(local2));
    assert!(phi0["reason"].as_str().unwrap().contains("B = 2"), "{phi0}");
    assert_eq!(used(&fits, "phi0_per_alpha"), slope(local2, "dphi0_dalpha").await);
    // Refusals name the parameter and what it allows.
    for (query, field) in [
        (format!("phi_sweep={local4}"), "phi_sweep"),
        ("phi_sweep=999".into(), "phi_sweep"),
        ("friction=newest".into(), "friction"),
        ("frictoin=paper".into(), "frictoin"),
    ] {
        let (status, body) = app.get(&format!("/api/sweeps/{slip}/fits?{query}")).await;
        assert!(status.is_client_error(), "{query}: {status} {body}");
        assert_eq!(body["field"], field, "{query}: {body}");
        assert!(body["allowed"].is_string(), "{body}");
    }
    // Other scenes have no `friction`.
    let (_, fits) = app.get(&format!("/api/sweeps/{local4}/fits")).await;
    assert!(fits.get("friction").is_none());
}
