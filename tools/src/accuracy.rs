//! The speed/accuracy study behind `docs/ACCURACY.md` (run by `scripts/accuracy-report`).
//!
//! What it measures, section by section: the integration error of a trajectory against dt
//! (where trajectories are still deterministic); the steady means against dt and integrator;
//! how long the lattice takes to reach its steady state from the uniform start, over seeds; how
//! honest the stated errors are (the spread of independent seeds against the mean stated
//! error); every preset over a grid of alpha, rate and L against long references; the slip
//! deviation; and single precision.
//!
//! The runs are long (hours in all on 2 cores), so every finished run is kept in a cache
//! directory keyed by its point key (normalized spec and solver version): an interrupted study
//! resumes where it stopped, and a page can be rewritten from the cache alone.
//!
//! Usage: `cargo run --release -p yieldsweep-tools -- accuracy [OUT_DIR [CACHE_DIR]]`
//! (writes `OUT_DIR/ACCURACY.md` and `OUT_DIR/accuracy.svg`; the cache defaults to
//! `target/accuracy-cache`). `ACCURACY_SECTIONS=1,2,3` runs only those sections. The default
//! is 1-5, 8 and 9: §6 (the slip deviation of each preset) and §7 (f32 against f64 steady means)
//! are run on request only, since with converged runs they add hours of two cores.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::sync::Mutex;
use std::time::Instant;

use serde_json::{json, Value};
use yieldsweep_core::integrator::Integrator;
use yieldsweep_core::observe::{Observer, Progress};
use yieldsweep_core::outcome::Outcome;
use yieldsweep_core::run::run_point;
use yieldsweep_core::spec::{ModelKind, PointSpec, Precision, Preset, SceneKind};
use yieldsweep_core::stats::autocorr::Correlated;
use yieldsweep_core::stats::replicas;
use yieldsweep_figure::plot::{render, Axis, Layer, Panel, PALETTE};

const DTS: [f64; 4] = [0.02, 0.01, 0.005, 0.0025];
const REFERENCE_DT: f64 = 0.000625;

/// One run's result and cost.
struct Done {
    outcome: Outcome,
    seconds: f64,
    /// Site-steps actually taken: steps x sites x force evaluations x replicas.
    site_steps: f64,
}

/// Runs points on every core, keeping each finished run in `cache`.
struct Study {
    cache: PathBuf,
    threads: usize,
}

/// Prints a dot per tenth of a long run, so a study of hours shows it is alive.
struct Dots(f64);

impl Observer for Dots {
    fn progress(&mut self, p: &Progress) {
        if p.fraction >= self.0 + 0.1 {
            self.0 = p.fraction;
            eprint!("·");
        }
    }
}

impl Study {
    fn path(&self, spec: &PointSpec) -> PathBuf {
        let normalized = spec.normalized().expect("study points are valid");
        self.cache.join(format!("{}.json", yieldsweep_protocol::key::of(&normalized).1))
    }

    fn load(path: &Path) -> Option<Done> {
        let v: Value = serde_json::from_str(&std::fs::read_to_string(path).ok()?).ok()?;
        let outcome: Outcome = serde_json::from_value(v["outcome"].clone()).ok()?;
        let site_steps = outcome.site_steps() as f64;
        Some(Done { outcome, seconds: v["seconds"].as_f64()?, site_steps })
    }

    /// Every spec's run (cached ones read back), in input order.
    fn run_all(&self, specs: &[PointSpec]) -> Vec<Done> {
        std::fs::create_dir_all(&self.cache).expect("cache directory");
        let out: Mutex<Vec<Option<Done>>> = Mutex::new(specs.iter().map(|s| Self::load(&self.path(s))).collect());
        let mut todo: Vec<usize> = (0..specs.len()).filter(|&i| out.lock().expect("lock")[i].is_none()).collect();
        // The longest first (by the least a run costs), so that the last runs of a batch are short
        // and both cores stay busy to its end.
        let least = |i: usize| specs[i].normalized().and_then(|n| n.validate()).map_or(0.0, |p| p.least_site_steps());
        todo.sort_by(|&a, &b| least(b).total_cmp(&least(a)));
        if !todo.is_empty() {
            eprintln!("  {} of {} runs to do", todo.len(), specs.len());
        }
        let next = Mutex::new(0usize);
        std::thread::scope(|scope| {
            for _ in 0..self.threads.min(todo.len()) {
                scope.spawn(|| loop {
                    let i = {
                        let mut n = next.lock().expect("lock");
                        *n += 1;
                        match todo.get(*n - 1) {
                            Some(&i) => i,
                            None => break,
                        }
                    };
                    let start = Instant::now();
                    let outcome = run_point(&specs[i], &mut Dots(0.0)).expect("study point runs");
                    let seconds = start.elapsed().as_secs_f64();
                    let text = json!({ "outcome": outcome, "seconds": seconds }).to_string();
                    let path = self.path(&specs[i]);
                    let tmp = path.with_extension("tmp");
                    std::fs::write(&tmp, text).expect("write the cache");
                    std::fs::rename(&tmp, &path).expect("write the cache");
                    let site_steps = outcome.site_steps() as f64;
                    out.lock().expect("lock")[i] = Some(Done { outcome, seconds, site_steps });
                    eprint!("|");
                });
            }
        });
        if !todo.is_empty() {
            eprintln!();
        }
        out.into_inner().expect("lock").into_iter().map(|d| d.expect("every run finished")).collect()
    }
}

/// A value and its standard error.
#[derive(Debug, Clone, Copy)]
struct Estimate {
    value: f64,
    error: f64,
}

fn scalar(d: &Done, name: &str) -> Estimate {
    let s = d.outcome.scalar(name).unwrap_or_else(|| panic!("no scalar {name}"));
    Estimate { value: s.value, error: s.error.unwrap_or(0.0) }
}

/// A scalar with its statistical and systematic errors in quadrature, as against a longer run.
fn with_systematic(d: &Done, name: &str) -> Estimate {
    let s = d.outcome.scalar(name).unwrap_or_else(|| panic!("no scalar {name}"));
    Estimate { value: s.value, error: s.total_error().unwrap_or(0.0) }
}

/// Mean over runs of a scalar, with the error of that mean from the runs' own errors.
fn mean_of(runs: &[&Done], name: &str) -> Estimate {
    let n = runs.len() as f64;
    let (mut sum, mut var) = (0.0, 0.0);
    for r in runs {
        let e = scalar(r, name);
        sum += e.value;
        var += e.error.powi(2);
    }
    Estimate { value: sum / n, error: var.sqrt() / n }
}

fn mean_sd(x: &[f64]) -> (f64, f64) {
    let n = x.len() as f64;
    let m = x.iter().sum::<f64>() / n;
    (m, (x.iter().map(|v| (v - m).powi(2)).sum::<f64>() / (n - 1.0).max(1.0)).sqrt())
}

/// The spread of `values` over the mean of their stated `errors`, with the ratio's own sampling
/// error: that of a standard deviation of n values, and that of a mean of n stated errors which
/// themselves scatter (each from 4 replicas). `None` for e1 at alpha = 0 (round-off: nothing to
/// compare) and for fewer than 3 values.
fn spread_over_stated(values: &[f64], errors: &[f64]) -> Option<(f64, f64)> {
    if values.len() < 3 {
        return None;
    }
    let (mean, sd) = mean_sd(values);
    let (stated, errors_sd) = mean_sd(errors);
    let n = values.len() as f64;
    (mean.abs() > 1e-12 && stated > 0.0).then(|| {
        let r = sd / stated;
        (r, r * (0.5 / (n - 1.0) + (errors_sd / stated).powi(2) / n).sqrt())
    })
}

