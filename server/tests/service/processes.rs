//! The real binaries across processes: `yieldsweep-server` on a temporary data directory and
//! port 0, with `yieldsweep-worker` processes (spawned by the server, or by the test to kill
//! them), driven over HTTP as curl would.
//!
//! The worker binary is found beside the server's (`cargo test --workspace` builds both).

use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Child, ChildStdout, Command, ExitStatus, Stdio};

use serde_json::{json, Value};

use crate::harness::tiny_sweep;
use yieldsweep_systest::wait_for;

fn worker_bin() -> PathBuf {
    let path = Path::new(env!("CARGO_BIN_EXE_yieldsweep-server")).with_file_name("yieldsweep-worker");
    assert!(
        path.is_file(),
        "{} is missing: build it with `cargo build --release -p yieldsweep-worker` (`cargo test --workspace` does)",
        path.display()
    );
    path
}

/// Child output is shown only when `YIELDSWEEP_LOG` is set.
fn child_stderr() -> Stdio {
    if std::env::var_os("YIELDSWEEP_LOG").is_some() {
        Stdio::inherit()
    } else {
        Stdio::null()
    }
}

/// A server process; killed (SIGKILL) on drop if still running.
pub(crate) struct Server {
    child: Child,
    url: String,
    data: PathBuf,
    /// What it printed about its tokens at start (the lines after the URL's).
    token_notes: Vec<String>,
    _stdout: BufReader<ChildStdout>,
}

impl Server {
    pub(crate) fn start(data: &Path, workers: usize, lease_seconds: f64) -> Server {
        let mut child = Command::new(env!("CARGO_BIN_EXE_yieldsweep-server"))
            .args(["--bind", "127.0.0.1:0", "--workers", &workers.to_string()])
            .args(["--lease-seconds", &lease_seconds.to_string()])
            .arg("--data-dir")
            .arg(data)
            .arg("--worker-bin")
            .arg(worker_bin())
            .env("YIELDSWEEP_POLL_MS", "100")
            .stdout(Stdio::piped())
            .stderr(child_stderr())
            .spawn()
            .expect("starting yieldsweep-server");
        let mut stdout = BufReader::new(child.stdout.take().unwrap());
        let mut line = String::new();
        stdout.read_line(&mut line).unwrap();
        let url =
            line.split_whitespace().find(|w| w.starts_with("http://")).unwrap_or_else(|| panic!("no URL in {line:?}"));
        let token_notes = (0..2)
            .map(|_| {
                let mut note = String::new();
                stdout.read_line(&mut note).unwrap();
                note.trim_end().to_string()
            })
            .collect();
        Server { url: url.to_string(), child, data: data.to_path_buf(), token_notes, _stdout: stdout }
    }

    pub(crate) fn api(&self, path: &str) -> String {
        format!("{}{path}", self.url)
    }

    fn token_file(&self, kind: &str) -> PathBuf {
        self.data.join(format!("{kind}.token"))
    }

    fn token(&self, kind: &str) -> String {
        std::fs::read_to_string(self.token_file(kind)).unwrap().trim().to_string()
    }

    /// POSTs to the API with its token.
    pub(crate) fn post(&self, path: &str, body: &Value) -> (u16, Value) {
        let url = self.api(path);
        match ureq::post(&url).set("Authorization", &format!("Bearer {}", self.token("api"))).send_json(body) {
            Ok(r) => (r.status(), r.into_json().unwrap()),
            Err(ureq::Error::Status(code, r)) => (code, r.into_json().unwrap()),
            Err(e) => panic!("POST {url}: {e}"),
        }
    }

    /// SIGTERM, then waits for the exit.
    pub(crate) fn terminate(mut self) -> ExitStatus {
        yieldsweep_systest::terminate(&mut self.child)
    }
}

