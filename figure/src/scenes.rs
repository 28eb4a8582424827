//! The figure of a sweep, by scene: the paper's plot of the sweep's done points, with the
//! sweep-level fits and the theory lines drawn over them.

use yieldsweep_core::analysis::sweep::{group_by_alpha, AlphaKey, FitRow};
use yieldsweep_core::observable::{self, Observable};
use yieldsweep_core::observe::SeriesRow;
use yieldsweep_core::outcome::Scalar;
use yieldsweep_core::spec::{Field, PointSpec, SceneKind, FIELDS};

use crate::model::{Figure, FigureLayer, FigurePanel, Mark};
use crate::plot::{Axis, PALETTE};

/// What the figure needs of one done point.
#[derive(Debug, Clone)]
pub struct FigurePoint {
    pub id: i64,
    pub spec: PointSpec,
    pub scalars: Vec<Scalar>,
    pub series: Vec<SeriesRow>,
}

impl FigurePoint {
    fn value(&self, name: &str) -> Option<(f64, Option<f64>)> {
        self.scalars.iter().find(|s| s.name == name).map(|s| (s.value, s.error))
    }
    fn alpha(&self) -> f64 {
        self.spec.alpha.unwrap_or(0.0)
    }
    /// The marker of scalar `name` at `x`, less `shift`, with its statistical and total errors.
    fn mark(&self, x: Option<f64>, name: &str, shift: f64) -> Option<Mark> {
        let s = self.scalars.iter().find(|s| s.name == name)?;
        let total = s.systematic.and(s.total_error());
        Some(Mark { x: x?, y: s.value - shift, error: s.error, total, point_id: Some(self.id) })
    }
}

/// The legend's name of a group of alpha.
fn alpha_label(alpha: f64) -> String {
    format!("α = {}", AlphaKey::of(alpha).alpha())
}

/// Points grouped by alpha (in increasing order), with their colour.
fn by_alpha(points: &[FigurePoint]) -> Vec<(f64, &'static str, Vec<&FigurePoint>)> {
    group_by_alpha(points, |p| p.alpha())
        .into_iter()
        .enumerate()
        .map(|(i, (a, ps))| (a, PALETTE[i % PALETTE.len()], ps))
        .collect()
}

fn fit_row<'a>(fits: &'a [FitRow], fit: &str, alpha: Option<f64>, name: &str) -> Option<&'a FitRow> {
    fits.iter().find(|f| f.fit == fit && f.name == name && f.alpha.map(AlphaKey::of) == alpha.map(AlphaKey::of))
}

fn fit_value(fits: &[FitRow], fit: &str, alpha: Option<f64>, name: &str) -> Option<f64> {
    fit_row(fits, fit, alpha, name).map(|f| f.value)
}

fn scatter(label: String, color: &str, points: Vec<Mark>) -> FigureLayer {
    FigureLayer::Points { label, color: color.into(), points }
}

fn line(label: String, color: &str, dashed: bool, points: Vec<[f64; 2]>) -> FigureLayer {
    FigureLayer::Line { label, color: color.into(), dashed, points }
}

/// The fit rows `fit`/`name` of each alpha as markers at that alpha.
fn fit_marks(fits: &[FitRow], fit: &str, name: &str) -> Vec<Mark> {
    fits.iter()
        .filter(|f| f.fit == fit && f.name == name)
        .filter_map(|f| Some(Mark { x: f.alpha?, y: f.value, error: f.error, total: None, point_id: None }))
        .collect()
}

/// The Herschel-Bulkley curve `sigma = sigma_c + (gd / A)^(1/beta)` at 41 rates spaced evenly in
/// log from `lo` to `hi`.
fn herschel_bulkley_curve(sigma_c: f64, beta: f64, a: f64, lo: f64, hi: f64) -> Vec<[f64; 2]> {
    (0..=40)
        .map(|i| {
            let gd = lo * (hi / lo).powf(f64::from(i) / 40.0);
            [gd, sigma_c + (gd / a).powf(1.0 / beta)]
        })
        .collect()
}

