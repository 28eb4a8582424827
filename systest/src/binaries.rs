//! The binaries under test, built once per test run by the cargo running the tests and in its
//! profile, so they are never older than the sources: cargo builds a package's own binaries for
//! its integration tests, not another package's.
//!
//! They are built as `cargo build --workspace --tests` builds them, which is how
//! `cargo test --workspace` (the project's test command) already built them: the same features
//! for every dependency, so under that command the build here finds everything fresh (run alone,
//! `cargo test -p yieldsweep-systest` has it build the other packages' tests too). Built with
//! `-p yieldsweep-server -p yieldsweep-worker` instead, without the dev-dependencies' features
//! (`syn`'s defaults among them, so every proc-macro and all that uses one), it recompiled most
//! of the dependency tree: 3.5 minutes of a test run on a 2-core machine.

use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::OnceLock;

#[derive(Debug)]
pub struct Binaries {
    pub server: PathBuf,
    pub worker: PathBuf,
}

pub fn binaries() -> &'static Binaries {
    static BINARIES: OnceLock<Binaries> = OnceLock::new();
    BINARIES.get_or_init(build)
}

fn build() -> Binaries {
    // This test executable is TARGET/PROFILE/deps/system-HASH.
    let exe = std::env::current_exe().expect("the test executable's path");
    let profile_dir = exe.parent().and_then(Path::parent).expect("TARGET/PROFILE above the test executable");
    let target_dir = profile_dir.parent().expect("the target directory");
    let profile = match profile_dir.file_name().and_then(|n| n.to_str()) {
        Some("debug") => "dev",
        Some(name) => name,
        None => panic!("no profile directory in {}", exe.display()),
    };
    let cargo = std::env::var_os("CARGO").unwrap_or_else(|| "cargo".into());
    let args = ["build", "--profile", profile, "--workspace", "--tests"];
    let out = Command::new(cargo)
        .args(args)
        .arg("--target-dir")
        .arg(target_dir)
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .output()
        .expect("running cargo build");
    assert!(out.status.success(), "cargo {} failed:\n{}", args.join(" "), String::from_utf8_lossy(&out.stderr));
    let binaries =
        Binaries { server: profile_dir.join("yieldsweep-server"), worker: profile_dir.join("yieldsweep-worker") };
    for bin in [&binaries.server, &binaries.worker] {
        assert!(bin.is_file(), "cargo build did not leave {}", bin.display());
    }
    binaries
}
