//! The figure of a sweep, by scene: the paper's plot of the sweep's done points, with the
//! sweep-level fits and the theory lines drawn over them.

use yieldsweep_core::analysis::sweep::{group_by_alpha, AlphaKey, FitRow};
use yieldsweep_core::observe::SeriesRow;
use yieldsweep_core::outcome::Scalar;
use yieldsweep_core::spec::{PointSpec, SceneKind};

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
    /// The marker of scalar `name` at `x`, less `shift`.
    fn mark(&self, x: Option<f64>, name: &str, shift: f64) -> Option<Mark> {
        let (y, error) = self.value(name)?;
        Some(Mark { x: x?, y: y - shift, error, point_id: Some(self.id) })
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

fn fit_value(fits: &[FitRow], fit: &str, alpha: Option<f64>, name: &str) -> Option<f64> {
    fits.iter()
        .find(|f| f.fit == fit && f.name == name && f.alpha.map(AlphaKey::of) == alpha.map(AlphaKey::of))
        .map(|f| f.value)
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
        .filter_map(|f| Some(Mark { x: f.alpha?, y: f.value, error: f.error, point_id: None }))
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

/// The point parameters a steady-state sweep may vary besides the rate, with their axis labels.
const PARAMETERS: [(&str, &str); 7] = [
    ("sigma", "imposed stress σ"),
    ("p", "pressure p"),
    ("B", "bulk modulus B"),
    ("L", "system size L"),
    ("k", "drive stiffness k"),
    ("dt", "time step dt"),
    ("alpha", "coupling α"),
];

/// Scalars a steady state reports that a plot against a parameter shows, with their labels.
const STEADY_SCALARS: [(&str, &str); 3] = [("sigma", "stress ⟨σ⟩"), ("gd", "strain rate ⟨γ̇⟩"), ("e1", "volume ⟨e1⟩")];

/// The value of point parameter `name` (as [`PARAMETERS`] and `gd` name them).
fn parameter(spec: &PointSpec, name: &str) -> Option<f64> {
    match name {
        "gd" => spec.gd,
        "sigma" => spec.sigma,
        "p" => spec.p,
        "B" => spec.b,
        "L" => spec.l.map(|l| l as f64),
        "k" => spec.k,
        "dt" => spec.dt,
        "alpha" => Some(spec.alpha.unwrap_or(0.0)),
        _ => None,
    }
}

/// Whether parameter `name` takes two or more values over the points.
fn varies(points: &[FigurePoint], name: &str) -> bool {
    let mut values: Vec<AlphaKey> = points.iter().filter_map(|p| parameter(&p.spec, name)).map(AlphaKey::of).collect();
    values.sort();
    values.dedup();
    values.len() > 1
}

/// A steady-state sweep at one rate: each reported scalar against the parameter that varies
/// (the first of [`PARAMETERS`] that does), one colour per alpha unless alpha is that parameter.
fn against_parameter(points: &[FigurePoint], x: &str, x_label: &str) -> Vec<FigurePanel> {
    let groups =
        if x == "alpha" { vec![(0.0, PALETTE[0], points.iter().collect::<Vec<_>>())] } else { by_alpha(points) };
    STEADY_SCALARS
        .iter()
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

fn flow_panels(points: &[FigurePoint], fits: &[FitRow]) -> Vec<FigurePanel> {
    if !varies(points, "gd") {
        if let Some((x, label)) = PARAMETERS.iter().find(|(name, _)| varies(points, name)) {
            return against_parameter(points, x, label);
        }
    }
    let mut flow = Vec::new();
    let mut volume = Vec::new();
    for (alpha, color, ps) in by_alpha(points) {
        let marks = |name: &str| -> Vec<Mark> { ps.iter().filter_map(|p| p.mark(p.spec.gd, name, 0.0)).collect() };
        let sigma = marks("sigma");
        let (lo, hi) = sigma.iter().fold((f64::INFINITY, 0.0f64), |(l, h), m| (l.min(m.x), h.max(m.x)));
        flow.push(scatter(alpha_label(alpha), color, sigma));
        volume.push(scatter(alpha_label(alpha), color, marks("e1")));
        let hb = |n: &str| fit_value(fits, "herschel_bulkley", Some(alpha), n);
        if let (Some(sc), Some(beta), Some(a)) = (hb("sigma_c"), hb("beta"), hb("A")) {
            let curve = herschel_bulkley_curve(sc, beta, a, lo, hi);
            flow.push(line(format!("HB: σc={sc:.2}, β={beta:.2}"), color, true, curve));
        }
    }
    vec![
        FigurePanel::new("flow", "Flow curves", Axis::log("strain rate γ̇"), Axis::linear("stress ⟨σ⟩"), flow),
        FigurePanel::new("volume", "Volume", Axis::log("strain rate γ̇"), Axis::linear("volume ⟨e1⟩"), volume),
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
        .map(|(i, name)| scatter((*name).into(), PALETTE[i % PALETTE.len()], fit_marks(fits, fit, name)))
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
        &["overshoot", "band_exponent"],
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
    let panels = match scene {
        SceneKind::SteadyState | SceneKind::OneSiteFlowCurve | SceneKind::FlowCurve => flow_panels(points, fits),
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
    Figure { scene: scene.name().into(), panels, notes: Vec::new() }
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
        let hb = labels(flow).iter().filter(|l| l.starts_with("HB: σc=")).count();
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
