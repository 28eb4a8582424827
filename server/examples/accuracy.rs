//! The speed/accuracy study behind `docs/ACCURACY.md` (run by `scripts/accuracy-report`).
//!
//! Two reference points (issue #6): a flow-curve point (alpha = 0.2, gd = 0.1, L = 64) and a
//! slip-angle point (alpha = 0.3, L = 64). For each knob a physicist can turn (dt, integrator,
//! precision, averaging window, L, preset) it runs the point, measures the error of <sigma>, <e1> and the
//! slip deviation against a converged reference, and the cost (site-steps and seconds). The
//! dynamics is chaotic, so two runs that differ in dt agree in statistics, not trajectories: the
//! integration error proper is measured on the deterministic start of a run (strain 0 to 0.15,
//! before the trajectories separate) against Heun at dt = 0.000625, and the error of the steady
//! means is quoted with its statistical error over several seeds.
//!
//! Usage: `cargo run --release -p yieldsweep-server --example accuracy -- OUT_DIR`
//! (writes `OUT_DIR/ACCURACY.md` and `OUT_DIR/accuracy.svg`).

use std::fmt::Write as _;
use std::sync::Mutex;
use std::time::Instant;

use yieldsweep_core::integrator::Integrator;
use yieldsweep_core::observe::Silent;
use yieldsweep_core::outcome::Outcome;
use yieldsweep_core::run::run_point;
use yieldsweep_core::spec::{ModelKind, PointSpec, Precision, Preset, SceneKind};
use yieldsweep_server::plot::{render, Axis, Layer, Panel, PALETTE};

const SEEDS: [u64; 4] = [1, 2, 3, 4];
const DTS: [f64; 4] = [0.02, 0.01, 0.005, 0.0025];
const REFERENCE_DT: f64 = 0.000625;

fn flow_point() -> PointSpec {
    PointSpec {
        scene: Some(SceneKind::FlowCurve),
        alpha: Some(0.2),
        gd: Some(0.1),
        l: Some(64),
        series_points: Some(0),
        ..Default::default()
    }
}

fn slip_point() -> PointSpec {
    PointSpec {
        scene: Some(SceneKind::SlipOrientation),
        alpha: Some(0.3),
        l: Some(64),
        series_points: Some(0),
        ..Default::default()
    }
}

/// One run's result and cost.
struct Done {
    outcome: Outcome,
    seconds: f64,
    site_steps: f64,
}

/// Runs every spec on two threads (the machine's cores); results in input order.
fn run_all(specs: &[PointSpec]) -> Vec<Done> {
    let next = Mutex::new(0usize);
    let out: Mutex<Vec<Option<Done>>> = Mutex::new((0..specs.len()).map(|_| None).collect());
    let threads = std::thread::available_parallelism().map_or(1, |n| n.get()).min(specs.len().max(1));
    std::thread::scope(|scope| {
        for _ in 0..threads {
            scope.spawn(|| loop {
                let i = {
                    let mut n = next.lock().expect("lock");
                    *n += 1;
                    *n - 1
                };
                let Some(spec) = specs.get(i) else { break };
                let site_steps = spec.validate().expect("study points are valid").site_steps();
                let start = Instant::now();
                let outcome = run_point(spec, &mut Silent).expect("study point runs");
                let done = Done { outcome, seconds: start.elapsed().as_secs_f64(), site_steps };
                out.lock().expect("lock")[i] = Some(done);
                eprint!(".");
            });
        }
    });
    eprintln!();
    out.into_inner().expect("lock").into_iter().map(|d| d.expect("every run finished")).collect()
}

/// Mean over seeds of a scalar, with the error of that mean from the runs' own standard errors.
#[derive(Debug, Clone, Copy)]
struct Estimate {
    value: f64,
    error: f64,
}

fn estimate(runs: &[&Done], name: &str) -> Estimate {
    let n = runs.len() as f64;
    let (mut sum, mut var) = (0.0, 0.0);
    for r in runs {
        let s = r.outcome.scalar(name).unwrap_or_else(|| panic!("no scalar {name}"));
        sum += s.value;
        var += s.error.unwrap_or(0.0).powi(2);
    }
    Estimate { value: sum / n, error: var.sqrt() / n }
}

