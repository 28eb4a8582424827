//! `yieldsweep-worker work --server URL`: lease points from a server, run them, report back.
//!
//! The worker is stateless and can die at any moment: the server owns every point, and a point
//! whose lease is not renewed goes back to the queue. The solver runs on a plain thread; this
//! thread sends heartbeats (progress and new series rows) every `heartbeat_ms`, and stops the
//! run when the server refuses a heartbeat (lease lost, point cancelled) or on SIGTERM/SIGINT,
//! when it releases the point and exits 0. Every request carries the server's worker token as
//! `Authorization: Bearer` (`--token`, or `--token-file`, e.g. the server's `data/worker.token`).

use std::io::Read;
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::thread;
use std::time::{Duration, Instant};

use anyhow::{Context, Result};
use serde::Deserialize;
use serde_json::{json, Value};
use yieldsweep_core::observe::{Observer, Progress, SeriesRow};
use yieldsweep_core::run::RunError;
use yieldsweep_core::spec::PointSpec;
use yieldsweep_core::SOLVER_VERSION;

#[derive(Debug, clap::Args)]
pub struct WorkArgs {
    /// The server's base URL, e.g. http://127.0.0.1:8080.
    #[arg(long, env = "YIELDSWEEP_SERVER")]
    server: String,
    /// Name shown by the server for this worker (default: HOST:PID).
    #[arg(long, env = "YIELDSWEEP_WORKER_NAME")]
    name: Option<String>,
    /// Milliseconds between lease requests while the queue is empty.
    #[arg(long, env = "YIELDSWEEP_POLL_MS", default_value_t = 1000)]
    poll_ms: u64,
    /// Exit when stdin reaches end of file (used by a server that spawns local workers, so they
    /// die with it).
    #[arg(long)]
    exit_with_stdin: bool,
    /// Exit after this many seconds without a point to run (0: never), for batch jobs.
    #[arg(long, env = "YIELDSWEEP_IDLE_EXIT", default_value_t = 0)]
    idle_exit: u64,
    /// The server's worker token (its `<data-dir>/worker.token`). Wins over --token-file.
    #[arg(long, env = "YIELDSWEEP_WORKER_TOKEN", hide_env_values = true)]
    token: Option<String>,
    /// A file holding the worker token, e.g. the server's `data/worker.token`.
    #[arg(long, env = "YIELDSWEEP_WORKER_TOKEN_FILE")]
    token_file: Option<PathBuf>,
}

impl WorkArgs {
    /// The `Authorization` header value of every request.
    fn authorization(&self) -> Result<String> {
        let token = match (&self.token, &self.token_file) {
            (Some(t), _) => t.trim().to_string(),
            (None, Some(path)) => std::fs::read_to_string(path)
                .with_context(|| format!("reading the worker token from {}", path.display()))?
                .trim()
                .to_string(),
            (None, None) => anyhow::bail!(
                "the server needs its worker token: pass --token-file PATH (the server's data/worker.token), \
                 --token, or YIELDSWEEP_WORKER_TOKEN(_FILE)"
            ),
        };
        anyhow::ensure!(!token.is_empty(), "the worker token is empty");
        Ok(format!("Bearer {token}"))
    }
}

#[derive(Debug, Deserialize)]
struct Lease {
    point_id: i64,
    lease_id: String,
    spec: PointSpec,
    heartbeat_ms: u64,
}

/// What the solver thread shares with the heartbeat loop.
#[derive(Debug, Default)]
struct Shared {
    progress: f64,
    phase: &'static str,
    rows: Vec<SeriesRow>,
}

struct LeaseObserver {
    shared: Arc<Mutex<Shared>>,
    stop: Arc<AtomicBool>,
}

impl Observer for LeaseObserver {
    fn progress(&mut self, p: &Progress) {
        let mut s = self.shared.lock().expect("lock");
        s.progress = p.fraction;
        s.phase = p.phase;
    }
    fn series_row(&mut self, row: &SeriesRow) {
        self.shared.lock().expect("lock").rows.push(*row);
    }
    fn cancelled(&mut self) -> bool {
        self.stop.load(Ordering::Relaxed)
    }
}

