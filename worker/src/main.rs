//! `yieldsweep-worker`: runs points of the yieldsweep solver.
//!
//! `run POINT.json` runs one point offline and prints its result as JSON; the time series and
//! maps can be written to files. `work --server URL` leases points from a sweep server, runs
//! them and reports back, until SIGTERM.

mod offline;
mod work;

use clap::{Parser, Subcommand};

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
