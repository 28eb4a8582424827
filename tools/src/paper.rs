//! Reproduces every figure of the paper through the service and writes `docs/PAPER.md`
//! (`scripts/reproduce-paper`).
//!
//! Starts a server with local workers on a fresh data directory, submits the sweeps of
//! `examples/sweeps/*.SIZE.json`, waits for them, downloads each sweep's figure (SVG), fits
//! (JSON) and results (CSV) into `docs/paper/`, judges the paper's relations on the numbers
//! (`yieldsweep_core::analysis::relations`), and writes `docs/PAPER.md`. Diagnoses written by
//! people live in `docs/paper-notes.md` and are included as they are.

use std::collections::HashMap;
use std::io::Write as _;
use std::path::{Path, PathBuf};
use std::process::Stdio;
use std::time::{Duration, Instant};

use anyhow::{Context, Result};
use clap::ValueEnum;
use serde::Serialize as _;
use serde_json::Value;
use yieldsweep_core::analysis::relations::{self as rel, general, FrictionUsed, NonUniformity, Verdict};
use yieldsweep_core::analysis::sweep::FitRow;

use crate::service::{self, Service};
use crate::workspace;

/// Which sweeps: `draft` (minutes) or `paper` (hours).
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Size {
    Draft,
    Paper,
}

impl Size {
    fn name(self) -> &'static str {
        match self {
            Size::Draft => "draft",
            Size::Paper => "paper",
        }
    }

    fn other(self) -> Size {
        match self {
            Size::Draft => Size::Paper,
            Size::Paper => Size::Draft,
        }
    }
}

/// The sweeps, in order: the friction angles (envelope, local friction) are measured before the
/// slip angles are compared with the theories that use them.
const FIGURES: [(&str, &str); 8] = [
    ("local_friction", "Local friction angle phi0 (text, sec. III)"),
    ("fig6_failure_envelope", "Fig. 6: failure envelope"),
    ("fig2_one_site_flow_curves", "Fig. 2: one-site flow and volume curves"),
    ("fig3_flow_curves", "Fig. 3: lattice flow and volume curves"),
    ("fig5_slip_angles", "Fig. 4-5: slip-line orientation"),
    ("fig7_non_uniform_yielding", "Fig. 7: non-uniform yielding"),
    ("fig8_annealed", "Fig. 8-10: annealed samples"),
    ("fig8_annealed_stiff", "Fig. 8-10: annealed samples at stiff volume (B = 20)"),
];

/// One row of a sweep's `results.csv`, by column (a repeated column keeps its last value).
type Row = HashMap<String, String>;

fn num(row: &Row, key: &str) -> Option<f64> {
    row.get(key)?.parse().ok()
}

/// Whether the row's point is done.
fn is_done(row: &Row) -> bool {
    row.get("status").map(String::as_str) == Some("done")
}

/// `(group, x, y)` of the done rows that have all three.
fn triples<'a>(rows: impl IntoIterator<Item = &'a Row>, group: &str, x: &str, y: &str) -> Vec<(f64, f64, f64)> {
    rows.into_iter().filter(|r| is_done(r)).filter_map(|r| Some((num(r, group)?, num(r, x)?, num(r, y)?))).collect()
}