impl Drop for Server {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

/// Worker processes started by the test; killed on drop.
struct Workers(Vec<Child>);

impl Drop for Workers {
    fn drop(&mut self) {
        for c in &mut self.0 {
            let _ = c.kill();
            let _ = c.wait();
        }
    }
}

pub(crate) fn get(url: &str) -> Value {
    ureq::get(url).call().unwrap_or_else(|e| panic!("GET {url}: {e}")).into_json().unwrap()
}

fn get_text(url: &str) -> String {
    ureq::get(url).call().unwrap_or_else(|e| panic!("GET {url}: {e}")).into_string().unwrap()
}

fn wait_done(server: &Server, sweep: &Value, seconds: u64) -> Value {
    let url = server.api(&format!("/api/sweeps/{}", sweep["id"]));
    wait_for(seconds, "the sweep to finish", || Some(get(&url)).filter(|s| s["status"] == "done"))
}

/// The results CSV as (header, rows).
fn results_csv(server: &Server, sweep: &Value) -> (Vec<String>, Vec<Vec<String>>) {
    let text = get_text(&server.api(&format!("/api/sweeps/{}/results.csv", sweep["id"])));
    let mut reader = csv::Reader::from_reader(text.as_bytes());
    let header = reader.headers().unwrap().iter().map(String::from).collect();
    let rows = reader.records().map(|r| r.unwrap().iter().map(String::from).collect()).collect();
    (header, rows)
}

/// A column of the results by name.
fn column<'a>(header: &[String], rows: &'a [Vec<String>], name: &str) -> Vec<&'a str> {
    let i = header.iter().position(|h| h == name).unwrap_or_else(|| panic!("no column {name}"));
    rows.iter().map(|r| r[i].as_str()).collect()
}

/// One-site points of about a second each on this machine, to be caught mid-run.
fn slow_sweep(alphas: &[f64]) -> Value {
    json!({
        "name": "slow",
        "base": { "model": "one_site", "gd": 0.001, "window_strain": 300, "transient_strain": 5, "series_points": 50 },
        "axes": { "alpha": alphas },
    })
}

/// Every scalar of every row (and its error) equals what `yieldsweep-worker run` prints for the
/// point, exactly.
fn assert_rows_match_the_cli(server: &Server, dir: &Path, sweep: &Value, header: &[String], rows: &[Vec<String>]) {
    let points = get(&server.api(&format!("/api/sweeps/{}/points", sweep["id"])));
    for (row, point) in rows.iter().zip(points.as_array().unwrap()) {
        let file = dir.join("point.json");
        std::fs::write(&file, point["spec"].to_string()).unwrap();
        let out = Command::new(worker_bin()).arg("run").arg("--quiet").arg(&file).output().unwrap();
        assert!(out.status.success());
        let offline: Value = serde_json::from_slice(&out.stdout).unwrap();
        for scalar in offline["scalars"].as_array().unwrap() {
            let name = scalar["name"].as_str().unwrap();
            for (col, want) in [(name.to_string(), &scalar["value"]), (format!("{name}_err"), &scalar["error"])] {
                // A scalar without an error in any row has no `_err` column.
                let cell = header.iter().position(|h| *h == col).map_or("", |i| row[i].as_str());
                // Exact equality: both sides print the shortest form that round-trips.
                assert_eq!(
                    cell.parse::<f64>().ok(),
                    want.as_f64(),
                    "point {}: {col} differs from the CLI",
                    point["id"]
                );
            }
        }
        assert_eq!(row[header.iter().position(|h| h == "seed").unwrap()], offline["seed"].to_string());
    }
}

