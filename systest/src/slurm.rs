//! A single-node Slurm cluster in a temporary directory: Debian's `slurm-wlm` and `munge`, this
//! host as both the controller and the one node, on loopback ports of its own. There is no
//! accounting daemon, so the job-completion file (`jobcomp/filetxt`) is the scheduler's record of
//! finished jobs.
//!
//! Slurm's daemons run as root. The packages are installed with apt-get when missing. On drop,
//! even when the test failed, the jobs are cancelled and every daemon this cluster started is
//! stopped by its pid (munged only if it was not already running); then the directory goes.

use std::fs::File;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::sync::Once;
use std::time::{Duration, Instant};

use nix::sys::signal::{kill, Signal};
use nix::unistd::Pid;

use crate::{free_port, is_root, wait_for};

/// Why Slurm cannot run here, when it cannot.
pub fn unavailable() -> Option<&'static str> {
    (!is_root()).then_some("Slurm's daemons must run as root and this test is not root (CI runs it as root)")
}

/// `apt-get install slurm-wlm munge` unless their programs are already there.
fn ensure_installed() {
    static INSTALL: Once = Once::new();
    INSTALL.call_once(|| {
        let programs =
            ["/usr/sbin/slurmctld", "/usr/sbin/slurmd", "/usr/bin/sbatch", "/usr/sbin/munged", "/usr/bin/munge"];
        if programs.iter().all(|p| Path::new(p).is_file()) {
            return;
        }
        eprintln!("systest: installing slurm-wlm and munge with apt-get");
        for args in [&["update", "-qq"][..], &["install", "-y", "-qq", "slurm-wlm", "munge"]] {
            let out = Command::new("apt-get")
                .args(args)
                .env("DEBIAN_FRONTEND", "noninteractive")
                .output()
                .expect("running apt-get");
            assert!(out.status.success(), "apt-get {args:?} failed:\n{}", String::from_utf8_lossy(&out.stderr));
        }
    });
}

fn munge_works() -> bool {
    Command::new("sh")
        .args(["-c", "munge -n | unmunge"])
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .status()
        .is_ok_and(|s| s.success())
}

/// Starts munged as the `munge` user unless one already answers; returns its pid if it started it.
fn start_munged() -> Option<Pid> {
    if munge_works() {
        return None;
    }
    std::fs::create_dir_all("/run/munge").expect("creating /run/munge");
    for (program, args) in
        [("chown", &["munge:munge", "/run/munge"][..]), ("runuser", &["-u", "munge", "--", "/usr/sbin/munged"])]
    {
        let out = Command::new(program).args(args).output().unwrap_or_else(|e| panic!("{program}: {e}"));
        assert!(out.status.success(), "{program} {args:?} failed:\n{}", String::from_utf8_lossy(&out.stderr));
    }
    wait_for(10, "munged to answer (munge -n | unmunge)", || munge_works().then_some(()));
    let pid = std::fs::read_to_string("/run/munge/munged.pid").expect("munged's pid file");
    Some(Pid::from_raw(pid.trim().parse().expect("a pid in /run/munge/munged.pid")))
}

fn short_hostname() -> String {
    let out = Command::new("hostname").arg("-s").output().expect("hostname -s");
    String::from_utf8(out.stdout).expect("a UTF-8 host name").trim().to_string()
}

/// Memory for the node: a bit under the machine's, which slurmd checks it against.
fn node_memory_mb() -> u64 {
    let meminfo = std::fs::read_to_string("/proc/meminfo").expect("/proc/meminfo");
    let kb: u64 = meminfo
        .lines()
        .find_map(|l| l.strip_prefix("MemTotal:"))
        .and_then(|v| v.trim().trim_end_matches("kB").trim().parse().ok())
        .expect("MemTotal in /proc/meminfo");
    kb / 1024 * 9 / 10
}

/// One finished job as the job-completion file records it.
#[derive(Debug, Clone)]
pub struct Completion {
    pub array_task: Option<u32>,
    pub state: String,
    pub exit_code: String,
    /// The whole line, as Slurm wrote it.
    pub line: String,
}

impl Completion {
    /// Parses a `jobcomp/filetxt` line (`JobId=5 ... JobState=COMPLETED ... ArrayJobId=4 ArrayTaskId=1 ...`)
    /// if it is one of `array_job`'s tasks.
    fn parse(line: &str, array_job: u32) -> Option<Completion> {
        let field = |key: &str| {
            line.split_whitespace().find_map(|kv| kv.strip_prefix(key).and_then(|rest| rest.strip_prefix('=')))
        };
        if field("ArrayJobId")?.parse::<u32>().ok()? != array_job {
            return None;
        }
        Some(Completion {
            array_task: field("ArrayTaskId").and_then(|t| t.parse().ok()),
            state: field("JobState")?.to_string(),
            exit_code: field("ExitCode").unwrap_or_default().to_string(),
            line: line.to_string(),
        })
    }
}