/// The paper's relations for the sweep `stem`.
pub fn judge(stem: &str, fits: &[FitRow], rows: &[Row]) -> Vec<Verdict> {
    match stem {
        "fig2_one_site_flow_curves" | "fig3_flow_curves" => {
            let coupled = rows.iter().filter(|r| num(r, "alpha").unwrap_or(0.0) > 0.0);
            // The one-site volume rises with alpha only over weak coupling (relations.rs says why).
            let by_alpha = if stem == "fig2_one_site_flow_curves" {
                let weak = rows.iter().filter(|r| match (num(r, "alpha"), num(r, "B")) {
                    (Some(a), Some(b)) => 2.0 * a * a / b <= rel::ONE_SITE_WEAK_COUPLING + 1e-9,
                    _ => false,
                });
                rel::e1_rises_with_alpha_weakly_coupled(&rel::replica_means(triples(weak, "gd", "alpha", "e1")), 0.0)
            } else {
                rel::e1_rises_with_alpha(&rel::replica_means(triples(rows, "gd", "alpha", "e1")), 0.0)
            };
            vec![
                rel::e1_rises_with_rate(&rel::replica_means(triples(coupled, "alpha", "gd", "e1")), 0.0),
                by_alpha,
                rel::sigma_falls_with_alpha(&rel::replica_means(triples(rows, "gd", "alpha", "sigma")), 0.0),
                rel::yield_stress_falls_with_alpha(fits),
            ]
        }
        "fig5_slip_angles" => {
            let delta = rel::fitted(fits, "slip_angle", "delta_deg");
            let mut out = vec![rel::slip_at_45_without_coupling(&delta), rel::slip_antisymmetric(&delta, 0.0)];
            let slope = rel::fitted_one(fits, "slip_slope", "ddelta_dalpha_deg");
            let mc = rel::fitted_one(fits, "theory_mohr_coulomb", "ddelta_dalpha_deg");
            let kb = rel::fitted_one(fits, "theory_karimi_barrat", "ddelta_dalpha_deg");
            if let (Some(slope), Some(mc), Some(kb)) = (slope, mc, kb) {
                let used = |name| rel::fitted_one(fits, "friction_used", name).map_or(f64::NAN, |f| f.value);
                let used =
                    FrictionUsed { phi_per_alpha: used("phi_per_alpha"), phi0_per_alpha: used("phi0_per_alpha") };
                out.push(rel::slip_slope_near_paper_karimi_barrat(slope));
                out.push(rel::slip_slope_against_theories(slope, mc, kb, used));
            }
            out
        }
        "fig6_failure_envelope" | "local_friction" => {
            let (fit, angle) = if stem == "local_friction" { ("local_friction", "phi0") } else { ("envelope", "phi") };
            let mut out = vec![rel::friction_grows_with_alpha(angle, &rel::fitted(fits, fit, "sin_phi"), 0.0)];
            if let Some(d) = rel::fitted_one(fits, fit, &format!("d{angle}_dalpha")) {
                out.push(rel::friction_near_paper(angle, d.value, d.error, 0.35));
            }
            out
        }
        "fig7_non_uniform_yielding" => {
            let m = NonUniformity {
                frozen_fraction: rel::fitted(fits, "non_uniformity", "frozen_fraction"),
                strain_cv: rel::fitted(fits, "non_uniformity", "strain_cv"),
                nu: rel::fitted(fits, "non_uniformity", "strain_cv_exponent"),
            };
            vec![rel::uniform_below_non_uniform_above(&m), rel::non_uniformity_grows_with_alpha(&m, 0.0)]
        }
        _ if stem.starts_with("fig8_annealed") => {
            let overshoot = rel::fitted(fits, "annealed", "overshoot");
            let band = |name, measure| {
                rel::band_widens_diffusively_without_coupling(&rel::fitted(fits, "annealed", name), measure, 2.0)
            };
            vec![
                rel::overshoot_in_every_sample(&overshoot),
                rel::overshoot_grows_with_alpha(&overshoot, 2.0),
                band("band_exponent", "width: participation of the plastic activity since the peak"),
                band("band_strip_exponent", "width: the strip of diagonals carrying half the strain since the peak"),
            ]
        }
        _ => Vec::new(),
    }
}