/// Every row says which build and machine made it, as the worker binary knows them, and what
/// its run took (one-site points: a site-step is a step of each force evaluation).
fn assert_rows_say_what_made_them(server: &Server, sweep: &Value, header: &[String], rows: &[Vec<String>]) {
    let points = get(&server.api(&format!("/api/sweeps/{}/points", sweep["id"])));
    for (row, point) in rows.iter().zip(points.as_array().unwrap()) {
        let cell = |name: &str| column(header, std::slice::from_ref(row), name)[0];
        let commit = cell("git_commit");
        assert!(commit == "unknown" || commit.len() == 40, "git_commit {commit}");
        assert!(["true", "false", ""].contains(&cell("git_dirty")), "git_dirty {}", cell("git_dirty"));
        assert_eq!(cell("build_profile"), "release");
        assert!(["avx512", "avx2", "baseline"].contains(&cell("isa")), "isa {}", cell("isa"));
        assert!(!cell("cpu_model").is_empty() && !cell("host").is_empty() && !cell("opt_level").is_empty());
        assert!(cell("wall_seconds").parse::<f64>().unwrap() > 0.0);
        let result = &get(&server.api(&format!("/api/points/{}", point["id"])))["result"];
        let stages = if result["spec"]["integrator"] == "heun" { 2 } else { 1 };
        assert_eq!(cell("site_steps").parse::<u64>().ok(), result["steps"].as_u64().map(|s| s * stages));
        assert!(cell("finished_at").parse::<i64>().unwrap() > 1_700_000_000_000);
    }
}

#[test]
fn two_workers_run_a_sweep_matching_the_one_point_cli_and_a_resubmission_reuses_it() {
    let dir = tempfile::tempdir().unwrap();
    let server = Server::start(dir.path(), 2, 30.0);
    // Subscribed once the response's headers are in (the handler subscribes before it answers),
    // so no event of the sweep can be missed, however slow the machine.
    let subscription = ureq::get(&server.api("/api/events")).call().unwrap().into_reader();
    let events = std::thread::spawn(move || {
        let reader = BufReader::new(subscription);
        let mut kinds = Vec::new();
        for line in reader.lines() {
            let line = line.unwrap();
            if let Some(kind) = line.strip_prefix("event: ") {
                kinds.push(kind.to_string());
                if kind == "sweep" {
                    break;
                }
            }
        }
        kinds
    });
    let spec = tiny_sweep(&[0.0, 0.25, 0.5], 2);
    let (status, sweep) = server.post("/api/sweeps", &spec);
    assert_eq!((status, sweep["points"].as_i64(), sweep["new"].as_i64()), (201, Some(6), Some(6)), "{sweep}");
    let summary = wait_done(&server, &sweep, 60);
    assert_eq!(summary["counts"]["done"], 6, "{summary}");

    let (header, rows) = results_csv(&server, &sweep);
    assert_eq!(rows.len(), 6);
    assert!(column(&header, &rows, "status").iter().all(|s| *s == "done"));
    assert!(column(&header, &rows, "attempts").iter().all(|s| *s == "0"));
    assert_rows_match_the_cli(&server, dir.path(), &sweep, &header, &rows);
    assert_rows_say_what_made_them(&server, &sweep, &header, &rows);

    let (status, again) = server.post("/api/sweeps", &spec);
    assert_eq!((status, again["new"].as_i64(), again["reused"].as_i64()), (201, Some(0), Some(6)), "{again}");
    assert_eq!(get(&server.api(&format!("/api/sweeps/{}", again["id"])))["status"], "done");
    assert_eq!(results_csv(&server, &again).1.len(), 6);

    let kinds = events.join().unwrap();
    assert!(kinds.iter().filter(|k| *k == "point").count() >= 12, "events: {kinds:?}");
    assert!(server.terminate().success());
}

/// One worker of `server`'s, running up to `batch` one-site points at once.
fn worker_with_batch(server: &Server, batch: u32) -> Workers {
    Workers(vec![Command::new(worker_bin())
        .args(["work", "--server", &server.url, "--poll-ms", "100", "--batch", &batch.to_string(), "--token-file"])
        .arg(server.token_file("worker"))
        .stderr(child_stderr())
        .spawn()
        .unwrap()])
}