#[derive(Debug)]
pub struct Cluster {
    dir: tempfile::TempDir,
    conf: PathBuf,
    pub host: String,
    daemons: Vec<(&'static str, Child)>,
    munged: Option<Pid>,
}

impl Cluster {
    /// Installs what is missing, starts munged (if needed), slurmctld and slurmd, and returns
    /// once the node is idle. Panics unless run as root: check [`unavailable`] first.
    pub fn start() -> Cluster {
        ensure_installed();
        let dir = tempfile::Builder::new().prefix("yieldsweep-slurm-").tempdir().expect("a temporary directory");
        for sub in ["state", "spool", "log", "jobs"] {
            std::fs::create_dir(dir.path().join(sub)).expect("creating the cluster's directories");
        }
        let host = short_hostname();
        let conf = dir.path().join("slurm.conf");
        std::fs::write(&conf, slurm_conf(dir.path(), &host)).expect("writing slurm.conf");
        // From here on, drop cleans up whatever was started.
        let mut cluster = Cluster { munged: start_munged(), dir, conf, host, daemons: Vec::new() };
        cluster.spawn("slurmctld");
        cluster.spawn("slurmd");
        wait_for(30, "the Slurm node to be idle (sinfo)", || {
            let state = cluster.output("sinfo", &["-h", "-o", "%T"]);
            (state.trim() == "idle").then_some(())
        });
        cluster
    }

    fn spawn(&mut self, daemon: &'static str) {
        let log = File::create(self.dir.path().join("log").join(format!("{daemon}.out"))).expect("a daemon log");
        let child = Command::new(format!("/usr/sbin/{daemon}"))
            .arg("-D")
            .arg("-f")
            .arg(&self.conf)
            .stdin(Stdio::null())
            .stdout(log.try_clone().expect("a log handle"))
            .stderr(log)
            .spawn()
            .unwrap_or_else(|e| panic!("starting {daemon}: {e}"));
        self.daemons.push((daemon, child));
    }

    /// Where job output files go: `jobs/` in the cluster's directory.
    pub fn jobs_dir(&self) -> PathBuf {
        self.dir.path().join("jobs")
    }

    /// A Slurm client command pointed at this cluster.
    pub fn command(&self, program: &str) -> Command {
        let mut command = Command::new(program);
        command.env("SLURM_CONF", &self.conf);
        command
    }

    /// Runs a client command; returns its stdout, panicking with its stderr if it failed.
    pub fn output(&self, program: &str, args: &[&str]) -> String {
        let out = self.command(program).args(args).output().unwrap_or_else(|e| panic!("{program}: {e}"));
        assert!(out.status.success(), "{program} {args:?} failed: {}", String::from_utf8_lossy(&out.stderr));
        String::from_utf8_lossy(&out.stdout).into_owned()
    }

    /// `sbatch --parsable ARGS SCRIPT` with exactly the environment `env` (plus PATH and
    /// SLURM_CONF), which the job inherits; returns the job id.
    pub fn sbatch(&self, script: &Path, args: &[&str], env: &[(&str, &str)]) -> u32 {
        let out = Command::new("sbatch")
            .env_clear()
            .env("PATH", std::env::var_os("PATH").unwrap_or_default())
            .env("SLURM_CONF", &self.conf)
            .envs(env.iter().copied())
            .arg("--parsable")
            .args(args)
            .arg(script)
            .output()
            .expect("running sbatch");
        assert!(out.status.success(), "sbatch failed: {}", String::from_utf8_lossy(&out.stderr));
        let stdout = String::from_utf8_lossy(&out.stdout);
        stdout
            .trim()
            .split(';')
            .next()
            .and_then(|id| id.parse().ok())
            .unwrap_or_else(|| panic!("sbatch said {stdout:?}"))
    }

    /// The tasks of array job `job` still in the queue: (task id, state such as PENDING or RUNNING).
    pub fn queued(&self, job: u32) -> Vec<(u32, String)> {
        self.output("squeue", &["-h", "-r", "-o", "%F %K %T"])
            .lines()
            .filter_map(|l| {
                let mut f = l.split_whitespace();
                let (array_job, task, state) = (f.next()?.parse::<u32>().ok()?, f.next()?.parse().ok()?, f.next()?);
                (array_job == job).then(|| (task, state.to_string()))
            })
            .collect()
    }

    /// The pid of the batch process of task `task` of array job `job` (the worker, which the
    /// batch script execs), from `scontrol listpids`.
    pub fn batch_pid(&self, job: u32, task: u32) -> u32 {
        let own_id = self
            .output("squeue", &["-h", "-r", "-o", "%F %K %A"])
            .lines()
            .find_map(|l| l.strip_prefix(&format!("{job} {task} ")).map(|id| id.trim().to_string()))
            .unwrap_or_else(|| panic!("task {job}_{task} is not in the queue"));
        self.output("scontrol", &["listpids", &own_id])
            .lines()
            .find_map(|l| {
                let fields: Vec<&str> = l.split_whitespace().collect();
                (fields.get(2) == Some(&"batch")).then(|| fields[0].parse().ok())?
            })
            .unwrap_or_else(|| panic!("no batch process for job {own_id} ({job}_{task})"))
    }