/// The strain a search ran, to the nearest unit.
fn run_of(d: &Done) -> Option<i64> {
    d.outcome.convergence.as_ref().map(|c| c.run.round() as i64)
}

/// The strain most of `runs` stopped at.
fn modal_run<'a>(runs: impl IntoIterator<Item = &'a Done>) -> Option<i64> {
    let mut lengths: Vec<i64> = runs.into_iter().filter_map(run_of).collect();
    lengths.sort_unstable();
    lengths.chunk_by(|a, b| a == b).max_by_key(|c| c.len()).map(|c| c[0])
}

/// A one-replica run's mean and error as one replica's analysis, for [`replicas::combine`]
/// (which reads only the mean and error to form a point's).
fn as_replica(e: Estimate) -> Correlated {
    Correlated { mean: e.value, variance: 0.0, tau: 0.5, n_eff: 1.0, error: e.error, settled: true }
}

fn median(mut x: Vec<f64>) -> f64 {
    x.sort_by(f64::total_cmp);
    x[x.len() / 2]
}

fn fmt_est(e: Estimate, digits: usize) -> String {
    format!("{:.*} ± {:.*}", digits, e.value, digits, e.error)
}

/// `|a - b|` in units of their combined error.
fn sigmas(a: Estimate, b: Estimate) -> f64 {
    (a.value - b.value).abs() / (a.error.powi(2) + b.error.powi(2)).sqrt().max(1e-300)
}

fn integrator_name(i: Integrator) -> &'static str {
    match i {
        Integrator::Euler => "Euler",
        Integrator::Heun => "Heun",
    }
}

fn lattice(scene: SceneKind, alpha: f64, gd: f64, l: i64) -> PointSpec {
    PointSpec {
        scene: Some(scene),
        alpha: Some(alpha),
        gd: Some(gd),
        l: Some(l),
        series_points: Some(0),
        ..Default::default()
    }
}

/// A one-replica run of fixed spans (the old protocol, for comparisons at equal windows).
fn fixed(alpha: f64, gd: f64, l: i64, transient: f64, window: f64) -> PointSpec {
    PointSpec {
        transient_strain: Some(transient),
        window_strain: Some(window),
        replicas: Some(1),
        ..lattice(SceneKind::FlowCurve, alpha, gd, l)
    }
}

fn seeded(spec: &PointSpec, seeds: impl IntoIterator<Item = u64>) -> Vec<PointSpec> {
    seeds.into_iter().map(|seed| PointSpec { seed: Some(seed), ..spec.clone() }).collect()
}

/// `(integrator, dt, error, site-steps)` of a run of the deterministic start.
type TrajectoryError = (Integrator, f64, f64, f64);
/// `(integrator, f32 against f64, f32 against the reference)`.
type RoundingError = (Integrator, f64, f64);

/// Largest stress difference between two runs' series, relative to `scale`.
fn series_gap(a: &Outcome, b: &Outcome, scale: f64) -> f64 {
    a.series.iter().zip(&b.series).map(|(x, y)| (x.stress - y.stress).abs()).fold(0.0, f64::max) / scale
}

/// The deterministic start (strain 0 to 0.15 at alpha = 0.2, gd = 0.1, L = 64): the largest stress
/// difference from the reference trajectory, relative to its final stress; and, per integrator at
/// dt = 0.01, that of f32 rates from f64 rates (round-off alone).
fn trajectory_errors(study: &Study) -> (Vec<TrajectoryError>, Vec<RoundingError>) {
    let start = |dt: f64, integrator: Integrator, precision: Precision| PointSpec {
        scene: Some(SceneKind::SteadyState),
        model: Some(ModelKind::Lattice),
        series_points: Some(15),
        dt: Some(dt),
        integrator: Some(integrator),
        precision: Some(precision),
        ..fixed(0.2, 0.1, 64, 0.0, 0.15)
    };
    let integrators = [Integrator::Euler, Integrator::Heun];
    let mut specs = vec![start(REFERENCE_DT, Integrator::Heun, Precision::F64)];
    for integrator in integrators {
        specs.extend(DTS.iter().map(|&dt| start(dt, integrator, Precision::F64)));
    }
    specs.extend(integrators.map(|i| start(0.01, i, Precision::F32)));
    let done = study.run_all(&specs);
    let reference = &done[0].outcome;
    let scale = reference.series.last().expect("rows").stress.abs();
    let mut out = Vec::new();
    for (k, d) in done[1..=2 * DTS.len()].iter().enumerate() {
        let integrator = integrators[k / DTS.len()];
        out.push((integrator, DTS[k % DTS.len()], series_gap(&d.outcome, reference, scale), d.site_steps));
    }
    let rounding = integrators
        .iter()
        .enumerate()
        .map(|(k, &integrator)| {
            let (single, double) = (&done[1 + 2 * DTS.len() + k].outcome, &done[1 + k * DTS.len() + 1].outcome);
            (integrator, series_gap(single, double, scale), series_gap(single, reference, scale))
        })
        .collect();
    (out, rounding)
}

/// The points of the error-bar study (§4): small and large alpha, slow and fast rates, each with
/// its number of seeds (more where a point is cheap, to pin its ratio down). L = 32 at the two
/// costly rates keeps the section to about 50 minutes of two cores.
/// The last number is the seeds of the one-replica columns (the first of the points' seeds,
/// and more beyond them): where it is at least [`FOURS_FROM`], the one-replica runs are also
/// combined four at a time as the solver combines a point's replicas.
const COVERAGE_POINTS: [(f64, f64, i64, u64, u64); 4] =
    [(0.0, 0.03, 32, 20, 8), (0.2, 0.3, 64, 120, 240), (0.4, 0.1, 32, 20, 8), (0.4, 0.3, 64, 20, 8)];
/// One-replica runs from which §4 combines them in fours (ten groups at least).
const FOURS_FROM: u64 = 40;
/// The grid of §5.
const GRID_ALPHAS: [f64; 3] = [0.0, 0.2, 0.4];
const GRID_RATES: [f64; 3] = [0.03, 0.1, 0.3];
const GRID_SIZES: [i64; 3] = [32, 64, 128];
/// The grid's reference: replicas, transient and window (strain).
const REFERENCE: (u32, f64, f64) = (4, 100.0, 50.0);

/// Where the fine preset (eight replicas, two force evaluations a step) is run in the grid.
const FINE_AT: [(i64, &[f64]); 1] = [(32, &[0.3])];

fn at(table: &[(i64, &[f64])], l: i64, gd: f64) -> bool {
    table.iter().any(|(size, rates)| *size == l && rates.contains(&gd))
}

/// The sections run when none are named: §6 and §7 add hours.
pub const DEFAULT_SECTIONS: [u32; 7] = [1, 2, 3, 4, 5, 8, 9];

