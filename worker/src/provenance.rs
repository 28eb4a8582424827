//! The provenance a worker sends with each result: its build (from `build.rs`), its machine
//! (found once per process) and the run's wall time, site-steps and end.

use std::sync::OnceLock;
use std::time::{SystemTime, UNIX_EPOCH};

use yieldsweep_core::outcome::Outcome;
use yieldsweep_core::simd::Isa;
use yieldsweep_protocol::Provenance;

/// This machine's host name: `/etc/hostname`, else `$HOSTNAME`, else `worker`.
pub fn host_name() -> &'static str {
    static HOST: OnceLock<String> = OnceLock::new();
    HOST.get_or_init(|| {
        std::fs::read_to_string("/etc/hostname")
            .ok()
            .map(|h| h.trim().to_string())
            .filter(|h| !h.is_empty())
            .or_else(|| std::env::var("HOSTNAME").ok())
            .unwrap_or_else(|| "worker".into())
    })
}

/// The CPU's model name from `/proc/cpuinfo`, `unknown` where there is none.
fn cpu_model() -> &'static str {
    static MODEL: OnceLock<String> = OnceLock::new();
    MODEL.get_or_init(|| {
        let info = std::fs::read_to_string("/proc/cpuinfo").unwrap_or_default();
        info.lines()
            .find_map(|line| line.strip_prefix("model name")?.trim_start().strip_prefix(':'))
            .map(|name| name.trim().to_string())
            .filter(|name| !name.is_empty())
            .unwrap_or_else(|| "unknown".into())
    })
}

/// The provenance of `outcome`, finished now after `wall_seconds` of its worker's time.
pub fn of_run(outcome: &Outcome, wall_seconds: f64) -> Provenance {
    let dirty = match env!("YIELDSWEEP_GIT_DIRTY") {
        "true" => Some(true),
        "false" => Some(false),
        _ => None,
    };
    let now = SystemTime::now().duration_since(UNIX_EPOCH).unwrap_or_default();
    Provenance {
        git_commit: env!("YIELDSWEEP_GIT_COMMIT").into(),
        git_dirty: dirty,
        build_profile: env!("YIELDSWEEP_BUILD_PROFILE").into(),
        opt_level: env!("YIELDSWEEP_OPT_LEVEL").into(),
        cpu_model: cpu_model().into(),
        isa: Isa::detected().name().into(),
        host: host_name().into(),
        wall_seconds,
        site_steps: outcome.site_steps(),
        finished_at: i64::try_from(now.as_millis()).unwrap_or(i64::MAX),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_build_and_machine_are_named() {
        let commit = env!("YIELDSWEEP_GIT_COMMIT");
        assert!(
            commit == "unknown" || (commit.len() == 40 && commit.bytes().all(|b| b.is_ascii_hexdigit())),
            "{commit}"
        );
        assert!(["true", "false", "unknown"].contains(&env!("YIELDSWEEP_GIT_DIRTY")));
        assert!(["release", "debug"].contains(&env!("YIELDSWEEP_BUILD_PROFILE")));
        assert!(!cpu_model().is_empty() && !host_name().is_empty());
    }
}
