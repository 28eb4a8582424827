//! `deploy/slurm/yieldsweep-workers.sbatch` submitted with sbatch to a real single-node Slurm,
//! its array tasks serving a yieldsweep-server on loopback (`--workers 0`): a sweep completes and
//! Slurm's completion record says every task COMPLETED; a task cancelled mid-point hands its
//! point back, one whose worker is killed outright loses it to lease expiry, and each point is
//! counted once.

use std::path::PathBuf;
use std::sync::MutexGuard;

use nix::sys::signal::Signal;
use serde_json::Value;
use yieldsweep_systest::binaries::binaries;
use yieldsweep_systest::service::{signal, write_worker_token, Api, Server, ServerConfig};
use yieldsweep_systest::slurm::{self, Cluster};
use yieldsweep_systest::{free_port, serial, skip_loudly, wait_for};

use crate::{one_site_sweep, repo_root};

/// What each test here runs in: a cluster, a server on loopback with no local workers, and a
/// worker token file. Dropped in this order: the jobs end while their server is still up.
struct Setup {
    cluster: Cluster,
    server: Server,
    token: PathBuf,
    _dir: tempfile::TempDir,
    _serial: MutexGuard<'static, ()>,
}

impl Setup {
    /// `None` (said loudly) where Slurm cannot run.
    fn start(test: &str, lease_seconds: f64) -> Option<Setup> {
        let serial = serial();
        if let Some(why) = slurm::unavailable() {
            skip_loudly(test, why);
            return None;
        }
        let cluster = Cluster::start();
        let dir = tempfile::tempdir().unwrap();
        let server = Server::start(&ServerConfig {
            data_dir: dir.path().join("data"),
            port: free_port(),
            lease_seconds,
            max_attempts: 3,
            log: dir.path().join("server.log"),
        });
        let token = write_worker_token(dir.path());
        Some(Setup { cluster, server, token, _dir: dir, _serial: serial })
    }

    /// Submits the batch script as array `array` (`1-4%2`) with more sbatch options `extra`,
    /// with the environment a user would export.
    fn submit_workers(&self, array: &str, idle_exit: u64, extra: &[&str]) -> u32 {
        self.submit_workers_with(array, idle_exit, extra, &[])
    }

    /// [`Setup::submit_workers`] with more variables exported to the tasks.
    fn submit_workers_with(&self, array: &str, idle_exit: u64, extra: &[&str], env: &[(&str, &str)]) -> u32 {
        let jobs = self.cluster.jobs_dir();
        let array = format!("--array={array}");
        let output = format!("--output={}/%A_%a.log", jobs.display());
        let chdir = format!("--chdir={}", jobs.display());
        let args: Vec<&str> = [array.as_str(), &output, &chdir].into_iter().chain(extra.iter().copied()).collect();
        let idle_exit = idle_exit.to_string();
        let common = [
            ("YIELDSWEEP_SERVER", self.server.api.url.as_str()),
            ("YIELDSWEEP_WORKER_TOKEN_FILE", self.token.to_str().unwrap()),
            ("YIELDSWEEP_WORKER_BIN", binaries().worker.to_str().unwrap()),
            ("YIELDSWEEP_IDLE_EXIT", idle_exit.as_str()),
            ("YIELDSWEEP_POLL_MS", "200"),
            // One point per worker, so that a signal to a task hits exactly one point and the
            // attempts can be counted point by point; batches of one-site points under
            // kills are the soak test's.
            ("YIELDSWEEP_WORKER_BATCH", "1"),
        ];
        let vars: Vec<(&str, &str)> = common.into_iter().chain(env.iter().copied()).collect();
        let job = self.cluster.sbatch(&repo_root().join("deploy/slurm/yieldsweep-workers.sbatch"), &args, &vars);
        eprintln!("sbatch {} deploy/slurm/yieldsweep-workers.sbatch: job {job}", args.join(" "));
        job
    }
}

/// The array task a worker name (`HOST:slurm-JOB_TASK`, set by the batch script) belongs to.
fn array_task(worker: &Value, cluster: &Cluster, job: u32) -> Option<u32> {
    worker.as_str()?.strip_prefix(&format!("{}:slurm-{job}_", cluster.host))?.parse().ok()
}

