//! A `yieldsweep-server` and `yieldsweep-worker`s as processes, and the HTTP calls a user makes
//! with curl, all holding the test's tokens.
//!
//! The server is started with `YIELDSWEEP_API_TOKEN` and `YIELDSWEEP_WORKER_TOKEN`, every request
//! carries `Authorization: Bearer` with the API token, and workers read the worker token from a
//! 0600 file named by `YIELDSWEEP_WORKER_TOKEN_FILE`, as a cluster user's would. A server that
//! does not check tokens ignores them all.

use std::fs::{File, OpenOptions};
use std::io::{BufRead, BufReader};
use std::os::unix::fs::PermissionsExt;
use std::path::{Path, PathBuf};
use std::process::{Child, ChildStdout, Command, ExitStatus, Stdio};
use std::time::{Duration, Instant};

use serde_json::Value;

use crate::binaries::binaries;
use crate::wait_for;

/// The tokens the test server accepts (at least 32 characters, as the server requires).
pub const API_TOKEN: &str = "systest-api-token-7c1d0e5a9b3f48e6a2d4c8b0f1e3a5c7";
pub const WORKER_TOKEN: &str = "systest-worker-token-4e8a2c6b0d9f41a3b5c7e9d1f3a5b7c9";

/// Writes the worker token to `dir/worker.token`, readable by its owner only.
pub fn write_worker_token(dir: &Path) -> PathBuf {
    let path = dir.join("worker.token");
    std::fs::write(&path, format!("{WORKER_TOKEN}\n")).expect("writing the worker token");
    std::fs::set_permissions(&path, std::fs::Permissions::from_mode(0o600)).expect("chmod 600");
    path
}

/// A file that several processes append their stderr to.
fn append_to(log: &Path) -> File {
    OpenOptions::new().create(true).append(true).open(log).unwrap_or_else(|e| panic!("{}: {e}", log.display()))
}

#[derive(Debug, Clone)]
pub struct ServerConfig {
    pub data_dir: PathBuf,
    /// A fixed port, so that workers find a restarted server at the same URL.
    pub port: u16,
    pub lease_seconds: f64,
    pub max_attempts: u32,
    /// Where the server's stderr (its log) goes, appended.
    pub log: PathBuf,
}

/// A server process with no local workers; killed (SIGKILL) on drop if still running.
#[derive(Debug)]
pub struct Server {
    child: Child,
    pub api: Api,
    // Kept open: the server writes its start-up line to stdout.
    _stdout: BufReader<ChildStdout>,
}

impl Server {
    /// Starts the server and returns once it listens (it prints its URL then).
    pub fn start(config: &ServerConfig) -> Server {
        let mut child = Command::new(&binaries().server)
            .args(["--bind", &format!("127.0.0.1:{}", config.port), "--workers", "0"])
            .args(["--lease-seconds", &config.lease_seconds.to_string()])
            .args(["--max-attempts", &config.max_attempts.to_string()])
            .arg("--data-dir")
            .arg(&config.data_dir)
            .env("YIELDSWEEP_API_TOKEN", API_TOKEN)
            .env("YIELDSWEEP_WORKER_TOKEN", WORKER_TOKEN)
            .stdin(Stdio::null())
            .stdout(Stdio::piped())
            .stderr(append_to(&config.log))
            .spawn()
            .expect("starting yieldsweep-server");
        let mut stdout = BufReader::new(child.stdout.take().expect("its stdout"));
        let mut line = String::new();
        stdout.read_line(&mut line).expect("reading the server's first line");
        let url = line
            .split_whitespace()
            .find(|w| w.starts_with("http://"))
            .unwrap_or_else(|| panic!("no URL in the server's first line {line:?}; log in {}", config.log.display()));
        Server { api: Api { url: url.to_string() }, child, _stdout: stdout }
    }

    pub fn pid(&self) -> u32 {
        self.child.id()
    }

    /// SIGKILL, as a crash would.
    pub fn kill(mut self) {
        self.child.kill().expect("killing the server");
        self.child.wait().expect("reaping the server");
    }

    /// SIGTERM, then waits for the exit.
    pub fn terminate(mut self) -> ExitStatus {
        crate::terminate(&mut self.child)
    }
}

