//! Soak: a 100-point sweep while a worker is killed with SIGKILL every batch time or so (and a
//! replacement started) and the server is killed and restarted once on the same data directory.
//! Every point is done exactly once, and the results are bit-identical to an undisturbed run of
//! the same sweep on a fresh data directory.

use std::collections::BTreeMap;
use std::path::Path;
use std::time::{Duration, Instant};

use rand::{Rng, SeedableRng};
use serde_json::Value;
use yieldsweep_systest::service::{undisturbed_run, write_worker_token, Server, ServerConfig, Workers};
use yieldsweep_systest::{free_port, serial};

use crate::one_site_sweep;

const POINTS: i64 = 100;
const WORKERS: usize = 2;

/// One-site points a worker batches. A batch's points progress together and finish together, so
/// a killed worker loses its whole batch; with 4 lanes rather than the default 16 each worker runs
/// about 12 batches in the sweep, enough for kills spaced by a batch time to hit many mid-run.
const BATCH: u32 = 4;

/// 10 alphas x 10 seeds: the undisturbed run takes about 65 s on two cores.
fn soak_sweep() -> Value {
    let alphas: Vec<f64> = (0..10).map(|i| f64::from(i) * 0.05).collect();
    one_site_sweep("soak", &alphas, 10, 60.0)
}

fn config(dir: &Path) -> ServerConfig {
    ServerConfig {
        data_dir: dir.join("data"),
        port: free_port(),
        lease_seconds: 2.0,
        // Kills may hit one point several times; it must not fail for it.
        max_attempts: 100,
        log: dir.join("server.log"),
    }
}

/// How long one worker's batch took in the undisturbed run. Kills are spaced by this, not by a
/// fixed time: on a loaded machine (CI measured 70 s for the undisturbed run, three times an idle
/// one) a kill every couple of seconds left no batch time to finish and the soak starved.
fn batch_time(undisturbed: Duration) -> Duration {
    undisturbed.mul_f64(WORKERS as f64 * f64::from(BATCH) / POINTS as f64)
}

/// How many times each point's result was accepted, from the workers' logs ("point N: result sent").
pub(crate) fn accepted_results(log: &Path) -> BTreeMap<i64, usize> {
    let mut counts = BTreeMap::new();
    for line in std::fs::read_to_string(log).unwrap().lines() {
        if let Some(id) = line.strip_prefix("worker: point ").and_then(|l| l.strip_suffix(": result sent")) {
            *counts.entry(id.parse().unwrap()).or_insert(0) += 1;
        }
    }
    counts
}

#[test]
fn soak_killed_workers_and_a_restarted_server_change_no_result() {
    let _serial = serial();
    let (reference, undisturbed) = undisturbed_run(config, &soak_sweep(), WORKERS, Some(BATCH), 240);
    let batch = batch_time(undisturbed);
    // Each worker is killed about every 2 batches on average: most batches finish, some are hit.
    let between_kills = batch.max(Duration::from_millis(700));
    let deadline = Duration::from_secs(300).max(undisturbed * 8);

    let dir = tempfile::tempdir().unwrap();
    let config = config(dir.path());
    let mut server = Server::start(&config);
    let token = write_worker_token(dir.path());
    let log = dir.path().join("workers.log");
    let mut workers = Workers::new(&server.api.url, &token, &log).with_batch(BATCH);
    for _ in 0..WORKERS {
        workers.spawn();
    }
    let started = Instant::now();
    let sweep = server.api.submit(&soak_sweep());
    let mut rng = rand::rngs::StdRng::seed_from_u64(20);
    let (mut kills, mut restarted_at) = (0, None);
    loop {
        std::thread::sleep(between_kills.mul_f64(rng.gen_range(0.6..1.6)));
        let summary = server.api.sweep(sweep);
        if summary["status"] == "done" {
            break;
        }
        assert!(
            started.elapsed() < deadline,
            "the soak did not finish in {:.0} s (kills {:.1}-{:.1} s apart): {summary}",
            deadline.as_secs_f64(),
            0.6 * between_kills.as_secs_f64(),
            1.6 * between_kills.as_secs_f64()
        );
        let victim = rng.gen_range(0..workers.len());
        workers.kill(victim);
        workers.spawn();
        kills += 1;
        let done = summary["counts"]["done"].as_i64().unwrap_or(0);
        if restarted_at.is_none() && done >= POINTS * 2 / 5 {
            server.kill();
            server = Server::start(&config);
            restarted_at = Some(done);
        }
    }
    let elapsed = started.elapsed().as_secs_f64();
    drop(workers);
    let restarted_at = restarted_at.expect("the server was restarted mid-sweep");

    let summary = server.api.sweep(sweep);
    assert_eq!(
        (summary["counts"]["total"].as_i64(), summary["counts"]["done"].as_i64()),
        (Some(POINTS), Some(POINTS)),
        "{summary}"
    );
    let results = server.api.results(sweep);
    let mut ids = results.column("point_id");
    ids.sort_unstable();
    ids.dedup();
    assert_eq!((results.rows.len(), ids.len()), (POINTS as usize, POINTS as usize), "one row per point");
    assert!(results.column("status").iter().all(|s| *s == "done"));
    let attempts: Vec<i64> = results.column("attempts").iter().map(|a| a.parse().unwrap()).collect();
    let accepted = accepted_results(&log);
    let twice: Vec<_> = accepted.iter().filter(|(_, n)| **n > 1).collect();
    assert!(twice.is_empty(), "results accepted more than once: {twice:?}");
    eprintln!(
        "soak: {POINTS} points in {elapsed:.1} s, {kills} workers killed, server killed and restarted at \
         {restarted_at} done; attempts {} in all, at most {} on one point; the workers' logs show one \
         accepted result for {} points and two for none",
        attempts.iter().sum::<i64>(),
        attempts.iter().max().unwrap(),
        accepted.len()
    );
    assert!(kills >= 5, "the soak killed {kills} workers");
    assert!(attempts.iter().sum::<i64>() >= 1, "no kill hit a point mid-run");

    // Bit-identical: every cell as printed (shortest round-trip form) but the attempts, and when
    // and how long each run took.
    let varying = ["attempts", "wall_seconds", "finished_at"];
    let (disturbed, undisturbed) = (results.without(&varying), reference.without(&varying));
    assert_eq!(disturbed.header, undisturbed.header);
    for (a, b) in disturbed.rows.iter().zip(&undisturbed.rows) {
        assert_eq!(a, b, "a result differs from the undisturbed run's");
    }
    assert_eq!(disturbed.rows.len(), undisturbed.rows.len());
    eprintln!(
        "soak: results.csv identical to the undisturbed run's in all {} rows x {} columns (attempts and times aside)",
        disturbed.rows.len(),
        disturbed.header.len()
    );
    assert!(server.terminate().success());
}