/// How far the Herschel-Bulkley curve lies from the points it was fitted to, in their total
/// errors (statistical and systematic: what a longer run could still move them by).
#[derive(Debug, Clone, Copy, PartialEq)]
struct Goodness {
    /// Reduced chi-square, `sum(pull^2) / (n - 3)`.
    chi2_dof: f64,
    /// Points more than [`POOR_PULL`] errors off the curve.
    off: usize,
}

/// A point this many errors off the curve, or a reduced chi-square above [`POOR_CHI2_DOF`], makes
/// a fit poor: with 1 to 10 degrees of freedom either happens by chance in under 3 % of sweeps.
const POOR_PULL: f64 = 3.0;
const POOR_CHI2_DOF: f64 = 3.0;

impl Goodness {
    fn of(marks: &[Mark], curve: impl Fn(f64) -> f64) -> Option<Self> {
        let pulls: Vec<f64> = marks
            .iter()
            .filter_map(|m| m.total.or(m.error).filter(|e| *e > 0.0).map(|e| (m.y - curve(m.x)) / e))
            .filter(|p| p.is_finite())
            .collect();
        let dof = pulls.len().checked_sub(3).filter(|d| *d > 0)?;
        let chi2_dof = pulls.iter().map(|p| p * p).sum::<f64>() / dof as f64;
        Some(Self { chi2_dof, off: pulls.iter().filter(|p| p.abs() > POOR_PULL).count() })
    }

    fn poor(&self) -> bool {
        self.off > 0 || self.chi2_dof > POOR_CHI2_DOF
    }
}

/// `value ± error` to the error's first two digits (`3.62 ± 0.05`), or the value alone.
fn with_error(value: f64, error: Option<f64>) -> String {
    match error.filter(|e| *e > 0.0 && e.is_finite()) {
        Some(e) => {
            let decimals = (1 - e.log10().floor() as i32).max(0) as usize;
            format!("{value:.decimals$} ± {e:.decimals$}")
        }
        None => format!("{value:.3}"),
    }
}

/// The point parameters a steady-state sweep at one rate may be plotted against: the core's
/// fields with an axis but the rate, in the table's order, alpha last (alpha colours every other
/// plot, so it is the x axis only when nothing else varies).
fn parameters() -> impl Iterator<Item = &'static Field> {
    let (alpha, others): (Vec<&Field>, Vec<&Field>) =
        FIELDS.iter().filter(|f| f.axis.is_some() && f.name != "gd").partition(|f| f.name == "alpha");
    others.into_iter().chain(alpha)
}

/// Observables a steady state reports that a plot against a parameter shows.
const STEADY_SCALARS: [Observable; 3] = [Observable::Stress, Observable::Rate, Observable::E1];

/// The value of point parameter `name` (a field of the core's table with an axis).
fn parameter(spec: &PointSpec, name: &str) -> Option<f64> {
    Field::named(name).and_then(|f| f.axis).and_then(|a| (a.value)(spec))
}

/// Whether parameter `name` takes two or more values over the points.
fn varies(points: &[FigurePoint], name: &str) -> bool {
    let mut values: Vec<AlphaKey> = points.iter().filter_map(|p| parameter(&p.spec, name)).map(AlphaKey::of).collect();
    values.sort();
    values.dedup();
    values.len() > 1
}

