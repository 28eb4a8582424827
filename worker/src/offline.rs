//! `yieldsweep-worker run`: one point, offline, from a JSON file.

use std::io::Write;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use anyhow::{Context, Result};
use yieldsweep_core::npy::{self, Array};
use yieldsweep_core::observe::{Checkpoint, Observer, Progress, SERIES_COLUMNS};
use yieldsweep_core::outcome::Outcome;
use yieldsweep_core::snapshot;
use yieldsweep_core::spec::{ModelKind, PointSpec};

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
    /// Snapshot the run to FILE every --checkpoint-minutes, and resume from FILE when it
    /// exists (a snapshot of another point or solver version is refused). The result is the
    /// uninterrupted run's, bit for bit; FILE is removed when the point finishes.
    #[arg(long, value_name = "FILE")]
    checkpoint: Option<PathBuf>,
    /// Minutes between snapshots with --checkpoint (0.01 to 1440).
    #[arg(long, value_name = "MINUTES", default_value_t = 5.0, value_parser = checkpoint_minutes)]
    checkpoint_minutes: f64,
    /// Write the first replica's final state as a NumPy archive to FILE (lattice points):
    /// `e1`, `e2`, `e3`, `e2_centre`, `e2_half_width`, `e3_centre`, `e3_half_width`,
    /// `plastic_events` (L x L, axis 0 = x), `time` and `strain`.
    #[arg(long, value_name = "FILE.npz")]
    state: Option<PathBuf>,
    /// Write the replicas' end state to FILE (lattice steady-state scenes), for a point that
    /// continues from this one with --start-from.
    #[arg(long, value_name = "FILE")]
    end_state: Option<PathBuf>,
    /// Start the point from the end state in FILE (another point's --end-state, e.g. at a
    /// faster rate) instead of the uniform state; the point's `start_from` becomes that point's
    /// identity (one given in the JSON must be it). Needed again to resume with --checkpoint.
    #[arg(long, value_name = "FILE")]
    start_from: Option<PathBuf>,
    #[command(flatten)]
    threads: crate::Threads,
}

/// Parses `--checkpoint-minutes`, naming the allowed range.
pub fn checkpoint_minutes(text: &str) -> Result<f64, String> {
    match text.parse::<f64>() {
        Ok(m) if (0.01..=1440.0).contains(&m) => Ok(m),
        _ => Err(format!("must be a number of minutes from 0.01 to 1440, got {text:?}")),
    }
}

/// Progress on stderr, at most every whole percent, and snapshots to a file.
struct StderrProgress {
    quiet: bool,
    last_percent: i64,
    checkpoints: Option<Checkpoints>,
    /// The final state, once handed over (asked for with `--state`).
    final_state: Option<Option<Vec<Array>>>,
    /// The end state, once handed over (asked for with `--end-state`).
    end_state: Option<Option<Vec<u8>>>,
}

/// Where and how often a run's snapshots go.
struct Checkpoints {
    path: PathBuf,
    every: Duration,
    last: Instant,
    /// Writing one failed: the run goes on without.
    failed: bool,
}

impl Checkpoints {
    fn write(&mut self, c: &Checkpoint) -> Result<()> {
        yieldsweep_core::snapshot::write_file(&self.path, &c.bytes)
            .with_context(|| format!("writing {}", self.path.display()))?;
        eprintln!(
            "\rcheckpoint: step {} (strain {:.4}, {:.1}% of the plan) in {}",
            c.steps,
            c.strain,
            100.0 * c.fraction,
            self.path.display()
        );
        Ok(())
    }
}

impl Observer for StderrProgress {
    fn wants_final_state(&self) -> bool {
        self.final_state.is_some()
    }

    fn final_state(&mut self, arrays: Vec<Array>) {
        self.final_state = Some(Some(arrays));
    }

    fn wants_end_state(&self) -> bool {
        self.end_state.is_some()
    }

    fn end_state(&mut self, bytes: Vec<u8>) {
        self.end_state = Some(Some(bytes));
    }

    fn checkpoint_due(&mut self) -> bool {
        self.checkpoints.as_ref().is_some_and(|c| !c.failed && c.last.elapsed() >= c.every)
    }