/// A setting of the knobs and its runs over the seeds.
struct Setting {
    label: String,
    spec: PointSpec,
}

struct Measured<'a> {
    label: &'a str,
    runs: Vec<&'a Done>,
}

impl Measured<'_> {
    fn est(&self, name: &str) -> Estimate {
        estimate(&self.runs, name)
    }
    /// Cost per seed: site-steps and median seconds.
    fn cost(&self) -> (f64, f64) {
        let mut secs: Vec<f64> = self.runs.iter().map(|r| r.seconds).collect();
        secs.sort_by(f64::total_cmp);
        (self.runs[0].site_steps, secs[secs.len() / 2])
    }
}

fn with_seeds(settings: &[Setting]) -> Vec<PointSpec> {
    settings
        .iter()
        .flat_map(|s| SEEDS.iter().map(move |&seed| PointSpec { seed: Some(seed), ..s.spec.clone() }))
        .collect()
}

fn group<'a>(settings: &'a [Setting], done: &'a [Done]) -> Vec<Measured<'a>> {
    settings
        .iter()
        .enumerate()
        .map(|(i, s)| Measured { label: &s.label, runs: done[i * SEEDS.len()..(i + 1) * SEEDS.len()].iter().collect() })
        .collect()
}

fn integrator_name(i: Integrator) -> &'static str {
    match i {
        Integrator::Euler => "Euler",
        Integrator::Heun => "Heun",
    }
}

/// `(integrator, dt, error, site-steps)` of a run of the deterministic start.
type TrajectoryError = (Integrator, f64, f64, f64);
/// `(integrator, f32 against f64, f32 against the reference)`.
type RoundingError = (Integrator, f64, f64);

/// Largest stress difference between two runs' series, relative to `scale`.
fn series_gap(a: &Outcome, b: &Outcome, scale: f64) -> f64 {
    a.series.iter().zip(&b.series).map(|(x, y)| (x.stress - y.stress).abs()).fold(0.0, f64::max) / scale
}