/// One worker batching one-site points of different alphas, rates, potentials and lengths (more
/// points than lanes, so lanes are refilled): several points run at once, and every result is
/// the one-point CLI's, bit for bit.
#[test]
fn a_batching_worker_gives_every_point_the_one_point_clis_bits() {
    let dir = tempfile::tempdir().unwrap();
    let server = Server::start(dir.path(), 0, 30.0);
    let _worker = worker_with_batch(&server, 4);
    let spec = json!({
        "name": "batched",
        "base": { "model": "one_site", "transient_strain": 2, "series_points": 30, "k": 1 },
        "axes": {
            "potential": ["smooth", "stochastic"],
            "alpha": [0, 0.4],
            "gd": [0.003, 0.03],
            "window_strain": [10, 25],
        },
        "seeds": [3],
    });
    let (status, sweep) = server.post("/api/sweeps", &spec);
    assert_eq!((status, sweep["points"].as_i64()), (201, Some(16)), "{sweep}");
    let url = server.api(&format!("/api/sweeps/{}", sweep["id"]));
    wait_for(30, "several points leased to the one worker at once", || {
        Some(()).filter(|_| get(&url)["counts"]["leased"].as_i64() >= Some(2))
    });
    wait_done(&server, &sweep, 120);
    let (header, rows) = results_csv(&server, &sweep);
    assert_eq!(rows.len(), 16);
    assert!(column(&header, &rows, "status").iter().all(|s| *s == "done"));
    assert_rows_match_the_cli(&server, dir.path(), &sweep, &header, &rows);
    assert_rows_say_what_made_them(&server, &sweep, &header, &rows);
    assert!(server.terminate().success());
}

/// A worker that runs its points one at a time (`run_leased`, not a batch) sends their
/// provenance too.
#[test]
fn a_point_run_alone_says_what_made_it() {
    let dir = tempfile::tempdir().unwrap();
    let server = Server::start(dir.path(), 0, 30.0);
    let _worker = worker_with_batch(&server, 1);
    let (status, sweep) = server.post("/api/sweeps", &tiny_sweep(&[0.0, 0.3], 1));
    assert_eq!(status, 201, "{sweep}");
    wait_done(&server, &sweep, 60);
    let (header, rows) = results_csv(&server, &sweep);
    assert_rows_say_what_made_them(&server, &sweep, &header, &rows);
    assert!(server.terminate().success());
}

#[test]
fn a_worker_killed_mid_point_loses_nothing_and_counts_nothing_twice() {
    let dir = tempfile::tempdir().unwrap();
    let server = Server::start(dir.path(), 0, 3.0);
    let mut workers = Workers(
        (0..2)
            .map(|_| {
                Command::new(worker_bin())
                    .args(["work", "--server", &server.url, "--poll-ms", "100", "--token-file"])
                    .arg(server.token_file("worker"))
                    .stderr(child_stderr())
                    .spawn()
                    .unwrap()
            })
            .collect(),
    );
    let (_, sweep) = server.post("/api/sweeps", &slow_sweep(&[0.0, 0.1, 0.2, 0.3]));
    let points_url = server.api(&format!("/api/sweeps/{}/points", sweep["id"]));
    let (victim_point, victim_pid) = wait_for(30, "a point mid-run", || {
        let points = get(&points_url);
        points.as_array().unwrap().iter().find(|p| p["status"] == "leased" && p["progress"].as_f64() > Some(0.05)).map(
            |p| {
                let worker = p["worker"].as_str().unwrap();
                (p["id"].clone(), worker.rsplit(':').next().unwrap().parse::<u32>().unwrap())
            },
        )
    });
    // A batching worker may hold several points: each of them is the victim's.
    let held: Vec<String> = get(&points_url)
        .as_array()
        .unwrap()
        .iter()
        .filter(|p| {
            p["status"] == "leased"
                && p["worker"].as_str().and_then(|w| w.rsplit(':').next()) == Some(&victim_pid.to_string())
        })
        .map(|p| p["id"].to_string())
        .collect();
    assert!(held.contains(&victim_point.to_string()));
    let victim = workers.0.iter_mut().find(|c| c.id() == victim_pid).expect("the worker is one of ours");
    victim.kill().unwrap();
    victim.wait().unwrap();

    let summary = wait_done(&server, &sweep, 90);
    assert_eq!(
        (summary["counts"]["total"].as_i64(), summary["counts"]["done"].as_i64()),
        (Some(4), Some(4)),
        "{summary}"
    );
    let (header, rows) = results_csv(&server, &sweep);
    let ids = column(&header, &rows, "point_id");
    let mut unique = ids.clone();
    unique.dedup();
    assert_eq!((ids.len(), unique.len()), (4, 4));
    // A point's first expiry spends no attempt: one dead worker says nothing of the point.
    assert!(column(&header, &rows, "attempts").iter().all(|a| *a == "0"));
    for id in &held {
        let point = get(&format!("{}/api/points/{id}", server.url));
        assert_eq!(point["leases"][0]["ending"], "expired", "point {id}: {point}");
    }
    assert!(server.terminate().success());
}