/// Runs the sections `wanted` (each in 1-9) and writes `OUT_DIR/ACCURACY.md` and
/// `OUT_DIR/accuracy.svg`, keeping every run in `cache`.
pub fn run(out_dir: &str, cache: &str, wanted: &[u32]) {
    let machine = std::fs::read_to_string("/proc/cpuinfo")
        .ok()
        .and_then(|c| {
            c.lines()
                .find(|l| l.starts_with("model name"))
                .map(|l| l.split(':').nth(1).unwrap_or("").trim().to_string())
        })
        .unwrap_or_else(|| "unknown CPU".into());
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    let study = Study { cache: PathBuf::from(cache), threads: cores };
    let mut md = String::new();
    let mut panels = Vec::new();
    let _ = writeln!(
        md,
        "# Speed against accuracy\n\nGenerated by `scripts/accuracy-report` on {cores} cores ({machine}). Seconds \
         are medians per run while the machine ran two at a time; read the site-steps for cost. Every lattice number \
         is a mean with its standard error; \"apart\" is a difference in units of the combined error, so values below \
         2 are below the resolution of the study. Each finished run is kept in `target/accuracy-cache`, so the study \
         resumes where it stopped.\n\n![accuracy](accuracy.svg)\n"
    );
    let missing: Vec<String> = (1..=9).filter(|n| !wanted.contains(n)).map(|n| format!("§{n}")).collect();
    if !missing.is_empty() {
        let _ = writeln!(
            md,
            "This run has only the sections of `ACCURACY_SECTIONS={}`; {} are not on this page.\n",
            wanted.iter().map(u32::to_string).collect::<Vec<_>>().join(","),
            missing.join(", ")
        );
    }
    if wanted.contains(&1) {
        section_trajectory(&study, &mut md, &mut panels);
    }
    if wanted.contains(&2) {
        section_dt(&study, &mut md);
    }
    if wanted.contains(&3) {
        section_transient(&study, &mut md, &mut panels);
    }
    if wanted.contains(&4) {
        section_coverage(&study, &mut md, &mut panels);
    }
    if wanted.contains(&5) {
        section_grid(&study, &mut md, &mut panels);
    }
    if wanted.contains(&6) {
        section_slip(&study, &mut md);
    }
    if wanted.contains(&7) {
        section_precision(&study, &mut md);
    }
    if wanted.contains(&8) {
        section_presets(&mut md);
    }
    if wanted.contains(&9) {
        section_fits(&study, &mut md);
    }
    std::fs::create_dir_all(out_dir).expect("output directory");
    std::fs::write(format!("{out_dir}/ACCURACY.md"), md).expect("write ACCURACY.md");
    std::fs::write(format!("{out_dir}/accuracy.svg"), render(&panels)).expect("write accuracy.svg");
    eprintln!("wrote {out_dir}/ACCURACY.md and {out_dir}/accuracy.svg");
}

fn section_trajectory(study: &Study, md: &mut String, panels: &mut Vec<Panel>) {
    eprintln!("1. trajectory error against dt");
    let (traj, rounding) = trajectory_errors(study);
    let mut layers = Vec::new();
    for (c, integrator) in [Integrator::Euler, Integrator::Heun].into_iter().enumerate() {
        let pts = traj.iter().filter(|t| t.0 == integrator).map(|t| (t.1, t.2.max(1e-16), None, None)).collect();
        layers.push(Layer::Points { label: integrator_name(integrator).into(), color: PALETTE[c].into(), points: pts });
    }
    panels.push(Panel {
        title: "Integration error (strain 0-0.15)".into(),
        x: Axis::log("dt"),
        y: Axis::log("max |Δσ(t)| / σ"),
        layers,
    });
    let _ = writeln!(
        md,
        "## 1. Integration error of the trajectory\n\nThe deterministic start of a flow point (alpha = 0.2, gd = 0.1, \
         L = 64, strain 0 to 0.15, before chaos separates trajectories): largest stress difference from Heun at \
         dt = {REFERENCE_DT}, relative to the stress at strain 0.15. Euler converges at first order, Heun at second. \
         Single precision (last table) adds only round-off.\n\n| integrator | dt | max over t of abs(Δσ) / σ | observed order | \
         site-steps |\n|---|---|---|---|---|"
    );
    for (i, t) in traj.iter().enumerate() {
        let order = if i % DTS.len() > 0 {
            let prev = traj[i - 1];
            format!("{:.2}", (prev.2 / t.2).ln() / (prev.1 / t.1).ln())
        } else {
            String::new()
        };
        let _ = writeln!(md, "| {} | {} | {:.2e} | {order} | {:.3e} |", integrator_name(t.0), t.1, t.2, t.3);
    }
    let _ = writeln!(md, "\n| integrator (dt = 0.01) | f32 against f64 | f32 against the reference |\n|---|---|---|");
    for (integrator, gap, total) in &rounding {
        let _ = writeln!(md, "| {} | {gap:.2e} | {total:.2e} |", integrator_name(*integrator));
    }
}

fn section_dt(study: &Study, md: &mut String) {
    eprintln!("2. steady means against dt and integrator");
    let seeds = 1..=4u64;
    let mut labels = Vec::new();
    let mut specs = Vec::new();
    for integrator in [Integrator::Euler, Integrator::Heun] {
        for &dt in &DTS {
            labels.push(format!("{} dt={dt}", integrator_name(integrator)));
            let base = PointSpec { dt: Some(dt), integrator: Some(integrator), ..fixed(0.2, 0.1, 32, 40.0, 20.0) };
            specs.extend(seeded(&base, seeds.clone()));
        }
    }
    let done = study.run_all(&specs);
    let n = seeds.count();
    let groups: Vec<Vec<&Done>> = done.chunks(n).map(|c| c.iter().collect()).collect();
    let reference = groups.last().expect("settings");
    let (s_ref, e_ref) = (mean_of(reference, "sigma"), mean_of(reference, "e1"));
    let _ = writeln!(
        md,
        "\n## 2. Steady means against dt and integrator\n\nalpha = 0.2, gd = 0.1, L = 32, one replica, transient 40 and \
         window 20 (fixed, equal for every setting), {n} seeds; reference {}. One replica's error undercounts (§4), so \
         read \"apart\" as about twice what it is: the sigma differences (a few parts in 10^3, not ordered by dt) are \
         the seeds' scatter, while Euler's e1 excess at dt = 0.02 (about 1.5 %) is a time-step error.\n\n| setting | <σ> | Δσ / σ | \
         apart | <e1> | Δe1 / e1 | apart | site-steps | s |\n|---|---|---|---|---|---|---|---|---|",
        labels.last().expect("settings")
    );
    for (label, g) in labels.iter().zip(&groups) {
        let (s, e) = (mean_of(g, "sigma"), mean_of(g, "e1"));
        let _ = writeln!(
            md,
            "| {label} | {} | {:+.2e} | {:.1} | {} | {:+.2e} | {:.1} | {:.3e} | {:.2} |",
            fmt_est(s, 4),
            (s.value - s_ref.value) / s_ref.value,
            sigmas(s, s_ref),
            fmt_est(e, 5),
            (e.value - e_ref.value) / e_ref.value,
            sigmas(e, e_ref),
            g[0].site_steps,
            median(g.iter().map(|d| d.seconds).collect()),
        );
    }
}

/// Strain intervals of the approach to the steady state.
const INTERVALS: [(f64, f64); 8] = [
    (0.0, 10.0),
    (10.0, 20.0),
    (20.0, 30.0),
    (30.0, 40.0),
    (40.0, 50.0),
    (50.0, 100.0),
    (100.0, 150.0),
    (150.0, 200.0),
];