/// The annealed sweeps' table: per alpha, the seeds done and the means over them (± their
/// error, from the sweep's fits) of what the paper's Fig. 8-10 rest on.
pub fn annealed_table(fits: &[FitRow], rows: &[Row]) -> Vec<String> {
    let done: Vec<&Row> = rows.iter().filter(|r| is_done(r)).collect();
    let mut b: Vec<String> = done.iter().filter_map(|r| num(r, "B")).map(|b| general(b, 3)).collect();
    b.sort();
    b.dedup();
    let b = b.join(", ");
    let columns = [
        ("anneal_jumps_per_site", "jumps per site while annealing"),
        ("sigma_flow", "sigma_flow"),
        ("sigma_peak", "sigma_peak"),
        ("overshoot", "overshoot"),
        ("band_exponent", "band exponent (participation)"),
        ("band_strip_exponent", "band exponent (strip)"),
        ("band_strip_width_final", "strip width at the end"),
    ];
    let header: Vec<&str> = columns.iter().map(|c| c.1).collect();
    let mut out = vec![
        format!("| B | alpha | seeds | {} |", header.join(" | ")),
        format!("|---|---|---|{}", "---|".repeat(columns.len())),
    ];
    for alpha in rel::fitted(fits, "annealed", "overshoot").iter().map(|m| m.at) {
        let seeds = done.iter().filter(|r| num(r, "alpha").is_some_and(|a| (a - alpha).abs() < 1e-9)).count();
        let cells: Vec<String> = columns
            .iter()
            .map(|(name, _)| {
                let row = fits.iter().find(|f| {
                    f.fit == "annealed" && f.name == *name && f.alpha.is_some_and(|a| (a - alpha).abs() < 1e-9)
                });
                row.map_or("n/a".into(), |f| rel::with_error(Some(f.value), f.error))
            })
            .collect();
        out.push(format!("| {b} | {} | {seeds} | {} |", general(alpha, 3), cells.join(" | ")));
    }
    out
}

/// The maps of an annealed point the page shows beside its sweep's figure: the accumulated strain
/// of the windows of the paper's Fig. 9 and the volume of its Fig. 10.
const ANNEALED_MAPS: [(&str, &str); 4] = [
    ("window_a", "window A (ending at the peak)"),
    ("window_b", "window B (starting at it)"),
    ("window_c", "window C (the last)"),
    ("e1", "e1 after C"),
];

/// The annealed point whose maps the page shows at each alpha: the done point of the smallest
/// seed, as `(alpha, seed, point id)` in order of alpha.
fn map_points(rows: &[Row]) -> Vec<(f64, f64, i64)> {
    let mut chosen: Vec<(f64, f64, i64)> = Vec::new();
    let done = rows.iter().filter(|r| is_done(r));
    for (alpha, seed, id) in done.filter_map(|r| Some((num(r, "alpha")?, num(r, "seed")?, num(r, "point_id")? as i64)))
    {
        match chosen.iter_mut().find(|c| (c.0 - alpha).abs() < 1e-9) {
            Some(c) if seed < c.1 => *c = (alpha, seed, id),
            Some(_) => {}
            None => chosen.push((alpha, seed, id)),
        }
    }
    chosen.sort_by(|a, b| a.0.total_cmp(&b.0));
    chosen
}

/// The file, beside the page in `paper/`, of map `name` of the point shown at `alpha`.
fn map_file(stem: &str, alpha: f64, name: &str) -> String {
    format!("{stem}.alpha_{}.{name}.png", general(alpha, 6))
}

/// The page's table of the maps [`map_points`] chose, one row per alpha.
fn maps_table(stem: &str, rows: &[Row]) -> Vec<String> {
    let points = map_points(rows);
    if points.is_empty() {
        return Vec::new();
    }
    let header: Vec<&str> = ANNEALED_MAPS.iter().map(|m| m.1).collect();
    let mut out = vec![
        "Maps of one sample per alpha (the smallest seed): the strain accumulated in each window, and e1 \
         after the last (the paper's Fig. 9 and 10; `GET /api/points/{id}/maps/{name}`)."
            .to_string(),
        String::new(),
        format!("| alpha (seed) | {} |", header.join(" | ")),
        format!("|---|{}", "---|".repeat(ANNEALED_MAPS.len())),
    ];
    for (alpha, seed, _) in points {
        let cells: Vec<String> = ANNEALED_MAPS
            .iter()
            .map(|(name, _)| {
                format!("![{name} at alpha = {}](paper/{})", general(alpha, 6), map_file(stem, alpha, name))
            })
            .collect();
        out.push(format!("| {} ({}) | {} |", general(alpha, 6), general(seed, 6), cells.join(" | ")));
    }
    out
}

