//! Checkpoints through the service: a lattice point whose worker is killed (SIGKILL) twice and
//! stopped (SIGTERM) once while it runs finishes from the snapshots the server kept, with the
//! result of a run never interrupted; each kill loses less than a checkpoint interval of work.
//! Its sweep keeps the final state, which equals the uninterrupted run's byte for byte.

use std::time::{Duration, SystemTime, UNIX_EPOCH};

use serde_json::{json, Value};
use yieldsweep_systest::binaries::binaries;
use yieldsweep_systest::service::{write_worker_token, Server, ServerConfig, Workers};
use yieldsweep_systest::{free_port, lattice_steps_per_second, serial, wait_for};

/// Seconds between snapshots (`--checkpoint-minutes 0.01`).
const INTERVAL: f64 = 0.6;

/// About 12 s of one core on this machine (at `rate` steps per second): long enough to watch
/// the live series for 2 s, then for three interruptions.
fn point(rate: f64) -> Value {
    // The search runs a strain of 4 (or 8), the window the rest; a step is a strain of 0.001.
    let window = (12.0 * rate * 0.001 - 4.0).max(8.0).round();
    json!({ "model": "lattice", "L": 64, "gd": 0.1, "replicas": 2, "min_strain": 4,
            "max_strain": 8, "window_strain": window, "series_points": 100 })
}

fn now_ms() -> i64 {
    SystemTime::now().duration_since(UNIX_EPOCH).unwrap().as_millis() as i64
}

fn saved_at(point: &Value) -> i64 {
    point["snapshot"]["saved_at"].as_i64().unwrap_or(0)
}

/// The rows of the point's live series (`series.csv` without its header) and its phase.
fn live(server: &Server, id: i64) -> (usize, String) {
    let rows = server.api.get_text(&format!("/api/points/{id}/series.csv")).lines().count().saturating_sub(1);
    (rows, server.api.point(id)["phase"].as_str().unwrap_or_default().to_string())
}

/// While the point averages its window (one long phase), its live series grows: rows reach the
/// page as they are made, not when the phase ends.
fn live_rows_grow_within_the_window(server: &Server, id: i64) {
    let (first, _) = wait_for(120, "the window", || {
        let (rows, phase) = live(server, id);
        (phase == "window").then_some((rows, phase))
    });
    std::thread::sleep(Duration::from_secs(2));
    let (later, phase) = live(server, id);
    eprintln!("measured: live series rows in the window {first} -> {later} in 2 s (phase {phase})");
    assert!(phase != "window" || later > first, "the live series did not grow within the window: {first} -> {later}");
}

#[test]
fn a_point_killed_and_stopped_resumes_from_its_snapshots_bit_identical() {
    let _serial = serial();
    let rate = lattice_steps_per_second(2);
    let dir = tempfile::tempdir().unwrap();
    let config = ServerConfig {
        data_dir: dir.path().join("data"),
        port: free_port(),
        lease_seconds: 2.0,
        max_attempts: 10,
        log: dir.path().join("server.log"),
    };
    let server = Server::start(&config);
    let token = write_worker_token(dir.path());
    let log = dir.path().join("workers.log");
    let mut workers = Workers::new(&server.api.url, &token, &log).with_args(&["--checkpoint-minutes", "0.01"]);
    workers.spawn();
    let sweep = server
        .api
        .submit(&json!({ "name": "checkpoints", "base": point(rate), "axes": { "alpha": [0.3] }, "keep_state": true }));
    let id = server.api.points(sweep)[0]["id"].as_i64().unwrap();
    live_rows_grow_within_the_window(&server, id);
    let mut last = 0;
    for interruption in ["SIGKILL", "SIGKILL", "SIGTERM"] {
        let p = wait_for(120, "a new snapshot", || {
            let p = server.api.point(id);
            assert_ne!(p["status"], "done", "the point finished before the {interruption}");
            (saved_at(&p) > last).then_some(p)
        });
        std::thread::sleep(Duration::from_secs_f64(0.4 * INTERVAL));
        if interruption == "SIGKILL" {
            workers.kill(0);
            let killed_at = now_ms();
            let kept = server.api.point(id);
            let lost = (killed_at - saved_at(&kept)) as f64 / 1000.0;
            eprintln!(
                "measured: SIGKILL at step {} of the snapshot kept lost {lost:.2} s of work (interval {INTERVAL} s)",
                kept["snapshot"]["steps"]
            );
            assert!(lost < INTERVAL + 1.0, "a kill lost {lost:.2} s");
        } else {
            let before = saved_at(&server.api.point(id));
            assert!(workers.terminate(0).success(), "a worker stopped by SIGTERM exits 0");
            let stopped = server.api.point(id);
            assert_eq!(stopped["status"], "queued", "released: {stopped}");
            assert!(saved_at(&stopped) > before, "a last snapshot before the release: {stopped}");
            eprintln!("measured: SIGTERM left a snapshot at step {}", stopped["snapshot"]["steps"]);
        }
        last = saved_at(&server.api.point(id));
        assert!(p["snapshot"]["bytes"].as_i64().unwrap() > 0);
        workers.spawn();
    }
    server.api.wait_done(sweep, 300);
    let done = server.api.point(id);
    assert_eq!(done["resumes"], 3, "{done}");
    assert!(done["snapshot"].is_null(), "a done point's snapshot is forgotten: {done}");
    assert!(!config.data_dir.join("snapshots").join(format!("{id}.snap")).exists());
    let logs = std::fs::read_to_string(&log).unwrap();
    assert_eq!(logs.matches("resuming from its snapshot").count(), 3, "{logs}");

    // The same point, uninterrupted, offline.
    let spec = dir.path().join("point.json");
    std::fs::write(&spec, done["spec"].to_string()).unwrap();
    let state = dir.path().join("state.npz");
    let out = std::process::Command::new(&binaries().worker)
        .args(["run", "--quiet", "--state"])
        .arg(&state)
        .arg(&spec)
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let whole: Value = serde_json::from_slice(&out.stdout).unwrap();
    for field in ["scalars", "convergence", "warnings", "steps"] {
        assert_eq!(done["result"][field], whole[field], "{field} differs from the uninterrupted run");
    }
    let series = server.api.get_text(&format!("/api/points/{id}/series.csv"));
    assert_eq!(series.lines().count(), whole["series"]["rows"].as_u64().unwrap() as usize + 1, "{series}");
    let kept = server.api.get_bytes(done["state"]["url"].as_str().expect("the final state is kept"));
    assert!(kept == std::fs::read(&state).unwrap(), "the final state differs from the uninterrupted run's");
    eprintln!("measured: the final state ({} bytes) equals the uninterrupted run's", kept.len());
    assert!(server.terminate().success());
}
