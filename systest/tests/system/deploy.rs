//! The deploy files without a cluster: the systemd units pass `systemd-analyze verify`, the
//! example environment file names only variables the binaries know, and the Slurm batch script
//! refuses a token others could read and execs the worker.

use std::os::unix::fs::PermissionsExt;
use std::process::Command;

use yieldsweep_systest::binaries::binaries;
use yieldsweep_systest::service::write_worker_token;
use yieldsweep_systest::{serial, skip_loudly};

use crate::repo_root;

#[test]
fn the_systemd_units_pass_systemd_analyze_verify() {
    let _serial = serial();
    if Command::new("systemd-analyze").arg("--version").output().is_err() {
        skip_loudly("the_systemd_units_pass_systemd_analyze_verify", "systemd-analyze is not installed");
        return;
    }
    // verify checks that ExecStart= is executable: point it at the binaries just built.
    let dir = tempfile::tempdir().unwrap();
    let bins = binaries();
    for unit in ["yieldsweep-server.service", "yieldsweep-worker@.service"] {
        let text = std::fs::read_to_string(repo_root().join("deploy/systemd").join(unit)).unwrap();
        assert!(text.contains("ExecStart=/usr/local/bin/yieldsweep-"), "{unit} starts the installed binary");
        let text = text
            .replace("/usr/local/bin/yieldsweep-server", bins.server.to_str().unwrap())
            .replace("/usr/local/bin/yieldsweep-worker", bins.worker.to_str().unwrap());
        std::fs::write(dir.path().join(unit), text).unwrap();
    }
    let out = Command::new("systemd-analyze")
        .arg("verify")
        .arg(dir.path().join("yieldsweep-server.service"))
        .arg(dir.path().join("yieldsweep-worker@1.service"))
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    eprintln!("systemd-analyze verify: exit {:?}, {} bytes of complaints", out.status.code(), stderr.len());
    // Any warning (an unknown key, a bad value) fails: systemd ignores them at run time.
    assert!(out.status.success() && stderr.trim().is_empty(), "systemd-analyze verify:\n{stderr}");
}

#[test]
fn the_example_environment_file_names_only_known_variables() {
    let _serial = serial();
    let bins = binaries();
    let help = |bin: &std::path::Path, args: &[&str]| {
        String::from_utf8(Command::new(bin).args(args).arg("--help").output().unwrap().stdout).unwrap()
    };
    let known = help(&bins.server, &[]) + &help(&bins.worker, &["work"]);
    let example = std::fs::read_to_string(repo_root().join("deploy/systemd/yieldsweep.env.example")).unwrap();
    let names: Vec<&str> = example
        .lines()
        .filter(|l| !l.trim_start().starts_with('#') && l.contains('='))
        .map(|l| l.split('=').next().unwrap().trim())
        .collect();
    assert!(names.len() >= 4, "{names:?}");
    for name in names {
        assert!(known.contains(&format!("[env: {name}=")), "{name} is neither a server nor a worker variable");
    }
}

/// Runs the batch script with bash, outside Slurm, with exactly `env`; returns (exit code, stdout, stderr).
fn run_script(env: &[(&str, &str)]) -> (Option<i32>, String, String) {
    let out = Command::new("bash")
        .arg(repo_root().join("deploy/slurm/yieldsweep-workers.sbatch"))
        .env_clear()
        .env("PATH", std::env::var_os("PATH").unwrap())
        .envs(env.iter().copied())
        .output()
        .unwrap();
    (out.status.code(), String::from_utf8_lossy(&out.stdout).into(), String::from_utf8_lossy(&out.stderr).into())
}

#[test]
fn the_batch_script_refuses_a_readable_token_and_execs_the_worker() {
    let _serial = serial();
    let dir = tempfile::tempdir().unwrap();
    let token = write_worker_token(dir.path());
    let token = token.to_str().unwrap();
    // A stand-in worker that shows how it was started: its pid is the script's if it was exec'd.
    let stub = dir.path().join("worker-stub");
    std::fs::write(
        &stub,
        "#!/bin/sh\necho \"stub pid=$$ ppid=$PPID args=$* file=$YIELDSWEEP_WORKER_TOKEN_FILE idle=$YIELDSWEEP_IDLE_EXIT name=$YIELDSWEEP_WORKER_NAME\"\n",
    )
    .unwrap();
    std::fs::set_permissions(&stub, std::fs::Permissions::from_mode(0o755)).unwrap();
    let stub = stub.to_str().unwrap();
    let server = ("YIELDSWEEP_SERVER", "http://127.0.0.1:9");
    let bin = ("YIELDSWEEP_WORKER_BIN", stub);

    let (code, _, stderr) = run_script(&[("YIELDSWEEP_WORKER_TOKEN_FILE", token), bin]);
    assert_eq!(code, Some(2), "no server URL: {stderr}");
    assert!(stderr.contains("YIELDSWEEP_SERVER"), "{stderr}");

    let (code, _, stderr) = run_script(&[server, bin]);
    assert_eq!(code, Some(2), "no token file: {stderr}");
    assert!(stderr.contains("YIELDSWEEP_WORKER_TOKEN_FILE"), "{stderr}");

    let (code, _, stderr) = run_script(&[
        server,
        bin,
        ("YIELDSWEEP_WORKER_TOKEN_FILE", token),
        ("YIELDSWEEP_WORKER_TOKEN", "x".repeat(40).as_str()),
    ]);
    assert_eq!(code, Some(2), "a token in the environment: {stderr}");
    assert!(stderr.contains("YIELDSWEEP_WORKER_TOKEN is set"), "{stderr}");

    std::fs::set_permissions(token, std::fs::Permissions::from_mode(0o644)).unwrap();
    let (code, _, stderr) = run_script(&[server, bin, ("YIELDSWEEP_WORKER_TOKEN_FILE", token)]);
    assert_eq!(code, Some(2), "a token others can read: {stderr}");
    assert!(stderr.contains("chmod 600"), "{stderr}");

    std::fs::set_permissions(token, std::fs::Permissions::from_mode(0o400)).unwrap();
    let env = [
        server,
        bin,
        ("YIELDSWEEP_WORKER_TOKEN_FILE", token),
        ("SLURM_ARRAY_JOB_ID", "41"),
        ("SLURM_ARRAY_TASK_ID", "7"),
    ];
    let (code, stdout, stderr) = run_script(&env);
    assert_eq!(code, Some(0), "{stderr}");
    let line =
        stdout.lines().find(|l| l.starts_with("stub ")).unwrap_or_else(|| panic!("the stub did not run: {stdout}"));
    assert!(line.contains(&format!("args=work file={token} idle=120 name=")), "{line}");
    assert!(line.ends_with(":slurm-41_7"), "{line}");
    // exec: the stub is the process bash started as (its parent is the test, not a shell).
    let ppid = line.split_whitespace().find_map(|w| w.strip_prefix("ppid=")).unwrap();
    assert_eq!(ppid, std::process::id().to_string(), "the script execs the worker: {line}");
}
