//! `yieldsweep-worker`: runs points of the yieldsweep solver.
//!
//! `run POINT.json` runs one point offline and prints its result as JSON; the time series and
//! maps can be written to files. `work --server URL` leases points from a sweep server, runs
//! them and reports back, until SIGTERM. Both take `--threads N`, the threads within each step
//! of a lattice point.

mod offline;
mod provenance;
mod work;

use clap::{Parser, Subcommand};
use yieldsweep_core::lattice::Parallelism;

#[derive(Debug, Parser)]
#[command(name = "yieldsweep-worker", version, about = "Runs points of the yieldsweep solver")]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Run one point offline from a JSON file and print the result as JSON on stdout.
    Run(offline::RunArgs),
    /// Lease points from a server, run them and report the results, until SIGTERM.
    Work(work::WorkArgs),
}

/// Threads within each step of a lattice point, for `run` and `work`.
#[derive(Debug, Clone, Copy, clap::Args)]
struct Threads {
    /// Threads within each step of a lattice point (1 to 256). The results are the same bits for
    /// any count. More threads speed up a few large-L points on a many-core node; for many small
    /// points, more workers scale better (docs/PERFORMANCE.md). One-site points ignore it.
    #[arg(long = "threads", value_name = "N", env = "YIELDSWEEP_WORKER_THREADS", default_value_t = 1,
          value_parser = clap::value_parser!(u16).range(1..=256))]
    count: u16,
}

impl Threads {
    fn parallelism(self) -> Parallelism {
        match std::num::NonZeroUsize::new(usize::from(self.count)) {
            Some(n) if n.get() > 1 => Parallelism::Threads(n),
            _ => Parallelism::Serial,
        }
    }
}

fn main() -> std::process::ExitCode {
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Run(args) => offline::run(&args),
        Command::Work(args) => work::work(&args),
    };
    match result {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e:#}");
            std::process::ExitCode::from(2)
        }
    }
}