/// A steady-state sweep at one rate: each reported scalar against the parameter that varies
/// (the first of [`parameters`] that does), one colour per alpha unless alpha is that parameter.
fn against_parameter(points: &[FigurePoint], x: &str, x_label: &str) -> Vec<FigurePanel> {
    let groups =
        if x == "alpha" { vec![(0.0, PALETTE[0], points.iter().collect::<Vec<_>>())] } else { by_alpha(points) };
    STEADY_SCALARS
        .iter()
        .map(|o| (o.name(), o.info().label))
        .filter(|(name, _)| *name != x && points.iter().any(|p| p.value(name).is_some()))
        .map(|(name, y_label)| {
            let layers = groups
                .iter()
                .map(|(alpha, color, ps)| {
                    let label = if x == "alpha" { "points".to_string() } else { alpha_label(*alpha) };
                    scatter(label, color, ps.iter().filter_map(|p| p.mark(parameter(&p.spec, x), name, 0.0)).collect())
                })
                .collect();
            let title = format!("{y_label} against {x_label}");
            FigurePanel::new(name, &title, Axis::linear(x_label), Axis::linear(y_label), layers)
        })
        .collect()
}

fn flow_panels(points: &[FigurePoint], fits: &[FitRow], notes: &mut Vec<String>) -> Vec<FigurePanel> {
    if !varies(points, "gd") {
        if let Some(f) = parameters().find(|f| varies(points, f.name)) {
            let label = f.axis.map_or(f.name, |a| a.label);
            return against_parameter(points, f.name, label);
        }
    }
    let mut flow = Vec::new();
    let mut volume = Vec::new();
    for (alpha, color, ps) in by_alpha(points) {
        let marks = |name: &str| -> Vec<Mark> { ps.iter().filter_map(|p| p.mark(p.spec.gd, name, 0.0)).collect() };
        let sigma = marks(Observable::Stress.name());
        let (lo, hi) = sigma.iter().fold((f64::INFINITY, 0.0f64), |(l, h), m| (l.min(m.x), h.max(m.x)));
        flow.push(scatter(alpha_label(alpha), color, sigma));
        volume.push(scatter(alpha_label(alpha), color, marks(Observable::E1.name())));
        let hb = |n: &str| fit_row(fits, "herschel_bulkley", Some(alpha), n);
        if let (Some(sc), Some(beta), Some(a)) = (hb("sigma_c"), hb("beta"), hb("A")) {
            let curve = herschel_bulkley_curve(sc.value, beta.value, a.value, lo, hi);
            let at = |gd: f64| sc.value + (gd / a.value).powf(1.0 / beta.value);
            let FigureLayer::Points { points: marks, .. } = &flow[flow.len() - 1] else { unreachable!() };
            let goodness = Goodness::of(marks, at);
            let mut label =
                format!("HB: σc = {}, β = {}", with_error(sc.value, sc.error), with_error(beta.value, beta.error));
            if let Some(g) = goodness {
                label.push_str(&format!(", χ²/ν = {:.1}", g.chi2_dof));
                if g.poor() {
                    label.push_str(" ⚠ poor fit");
                    notes.push(format!(
                        "{}: the Herschel-Bulkley curve is a poor fit (χ²/ν = {:.1} in the total errors; {} of {} points \
                         more than {POOR_PULL} errors off the curve): its σc and β are not to be trusted as they stand.",
                        alpha_label(alpha),
                        g.chi2_dof,
                        g.off,
                        marks.len()
                    ));
                }
            }
            flow.push(line(label, color, true, curve));
        }
    }
    let rate = Field::named("gd").and_then(|f| f.axis).map_or("gd", |a| a.label);
    vec![
        FigurePanel::new("flow", "Flow curves", Axis::log(rate), Axis::linear(Observable::Stress.info().label), flow),
        FigurePanel::new("volume", "Volume", Axis::log(rate), Axis::linear(Observable::E1.info().label), volume),
    ]
}

