//! The worker binary end to end: `run POINT.json` prints the result as JSON. (Being an
//! integration test also makes `cargo test --workspace` build the binary that the server's
//! end-to-end tests spawn.)

use std::process::Command;

#[test]
fn run_prints_the_outcome_of_a_one_site_point() {
    let dir = tempfile::tempdir().unwrap();
    let point = dir.path().join("point.json");
    std::fs::write(&point, r#"{"model": "one_site", "alpha": 0.3, "window_strain": 20, "transient_strain": 5}"#)
        .unwrap();
    let out =
        Command::new(env!("CARGO_BIN_EXE_yieldsweep-worker")).arg("run").arg(&point).arg("--quiet").output().unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v["spec"]["alpha"], 0.3);
    assert!(v["scalars"].as_array().unwrap().iter().any(|s| s["name"] == "sigma" && s["value"].is_f64()));
}

/// `run --state FILE.npz` writes the lattice's final state as a NumPy archive: every array by
/// name, the final e1 field byte for byte what `--maps` writes; a one-site point is refused by
/// name before it runs.
#[test]
fn state_writes_the_final_fields_as_an_npz_archive() {
    let dir = tempfile::tempdir().unwrap();
    let point = dir.path().join("point.json");
    std::fs::write(
        &point,
        r#"{"model": "lattice", "L": 16, "alpha": 0.3, "window_strain": 0.5, "transient_strain": 0.5, "maps": ["e1"]}"#,
    )
    .unwrap();
    let state = dir.path().join("out/state.npz");
    let out = Command::new(env!("CARGO_BIN_EXE_yieldsweep-worker"))
        .args(["run", "--quiet", "--state"])
        .arg(&state)
        .arg("--maps")
        .arg(dir.path().join("maps"))
        .arg(&point)
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let zip = std::fs::read(&state).unwrap();
    assert_eq!(&zip[..4], b"PK\x03\x04");
    let names = [
        "e1",
        "e2",
        "e3",
        "e2_centre",
        "e2_half_width",
        "e3_centre",
        "e3_half_width",
        "plastic_events",
        "time",
        "strain",
    ];
    let has = |needle: &[u8]| zip.windows(needle.len()).any(|w| w == needle);
    for name in names {
        assert!(has(format!("{name}.npy").as_bytes()), "{name} missing");
    }
    // Ten arrays: eight L x L maps of float64 and two scalars, each with a 128-byte header at most.
    assert!(zip.len() > 8 * 16 * 16 * 8 && zip.len() < 8 * 16 * 16 * 8 + 10 * 400, "{} bytes", zip.len());
    let e1 = std::fs::read(dir.path().join("maps/e1.npy")).unwrap();
    assert!(has(&e1), "the archive's e1 is not the final e1 map");

    std::fs::write(&point, r#"{"model": "one_site", "alpha": 0.3, "window_strain": 20, "transient_strain": 5}"#)
        .unwrap();
    let out = Command::new(env!("CARGO_BIN_EXE_yieldsweep-worker"))
        .args(["run", "--state"])
        .arg(&state)
        .arg(&point)
        .output()
        .unwrap();
    assert!(!out.status.success());
    let why = String::from_utf8_lossy(&out.stderr);
    assert!(why.contains("--state") && why.contains("lattice"), "{why}");
}

/// `--threads` spreads a lattice point's steps over threads without changing its result, and a
/// count out of range is refused by name before anything runs.
#[test]
fn threads_change_no_result_and_zero_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let point = dir.path().join("point.json");
    std::fs::write(
        &point,
        r#"{"model": "lattice", "L": 16, "alpha": 0.3, "window_strain": 0.5, "transient_strain": 0.5}"#,
    )
    .unwrap();
    let run = |threads: &str| {
        Command::new(env!("CARGO_BIN_EXE_yieldsweep-worker"))
            .args(["run", "--quiet", "--threads", threads])
            .arg(&point)
            .output()
            .unwrap()
    };
    let (one, three) = (run("1"), run("3"));
    assert!(one.status.success(), "{}", String::from_utf8_lossy(&one.stderr));
    assert!(three.status.success(), "{}", String::from_utf8_lossy(&three.stderr));
    assert_eq!(one.stdout, three.stdout, "the result depends on the thread count");
    let zero = run("0");
    assert!(!zero.status.success());
    let why = String::from_utf8_lossy(&zero.stderr);
    assert!(why.contains("--threads") && why.contains("1..=256"), "{why}");
}

