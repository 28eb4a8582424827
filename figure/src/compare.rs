//! Several sweeps on the same axes: each sweep's own figure ([`crate::scenes::figure`], with its
//! fits and theory lines), its panels laid over those of the others with the same id and axes
//! (sweeps of different scenes too, when they draw the same axes: a lattice and a one-site flow
//! curve), every group of points in a colour of its own, its fit in the same colour, and its
//! legend entries named after its sweep and what sets that apart from the others
//! (`#3 draft · α = 0.2`, `#4 L = 128 · α = 0.2`).

use std::collections::{BTreeMap, BTreeSet};

use crate::model::{Figure, FigureLayer, FigurePanel};
use crate::plot::Axis;
use crate::scenes::FigurePoint;

/// One sweep of a comparison: its id, name, done points and figure.
#[derive(Debug, Clone)]
pub struct Compared<'a> {
    pub id: i64,
    pub name: &'a str,
    pub points: &'a [FigurePoint],
    pub figure: Figure,
}

/// The colours of a comparison, one per group of points in turn (a sweep's alpha groups, then
/// the next sweep's): [`crate::plot::PALETTE`] without its yellow, which is hard to read on white, then four
/// more of distinct hue. Shades of one hue per sweep were tried: three alphas of a sweep came out
/// as three blues nobody could tell apart.
pub const COLORS: [&str; 11] = [
    "#0072B2", "#D55E00", "#009E73", "#CC79A7", "#E69F00", "#56B4E9", "#000000", "#8C564B", "#7F7F7F", "#9467BD",
    "#17BECF",
];

/// The panels `(id, x label, y label)` of a figure.
fn panel_keys(figure: &Figure) -> BTreeSet<(&str, &str, &str)> {
    figure.panels.iter().map(|p| (p.id.as_str(), p.x.label.as_str(), p.y.label.as_str())).collect()
}

/// Whether the sweeps can be drawn over each other: of one scene, or with a panel (the same id
/// and axes) that every one of them draws.
pub fn share_axes(sweeps: &[Compared]) -> bool {
    let Some(first) = sweeps.first() else { return true };
    if sweeps.iter().all(|s| s.figure.scene == first.figure.scene) {
        return true;
    }
    let common = sweeps.iter().skip(1).fold(panel_keys(&first.figure), |common, s| {
        let theirs = panel_keys(&s.figure);
        common.intersection(&theirs).copied().collect()
    });
    !common.is_empty()
}

/// The point fields a legend may name, in the order it names them, with their symbols.
const NAMED: [(&str, &str); 12] = [
    ("preset", ""),
    ("model", ""),
    ("L", "L"),
    ("B", "B"),
    ("alpha", "α"),
    ("p", "p"),
    ("gd", "γ̇"),
    ("sigma", "σ"),
    ("k", "k"),
    ("potential", "potential"),
    ("control", "control"),
    ("seed", "seed"),
];

/// Each sweep's name in a legend: `#id` and the named fields that take one value in it and other
/// values in another sweep (`#3 draft, L = 64`), else `#id` and its name.
pub fn sweep_labels(sweeps: &[Compared]) -> Vec<String> {
    let values: Vec<BTreeMap<&str, BTreeSet<String>>> = sweeps
        .iter()
        .map(|s| {
            let mut fields: BTreeMap<&str, BTreeSet<String>> = BTreeMap::new();
            for p in s.points {
                let spec = serde_json::to_value(&p.spec).unwrap_or_default();
                for (name, _) in NAMED {
                    let text = match &spec[name] {
                        serde_json::Value::String(t) => t.clone(),
                        serde_json::Value::Number(n) => n.as_f64().map_or_else(|| n.to_string(), |x| x.to_string()),
                        serde_json::Value::Bool(b) => b.to_string(),
                        _ => continue,
                    };
                    fields.entry(name).or_default().insert(text);
                }
            }
            fields
        })
        .collect();
    // Sweeps with no done point yet say nothing about what differs.
    let known: Vec<&BTreeMap<&str, BTreeSet<String>>> = values.iter().filter(|v| !v.is_empty()).collect();
    sweeps
        .iter()
        .zip(&values)
        .map(|(s, mine)| {
            let differing: Vec<String> = NAMED
                .iter()
                .filter(|(name, _)| known.iter().any(|other| other.get(name) != known[0].get(name)))
                .filter_map(|(name, symbol)| {
                    let set = mine.get(name).filter(|set| set.len() == 1)?;
                    let value = set.first()?;
                    Some(if symbol.is_empty() { value.clone() } else { format!("{symbol} = {value}") })
                })
                .collect();
            if differing.is_empty() {
                format!("#{} {}", s.id, s.name)
            } else {
                format!("#{} {}", s.id, differing.join(", "))
            }
        })
        .collect()
}