fn slip_panel(fits: &[FitRow]) -> Vec<FigurePanel> {
    let measured = fit_marks(fits, "slip_angle", "delta_deg");
    let theory = |fit: &str| -> Vec<[f64; 2]> {
        fits.iter().filter(|f| f.fit == fit).filter_map(|f| Some([f.alpha?, f.value])).collect()
    };
    let (lo, hi) = measured.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), m| (l.min(m.x), h.max(m.x)));
    let mut layers = vec![scatter("measured".into(), PALETTE[0], measured)];
    if let (Some(slope), Some(b)) = (
        fit_value(fits, "slip_slope", None, "ddelta_dalpha_deg"),
        fit_value(fits, "slip_slope", None, "delta_at_alpha0_deg"),
    ) {
        layers.push(line(
            format!("fit: {slope:.1}°/α"),
            PALETTE[0],
            false,
            vec![[lo, b + slope * lo], [hi, b + slope * hi]],
        ));
    }
    layers.push(line("Mohr-Coulomb φ/2".into(), PALETTE[1], true, theory("theory_mohr_coulomb")));
    layers.push(line("Karimi-Barrat".into(), PALETTE[2], true, theory("theory_karimi_barrat")));
    vec![FigurePanel::new(
        "slip",
        "Slip-line deviation from 45°",
        Axis::linear("coupling α"),
        Axis::linear("δ (degrees)"),
        layers,
    )]
}

fn envelope_panel(points: &[FigurePoint], fits: &[FitRow], fit: &str, title: &str) -> Vec<FigurePanel> {
    let mut layers = Vec::new();
    for (alpha, color, ps) in by_alpha(points) {
        let Some(s0) = fit_value(fits, fit, Some(alpha), "sigma_c0") else { continue };
        let marks: Vec<Mark> = ps.iter().filter_map(|p| p.mark(p.spec.p, "sigma", s0)).collect();
        let pmax = marks.iter().map(|m| m.x).fold(0.0, f64::max);
        layers.push(scatter(alpha_label(alpha), color, marks));
        if let Some(slope) = fit_value(fits, fit, Some(alpha), "sin_phi") {
            layers.push(line(format!("slope {slope:.3}"), color, true, vec![[0.0, 0.0], [pmax, slope * pmax]]));
        }
    }
    vec![FigurePanel::new("envelope", title, Axis::linear("pressure p"), Axis::linear("σc(p) − σc(0)"), layers)]
}

fn per_alpha_panel(fits: &[FitRow], fit: &str, names: &[&str], id: &str, title: &str) -> Vec<FigurePanel> {
    let layers = names
        .iter()
        .enumerate()
        .map(|(i, name)| {
            // What the registry calls it: the same label as the scalar's column and axes elsewhere.
            let label = observable::scalar_named(name).map_or(*name, |s| s.label);
            scatter(label.into(), PALETTE[i % PALETTE.len()], fit_marks(fits, fit, name))
        })
        .collect();
    vec![FigurePanel::new(id, title, Axis::linear("coupling α"), Axis::linear("value"), layers)]
}

fn annealed_panels(points: &[FigurePoint], fits: &[FitRow]) -> Vec<FigurePanel> {
    let curves = by_alpha(points)
        .into_iter()
        .map(|(alpha, color, ps)| {
            line(alpha_label(alpha), color, false, ps[0].series.iter().map(|r| [r.strain, r.stress]).collect())
        })
        .collect();
    let mut panels = vec![FigurePanel::new(
        "stress-strain",
        "Annealed samples: stress-strain",
        Axis::linear("strain since loading"),
        Axis::linear("stress σ"),
        curves,
    )];
    panels.extend(per_alpha_panel(
        fits,
        "annealed",
        &["overshoot", "band_exponent", "band_strip_exponent"],
        "overshoot",
        "Overshoot and band exponent",
    ));
    panels
}

/// Whether the figure of `scene` draws its points' series (the annealed stress-strain curves);
/// the others need only their scalars, so a caller need not load the series.
pub fn draws_series(scene: SceneKind) -> bool {
    scene == SceneKind::Annealed
}

