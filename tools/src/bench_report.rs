//! Runs the solver's benchmarks and writes `docs/PERFORMANCE.md` from their medians (`scripts/
//! bench-report`). A round runs the step bench (criterion; its old results are removed first so
//! that nothing stale is reported; `--reuse` skips it and reads the last run) and the paired FFTW
//! bench right after it (when libfftw3-dev is installed); the page reports medians over the
//! rounds. Then, once: the one-site bench (skipped with `--reuse`), the memory example and
//! the sweep throughput (`throughput.rs`: a sweep through the service, 1 against 2 workers). Every number in
//! the page comes from this run; the machine, its load and the commit are named.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use serde_json::Value;

use crate::throughput;
use crate::workspace::{self, output, run};

const SIZES: [usize; 5] = [64, 128, 256, 512, 1024];
/// The lanes of `core/benches/one_site.rs`.
const ONE_SITE_LANES: [usize; 3] = [8, 64, 512];
const OUT: &str = "docs/PERFORMANCE.md";
const STEP_GROUPS: [&str; 7] = [
    "lattice_step",
    "lattice_step_f32",
    "lattice_step_2_threads",
    "lattice_step_alpha0",
    "fft_floor",
    "force_loop",
    "force_loop_f32",
];

fn criterion() -> PathBuf {
    workspace::target_dir().join("criterion")
}

/// Criterion's median of the per-iteration time, in ns, or `None` if not measured.
fn median_ns(group: &str, bench_id: &str) -> Option<f64> {
    let path = criterion().join(group).join(bench_id).join("new/estimates.json");
    let estimates: Value = serde_json::from_str(&std::fs::read_to_string(path).ok()?).ok()?;
    estimates["median"]["point_estimate"].as_f64()
}

fn json_lines(text: &str) -> Vec<Value> {
    text.lines().filter(|l| l.starts_with('{')).filter_map(|l| serde_json::from_str(l).ok()).collect()
}

fn load() -> String {
    let avg = std::fs::read_to_string("/proc/loadavg").unwrap_or_default();
    avg.split_whitespace()
        .take(3)
        .filter_map(|x| x.parse::<f64>().ok())
        .map(|x| format!("{x:.1}"))
        .collect::<Vec<_>>()
        .join(" ")
}

fn fmt(x: Option<f64>, digits: usize) -> String {
    x.map_or_else(|| "–".into(), |x| format!("{x:.digits$}"))
}

fn ratio(a: Option<f64>, b: Option<f64>) -> Option<f64> {
    Some(a? / b?)
}

fn median(mut values: Vec<f64>) -> Option<f64> {
    values.sort_by(f64::total_cmp);
    let n = values.len();
    match n {
        0 => None,
        _ if n % 2 == 1 => Some(values[n / 2]),
        _ => Some((values[n / 2 - 1] + values[n / 2]) / 2.0),
    }
}

/// One round's figures by (name, L): ns per site per step, or a paired ratio.
type Round = BTreeMap<(String, usize), f64>;

/// One round: the step bench, then the paired FFTW bench right after it.
fn measure_round(reuse: bool) -> Result<Round> {
    if !reuse {
        for group in STEP_GROUPS {
            let _ = std::fs::remove_dir_all(criterion().join(group));
        }
        run(&["cargo", "bench", "-p", "yieldsweep-core", "--bench", "step"])?;
    }
    let mut values = Round::new();
    for group in STEP_GROUPS {
        for l in SIZES {
            if let Some(t) = median_ns(group, &l.to_string()) {
                values.insert((group.into(), l), t / (l * l) as f64);
            }
        }
    }
    let fftw_rows = if Path::new("/usr/include/fftw3.h").exists() {
        let sizes: Vec<String> = SIZES.iter().map(usize::to_string).collect();
        let mut pairs = vec![
            "cargo",
            "bench",
            "-q",
            "-p",
            "yieldsweep-core",
            "--features",
            "fftw-bench",
            "--bench",
            "fftw_pairs",
            "--",
        ];
        pairs.extend(sizes.iter().map(String::as_str));
        json_lines(&output(&pairs)?)
    } else {
        eprintln!("FFTW not measured: apt-get install -y libfftw3-dev");
        Vec::new()
    };
    // Per size and precision: the paired step, one FFTW round trip (r2c + c2r), and the median of
    // the pairs' ratios.
    for r in fftw_rows {
        let (Some(p), Some(l)) = (r["precision"].as_str(), r["l"].as_u64()) else { continue };
        let l = l as usize;
        let mut put = |name: &str, v: Option<f64>| {
            if let Some(v) = v {
                values.insert((format!("{name}_{p}"), l), v);
            }
        };
        let round_trip = r["fftw_round_trip_ns_per_site"].as_f64();
        put("paired_step", r["step_ns_per_site"].as_f64());
        put("fftw", round_trip);
        put("fftw_conventional", round_trip.map(|t| 3.0 * t));
        put("per_round_trip", r["step_per_round_trip"].as_f64());
        put("per_conventional", r["step_per_conventional"].as_f64());
    }
    Ok(values)
}