/// The deterministic start of the flow point (strain 0 to 0.15, 15 rows): the largest stress
/// difference from the reference trajectory, relative to the reference's final stress; and, per
/// integrator at dt = 0.01, that of f32 rates from f64 rates (round-off alone).
fn trajectory_errors() -> (Vec<TrajectoryError>, Vec<RoundingError>) {
    let start = |dt: f64, integrator: Integrator, precision: Precision| PointSpec {
        scene: Some(SceneKind::SteadyState),
        model: Some(ModelKind::Lattice),
        transient_strain: Some(0.0),
        window_strain: Some(0.15),
        series_points: Some(15),
        dt: Some(dt),
        integrator: Some(integrator),
        precision: Some(precision),
        ..flow_point()
    };
    let integrators = [Integrator::Euler, Integrator::Heun];
    let mut specs = vec![start(REFERENCE_DT, Integrator::Heun, Precision::F64)];
    for integrator in integrators {
        specs.extend(DTS.iter().map(|&dt| start(dt, integrator, Precision::F64)));
    }
    specs.extend(integrators.map(|i| start(0.01, i, Precision::F32)));
    let done = run_all(&specs);
    let reference = &done[0].outcome;
    let scale = reference.series.last().expect("rows").stress.abs();
    let mut out = Vec::new();
    for (k, d) in done[1..=2 * DTS.len()].iter().enumerate() {
        let integrator = integrators[k / DTS.len()];
        let dt = DTS[k % DTS.len()];
        out.push((integrator, dt, series_gap(&d.outcome, reference, scale), d.site_steps));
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

fn fmt_est(e: Estimate, digits: usize) -> String {
    format!("{:.*} ± {:.*}", digits, e.value, digits, e.error)
}

/// `|a - b|` in units of their combined error: how many errors apart.
fn sigmas(a: Estimate, b: Estimate) -> f64 {
    (a.value - b.value).abs() / (a.error.powi(2) + b.error.powi(2)).sqrt().max(1e-300)
}

/// A row `| first | est | Δ | Δ relative | apart | site-steps | s |` (`first` may hold several
/// cells): an estimate against its reference, and the cost of the runs behind it.
fn against_reference_row(md: &mut String, first: &str, est: Estimate, reference: Estimate, cost: (f64, f64)) {
    let (steps, secs) = cost;
    let _ = writeln!(
        md,
        "| {first} | {} | {:+.4} | {:+.2e} | {:.1} | {steps:.3e} | {secs:.2} |",
        fmt_est(est, 4),
        est.value - reference.value,
        (est.value - reference.value) / reference.value,
        sigmas(est, reference)
    );
}

/// One table row per setting: <σ> and <e1>, their relative differences from `reference` and how
/// many combined errors apart they are, and the cost.
fn mean_rows(md: &mut String, groups: &[Measured], reference: &Measured) {
    let (s_ref, e_ref) = (reference.est("sigma"), reference.est("e1"));
    for g in groups {
        let (s, e) = (g.est("sigma"), g.est("e1"));
        let (steps, secs) = g.cost();
        let _ = writeln!(
            md,
            "| {} | {} | {:+.2e} | {:.1} | {} | {:+.2e} | {:.1} | {steps:.3e} | {secs:.2} |",
            g.label,
            fmt_est(s, 4),
            (s.value - s_ref.value) / s_ref.value,
            sigmas(s, s_ref),
            fmt_est(e, 5),
            (e.value - e_ref.value) / e_ref.value,
            sigmas(e, e_ref),
        );
    }
}

fn main() {
    let out_dir = std::env::args().nth(1).unwrap_or_else(|| "docs".into());
    let machine = std::fs::read_to_string("/proc/cpuinfo")
        .ok()
        .and_then(|c| {
            c.lines()
                .find(|l| l.starts_with("model name"))
                .map(|l| l.split(':').nth(1).unwrap_or("").trim().to_string())
        })
        .unwrap_or_else(|| "unknown CPU".into());
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    let started = Instant::now();
    let mut md = String::new();
    let mut panels = Vec::new();

    // 1. Integration error on the deterministic start.
    eprintln!("trajectory error against dt");
    let (traj, rounding) = trajectory_errors();
    let mut layers = Vec::new();
    for (c, integrator) in [Integrator::Euler, Integrator::Heun].into_iter().enumerate() {
        let pts: Vec<(f64, f64, Option<f64>)> =
            traj.iter().filter(|t| t.0 == integrator).map(|t| (t.1, t.2.max(1e-16), None)).collect();
        layers.push(Layer::Points { label: integrator_name(integrator).into(), color: PALETTE[c].into(), points: pts });
    }
    panels.push(Panel {
        title: "Integration error (strain 0-0.15)".into(),
        x: Axis::log("dt"),
        y: Axis::log("max |Δσ(t)| / σ"),
        layers,
    });

    // 2. Steady means against dt and integrator (the flow point), reference Heun at the smallest dt.
    eprintln!("steady means against dt and integrator");
    let mut dt_settings = Vec::new();
    for integrator in [Integrator::Euler, Integrator::Heun] {
        for &dt in &DTS {
            dt_settings.push(Setting {
                label: format!("{} dt={dt}", integrator_name(integrator)),
                spec: PointSpec {
                    dt: Some(dt),
                    integrator: Some(integrator),
                    transient_strain: Some(1.0),
                    window_strain: Some(4.0),
                    ..flow_point()
                },
            });
        }
    }
    let dt_done = run_all(&with_seeds(&dt_settings));
    let dt_groups = group(&dt_settings, &dt_done);
    let dt_ref = dt_groups.last().expect("settings");

    // 3. Transient: the lattice hardens from its uniform start; reference: a long transient and
    // window at Heun dt = 0.005 (the converged reference of the presets too).
    eprintln!("transient");
    let transients = [0.5, 1.0, 2.0, 4.0, 8.0];
    let mut tr_settings = vec![Setting {
        label: "reference: Heun dt=0.005, transient 8, window 8".into(),
        spec: PointSpec {
            dt: Some(0.005),
            integrator: Some(Integrator::Heun),
            transient_strain: Some(8.0),
            window_strain: Some(8.0),
            ..flow_point()
        },
    }];
    tr_settings.extend(transients.iter().map(|&t| Setting {
        label: format!("transient {t}"),
        spec: PointSpec { dt: Some(0.01), transient_strain: Some(t), window_strain: Some(4.0), ..flow_point() },
    }));
    let tr_done = run_all(&with_seeds(&tr_settings));
    let tr_groups = group(&tr_settings, &tr_done);
    let converged = &tr_groups[0];

    // 4. Averaging window: statistical error against cost (after a transient of 4).
    eprintln!("averaging window");
    let windows = [0.5, 1.0, 2.0, 4.0, 8.0];
    let win_settings: Vec<Setting> = windows
        .iter()
        .map(|&w| Setting {
            label: format!("window {w}"),
            spec: PointSpec { dt: Some(0.01), transient_strain: Some(4.0), window_strain: Some(w), ..flow_point() },
        })
        .collect();
    let win_done = run_all(&with_seeds(&win_settings));
    let win_groups = group(&win_settings, &win_done);

    // 5. System size: finite-size shift against L = 128.
    eprintln!("system size");
    let sizes = [16i64, 32, 64, 128];
    let l_settings: Vec<Setting> = sizes
        .iter()
        .map(|&l| Setting {
            label: format!("L={l}"),
            spec: PointSpec {
                l: Some(l),
                dt: Some(0.01),
                transient_strain: Some(4.0),
                window_strain: Some(4.0),
                ..flow_point()
            },
        })
        .collect();
    let l_done = run_all(&with_seeds(&l_settings));
    let l_groups = group(&l_settings, &l_done);
    let l_ref = l_groups.last().expect("sizes");

    // 6. Slip point: delta against dt, windows and L; reference L = 64, dt = 0.005 Heun, 40 windows.
    eprintln!("slip point");
    let mut slip_settings = vec![Setting {
        label: "reference: Heun dt=0.005, 40 windows".into(),
        spec: PointSpec { dt: Some(0.005), integrator: Some(Integrator::Heun), windows: Some(40), ..slip_point() },
    }];
    for &dt in &DTS[..3] {
        slip_settings.push(Setting {
            label: format!("Euler dt={dt}"),
            spec: PointSpec { dt: Some(dt), integrator: Some(Integrator::Euler), ..slip_point() },
        });
    }
    for w in [5u32, 20] {
        slip_settings
            .push(Setting { label: format!("{w} windows"), spec: PointSpec { windows: Some(w), ..slip_point() } });
    }
    slip_settings.push(Setting { label: "L=32".into(), spec: PointSpec { l: Some(32), ..slip_point() } });
    let slip_done = run_all(&with_seeds(&slip_settings));
    let slip_groups = group(&slip_settings, &slip_done);
    let slip_ref = &slip_groups[0];

    // 8. Precision: f32 rates against f64 on both points, at the standard settings.
    eprintln!("precision");
    let precision_settings: Vec<Setting> = [Precision::F64, Precision::F32]
        .into_iter()
        .flat_map(|precision| {
            let name = if precision == Precision::F64 { "f64" } else { "f32" };
            [
                Setting {
                    label: format!("flow, Euler dt=0.01, {name}"),
                    spec: PointSpec { precision: Some(precision), ..flow_point() },
                },
                Setting {
                    label: format!("slip, Euler dt=0.01, {name}"),
                    spec: PointSpec { precision: Some(precision), ..slip_point() },
                },
            ]
        })
        .collect();
    let precision_done = run_all(&with_seeds(&precision_settings));
    let precision_groups = group(&precision_settings, &precision_done);

    // 7. The presets, on both reference points.
    eprintln!("presets");
    let presets = [Preset::Draft, Preset::Standard, Preset::Fine];
    let mut preset_settings = Vec::new();
    for preset in presets {
        preset_settings
            .push(Setting { label: preset.name().into(), spec: PointSpec { preset: Some(preset), ..flow_point() } });
    }
    for preset in presets {
        preset_settings
            .push(Setting { label: preset.name().into(), spec: PointSpec { preset: Some(preset), ..slip_point() } });
    }
    let preset_done = run_all(&with_seeds(&preset_settings));
    let preset_groups = group(&preset_settings, &preset_done);

    // The page.
    let _ = writeln!(
        md,
        "# Speed against accuracy\n\nGenerated by `scripts/accuracy-report` ({:.0} s on {cores} cores, {machine}; median seconds \
         per run while the machine was shared, so read the site-steps column for cost). Each setting runs {} seeds; \
         estimates are the mean over seeds with the error of that mean (from each run's blocking error). Errors are \
         measured against a converged reference named in each table; \"apart\" is the difference in units of the \
         combined error, so values below 2 mean the knob's effect is below the statistical resolution of this study. \
         Reference points: flow point `{{\"scene\":\"flow_curve\",\"alpha\":0.2,\"gd\":0.1,\"L\":64}}`, slip point \
         `{{\"scene\":\"slip_orientation\",\"alpha\":0.3,\"L\":64}}`.\n\n![accuracy](accuracy.svg)\n",
        0.0,
        SEEDS.len()
    );

    let _ = writeln!(
        md,
        "## 1. Integration error of the trajectory\n\nThe deterministic start of the flow point (strain 0 to 0.15, \
         before chaos separates trajectories): largest stress difference from Heun at dt = {REFERENCE_DT}, relative \
         to the stress at strain 0.15. Euler converges at first order, Heun at second.\n\n| integrator | dt | max over t of abs(Δσ) / σ | \
         observed order | site-steps |\n|---|---|---|---|---|"
    );
    for (i, t) in traj.iter().enumerate() {
        let order = if i % DTS.len() > 0 {
            let prev = traj[i - 1];
            format!("{:.2}", (prev.2 / t.2).ln() / (prev.1 / t.1).ln())
        } else {
            "".into()
        };
        let _ = writeln!(md, "| {} | {} | {:.2e} | {order} | {:.3e} |", integrator_name(t.0), t.1, t.2, t.3);
    }

    let _ = writeln!(
        md,
        "\n## 2. Steady means against dt and integrator (flow point, window 4)\n\nReference: {}.\n\n| setting | <σ> | \
         Δσ / σ | apart | <e1> | Δe1 / e1 | apart | site-steps | s |\n|---|---|---|---|---|---|---|---|---|",
        dt_ref.label
    );
    mean_rows(&mut md, &dt_groups, dt_ref);

    let _ = writeln!(
        md,
        "\n## 3. Transient (flow point, Euler dt = 0.01, window 4)\n\nThe lattice starts uniform (e = e0 = 0), a state \
         weaker than the flowing one, and hardens over a strain of about 5: the transient is the largest systematic \
         error of a short run. Reference: {}.\n\n| setting | <σ> | Δσ / σ | apart | <e1> | Δe1 / e1 | apart | \
         site-steps | s |\n|---|---|---|---|---|---|---|---|---|",
        converged.label
    );
    let (s_conv, e_conv) = (converged.est("sigma"), converged.est("e1"));
    mean_rows(&mut md, &tr_groups, converged);
    let tr_pts: Vec<(f64, f64, Option<f64>)> = tr_groups[1..]
        .iter()
        .zip(transients)
        .map(|(g, t)| (t, g.est("sigma").value, Some(g.est("sigma").error)))
        .collect();
    panels.push(Panel {
        title: "Flow stress against transient".into(),
        x: Axis::log("transient strain"),
        y: Axis::linear("<σ> (window 4)"),
        layers: vec![
            Layer::Points { label: "Euler dt=0.01".into(), color: PALETTE[3].into(), points: tr_pts },
            Layer::Line {
                label: "converged".into(),
                color: PALETTE[6].into(),
                dashed: true,
                points: vec![(transients[0], s_conv.value), (transients[transients.len() - 1], s_conv.value)],
            },
        ],
    });

    let _ = writeln!(
        md,
        "\n## 4. Averaging window (flow point, Euler dt = 0.01, transient 4)\n\nThe statistical error of one point falls \
         as the square root of the window; the cost grows linearly with it (plus the fixed transient).\n\n| window strain | <σ> | \
         error / σ | <e1> | error / e1 | site-steps | s |\n|---|---|---|---|---|---|---|"
    );
    let mut win_pts = Vec::new();
    for (g, w) in win_groups.iter().zip(windows) {
        let (s, e) = (g.est("sigma"), g.est("e1"));
        let (steps, secs) = g.cost();
        // Per-run relative error (not of the mean over seeds): what one point of a sweep carries.
        let per_run = s.error * (SEEDS.len() as f64).sqrt() / s.value;
        win_pts.push((steps, per_run, None));
        let _ = writeln!(
            md,
            "| {w} | {} | {:.2e} | {} | {:.2e} | {steps:.3e} | {secs:.2} |",
            fmt_est(s, 4),
            per_run,
            fmt_est(e, 5),
            e.error * (SEEDS.len() as f64).sqrt() / e.value,
        );
    }
    panels.push(Panel {
        title: "Statistical error of one point".into(),
        x: Axis::log("cost (site-steps)"),
        y: Axis::log("error of <σ> / <σ>"),
        layers: vec![Layer::Points { label: "window 0.5-8".into(), color: PALETTE[0].into(), points: win_pts }],
    });

    let _ = writeln!(
        md,
        "\n## 5. System size (flow point, Euler dt = 0.01, transient 4, window 4)\n\nReference: L = 128. The finite-size shift is physics, not \
         integration error: it is listed so that L can be chosen with its cost in view.\n\n| setting | <σ> | Δσ / σ | apart | \
         <e1> | Δe1 / e1 | apart | site-steps | s |\n|---|---|---|---|---|---|---|---|---|"
    );
    mean_rows(&mut md, &l_groups, l_ref);
    let l_pts: Vec<(f64, f64, Option<f64>)> =
        l_groups.iter().zip(sizes).map(|(g, l)| (l as f64, g.est("sigma").value, Some(g.est("sigma").error))).collect();
    panels.push(Panel {
        title: "Flow stress against L".into(),
        x: Axis::log("L"),
        y: Axis::linear("<σ>"),
        layers: vec![Layer::Points { label: "α=0.2, γ̇=0.1".into(), color: PALETTE[1].into(), points: l_pts }],
    });

    let _ = writeln!(
        md,
        "\n## 6. Slip deviation (slip point)\n\nδ = (θ+ − θ−)/2 − 45°, in degrees. Reference: {}.\n\n| setting | δ (deg) \
         | Δδ (deg) | apart | site-steps | s |\n|---|---|---|---|---|---|",
        slip_ref.label
    );
    let d_ref = slip_ref.est("delta");
    let mut slip_pts = Vec::new();
    for g in &slip_groups {
        let d = g.est("delta");
        let (steps, secs) = g.cost();
        slip_pts.push((steps, d.value, Some(d.error)));
        let _ = writeln!(
            md,
            "| {} | {} | {:+.2} | {:.1} | {steps:.3e} | {secs:.2} |",
            g.label,
            fmt_est(d, 2),
            d.value - d_ref.value,
            sigmas(d, d_ref)
        );
    }
    // Settings that differ only in dt should agree; their scatter against the quoted errors says
    // whether those errors are honest.
    let same: Vec<Estimate> = slip_groups[..4].iter().map(|g| g.est("delta")).collect();
    let w: f64 = same.iter().map(|e| 1.0 / e.error.powi(2)).sum();
    let mean = same.iter().map(|e| e.value / e.error.powi(2)).sum::<f64>() / w;
    let chi2 = same.iter().map(|e| ((e.value - mean) / e.error).powi(2)).sum::<f64>() / (same.len() - 1) as f64;
    let _ = writeln!(
        md,
        "\nThe reference and the three Euler settings differ only in dt (an effect far below 0.1° by §1-2), yet their \
         reduced χ² about their weighted mean is {chi2:.1}: the quoted error of δ (from the scatter of a run's windows, \
         blocked, combined over seeds) understates the real scatter by about √χ² = {:.1}: a run's windows share its \
         disorder and its slow evolution, so one run's δ stays off the ensemble mean by more than its windows say. \
         Sweeps should run several seeds (the sweep fits then use the seeds' scatter); read δ differences below \
         ~{:.1}° between single settings as noise.",
        chi2.sqrt(),
        3.0 * chi2.sqrt() * same[1].error
    );
    panels.push(Panel {
        title: "Slip deviation δ (α=0.3)".into(),
        x: Axis::log("cost (site-steps)"),
        y: Axis::linear("δ (degrees)"),
        layers: vec![Layer::Points { label: "settings of §5".into(), color: PALETTE[2].into(), points: slip_pts }],
    });

    let _ = writeln!(
        md,
        "\n## 7. Presets\n\nA sweep or point may name `\"preset\": \"draft\" | \"standard\" | \"fine\"` (default \
         `standard`); fields given explicitly win over the preset. Each result records its preset (a column of \
         `results.csv`) and the preset's expected systematic error as scalars `preset_error_sigma`, \
         `preset_error_e1`, `preset_error_delta` (in the observable's units), beside the statistical error of every \
         scalar.\n\n| preset | dt | integrator | lattice precision | transients | averaging windows | expected systematic error (σ, e1 relative; δ degrees) |\n|---|---|---|---|---|---|---|"
    );
    for preset in presets {
        let e = preset.expected_error();
        let _ = writeln!(
            md,
            "| {} | {} | {} | {} | x{} | x{} | {:.0e}, {:.0e}, {:.2} |",
            preset.name(),
            preset.dt(),
            integrator_name(preset.integrator()),
            if preset.precision() == Precision::F32 { "f32" } else { "f64" },
            preset.transient_factor(),
            preset.window_factor(),
            e.sigma_rel,
            e.e1_rel,
            e.delta_deg
        );
    }
    let _ = writeln!(
        md,
        "\nMeasured on the reference points (mean over {} seeds, against the converged references of §3 and §6):\n\n| point | preset \
         | <σ> or δ | Δ | Δ relative | apart | site-steps | s |\n|---|---|---|---|---|---|---|---|",
        SEEDS.len()
    );
    for (i, g) in preset_groups.iter().enumerate() {
        let (steps, secs) = g.cost();
        let rows: Vec<(&str, Estimate, Estimate)> = if i < presets.len() {
            vec![("flow <σ>", g.est("sigma"), s_conv), ("flow <e1>", g.est("e1"), e_conv)]
        } else {
            vec![("slip δ", g.est("delta"), d_ref)]
        };
        for (point, est, reference) in rows {
            against_reference_row(&mut md, &format!("{point} | {}", g.label), est, reference, (steps, secs));
        }
    }
    let _ = writeln!(
        md,
        "\n## 8. Precision\n\n`\"precision\": \"f32\"` computes the lattice's forces, rates and FFTs in single precision \
         on a double-precision state (strains and basins stay f64, so small increments of large strains are not \
         rounded away). On the deterministic start of §1 at dt = 0.01, the largest stress difference between f32 and \
         f64 rates, relative to the stress, is the round-off alone, \
         and small beside the time-step error of the same run (the last column):\n\n| integrator | f32 against f64, same dt | f32 against the reference of §1 |\n|---|---|---|"
    );
    for (integrator, gap, total) in &rounding {
        let _ = writeln!(md, "| {} | {gap:.2e} | {total:.2e} |", integrator_name(*integrator));
    }
    let _ = writeln!(
        md,
        "\nSteady means at the standard settings (Euler dt = 0.01, transients x4), against the converged references of \
         §3 (flow) and §6 (slip); the seconds column is the cost (same site-steps; the step's speed in each precision \
         is in `docs/PERFORMANCE.md`):\n\n| setting | <σ> or δ | Δ | Δ relative | apart | site-steps | s |\n|---|---|---|---|---|---|---|"
    );
    for g in &precision_groups {
        let (steps, secs) = g.cost();
        let rows: Vec<(&str, Estimate, Estimate)> = if g.label.starts_with("flow") {
            vec![("<σ>", g.est("sigma"), s_conv), ("<e1>", g.est("e1"), e_conv)]
        } else {
            vec![("δ", g.est("delta"), d_ref)]
        };
        for (observable, est, reference) in rows {
            against_reference_row(&mut md, &format!("{} {observable}", g.label), est, reference, (steps, secs));
        }
    }

    let elapsed = started.elapsed().as_secs_f64();
    let md = md.replacen("(0 s on", &format!("({elapsed:.0} s on"), 1);
    std::fs::create_dir_all(&out_dir).expect("output directory");
    std::fs::write(format!("{out_dir}/ACCURACY.md"), md).expect("write ACCURACY.md");
    std::fs::write(format!("{out_dir}/accuracy.svg"), render(&panels)).expect("write accuracy.svg");
    eprintln!("wrote {out_dir}/ACCURACY.md and {out_dir}/accuracy.svg in {elapsed:.0} s");
}
