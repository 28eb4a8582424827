//! Local worker processes: spawned at start (one per core by default), respawned if they die,
//! and stopped with SIGTERM at shutdown — before the server stops listening, so they can hand
//! their points back.
//!
//! Each worker runs `yieldsweep-worker work --server URL --exit-with-stdin`, with the worker
//! token in its environment (`YIELDSWEEP_WORKER_TOKEN`, not on its command line, which any
//! local user can read in `ps`); its stdin is a pipe
//! from this process, so if the server dies without a shutdown (kill -9) the workers see EOF and
//! exit instead of outliving it.

use std::path::PathBuf;
use std::time::Duration;

use anyhow::Context;
use nix::sys::signal::{kill, Signal};
use nix::unistd::Pid;
use tokio::process::{Child, Command};
use tokio::sync::watch;
use tokio::task::JoinHandle;

use crate::http::auth::Secret;

/// The running local workers.
#[derive(Debug)]
pub struct LocalWorkers {
    stop: watch::Sender<bool>,
    supervisors: Vec<JoinHandle<()>>,
}

/// The worker executable: `configured`, or `yieldsweep-worker` beside this executable.
pub fn worker_binary(configured: Option<PathBuf>) -> anyhow::Result<PathBuf> {
    let path = match configured {
        Some(p) => p,
        None => std::env::current_exe()
            .context("locating this executable")?
            .with_file_name(format!("yieldsweep-worker{}", std::env::consts::EXE_SUFFIX)),
    };
    anyhow::ensure!(
        path.is_file(),
        "worker executable {} not found (build it with `cargo build --release -p yieldsweep-worker`, or pass --worker-bin)",
        path.display()
    );
    Ok(path)
}

/// How long a worker gets after SIGTERM to release its point and exit.
const STOP_GRACE: Duration = Duration::from_secs(10);
/// Pause before respawning a worker that exited, so a broken binary does not spin.
const RESPAWN_DELAY: Duration = Duration::from_secs(1);

impl LocalWorkers {
    pub fn spawn(binary: PathBuf, server_url: String, count: usize, token: Secret) -> LocalWorkers {
        let (stop, stopped) = watch::channel(false);
        let supervisors = (0..count)
            .map(|n| {
                let worker = Worker { n, binary: binary.clone(), server_url: server_url.clone(), token: token.clone() };
                tokio::spawn(supervise(worker, stopped.clone()))
            })
            .collect();
        LocalWorkers { stop, supervisors }
    }

    /// Sends SIGTERM to every worker and waits for them to exit.
    pub async fn stop(self) {
        let _ = self.stop.send(true);
        for s in self.supervisors {
            let _ = s.await;
        }
    }
}

/// One local worker slot: what it runs and how.
struct Worker {
    n: usize,
    binary: PathBuf,
    server_url: String,
    token: Secret,
}

impl Worker {
    fn start(&self) -> std::io::Result<Child> {
        Command::new(&self.binary)
            .args(["work", "--server", &self.server_url, "--exit-with-stdin"])
            .env("YIELDSWEEP_WORKER_TOKEN", self.token.expose())
            .env_remove("YIELDSWEEP_WORKER_TOKEN_FILE")
            .stdin(std::process::Stdio::piped())
            .kill_on_drop(true)
            .spawn()
    }
}

async fn supervise(worker: Worker, mut stopped: watch::Receiver<bool>) {
    let (n, binary) = (worker.n, &worker.binary);
    loop {
        let mut child = match worker.start() {
            Ok(c) => c,
            Err(e) => {
                tracing::error!(worker = n, error = %e, binary = %binary.display(), "cannot start worker");
                tokio::select! {
                    _ = tokio::time::sleep(RESPAWN_DELAY * 10) => continue,
                    _ = stopped.wait_for(|s| *s) => return,
                }
            }
        };
        // `Child::wait` closes the child's stdin; hold our end here so it closes only with us.
        let _lifeline = child.stdin.take();
        let pid = child.id();
        tracing::info!(worker = n, pid, "local worker started");
        let exited = tokio::select! {
            status = child.wait() => Some(status),
            _ = stopped.wait_for(|s| *s) => None,
        };
        if let Some(status) = exited {
            tracing::warn!(worker = n, pid, ?status, "local worker exited; respawning");
            tokio::select! {
                _ = tokio::time::sleep(RESPAWN_DELAY) => continue,
                _ = stopped.wait_for(|s| *s) => return,
            }
        }
        if let Some(pid) = pid {
            let _ = kill(Pid::from_raw(pid as i32), Signal::SIGTERM);
        }
        match tokio::time::timeout(STOP_GRACE, child.wait()).await {
            Ok(status) => tracing::info!(worker = n, pid, ?status, "local worker stopped"),
            Err(_) => {
                tracing::warn!(worker = n, pid, "local worker ignored SIGTERM; killing it");
                let _ = child.kill().await;
            }
        }
        return;
    }
}