#[test]
fn restarting_the_server_mid_sweep_loses_and_duplicates_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let server = Server::start(dir.path(), 2, 5.0);
    // Two lengths, so that with batching workers short points finish while long ones run.
    let mut spec = slow_sweep(&[0.0, 0.1, 0.2]);
    spec["base"].as_object_mut().unwrap().remove("window_strain");
    spec["axes"]["window_strain"] = json!([100, 300]);
    let (status, sweep) = server.post("/api/sweeps", &spec);
    assert_eq!(status, 201, "{sweep}");
    let url = server.api(&format!("/api/sweeps/{}", sweep["id"]));
    wait_for(60, "one point done and one running", || {
        let s = get(&url);
        Some(()).filter(|_| s["counts"]["done"].as_i64() >= Some(1) && s["counts"]["leased"].as_i64() >= Some(1))
    });
    let (header, before) = results_csv(&server, &sweep);
    assert!(server.terminate().success(), "the server stops cleanly on SIGTERM");

    let server = Server::start(dir.path(), 2, 5.0);
    let summary = wait_done(&server, &sweep, 90);
    assert_eq!(
        (summary["counts"]["total"].as_i64(), summary["counts"]["done"].as_i64()),
        (Some(6), Some(6)),
        "{summary}"
    );
    let (_, after) = results_csv(&server, &sweep);
    assert_eq!(after.len(), 6);
    assert!(
        column(&header, &after, "attempts").iter().all(|a| *a == "0"),
        "workers released their points at shutdown (an expired lease would count an attempt)"
    );
    for row in before.iter().filter(|r| r[1] == "done") {
        assert!(after.contains(row), "a result from before the restart changed: {row:?}");
    }
    assert_eq!(get(&server.api("/api/sweeps")).as_array().unwrap().len(), 1, "one sweep");
    assert!(server.terminate().success());
}