/// The colours of the comparison: the next of [`COLORS`] for each colour of each sweep's own
/// figure, in the order they come (so a fit keeps the colour of its points).
#[derive(Default)]
struct Colors(Vec<(usize, String)>);

impl Colors {
    fn of(&mut self, sweep: usize, own: &str) -> &'static str {
        let key = (sweep, own.to_ascii_lowercase());
        let place = self.0.iter().position(|k| *k == key).unwrap_or_else(|| {
            self.0.push(key);
            self.0.len() - 1
        });
        COLORS[place % COLORS.len()]
    }
}

/// The layer as sweep `label` (the `sweep`-th) draws it.
fn relabelled(layer: &FigureLayer, label: &str, sweep: usize, colors: &mut Colors) -> FigureLayer {
    let mut layer = layer.clone();
    let (FigureLayer::Points { label: l, color, .. } | FigureLayer::Line { label: l, color, .. }) = &mut layer;
    *l = format!("{label} · {l}");
    *color = colors.of(sweep, color).into();
    layer
}

/// One figure of `sweeps` (which [`share_axes`]): every panel any of them has (those with the
/// same id and axes laid over each other, in the order they first come), each group of points in
/// a colour of its own and named after its sweep, the axes' ranges and ticks drawn to fit them all.
pub fn overlay(sweeps: &[Compared]) -> Figure {
    let labels = sweep_labels(sweeps);
    let mut colors = Colors::default();
    // Panels by (id, x label, y label), in first-seen order.
    let mut panels: Vec<(&FigurePanel, Vec<FigureLayer>)> = Vec::new();
    for (index, (sweep, label)) in sweeps.iter().zip(&labels).enumerate() {
        for panel in &sweep.figure.panels {
            let same = |p: &FigurePanel| p.id == panel.id && p.x.label == panel.x.label && p.y.label == panel.y.label;
            let at = match panels.iter().position(|(p, _)| same(p)) {
                Some(at) => at,
                None => {
                    panels.push((panel, Vec::new()));
                    panels.len() - 1
                }
            };
            panels[at].1.extend(panel.layers.iter().map(|l| relabelled(l, label, index, &mut colors)));
        }
    }
    let axis = |a: &crate::model::FigureAxis| Axis { label: a.label.clone(), log: a.log };
    let panels = panels
        .into_iter()
        .map(|(p, layers)| FigurePanel::new(&p.id, &p.title, axis(&p.x), axis(&p.y), layers))
        .collect();
    let scene = sweeps.first().map(|s| s.figure.scene.clone()).unwrap_or_default();
    // Each sweep's notes (where its theory lines' inputs came from), named by its id.
    let notes = sweeps.iter().flat_map(|s| s.figure.notes.iter().map(move |n| format!("#{}: {n}", s.id))).collect();
    Figure { scene, panels, notes }
}

#[cfg(test)]
mod tests {
    use yieldsweep_core::analysis::sweep::{sweep_fits, Friction, PointRow};
    use yieldsweep_core::outcome::Scalar;
    use yieldsweep_core::spec::{PointSpec, Preset, SceneKind};

    use super::*;
    use crate::scenes::figure;

    /// Flow-curve points of two alphas, four rates each, with `preset` and `b`.
    fn flow(first_id: i64, preset: Preset, b: f64) -> Vec<FigurePoint> {
        let mut id = first_id;
        let mut out = Vec::new();
        for alpha in [0.0, 0.2] {
            for gd in [0.01, 0.03, 0.1, 0.3] {
                id += 1;
                let sigma = 1.0 + alpha + (gd / 0.5f64).sqrt() + 0.01 * b;
                out.push(FigurePoint {
                    id,
                    spec: PointSpec {
                        preset: Some(preset),
                        alpha: Some(alpha),
                        gd: Some(gd),
                        b: Some(b),
                        ..Default::default()
                    },
                    scalars: vec![Scalar::new("sigma", sigma, Some(0.01)), Scalar::new("e1", 0.1 * alpha, Some(0.001))],
                    series: Vec::new(),
                });
            }
        }
        out
    }