    /// The job-completion file's records of array job `job`'s tasks.
    pub fn completions(&self, job: u32) -> Vec<Completion> {
        let text = std::fs::read_to_string(self.dir.path().join("jobcomp.txt")).unwrap_or_default();
        text.lines().filter_map(|l| Completion::parse(l, job)).collect()
    }

    /// Output file of one array task, when submitted with `--output=JOBS_DIR/%A_%a.log`.
    pub fn task_log(&self, job: u32, task: u32) -> String {
        std::fs::read_to_string(self.jobs_dir().join(format!("{job}_{task}.log"))).unwrap_or_default()
    }

    fn log_tails(&self) -> String {
        let mut out = String::new();
        for name in ["slurmctld.log", "slurmd.log", "slurmctld.out", "slurmd.out"] {
            let text = std::fs::read_to_string(self.dir.path().join("log").join(name)).unwrap_or_default();
            let lines: Vec<&str> = text.lines().collect();
            out += &format!("--- {name} (last 30 lines)\n{}\n", lines[lines.len().saturating_sub(30)..].join("\n"));
        }
        out
    }
}

impl Drop for Cluster {
    fn drop(&mut self) {
        if std::thread::panicking() {
            eprintln!("{}", self.log_tails());
        }
        // Jobs first, while slurmd is there to end their steps.
        let _ = self.command("scancel").args(["--user", "root"]).status();
        let deadline = Instant::now() + Duration::from_secs(30);
        while Instant::now() < deadline {
            match self.command("squeue").args(["-h", "-o", "%i"]).output() {
                Ok(out) if out.status.success() && !out.stdout.is_empty() => {
                    std::thread::sleep(Duration::from_millis(200))
                }
                _ => break,
            }
        }
        for (name, child) in self.daemons.iter_mut().rev() {
            stop(name, Pid::from_raw(child.id() as i32));
            let _ = child.wait();
        }
        if let Some(pid) = self.munged {
            stop("munged", pid);
        }
    }
}

/// SIGTERM, up to 10 s to exit, then SIGKILL.
fn stop(name: &str, pid: Pid) {
    if kill(pid, Signal::SIGTERM).is_err() {
        return;
    }
    let deadline = Instant::now() + Duration::from_secs(10);
    while Instant::now() < deadline {
        if kill(pid, None).is_err() || is_zombie(pid) {
            return;
        }
        std::thread::sleep(Duration::from_millis(100));
    }
    eprintln!("systest: {name} ({pid}) ignored SIGTERM for 10 s; killing it");
    let _ = kill(pid, Signal::SIGKILL);
}

/// A child that exited but is not reaped yet still answers signal 0.
fn is_zombie(pid: Pid) -> bool {
    std::fs::read_to_string(format!("/proc/{pid}/stat"))
        .is_ok_and(|stat| stat.rsplit(')').next().is_some_and(|rest| rest.trim_start().starts_with('Z')))
}

fn slurm_conf(dir: &Path, host: &str) -> String {
    let ctld_port = free_port();
    let slurmd_port = loop {
        let port = free_port();
        if port != ctld_port {
            break port;
        }
    };
    let cpus = std::thread::available_parallelism().map_or(1, |n| n.get());
    let memory = node_memory_mb();
    let d = dir.display();
    format!(
        "# A single-node test cluster: this host is the controller and the node, on loopback.
ClusterName=yieldsweep-systest
SlurmctldHost={host}(127.0.0.1)
SlurmctldPort={ctld_port}
SlurmdPort={slurmd_port}
SlurmUser=root
SlurmdUser=root
AuthType=auth/munge
StateSaveLocation={d}/state
SlurmdSpoolDir={d}/spool
SlurmctldPidFile={d}/slurmctld.pid
SlurmdPidFile={d}/slurmd.pid
SlurmctldLogFile={d}/log/slurmctld.log
SlurmdLogFile={d}/log/slurmd.log
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
SelectType=select/cons_tres
SelectTypeParameters=CR_CPU
ReturnToService=2
AccountingStorageType=accounting_storage/none
JobAcctGatherType=jobacct_gather/none
JobCompType=jobcomp/filetxt
JobCompLoc={d}/jobcomp.txt
MpiDefault=none
SchedulerType=sched/backfill
KillWait=10
InactiveLimit=0
MinJobAge=300
NodeName={host} NodeAddr=127.0.0.1 CPUs={cpus} RealMemory={memory} State=UNKNOWN
PartitionName=debug Nodes={host} Default=YES MaxTime=INFINITE State=UP
"
    )
}