/// Waits until the array's tasks have all left the queue; returns the most seen running at once.
fn wait_for_array(cluster: &Cluster, job: u32, seconds: u64) -> usize {
    let mut most_running = 0;
    wait_for(seconds, &format!("array job {job} to leave the queue"), || {
        let tasks = cluster.queued(job);
        most_running = most_running.max(tasks.iter().filter(|(_, state)| state == "RUNNING").count());
        tasks.is_empty().then_some(())
    });
    most_running
}

/// Waits for the completion file to hold `tasks` records of the array; prints them.
fn completions(cluster: &Cluster, job: u32, tasks: usize) -> Vec<slurm::Completion> {
    let records =
        wait_for(15, "the job-completion records", || Some(cluster.completions(job)).filter(|c| c.len() >= tasks));
    for record in &records {
        eprintln!("jobcomp: {}", record.line);
    }
    records
}

#[test]
fn a_job_array_of_workers_completes_a_sweep_and_slurm_records_every_task_completed() {
    let Some(setup) =
        Setup::start("a_job_array_of_workers_completes_a_sweep_and_slurm_records_every_task_completed", 5.0)
    else {
        return;
    };
    let (cluster, server) = (&setup.cluster, &setup.server);
    // 8 points of about 0.6 s.
    let sweep = server.api.submit(&one_site_sweep("slurm array", &[0.0, 0.1, 0.2, 0.3], 2, 100.0));

    // Four workers, two at a time: the last two find the queue empty and leave after 3 s.
    let job = setup.submit_workers("1-4%2", 3, &[]);
    let most_running = wait_for_array(cluster, job, 120);
    eprintln!("array job {job}: at most {most_running} tasks running at once (throttle %2)");
    assert!((1..=2).contains(&most_running), "the %2 throttle held: {most_running} running at once");

    let summary = server.api.sweep(sweep);
    assert_eq!((summary["status"].as_str(), summary["counts"]["done"].as_i64()), (Some("done"), Some(8)), "{summary}");
    let points = server.api.points(sweep);
    for point in &points {
        assert!(
            array_task(&point["worker"], cluster, job).is_some(),
            "point {} ran outside the array: {point}",
            point["id"]
        );
    }
    let mut tasks: Vec<u32> = points.iter().filter_map(|p| array_task(&p["worker"], cluster, job)).collect();
    tasks.sort_unstable();
    tasks.dedup();
    eprintln!("points done by array tasks {tasks:?}");

    let records = completions(cluster, job, 4);
    let mut done: Vec<(Option<u32>, &str, &str)> =
        records.iter().map(|r| (r.array_task, r.state.as_str(), r.exit_code.as_str())).collect();
    done.sort_unstable();
    assert_eq!(
        done,
        (1..=4).map(|t| (Some(t), "COMPLETED", "0:0")).collect::<Vec<_>>(),
        "every array task exited 0 once the queue was empty"
    );
}

/// A point of `sweep` at least 10 % run by one of the array's tasks, other than `except`.
fn point_mid_run(api: &Api, sweep: i64, cluster: &Cluster, job: u32, except: Option<i64>) -> Option<(i64, u32)> {
    api.points(sweep).iter().find_map(|p| {
        let id = p["id"].as_i64()?;
        let running = p["status"] == "leased" && p["progress"].as_f64() > Some(0.1) && Some(id) != except;
        running.then(|| array_task(&p["worker"], cluster, job).map(|task| (id, task)))?
    })
}

fn point_of(api: &Api, sweep: i64, id: i64) -> Value {
    api.points(sweep).into_iter().find(|p| p["id"] == id).expect("the point is in its sweep")
}

