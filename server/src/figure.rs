//! The figure of a sweep, by scene (`GET /api/sweeps/{id}/figure.svg`): the paper's plot of the
//! sweep's done points, with the sweep-level fits and the theory lines drawn over them.

use std::collections::BTreeMap;

use yieldsweep_core::analysis::sweep::FitRow;
use yieldsweep_core::observe::SeriesRow;
use yieldsweep_core::outcome::Scalar;
use yieldsweep_core::spec::{PointSpec, SceneKind};

use crate::plot::{Axis, Layer, Panel, PALETTE};

/// What the figure needs of one done point.
#[derive(Debug, Clone)]
pub struct FigurePoint {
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
}

/// Points grouped by alpha (in increasing order), with their colour.
fn by_alpha(points: &[FigurePoint]) -> Vec<(f64, &'static str, Vec<&FigurePoint>)> {
    let mut groups: BTreeMap<i64, (f64, Vec<&FigurePoint>)> = BTreeMap::new();
    for p in points {
        // Key by alpha to 1e-9 so that equal grid values group together.
        let key = (p.alpha() * 1e9).round() as i64;
        groups.entry(key).or_insert_with(|| (p.alpha(), Vec::new())).1.push(p);
    }
    groups.into_values().enumerate().map(|(i, (a, ps))| (a, PALETTE[i % PALETTE.len()], ps)).collect()
}

fn fit_value(fits: &[FitRow], fit: &str, alpha: Option<f64>, name: &str) -> Option<f64> {
    fits.iter()
        .find(|f| {
            f.fit == fit
                && f.name == name
                && f.alpha.zip(alpha).is_none_or(|(a, b)| (a - b).abs() < 1e-9)
                && f.alpha.is_some() == alpha.is_some()
        })
        .map(|f| f.value)
}

fn scatter(label: String, color: &str, points: Vec<(f64, f64, Option<f64>)>) -> Layer {
    Layer::Points { label, color: color.into(), points }
}

fn flow_panels(points: &[FigurePoint], fits: &[FitRow]) -> Vec<Panel> {
    let mut flow = Vec::new();
    let mut volume = Vec::new();
    for (alpha, color, ps) in by_alpha(points) {
        let pts = |name: &str| -> Vec<(f64, f64, Option<f64>)> {
            ps.iter().filter_map(|p| Some((p.spec.gd?, p.value(name)?.0, p.value(name)?.1))).collect()
        };
        let sigma = pts("sigma");
        flow.push(scatter(format!("alpha = {alpha}"), color, sigma.clone()));
        volume.push(scatter(format!("alpha = {alpha}"), color, pts("e1")));
        let hb = |n: &str| fit_value(fits, "herschel_bulkley", Some(alpha), n);
        if let (Some(sc), Some(beta), Some(a)) = (hb("sigma_c"), hb("beta"), hb("A")) {
            let (lo, hi) = sigma.iter().fold((f64::INFINITY, 0.0f64), |(l, h), p| (l.min(p.0), h.max(p.0)));
            let curve = (0..=40)
                .map(|i| {
                    let gd = lo * (hi / lo).powf(f64::from(i) / 40.0);
                    (gd, sc + (gd / a).powf(1.0 / beta))
                })
                .collect();
            flow.push(Layer::Line {
                label: format!("HB: sc={sc:.2}, b={beta:.2}"),
                color: color.into(),
                dashed: true,
                points: curve,
            });
        }
    }
    vec![
        Panel {
            title: "Flow curves".into(),
            x: Axis::log("strain rate gd"),
            y: Axis::linear("stress <sigma>"),
            layers: flow,
        },
        Panel {
            title: "Volume".into(),
            x: Axis::log("strain rate gd"),
            y: Axis::linear("volume <e1>"),
            layers: volume,
        },
    ]
}