fn section_transient(study: &Study, md: &mut String, panels: &mut Vec<Panel>) {
    eprintln!("3. the approach to the steady state");
    let seeds = 8u64;
    let alphas = [0.0, 0.2, 0.4];
    let long = |alpha| PointSpec { series_points: Some(2000), ..fixed(alpha, 0.1, 64, 0.0, 200.0) };
    let specs: Vec<PointSpec> = alphas.iter().flat_map(|&a| seeded(&long(a), 1..=seeds)).collect();
    let done = study.run_all(&specs);
    let interval_means = |d: &Done, (a, b): (f64, f64), col: fn(&yieldsweep_core::observe::SeriesRow) -> f64| {
        let rows: Vec<f64> = d.outcome.series.iter().filter(|r| r.strain > a && r.strain <= b).map(col).collect();
        rows.iter().sum::<f64>() / rows.len().max(1) as f64
    };
    let _ = writeln!(
        md,
        "\n## 3. How long the lattice takes to reach its steady state\n\nL = 64, B = 4, gd = 0.1, Euler dt = 0.01, \
         uniform start, one replica per seed, {seeds} seeds: the mean over seeds of <σ> / <e1> per strain interval, \
         with the spread of one seed in brackets.\n\n| alpha | {} |\n|---|{}",
        INTERVALS.iter().map(|(a, b)| format!("{a}-{b}")).collect::<Vec<_>>().join(" | "),
        "---|".repeat(INTERVALS.len())
    );
    let mut layers = Vec::new();
    for (k, &alpha) in alphas.iter().enumerate() {
        let runs = &done[k * seeds as usize..(k + 1) * seeds as usize];
        let mut cells = Vec::new();
        let mut points = Vec::new();
        for &iv in &INTERVALS {
            let s: Vec<f64> = runs.iter().map(|d| interval_means(d, iv, |r| r.stress)).collect();
            let e: Vec<f64> = runs.iter().map(|d| interval_means(d, iv, |r| r.e1)).collect();
            let ((ms, ss), (me, _)) = (mean_sd(&s), mean_sd(&e));
            cells.push(if alpha == 0.0 {
                format!("{ms:.3} ({ss:.3})")
            } else {
                format!("{ms:.3} ({ss:.3}) / {me:.4}")
            });
            points.push((0.5 * (iv.0 + iv.1), ms, Some(ss / (seeds as f64).sqrt()), None));
        }
        let _ = writeln!(md, "| {alpha} | {} |", cells.join(" | "));
        layers.push(Layer::Points { label: format!("α = {alpha}"), color: PALETTE[k].into(), points });
    }
    panels.push(Panel {
        title: "Approach to the steady state (L = 64, γ̇ = 0.1)".into(),
        x: Axis::linear("strain"),
        y: Axis::linear("<σ> over seeds"),
        layers,
    });
    // The old default against the new, at the point of the issue that started this study.
    let old = PointSpec { seed: Some(1), ..fixed(0.4, 0.1, 64, 4.0, 2.0) };
    let new = PointSpec { seed: Some(1), ..lattice(SceneKind::FlowCurve, 0.4, 0.1, 64) };
    let pair = study.run_all(&[old, new]);
    let reference = {
        let runs = &done[2 * seeds as usize..];
        let s: Vec<f64> = runs.iter().map(|d| interval_means(d, (100.0, 200.0), |r| r.stress)).collect();
        let (m, sd) = mean_sd(&s);
        Estimate { value: m, error: sd / (seeds as f64).sqrt() }
    };
    let _ = writeln!(
        md,
        "\nThe uniform start hardens (alpha = 0) or softens (alpha > 0) over a strain that grows with alpha, and at \
         alpha = 0.4 a seed may sit in a metastable state (σ about 3.46) for a strain of 50-150 before it settles \
         (about 3.38); the spread between seeds over 20-50 is that. Beyond the transient the lattice still ages \
         slowly: at alpha = 0 its flow stress falls by about 0.15 % and its energy rises by about 1 % per doubling of \
         the strain, out to a strain of 400 at least, at dt = 0.01 and 0.005 alike (so it is the model, not the \
         integration). A run is therefore only as converged as the precision it is judged at (§4).\n\n\
         At alpha = 0.4, gd = 0.1, L = 64, seed 1 (reference: the seeds above over strain 100-200, {}):\n\n| protocol | \
         <σ> | Δ / σ | apart | converged | strain run | site-steps | s |\n|---|---|---|---|---|---|---|---|",
        fmt_est(reference, 4)
    );
    for (label, d) in ["solver 0.9.0's default: transient 4, window 2, one run", "the default now (standard preset)"]
        .iter()
        .zip(&pair)
    {
        let s = scalar(d, "sigma");
        let c = d.outcome.convergence.as_ref().expect("lattice runs say how they converged");
        let _ = writeln!(
            md,
            "| {label} | {} | {:+.2e} | {:.1} | {} | {:.0} x {} | {:.3e} | {:.1} |",
            fmt_est(s, 4),
            (s.value - reference.value) / reference.value,
            sigmas(s, reference),
            if c.converged { "yes" } else { "no" },
            c.run,
            c.replicas,
            d.site_steps,
            d.seconds
        );
    }
}

