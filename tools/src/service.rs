//! The real service for a tool: a release `yieldsweep-server` with local workers on a fresh data
//! directory, with tokens of its own (given by environment, so it writes no token files), and
//! JSON over HTTP with the API token. Stopped when dropped.

use std::io::{BufRead, BufReader, Read};
use std::path::PathBuf;
use std::process::{Child, Command, Stdio};
use std::time::Duration;

use anyhow::{bail, Context, Result};
use serde_json::Value;

use crate::workspace;

/// Builds the release server and worker.
pub fn build() -> Result<()> {
    workspace::run(&["cargo", "build", "--release", "-q", "-p", "yieldsweep-server", "-p", "yieldsweep-worker"])
}

fn random_hex() -> String {
    let mut bytes = [0u8; 16];
    getrandom::getrandom(&mut bytes).expect("OS randomness");
    bytes.iter().map(|b| format!("{b:02x}")).collect()
}

/// A running server on 127.0.0.1 (a free port).
#[derive(Debug)]
pub struct Service {
    pub url: String,
    pub data: PathBuf,
    token: String,
    agent: ureq::Agent,
    process: Child,
}

impl Service {
    /// Starts the server with `workers` local workers on a fresh data directory named
    /// `prefix...` in the system's temporary directory, its log going to `stderr`.
    pub fn start(workers: usize, prefix: &str, stderr: Stdio) -> Result<Self> {
        let data = std::env::temp_dir().join(format!("{prefix}{}", &random_hex()[..8]));
        std::fs::create_dir_all(&data).with_context(|| format!("creating {}", data.display()))?;
        let token = format!("script-api-{}", random_hex());
        let mut process = Command::new(workspace::target_dir().join("release/yieldsweep-server"))
            .args(["--bind", "127.0.0.1:0", "--data-dir"])
            .arg(&data)
            .args(["--workers", &workers.to_string()])
            .env("YIELDSWEEP_API_TOKEN", &token)
            .env("YIELDSWEEP_WORKER_TOKEN", format!("script-worker-{}", random_hex()))
            .stdout(Stdio::piped())
            .stderr(stderr)
            .spawn()
            .context("starting yieldsweep-server")?;
        let mut lines = BufReader::new(process.stdout.take().expect("piped stdout"));
        let url = loop {
            let mut line = String::new();
            if lines.read_line(&mut line)? == 0 {
                bail!("the server exited before printing its URL");
            }
            if let Some((_, rest)) = line.split_once(" listening on ") {
                break rest.split_whitespace().next().unwrap_or_default().to_string();
            }
        };
        // Keep reading what else it prints, so that a full pipe never stops it.
        std::thread::spawn(move || std::io::copy(&mut lines, &mut std::io::sink()));
        let agent = ureq::AgentBuilder::new().timeout(Duration::from_secs(60)).build();
        Ok(Service { url, data, token, agent, process })
    }

    /// The bytes of `path`'s answer (a POST of `body` as JSON when given).
    pub fn raw(&self, path: &str, body: Option<&Value>) -> Result<Vec<u8>> {
        let url = format!("{}{path}", self.url);
        let request = |method: &str| {
            self.agent
                .request(method, &url)
                .set("authorization", &format!("Bearer {}", self.token))
                .set("content-type", "application/json")
        };
        let answer = match body {
            None => request("GET").call(),
            Some(body) => request("POST").send_string(&body.to_string()),
        };
        let answer = match answer {
            Ok(answer) => answer,
            Err(ureq::Error::Status(code, answer)) => {
                bail!("{path}: HTTP {code}: {}", answer.into_string().unwrap_or_default())
            }
            Err(e) => return Err(e).with_context(|| format!("requesting {path}")),
        };
        let mut bytes = Vec::new();
        answer.into_reader().read_to_end(&mut bytes).with_context(|| format!("reading {path}"))?;
        Ok(bytes)
    }

    /// `path`'s answer as JSON.
    pub fn json(&self, path: &str, body: Option<&Value>) -> Result<Value> {
        serde_json::from_slice(&self.raw(path, body)?).with_context(|| format!("{path}: not JSON"))
    }
}

impl Drop for Service {
    fn drop(&mut self) {
        let pid = nix::unistd::Pid::from_raw(self.process.id() as i32);
        if nix::sys::signal::kill(pid, nix::sys::signal::Signal::SIGTERM).is_err() {
            let _ = self.process.kill();
        }
        let _ = self.process.wait();
    }
}