/// The figures of every round.
struct Rounds(Vec<Round>);

impl Rounds {
    /// Median over the rounds of a (name, L) figure.
    fn med(&self, name: &str, l: usize) -> Option<f64> {
        median(self.0.iter().filter_map(|m| m.get(&(name.to_string(), l)).copied()).collect())
    }

    /// Median over the rounds of the ratio of two figures of the same round.
    fn med_ratio(&self, a: &str, b: &str, l: usize) -> Option<f64> {
        let of = |m: &Round, k: &str| m.get(&(k.to_string(), l)).copied();
        median(self.0.iter().filter_map(|m| ratio(of(m, a), of(m, b))).collect())
    }

    /// `min-max` of a figure over L >= 128.
    fn span(&self, name: &str) -> String {
        let vals: Vec<f64> = SIZES.iter().filter(|&&l| l >= 128).filter_map(|&l| self.med(name, l)).collect();
        if vals.is_empty() {
            return "not measured".into();
        }
        let (lo, hi) = vals.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), &v| (lo.min(v), hi.max(v)));
        format!("{lo:.2}-{hi:.2}")
    }

    fn floor_verdict(&self, name: &str) -> String {
        let ok: Vec<String> = SIZES
            .iter()
            .filter(|&&l| l >= 128 && self.med(name, l).unwrap_or(99.0) <= 1.0)
            .map(usize::to_string)
            .collect();
        if ok.is_empty() {
            "above 1 at every L".into()
        } else {
            format!("at most 1 at L = {}", ok.join(", "))
        }
    }
}

fn num(v: &Value, key: &str) -> f64 {
    v[key].as_f64().unwrap_or(f64::NAN)
}