/// The figure of a sweep of `scene` from its done points and its fits.
pub fn figure(scene: SceneKind, points: &[FigurePoint], fits: &[FitRow]) -> Figure {
    let mut notes = Vec::new();
    let panels = match scene {
        SceneKind::SteadyState | SceneKind::OneSiteFlowCurve | SceneKind::FlowCurve => {
            flow_panels(points, fits, &mut notes)
        }
        SceneKind::SlipOrientation => slip_panel(fits),
        SceneKind::FailureEnvelope => envelope_panel(points, fits, "envelope", "Failure envelope (lattice)"),
        SceneKind::LocalFriction => envelope_panel(points, fits, "local_friction", "Local friction (one site)"),
        SceneKind::NonUniformYielding => per_alpha_panel(
            fits,
            "non_uniformity",
            &["frozen_fraction", "strain_cv", "strain_e1_correlation"],
            "non-uniformity",
            "Non-uniform yielding",
        ),
        SceneKind::Annealed => annealed_panels(points, fits),
    };
    Figure { scene: scene.name().into(), panels, notes }
}

#[cfg(test)]
mod tests {
    use yieldsweep_core::analysis::sweep::{
        mohr_coulomb_delta_deg, sweep_fits, Friction, PointRow, PAPER_PHI_PER_ALPHA,
    };

    use super::*;

    fn point(id: i64, alpha: f64, gd: f64, p: f64, scalars: &[(&str, f64)]) -> FigurePoint {
        let series = (0..5)
            .map(|i| SeriesRow {
                t: 0.0,
                strain: 0.1 * f64::from(i),
                stress: 1.0 + alpha,
                e1: 0.0,
                e3: 0.0,
                energy: 0.0,
                plastic_events: 0,
            })
            .collect();
        FigurePoint {
            id,
            spec: PointSpec { alpha: Some(alpha), gd: Some(gd), p: Some(p), ..Default::default() },
            scalars: scalars.iter().map(|(n, v)| Scalar::new(n, *v, Some(0.01))).collect(),
            series,
        }
    }

    /// The figure of `points`, with the fits the server would compute from them.
    fn figure_of(scene: SceneKind, points: &[FigurePoint]) -> Figure {
        let rows: Vec<PointRow> = points.iter().map(|p| PointRow { spec: &p.spec, scalars: &p.scalars }).collect();
        figure(scene, points, &sweep_fits(scene, &rows, Friction::default()))
    }

    fn labels(panel: &FigurePanel) -> Vec<&str> {
        panel
            .layers
            .iter()
            .map(|l| match l {
                FigureLayer::Points { label, .. } | FigureLayer::Line { label, .. } => label.as_str(),
            })
            .collect()
    }

    /// Flow-curve points `sigma = 1 + alpha + (gd / 0.5)^(1/2)`, with a little alternating noise.
    fn flow_points(alphas: &[f64]) -> Vec<FigurePoint> {
        let mut id = 0;
        let mut out = Vec::new();
        for &alpha in alphas {
            for (i, gd) in [0.01, 0.03, 0.1, 0.3, 1.0].into_iter().enumerate() {
                id += 1;
                let noise = if i % 2 == 0 { 0.002 } else { -0.002 };
                let sigma = 1.0 + alpha + (gd / 0.5f64).sqrt() + noise;
                out.push(point(id, alpha, gd, 0.0, &[("sigma", sigma), ("e1", 0.1 * alpha)]));
            }
        }
        out
    }