fn section_coverage(study: &Study, md: &mut String, panels: &mut Vec<Panel>) {
    eprintln!("4. error bars against the spread of seeds");
    let _ = writeln!(
        md,
        "\n## 4. Are the error bars honest?\n\n20-120 points of the standard preset (4 replicas each) per \
         setting, independent seeds: the spread (standard deviation) of their means against the mean of their stated \
         errors. An honest error gives a ratio near 1 (the target is 0.8-1.25; with 20 points the ratio \
         itself is uncertain by about ±20 %, the ± given). The \"one replica\" columns are the same for one replica per \
         point (the error each run's autocorrelation gives alone; 8 seeds, 240 at alpha = 0.2): the lattice's slow \
         modes (metastable band arrangements, the slow ageing of §3) outlast one run's window, so that error \
         undercounts. The \"in fours\" columns are a control of the replica rule itself: those one-replica runs \
         (independent seeds, so independent by construction) that stopped at the strain most stopped at, combined \
         four at a time by the solver's own rule (`stats::replicas::combine`), as if they were one point's \
         replicas. The bold columns take every point; \"converged\" takes the points that say `converged: true` \
         alone (a result, in the project's sense: the others warn that they are not); \"one window\" the converged \
         points that stopped at the strain most stopped at (given as \"points at strain\"): they share one \
         averaged window, and so one age of a lattice that ages, while a point that doubled averages a later \
         window, lower by about what its systematic error states.\n\n| alpha | gd | L | \
         converged | strain run | <σ> | spread / stated, σ | spread / stated, e1 | converged: σ | converged: e1 | \
         one window: points | one window: σ | one window: e1 | one replica: σ | one replica: e1 | in fours: σ | in fours: e1 | s per point \
         |\n|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"
    );
    let mut ratios = Vec::new();
    let mut pulls = Vec::new();
    for (k, &(alpha, gd, l, count, singles)) in COVERAGE_POINTS.iter().enumerate() {
        let base = lattice(SceneKind::FlowCurve, alpha, gd, l);
        let seed = |s: u64| 1000 * (k as u64 + 1) + s;
        let done = study.run_all(&seeded(&base, (1..=count).map(seed)));
        let one = PointSpec { replicas: Some(1), ..base.clone() };
        let single = study.run_all(&seeded(&one, (1..=singles).map(seed)));
        let ratio = |runs: &[&Done], name: &str| {
            let values: Vec<f64> = runs.iter().map(|d| scalar(d, name).value).collect();
            let errors: Vec<f64> = runs.iter().map(|d| scalar(d, name).error).collect();
            spread_over_stated(&values, &errors)
        };
        // The control: one-replica runs of different seeds, independent by construction, that
        // stopped where most did, combined four at a time by the solver's own rule.
        let fours = |name: &str| {
            let modal = modal_run(&single)?;
            let like: Vec<&Done> = single.iter().filter(|d| run_of(d) == Some(modal)).collect();
            let (values, errors): (Vec<f64>, Vec<f64>) = like
                .chunks_exact(4)
                .filter_map(|four| {
                    let per: Vec<Correlated> = four.iter().map(|d| as_replica(scalar(d, name))).collect();
                    replicas::combine(&per, 1).map(|c| (c.mean, c.error))
                })
                .unzip();
            (singles >= FOURS_FROM).then(|| spread_over_stated(&values, &errors)).flatten()
        };
        let show = |r: Option<(f64, f64)>| r.map_or("(e1 = 0)".into(), |(r, e)| format!("{r:.2} ± {e:.2}"));
        let show_fours = |r: Option<(f64, f64)>| r.map_or("—".into(), |(r, e)| format!("{r:.2} ± {e:.2}"));
        // Pulls: each point's deviation from its setting's mean in units of its own stated error.
        for name in ["sigma", "e1"] {
            let values: Vec<f64> = done.iter().map(|d| scalar(d, name).value).collect();
            let (mean, _) = mean_sd(&values);
            if mean.abs() < 1e-12 {
                continue; // e1 at alpha = 0: round-off, nothing to pull
            }
            let n = values.len() as f64;
            pulls.extend(done.iter().filter_map(|d| {
                let e = scalar(d, name);
                // The mean is the setting's own, so each deviation has n - 1 of n degrees of freedom.
                (e.error > 0.0).then(|| (e.value - mean) / e.error * (n / (n - 1.0)).sqrt())
            }));
        }
        let all: Vec<&Done> = done.iter().collect();
        let single: Vec<&Done> = single.iter().collect();
        let results: Vec<&Done> =
            done.iter().filter(|d| d.outcome.convergence.as_ref().is_some_and(|c| c.converged)).collect();
        let converged = results.len();
        // The converged points that stopped where most did: one window, one age.
        let modal = modal_run(results.iter().copied());
        let same_window: Vec<&Done> = results.iter().copied().filter(|d| run_of(d) == modal).collect();
        let runs: Vec<f64> = done.iter().filter_map(|d| d.outcome.convergence.as_ref().map(|c| c.run)).collect();
        let (mean_sigma, _) = mean_sd(&done.iter().map(|d| scalar(d, "sigma").value).collect::<Vec<_>>());
        let (rs, re) = (ratio(&all, "sigma"), ratio(&all, "e1"));
        let first = |r: Option<(f64, f64)>| r.map(|r| r.0);
        ratios.push((k, first(rs), first(re), first(ratio(&single, "sigma"))));
        let _ = writeln!(
            md,
            "| {alpha} | {gd} | {l} | {converged} of {} | {:.0}-{:.0} | {mean_sigma:.4} | **{}** | **{}** | {} | {} | \
             {} at {} | {} | {} | {} | {} | {} | {} | {:.0} |",
            done.len(),
            runs.iter().copied().fold(f64::INFINITY, f64::min),
            runs.iter().copied().fold(0.0, f64::max),
            show(rs),
            show(re),
            show(ratio(&results, "sigma")),
            show(ratio(&results, "e1")),
            same_window.len(),
            modal.unwrap_or(0),
            show(ratio(&same_window, "sigma")),
            show(ratio(&same_window, "e1")),
            show(ratio(&single, "sigma")),
            show(ratio(&single, "e1")),
            show_fours(fours("sigma")),
            show_fours(fours("e1")),
            median(done.iter().map(|d| d.seconds).collect())
        );
    }
    let within = |k: f64| pulls.iter().filter(|z| z.abs() < k).count() as f64 / pulls.len() as f64;
    let _ = writeln!(
        md,
        "\nPooled over every setting, of the {} pulls (each point's deviation from its setting's mean over its own \
         stated error, σ and e1) **{:.0} % lie within 1 and {:.0} % within 2** of their errors. An error estimated from \
         the spread of 4 replicas has 3 degrees of freedom, so honest errors give a Student t with 3 degrees of \
         freedom at worst (61 % and 86 %) and a normal at best (68 % and 95 %): the RMS of the pulls is no test, since \
         it is √3 for honest 4-replica errors. The seeds of the one-replica columns begin with those of the \
         points: a one-replica point is that point's replica 0, judged alone.",
        pulls.len(),
        100.0 * within(1.0),
        100.0 * within(2.0),
    );
    let _ = writeln!(
        md,
        "\nWhat the ratios show (read from the points' own results at solver 0.13.0; the ratios leave out the \
         systematic error of §5, which is common to every seed of a setting and no spread of seeds can show). \
         Taking the converged points, the results in the project's sense, the ratio is 0.91 for σ at alpha = 0 \
         (gd = 0.03, L = 32), 0.77 ± 0.07 at alpha = 0.2 (gd = 0.3, L = 64, 120 seeds), 1.02 and 0.94 at \
         alpha = 0.4 (gd = 0.1, L = 32; gd = 0.3, L = 64), and 0.87, 0.94, 0.89 for e1 where it is not zero. \
         The lattice ages, so a point that doubles averages a later window, lower by about its systematic error, \
         and how many of a batch double is random: at 0.12.0, whose values are those of 0.13.0 bit for bit and \
         whose errors left the mixture out, these 120 seeds had 2 doubling and spread 1.21x their errors, 110 \
         more (seeds 6001-6110, docs/STATISTICS.md) 9 doubling and 1.44x. Since 0.13.0 each point states, in its \
         statistical error, the spread that mixture of windows adds (`stop_chance`, `stats::stopping`): the \
         chance that another seed stops at another doubling, from how near its own checks came to failing, \
         times the change the ageing law predicts between the windows. Over those 230 seeds the chances sum to \
         11.2 for 11 points that doubled, and the ratios become 0.77 and 1.03 (0.90 ± 0.04 pooled) for σ, \
         0.87 and 1.21 (1.04 ± 0.05) for e1. The stated mixture overstates at the points near a threshold: \
         their own drift, from which the change is taken, is large (σ: 0.018 where the chance is above 0.1, \
         0.009 elsewhere, against 0.008 between the two windows' means) partly by the noise that put their \
         check near its threshold. So the errors now err on the side of caution where the old ones undercounted. \
         Taking only the points of one window (the \"one window\" columns), the ratios are 0.73, 0.71, 0.56 and \
         0.98 for σ and 0.84, 0.67, 0.88 for e1: below 1, since the mixture term is the spread over windows, \
         and points of one window share theirs (at alpha = 0.4, L = 32 the six converged points at 400 spread \
         less than their errors say, six points: 2.3 of that ratio's errors below 1). The \"in fours\" control \
         separates the replica rule from the lattice: 240 one-replica runs, independent by construction, \
         combined four at a time by the solver's own rule give 0.90 ± 0.10 for σ and 0.89 ± 0.11 for e1 \
         (1.04 and 1.02 at 0.12.0, before the one-replica runs' errors, which the rule takes in, included their \
         mixture), so the rule (the larger of the replicas' own errors and their spread over c4) is unbiased for \
         independent replicas. One replica alone undercounts by 1.9-3.2x (its own autocorrelation error cannot \
         see the slow modes). At alpha = 0.4, L = 32, gd = 0.1, with the points that did not converge the ratio \
         is 1.7: that small lattice has long-lived states (σ about 3.46 and below 3.42), and the 5 points that \
         ran to their budget of 400 without converging average over their last 100-150 only, from 3.40 to \
         3.48; they say `converged: false` with a warning."
    );
    panels.push(Panel {
        title: "Seed spread / stated error (§4)".into(),
        x: Axis::linear("setting"),
        y: Axis::linear("ratio"),
        layers: vec![
            Layer::Points {
                label: "σ, 4 replicas".into(),
                color: PALETTE[0].into(),
                points: ratios.iter().filter_map(|(k, r, _, _)| r.map(|r| (*k as f64 + 1.0, r, None, None))).collect(),
            },
            Layer::Points {
                label: "e1, 4 replicas".into(),
                color: PALETTE[1].into(),
                points: ratios.iter().filter_map(|(k, _, r, _)| r.map(|r| (*k as f64 + 1.0, r, None, None))).collect(),
            },
            Layer::Points {
                label: "σ, 1 replica".into(),
                color: PALETTE[3].into(),
                points: ratios.iter().filter_map(|(k, _, _, r)| r.map(|r| (*k as f64 + 1.0, r, None, None))).collect(),
            },
            Layer::Line {
                label: "honest".into(),
                color: PALETTE[6].into(),
                dashed: true,
                points: vec![(1.0, 1.0), (4.0, 1.0)],
            },
        ],
    });
}