/// The rows of a results CSV.
pub fn results_table(csv_text: &str) -> Result<Vec<Row>> {
    let mut reader = csv::Reader::from_reader(csv_text.as_bytes());
    let headers = reader.headers()?.clone();
    reader
        .records()
        .map(|r| Ok(headers.iter().zip(r?.iter()).map(|(h, v)| (h.to_string(), v.to_string())).collect()))
        .collect()
}

fn sweep_spec(stem: &str, size: Size) -> Result<Value> {
    let path = workspace::root().join(format!("examples/sweeps/{stem}.{}.json", size.name()));
    let text = std::fs::read_to_string(&path).with_context(|| format!("reading {}", path.display()))?;
    serde_json::from_str(&text).with_context(|| format!("{}: not JSON", path.display()))
}

/// Total cost of the sweeps of a size in site-steps (at most), as the server expands them
/// (`POST /api/sweeps?dry_run=true`, which writes nothing).
fn site_steps(server: &Service, size: Size) -> Result<f64> {
    FIGURES.iter().try_fold(0.0, |total, (stem, _)| {
        let plan = server.json("/api/sweeps?dry_run=true", Some(&sweep_spec(stem, size)?))?;
        Ok(total + plan["site_steps"].as_f64().context("dry run without site_steps")?)
    })
}

/// A judged sweep, as its section of the page says it.
#[derive(Debug)]
pub struct Section {
    pub stem: &'static str,
    pub title: &'static str,
    pub verdicts: Vec<Verdict>,
    pub points: usize,
    pub not_done: usize,
    /// Lattice points that say whether they converged (one-site points have a fixed protocol).
    pub judged: usize,
    pub unconverged: usize,
    /// A table of the sweep's numbers and its maps, as markdown lines (the annealed sweeps'), or
    /// none.
    pub table: Vec<String>,
}

impl Section {
    pub fn new(stem: &'static str, title: &'static str, fits: &[FitRow], rows: &[Row]) -> Self {
        let converged = |r: &&Row| r.get("model").map(String::as_str) == Some("lattice");
        let said: Vec<&str> = rows
            .iter()
            .filter(converged)
            .filter_map(|r| r.get("converged").map(String::as_str))
            .filter(|c| matches!(*c, "true" | "false"))
            .collect();
        Section {
            stem,
            title,
            verdicts: judge(stem, fits, rows),
            points: rows.len(),
            not_done: rows.iter().filter(|r| !is_done(r)).count(),
            judged: said.len(),
            unconverged: said.iter().filter(|c| **c == "false").count(),
            table: if stem.starts_with("fig8_annealed") {
                let mut table = annealed_table(fits, rows);
                table.push(String::new());
                table.extend(maps_table(stem, rows));
                table
            } else {
                Vec::new()
            },
        }
    }
}

/// How the run went, for the page's first paragraph; kept beside the results as `paper/run.json`
/// so that the page can be written again from them (`--render`).
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct RunInfo {
    pub size: Size,
    pub workers: usize,
    pub cores: usize,
    pub cpu: String,
    pub elapsed: Duration,
    /// Site-steps of the other size over this one's.
    pub ratio: f64,
}

fn held(v: &Verdict) -> &'static str {
    if v.held {
        "yes"
    } else {
        "**no**"
    }
}

