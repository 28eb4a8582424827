//! The server's configuration: command-line flags, each also settable by an environment variable.

use std::net::SocketAddr;
use std::path::PathBuf;

use clap::{Parser, ValueEnum};

use crate::http::auth::Secret;
use crate::http::body_limit::BodyLimit;

/// `yieldsweep-server`: the sweep service (REST API, SQLite, leases, local workers).
#[derive(Debug, Clone, Parser)]
#[command(name = "yieldsweep-server", version, about)]
pub struct Config {
    /// Address to listen on. Port 0 picks a free port (the URL printed at start names it).
    #[arg(long, env = "YIELDSWEEP_BIND", default_value = "127.0.0.1:8080")]
    pub bind: SocketAddr,

    /// Directory of the SQLite database (`yieldsweep.db`), created if missing.
    #[arg(long, env = "YIELDSWEEP_DATA_DIR", default_value = "data")]
    pub data_dir: PathBuf,

    /// Local worker processes to spawn (default: one per core; 0 for none, e.g. when workers run
    /// elsewhere and connect to this server's URL).
    #[arg(long, env = "YIELDSWEEP_WORKERS")]
    pub workers: Option<usize>,

    /// The worker executable (default: `yieldsweep-worker` next to this server's executable).
    #[arg(long, env = "YIELDSWEEP_WORKER_BIN")]
    pub worker_bin: Option<PathBuf>,

    /// Most points one sweep may expand into.
    #[arg(long, env = "YIELDSWEEP_MAX_POINTS", default_value_t = 10_000)]
    pub max_points: usize,

    /// How long a lease lasts without a heartbeat, in seconds (workers heartbeat at a third).
    #[arg(long, env = "YIELDSWEEP_LEASE_SECONDS", default_value_t = 30.0)]
    pub lease_seconds: f64,

    /// Attempts a point gets before it fails for good: each failure its worker reports spends one,
    /// and a lease that expired where the point's last worker died (`store::points::expire`).
    #[arg(long, env = "YIELDSWEEP_MAX_ATTEMPTS", default_value_t = 3)]
    pub max_attempts: i64,

    /// Largest request body accepted, in MiB (a result carries its series and maps).
    #[arg(long, env = "YIELDSWEEP_MAX_BODY_MIB", default_value_t = 256)]
    pub max_body_mib: usize,

    /// Largest point snapshot a worker may upload, in MiB (a lattice point of L = 1024 with 4
    /// replicas is about 250 MiB).
    #[arg(long, env = "YIELDSWEEP_MAX_SNAPSHOT_MIB", default_value_t = 4096)]
    pub max_snapshot_mib: usize,

    /// Largest sweep spec accepted by `POST /api/sweeps`, in KiB.
    #[arg(long, env = "YIELDSWEEP_MAX_SPEC_KIB", default_value_t = 1024)]
    pub max_spec_kib: usize,

    /// The API token (submit, cancel; reads too with --lock-reads). Default: the one in
    /// `<data-dir>/api.token`, generated on first start. Given here, no file is written.
    #[arg(long, env = "YIELDSWEEP_API_TOKEN", hide_env_values = true)]
    pub api_token: Option<Secret>,

    /// The worker token (the `/api/worker/*` protocol). Default: the one in
    /// `<data-dir>/worker.token`, generated on first start. Given here, no file is written.
    #[arg(long, env = "YIELDSWEEP_WORKER_TOKEN", hide_env_values = true)]
    pub worker_token: Option<Secret>,

    /// Reads need the API token too: the API's GET routes, CSV and figures, the event stream
    /// (which also takes it as `?token=`) and `/metrics`; `/healthz` and the dashboard's static
    /// files stay open.
    #[arg(long, env = "YIELDSWEEP_LOCK_READS")]
    pub lock_reads: bool,

    /// More host names the server answers to (comma-separated; a port is ignored), besides
    /// loopback's and the bind address. Bound to a loopback address, the server refuses (403) a
    /// request whose `Host` names anything else, so that a page of another site whose name was
    /// pointed at 127.0.0.1 (DNS rebinding) cannot read it; bound to another address, it checks
    /// only when this is given. See `security.rs`.
    #[arg(long, env = "YIELDSWEEP_ALLOWED_HOSTS", value_delimiter = ',')]
    pub allowed_hosts: Vec<String>,

    /// Log lines as text or as one JSON object per line (the filter is `YIELDSWEEP_LOG`, else
    /// `RUST_LOG`, else `info`).
    #[arg(long, env = "YIELDSWEEP_LOG_FORMAT", value_enum, default_value_t = LogFormat::Text)]
    pub log_format: LogFormat,
}

/// How log lines are written on stderr.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum LogFormat {
    Text,
    Json,
}

impl Config {
    /// The configuration with every default, listening on `bind` with data in `data_dir` and no
    /// local workers (what tests start from).
    pub fn for_tests(data_dir: PathBuf) -> Self {
        Config::parse_from(["yieldsweep-server", "--bind", "127.0.0.1:0", "--workers", "0"]).with_data_dir(data_dir)
    }

    fn with_data_dir(mut self, data_dir: PathBuf) -> Self {
        self.data_dir = data_dir;
        self
    }

    pub fn lease_ms(&self) -> i64 {
        (self.lease_seconds * 1000.0).round() as i64
    }

    /// The limit of a sweep spec (`--max-spec-kib`).
    pub fn spec_limit(&self) -> BodyLimit {
        BodyLimit::kib(self.max_spec_kib, "--max-spec-kib")
    }

    /// The limit of any other body (`--max-body-mib`).
    pub fn body_limit(&self) -> BodyLimit {
        BodyLimit::mib(self.max_body_mib, "--max-body-mib")
    }

    /// The limit of a worker's snapshot and state uploads (`--max-snapshot-mib`).
    pub fn upload_limit(&self) -> BodyLimit {
        BodyLimit::mib(self.max_snapshot_mib, "--max-snapshot-mib")
    }

    pub fn database_path(&self) -> PathBuf {
        self.data_dir.join("yieldsweep.db")
    }
}