/// One preset's worst case over the grid of §5.
struct Worst {
    preset: Preset,
    points: usize,
    max_rel: f64,
    /// In statistical errors, and in statistical and systematic errors together.
    max_z: f64,
    max_z_stated: f64,
    covered: usize,
    covered_stated: usize,
    falling: usize,
    converged: usize,
    site_steps: f64,
    seconds: f64,
}

/// What §5's tables show, read from them at the solver version named.
const GRID_READING: &str = "How to read it (measured at solver 0.12.0, whose values and statistical errors are those \
    of 0.11.0 bit for bit; at 0.13.0 every value is the same and each monitored mean's statistical error also \
    includes the mixture of windows of §4, so it is at least the one read here and covers at least as many \
    points): the standard preset is within 0.9 % of the reference at every one of the 27 points (at L = \
    128, gd = 0.03: +0.15 %, +0.40 % and -0.27 % at alpha = 0, 0.2 and 0.4), and its stated errors, statistical and \
    systematic together, cover the difference at all 27 (1.3 combined errors apart at most); its statistical error \
    alone covers it at 15. Where it alone does not, the difference is ageing: at alpha = 0 and 0.2 the stress still \
    falls slowly after the transient (§3), and the reference averages later (strain 100-150) than the point (50-100), \
    so the point is high by the ageing between the two windows; at alpha = 0.4 the points that run to 400 average \
    later than the reference and are low. No statistical error includes that; the systematic error, what the drift \
    across a point's own window predicts a run twice as long would change, does. It is 0.1-1.6 % of σ for the \
    standard preset, larger than the statistical error at most points: at the precision of 4 replicas the lattice's \
    ageing, not its noise, limits a point, and the number to quote against another run is σ ± stat ± sys. One \
    standard point says `converged: false` (alpha = 0.4, gd = 0.3, L = 32, at its budget of 400, 0.59 % high and \
    covered). The draft preset says `converged` at every point while it is up to 4.9 % high (alpha = 0.4), and its \
    systematic error covers that at 15 of 27 points only: its first run of 20 is shorter than the transient, and the \
    drift between the halves of 10-20 understates how far the stress still has to fall. A draft point at alpha > 0 \
    is a sketch, not a converged number, whatever its flag says.";

