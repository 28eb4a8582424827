//! Where the tools run: the workspace's folders, the machine, and the commands they run in it.

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};

use anyhow::{bail, Context, Result};

/// The workspace root.
pub fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).parent().expect("tools/ is in the workspace").to_path_buf()
}

/// Cargo's target directory (`CARGO_TARGET_DIR`, or `target/` in the workspace).
pub fn target_dir() -> PathBuf {
    std::env::var_os("CARGO_TARGET_DIR").map_or_else(|| root().join("target"), PathBuf::from)
}

/// Logical cores of this machine.
pub fn cores() -> usize {
    std::thread::available_parallelism().map_or(1, |n| n.get())
}

/// The CPU's model name as `lscpu` gives it.
pub fn cpu_model() -> Option<String> {
    let out = Command::new("lscpu").output().ok()?;
    String::from_utf8_lossy(&out.stdout)
        .lines()
        .find_map(|l| l.strip_prefix("Model name:").map(|m| m.trim().to_string()))
}

fn command(args: &[&str]) -> Command {
    eprintln!("+ {}", args.join(" "));
    let mut c = Command::new(args[0]);
    c.args(&args[1..]).current_dir(root());
    c
}

/// Runs `args` in the workspace root (its output shown as it comes); fails if it fails.
pub fn run(args: &[&str]) -> Result<()> {
    let status = command(args).status().with_context(|| format!("running {}", args[0]))?;
    if !status.success() {
        bail!("{} failed ({status})", args.join(" "));
    }
    Ok(())
}

/// What `args` prints on stdout, run in the workspace root; fails if it fails.
pub fn output(args: &[&str]) -> Result<String> {
    let out = command(args).stderr(Stdio::inherit()).output().with_context(|| format!("running {}", args[0]))?;
    if !out.status.success() {
        bail!("{} failed ({})", args.join(" "), out.status);
    }
    Ok(String::from_utf8_lossy(&out.stdout).into_owned())
}
