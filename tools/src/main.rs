//! `yieldsweep-tools`: the project's studies and reports, one subcommand each (the `scripts/`
//! of the same names run them).
//!
//! - `accuracy`: the speed/accuracy study behind `docs/ACCURACY.md`;
//! - `reproduce-paper`: every figure of the paper through the service, judged, into `docs/PAPER.md`;
//! - `bench-report`: the solver's benchmarks into `docs/PERFORMANCE.md`;
//! - `bench-throughput`: a sweep through the service on 1 against 2 workers (JSON lines).

mod accuracy;
mod bench_report;
mod paper;
mod service;
mod throughput;
mod workspace;

use std::path::PathBuf;

use clap::{Parser, Subcommand};

#[derive(Debug, Parser)]
#[command(name = "yieldsweep-tools", version, about = "The project's studies and reports")]
struct Cli {
    #[command(subcommand)]
    command: Tool,
}

#[derive(Debug, Subcommand)]
enum Tool {
    /// The speed/accuracy study: writes OUT_DIR/ACCURACY.md and OUT_DIR/accuracy.svg (hours on 2
    /// cores; every finished run is kept in CACHE_DIR, so an interrupted study resumes).
    Accuracy {
        #[arg(default_value = "docs")]
        out_dir: String,
        #[arg(default_value = "target/accuracy-cache")]
        cache_dir: String,
        /// The sections to run, e.g. 3,4 (default 1-5, 8, 9; 6 and 7 add hours).
        #[arg(long, env = "ACCURACY_SECTIONS", value_delimiter = ',', value_parser = clap::value_parser!(u32).range(1..=9))]
        sections: Vec<u32>,
    },
    /// Runs every sweep of examples/sweeps/*.SIZE.json through a real server with local workers,
    /// judges the paper's relations and writes OUT/PAPER.md and OUT/paper/.
    ReproducePaper {
        #[arg(long, value_enum, default_value = "draft")]
        size: paper::Size,
        /// Local workers (default: one per core).
        #[arg(long)]
        workers: Option<usize>,
        /// Where PAPER.md and paper/ go (default: docs/ of the workspace).
        #[arg(long)]
        out: Option<PathBuf>,
        /// Run nothing: write OUT/PAPER.md again from the last run's results in OUT/paper/ and
        /// the notes in OUT/paper-notes.md as they are now.
        #[arg(long, conflicts_with_all = ["size", "workers"])]
        render: bool,
    },
    /// Runs the solver's benchmarks and writes docs/PERFORMANCE.md from their medians.
    BenchReport {
        /// Read the last criterion run instead of running the step and one-site benches (one round).
        #[arg(long)]
        reuse: bool,
        /// Rounds of the step and paired FFTW benches.
        #[arg(long, env = "BENCH_ROUNDS", default_value_t = 3, value_parser = clap::value_parser!(u32).range(1..))]
        rounds: u32,
    },
    /// Times the same sweep through the service on 1 and 2 local workers, alternating; prints one
    /// JSON line per worker count with the median, the offline time of a point, and the speed-up.
    BenchThroughput {
        /// Points of the sweep (one per seed).
        #[arg(long, default_value_t = throughput::POINTS as u32, value_parser = clap::value_parser!(u32).range(1..))]
        points: u32,
        /// Rounds of 1 then 2 workers.
        #[arg(long, default_value_t = throughput::REPEATS as u32, value_parser = clap::value_parser!(u32).range(1..))]
        repeats: u32,
    },
}

fn main() -> anyhow::Result<()> {
    match Cli::parse().command {
        Tool::Accuracy { out_dir, cache_dir, sections } => {
            let sections = if sections.is_empty() { accuracy::DEFAULT_SECTIONS.to_vec() } else { sections };
            accuracy::run(&out_dir, &cache_dir, &sections);
            Ok(())
        }
        Tool::ReproducePaper { render: true, out, .. } => paper::render(out),
        Tool::ReproducePaper { size, workers, out, render: false } => {
            paper::reproduce_paper(size, workers.unwrap_or_else(workspace::cores), out)
        }
        Tool::BenchReport { reuse, rounds } => bench_report::bench_report(reuse, rounds as usize),
        Tool::BenchThroughput { points, repeats } => {
            for line in throughput::measure(points as usize, repeats as usize)? {
                println!("{line}");
            }
            Ok(())
        }
    }
}
