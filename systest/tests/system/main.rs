//! System tests, one binary: checkpoints through the service (`checkpoints.rs`), chains on two
//! workers (`chains.rs`), the deploy files (`deploy.rs`), workers as a job array under a real
//! single-node Slurm (`slurm.rs`), a soak with killed workers and a restarted server (`soak.rs`),
//! and chaos: twenty kill -9s of workers and the server under 3 s leases (`chaos.rs`). They run
//! one at a time (`yieldsweep_systest::serial`).

mod chains;
mod chaos;
mod checkpoints;
mod deploy;
mod slurm;
mod soak;

use serde_json::{json, Value};

/// The root of the repository, where `deploy/` is.
fn repo_root() -> std::path::PathBuf {
    std::path::Path::new(env!("CARGO_MANIFEST_DIR")).parent().expect("the workspace root").to_path_buf()
}

/// One-site points over `alphas` x `seeds`, each taking about 6 ms per unit of `window_strain`
/// on this machine (gd = 0.001).
fn one_site_sweep(name: &str, alphas: &[f64], seeds: u64, window_strain: f64) -> Value {
    json!({
        "name": name,
        "base": { "model": "one_site", "potential": "stochastic", "gd": 0.001, "window_strain": window_strain, "transient_strain": 5, "series_points": 50 },
        "axes": { "alpha": alphas },
        "seeds": seeds,
    })
}
