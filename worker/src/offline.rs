//! `yieldsweep-worker run`: one point, offline, from a JSON file.

use std::io::Write;
use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use yieldsweep_core::observe::{Observer, Progress, SERIES_COLUMNS};
use yieldsweep_core::outcome::Outcome;
use yieldsweep_core::spec::PointSpec;

#[derive(Debug, clap::Args)]
pub struct RunArgs {
    /// The point, as JSON (see examples/*.json).
    point: PathBuf,
    /// Write the decimated time series as CSV here.
    #[arg(long)]
    series: Option<PathBuf>,
    /// Write each map as DIR/NAME.npy (float64, L x L, axis 0 = x).
    #[arg(long, value_name = "DIR")]
    maps: Option<PathBuf>,
    /// Print the full result, with the series and the maps' values, instead of the summary.
    #[arg(long)]
    full: bool,
    /// No progress on stderr.
    #[arg(long, short)]
    quiet: bool,
    /// Validate only: print the point with every default filled in and its cost in site-steps
    /// (`site_steps` at most; `site_steps_at_least` if a search for the steady state ends after
    /// its first run), run nothing.
    #[arg(long)]
    dry_run: bool,
    #[command(flatten)]
    threads: crate::Threads,
}

/// Progress on stderr, at most every whole percent.
struct StderrProgress {
    quiet: bool,
    last_percent: i64,
}

impl Observer for StderrProgress {
    fn progress(&mut self, p: &Progress) {
        let percent = (p.fraction * 100.0).floor() as i64;
        if !self.quiet && percent > self.last_percent {
            self.last_percent = percent;
            eprint!("\r{:>3}% {:<9} t = {:<12.4} strain = {:.4}", percent, p.phase, p.t, p.strain);
            if percent == 100 {
                eprintln!();
            }
        }
    }
}

/// Reads and parses a point file, with errors that name the file and the bad field.
pub fn read_point(path: &Path) -> Result<PointSpec> {
    let text = std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
    serde_json::from_str(&text).with_context(|| format!("parsing {}", path.display()))
}

pub fn run(args: &RunArgs) -> Result<()> {
    let spec = read_point(&args.point)?;
    if args.dry_run {
        let normalized = spec.normalized()?;
        let point = normalized.validate()?;
        // A lattice point's search for its steady state ends between its first run and its
        // budget: the cost is a range.
        let report = serde_json::json!({
            "spec": normalized,
            "site_steps": point.site_steps(),
            "site_steps_at_least": point.least_site_steps(),
        });
        println!("{}", serde_json::to_string_pretty(&report)?);
        return Ok(());
    }
    let mut progress = StderrProgress { quiet: args.quiet, last_percent: -1 };
    let outcome = yieldsweep_core::run::run_point_with(&spec, &mut progress, args.threads.parallelism())?;
    if let Some(path) = &args.series {
        write_series(&outcome, path)?;
    }
    if let Some(dir) = &args.maps {
        write_maps(&outcome, dir)?;
    }
    let stdout = std::io::stdout();
    let mut out = stdout.lock();
    if args.full {
        serde_json::to_writer_pretty(&mut out, &outcome)?;
    } else {
        serde_json::to_writer_pretty(&mut out, &summary(&outcome))?;
    }
    writeln!(out)?;
    Ok(())
}

/// The outcome without the bulky series and map values (their sizes are kept).
pub fn summary(outcome: &Outcome) -> serde_json::Value {
    let mut v = serde_json::to_value(outcome).expect("outcome serialises");
    v["series"] = serde_json::json!({ "rows": outcome.series.len(), "columns": SERIES_COLUMNS });
    v["maps"] = outcome.maps.iter().map(|m| serde_json::json!({ "name": m.name, "L": m.l })).collect();
    v
}

fn write_series(outcome: &Outcome, path: &Path) -> Result<()> {
    let mut text = SERIES_COLUMNS.join(",");
    text.push('\n');
    for row in &outcome.series {
        let cells: Vec<String> = row.values().iter().map(|v| v.to_string()).collect();
        text.push_str(&cells.join(","));
        text.push('\n');
    }
    std::fs::write(path, text).with_context(|| format!("writing {}", path.display()))
}

fn write_maps(outcome: &Outcome, dir: &Path) -> Result<()> {
    std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    for map in &outcome.maps {
        let path = dir.join(format!("{}.npy", map.name));
        std::fs::write(&path, yieldsweep_core::npy::encode(map))
            .with_context(|| format!("writing {}", path.display()))?;
    }
    Ok(())
}
