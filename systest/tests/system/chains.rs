//! Chains and extensions through the service: a flow curve run as two chains down the rates
//! (`"continue_along": "gd"`) on two real workers, each point from the end state of the one
//! before, handed on through the server; every result equals the same chain run offline
//! (`yieldsweep-worker run --end-state`, then `--start-from`), bit for bit. The last point of a
//! chain, extended to a tighter target, goes on from its final snapshot and equals the extended
//! point run offline from its start.

use serde_json::{json, Value};
use yieldsweep_systest::binaries::binaries;
use yieldsweep_systest::service::{write_worker_token, Server, ServerConfig, Workers};
use yieldsweep_systest::{free_port, serial, wait_for};

/// Runs `spec` offline, from `start` if given, writing its end state to `end`.
fn offline(dir: &std::path::Path, spec: &Value, start: Option<&std::path::Path>, end: &std::path::Path) -> Value {
    let file = dir.join("point.json");
    std::fs::write(&file, spec.to_string()).unwrap();
    let mut run = std::process::Command::new(&binaries().worker);
    run.args(["run", "--quiet", "--end-state"]).arg(end).arg(&file);
    if let Some(start) = start {
        run.arg("--start-from").arg(start);
    }
    let out = run.output().unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    serde_json::from_slice(&out.stdout).unwrap()
}

#[test]
fn two_chains_on_two_workers_equal_the_offline_chains() {
    let _serial = serial();
    let dir = tempfile::tempdir().unwrap();
    let config = ServerConfig {
        data_dir: dir.path().join("data"),
        port: free_port(),
        lease_seconds: 5.0,
        max_attempts: 3,
        log: dir.path().join("server.log"),
    };
    let server = Server::start(&config);
    let token = write_worker_token(dir.path());
    let log = dir.path().join("workers.log");
    let mut workers = Workers::new(&server.api.url, &token, &log);
    workers.spawn();
    workers.spawn();
    // Each chain's first point (the fastest, at gd 0.1) takes about 0.4 s, several of the
    // workers' 100 ms polls: the second worker leases the other chain's first point before the
    // first worker is free (at L = 16 every point took milliseconds and one worker, done at
    // once, sometimes took both chains).
    let base = json!({ "L": 64, "alpha": 0.3, "replicas": 2, "min_strain": 4, "max_strain": 8, "series_points": 20 });
    let sweep = server.api.submit(&json!({
        "name": "chains", "scene": "flow_curve", "base": base,
        "axes": { "gd": [0.03, 0.1, 0.01] }, "seeds": 2, "continue_along": "gd", "keep_state": true,
    }));
    server.api.wait_done(sweep, 300);
    let points = server.api.points(sweep);
    assert_eq!(points.len(), 6);
    let mut workers_seen = std::collections::HashSet::new();
    let mut last = None;
    for seed in [1, 2] {
        let mut chain: Vec<Value> = points
            .iter()
            .filter(|p| p["spec"]["seed"] == seed)
            .map(|p| server.api.point(p["id"].as_i64().unwrap()))
            .collect();
        chain.sort_by(|a, b| b["spec"]["gd"].as_f64().unwrap().total_cmp(&a["spec"]["gd"].as_f64().unwrap()));
        let mut start: Option<std::path::PathBuf> = None;
        for (k, point) in chain.iter().enumerate() {
            assert_eq!(point["status"], "done", "{point}");
            let after = if k > 0 { chain[k - 1]["id"].clone() } else { Value::Null };
            assert_eq!(point["after_point"], after, "down the rates: {point}");
            workers_seen.insert(point["worker"].as_str().unwrap().to_string());
            let end = dir.path().join(format!("seed{seed}-{k}.end"));
            let whole = offline(dir.path(), &point["spec"], start.as_deref(), &end);
            for field in ["scalars", "convergence", "warnings", "steps"] {
                assert_eq!(point["result"][field], whole[field], "seed {seed}, link {k}: {field}");
            }
            last = Some((point.clone(), start.clone()));
            start = Some(end);
        }
        eprintln!(
            "measured: chain of seed {seed}: sigma {:?} at gd {:?}, first runs {:?}",
            chain.iter().map(|p| p["result"]["scalars"][0]["value"].as_f64().unwrap()).collect::<Vec<_>>(),
            chain.iter().map(|p| p["spec"]["gd"].as_f64().unwrap()).collect::<Vec<_>>(),
            chain.iter().map(|p| p["spec"]["min_strain"].as_f64().unwrap()).collect::<Vec<_>>(),
        );
    }
    assert_eq!(workers_seen.len(), 2, "both workers ran points of the two chains: {workers_seen:?}");
    let states = config.data_dir.join("states");
    let left: Vec<String> = std::fs::read_dir(&states)
        .map(|d| {
            d.flatten().map(|e| e.file_name().to_string_lossy().into_owned()).filter(|n| n.ends_with(".end")).collect()
        })
        .unwrap_or_default();
    assert!(left.is_empty(), "no end state is kept once its chain is done: {left:?}");

    // The last point of a chain, extended: on from its final snapshot, as the extended point
    // run offline from the end state its chain started it from.
    let (point, start) = last.unwrap();
    let tighter = json!({ "target": { "sigma": "0.2%", "e1": "1%" }, "max_strain": 16 });
    let (status, asked) = server.api.post(&format!("/api/points/{}/extend", point["id"]), &tighter);
    assert_eq!(status, 201, "{asked}");
    let id = asked["point_id"].as_i64().unwrap();
    let extended = wait_for(300, "the extension", || Some(server.api.point(id)).filter(|p| p["status"] == "done"));
    let whole = offline(dir.path(), &extended["spec"], start.as_deref(), &dir.path().join("extended.end"));
    for field in ["scalars", "convergence", "warnings", "steps"] {
        assert_eq!(extended["result"][field], whole[field], "the extension's {field}");
    }
    let logs = std::fs::read_to_string(&log).unwrap();
    assert!(logs.contains("going on from the final snapshot"), "{logs}");
    eprintln!(
        "measured: extended from strain {} to {} (target sigma 0.2%), equal to the run from its start",
        point["result"]["convergence"]["run"], extended["result"]["convergence"]["run"]
    );
    assert!(server.terminate().success());
}