/// The page: the verdicts' table, one section per sweep, and the notes written by people.
pub fn page(run: &RunInfo, sections: &[Section], notes: &str) -> String {
    let size = run.size.name();
    let elapsed = run.elapsed.as_secs_f64();
    let estimate = format!(
        "The {} sweeps cost {} times as many site-steps: about {} hours on the same machine.",
        run.size.other().name(),
        general(run.ratio, 3),
        general(elapsed * run.ratio / 3600.0, 2)
    );
    let mut md = vec![
        "# Reproducing the paper".to_string(),
        String::new(),
        format!(
            "Generated by `scripts/reproduce-paper --size {size}` from a real run through the service ({} local \
             workers on {} cores, {}): **{:.1} minutes** for every {size} sweep. Each section shows our figure \
             (`GET /api/sweeps/{{id}}/figure.svg`), the relation the paper states, what we measured, and whether it \
             held. Raw results and fits are beside this file in `paper/`. {estimate}",
            run.workers,
            run.cores,
            run.cpu,
            elapsed / 60.0
        ),
        String::new(),
        "| figure | relation | measured | held |".into(),
        "|---|---|---|---|".into(),
    ];
    for s in sections {
        for v in &s.verdicts {
            md.push(format!("| {} | {} | {} | {} |", s.title, v.relation, v.measured, held(v)));
        }
    }
    md.push(String::new());
    for s in sections {
        let converged = match (s.judged, s.unconverged) {
            (0, _) => String::new(),
            (j, 0) => format!(" Of the {j} lattice points, {j} converged."),
            (j, u) => format!(
                " Of the {j} lattice points, {} converged and **{u} did not** (within their budget; their warnings say why).",
                j - u
            ),
        };
        md.extend([
            format!("## {}", s.title),
            String::new(),
            format!(
                "Sweep `examples/sweeps/{}.{size}.json`: {} points, {} not done.{converged}",
                s.stem, s.points, s.not_done
            ),
            String::new(),
            format!("![{}](paper/{}.svg)", s.title, s.stem),
            String::new(),
        ]);
        if !s.table.is_empty() {
            md.extend(s.table.iter().cloned());
            md.push(String::new());
        }
        for v in &s.verdicts {
            let said = if v.held { "Held" } else { "**Did not hold**" };
            md.push(format!("- {said}: {}. Measured: {}.", v.relation, v.measured));
        }
        md.push(String::new());
    }
    if !notes.is_empty() {
        md.extend(["## Diagnoses and notes".into(), String::new(), notes.trim().to_string(), String::new()]);
    }
    md.join("\n") + "\n"
}

/// JSON as Python's `json.dump(..., indent=1)` writes it.
fn indented(value: &Value) -> Result<Vec<u8>> {
    let mut out = Vec::new();
    let mut writer =
        serde_json::Serializer::with_formatter(&mut out, serde_json::ser::PrettyFormatter::with_indent(b" "));
    value.serialize(&mut writer)?;
    Ok(out)
}

fn write(path: &Path, bytes: &[u8]) -> Result<()> {
    std::fs::write(path, bytes).with_context(|| format!("writing {}", path.display()))
}

/// Waits for every sweep, printing the progress every 5 s.
fn wait(server: &Service, ids: &[(&str, i64)], start: Instant) -> Result<()> {
    loop {
        let sums =
            ids.iter().map(|(_, id)| server.json(&format!("/api/sweeps/{id}"), None)).collect::<Result<Vec<_>>>()?;
        let count = |s: &Value, k: &str| s["counts"][k].as_f64().unwrap_or(0.0);
        let done: f64 = sums.iter().map(|s| count(s, "done") + count(s, "failed")).sum();
        let total: f64 = sums.iter().map(|s| count(s, "total")).sum();
        let progress = sums.iter().map(|s| count(s, "progress") * count(s, "total")).sum::<f64>() / total.max(1.0);
        print!("\r{:7.0} s  points {done}/{total}  progress {:5.1}%", start.elapsed().as_secs_f64(), 100.0 * progress);
        std::io::stdout().flush()?;
        if sums.iter().all(|s| matches!(s["status"].as_str(), Some("done" | "cancelled"))) {
            println!();
            return Ok(());
        }
        std::thread::sleep(Duration::from_secs(5));
    }
}