fn section_grid(study: &Study, md: &mut String, panels: &mut Vec<Panel>) {
    eprintln!("5. the presets over the grid");
    let grid: Vec<(f64, f64, i64)> = GRID_ALPHAS
        .iter()
        .flat_map(|&a| GRID_RATES.iter().flat_map(move |&g| GRID_SIZES.iter().map(move |&l| (a, g, l))))
        .collect();
    let (replicas, transient, window) = REFERENCE;
    let reference = |&(a, g, l): &(f64, f64, i64)| PointSpec {
        transient_strain: Some(transient),
        window_strain: Some(window),
        replicas: Some(replicas),
        seed: Some(7),
        ..lattice(SceneKind::FlowCurve, a, g, l)
    };
    let presets = [Preset::Draft, Preset::Standard, Preset::Fine];
    let preset_specs = |preset: Preset| -> Vec<PointSpec> {
        grid.iter()
            .filter(|&&(_, g, l)| preset != Preset::Fine || at(&FINE_AT, l, g))
            .map(|&(a, g, l)| PointSpec {
                preset: Some(preset),
                seed: Some(1),
                ..lattice(SceneKind::FlowCurve, a, g, l)
            })
            .collect()
    };
    // Every run of the section in one batch (the references and each preset's points), so that
    // the cores stay busy until the last; the tables below read them back.
    let references: Vec<PointSpec> = grid.iter().map(reference).collect();
    let mut batch = references.clone();
    batch.extend(presets.iter().flat_map(|&p| preset_specs(p)));
    study.run_all(&batch);
    let references = study.run_all(&references);
    let _ = writeln!(
        md,
        "\n## 5. The presets over a grid of points\n\nFor every alpha in {GRID_ALPHAS:?}, gd in {GRID_RATES:?} and L in \
         {GRID_SIZES:?} (27 points; at L = 128, gd = 0.03 a reference alone takes 25 minutes of both cores): a reference of {replicas} replicas run to strain {} and averaged over strain {transient}-{} \
         (Euler dt = 0.01; the ageing of §3 makes any reference a convention: this one is later than every preset's \
         window), and one point (seed 1) of each preset. Δ is the preset's <σ> minus the reference's, relative; \
         \"apart\" is |Δ| in units of the combined statistical error, \"apart, stat ⊕ sys\" in units of the \
         combined statistical and systematic errors (\"stat ⊕ sys\", the point's own); \"covered\" when that is at \
         most 2.\n",
        transient + window,
        transient + window
    );
    let mut worst = Vec::new();
    let mut z_points = Vec::new();
    for (p_index, &preset) in presets.iter().enumerate() {
        let here: Vec<usize> =
            (0..grid.len()).filter(|&i| preset != Preset::Fine || at(&FINE_AT, grid[i].2, grid[i].1)).collect();
        let done = study.run_all(&preset_specs(preset));
        let _ = writeln!(
            md,
            "### {}\n\n| alpha | gd | L | reference <σ> | <σ> | stat ⊕ sys | Δσ / σ | apart | apart, stat ⊕ sys | Δe1 / e1 | \
             apart | converged | strain run | site-steps | s |\n|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|",
            preset.name()
        );
        let (mut max_rel, mut max_z, mut covered, mut total_steps, mut total_secs, mut converged) =
            (0.0f64, 0.0f64, 0, 0.0, 0.0, 0);
        let (mut falling, mut covered_stated, mut max_z_stated) = (0, 0, 0.0f64);
        for (&i, d) in here.iter().zip(&done) {
            let (point, r) = (&grid[i], &references[i]);
            let (s_ref, s) = (scalar(r, "sigma"), scalar(d, "sigma"));
            let (e_ref, e) = (scalar(r, "e1"), scalar(d, "e1"));
            let rel = (s.value - s_ref.value) / s_ref.value;
            let z = sigmas(s, s_ref);
            let e1_rel = if e_ref.value.abs() > 1e-12 {
                format!("{:+.2e}", (e.value - e_ref.value) / e_ref.value)
            } else {
                "".into()
            };
            let e1_z = if e_ref.value.abs() > 1e-12 { format!("{:.1}", sigmas(e, e_ref)) } else { "".into() };
            let c = d.outcome.convergence.as_ref().expect("lattice runs say how they converged");
            max_rel = max_rel.max(rel.abs());
            max_z = max_z.max(z);
            covered += usize::from(z <= 2.0);
            falling += usize::from(scalar(d, "sigma_drift").value < 0.0);
            let (t, t_ref) = (with_systematic(d, "sigma"), with_systematic(r, "sigma"));
            let z_stated = sigmas(t, t_ref);
            max_z_stated = max_z_stated.max(z_stated);
            covered_stated += usize::from(z_stated <= 2.0);
            converged += usize::from(c.converged);
            total_steps += d.site_steps;
            total_secs += d.seconds;
            z_points.push((p_index as f64 + 1.0 + 0.02 * (z_points.len() % grid.len()) as f64, z_stated, None, None));
            let _ = writeln!(
                md,
                "| {} | {} | {} | {} | {} | {:.4} | {rel:+.2e} | {z:.1} | **{z_stated:.1}** | {e1_rel} | {e1_z} | {} | {:.0} | \
                 {:.3e} | {:.1} |",
                point.0,
                point.1,
                point.2,
                fmt_est(s_ref, 4),
                fmt_est(s, 4),
                t.error,
                if c.converged { "yes" } else { "no" },
                c.run,
                d.site_steps,
                d.seconds
            );
        }
        worst.push(Worst {
            preset,
            points: here.len(),
            max_rel,
            max_z,
            max_z_stated,
            covered,
            covered_stated,
            falling,
            converged,
            site_steps: total_steps,
            seconds: total_secs,
        });
        let _ = writeln!(md);
    }
    let _ = writeln!(
        md,
        "Over the grid (fine at L = 32, gd = 0.3 only). \"stat ⊕ sys\" is the point's stated statistical and \
         systematic errors in quadrature: the systematic error is what the drift across the point's averaged part \
         predicts a run twice as long would change, if σ falls as the logarithm of the strain (the ageing of §3). \
         \"apart\" uses the statistical errors alone, \"apart, stat ⊕ sys\" both, for the point and the reference; \
         \"covered\" when that is at most 2. \"σ falls\" counts the points whose σ drifts down between the halves \
         of their averaged part.\n\n| preset | points | worst abs(Δσ) / σ | worst apart | covered, stat | worst \
         apart, stat ⊕ sys | covered, stat ⊕ sys | σ falls | converged | site-steps in all | s in all \
         |\n|---|---|---|---|---|---|---|---|---|---|---|"
    );
    for w in worst {
        let n = w.points;
        let _ = writeln!(
            md,
            "| {} | {n} | {:.2e} | {:.1} | {} of {n} | {:.1} | **{} of {n}** | {} of {n} | {} of {n} | {:.3e} | {:.0} |",
            w.preset.name(),
            w.max_rel,
            w.max_z,
            w.covered,
            w.max_z_stated,
            w.covered_stated,
            w.falling,
            w.converged,
            w.site_steps,
            w.seconds
        );
    }
    let _ = writeln!(md, "\n{GRID_READING}");
    panels.push(Panel {
        title: "Preset against reference (§5): |Δσ| / (stat ⊕ sys)".into(),
        x: Axis::linear("draft · standard · fine"),
        y: Axis::linear("apart"),
        layers: vec![
            Layer::Points { label: "grid points".into(), color: PALETTE[0].into(), points: z_points },
            Layer::Line {
                label: "2 errors".into(),
                color: PALETTE[6].into(),
                dashed: true,
                points: vec![(1.0, 2.0), (3.6, 2.0)],
            },
        ],
    });
}

fn section_slip(study: &Study, md: &mut String) {
    eprintln!("6. slip deviation");
    let slip = |preset: Preset| PointSpec { preset: Some(preset), ..lattice(SceneKind::SlipOrientation, 0.3, 0.1, 32) };
    let reference = PointSpec { windows: Some(40), replicas: Some(8), seed: Some(7), ..slip(Preset::Standard) };
    let r = &study.run_all(&[reference])[0];
    let d_ref = scalar(r, "delta");
    let _ = writeln!(
        md,
        "\n## 6. Slip deviation\n\nδ = (θ+ − θ−)/2 − 45° at alpha = 0.3, gd = 0.1, L = 32, in degrees, the draft and standard \
         presets (fine: not run, hours of these two cores) over 4 seeds (their mean and its error) against a reference of 8 replicas x 40 windows ({}).\n\n| preset | δ \
         (deg) | Δδ (deg) | apart | spread of the seeds / mean stated error | site-steps | s |\n|---|---|---|---|---|---|---|",
        fmt_est(d_ref, 2)
    );
    for preset in [Preset::Draft, Preset::Standard] {
        let done = study.run_all(&seeded(&slip(preset), 1..=4));
        let runs: Vec<&Done> = done.iter().collect();
        let d = mean_of(&runs, "delta");
        let values: Vec<f64> = runs.iter().map(|x| scalar(x, "delta").value).collect();
        let stated = runs.iter().map(|x| scalar(x, "delta").error).sum::<f64>() / runs.len() as f64;
        let _ = writeln!(
            md,
            "| {} | {} | {:+.2} | {:.1} | {:.2} | {:.3e} | {:.1} |",
            preset.name(),
            fmt_est(d, 2),
            d.value - d_ref.value,
            sigmas(d, d_ref),
            mean_sd(&values).1 / stated,
            runs[0].site_steps,
            median(runs.iter().map(|x| x.seconds).collect())
        );
    }
}

fn section_precision(study: &Study, md: &mut String) {
    eprintln!("7. precision");
    let _ = writeln!(
        md,
        "\n## 7. Precision\n\n`\"precision\": \"f32\"` computes the lattice's forces, rates and FFTs in single precision \
         on a double-precision state (strains and basins stay f64, so small increments of large strains are not \
         rounded away); §1 shows it adds only round-off to a trajectory. Steady means of the standard preset at \
         alpha = 0.2, gd = 0.1, L = 32, 2 seeds, in each precision (the step's speed in each is in \
         `docs/PERFORMANCE.md`):\n\n| precision | <σ> | <e1> | σ apart | e1 apart | s |\n|---|---|---|---|---|---|"
    );
    let point = lattice(SceneKind::FlowCurve, 0.2, 0.1, 32);
    let f64_runs = study.run_all(&seeded(&PointSpec { precision: Some(Precision::F64), ..point.clone() }, 1..=2));
    let f32_runs = study.run_all(&seeded(&PointSpec { precision: Some(Precision::F32), ..point }, 1..=2));
    let a: Vec<&Done> = f64_runs.iter().collect();
    let b: Vec<&Done> = f32_runs.iter().collect();
    for (label, runs) in [("f64", &a), ("f32", &b)] {
        let (s, e) = (mean_of(runs, "sigma"), mean_of(runs, "e1"));
        let _ = writeln!(
            md,
            "| {label} | {} | {} | {:.1} | {:.1} | {:.1} |",
            fmt_est(s, 4),
            fmt_est(e, 5),
            sigmas(s, mean_of(&a, "sigma")),
            sigmas(e, mean_of(&a, "e1")),
            median(runs.iter().map(|x| x.seconds).collect())
        );
    }
}