impl Drop for Server {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

pub fn signal(pid: u32, signal: nix::sys::signal::Signal) {
    let pid = nix::unistd::Pid::from_raw(i32::try_from(pid).expect("a pid"));
    nix::sys::signal::kill(pid, signal).unwrap_or_else(|e| panic!("kill -{signal} {pid}: {e}"));
}

/// The server's HTTP API, as a user with the API token calls it.
#[derive(Debug, Clone)]
pub struct Api {
    pub url: String,
}

impl Api {
    fn request(&self, method: &str, path: &str) -> ureq::Request {
        ureq::request(method, &format!("{}{path}", self.url))
            .timeout(Duration::from_secs(30))
            .set("Authorization", &format!("Bearer {API_TOKEN}"))
    }

    pub fn get_text(&self, path: &str) -> String {
        let reply = self.request("GET", path).call().unwrap_or_else(|e| panic!("GET {path}: {e}"));
        reply.into_string().unwrap_or_else(|e| panic!("GET {path}: {e}"))
    }

    pub fn get_bytes(&self, path: &str) -> Vec<u8> {
        let reply = self.request("GET", path).call().unwrap_or_else(|e| panic!("GET {path}: {e}"));
        let mut bytes = Vec::new();
        std::io::Read::read_to_end(&mut reply.into_reader(), &mut bytes).unwrap_or_else(|e| panic!("GET {path}: {e}"));
        bytes
    }

    pub fn get(&self, path: &str) -> Value {
        let text = self.get_text(path);
        serde_json::from_str(&text).unwrap_or_else(|e| panic!("GET {path}: {e}: {text}"))
    }

    /// Posts JSON; returns the status and the JSON reply.
    pub fn post(&self, path: &str, body: &Value) -> (u16, Value) {
        let reply = match self.request("POST", path).send_json(body) {
            Ok(r) => r,
            Err(ureq::Error::Status(_, r)) => r,
            Err(e) => panic!("POST {path}: {e}"),
        };
        (reply.status(), reply.into_json().unwrap_or(Value::Null))
    }

    /// Submits a sweep; returns its id.
    pub fn submit(&self, spec: &Value) -> i64 {
        let (status, reply) = self.post("/api/sweeps", spec);
        assert_eq!(status, 201, "submitting {spec}: {reply}");
        reply["id"].as_i64().expect("the sweep's id")
    }

    pub fn sweep(&self, id: i64) -> Value {
        self.get(&format!("/api/sweeps/{id}"))
    }

    pub fn points(&self, id: i64) -> Vec<Value> {
        match self.get(&format!("/api/sweeps/{id}/points")) {
            Value::Array(points) => points,
            other => panic!("the points of sweep {id} are not a list: {other}"),
        }
    }

    pub fn point(&self, id: i64) -> Value {
        self.get(&format!("/api/points/{id}"))
    }

    pub fn wait_done(&self, id: i64, seconds: u64) -> Value {
        wait_for(seconds, &format!("sweep {id} to finish"), || Some(self.sweep(id)).filter(|s| s["status"] == "done"))
    }

    pub fn results(&self, id: i64) -> Table {
        Table::parse(&self.get_text(&format!("/api/sweeps/{id}/results.csv")))
    }
}

/// A CSV export: header and rows, cells as the server wrote them.
#[derive(Debug, Clone, PartialEq)]
pub struct Table {
    pub header: Vec<String>,
    pub rows: Vec<Vec<String>>,
}

impl Table {
    pub fn parse(text: &str) -> Table {
        let mut reader = csv::Reader::from_reader(text.as_bytes());
        let header = reader.headers().expect("a CSV header").iter().map(String::from).collect();
        let rows = reader.records().map(|r| r.expect("a CSV row").iter().map(String::from).collect()).collect();
        Table { header, rows }
    }

    pub fn column(&self, name: &str) -> Vec<&str> {
        let i = self.header.iter().position(|h| h == name).unwrap_or_else(|| panic!("no column {name}"));
        self.rows.iter().map(|r| r[i].as_str()).collect()
    }