/// Runs every sweep of `size` on `workers` local workers and writes `out/PAPER.md` and `out/paper/`.
pub fn reproduce_paper(size: Size, workers: usize, out: Option<PathBuf>) -> Result<()> {
    let out = out.unwrap_or_else(|| workspace::root().join("docs"));
    service::build()?;
    let server = Service::start(workers, "yieldsweep-paper-", Stdio::inherit())?;
    println!("server at {}, data in {}", server.url, server.data.display());
    let start = Instant::now();
    let mut ids = Vec::new();
    for (stem, _) in FIGURES {
        let answer = server.json("/api/sweeps", Some(&sweep_spec(stem, size)?))?;
        ids.push((stem, answer["id"].as_i64().context("no sweep id in the answer")?));
    }
    wait(&server, &ids, start)?;
    let elapsed = start.elapsed();
    let paper_dir = out.join("paper");
    std::fs::create_dir_all(&paper_dir).with_context(|| format!("creating {}", paper_dir.display()))?;
    for (stem, id) in &ids {
        let fits = server.json(&format!("/api/sweeps/{id}/fits"), None)?["fits"].take();
        let csv_text = server.raw(&format!("/api/sweeps/{id}/results.csv"), None)?;
        write(&paper_dir.join(format!("{stem}.svg")), &server.raw(&format!("/api/sweeps/{id}/figure.svg"), None)?)?;
        write(&paper_dir.join(format!("{stem}.csv")), &csv_text)?;
        write(&paper_dir.join(format!("{stem}.fits.json")), &indented(&fits)?)?;
        if stem.starts_with("fig8_annealed") {
            for (alpha, _, point) in map_points(&results_table(std::str::from_utf8(&csv_text)?)?) {
                for (name, _) in ANNEALED_MAPS {
                    let png = server.raw(&format!("/api/points/{point}/maps/{name}"), None)?;
                    write(&paper_dir.join(map_file(stem, alpha, name)), &png)?;
                }
            }
        }
    }
    let ratio = site_steps(&server, size.other())? / site_steps(&server, size)?;
    drop(server);
    let cpu = workspace::cpu_model().unwrap_or_default();
    let run = RunInfo { size, workers, cores: workspace::cores(), cpu, elapsed, ratio };
    write(&paper_dir.join("run.json"), &indented(&serde_json::to_value(&run)?)?)?;
    println!("ran every {} sweep in {:.0} s", size.name(), elapsed.as_secs_f64());
    render(Some(out))
}

/// The sections of the page from the results in `paper_dir` (what `reproduce_paper` wrote there).
fn sections(paper_dir: &Path) -> Result<Vec<Section>> {
    FIGURES
        .into_iter()
        .map(|(stem, title)| {
            let read = |ext: &str| {
                let path = paper_dir.join(format!("{stem}.{ext}"));
                std::fs::read_to_string(&path).with_context(|| format!("reading {}", path.display()))
            };
            let fits: Vec<FitRow> = serde_json::from_str(&read("fits.json")?).context("fits of an unexpected form")?;
            Ok(Section::new(stem, title, &fits, &results_table(&read("csv")?)?))
        })
        .collect()
}

