//! `yieldsweep-worker work --server URL`: lease points from a server, run them, report back.
//!
//! The worker is stateless and can die at any moment: the server owns every point, and a point
//! whose lease is not renewed goes back to the queue. The solver runs on a plain thread; this
//! thread sends heartbeats (progress and new series rows) every `heartbeat_ms`, and stops the
//! run when the server refuses a heartbeat (lease lost, point cancelled) or on SIGTERM/SIGINT,
//! when it releases the point and exits 0.
//!
//! One-site points are batched: with `--batch N` (16 by default) the worker leases up to N of
//! them and runs them as the lanes of one vectorised batch (`yieldsweep_core::run::batch`),
//! leasing more as lanes free up. Each point keeps its own lease, heartbeats, progress,
//! cancellation and report, exactly as a point run alone; its result is bit for bit the same.
//! Lattice points are never batched. Every request carries the server's worker token as
//! `Authorization: Bearer` (`--token`, or `--token-file`, e.g. the server's `data/worker.token`).
//!
//! A point run alone uploads a snapshot of its state every `--checkpoint-minutes` and, on
//! SIGTERM, one more before it releases the point; a lease of a point with a snapshot resumes
//! from it (`yieldsweep_core::run::run_point_from`), with the result of a run never stopped.
//! Each result goes with its provenance (`provenance.rs`): build, machine, wall time (from the
//! point's lease; a batched point's share of its batch's time), site-steps.
//!
//! What a running point's page shows never goes back: the progress a lease reports is
//! monotone ([`Monotone`]), and a snapshot says how many series rows came before it, so that a
//! lease resumed from it keeps those (`SnapshotQuery::series_rows`).

use std::collections::HashMap;
use std::io::Read;
use std::num::NonZeroUsize;
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc;
use std::sync::{Arc, Mutex};
use std::thread;
use std::time::{Duration, Instant};

use anyhow::{Context, Result};
use serde::Serialize;
use serde_json::Value;
use yieldsweep_core::lattice::Parallelism;
use yieldsweep_core::npy::Array;
use yieldsweep_core::observe::{Checkpoint, Observer, Progress, SeriesRow};
use yieldsweep_core::outcome::Outcome;
use yieldsweep_core::run::batch::{run_batch, Job, Source};
use yieldsweep_core::run::RunError;
use yieldsweep_core::spec::{ModelKind, NormalizedPoint};
use yieldsweep_core::SOLVER_VERSION;
use yieldsweep_protocol::{
    FailureReport, Heartbeat, Lease, LeaseQuery, LeaseReply, LeaseRequest, Release, ResultReport, SnapshotQuery,
    MAX_BATCH,
};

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
    /// One-site points run at once as one vectorised batch (1 to 1024; 1: one point at a time).
    /// Each keeps its own lease and result, identical to a run alone. Lattice points run alone.
    #[arg(long, env = "YIELDSWEEP_WORKER_BATCH", default_value_t = 16,
          value_parser = clap::value_parser!(u32).range(1..=i64::from(MAX_BATCH)))]
    batch: u32,
    /// Minutes between the snapshots a point run alone uploads (0.01 to 1440); a shorter point
    /// takes none. One more is taken on SIGTERM, before the point is released.
    #[arg(long, env = "YIELDSWEEP_CHECKPOINT_MINUTES", default_value_t = 5.0,
          value_parser = crate::offline::checkpoint_minutes)]
    checkpoint_minutes: f64,
    #[command(flatten)]
    threads: crate::Threads,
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

/// When a point run alone takes its snapshots, and where it leaves them for the upload.
struct Snapshots {
    every: Duration,
    last: Instant,
    /// The newest snapshot not yet uploaded, with the series rows emitted before it.
    slot: Arc<Mutex<Option<(Checkpoint, u64)>>>,
    /// SIGTERM (or SIGINT) came: take one more snapshot, then stop.
    stop: Arc<AtomicBool>,
    stop_seen: Option<Instant>,
    /// The run asked for checkpoints (its scene can be resumed).
    polled: bool,
    /// The snapshot after the stop is taken.
    last_taken: bool,
}

/// How long a stopping run waits for its last snapshot before it stops without.
const LAST_SNAPSHOT_WAIT: Duration = Duration::from_secs(10);