    /// The table without the columns `names`.
    pub fn without(&self, names: &[&str]) -> Table {
        let gone: Vec<usize> = names
            .iter()
            .map(|name| self.header.iter().position(|h| h == name).unwrap_or_else(|| panic!("no column {name}")))
            .collect();
        let drop = |cells: &[String]| {
            cells.iter().enumerate().filter(|(j, _)| !gone.contains(j)).map(|(_, c)| c.clone()).collect()
        };
        Table { header: drop(&self.header), rows: self.rows.iter().map(|r| drop(r)).collect() }
    }
}

/// `sweep` on a fresh data directory made by `config` from a temporary directory, run to its end
/// by `workers` workers (of `batch` lanes, or the worker's default) with nothing disturbing it,
/// within `seconds`: the reference a disturbed run's results must equal, and how long it took.
pub fn undisturbed_run(
    config: impl Fn(&Path) -> ServerConfig,
    sweep: &Value,
    workers: usize,
    batch: Option<u32>,
    seconds: u64,
) -> (Table, Duration) {
    let dir = tempfile::tempdir().expect("a temporary directory");
    let server = Server::start(&config(dir.path()));
    let token = write_worker_token(dir.path());
    let mut spawned = Workers::new(&server.api.url, &token, &dir.path().join("workers.log"));
    spawned.batch = batch;
    for _ in 0..workers {
        spawned.spawn();
    }
    let started = Instant::now();
    let id = server.api.submit(sweep);
    server.api.wait_done(id, seconds);
    let elapsed = started.elapsed();
    let results = server.api.results(id);
    let name = sweep["name"].as_str().unwrap_or("sweep");
    eprintln!("{name}: undisturbed run of {} points in {:.1} s", results.rows.len(), elapsed.as_secs_f64());
    assert!(server.terminate().success());
    (results, elapsed)
}

/// Worker processes started by the test against one server URL; killed on drop.
#[derive(Debug)]
pub struct Workers {
    children: Vec<Child>,
    url: String,
    token_file: PathBuf,
    log: PathBuf,
    /// `--batch` of the workers spawned (the worker's default if `None`).
    batch: Option<u32>,
    /// More arguments of `work` for the workers spawned.
    args: Vec<String>,
}

impl Workers {
    /// No workers yet; those spawned serve `url` and append their stderr to `log`.
    pub fn new(url: &str, token_file: &Path, log: &Path) -> Workers {
        Workers {
            children: Vec::new(),
            url: url.to_string(),
            token_file: token_file.to_path_buf(),
            log: log.to_path_buf(),
            batch: None,
            args: Vec::new(),
        }
    }

    /// Workers spawned from now on also get `args`.
    pub fn with_args(mut self, args: &[&str]) -> Workers {
        self.args.extend(args.iter().map(|a| a.to_string()));
        self
    }

    /// Workers spawned from now on run up to `lanes` one-site points as one batch.
    pub fn with_batch(mut self, lanes: u32) -> Workers {
        self.batch = Some(lanes);
        self
    }

    /// Starts one more worker; returns its pid.
    pub fn spawn(&mut self) -> u32 {
        let batch = self.batch.map(|n| vec!["--batch".to_string(), n.to_string()]).unwrap_or_default();
        let child = Command::new(&binaries().worker)
            .args(["work", "--server", &self.url, "--poll-ms", "100"])
            .args(batch)
            .args(&self.args)
            .env("YIELDSWEEP_WORKER_TOKEN_FILE", &self.token_file)
            .env_remove("YIELDSWEEP_WORKER_TOKEN")
            .stdin(Stdio::null())
            .stdout(Stdio::null())
            .stderr(append_to(&self.log))
            .spawn()
            .expect("starting yieldsweep-worker");
        let pid = child.id();
        self.children.push(child);
        pid
    }

    pub fn len(&self) -> usize {
        self.children.len()
    }

    pub fn is_empty(&self) -> bool {
        self.children.is_empty()
    }

    /// SIGTERMs the `index`-th live worker and waits for its exit.
    pub fn terminate(&mut self, index: usize) -> ExitStatus {
        let mut child = self.children.swap_remove(index);
        crate::terminate(&mut child)
    }

    /// SIGKILLs the `index`-th live worker; returns its pid.
    pub fn kill(&mut self, index: usize) -> u32 {
        let mut child = self.children.swap_remove(index);
        child.kill().expect("killing a worker");
        child.wait().expect("reaping a worker");
        child.id()
    }
}

impl Drop for Workers {
    fn drop(&mut self) {
        for child in &mut self.children {
            let _ = child.kill();
            let _ = child.wait();
        }
    }
}