/// Writes `out/PAPER.md` again from the results of the last run in `out/paper/` and the notes as
/// they are now (`scripts/reproduce-paper --render`: after the notes change, without a new run).
pub fn render(out: Option<PathBuf>) -> Result<()> {
    let out = out.unwrap_or_else(|| workspace::root().join("docs"));
    let paper_dir = out.join("paper");
    let run_path = paper_dir.join("run.json");
    let run: RunInfo = serde_json::from_str(
        &std::fs::read_to_string(&run_path).with_context(|| format!("reading {}", run_path.display()))?,
    )
    .with_context(|| format!("{}: not a run record", run_path.display()))?;
    let notes = std::fs::read_to_string(out.join("paper-notes.md")).unwrap_or_default();
    let md = page(&run, &sections(&paper_dir)?, &notes);
    let path = out.join("PAPER.md");
    write(&path, md.as_bytes())?;
    println!("wrote {}", path.display());
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `docs/PAPER.md` is what its data in `docs/paper/` and the notes give, as the page is
    /// written now: every verdict, every count and table, every word.
    #[test]
    fn paper_md_says_what_its_data_give() {
        let docs = workspace::root().join("docs");
        let md = std::fs::read_to_string(docs.join("PAPER.md")).unwrap();
        let sections = sections(&docs.join("paper")).unwrap();
        for section in &sections {
            assert!(!section.verdicts.is_empty(), "{}: no relation judged", section.stem);
            for v in &section.verdicts {
                let line = format!("| {} | {} | {} | {} |", section.title, v.relation, v.measured, held(v));
                assert!(md.lines().any(|l| l == line), "not in docs/PAPER.md: {line}");
            }
        }
        let run: RunInfo =
            serde_json::from_str(&std::fs::read_to_string(docs.join("paper/run.json")).unwrap()).unwrap();
        let notes = std::fs::read_to_string(docs.join("paper-notes.md")).unwrap();
        assert!(
            md == page(&run, &sections, &notes),
            "docs/PAPER.md is not what docs/paper/ and docs/paper-notes.md give: write it again with \
             `scripts/reproduce-paper --render`"
        );
    }

    #[test]
    fn the_annealed_table_gives_the_means_over_seeds_per_alpha() {
        let fit = |alpha: f64, name: &str, value: f64, error: Option<f64>| FitRow {
            fit: "annealed".into(),
            alpha: Some(alpha),
            name: name.into(),
            value,
            error,
            points: 1,
        };
        let fits = [
            fit(0.0, "overshoot", 0.135, Some(0.003)),
            fit(0.4, "overshoot", 0.616, Some(0.029)),
            fit(0.0, "anneal_jumps_per_site", 15.9, Some(0.2)),
        ];
        let row = |alpha: &str, status: &str| -> Row {
            [("alpha", alpha), ("B", "4"), ("status", status)].map(|(k, v)| (k.to_string(), v.to_string())).into()
        };
        let rows = [row("0", "done"), row("0", "done"), row("0", "failed"), row("0.4", "done")];
        let table = annealed_table(&fits, &rows);
        assert_eq!(table.len(), 4, "{table:?}");
        assert!(table[2].starts_with("| 4 | 0 | 2 | 15.9 ± 0.2 | n/a | n/a | 0.135 ± 0.003 | n/a |"), "{}", table[2]);
        assert!(table[3].starts_with("| 4 | 0.4 | 1 | n/a |"), "{}", table[3]);
    }

    #[test]
    fn the_page_says_which_lattice_points_did_not_converge() {
        let section = Section {
            stem: "fig3_flow_curves",
            title: "Fig. 3",
            verdicts: Vec::new(),
            points: 4,
            not_done: 1,
            judged: 3,
            unconverged: 1,
            table: Vec::new(),
        };
        let run = RunInfo {
            size: Size::Draft,
            workers: 2,
            cores: 2,
            cpu: "a CPU".into(),
            elapsed: Duration::from_secs(600),
            ratio: 769.4,
        };
        let md = page(&run, &[section], "");
        assert!(md.contains("**10.0 minutes**"), "{md}");
        assert!(md.contains("The paper sweeps cost 769 times as many site-steps: about 1.3e+02 hours"), "{md}");
        assert!(md.contains("4 points, 1 not done. Of the 3 lattice points, 2 converged and **1 did not**"), "{md}");
        assert!(!md.contains("Diagnoses"));
    }
}
