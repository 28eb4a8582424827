//! Sweep throughput of 1 against 2 local workers, end to end through the service (`scripts/
//! bench-throughput`, and a part of `bench-report`).
//!
//! For each worker count, starts `yieldsweep-server` on a fresh data directory with that many
//! local workers, submits the same sweep (lattice flow points, L = 64: seconds each, so leasing
//! and reporting overheads are counted but do not dominate), and times it from submission until
//! every point is done. The two configurations alternate for `repeats` rounds (a shared machine's
//! load drifts).

use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use anyhow::{bail, Context, Result};
use serde_json::{json, Value};

use crate::service::{self, Service};
use crate::workspace;

/// The default sweep: points (seeds) and rounds.
pub const POINTS: usize = 12;
pub const REPEATS: usize = 3;

fn base() -> Value {
    json!({"L": 64, "alpha": 0.2, "gd": 0.1, "transient_strain": 1.0, "window_strain": 8.0, "series_points": 50})
}

fn median(v: &[f64]) -> f64 {
    let mut v = v.to_vec();
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

/// Median wall time of one of the sweep's points run offline (`yieldsweep-worker run`).
fn offline_seconds(repeats: usize) -> Result<f64> {
    let mut point = base();
    point["scene"] = json!("flow_curve");
    point["seed"] = json!(1);
    let file = std::env::temp_dir().join(format!("yieldsweep-throughput-{}.json", std::process::id()));
    std::fs::write(&file, point.to_string()).with_context(|| format!("writing {}", file.display()))?;
    let mut times = Vec::new();
    for _ in 0..repeats {
        let start = Instant::now();
        let status = Command::new(workspace::target_dir().join("release/yieldsweep-worker"))
            .arg("run")
            .arg(&file)
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .status()
            .context("running yieldsweep-worker")?;
        if !status.success() {
            bail!("yieldsweep-worker run failed ({status})");
        }
        times.push(start.elapsed().as_secs_f64());
    }
    let _ = std::fs::remove_file(&file);
    Ok(median(&times))
}

/// Seconds from submission until every one of `points` seeds is done, on `workers` workers.
fn run_sweep(workers: usize, points: usize) -> Result<f64> {
    let server = Service::start(workers, "yieldsweep-throughput-", Stdio::null())?;
    let spec = json!({
        "name": format!("throughput, {workers} workers"),
        "scene": "flow_curve",
        "base": base(),
        "axes": {},
        "seeds": points,
    });
    let start = Instant::now();
    let id = server.json("/api/sweeps", Some(&spec))?["id"].as_i64().context("no sweep id in the answer")?;
    let summary = loop {
        let s = server.json(&format!("/api/sweeps/{id}"), None)?;
        if matches!(s["status"].as_str(), Some("done" | "failed" | "cancelled")) {
            break s;
        }
        std::thread::sleep(Duration::from_millis(200));
    };
    let elapsed = start.elapsed().as_secs_f64();
    if summary["counts"]["done"].as_u64() != Some(points as u64) {
        bail!("sweep ended {} with counts {}", summary["status"], summary["counts"]);
    }
    Ok(elapsed)
}

/// One JSON object per worker count (`workers`, `points`, median `seconds`, `all_seconds`,
/// `points_per_second`), then `offline_seconds_per_point`, then `speedup_2_vs_1`.
pub fn measure(points: usize, repeats: usize) -> Result<Vec<Value>> {
    service::build()?;
    let mut samples = [Vec::new(), Vec::new()];
    for _ in 0..repeats {
        for (i, workers) in [1, 2].into_iter().enumerate() {
            samples[i].push(run_sweep(workers, points)?);
        }
    }
    let times = [median(&samples[0]), median(&samples[1])];
    let mut out: Vec<Value> = (0..2)
        .map(|i| {
            json!({"workers": i + 1, "points": points, "seconds": times[i], "all_seconds": samples[i],
                   "points_per_second": points as f64 / times[i]})
        })
        .collect();
    out.push(json!({"offline_seconds_per_point": offline_seconds(repeats)?}));
    out.push(json!({"speedup_2_vs_1": times[0] / times[1]}));
    Ok(out)
}
