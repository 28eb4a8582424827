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

/// `--threads` spreads a lattice point's steps over threads without changing its result, and a
/// count out of range is refused by name before anything runs.
#[test]
fn threads_change_no_result_and_zero_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let point = dir.path().join("point.json");
    std::fs::write(
        &point,
        r#"{"model": "lattice", "L": 16, "alpha": 0.3, "window_strain": 0.5, "transient_strain": 0.5}"#,
    )
    .unwrap();
    let run = |threads: &str| {
        Command::new(env!("CARGO_BIN_EXE_yieldsweep-worker"))
            .args(["run", "--quiet", "--threads", threads])
            .arg(&point)
            .output()
            .unwrap()
    };
    let (one, three) = (run("1"), run("3"));
    assert!(one.status.success(), "{}", String::from_utf8_lossy(&one.stderr));
    assert!(three.status.success(), "{}", String::from_utf8_lossy(&three.stderr));
    assert_eq!(one.stdout, three.stdout, "the result depends on the thread count");
    let zero = run("0");
    assert!(!zero.status.success());
    let why = String::from_utf8_lossy(&zero.stderr);
    assert!(why.contains("--threads") && why.contains("1..=256"), "{why}");
}
