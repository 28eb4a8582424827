//! The build's provenance for the worker's results: the git commit, whether the sources the
//! binary is made of differ from it, and cargo's profile, as compile-time environment variables
//! (`YIELDSWEEP_GIT_COMMIT`, `YIELDSWEEP_GIT_DIRTY`: `true`, `false` or `unknown`,
//! `YIELDSWEEP_BUILD_PROFILE`, `YIELDSWEEP_OPT_LEVEL`). Outside a git checkout, or without git,
//! the commit is `unknown`.
//!
//! It runs again only when the commit moves (`HEAD`, the branch it names, packed refs), the index
//! changes, or one of those sources does, so an unchanged tree never rebuilds the worker.

use std::path::Path;
use std::process::Command;

/// What the worker binary is built from, relative to the workspace root: a change to any of
/// them rebuilds it, and makes the tree dirty.
const SOURCES: [&str; 9] = [
    "Cargo.toml",
    "Cargo.lock",
    "core/Cargo.toml",
    "core/src",
    "protocol/Cargo.toml",
    "protocol/src",
    "worker/Cargo.toml",
    "worker/build.rs",
    "worker/src",
];

/// `git ARGS` in `dir`, its trimmed output if it succeeded.
fn git(dir: &Path, args: &[&str]) -> Option<String> {
    // No optional locks: `git status` would otherwise refresh the index, which reruns this.
    let out = Command::new("git").args(args).current_dir(dir).env("GIT_OPTIONAL_LOCKS", "0").output().ok()?;
    out.status.success().then(|| String::from_utf8_lossy(&out.stdout).trim().to_string())
}

fn main() {
    let manifest = std::env::var("CARGO_MANIFEST_DIR").expect("cargo sets CARGO_MANIFEST_DIR");
    let root = Path::new(&manifest).parent().expect("the worker crate is in the workspace");
    println!("cargo:rerun-if-changed=build.rs");
    let commit = git(root, &["rev-parse", "HEAD"]);
    if commit.is_some() {
        // `--git-path` finds each file in a worktree too (its HEAD and index are its own, the
        // refs are the repository's). Only files that exist: a missing one reruns every build.
        let mut watched = vec!["HEAD".to_string(), "index".to_string(), "packed-refs".to_string()];
        watched.extend(git(root, &["symbolic-ref", "-q", "HEAD"]));
        for name in watched {
            if let Some(path) = git(root, &["rev-parse", "--git-path", &name]).map(|p| root.join(p)) {
                if path.exists() {
                    println!("cargo:rerun-if-changed={}", path.display());
                }
            }
        }
        for source in SOURCES {
            println!("cargo:rerun-if-changed={}", root.join(source).display());
        }
    }
    let dirty = commit.as_ref().and_then(|_| {
        let mut args = vec!["status", "--porcelain", "--"];
        args.extend(SOURCES);
        git(root, &args).map(|changes| !changes.is_empty())
    });
    println!("cargo:rustc-env=YIELDSWEEP_GIT_COMMIT={}", commit.as_deref().unwrap_or("unknown"));
    println!("cargo:rustc-env=YIELDSWEEP_GIT_DIRTY={}", dirty.map_or("unknown".to_string(), |d| d.to_string()));
    let profile = std::env::var("PROFILE").unwrap_or_else(|_| "unknown".into());
    println!("cargo:rustc-env=YIELDSWEEP_BUILD_PROFILE={profile}");
    let opt_level = std::env::var("OPT_LEVEL").unwrap_or_else(|_| "unknown".into());
    println!("cargo:rustc-env=YIELDSWEEP_OPT_LEVEL={opt_level}");
}