fn section_presets(md: &mut String) {
    let _ = writeln!(
        md,
        "\n## 8. The presets\n\nA sweep or point may name `\"preset\": \"draft\" | \"standard\" | \"fine\"` (default \
         `standard`); fields given explicitly win. A lattice average runs each replica for the first run, checks \
         where its transient ends, whether its averaged part still drifts and whether its targets are met, and \
         doubles the run until they pass or the budget is spent; its result says which (`converged`, `target_met`, \
         `stopped`), where the steady state began, and states its own measured errors.\n\n| preset | dt | integrator | \
         lattice precision | replicas | first run (strain) | budget (strain) | targets |\n|---|---|---|---|---|---|---|---|"
    );
    for preset in Preset::ALL {
        let targets = preset
            .targets(yieldsweep_core::spec::Control::Strain)
            .into_iter()
            .map(|(k, v)| format!("{k} {}", serde_json::to_value(v).expect("serialises").as_str().unwrap_or("")))
            .collect::<Vec<_>>()
            .join(", ");
        let _ = writeln!(
            md,
            "| {} | {} | {} | {} | {} | {} | {} | {targets} |",
            preset.name(),
            preset.dt(),
            integrator_name(preset.integrator()),
            if preset.precision() == Precision::F32 { "f32" } else { "f64" },
            preset.replicas(),
            preset.min_strain(),
            preset.max_strain()
        );
    }
}

/// One sweep's points, `spec_at(x)` for each `x`, run and read as the data of a fit of sigma.
/// The data of a fit: `name` of the point `spec_at(x)` at each `x`.
fn fit_data(
    study: &Study,
    xs: &[f64],
    name: &str,
    spec_at: impl Fn(f64) -> PointSpec,
) -> Vec<yieldsweep_core::analysis::fit::Datum> {
    let specs: Vec<PointSpec> = xs.iter().map(|&x| spec_at(x)).collect();
    let done = study.run_all(&specs);
    xs.iter()
        .zip(&done)
        .map(|(&x, d)| {
            let s = scalar(d, name);
            yieldsweep_core::analysis::fit::Datum { x, y: s.value, err: Some(s.error) }
        })
        .collect()
}

/// Seeds of the fit study (§9).
const FIT_SEEDS: u64 = 12;

/// For each of the [`FIT_SEEDS`] seeds, `fit` of `name` over the points `spec_at(seed, x)`.
fn per_seed<T>(
    study: &Study,
    xs: &[f64],
    name: &str,
    spec_at: impl Fn(u64, f64) -> PointSpec,
    fit: impl Fn(&[yieldsweep_core::analysis::fit::Datum]) -> Option<T>,
) -> Vec<T> {
    (1..=FIT_SEEDS).filter_map(|seed| fit(&fit_data(study, xs, name, |x| spec_at(seed, x)))).collect()
}

fn section_fits(study: &Study, md: &mut String) {
    use yieldsweep_core::analysis::fit::{herschel_bulkley, line};
    eprintln!("9. fit errors against the scatter of seeds");
    let _ = writeln!(
        md,
        "\n## 9. Fit errors against the scatter of seeds\n\nThe sweep-level fits state errors from the full \
         covariance of their parameters and the points' errors (`analysis/fit.rs`). Here each of {FIT_SEEDS} seeds \
         runs a whole draft sweep, is fitted alone, and the spread of the fitted parameters over the seeds is set \
         against their mean stated error (honest: near 1; with about 3 degrees of freedom per fit, and errors \
         inflated by max(chi2/dof, 1), about 0.9 is expected).\n\n| fit | parameter | mean over seeds | spread | mean \
         stated error | spread / stated |\n|---|---|---|---|---|---|"
    );
    let draft = |spec: PointSpec| PointSpec { preset: Some(Preset::Draft), ..spec };
    // Flow curves: alpha = 0.2, L = 32, six rates from 0.01 to 1.
    let rates: Vec<f64> = (0..6).map(|i| 10f64.powf(-2.0 + 0.4 * f64::from(i))).collect();
    let fits = per_seed(
        study,
        &rates,
        "sigma",
        |seed, gd| draft(PointSpec { seed: Some(seed), ..lattice(SceneKind::FlowCurve, 0.2, gd, 32) }),
        herschel_bulkley,
    );
    let row = |md: &mut String, fit: &str, name: &str, pairs: Vec<(f64, f64)>| {
        let (m, sd) = mean_sd(&pairs.iter().map(|p| p.0).collect::<Vec<_>>());
        let stated = pairs.iter().map(|p| p.1).sum::<f64>() / pairs.len().max(1) as f64;
        let _ = writeln!(
            md,
            "| {fit} ({} seeds) | {name} | {m:.4} | {sd:.4} | {stated:.4} | {:.2} |",
            pairs.len(),
            sd / stated
        );
    };
    row(
        md,
        "Herschel-Bulkley, alpha = 0.2, L = 32",
        "sigma_c",
        fits.iter().map(|f| (f.sigma_c, f.sigma_c_err)).collect(),
    );
    row(md, "Herschel-Bulkley, alpha = 0.2, L = 32", "beta", fits.iter().map(|f| (f.beta, f.beta_err)).collect());
    // Failure envelopes: alpha = 0.3, L = 16, gd = 0.01, three pressures, same seed at each.
    let pressures = [0.0, 0.5, 1.0];
    let slopes = per_seed(
        study,
        &pressures,
        "sigma",
        |seed, p| {
            draft(PointSpec { p: Some(p), seed: Some(seed), ..lattice(SceneKind::FailureEnvelope, 0.3, 0.01, 16) })
        },
        line,
    );
    row(
        md,
        "failure envelope, alpha = 0.3, L = 16",
        "sin phi (slope)",
        slopes.iter().map(|l| (l.slope, l.slope_err)).collect(),
    );
    row(
        md,
        "failure envelope, alpha = 0.3, L = 16",
        "sigma_c(0)",
        slopes.iter().map(|l| (l.intercept, l.intercept_err)).collect(),
    );
    // Slip orientation: L = 32, gd = 0.1, five alphas; the slope of delta against alpha.
    let alphas = [0.0, 0.1, 0.2, 0.3, 0.4];
    let slips = per_seed(
        study,
        &alphas,
        "delta",
        |seed, a| draft(PointSpec { seed: Some(seed), ..lattice(SceneKind::SlipOrientation, a, 0.1, 32) }),
        line,
    );
    row(
        md,
        "slip orientation, L = 32, gd = 0.1",
        "d delta / d alpha (deg)",
        slips.iter().map(|l| (l.slope, l.slope_err)).collect(),
    );
}
