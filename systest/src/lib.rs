//! The harness of the system tests: the release binaries (built once per run), a server and
//! workers as processes holding the test tokens, HTTP as curl sends it, and a single-node Slurm
//! cluster in a temporary directory. The tests are in `tests/system/`.

pub mod binaries;
pub mod service;
pub mod slurm;

use std::process::{Child, ExitStatus};
use std::sync::{Mutex, MutexGuard};
use std::time::{Duration, Instant};

/// The system tests run one at a time: they share two cores, and timing matters to them (a
/// point caught mid-run, a lease expiring).
pub fn serial() -> MutexGuard<'static, ()> {
    static LOCK: Mutex<()> = Mutex::new(());
    LOCK.lock().unwrap_or_else(|poisoned| poisoned.into_inner())
}

/// Steps per second at which the worker runs a lattice point of `replicas` replicas at L = 64 on
/// this machine, on one core, measured on a short point (process start included). Tests that
/// count on a point outlasting some intervals size it from this rather than from the machine
/// they were written on (this one ran them twice as fast as that one).
pub fn lattice_steps_per_second(replicas: u32) -> f64 {
    let dir = tempfile::tempdir().expect("a temporary directory");
    let file = dir.path().join("calibration.json");
    // 4000 steps: gd 0.1, dt 0.01, a strain of 4.
    let spec = serde_json::json!({ "model": "lattice", "L": 64, "gd": 0.1, "replicas": replicas,
                                   "transient_strain": 0, "window_strain": 4, "series_points": 0 });
    std::fs::write(&file, spec.to_string()).expect("writing the calibration point");
    // Built (the first call builds the workspace) before the clock starts.
    let worker = &binaries::binaries().worker;
    let started = Instant::now();
    let out =
        std::process::Command::new(worker).args(["run", "--quiet"]).arg(&file).output().expect("running the worker");
    assert!(out.status.success(), "the calibration point failed: {}", String::from_utf8_lossy(&out.stderr));
    let rate = 4000.0 / started.elapsed().as_secs_f64();
    eprintln!("measured: {rate:.0} lattice steps per second (L = 64, {replicas} replicas, one core)");
    rate
}

/// Polls `check` every 100 ms until it returns `Some`, for at most `seconds`.
pub fn wait_for<T>(seconds: u64, what: &str, mut check: impl FnMut() -> Option<T>) -> T {
    let deadline = Instant::now() + Duration::from_secs(seconds);
    loop {
        if let Some(v) = check() {
            return v;
        }
        assert!(Instant::now() < deadline, "timed out after {seconds} s waiting for {what}");
        std::thread::sleep(Duration::from_millis(100));
    }
}

/// SIGTERM to `child`, then waits (at most 30 s) for its exit.
pub fn terminate(child: &mut Child) -> ExitStatus {
    service::signal(child.id(), nix::sys::signal::Signal::SIGTERM);
    wait_for(30, "the process to exit after SIGTERM", || child.try_wait().expect("waiting for the process"))
}

/// A TCP port on the loopback that was free a moment ago.
pub fn free_port() -> u16 {
    let listener = std::net::TcpListener::bind("127.0.0.1:0").expect("binding a loopback port");
    listener.local_addr().expect("its address").port()
}

pub fn is_root() -> bool {
    nix::unistd::geteuid().is_root()
}

/// Says, where nobody can miss it, that a test did not run and why: on the real stderr, which
/// the test harness does not capture (it captures `eprintln!`), so it shows even when the test passes.
pub fn skip_loudly(test: &str, why: &str) {
    use std::io::Write;
    let bar = "!".repeat(100);
    let _ = writeln!(std::io::stderr(), "\n{bar}\n!!! SKIPPED {test}: {why}\n{bar}\n");
}