    #[test]
    fn a_steady_state_sweep_at_one_rate_plots_against_the_parameter_that_varies() {
        // A finite-size series: two alphas, three sizes, one rate.
        let mut points = Vec::new();
        for (i, (alpha, l)) in [0.0, 0.2].iter().flat_map(|a| [16, 32, 64].map(|l| (*a, l))).enumerate() {
            let mut p = point(i as i64, alpha, 0.1, 0.0, &[("sigma", 4.0 - alpha + 1.0 / f64::from(l)), ("e1", alpha)]);
            p.spec.l = Some(l.into());
            points.push(p);
        }
        let fig = figure_of(SceneKind::SteadyState, &points);
        let ids: Vec<&str> = fig.panels.iter().map(|p| p.id.as_str()).collect();
        assert_eq!(ids, ["sigma", "e1"]);
        let sigma = &fig.panels[0];
        assert_eq!(sigma.x.label, "system size L");
        assert_eq!(labels(sigma), ["α = 0", "α = 0.2"]);
        let FigureLayer::Points { points: marks, .. } = &sigma.layers[1] else { panic!("{sigma:?}") };
        let xs: Vec<f64> = marks.iter().map(|m| m.x).collect();
        assert_eq!(xs, [16.0, 32.0, 64.0]);
        assert!((marks[0].y - (3.8 + 1.0 / 16.0)).abs() < 1e-12);
        // With alpha the one thing that varies, one series against alpha.
        assert_eq!(figure_of(SceneKind::SteadyState, &[]).panels.len(), 2, "no points: the flow panels, empty");
        let points: Vec<FigurePoint> = [0.0, 0.1, 0.2]
            .iter()
            .enumerate()
            .map(|(i, a)| point(i as i64, *a, 0.1, 0.0, &[("sigma", 4.0 - a)]))
            .collect();
        let fig = figure_of(SceneKind::SteadyState, &points);
        assert_eq!(fig.panels.len(), 1);
        assert_eq!(fig.panels[0].x.label, "coupling α");
        assert_eq!(labels(&fig.panels[0]), ["points"]);
    }

    #[test]
    fn nearly_equal_alphas_are_one_group_with_one_herschel_bulkley_curve() {
        // 0.1 + 0.2 is not 0.3 in floating point; both are the same coupling, in the fits and the figure.
        let points = flow_points(&[0.1 + 0.2, 0.0, 0.3]);
        let fig = figure_of(SceneKind::FlowCurve, &points);
        let flow = &fig.panels[0];
        assert_eq!((flow.id.as_str(), fig.panels[1].id.as_str()), ("flow", "volume"));
        let FigureLayer::Points { points: merged, .. } = &flow.layers[2] else { panic!("{flow:?}") };
        assert_eq!(merged.len(), 10);
        assert_eq!(merged.iter().map(|m| m.point_id.unwrap()).collect::<Vec<_>>(), [1, 2, 3, 4, 5, 11, 12, 13, 14, 15]);
        let hb = labels(flow).iter().filter(|l| l.starts_with("HB: σc = ")).count();
        assert_eq!(labels(flow).iter().filter(|l| l.starts_with("α = ")).count(), 2, "{:?}", labels(flow));
        assert_eq!(hb, 2, "{:?}", labels(flow));
        // The legend names the group by its alpha as the rule rounds it.
        assert_eq!(labels(&fig.panels[1]), ["α = 0", "α = 0.3"]);
    }

    #[test]
    fn the_herschel_bulkley_curve_satisfies_its_fit_over_the_measured_rates() {
        let points = flow_points(&[0.2]);
        let rows: Vec<PointRow> = points.iter().map(|p| PointRow { spec: &p.spec, scalars: &p.scalars }).collect();
        let fits = sweep_fits(SceneKind::FlowCurve, &rows, Friction::default());
        let hb = |name: &str| fits.iter().find(|f| f.fit == "herschel_bulkley" && f.name == name).unwrap().value;
        let (sigma_c, beta, a) = (hb("sigma_c"), hb("beta"), hb("A"));
        let fig = figure(SceneKind::FlowCurve, &points, &fits);
        let FigureLayer::Line { points: curve, dashed: true, .. } = &fig.panels[0].layers[1] else { panic!() };
        assert_eq!(curve.len(), 41);
        assert!((curve[0][0] - 0.01).abs() < 1e-15 && (curve[40][0] - 1.0).abs() < 1e-12, "{curve:?}");
        for [gd, sigma] in curve {
            // gd = A (sigma - sigma_c)^beta
            let back = a * (sigma - sigma_c).powf(beta);
            assert!((back - gd).abs() < 1e-9 * gd, "{gd} {sigma}: {back}");
        }
    }

