//! The worker binary end to end: `run POINT.json` prints the result as JSON. (Being an
//! integration test also makes `cargo test --workspace` build the binary that the server's
//! end-to-end tests spawn.)

use std::process::Command;

#[test]
fn run_prints_the_outcome_of_a_one_site_point() {
    let dir = tempfile::tempdir().unwrap();
    let point = dir.path().join("point.json");
    std::fs::write(&point, r#"{"model": "one_site", "alpha": 0.3, "window_strain": 20, "transient_strain": 5}"#)
        .unwrap();
    let out =
        Command::new(env!("CARGO_BIN_EXE_yieldsweep-worker")).arg("run").arg(&point).arg("--quiet").output().unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v["spec"]["alpha"], 0.3);
    assert!(v["scalars"].as_array().unwrap().iter().any(|s| s["name"] == "sigma" && s["value"].is_f64()));
}