/// The README's "Sweeps over HTTP" commands, run as written with bash and curl against a server
/// on port 0 with its data in `./data` (only `YS` is changed, and the endless event stream left out).
#[test]
fn the_readme_curl_commands_work_as_written() {
    let readme = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/../README.md")).unwrap();
    let section = &readme[readme.find("## Sweeps over HTTP").expect("the README has the section")..];
    let start = section.find("```sh\n").unwrap() + "```sh\n".len();
    let block = &section[start..start + section[start..].find("```").unwrap()];
    let dir = tempfile::tempdir().unwrap();
    let server = Server::start(&dir.path().join("data"), 2, 30.0);
    let script: String = block
        .lines()
        .filter(|l| !l.contains("curl -sN"))
        .map(|l| if l.starts_with("YS=") { format!("YS={}", server.url) } else { l.to_string() })
        .collect::<Vec<_>>()
        .join("\n");
    let out = Command::new("bash")
        .arg("-euo")
        .arg("pipefail")
        .arg("-c")
        .arg(&script)
        .current_dir(dir.path())
        .output()
        .expect("bash");
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success(), "{stdout}\n{}", String::from_utf8_lossy(&out.stderr));
    assert!(stdout.contains(r#""points":9"#), "{stdout}");
    let csv = std::fs::read_to_string(dir.path().join("results.csv")).unwrap();
    assert_eq!(csv.lines().count(), 10);
    assert_eq!(csv.lines().skip(1).filter(|l| l.split(',').nth(1) == Some("done")).count(), 9);
    // The first session gives a clean answer: every point of the README's sweep converged.
    let header: Vec<&str> = csv.lines().next().unwrap().split(',').collect();
    let converged = header.iter().position(|c| *c == "converged").expect("a converged column");
    assert!(csv.lines().skip(1).all(|l| l.split(',').nth(converged) == Some("true")), "{csv}");
    assert!(server.terminate().success());
}

/// Local workers do not outlive a server killed without a shutdown: their stdin closes.
#[test]
fn local_workers_exit_when_the_server_is_killed() {
    let dir = tempfile::tempdir().unwrap();
    let mut server = Server::start(dir.path(), 2, 30.0);
    let pattern = format!("work --server {} ", server.url);
    let workers = || {
        let out = Command::new("pgrep").arg("-f").arg(&pattern).output().unwrap();
        String::from_utf8_lossy(&out.stdout).lines().count()
    };
    wait_for(10, "two local workers", || Some(()).filter(|_| workers() == 2));
    server.child.kill().unwrap();
    server.child.wait().unwrap();
    wait_for(10, "the orphaned workers to exit", || Some(()).filter(|_| workers() == 0));
}

/// The first start prints each token once, in full; the next prints where they are.
#[test]
fn tokens_are_printed_on_the_first_start_only() {
    let dir = tempfile::tempdir().unwrap();
    let first = Server::start(dir.path(), 0, 30.0);
    let (api, worker) = (first.token("api"), first.token("worker"));
    assert_eq!(first.token_notes[0], format!("api token (saved in {}): {api}", first.token_file("api").display()));
    assert_eq!(
        first.token_notes[1],
        format!("worker token (saved in {}): {worker}", first.token_file("worker").display())
    );
    assert!(first.terminate().success());
    let second = Server::start(dir.path(), 0, 30.0);
    assert_eq!(
        second.token_notes,
        [
            format!("api token: in {}", second.token_file("api").display()),
            format!("worker token: in {}", second.token_file("worker").display()),
        ]
    );
    assert_eq!((second.token("api"), second.token("worker")), (api, worker));
    assert!(second.terminate().success());
}

/// A worker without the token, or with a wrong one, stops at once and says why.
#[test]
fn a_worker_without_the_right_token_exits_saying_so() {
    let dir = tempfile::tempdir().unwrap();
    let server = Server::start(dir.path(), 0, 30.0);
    let run = |extra: &[&str]| {
        let out = Command::new(worker_bin())
            .args(["work", "--server", &server.url])
            .args(extra)
            .env_remove("YIELDSWEEP_WORKER_TOKEN")
            .env_remove("YIELDSWEEP_WORKER_TOKEN_FILE")
            .output()
            .unwrap();
        (out.status.code(), String::from_utf8_lossy(&out.stderr).into_owned())
    };
    let (code, stderr) = run(&[]);
    assert!(code == Some(2) && stderr.contains("needs its worker token"), "{code:?} {stderr}");
    let api = server.token("api");
    let (code, stderr) = run(&["--token", &api]);
    assert!(code == Some(2) && stderr.contains("refused the worker token (401)"), "{code:?} {stderr}");
    assert!(server.terminate().success());
}