/// The server's answer to a report.
enum Reply {
    Ok(Option<Value>),
    /// The server refused the report (lease lost or point gone): stop working on the point.
    Refused(u16, String),
}

struct Client {
    agent: ureq::Agent,
    base: String,
    authorization: String,
}

impl Client {
    fn post(&self, path: &str, body: &Value) -> Result<Reply> {
        let url = format!("{}{path}", self.base);
        match self.agent.post(&url).set("Authorization", &self.authorization).send_json(body) {
            Ok(r) if r.status() == 204 => Ok(Reply::Ok(None)),
            Ok(r) => Ok(Reply::Ok(Some(r.into_json().with_context(|| format!("reading the reply of {url}"))?))),
            Err(ureq::Error::Status(code, r)) if (400..500).contains(&code) => {
                Ok(Reply::Refused(code, r.into_string().unwrap_or_default()))
            }
            Err(e) => Err(anyhow::Error::from(e).context(format!("POST {url}"))),
        }
    }

    /// Posts until the server answers (it may be restarting), for at most `patience`.
    fn post_patiently(&self, path: &str, body: &Value, patience: Duration) -> Result<Reply> {
        let start = Instant::now();
        loop {
            match self.post(path, body) {
                Ok(reply) => return Ok(reply),
                Err(e) if start.elapsed() < patience => {
                    eprintln!("worker: {e:#}; retrying");
                    thread::sleep(Duration::from_millis(500));
                }
                Err(e) => return Err(e),
            }
        }
    }
}

fn default_name() -> String {
    let host = std::fs::read_to_string("/etc/hostname")
        .ok()
        .map(|h| h.trim().to_string())
        .filter(|h| !h.is_empty())
        .or_else(|| std::env::var("HOSTNAME").ok())
        .unwrap_or_else(|| "worker".into());
    format!("{host}:{}", std::process::id())
}

/// Blocks until stdin reaches end of file (or fails for good); says which.
fn stdin_closed() -> String {
    let mut stdin = std::io::stdin();
    let mut buf = [0u8; 256];
    loop {
        match stdin.read(&mut buf) {
            Ok(0) => return "closed".into(),
            Ok(_) => {}
            // A pipe its parent made non-blocking: poll it.
            Err(e) if matches!(e.kind(), std::io::ErrorKind::WouldBlock | std::io::ErrorKind::Interrupted) => {
                thread::sleep(Duration::from_millis(200));
            }
            Err(e) => return format!("failed: {e}"),
        }
    }
}

/// Sleeps `total` in small steps, returning early when `stop` is set.
fn nap(total: Duration, stop: &AtomicBool) {
    let until = Instant::now() + total;
    while Instant::now() < until && !stop.load(Ordering::Relaxed) {
        thread::sleep(Duration::from_millis(50).min(until.saturating_duration_since(Instant::now())));
    }
}

pub fn work(args: &WorkArgs) -> Result<()> {
    let stop = Arc::new(AtomicBool::new(false));
    for signal in [signal_hook::consts::SIGTERM, signal_hook::consts::SIGINT] {
        signal_hook::flag::register(signal, Arc::clone(&stop)).context("installing signal handlers")?;
    }
    if args.exit_with_stdin {
        let stop = Arc::clone(&stop);
        thread::spawn(move || {
            let reason = stdin_closed();
            eprintln!("worker: stdin {reason}; stopping");
            stop.store(true, Ordering::Relaxed);
        });
    }
    let client = Client {
        agent: ureq::AgentBuilder::new()
            .timeout_connect(Duration::from_secs(5))
            .timeout(Duration::from_secs(300))
            .build(),
        base: args.server.trim_end_matches('/').to_string(),
        authorization: args.authorization()?,
    };
    let name = args.name.clone().unwrap_or_else(default_name);
    let request = json!({ "worker": name, "solver_version": SOLVER_VERSION });
    eprintln!("worker {name}: serving {}", client.base);
    let mut idle_since = Instant::now();
    while !stop.load(Ordering::Relaxed) {
        match client.post("/api/worker/lease", &request) {
            Ok(Reply::Ok(Some(v))) => {
                let lease: Lease = serde_json::from_value(v).context("reading a lease")?;
                run_leased(&client, lease, &stop)?;
                idle_since = Instant::now();
            }
            Ok(Reply::Ok(None)) => {
                if args.idle_exit > 0 && idle_since.elapsed() >= Duration::from_secs(args.idle_exit) {
                    eprintln!("worker {name}: idle for {} s; exiting", args.idle_exit);
                    break;
                }
                nap(Duration::from_millis(args.poll_ms), &stop);
            }
            Ok(Reply::Refused(401, body)) => {
                anyhow::bail!("the server refused the worker token (401): {body}; pass its data/worker.token")
            }
            Ok(Reply::Refused(code, body)) => anyhow::bail!("the server refused to lease ({code}): {body}"),
            Err(e) => {
                eprintln!("worker {name}: {e:#}; retrying");
                nap(Duration::from_millis(args.poll_ms.max(500)), &stop);
            }
        }
    }
    eprintln!("worker {name}: stopped");
    Ok(())
}