    fn checkpoint(&mut self, checkpoint: &Checkpoint) {
        if let Some(c) = &mut self.checkpoints {
            c.last = Instant::now();
            if let Err(e) = c.write(checkpoint) {
                eprintln!("\nwarning: no more checkpoints: {e:#}");
                c.failed = true;
            }
        }
    }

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

/// The end state in `path` and the identity of the point it ends; sets `spec.start_from` to
/// that identity, or checks the one it names.
fn read_start(path: &Path, spec: &mut PointSpec) -> Result<Vec<u8>> {
    let bytes = std::fs::read(path).with_context(|| format!("reading the end state {}", path.display()))?;
    let sealed = snapshot::identity_in(&bytes).with_context(|| format!("reading {}", path.display()))?;
    let Some(of) = sealed.strip_prefix("end of ") else {
        anyhow::bail!(
            "--start-from: {} is a snapshot of {sealed}, not an end state (write one with --end-state)",
            path.display()
        )
    };
    match &spec.start_from {
        Some(named) if named != of => anyhow::bail!(
            "--start-from: {} is the end state of {of}, but the point's start_from names {named}",
            path.display()
        ),
        _ => spec.start_from = Some(of.to_string()),
    }
    Ok(bytes)
}

pub fn run(args: &RunArgs) -> Result<()> {
    let mut spec = read_point(&args.point)?;
    let start = match &args.start_from {
        Some(path) => Some(read_start(path, &mut spec)?),
        None => None,
    };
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
    let resume = match &args.checkpoint {
        Some(path) if path.exists() => {
            Some(std::fs::read(path).with_context(|| format!("reading the checkpoint {}", path.display()))?)
        }
        _ => None,
    };
    let checkpoints = args.checkpoint.as_ref().map(|path| Checkpoints {
        path: path.clone(),
        every: Duration::from_secs_f64(60.0 * args.checkpoint_minutes),
        last: Instant::now(),
        failed: false,
    });
    if let (Some(path), Some(_)) = (&args.checkpoint, &resume) {
        if !args.quiet {
            eprintln!("resuming from {}", path.display());
        }
    }
    let normalized = spec.normalized()?;
    let (scene, model) = (normalized.scene.unwrap_or_default(), normalized.model.unwrap_or(ModelKind::OneSite));
    if args.end_state.is_some() && !yieldsweep_core::spec::chains(scene, model) {
        anyhow::bail!(
            "--end-state: scene {} hands on no end state; lattice steady_state, flow_curve, failure_envelope and non_uniform_yielding points do",
            scene.name()
        );
    }
    if args.state.is_some() && model != ModelKind::Lattice {
        anyhow::bail!("--state: the point is a one-site point, which has no fields; --state applies to lattice points");
    }
    let final_state = args.state.as_ref().map(|_| None);
    let end_state = args.end_state.as_ref().map(|_| None);
    let mut progress = StderrProgress { quiet: args.quiet, last_percent: -1, checkpoints, final_state, end_state };
    let run = yieldsweep_core::run::run_point_continuing(
        &spec,
        &mut progress,
        args.threads.parallelism(),
        resume.as_deref(),
        start.as_deref(),
    );
    let outcome = match (run, &args.checkpoint) {
        (Err(e), Some(path)) if resume.is_some() => {
            return Err(e).with_context(|| {
                format!("resuming from {} (delete it to run the point from its start)", path.display())
            })
        }
        (run, _) => run?,
    };
    if let Some(path) = &args.checkpoint {
        if path.exists() {
            std::fs::remove_file(path).with_context(|| format!("removing the checkpoint {}", path.display()))?;
        }
    }
    if let Some(path) = &args.series {
        write_series(&outcome, path)?;
    }
    if let Some(dir) = &args.maps {
        write_maps(&outcome, dir)?;
    }
    if let (Some(path), Some(Some(arrays))) = (&args.state, &progress.final_state) {
        yieldsweep_core::snapshot::write_file(path, &npy::archive(arrays))
            .with_context(|| format!("writing {}", path.display()))?;
    }
    if let (Some(path), Some(Some(bytes))) = (&args.end_state, &progress.end_state) {
        snapshot::write_file(path, bytes).with_context(|| format!("writing {}", path.display()))?;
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
        std::fs::write(&path, npy::encode(map)).with_context(|| format!("writing {}", path.display()))?;
    }
    Ok(())
}
