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
    assert!(svg.contains("Flow curves") && svg.contains("HB: σc="));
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