#[test]
fn scancel_mid_point_hands_the_point_back_and_nothing_is_counted_twice() {
    // Leases of 6 s (heartbeats every 2 s): a loaded machine does not expire a live worker's
    // lease, and the killed worker's expires soon enough.
    let Some(setup) = Setup::start("scancel_mid_point_hands_the_point_back_and_nothing_is_counted_twice", 6.0) else {
        return;
    };
    let (cluster, api) = (&setup.cluster, &setup.server.api);
    // 6 points of about 7 s on an idle core (several 2 s heartbeats each), so that one is caught
    // mid-run however fast the machine is.
    let sweep = api.submit(&one_site_sweep("scancel", &[0.0, 0.1, 0.2], 2, 1200.0));
    // Idle exit well past the lease, so a survivor is still there when a killed task's lease expires.
    let job = setup.submit_workers("1-3%2", 15, &[]);
    let name = |task: u32| format!("{}:slurm-{job}_{task}", cluster.host);

    // scancel: SIGTERM to the batch process, which is the worker (exec'd): it releases its point.
    let (released, task) = wait_for(60, "a point mid-run", || point_mid_run(api, sweep, cluster, job, None));
    cluster.output("scancel", &[&format!("{job}_{task}")]);
    let back = wait_for(20, "the cancelled task's point to leave it", || {
        Some(point_of(api, sweep, released)).filter(|p| p["status"] == "queued" || p["worker"] != name(task).as_str())
    });
    eprintln!(
        "scancel {job}_{task} at point {released}: now {} (worker {}), attempts {}",
        back["status"], back["worker"], back["attempts"]
    );
    assert_eq!(back["attempts"], 0, "a point handed back counts no attempt: {back}");

    // SIGKILL to the worker, as the OOM killer or a dying node would: no chance to hand the point
    // back; the server's lease expiry requeues it. (scancel --signal=KILL would not do: Slurm
    // turns it into a cancel, SIGTERM first.)
    let (expired, killed) =
        wait_for(60, "another point mid-run", || point_mid_run(api, sweep, cluster, job, Some(released)));
    signal(cluster.batch_pid(job, killed), Signal::SIGKILL);
    // How each lease ended is in the point's own JSON (`leases`), not in its sweep's list.
    let requeued = wait_for(30, "the killed task's lease to expire", || {
        let p = api.point(expired);
        p["leases"].as_array().is_some_and(|l| l.iter().any(|e| e["ending"] == "expired")).then_some(p)
    });
    eprintln!(
        "kill -9 of task {job}_{killed}'s worker at point {expired}: now {} (worker {}), attempts {}",
        requeued["status"], requeued["worker"], requeued["attempts"]
    );

    wait_for_array(cluster, job, 120);
    let summary = api.sweep(sweep);
    assert_eq!(
        (summary["status"].as_str(), summary["counts"]["total"].as_i64(), summary["counts"]["done"].as_i64()),
        (Some("done"), Some(6), Some(6)),
        "{summary}\npoints: {:#?}",
        api.points(sweep)
            .iter()
            .map(|p| (&p["id"], &p["status"], &p["attempts"], &p["last_error"]))
            .collect::<Vec<_>>()
    );
    let results = api.results(sweep);
    let mut ids = results.column("point_id");
    ids.sort_unstable();
    ids.dedup();
    assert_eq!((results.rows.len(), ids.len()), (6, 6), "one result per point");
    // A point's first expiry spends no attempt: one dead worker says nothing of the point.
    for (id, attempts) in results.column("point_id").iter().zip(results.column("attempts")) {
        assert_eq!(attempts, "0", "attempts of point {id}");
    }
    eprintln!("attempts: point {released} (handed back) 0, point {expired} (killed once) 0, the other 4 points 0");
    let log = cluster.task_log(job, task);
    assert!(
        log.contains(&format!("point {released}: release sent")),
        "the cancelled worker released its point:\n{log}"
    );

    let records = completions(cluster, job, 3);
    let state = |t: u32| records.iter().find(|r| r.array_task == Some(t)).map(|r| r.state.as_str());
    assert_eq!(state(task), Some("CANCELLED"));
    let killed_record = records.iter().find(|r| r.array_task == Some(killed)).expect("the killed task's record");
    assert_eq!((killed_record.state.as_str(), killed_record.exit_code.as_str()), ("FAILED", "0:9"));
    for t in (1..=3).filter(|t| *t != task && *t != killed) {
        assert_eq!(state(t), Some("COMPLETED"), "task {t}");
    }
}

