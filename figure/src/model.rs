//! The figure as data (`GET /api/sweeps/{id}/figure.json`): what [`Figure::svg`] renders and the
//! dashboard draws, down to the axes' ranges and ticks, so neither has a rule of its own.

use serde::Serialize;

use crate::plot::{self, AxisExtent};

/// A sweep's figure: its panels, side by side.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Figure {
    /// The sweep's scene (`flow_curve`, `slip_orientation`...).
    pub scene: String,
    pub panels: Vec<FigurePanel>,
    /// Lines printed under the panels: where the inputs of a theory line came from (a slip
    /// sweep's friction angles).
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub notes: Vec<String>,
}

/// One plot: two axes and the layers drawn over them, in legend order.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct FigurePanel {
    /// A name for the panel that does not change with the data (`flow`, `volume`, `slip`...).
    pub id: String,
    pub title: String,
    pub x: FigureAxis,
    pub y: FigureAxis,
    pub layers: Vec<FigureLayer>,
}

/// An axis as the SVG draws it: its label, its scale, its range (padded beyond the data) and its
/// ticks with their printed labels.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct FigureAxis {
    pub label: String,
    pub log: bool,
    #[serde(flatten)]
    pub extent: AxisExtent,
}

/// What a panel draws; `label` is the legend's text (naming its variable: `α = 0.2`).
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum FigureLayer {
    /// Measured values: markers with their error bars.
    Points { label: String, color: String, points: Vec<Mark> },
    /// A fit curve or a theory line (`dashed` for fits of the data and for theories).
    Line { label: String, color: String, dashed: bool, points: Vec<[f64; 2]> },
}

/// One marker: `y ± error` at `x`, and the point it stands for (none for a value of a fit row).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Mark {
    pub x: f64,
    pub y: f64,
    /// The statistical error (one standard error).
    pub error: Option<f64>,
    /// The statistical and systematic errors together, `hypot(error, systematic)`, when the
    /// value states a systematic one (what a run twice as long would move it by).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub total: Option<f64>,
    pub point_id: Option<i64>,
}

impl FigureLayer {
    fn to_plot(&self) -> plot::Layer {
        match self {
            Self::Points { label, color, points } => plot::Layer::Points {
                label: label.clone(),
                color: color.clone(),
                points: points.iter().map(|m| (m.x, m.y, m.error, m.total)).collect(),
            },
            Self::Line { label, color, dashed, points } => plot::Layer::Line {
                label: label.clone(),
                color: color.clone(),
                dashed: *dashed,
                points: points.iter().map(|p| (p[0], p[1])).collect(),
            },
        }
    }
}

impl FigurePanel {
    /// The panel with its axes' ranges and ticks as [`plot::render`] draws them.
    pub fn new(id: &str, title: &str, x: plot::Axis, y: plot::Axis, layers: Vec<FigureLayer>) -> Self {
        let drawn = plot::Panel {
            title: title.into(),
            x: x.clone(),
            y: y.clone(),
            layers: layers.iter().map(FigureLayer::to_plot).collect(),
        };
        let (xe, ye) = plot::extents(&drawn);
        Self {
            id: id.into(),
            title: title.into(),
            x: FigureAxis { label: x.label, log: x.log, extent: xe },
            y: FigureAxis { label: y.label, log: y.log, extent: ye },
            layers,
        }
    }

    fn to_plot(&self) -> plot::Panel {
        let axis = |a: &FigureAxis| plot::Axis { label: a.label.clone(), log: a.log };
        plot::Panel {
            title: self.title.clone(),
            x: axis(&self.x),
            y: axis(&self.y),
            layers: self.layers.iter().map(FigureLayer::to_plot).collect(),
        }
    }
}

impl Figure {
    /// The figure as one SVG document, its panels side by side.
    pub fn svg(&self) -> String {
        plot::render_with_notes(&self.panels.iter().map(FigurePanel::to_plot).collect::<Vec<_>>(), &self.notes)
    }
}