    #[test]
    fn the_herschel_bulkley_legend_gives_the_errors_and_flags_a_poor_fit() {
        let good = figure_of(SceneKind::FlowCurve, &flow_points(&[0.4]));
        let hb = labels(&good.panels[0])[1].to_string();
        assert!(hb.starts_with("HB: σc = 1.404 ± 0.020, β = 1.986 ± 0.070, χ²/ν = 0.1"), "{hb}");
        assert!(hb.contains("χ²/ν = ") && !hb.contains("poor"), "{hb}");
        assert!(good.notes.is_empty(), "{:?}", good.notes);
        // The three slowest points 20 errors above the curve the others follow.
        let mut points = flow_points(&[0.4]);
        for p in &mut points[..3] {
            p.scalars[0].value += 0.2;
        }
        let poor = figure_of(SceneKind::FlowCurve, &points);
        let hb = labels(&poor.panels[0])[1].to_string();
        assert!(hb.ends_with("⚠ poor fit"), "{hb}");
        assert_eq!(poor.notes.len(), 1);
        assert!(poor.notes[0].starts_with("α = 0.4: the Herschel-Bulkley curve is a poor fit"), "{:?}", poor.notes);
    }

    #[test]
    fn the_slip_figure_has_the_measured_angles_the_fitted_line_and_both_theories() {
        let points: Vec<FigurePoint> = [-0.2, 0.0, 0.2, 0.4]
            .iter()
            .enumerate()
            .map(|(i, &a)| point(i as i64, a, 0.1, 0.0, &[("delta", 10.0 * a)]))
            .collect();
        let fig = figure_of(SceneKind::SlipOrientation, &points);
        let slip = &fig.panels[0];
        assert_eq!(labels(slip), ["measured", "fit: 10.0°/α", "Mohr-Coulomb φ/2", "Karimi-Barrat"]);
        let FigureLayer::Line { points: mc, .. } = &slip.layers[2] else { panic!() };
        assert_eq!(mc.len(), 4);
        for [alpha, delta] in mc {
            assert_eq!(*delta, mohr_coulomb_delta_deg(PAPER_PHI_PER_ALPHA * alpha));
        }
        let FigureLayer::Line { points: kb, .. } = &slip.layers[3] else { panic!() };
        assert_eq!(kb.len(), 4);
    }

    #[test]
    fn every_scene_has_panels_with_drawn_axes_and_the_svg_draws_the_model() {
        let points: Vec<FigurePoint> = [0.0, 0.2, 0.4]
            .iter()
            .flat_map(|&a| [0.0, 0.5, 1.0].map(|p| (a, p)))
            .enumerate()
            .map(|(i, (a, p))| {
                let scalars = [
                    ("sigma", 2.0 + a * p + 0.1 * p * p),
                    ("e1", 0.1),
                    ("delta", 5.0 * a),
                    ("overshoot", a),
                    ("frozen_fraction", a),
                ];
                point(i as i64, a, 0.01 * (1.0 + p), p, &scalars)
            })
            .collect();
        for scene in SceneKind::ALL {
            let fig = figure_of(scene, &points);
            assert_eq!(fig.scene, scene.name());
            assert!(!fig.panels.is_empty(), "{scene:?}");
            let svg = fig.svg();
            for panel in &fig.panels {
                for axis in [&panel.x, &panel.y] {
                    let [lo, hi] = axis.extent.domain;
                    assert!(lo.is_finite() && hi.is_finite() && lo < hi, "{scene:?} {}: {lo} {hi}", panel.id);
                    assert!(axis.extent.ticks.iter().all(|t| (lo..=hi).contains(&t.value)), "{scene:?} {}", panel.id);
                }
                assert!(svg.contains(&panel.title) && labels(panel).iter().all(|l| svg.contains(l)), "{scene:?}");
                assert!(!labels(panel).is_empty(), "{scene:?} {}", panel.id);
            }
        }
    }
}