#[test]
fn a_worker_signalled_before_its_time_limit_hands_its_point_back_and_completes() {
    // A long lease: a point back in the queue within the test was released, not expired.
    let Some(setup) = Setup::start("a_worker_signalled_before_its_time_limit_hands_its_point_back_and_completes", 60.0)
    else {
        return;
    };
    let (cluster, api) = (&setup.cluster, &setup.server.api);
    // More work than the job's minute: points of about 12 s.
    let sweep = api.submit(&one_site_sweep("time limit", &[0.0, 0.1, 0.2, 0.3], 2, 2000.0));
    // A one-minute limit and SIGTERM 50 s before it. Slurm checks time limits every 30 s, so the
    // signal comes 10 to 40 s after the start.
    let job = setup.submit_workers("1-1", 120, &["--time=1", "--signal=B:TERM@50"]);
    let started = std::time::Instant::now();
    let record = wait_for(90, "the task to end", || {
        std::thread::sleep(std::time::Duration::from_millis(400));
        cluster.completions(job).pop()
    });
    eprintln!("jobcomp after {:.0} s: {}", started.elapsed().as_secs_f64(), record.line);
    assert_eq!(
        (record.state.as_str(), record.exit_code.as_str()),
        ("COMPLETED", "0:0"),
        "not TIMEOUT: it left in time"
    );
    let log = cluster.task_log(job, 1);
    let released = log
        .lines()
        .find_map(|l| l.strip_prefix("worker: point ")?.strip_suffix(": release sent")?.parse::<i64>().ok())
        .unwrap_or_else(|| panic!("the worker handed no point back:\n{log}"));
    let point = point_of(api, sweep, released);
    eprintln!("point {released} after the signal: {} with attempts {}", point["status"], point["attempts"]);
    assert_eq!((point["status"].as_str(), point["attempts"].as_i64()), (Some("queued"), Some(0)), "{point}");
    assert_eq!(api.post(&format!("/api/sweeps/{sweep}/cancel"), &serde_json::json!({})).0, 200);
}

/// A lattice point that needs about three tasks' worth of time under a one-minute limit (each
/// task is signalled 10 to 40 s after it starts: Slurm checks the limits every 30 s) completes across successive array tasks: each
/// leaves a snapshot before it hands the point back, the next resumes from it, and the result is
/// the one of the same point run offline without interruption.
#[test]
fn a_point_longer_than_the_time_limit_completes_across_array_tasks_bit_identical() {
    let Some(setup) =
        Setup::start("a_point_longer_than_the_time_limit_completes_across_array_tasks_bit_identical", 60.0)
    else {
        return;
    };
    let (cluster, api) = (&setup.cluster, &setup.server.api);
    // About 100 s of one core on this machine: more than two tasks' 40 s at most.
    let window = (100.0 * yieldsweep_systest::lattice_steps_per_second(2) * 0.001 - 40.0).max(240.0).round();
    let spec = serde_json::json!({ "model": "lattice", "L": 64, "gd": 0.1, "replicas": 2,
                                   "transient_strain": 40, "window_strain": window, "series_points": 100 });
    let sweep = api.submit(&serde_json::json!({ "name": "time limits", "base": spec, "axes": { "alpha": [0.3] } }));
    let id = api.points(sweep)[0]["id"].as_i64().unwrap();
    // The uninterrupted run, offline, on the other core meanwhile.
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("point.json");
    std::fs::write(&file, api.point(id)["spec"].to_string()).unwrap();
    let offline = std::process::Command::new(&binaries().worker)
        .args(["run", "--quiet"])
        .arg(&file)
        .stdout(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    // One task at a time, each with a one-minute limit and SIGTERM 50 s before it.
    let limits = ["--time=1", "--signal=B:TERM@50"];
    let job = setup.submit_workers_with("1-8%1", 2, &limits, &[("YIELDSWEEP_CHECKPOINT_MINUTES", "0.1")]);
    let started = std::time::Instant::now();
    let done = wait_for(400, "the point to be done", || Some(api.point(id)).filter(|p| p["status"] == "done"));
    eprintln!("the point done after {:.0} s, resumed {} times", started.elapsed().as_secs_f64(), done["resumes"]);
    assert!(done["resumes"].as_i64() >= Some(2), "it took three tasks at least: {done}");
    assert_eq!(done["attempts"], 0, "every hand-over was a release, not an expiry: {done}");
    wait_for_array(cluster, job, 120);
    let whole: Value = serde_json::from_slice(&offline.wait_with_output().unwrap().stdout).unwrap();
    for field in ["scalars", "convergence", "warnings", "steps"] {
        assert_eq!(done["result"][field], whole[field], "{field} differs from the uninterrupted run");
    }
    let records = completions(cluster, job, 1);
    for r in &records {
        assert_ne!(r.state, "TIMEOUT", "every task left before its limit: {}", r.line);
    }
}