impl Snapshots {
    fn stopping(&mut self) -> bool {
        let stop = self.stop.load(Ordering::Relaxed);
        if stop && self.stop_seen.is_none() {
            self.stop_seen = Some(Instant::now());
        }
        stop
    }

    /// Whether a stopping run should wait for its last snapshot.
    fn waiting(&mut self) -> bool {
        self.stopping()
            && self.polled
            && !self.last_taken
            && self.stop_seen.is_some_and(|at| at.elapsed() < LAST_SNAPSHOT_WAIT)
    }
}

/// What the solver thread shares with the heartbeat loop.
#[derive(Debug, Default)]
struct Shared {
    progress: Monotone,
    phase: &'static str,
    rows: Vec<SeriesRow>,
    /// Series rows the point's runs emitted, those of the runs it resumed from included.
    emitted: u64,
}

/// The progress a lease reports: the run's fraction of its plan, made monotone. A search that
/// doubles its run halves the fraction of its plan (the core's `Progress::fraction`); the page
/// and the time left need a bar that never goes back, so from such a drop on the rest of the bar
/// stands for the rest of the new plan: `shown + (1 - shown) * (f - f0) / (1 - f0)`.
#[derive(Debug, Default, Clone, Copy)]
struct Monotone {
    shown: f64,
    /// The fraction last reported by the run.
    last: f64,
    /// Where the bar was rebased: the bar then, and the run's fraction then.
    base: (f64, f64),
}

impl Monotone {
    /// Starting at `fraction` (a resumed run's snapshot, else 0).
    fn from(fraction: f64) -> Self {
        Monotone { shown: fraction, last: fraction, base: (fraction, fraction) }
    }

    fn report(&mut self, fraction: f64) {
        if fraction < self.last {
            self.base = (self.shown, fraction);
        }
        self.last = fraction;
        let (bar, run) = self.base;
        let ahead = if run < 1.0 { (fraction - run) / (1.0 - run) } else { 1.0 };
        self.shown = (bar + (1.0 - bar) * ahead).clamp(self.shown, 1.0);
    }
}

struct LeaseObserver {
    shared: Arc<Mutex<Shared>>,
    stop: Arc<AtomicBool>,
    snapshots: Option<Snapshots>,
    /// Where the final state goes when the lease asks to keep it.
    final_state: Option<Arc<Mutex<Option<Vec<Array>>>>>,
    /// Where the end state goes when a later point of a chain waits for it.
    end_state: Option<Arc<Mutex<Option<Vec<u8>>>>>,
    /// Where the final snapshot goes when the lease asks to keep the state.
    final_snapshot: Option<Arc<Mutex<Option<Vec<u8>>>>>,
}

