//! Chaos: a 40-point lattice sweep on 2 workers with 3 s leases and the default 3 attempts, while
//! 20 kill -9s land about a second apart: 5 of a worker (a replacement started), 15 of the server
//! with both its workers (as local workers die with their server), restarted on the same data
//! directory. No point may fail for it: an expiry caused by a dead server never spends an
//! attempt, nor does a dead worker's when its point got further than where its last worker died.
//! Every point is done exactly once, and the results are bit-identical to an undisturbed run.

use std::path::Path;
use std::time::{Duration, Instant};

use rand::{Rng, SeedableRng};
use serde_json::{json, Value};
use yieldsweep_systest::service::{undisturbed_run, write_worker_token, Server, ServerConfig, Table, Workers};
use yieldsweep_systest::{free_port, lattice_steps_per_second, serial};

use crate::soak::accepted_results;

const POINTS: usize = 40;
const WORKERS: usize = 2;
const KILLS: usize = 20;
/// Every this-many-th kill is of a worker; the others are of the server and its workers.
const WORKER_KILL_EVERY: usize = 4;

/// 10 alphas x 4 seeds of a small lattice, sized from `rate`, the steps per second of an L = 64
/// lattice: the undisturbed run took 72-88 s on 2 workers of the development machine (about 4 s
/// a point), long enough that the kills catch points mid-run.
fn chaos_sweep(rate: f64) -> Value {
    // A step is a strain of 0.001 (gd 0.1, dt 0.01).
    let window = (1.5 * 4.0 * rate * 0.001 - 1.0).max(2.0).round();
    let alphas: Vec<f64> = (0..10).map(|i| f64::from(i) * 0.05).collect();
    json!({
        "name": "chaos",
        "base": { "model": "lattice", "L": 32, "gd": 0.1, "replicas": 1, "transient_strain": 1,
                  "window_strain": window, "series_points": 20 },
        "axes": { "alpha": alphas },
        "seeds": 4,
    })
}

fn config(dir: &Path) -> ServerConfig {
    ServerConfig {
        data_dir: dir.join("data"),
        port: free_port(),
        lease_seconds: 3.0,
        max_attempts: 3,
        log: dir.join("server.log"),
    }
}

fn spawn_workers(url: &str, token: &Path, log: &Path) -> Workers {
    let mut workers = Workers::new(url, token, log);
    for _ in 0..WORKERS {
        workers.spawn();
    }
    workers
}

#[test]
fn chaos_twenty_kills_fail_no_point_and_change_no_result() {
    let _serial = serial();
    let sweep = chaos_sweep(lattice_steps_per_second(1));
    let (reference, undisturbed) = undisturbed_run(config, &sweep, WORKERS, None, 600);

    let dir = tempfile::tempdir().unwrap();
    let config = config(dir.path());
    let mut server = Server::start(&config);
    let token = write_worker_token(dir.path());
    let log = dir.path().join("workers.log");
    let mut workers = spawn_workers(&server.api.url, &token, &log);
    let started = Instant::now();
    let id = server.api.submit(&sweep);
    let mut rng = rand::rngs::StdRng::seed_from_u64(31);
    let (mut worker_kills, mut server_kills) = (0, 0);
    for kill in 1..=KILLS {
        std::thread::sleep(Duration::from_millis(rng.gen_range(700..1300)));
        if kill % WORKER_KILL_EVERY == 0 {
            let victim = rng.gen_range(0..workers.len());
            workers.kill(victim);
            workers.spawn();
            worker_kills += 1;
        } else {
            // Killed first, so that no worker reports to the new server before its lease is lost.
            while !workers.is_empty() {
                workers.kill(0);
            }
            server.kill();
            server = Server::start(&config);
            workers = spawn_workers(&server.api.url, &token, &log);
            server_kills += 1;
        }
    }
    let chaos = started.elapsed().as_secs_f64();
    let summary = server.api.wait_done(id, 600);
    let elapsed = started.elapsed().as_secs_f64();
    drop(workers);

    let results = server.api.results(id);
    let statuses = results.column("status");
    let failed: Vec<_> = results.rows.iter().filter(|r| r[1] != "done").collect();
    let attempts: Vec<i64> = results.column("attempts").iter().map(|a| a.parse().unwrap()).collect();
    let endings = lease_endings(&server, &results);
    eprintln!(
        "chaos: {POINTS} points in {elapsed:.1} s ({worker_kills} workers and {server_kills} times the server killed \
         in {chaos:.1} s; undisturbed {:.1} s): {} done, {} failed; attempts spent {} in all, at most {} on one \
         point; lease endings {endings}",
        undisturbed.as_secs_f64(),
        statuses.iter().filter(|s| **s == "done").count(),
        failed.len(),
        attempts.iter().sum::<i64>(),
        attempts.iter().max().unwrap(),
    );
    assert_eq!(summary["counts"]["done"].as_i64(), Some(POINTS as i64), "{summary}; not done: {failed:?}");
    let mut ids = results.column("point_id");
    ids.sort_unstable();
    ids.dedup();
    assert_eq!((results.rows.len(), ids.len()), (POINTS, POINTS), "one row per point");
    // A worker killed between its result's reply and its log line logs none: at most once each.
    let accepted = accepted_results(&log);
    let twice: Vec<_> = accepted.iter().filter(|(_, n)| **n > 1).collect();
    assert!(twice.is_empty(), "results accepted more than once: {twice:?}");

    // Bit-identical: every cell as printed but the attempts, and when and how long each run took.
    let varying = ["attempts", "wall_seconds", "finished_at"];
    let (disturbed, undisturbed) = (results.without(&varying), reference.without(&varying));
    assert_eq!(disturbed.header, undisturbed.header);
    assert_eq!(disturbed.rows.len(), undisturbed.rows.len());
    for (a, b) in disturbed.rows.iter().zip(&undisturbed.rows) {
        assert_eq!(a, b, "a result differs from the undisturbed run's");
    }
    eprintln!(
        "chaos: results.csv identical to the undisturbed run's in all {} rows x {} columns (attempts and times aside)",
        disturbed.rows.len(),
        disturbed.header.len()
    );
    assert!(server.terminate().success());
}

/// How the sweep's leases ended, counted by ending (`GET /api/points/{id}`'s `leases`), and how
/// many of them spent an attempt.
fn lease_endings(server: &Server, results: &Table) -> Value {
    let mut counts = serde_json::Map::new();
    let mut spent = 0;
    for id in results.column("point_id") {
        for lease in server.api.point(id.parse().unwrap())["leases"].as_array().cloned().unwrap_or_default() {
            let ending = lease["ending"].as_str().unwrap_or("?").to_string();
            let n = counts.get(&ending).and_then(Value::as_i64).unwrap_or(0);
            counts.insert(ending, json!(n + 1));
            spent += i64::from(lease["spent"] == true);
        }
    }
    counts.insert("spent".into(), json!(spent));
    Value::Object(counts)
}