    fn compared<'a>(id: i64, name: &'a str, points: &'a [FigurePoint]) -> Compared<'a> {
        let rows: Vec<PointRow> = points.iter().map(|p| PointRow { spec: &p.spec, scalars: &p.scalars }).collect();
        let fits = sweep_fits(SceneKind::FlowCurve, &rows, Friction::default());
        Compared { id, name, points, figure: figure(SceneKind::FlowCurve, points, &fits) }
    }

    fn layers(panel: &FigurePanel) -> Vec<(&str, &str, usize)> {
        panel
            .layers
            .iter()
            .map(|l| match l {
                FigureLayer::Points { label, color, points } => (label.as_str(), color.as_str(), points.len()),
                FigureLayer::Line { label, color, .. } => (label.as_str(), color.as_str(), 0),
            })
            .collect()
    }

    #[test]
    fn two_sweeps_share_the_axes_each_in_its_colours_named_by_what_differs() {
        let (draft, fine) = (flow(0, Preset::Draft, 10.0), flow(100, Preset::Fine, 10.0));
        let fig = overlay(&[compared(3, "a", &draft), compared(4, "b", &fine)]);
        assert_eq!(fig.scene, "flow_curve");
        let ids: Vec<&str> = fig.panels.iter().map(|p| p.id.as_str()).collect();
        assert_eq!(ids, ["flow", "volume"]);
        let flow_layers = layers(&fig.panels[0]);
        let dots: Vec<_> = flow_layers.iter().filter(|l| l.2 > 0).collect();
        assert_eq!(
            dots.iter().map(|l| l.0).collect::<Vec<_>>(),
            ["#3 draft · α = 0", "#3 draft · α = 0.2", "#4 fine · α = 0", "#4 fine · α = 0.2"]
        );
        assert_eq!(dots.iter().map(|l| l.2).sum::<usize>(), 16, "one dot per point");
        // Each group of points in a colour of its own.
        let colors: BTreeSet<&str> = dots.iter().map(|l| l.1).collect();
        assert_eq!(colors.len(), 4, "{dots:?}");
        // A Herschel-Bulkley curve per alpha and sweep, in the colour of its points.
        assert_eq!(flow_layers.iter().filter(|l| l.0.contains("· HB: ")).count(), 4, "{flow_layers:?}");
        assert_eq!(flow_layers[0].1, flow_layers[1].1);
        // The axes reach over both sweeps' points.
        let [lo, hi] = fig.panels[0].y.extent.domain;
        let ys: Vec<f64> = draft.iter().chain(&fine).map(|p| p.scalars[0].value).collect();
        assert!(ys.iter().all(|y| (lo..=hi).contains(y)), "{lo} {hi}: {ys:?}");
    }

    #[test]
    fn a_lattice_and_a_one_site_flow_curve_share_their_axes_and_a_slip_sweep_does_not() {
        let (lattice, one_site) = (flow(0, Preset::Draft, 10.0), flow(100, Preset::Draft, 10.0));
        let mut other = compared(4, "one site", &one_site);
        other.figure.scene = SceneKind::OneSiteFlowCurve.name().into();
        let sweeps = [compared(3, "lattice", &lattice), other];
        assert!(share_axes(&sweeps));
        assert_eq!(overlay(&sweeps).panels.len(), 2, "flow and volume, each with both sweeps");
        let slip = Compared { figure: figure(SceneKind::SlipOrientation, &[], &[]), ..compared(5, "slip", &[]) };
        assert!(!share_axes(&[compared(3, "lattice", &lattice), slip]));
    }

    #[test]
    fn the_legend_names_the_field_that_differs_or_else_the_sweep() {
        let (soft, stiff) = (flow(0, Preset::Draft, 5.0), flow(100, Preset::Draft, 20.0));
        let labels = sweep_labels(&[compared(1, "soft", &soft), compared(2, "stiff", &stiff)]);
        assert_eq!(labels, ["#1 B = 5", "#2 B = 20"]);
        let same = flow(200, Preset::Draft, 5.0);
        let labels = sweep_labels(&[compared(1, "soft", &soft), compared(5, "again", &same), compared(6, "none", &[])]);
        assert_eq!(labels, ["#1 soft", "#5 again", "#6 none"]);
    }
}