impl Observer for LeaseObserver {
    fn wants_final_snapshot(&self) -> bool {
        self.final_snapshot.is_some()
    }
    fn final_snapshot(&mut self, bytes: Vec<u8>) {
        if let Some(slot) = &self.final_snapshot {
            *slot.lock().expect("lock") = Some(bytes);
        }
    }
    fn wants_end_state(&self) -> bool {
        self.end_state.is_some()
    }
    fn end_state(&mut self, bytes: Vec<u8>) {
        if let Some(slot) = &self.end_state {
            *slot.lock().expect("lock") = Some(bytes);
        }
    }
    fn wants_final_state(&self) -> bool {
        self.final_state.is_some()
    }
    fn final_state(&mut self, arrays: Vec<Array>) {
        if let Some(slot) = &self.final_state {
            *slot.lock().expect("lock") = Some(arrays);
        }
    }
    fn progress(&mut self, p: &Progress) {
        let mut s = self.shared.lock().expect("lock");
        s.progress.report(p.fraction);
        s.phase = p.phase;
    }
    fn series_row(&mut self, row: &SeriesRow) {
        let mut s = self.shared.lock().expect("lock");
        s.rows.push(*row);
        s.emitted += 1;
    }
    fn cancelled(&mut self) -> bool {
        self.stop.load(Ordering::Relaxed) && !self.snapshots.as_mut().is_some_and(Snapshots::waiting)
    }
    fn checkpoint_due(&mut self) -> bool {
        let Some(s) = &mut self.snapshots else { return false };
        s.polled = true;
        (s.stopping() && !s.last_taken) || s.last.elapsed() >= s.every
    }
    fn checkpoint(&mut self, checkpoint: &Checkpoint) {
        if let Some(s) = &mut self.snapshots {
            s.last = Instant::now();
            s.last_taken |= s.stopping();
            let emitted = self.shared.lock().expect("lock").emitted;
            *s.slot.lock().expect("lock") = Some((checkpoint.clone(), emitted));
        }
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
    /// Uploads a snapshot of the point under `lease_id`, taken after `series_rows` rows.
    fn put_snapshot(&self, point_id: i64, lease_id: &str, c: &Checkpoint, series_rows: u64) -> Result<Reply> {
        let query = SnapshotQuery {
            lease_id: lease_id.to_string(),
            steps: c.steps,
            strain: c.strain,
            fraction: c.fraction,
            series_rows: Some(series_rows),
        };
        self.put_bytes(&format!("/api/worker/points/{point_id}/snapshot"), &query, &c.bytes)
    }

    /// PUTs `bytes` to `path` with `query`.
    fn put_bytes(&self, path: &str, query: &impl Serialize, bytes: &[u8]) -> Result<Reply> {
        let url = self.url(path, query)?;
        let request = self
            .agent
            .put(&url)
            .set("Authorization", &self.authorization)
            .set("Content-Type", "application/octet-stream");
        Self::reply(request.send_bytes(bytes), "PUT", &url)
    }

    /// Downloads what a lease starts from (a snapshot, an end state, a final snapshot).
    fn get_snapshot(&self, path: &str, lease_id: &str) -> Result<Vec<u8>> {
        let url = self.url(path, &LeaseQuery { lease_id: lease_id.to_string() })?;
        let r = self.agent.get(&url).set("Authorization", &self.authorization).call()?;
        let mut bytes = Vec::new();
        r.into_reader().read_to_end(&mut bytes).with_context(|| format!("reading {url}"))?;
        Ok(bytes)
    }

    /// The URL of `path` on the server, with `query`.
    fn url(&self, path: &str, query: &impl Serialize) -> Result<String> {
        let query = serde_urlencoded::to_string(query).context("encoding a query")?;
        Ok(format!("{}{path}?{query}", self.base))
    }

    fn post(&self, path: &str, body: &impl Serialize) -> Result<Reply> {
        let url = format!("{}{path}", self.base);
        Self::reply(self.agent.post(&url).set("Authorization", &self.authorization).send_json(body), "POST", &url)
    }

    /// What a report's response means: its JSON body (none for 204), a refusal
    /// (4xx: stop working on the point), or an error to retry.
    fn reply(response: Result<ureq::Response, ureq::Error>, method: &str, url: &str) -> Result<Reply> {
        match response {
            Ok(r) if r.status() == 204 => Ok(Reply::Ok(None)),
            Ok(r) => Ok(Reply::Ok(Some(r.into_json().with_context(|| format!("reading the reply of {url}"))?))),
            Err(ureq::Error::Status(code, r)) if (400..500).contains(&code) => {
                Ok(Reply::Refused(code, r.into_string().unwrap_or_default()))
            }
            Err(e) => Err(anyhow::Error::from(e).context(format!("{method} {url}"))),
        }
    }

    /// Posts until the server answers (it may be restarting), for at most `patience`.
    fn post_patiently(&self, path: &str, body: &impl Serialize, patience: Duration) -> Result<Reply> {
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
    format!("{}:{}", crate::provenance::host_name(), std::process::id())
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
    let batch = args.batch as usize;
    let request = LeaseRequest {
        worker: name.clone(),
        solver_version: SOLVER_VERSION.to_string(),
        max_points: (batch > 1).then_some(args.batch),
        model: None,
    };
    eprintln!("worker {name}: serving {}", client.base);
    let mut idle_since = Instant::now();
    while !stop.load(Ordering::Relaxed) {
        match client.post("/api/worker/lease", &request) {
            Ok(Reply::Ok(Some(v))) => {
                let leases = serde_json::from_value::<LeaseReply>(v).context("reading leases")?.into_leases();
                let mut leases = parsed(&client, leases);
                let lone = leases.len() == 1 && leases[0].point.model != Some(ModelKind::OneSite);
                if batch == 1 || lone {
                    for lease in leases.drain(..) {
                        let every = Duration::from_secs_f64(60.0 * args.checkpoint_minutes);
                        run_leased(&client, lease, args.threads.parallelism(), &stop, every)?;
                    }
                } else {
                    let refill = LeaseRequest { model: Some("one_site".to_string()), ..request.clone() };
                    let poll = Duration::from_millis(args.poll_ms);
                    run_batched(&client, leases, batch, &refill, poll, args.threads.parallelism(), &stop);
                }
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

/// A lease with its point, and the point it extends, parsed once: what the worker runs.
struct Leased {
    lease: Lease,
    point: NormalizedPoint,
    extends: Option<NormalizedPoint>,
}

/// `leases` with their points parsed, here at the edge, as normalized points of this worker's
/// solver version (the only ones it asks for). A lease whose spec does not read back as one
/// fails for good at once: any worker of this version would read it the same way.
fn parsed(client: &Client, leases: Vec<Lease>) -> Vec<Leased> {
    let mut out = Vec::with_capacity(leases.len());
    for lease in leases {
        let read = |spec: &yieldsweep_core::spec::PointSpec| NormalizedPoint::from_normalized(spec.clone());
        match (read(&lease.spec), lease.extends.as_ref().map(|e| read(&e.spec)).transpose()) {
            (Ok(point), Ok(extends)) => out.push(Leased { lease, point, extends }),
            (Err(e), _) | (_, Err(e)) => fail(client, &lease, &format!("the lease's spec: {e}"), false),
        }
    }
    out
}

/// The wall time a point's run took, as its provenance reports it: since its lease for a point
/// run alone; for a point in a batch, its share of the batch's time (each turn of the batch's
/// loop split evenly among the points in it then), so that the points of a batch add up to the
/// batch's time, not to a multiple of it (16 lanes of a 2 s batch once reported 16.6 s).
#[derive(Debug, Clone, Copy)]
enum Busy {
    Since(Instant),
    Shared(f64),
}

impl Busy {
    fn add(&mut self, seconds: f64) {
        if let Busy::Shared(s) = self {
            *s += seconds;
        }
    }

    fn seconds(&self) -> f64 {
        match self {
            Busy::Since(at) => at.elapsed().as_secs_f64(),
            Busy::Shared(s) => *s,
        }
    }
}

/// A point being run, as the heartbeat loop sees it.
struct Running {
    lease: Lease,
    point: NormalizedPoint,
    /// The wall time the point's run took so far: from the lease for a point run alone; a
    /// batched point's share of its batch's time ([`Busy`]).
    busy: Busy,
    shared: Arc<Mutex<Shared>>,
    /// Set on SIGTERM (via `stop`) or when the server refuses a heartbeat.
    halt: Arc<AtomicBool>,
    /// The server refused a heartbeat: the point is no longer ours, report nothing.
    lost: bool,
    /// The newest snapshot not yet uploaded (a point run alone), with the rows emitted before it.
    snapshot: Arc<Mutex<Option<(Checkpoint, u64)>>>,
    /// The final state, when the lease asks to keep it.
    final_state: Option<Arc<Mutex<Option<Vec<Array>>>>>,
    /// The end state, when a later point of a chain waits for it.
    end_state: Option<Arc<Mutex<Option<Vec<u8>>>>>,
    /// The final snapshot, when the lease asks to keep the state.
    final_snapshot: Option<Arc<Mutex<Option<Vec<u8>>>>>,
}

impl Running {
    /// A point, the wall time it has taken so far, and its observer; `snapshots` (their interval, and the
    /// worker's stop flag) for a point run alone.
    fn new(
        Leased { lease, point, .. }: Leased,
        busy: Busy,
        snapshots: Option<(Duration, &Arc<AtomicBool>)>,
    ) -> (Self, LeaseObserver) {
        // A resumed run goes on from its snapshot's progress and series rows.
        let kept = lease.snapshot.as_ref().map(|k| &k.info);
        let shared = Arc::new(Mutex::new(Shared {
            progress: Monotone::from(kept.map_or(0.0, |i| i.fraction.clamp(0.0, 1.0))),
            emitted: kept.and_then(|i| i.series_rows).map_or(0, |n| n.max(0).unsigned_abs()),
            ..Shared::default()
        }));
        let halt = Arc::new(AtomicBool::new(false));
        let snapshot = Arc::new(Mutex::new(None));
        let snapshots = snapshots.map(|(every, stop)| Snapshots {
            every,
            last: Instant::now(),
            slot: Arc::clone(&snapshot),
            stop: Arc::clone(stop),
            stop_seen: None,
            polled: false,
            last_taken: false,
        });
        let final_state = lease.keep_state.then(|| Arc::new(Mutex::new(None)));
        let end_state = lease.hand_on.then(|| Arc::new(Mutex::new(None)));
        let final_snapshot = lease.keep_state.then(|| Arc::new(Mutex::new(None)));
        let observer = LeaseObserver {
            shared: Arc::clone(&shared),
            stop: Arc::clone(&halt),
            snapshots,
            final_state: final_state.clone(),
            end_state: end_state.clone(),
            final_snapshot: final_snapshot.clone(),
        };
        let running =
            Self { lease, point, busy, shared, halt, lost: false, snapshot, final_state, end_state, final_snapshot };
        (running, observer)
    }

    /// Uploads the final state as an `.npz` archive, if the lease asks to keep it and the run
    /// handed it over; the result goes on without it when that fails.
    fn upload_final_state(&self, client: &Client) {
        let Some(arrays) = self.final_state.as_ref().and_then(|s| s.lock().expect("lock").take()) else { return };
        if self.lost || arrays.is_empty() {
            return;
        }
        let id = self.lease.point_id;
        let bytes = yieldsweep_core::npy::archive(&arrays);
        match client.put_bytes(&format!("/api/worker/points/{id}/state"), &self.lease_query(), &bytes) {
            Ok(Reply::Ok(_)) => eprintln!("worker: point {id}: final state sent ({} bytes)", bytes.len()),
            Ok(Reply::Refused(code, why)) => eprintln!("worker: point {id}: final state refused ({code}): {why}"),
            Err(e) => eprintln!("worker: point {id}: final state not delivered: {e:#}"),
        }
    }

    /// Uploads the end state, if a later point of a chain waits for it (without it, the server
    /// runs the point again), and the final snapshot, if the lease asks to keep the state; each
    /// only if the run handed it over.
    fn upload_sealed_states(&self, client: &Client) {
        let id = self.lease.point_id;
        for (slot, route, what) in
            [(&self.end_state, "end-state", "end state"), (&self.final_snapshot, "final-snapshot", "final snapshot")]
        {
            let Some(bytes) = slot.as_ref().and_then(|s| s.lock().expect("lock").take()) else { continue };
            if self.lost {
                return;
            }
            let path = format!("/api/worker/points/{id}/{route}");
            match client.put_bytes(&path, &self.lease_query(), &bytes) {
                Ok(Reply::Ok(_)) => eprintln!("worker: point {id}: {what} sent ({} bytes)", bytes.len()),
                Ok(Reply::Refused(code, why)) => eprintln!("worker: point {id}: {what} refused ({code}): {why}"),
                Err(e) => eprintln!("worker: point {id}: {what} not delivered: {e:#}"),
            }
        }
    }

    /// Uploads the newest snapshot, if there is one the server has not got, after a heartbeat
    /// that hands over the series rows before it (a lease resumed from it keeps those).
    fn upload_snapshot(&mut self, client: &Client) {
        let Some((c, rows)) = self.snapshot.lock().expect("lock").take() else { return };
        self.heartbeat(client);
        if self.lost {
            return;
        }
        let id = self.lease.point_id;
        match client.put_snapshot(id, &self.lease.lease_id, &c, rows) {
            Ok(Reply::Ok(_)) => {
                eprintln!("worker: point {id}: snapshot at step {} sent ({} bytes)", c.steps, c.bytes.len())
            }
            Ok(Reply::Refused(code, why)) => eprintln!("worker: point {id}: snapshot refused ({code}): {why}"),
            Err(e) => eprintln!("worker: point {id}: snapshot not delivered: {e:#}"),
        }
    }

    /// The route of a report on the point.
    fn path(&self, report: &str) -> String {
        format!("/api/worker/points/{}/{report}", self.lease.point_id)
    }

    fn lease_query(&self) -> LeaseQuery {
        LeaseQuery { lease_id: self.lease.lease_id.clone() }
    }

    /// Sends progress and the series rows since the last heartbeat; a refusal halts the run.
    fn heartbeat(&mut self, client: &Client) {
        if self.halt.load(Ordering::Relaxed) {
            return;
        }
        let (progress, phase, rows) = {
            let mut s = self.shared.lock().expect("lock");
            (s.progress.shown, s.phase, std::mem::take(&mut s.rows))
        };
        let beat =
            Heartbeat { lease_id: self.lease.lease_id.clone(), progress, phase: Some(phase.to_string()), series: rows };
        match client.post(&self.path("heartbeat"), &beat) {
            Ok(Reply::Ok(_)) => {}
            Ok(Reply::Refused(code, why)) => {
                eprintln!("worker: heartbeat for point {} refused ({code}): {why}; abandoning it", self.lease.point_id);
                self.lost = true;
                self.halt.store(true, Ordering::Relaxed);
            }
            // The server may be restarting: keep the rows for the next heartbeat.
            Err(e) => {
                eprintln!("worker: {e:#}");
                self.shared.lock().expect("lock").rows.splice(0..0, beat.series);
            }
        }
    }

    /// Posts the result with its provenance, the failure, or (cancelled) the release; nothing
    /// for a lost lease.
    fn report(self, client: &Client, outcome: Result<Outcome, RunError>) {
        if self.lost {
            return;
        }
        let lease = &self.lease;
        let patience = Duration::from_millis(lease.heartbeat_ms * 3);
        let lease_id = lease.lease_id.clone();
        let (path, sent) = match outcome {
            Ok(outcome) => {
                let provenance = Some(crate::provenance::of_run(&outcome, self.busy.seconds()));
                let result = ResultReport { lease_id, outcome, provenance };
                ("result", client.post_patiently(&self.path("result"), &result, patience))
            }
            Err(RunError::Cancelled { .. }) => {
                ("release", client.post_patiently(&self.path("release"), &Release { lease_id }, patience))
            }
            Err(e) => {
                let failure = FailureReport { lease_id, reason: e.to_string(), retry: false };
                ("failure", client.post_patiently(&self.path("failure"), &failure, patience))
            }
        };
        match sent {
            Ok(Reply::Ok(_)) => eprintln!("worker: point {}: {path} sent", lease.point_id),
            Ok(Reply::Refused(code, why)) => {
                eprintln!("worker: point {}: {path} refused ({code}): {why}", lease.point_id)
            }
            Err(e) => eprintln!("worker: point {}: {path} not delivered: {e:#}", lease.point_id),
        }
    }
}

/// Runs one leased point to its end (from its snapshot, if the server keeps one), uploading
/// snapshots as it goes: result, failure, release (on stop, after a last snapshot) or
/// abandonment (lease lost).
fn run_leased(
    client: &Client,
    leased_point: Leased,
    parallelism: Parallelism,
    stop: &Arc<AtomicBool>,
    checkpoint_every: Duration,
) -> Result<()> {
    let busy = Busy::Since(Instant::now());
    let lease = &leased_point.lease;
    let resume = lease.snapshot.as_ref().and_then(|kept| match client.get_snapshot(&kept.url, &lease.lease_id) {
        Ok(bytes) => {
            eprintln!("worker: point {}: resuming from its snapshot at step {}", lease.point_id, kept.info.steps);
            Some(bytes)
        }
        Err(e) => {
            eprintln!("worker: point {}: no snapshot ({e:#}); running it from its start", lease.point_id);
            None
        }
    });
    // A point of a chain cannot start without the end state of the one before, nor an
    // extension without the final snapshot of the point it extends (unless it resumes).
    let start = match &lease.start_state {
        None => None,
        Some(from) => match client.get_snapshot(&from.url, &lease.lease_id) {
            Ok(bytes) => {
                eprintln!(
                    "worker: point {}: starting from the end state of point {}",
                    lease.point_id, from.after_point
                );
                Some(bytes)
            }
            Err(e) => {
                let reason = format!("no end state of point {} to start from: {e:#}", from.after_point);
                fail(client, lease, &reason, true);
                return Ok(());
            }
        },
    };
    let extended = match (&lease.extends, &leased_point.extends, &resume) {
        (Some(from), Some(old), None) => match client.get_snapshot(&from.url, &lease.lease_id) {
            Ok(bytes) => {
                eprintln!("worker: point {}: going on from the final snapshot of the point it extends", lease.point_id);
                Some((old.clone(), bytes))
            }
            Err(e) => {
                fail(client, lease, &format!("no final snapshot to go on from: {e:#}"), true);
                return Ok(());
            }
        },
        _ => None,
    };
    let (mut running, mut observer) = Running::new(leased_point, busy, Some((checkpoint_every, stop)));
    let solver = {
        let spec = running.point.clone();
        thread::spawn(move || {
            use yieldsweep_core::run::{run_point_continuing, run_point_extending};
            let start = start.as_deref();
            if let Some((old, bytes)) = &extended {
                return run_point_extending(&spec, &mut observer, parallelism, old, bytes, start);
            }
            match run_point_continuing(&spec, &mut observer, parallelism, resume.as_deref(), start) {
                Err(RunError::Snapshot(e)) if resume.is_some() => {
                    eprintln!("worker: the point's snapshot cannot be used ({e}); running it from its start");
                    run_point_continuing(&spec, &mut observer, parallelism, None, start)
                }
                other => other,
            }
        })
    };
    let every = Duration::from_millis(running.lease.heartbeat_ms.max(50));
    let mut next_beat = Instant::now() + every;
    while !solver.is_finished() {
        thread::sleep(Duration::from_millis(20));
        if stop.load(Ordering::Relaxed) {
            running.halt.store(true, Ordering::Relaxed);
        }
        if Instant::now() >= next_beat {
            next_beat = Instant::now() + every;
            running.heartbeat(client);
        }
        running.upload_snapshot(client);
    }
    let outcome = solver.join().map_err(|_| anyhow::anyhow!("the solver thread panicked"))?;
    if outcome.is_err() {
        // The last snapshot of a stopped run, before the point is released.
        running.upload_snapshot(client);
    } else {
        // While the lease is still the point's: the result ends it.
        running.upload_final_state(client);
        running.upload_sealed_states(client);
    }
    running.report(client, outcome);
    Ok(())
}

/// Reports that a leased point cannot start: with `retry`, for a cause another attempt may not
/// have (what it starts from could not be downloaded, the server restarting); without, for its
/// spec itself.
fn fail(client: &Client, lease: &Lease, reason: &str, retry: bool) {
    eprintln!("worker: point {}: {reason}", lease.point_id);
    let body = FailureReport { lease_id: lease.lease_id.clone(), reason: reason.to_string(), retry };
    let patience = Duration::from_millis(lease.heartbeat_ms * 3);
    let path = format!("/api/worker/points/{}/failure", lease.point_id);
    if let Err(e) = client.post_patiently(&path, &body, patience) {
        eprintln!("worker: point {}: failure not delivered: {e:#}", lease.point_id);
    }
}

/// A batch's points come from the heartbeat loop over a channel, and go back over another.
struct LeaseSource {
    jobs: mpsc::Receiver<Job<'static, i64>>,
    done: mpsc::Sender<(i64, Result<Outcome, RunError>)>,
}

impl Source<'static> for LeaseSource {
    type Key = i64;
    fn next(&mut self, wait: bool) -> Option<Job<'static, i64>> {
        if wait {
            self.jobs.recv().ok()
        } else {
            self.jobs.try_recv().ok()
        }
    }
    fn done(&mut self, key: i64, result: Result<Outcome, RunError>) {
        let _ = self.done.send((key, result));
    }
}

/// Runs one-site points as one batch of up to `lanes`, starting with `leases` and leasing more
/// (with `refill`) as points end, until the queue has none left for it or the worker stops.
/// Each point heartbeats and reports on its own lease, as in [`run_leased`].
fn run_batched(
    client: &Client,
    leases: Vec<Leased>,
    lanes: usize,
    refill: &LeaseRequest,
    poll: Duration,
    parallelism: Parallelism,
    stop: &Arc<AtomicBool>,
) {
    let (jobs_tx, jobs) = mpsc::channel();
    let (done, results) = mpsc::channel();
    let solver = thread::spawn(move || {
        let lanes = NonZeroUsize::new(lanes).expect("--batch is at least 1");
        run_batch(lanes, parallelism, &mut LeaseSource { jobs, done });
    });
    let mut feed = Some(jobs_tx);
    let mut running: HashMap<i64, Running> = HashMap::new();
    let add = |running: &mut HashMap<i64, Running>, feed: &mpsc::Sender<Job<'static, i64>>, leased: Leased| {
        let (r, observer) = Running::new(leased, Busy::Shared(0.0), None);
        let job = Job { key: r.lease.point_id, point: r.point.clone(), observer: Box::new(observer) };
        running.insert(r.lease.point_id, r);
        // The batch thread outlives the feed.
        let _ = feed.send(job);
    };
    let every = Duration::from_millis(leases.iter().map(|l| l.lease.heartbeat_ms).min().unwrap_or(1000).max(50));
    if let Some(feed) = &feed {
        for lease in leases {
            add(&mut running, feed, lease);
        }
    }
    let mut next_beat = Instant::now() + every;
    let mut next_refill = Instant::now() + poll;
    let mut tick = Instant::now();
    loop {
        // The batch's time since the last turn, shared among the points it ran.
        let now = Instant::now();
        let share = now.duration_since(tick).as_secs_f64() / running.len().max(1) as f64;
        tick = now;
        for r in running.values_mut() {
            r.busy.add(share);
        }
        match results.recv_timeout(Duration::from_millis(20)) {
            Ok((point_id, outcome)) => {
                if let Some(r) = running.remove(&point_id) {
                    r.report(client, outcome);
                }
                // Look for more at once: a lane is free.
                next_refill = Instant::now();
            }
            Err(mpsc::RecvTimeoutError::Timeout) => {}
            Err(mpsc::RecvTimeoutError::Disconnected) => break,
        }
        if stop.load(Ordering::Relaxed) {
            feed = None;
            for r in running.values() {
                r.halt.store(true, Ordering::Relaxed);
            }
        }
        if Instant::now() >= next_beat {
            next_beat = Instant::now() + every;
            for r in running.values_mut() {
                r.heartbeat(client);
            }
        }
        if feed.is_some() && running.len() < lanes && Instant::now() >= next_refill {
            next_refill = Instant::now() + poll;
            let request = LeaseRequest { max_points: Some((lanes - running.len()) as u32), ..refill.clone() };
            let more = match client.post("/api/worker/lease", &request) {
                Ok(Reply::Ok(Some(v))) => serde_json::from_value(v).map(LeaseReply::into_leases).unwrap_or_else(|e| {
                    eprintln!("worker: reading leases: {e}");
                    Vec::new()
                }),
                Ok(Reply::Ok(None)) => Vec::new(),
                Ok(Reply::Refused(code, why)) => {
                    eprintln!("worker: lease refused ({code}): {why}");
                    Vec::new()
                }
                Err(e) => {
                    eprintln!("worker: {e:#}");
                    Vec::new()
                }
            };
            if more.is_empty() && running.is_empty() {
                // Nothing running and nothing to add: end the batch.
                feed = None;
            }
            if let Some(f) = &feed {
                for lease in parsed(client, more) {
                    add(&mut running, f, lease);
                }
            }
        }
    }
    if solver.join().is_err() {
        eprintln!("worker: the batch thread panicked");
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_progress_reported_never_goes_back_and_ends_at_one() {
        let mut p = Monotone::from(0.0);
        p.report(0.5);
        assert_eq!(p.shown, 0.5);
        // The search doubles its run: the run's fraction halves; the bar stays, and the rest of
        // it stands for the rest of the new plan.
        p.report(0.25);
        assert_eq!(p.shown, 0.5);
        p.report(0.625);
        assert!((p.shown - 0.75).abs() < 1e-12, "{p:?}");
        p.report(1.0);
        assert_eq!(p.shown, 1.0);
        // A resumed run starts at its snapshot's fraction.
        let mut resumed = Monotone::from(0.7);
        resumed.report(0.7);
        resumed.report(0.85);
        assert!((resumed.shown - 0.85).abs() < 1e-12, "{resumed:?}");
    }

    #[test]
    fn a_batched_point_reports_its_share_of_the_batch() {
        let mut busy = Busy::Shared(0.0);
        for _ in 0..4 {
            busy.add(0.25);
        }
        assert_eq!(busy.seconds(), 1.0);
        assert!(Busy::Since(Instant::now()).seconds() < 1.0);
    }
}