/// `run --checkpoint FILE`: a lattice point killed (SIGKILL) twice while it runs finishes from
/// its snapshots with the uninterrupted run's result, byte for byte (series and maps included);
/// each kill loses less than a checkpoint interval and a chunk of work.
#[test]
fn a_point_killed_twice_resumes_from_its_checkpoints_bit_identical() {
    use std::time::{Duration, Instant, SystemTime};
    let dir = tempfile::tempdir().unwrap();
    let point = dir.path().join("point.json");
    std::fs::write(
        &point,
        r#"{"model": "lattice", "L": 64, "alpha": 0.3, "gd": 0.1, "replicas": 2, "min_strain": 12,
            "max_strain": 24, "window_strain": 12, "maps": ["accumulated_e2"]}"#,
    )
    .unwrap();
    let snap = dir.path().join("point.snap");
    let worker = || {
        let mut c = Command::new(env!("CARGO_BIN_EXE_yieldsweep-worker"));
        c.args(["run", "--full"]).arg(&point);
        c
    };
    let started = Instant::now();
    let whole = worker().arg("--quiet").output().unwrap();
    assert!(whole.status.success(), "{}", String::from_utf8_lossy(&whole.stderr));
    let whole_secs = started.elapsed().as_secs_f64();
    let interval = 0.6;
    let resumable = || {
        let mut c = worker();
        c.arg("--checkpoint").arg(&snap).args(["--checkpoint-minutes", "0.01"]);
        c.stdout(std::process::Stdio::piped()).stderr(std::process::Stdio::piped());
        c
    };
    for kill in 1..=2 {
        let before = std::fs::metadata(&snap).and_then(|m| m.modified()).ok();
        let mut child = resumable().spawn().unwrap();
        // Kill once this run has written a snapshot of its own, and a little after.
        let deadline = Instant::now() + Duration::from_secs(120);
        while std::fs::metadata(&snap).and_then(|m| m.modified()).ok() == before {
            assert!(Instant::now() < deadline, "no checkpoint written");
            assert!(child.try_wait().unwrap().is_none(), "the point ended before a checkpoint");
            std::thread::sleep(Duration::from_millis(20));
        }
        std::thread::sleep(Duration::from_secs_f64(0.4 * interval));
        child.kill().unwrap();
        let killed_at = SystemTime::now();
        let out = child.wait_with_output().unwrap();
        assert!(!out.status.success(), "kill {kill}: the point finished first");
        let written = std::fs::metadata(&snap).unwrap().modified().unwrap();
        let lost = killed_at.duration_since(written).unwrap_or_default().as_secs_f64();
        eprintln!(
            "measured: kill {kill} lost {lost:.2} s of work (interval {interval} s; the whole run {whole_secs:.1} s)"
        );
        assert!(lost < interval + 1.0, "kill {kill} lost {lost:.2} s");
        let log = String::from_utf8_lossy(&out.stderr);
        assert_eq!(log.contains("resuming from"), kill > 1, "{log}");
    }
    let last = resumable().output().unwrap();
    assert!(last.status.success(), "{}", String::from_utf8_lossy(&last.stderr));
    assert!(String::from_utf8_lossy(&last.stderr).contains("resuming from"));
    assert!(last.stdout == whole.stdout, "the resumed result differs from the uninterrupted one");
    assert!(!snap.exists(), "the checkpoint of a finished point is removed");

    // A snapshot of another point is refused by name, and left as it was.
    let mut child = resumable().spawn().unwrap();
    while !snap.exists() {
        std::thread::sleep(Duration::from_millis(20));
    }
    child.kill().unwrap();
    child.wait().unwrap();
    let kept = std::fs::read(&snap).unwrap();
    std::fs::write(&point, r#"{"model": "lattice", "L": 64, "alpha": 0.2, "window_strain": 1, "transient_strain": 1}"#)
        .unwrap();
    let other = resumable().output().unwrap();
    assert!(!other.status.success());
    let why = String::from_utf8_lossy(&other.stderr);
    assert!(why.contains("resuming from") && why.contains("snapshot of point"), "{why}");
    assert_eq!(std::fs::read(&snap).unwrap(), kept);
}