/// Runs one leased point to its end: result, failure, release (on stop) or abandonment (lease lost).
fn run_leased(client: &Client, lease: Lease, stop: &Arc<AtomicBool>) -> Result<()> {
    let shared = Arc::new(Mutex::new(Shared::default()));
    // Set on SIGTERM (via `stop`) or when the server refuses a heartbeat.
    let halt = Arc::new(AtomicBool::new(false));
    let solver = {
        let mut observer = LeaseObserver { shared: Arc::clone(&shared), stop: Arc::clone(&halt) };
        let spec = lease.spec.clone();
        thread::spawn(move || yieldsweep_core::run::run_point(&spec, &mut observer))
    };
    let point = format!("/api/worker/points/{}", lease.point_id);
    let every = Duration::from_millis(lease.heartbeat_ms.max(50));
    let mut next_beat = Instant::now() + every;
    let mut lost = false;
    while !solver.is_finished() {
        thread::sleep(Duration::from_millis(20));
        if stop.load(Ordering::Relaxed) {
            halt.store(true, Ordering::Relaxed);
        }
        if Instant::now() < next_beat || halt.load(Ordering::Relaxed) {
            continue;
        }
        next_beat = Instant::now() + every;
        let (progress, phase, rows) = {
            let mut s = shared.lock().expect("lock");
            (s.progress, s.phase, std::mem::take(&mut s.rows))
        };
        let body = json!({ "lease_id": lease.lease_id, "progress": progress, "phase": phase, "series": rows });
        match client.post(&format!("{point}/heartbeat"), &body) {
            Ok(Reply::Ok(_)) => {}
            Ok(Reply::Refused(code, why)) => {
                eprintln!("worker: heartbeat for point {} refused ({code}): {why}; abandoning it", lease.point_id);
                lost = true;
                halt.store(true, Ordering::Relaxed);
            }
            // The server may be restarting: keep the rows for the next heartbeat.
            Err(e) => {
                eprintln!("worker: {e:#}");
                shared.lock().expect("lock").rows.splice(0..0, rows);
            }
        }
    }
    let outcome = solver.join().map_err(|_| anyhow::anyhow!("the solver thread panicked"))?;
    if lost {
        return Ok(());
    }
    let patience = Duration::from_millis(lease.heartbeat_ms * 3);
    let (path, body) = match outcome {
        Ok(outcome) => ("result", json!({ "lease_id": lease.lease_id, "outcome": outcome })),
        Err(RunError::Cancelled { .. }) => ("release", json!({ "lease_id": lease.lease_id })),
        Err(e) => ("failure", json!({ "lease_id": lease.lease_id, "reason": e.to_string() })),
    };
    match client.post_patiently(&format!("{point}/{path}"), &body, patience) {
        Ok(Reply::Ok(_)) => eprintln!("worker: point {}: {path} sent", lease.point_id),
        Ok(Reply::Refused(code, why)) => eprintln!("worker: point {}: {path} refused ({code}): {why}", lease.point_id),
        Err(e) => eprintln!("worker: point {}: {path} not delivered: {e:#}", lease.point_id),
    }
    Ok(())
}