/// Runs the benchmarks (`rounds` rounds; one reading the last criterion run with `reuse`) and
/// writes the page.
pub fn bench_report(reuse: bool, rounds: usize) -> Result<()> {
    let rounds = if reuse { 1 } else { rounds };
    let load_before = load();
    let measured = Rounds((0..rounds).map(|_| measure_round(reuse)).collect::<Result<_>>()?);
    if !reuse {
        let _ = std::fs::remove_dir_all(criterion().join("one_site"));
        let _ = std::fs::remove_dir_all(criterion().join("one_site_batch"));
        run(&["cargo", "bench", "-p", "yieldsweep-core", "--bench", "one_site"])?;
    }
    let example = ["cargo", "run", "--release", "-q", "-p", "yieldsweep-core", "--example", "bench_memory", "--"];
    let mut memory = json_lines(&output(&example)?);
    memory.extend(json_lines(&output(&[&example[..], &["--f32"]].concat())?));
    let throughput = throughput::measure(throughput::POINTS, throughput::REPEATS)?;
    let load_after = load();

    let m = &measured;
    let model = workspace::cpu_model().unwrap_or_else(|| "unknown".into());
    let cores = workspace::cores();
    let rustc = output(&["rustc", "--version"])?.trim().to_string();
    let commit = output(&["git", "rev-parse", "--short", "HEAD"])?.trim().to_string();
    // The page itself is rewritten by every run; only other changes make the build unofficial.
    let dirty = output(&["git", "status", "--porcelain", "--untracked-files=no"])?.lines().any(|l| !l.ends_with(OUT));

    let mut rows = Vec::new();
    let mut precision_rows = Vec::new();
    for l in SIZES {
        let (step, step2, floor) =
            (m.med("lattice_step", l), m.med("lattice_step_2_threads", l), m.med("fft_floor", l));
        let r = |b: &str| fmt(m.med_ratio("lattice_step", b, l), 2);
        rows.push(format!(
            "| {l} | {} | {} | {} | {} | {} | {} | {} | {} | {} | **{}** |",
            fmt(step, 1),
            fmt(step2, 1),
            r("lattice_step_2_threads"),
            fmt(floor, 1),
            r("fft_floor"),
            fmt(m.med("paired_step_f64", l), 1),
            fmt(m.med("fftw_f64", l), 1),
            fmt(m.med("per_round_trip_f64", l), 2),
            fmt(m.med("fftw_conventional_f64", l), 1),
            fmt(m.med("per_conventional_f64", l), 2),
        ));
        precision_rows.push(format!(
            "| {l} | {} | {} | {} | {} | {} | {} | {} |",
            fmt(step, 1),
            fmt(m.med("lattice_step_f32", l), 1),
            r("lattice_step_f32"),
            fmt(m.med("paired_step_f32", l), 1),
            fmt(m.med("fftw_f32", l), 1),
            fmt(m.med("per_conventional_f32", l), 2),
            fmt(m.med_ratio("paired_step_f32", "fftw_conventional_f64", l), 2),
        ));
    }
    let verdict = format!(
        "At L = 128-1024 the f64 step costs {} times the conventional step's FFTW transforms ({}) and {} times the \
         one FFTW round trip it would need itself; the f32 step costs {} times the conventional step's f32 FFTW \
         transforms",
        m.span("per_conventional_f64"),
        m.floor_verdict("per_conventional_f64"),
        m.span("per_round_trip_f64"),
        m.span("per_conventional_f32"),
    );
    // The force loop against the conventional floor: how much of it the local physics alone takes,
    // and what that leaves for the rest of the step (stencils, row FFTs, solve along x, increment).
    let budget_rows: Vec<String> = SIZES
        .iter()
        .map(|&l| {
            let (step, force, conventional) =
                (m.med("lattice_step", l), m.med("force_loop", l), m.med("fftw_conventional_f64", l));
            let rest = step.zip(force).map(|(s, f)| s - f);
            format!(
                "| {l} | {} | {} | {} | {} | {} | {} |",
                fmt(step, 1),
                fmt(force, 1),
                fmt(ratio(force, conventional), 2),
                fmt(rest, 1),
                fmt(conventional.zip(force).map(|(c, f)| c - f), 1),
                fmt(ratio(rest, conventional), 2),
            )
        })
        .collect();
    let (force, force32) = (m.med("force_loop", 256), m.med("force_loop_f32", 256));
    let (step256, floor256) = (m.med("lattice_step", 256), m.med("fft_floor", 256));
    let mut breakdown = match (force, step256, floor256) {
        (Some(force), Some(step), Some(floor)) => format!(
            "of a {step:.1} ns/site step at L = 256, the force loop (`force_loop/256`) takes {force:.1} ns/site ({:.0} %) \
             and the bare transforms {floor:.1} ns/site ({:.0} %, though the step does only their row half); the rest \
             is the constraint and correction stencils, the solve along x and the increment{}",
            100.0 * force / step,
            100.0 * floor / step,
            force32.map_or_else(String::new, |f| format!(". In f32 the force loop takes {f:.1} ns/site (`force_loop_f32/256`)")),
        ),
        _ => "not measured".into(),
    };
    if let (Some(alpha0), Some(step)) = (m.med("lattice_step_alpha0", 256), step256) {
        breakdown += &format!(
            ". At alpha = 0, where the force loop drops the coupling (no exponential, division or energy), the step \
             takes {alpha0:.1} ns/site (`lattice_step_alpha0/256`, {:.0} % less)",
            100.0 * (1.0 - alpha0 / step)
        );
    }
    // Million steps per second.
    let one_site_rate = median_ns("one_site", "steps/1000").map(|t| 1000.0 / t * 1e3);
    let mut one_site_rows = vec![format!("| 1 (`OneSite::step`) | {} | 1.00 |", fmt(one_site_rate, 2))];
    for lanes in ONE_SITE_LANES {
        let rate = median_ns("one_site_batch", &lanes.to_string()).map(|t| 100.0 * lanes as f64 / t * 1e3);
        one_site_rows.push(format!("| {lanes} | {} | {} |", fmt(rate, 2), fmt(ratio(rate, one_site_rate), 2)));
    }

    let runs: Vec<&Value> = throughput.iter().filter(|t| t.get("workers").is_some()).collect();
    let field = |key: &str| throughput.iter().find_map(|t| t.get(key)).and_then(Value::as_f64);
    let (speedup, offline) = (field("speedup_2_vs_1"), field("offline_seconds_per_point"));
    let one = runs.iter().find(|t| t["workers"].as_u64() == Some(1));
    let overhead = match (offline, one) {
        (Some(offline), Some(one)) => {
            let per_point = num(one, "seconds") / num(one, "points");
            format!(
                "one worker takes {per_point:.2} s per point against {offline:.2} s for the same point run offline \
                 (`yieldsweep-worker run`, median of 3): the difference, {:.2} s, is the service's serial cost per point \
                 (lease, result upload, SQLite commits, process start of the offline run aside), which a second worker \
                 overlaps with its own compute; that is how the ratio can exceed 2",
                per_point - offline
            )
        }
        _ => "not measured".into(),
    };
    let throughput_rows: Vec<String> = runs
        .iter()
        .map(|t| {
            let all = t["all_seconds"].as_array().map_or_else(
                || format!("{:.1}", num(t, "seconds")),
                |all| {
                    all.iter().map(|x| format!("{:.1}", x.as_f64().unwrap_or(f64::NAN))).collect::<Vec<_>>().join(", ")
                },
            );
            format!(
                "| {} | {} | {:.1} | {all} | {:.3} |",
                t["workers"],
                t["points"],
                num(t, "seconds"),
                num(t, "points_per_second")
            )
        })
        .collect();
    let mib = |v: f64| v / f64::from(1u32 << 20);
    let mem_rows: Vec<String> = memory
        .iter()
        .map(|m| {
            format!(
                "| {} | {} | {:.1} | {:.1} | {:.1} | {:.1} |",
                m["l"],
                m["precision"].as_str().unwrap_or("f64"),
                mib(num(m, "buffer_bytes")),
                num(m, "bytes_per_site"),
                mib(num(m, "peak_rss_bytes")),
                num(m, "seconds_per_step") * 1e3
            )
        })
        .collect();

    let page = format!(
        r#"# Performance of the lattice step

Generated by `scripts/bench-report` (do not edit by hand). Regenerate with:

    scripts/bench-report            # 6-20 minutes on 2 cores; FFTW part needs apt-get install -y libfftw3-dev

Machine: **{model}**, {cores} cores. Load average (1, 5, 15 min) {load_before} before the run,
{load_after} after: the machine is shared, so treat differences under ~20 % as noise.
Commit `{commit}`{dirty}{reused}, {rustc}, default target
(x86-64 baseline, SSE2; the hot loops pick AVX-512 or AVX2, both with FMA, at run time; rustfft AVX). All figures are medians over
{rounds} round{plural}: a round runs the step bench (criterion's median of the per-iteration time over 10 samples) and then
the paired FFTW bench (15 pairs of a step sample and an FFTW sample, each at least 40 ms, taken alternately in one
process; its figures are medians over the pairs, its ratios the median of the 15 pairs' ratios). A figure is the
median over the rounds; a ratio to FFTW is the median over the rounds of the paired ratios, and any other ratio the
median of the ratios taken within each round, so that both sides of a ratio saw the same state of the shared machine.

## Step cost

One Euler step at alpha 0.3, B 4, gd 0.1, dt 0.01, after warming the sample past its first
basin jumps (`cargo bench -p yieldsweep-core --bench step`), in double precision. ns per site per
step. A spectral solve of the step would need one real 2D transform each way; the step does
only the row half of it (see "What a step does"). The floors are bare transforms:

- *realfft floor*: one real 2D round trip with realfft rows and rustfft columns, on buffers
  already in place, no transposes (`fft_floor/L` in the same bench);
- *FFTW round trip*: the same round trip in FFTW's `r2c_2d` / `c2r_2d`, `FFTW_MEASURE`, one
  thread, measured in pairs with the step (`fftw_pairs`; the *paired step* column is the step as
  that bench measured it);
- *FFTW, conventional step*: three such round trips, what a code that projects the three force
  fields mode by mode (`F - conj(a) (a . F) / |a|^2` on each spectrum, as MODEL.md writes it)
  needs for its transforms alone: the floor a C or Fortran implementation of that formula has.

| L | step, 1 thread | step, 2 threads | speed-up | realfft floor | step / realfft | paired step | FFTW round trip | paired step / round trip | FFTW, conventional step | paired step / conventional |
|---|---|---|---|---|---|---|---|---|---|---|
{rows}

{verdict}.

Where the time goes: {breakdown}.

The local forces alone against the conventional floor (the force loop `force_loop/L` a row at a
time, as the step calls it, and the floor from `fftw_pairs`, medians of the same rounds but not
paired): for the step to cost no more than the floor, the rest of it (the stencils, the row
FFTs, the solve along x and the increment) would have to fit in the floor minus the forces.

| L | f64 step | force loop | force loop / conventional | rest of the step | conventional minus forces | rest / conventional |
|---|---|---|---|---|---|---|
{budget_rows}

Threads: `Lattice::with_parallelism(params, seed, Parallelism::Threads(n))`; results are
bit-identical for every thread count (test `thread_count_does_not_change_bits`). On a loaded
2-core machine the 2-thread column only shows what is left of the second core. Across points, a
sweep runs one point per worker process (the throughput section below).

## f32 against f64

`"precision": "f32"` (and the `draft` preset) computes forces, rates and transforms in single
precision on a double-precision state (`Lattice<f32>`); its error is in `docs/ACCURACY.md` §8.
Same bench, `lattice_step_f32/L`; the paired bench times the f32 step against FFTW's
single-precision round trip.

| L | f64 step | f32 step | f64 / f32 | paired f32 step | FFTW f32 round trip | paired f32 step / f32 conventional | paired f32 step / f64 conventional |
|---|---|---|---|---|---|---|---|
{precision_rows}

## What a step does

Compatibility is one scalar condition per mode, `a . E = 0`, so the projection needs the
transform of one scalar field, not of three (`core/src/projection.rs`):

1. Local forces, a row at a time (`core/src/forces.rs`): branch-free polynomials for the basin
   sines and `tanh`, so the loop compiles to packed instructions.
2. Constraint field, a row at a time: `g = (Lx + Ly) f1 - (Lx - Ly) f2 + 2 Bx By f3` with the
   lattice's second and first differences, whose DFT is `a . F` exactly (the periodic form of `a`).
3. The multiplier field `h`, whose spectrum is that of `g` times the real kernel `1 / (2 Q2^2)`,
   with transforms along y only (`core/src/projection/along_x.rs`): a real FFT per row; then,
   for each row frequency `ky != 0`, the kernel along x is the inverse of `(c - S - S^-1)^2`
   (`c = 2 + qy^2`, `S` the periodic shift), which factors into four first-order periodic
   recursions (`w_i = x_i + mu w_(i-1)` up the column and down it, `mu + 1/mu = c`), run in
   place on the row spectrum 16 frequencies at a time, in f64; `ky = 0` alone takes a 1D
   transform along x. Then the real inverse FFTs of the rows. No column FFTs, no transposes:
   the filters do a few multiplications per value where the column FFTs did `5 log2 L`.
4. Projected rates and increment, a row at a time: the row's rates `f - <f> - conj(a) h` (the
   adjoint stencils of step 2) go into a one-row buffer and straight into `e += dt (rate + mean)`,
   with the row's sums and two flags (a strain left its basin; one moved by more than its
   half-width), branch-free; the sites that left are listed while the row is in cache. Then,
   serially and in site order, the basins of the listed sites are relocated (the only random
   draws). The whole rate field is never stored (Heun keeps its first-stage rates).

The row loops of steps 1, 2 and 4 and the recursions of step 3 also exist as copies compiled for AVX2 and for
AVX-512 (F, DQ, VL), each with FMA, the widest the CPU has chosen at run time (`core/src/simd.rs`): the same IEEE
operations in the same order, the fused multiply-adds written out (the polynomials' Horner steps and the
recursions; libm's correctly rounded `fma` in the baseline copy), so the results are bit-identical on every
machine while the binary still runs on the x86-64 baseline. Bands and rows are independent, so
with `Parallelism::Threads(n)` rayon spreads each phase over `n` threads without changing any
value. A point runs its whole scene on the lattice's own threads (`Lattice::with_own_threads`),
as this bench does: a step called from another thread wakes a pool thread and waits for it, which
at L = 64 costs as much as 40 % of the step.

## One-site model

Million model-steps per second, one model alone and many vectorised across points
(`cargo bench -p yieldsweep-core --bench one_site`: `one_site/steps/1000` and
`one_site_batch/LANES`; stochastic potential, Euler, strain control, alpha 0.3, warmed past the
first basin jumps). A batch steps its lanes in lockstep in structure-of-arrays layout, with the
same per-lane arithmetic as the single model, so a point's result does not depend on the batch it
ran in; `yieldsweep-worker work` runs up to `--batch` one-site points (16 by default) as one batch.

| models in lockstep | million steps / s | ratio to one model |
|---|---|---|
{one_site_rows}

## Memory

`Lattice::buffer_bytes()` counts every buffer the lattice owns: state `e1, e2, e3` (24 B/site),
basins `e0, D, 1/D` for components 2 and 3 (48), activity (4, u32), forces (3 values), the
multiplier field (1 value), the row spectrum (`(L/2 + 1) x L` complex values, about 1 value per
site), FFT scratch, per band a block of the solve along x (`16 x L` complex f64), a row of rates
and of the constraint, per-row scans and the lists of sites that left their basins (O(L) and
O(jumps)); a value is 8 bytes in f64 and 4 in f32. Heun lattices add a stage (24) and a second rate (3 values). FFT plans' twiddles are
O(L) and thread stacks are not counted. Peak RSS is the process's `VmHWM` after building the
lattice and taking 5 steps, one process per precision; it is below the count because untouched
zero pages (basin centres and activity before any jump) are never mapped.
(`cargo run --release -p yieldsweep-core --example bench_memory [-- --f32]`)

| L | precision | buffers (MiB) | bytes / site | peak RSS (MiB) | ms / step (5 steps, unwarmed) |
|---|---|---|---|---|---|
{mem_rows}

## Sweep throughput: 2 workers against 1

The same sweep through the real service (`scripts/bench-throughput`): yieldsweep-server on a
fresh data directory with 1, then 2, local worker processes (alternating, three rounds; medians),
timed from submission until every point is done (so leasing, heartbeats, result upload and
SQLite writes are included). The sweep:
{sweep_points} lattice `flow_curve` points, L = 64, alpha 0.2, gd 0.1, transient 1, window 8 (a few seconds
each), one per seed.

| workers | points | median seconds | every run (s) | points / s |
|---|---|---|---|---|
{throughput_rows}

Speed-up with 2 workers: **{speedup}x** on {cores} cores (target: at least 1.8x; read it
with the load averages above, since the machine is shared). Per point, {overhead}.
"#,
        dirty = if dirty { " (with uncommitted changes)" } else { "" },
        reused = if reuse { " (criterion results reused from an earlier run)" } else { "" },
        plural = if rounds != 1 { "s" } else { "" },
        rows = rows.join("\n"),
        budget_rows = budget_rows.join("\n"),
        precision_rows = precision_rows.join("\n"),
        one_site_rows = one_site_rows.join("\n"),
        mem_rows = mem_rows.join("\n"),
        sweep_points = runs.first().map_or_else(|| "?".into(), |t| t["points"].to_string()),
        throughput_rows = throughput_rows.join("\n"),
        speedup = fmt(speedup, 2),
    );
    let out = workspace::root().join(OUT);
    std::fs::write(&out, page).with_context(|| format!("writing {}", out.display()))?;
    eprintln!("wrote {OUT}");
    Ok(())
}
