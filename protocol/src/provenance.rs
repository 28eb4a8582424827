//! Where a result came from: the build, the machine and the run that made it, sent with the
//! result ([`crate::ResultReport::provenance`]) and kept beside it. None of it is part of the
//! point: the solver version is the outcome's, and the numbers are the same on any machine.

use serde::{Deserialize, Serialize};

/// The build, machine and run behind one result.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
#[cfg_attr(feature = "openapi", derive(utoipa::ToSchema))]
pub struct Provenance {
    /// The commit the worker was built from (`git rev-parse HEAD`), `unknown` outside a git
    /// checkout.
    pub git_commit: String,
    /// Whether the worker's sources (core, protocol, worker, the lock file) differed from that
    /// commit; `None` when unknown.
    pub git_dirty: Option<bool>,
    /// Cargo's profile, `release` or `debug`.
    pub build_profile: String,
    /// The profile's `opt-level` (`0` to `3`, `s`, `z`).
    pub opt_level: String,
    /// `/proc/cpuinfo`'s model name, `unknown` where there is none.
    pub cpu_model: String,
    /// The instruction set the dispatched kernels ran: `avx512`, `avx2` or `baseline`.
    pub isa: String,
    /// The worker's host name.
    pub host: String,
    /// Seconds from the lease of the point to its result, on this worker (a resumed point's
    /// earlier leases not counted).
    pub wall_seconds: f64,
    /// The point's site-steps: steps x sites x force evaluations per step x replicas
    /// (`Outcome::site_steps`), the unit a sweep's cost is planned in.
    pub site_steps: u64,
    /// When the run finished, Unix milliseconds on the worker's clock.
    pub finished_at: i64,
}