fn slip_panel(fits: &[FitRow]) -> Vec<Panel> {
    let measured: Vec<(f64, f64, Option<f64>)> =
        fits.iter().filter(|f| f.fit == "slip_angle").filter_map(|f| Some((f.alpha?, f.value, f.error))).collect();
    let theory = |fit: &str| -> Vec<(f64, f64)> {
        fits.iter().filter(|f| f.fit == fit && f.alpha.is_some()).map(|f| (f.alpha.unwrap_or(0.0), f.value)).collect()
    };
    let mut layers = vec![scatter("measured".into(), PALETTE[0], measured.clone())];
    if let (Some(slope), Some(b)) = (
        fit_value(fits, "slip_slope", None, "ddelta_dalpha_deg"),
        fit_value(fits, "slip_slope", None, "delta_at_alpha0_deg"),
    ) {
        let xs: Vec<f64> = measured.iter().map(|p| p.0).collect();
        let (lo, hi) = xs.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), &x| (l.min(x), h.max(x)));
        layers.push(Layer::Line {
            label: format!("fit: {slope:.1} deg/alpha"),
            color: PALETTE[0].into(),
            dashed: false,
            points: vec![(lo, b + slope * lo), (hi, b + slope * hi)],
        });
    }
    layers.push(Layer::Line {
        label: "Mohr-Coulomb phi/2".into(),
        color: PALETTE[1].into(),
        dashed: true,
        points: theory("theory_mohr_coulomb"),
    });
    layers.push(Layer::Line {
        label: "Karimi-Barrat".into(),
        color: PALETTE[2].into(),
        dashed: true,
        points: theory("theory_karimi_barrat"),
    });
    vec![Panel {
        title: "Slip-line deviation from 45 deg".into(),
        x: Axis::linear("coupling alpha"),
        y: Axis::linear("delta (degrees)"),
        layers,
    }]
}

fn envelope_panel(points: &[FigurePoint], fits: &[FitRow], fit: &str, title: &str) -> Vec<Panel> {
    let mut layers = Vec::new();
    for (alpha, color, ps) in by_alpha(points) {
        let Some(s0) = fit_value(fits, fit, Some(alpha), "sigma_c0") else { continue };
        let pts: Vec<(f64, f64, Option<f64>)> =
            ps.iter().filter_map(|p| Some((p.spec.p?, p.value("sigma")?.0 - s0, p.value("sigma")?.1))).collect();
        let pmax = pts.iter().map(|p| p.0).fold(0.0, f64::max);
        layers.push(scatter(format!("alpha = {alpha}"), color, pts));
        if let Some(slope) = fit_value(fits, fit, Some(alpha), "sin_phi") {
            layers.push(Layer::Line {
                label: format!("slope {slope:.3}"),
                color: color.into(),
                dashed: true,
                points: vec![(0.0, 0.0), (pmax, slope * pmax)],
            });
        }
    }
    vec![Panel {
        title: title.into(),
        x: Axis::linear("pressure p"),
        y: Axis::linear("sigma_c(p) - sigma_c(0)"),
        layers,
    }]
}

fn per_alpha_panel(fits: &[FitRow], fit: &str, names: &[&str], title: &str, y: &str) -> Vec<Panel> {
    let layers = names
        .iter()
        .enumerate()
        .map(|(i, name)| {
            let pts = fits
                .iter()
                .filter(|f| f.fit == fit && f.name == *name)
                .filter_map(|f| Some((f.alpha?, f.value, f.error)))
                .collect();
            scatter((*name).into(), PALETTE[i % PALETTE.len()], pts)
        })
        .collect();
    vec![Panel { title: title.into(), x: Axis::linear("coupling alpha"), y: Axis::linear(y), layers }]
}

fn annealed_panels(points: &[FigurePoint], fits: &[FitRow]) -> Vec<Panel> {
    let curves = by_alpha(points)
        .into_iter()
        .map(|(alpha, color, ps)| Layer::Line {
            label: format!("alpha = {alpha}"),
            color: color.into(),
            dashed: false,
            points: ps[0].series.iter().map(|r| (r.strain, r.stress)).collect(),
        })
        .collect();
    let mut panels = vec![Panel {
        title: "Annealed samples: stress-strain".into(),
        x: Axis::linear("strain since loading"),
        y: Axis::linear("stress sigma"),
        layers: curves,
    }];
    panels.extend(per_alpha_panel(
        fits,
        "annealed",
        &["overshoot", "band_exponent"],
        "Overshoot and band exponent",
        "value",
    ));
    panels
}

/// The panels of the sweep's figure.
pub fn panels(scene: SceneKind, points: &[FigurePoint], fits: &[FitRow]) -> Vec<Panel> {
    match scene {
        SceneKind::SteadyState | SceneKind::OneSiteFlowCurve | SceneKind::FlowCurve => flow_panels(points, fits),
        SceneKind::SlipOrientation => slip_panel(fits),
        SceneKind::FailureEnvelope => envelope_panel(points, fits, "envelope", "Failure envelope (lattice)"),
        SceneKind::LocalFriction => envelope_panel(points, fits, "local_friction", "Local friction (one site)"),
        SceneKind::NonUniformYielding => per_alpha_panel(
            fits,
            "non_uniformity",
            &["frozen_fraction", "strain_cv", "strain_e1_correlation"],
            "Non-uniform yielding",
            "value",
        ),
        SceneKind::Annealed => annealed_panels(points, fits),
    }
}
