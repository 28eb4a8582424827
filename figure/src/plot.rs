//! A small SVG plotter for figures a paper can use: panels with labelled linear or log axes,
//! points with error bars, lines, a legend. Deterministic output (same data, same bytes).

use std::fmt::Write;

use serde::Serialize;

/// Colours for successive groups (Okabe-Ito, readable by colour-blind readers).
pub const PALETTE: [&str; 8] = ["#0072B2", "#D55E00", "#009E73", "#CC79A7", "#E69F00", "#56B4E9", "#000000", "#F0E442"];

#[derive(Debug, Clone)]
pub struct Axis {
    pub label: String,
    pub log: bool,
}

impl Axis {
    pub fn linear(label: &str) -> Self {
        Self { label: label.into(), log: false }
    }
    pub fn log(label: &str) -> Self {
        Self { label: label.into(), log: true }
    }
}

/// What a panel draws.
#[derive(Debug, Clone)]
pub enum Layer {
    /// Markers `(x, y, statistical error, total error)` with symmetric error bars on y: a thick
    /// one for the statistical error and, when a total error is given (statistical and
    /// systematic together), a thin one behind it as long as that.
    Points { label: String, color: String, points: Vec<(f64, f64, Option<f64>, Option<f64>)> },
    /// A polyline; `dashed` for theory lines.
    Line { label: String, color: String, dashed: bool, points: Vec<(f64, f64)> },
}

#[derive(Debug, Clone)]
pub struct Panel {
    pub title: String,
    pub x: Axis,
    pub y: Axis,
    pub layers: Vec<Layer>,
}

const W: f64 = 600.0;
const H: f64 = 360.0;
const LEFT: f64 = 78.0;
/// Room for the legend, whose fit entries carry their parameters with errors.
const RIGHT: f64 = 250.0;
/// Type sizes (px at 1:1): tick labels, axis titles and the legend, panel titles, notes.
const TICK_FONT: f64 = 13.0;
const LABEL_FONT: f64 = 14.0;
const TITLE_FONT: f64 = 15.0;
/// Data whose magnitude stays below this everywhere is rounding noise around zero, not a
/// measurement: the model's quantities (strains, stresses, volumes, in the model's units) are of
/// order 1e-3 and more, and float32 rounding of order-one fields is about 1e-7. An axis of such
/// data spans a round range around zero instead of zooming into the noise (`<e1>` at alpha = 0,
/// zero by symmetry, measured at 1e-12).
pub const NOISE: f64 = 1e-6;
const TOP: f64 = 36.0;
const BOTTOM: f64 = 50.0;

fn escape(s: &str) -> String {
    s.replace('&', "&amp;").replace('<', "&lt;").replace('>', "&gt;")
}

/// "Nice" tick values covering `[lo, hi]` (linear axes).
fn linear_ticks(lo: f64, hi: f64) -> Vec<f64> {
    let span = (hi - lo).max(1e-12);
    let raw = span / 5.0;
    let mag = 10f64.powf(raw.log10().floor());
    let steps = [1.0, 2.0, 5.0, 10.0].map(|m| m * mag);
    let at = |step: f64| -> Vec<f64> {
        let first = (lo / step).ceil() as i64;
        let last = (hi / step).floor() as i64;
        (first..=last).map(|i| i as f64 * step).collect()
    };
    let k = steps.iter().position(|s| span / s <= 6.0).unwrap_or(3);
    let ticks = at(steps[k]);
    // A span just over two steps can hold only two ticks (1.15e-4 and 1.2e-4 of 1.105e-4 to
    // 1.235e-4): then the next smaller step, which gives at most eight.
    if ticks.len() < 3 && k > 0 {
        return at(steps[k - 1]);
    }
    ticks
}

/// The labels of ticks `values` (increasing), each printing its own value to the precision the
/// spacing needs: `1.5e-11` between `1e-11` and `2e-11`, `0.05` between `0.02` and `0.1`. Linear
/// ticks share one step; each tick of a log axis (`log_spaced`) is printed for itself.
fn tick_labels(values: &[f64], log_spaced: bool) -> Vec<String> {
    let step = values.windows(2).map(|w| w[1] - w[0]).fold(f64::INFINITY, f64::min);
    let largest = values.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    values
        .iter()
        .map(|&v| {
            let (resolution, size) = if log_spaced || !step.is_finite() { (v.abs(), v.abs()) } else { (step, largest) };
            format_number(v, resolution, size)
        })
        .collect()
}

/// `v` printed to `resolution`, in exponent form when numbers of `size` would need it.
fn format_number(v: f64, resolution: f64, size: f64) -> String {
    if v == 0.0 || resolution <= 0.0 {
        return "0".into();
    }
    let digit = |x: f64| x.log10().floor() as i32;
    // The decimals that print the resolution itself (0.25 needs two, 0.2 one), and no more:
    // 0.6000000000000001 prints as 0.6.
    let exact = |scale: f64| {
        let first = -digit(resolution);
        (first..first + 4).find(|d| {
            let r = resolution / scale * 10f64.powi(*d);
            (r - r.round()).abs() < 1e-6 * r
        })
    };
    let trim = |s: String| if s.contains('.') { s.trim_end_matches('0').trim_end_matches('.').to_string() } else { s };
    if !(1e-3..1e4).contains(&size) {
        let scale = 10f64.powi(digit(size));
        let digits = exact(scale).unwrap_or(-digit(resolution / scale)).max(0) as usize;
        let text = format!("{v:.digits$e}");
        let (mantissa, exponent) = text.split_once('e').unwrap_or((&text, "0"));
        format!("{}e{exponent}", trim(mantissa.to_string()))
    } else {
        let decimals = exact(1.0).unwrap_or(-digit(resolution)).max(0) as usize;
        let text = trim(format!("{v:.decimals$}"));
        if text == "-0" {
            "0".into()
        } else {
            text
        }
    }
}

struct Scale {
    lo: f64,
    hi: f64,
    log: bool,
    a: f64,
    b: f64,
}

impl Scale {
    fn new(values: impl Iterator<Item = f64>, log: bool, a: f64, b: f64) -> Self {
        let vals: Vec<f64> =
            values.filter(|v| v.is_finite() && (!log || *v > 0.0)).map(|v| if log { v.log10() } else { v }).collect();
        let (mut lo, mut hi) = vals.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), &v| (l.min(v), h.max(v)));
        if !lo.is_finite() {
            (lo, hi) = (0.0, 1.0);
        }
        if !log && lo.abs().max(hi.abs()) < NOISE {
            (lo, hi) = (0.0, 0.0);
        }
        if hi - lo < 1e-12 {
            (lo, hi) = (lo - 0.5, hi + 0.5);
        }
        let pad = if log { 0.05 } else { 0.06 } * (hi - lo);
        Self { lo: lo - pad, hi: hi + pad, log, a, b }
    }
    fn map(&self, v: f64) -> f64 {
        let v = if self.log { v.max(1e-300).log10() } else { v };
        self.a + (v - self.lo) / (self.hi - self.lo) * (self.b - self.a)
    }
    /// Round numbers within the axis, and whether they are a log axis's own (each printed for
    /// itself): on a log axis the decades when there are four or more of them, else 1, 2 and 5 of
    /// each decade, or 1, 2, 3 and 5, or every digit, the first of these that gives four ticks;
    /// an axis narrower than that (a stress from 3.4 to 4.2) and a linear axis get the linear
    /// ticks of the values.
    fn ticks(&self) -> (Vec<f64>, bool) {
        if !self.log {
            return (linear_ticks(self.lo, self.hi), false);
        }
        let (lo, hi) = (10f64.powf(self.lo), 10f64.powf(self.hi));
        let mantissas: [&[f64]; 4] =
            [&[1.0], &[1.0, 2.0, 5.0], &[1.0, 2.0, 3.0, 5.0], &[1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0, 9.0]];
        for m in mantissas {
            let ticks: Vec<f64> = (self.lo.floor() as i32..=self.hi.floor() as i32)
                // Divided, not multiplied, below 1: 3 / 10 is the double nearest 0.3, 3 * 0.1 is not.
                .flat_map(|e| m.iter().map(move |m| if e < 0 { m / 10f64.powi(-e) } else { m * 10f64.powi(e) }))
                .filter(|v| (lo..=hi).contains(v))
                .collect();
            if ticks.len() >= 4 {
                return (ticks, true);
            }
        }
        (linear_ticks(lo, hi).into_iter().filter(|v| *v > 0.0).collect(), false)
    }
}

/// A tick of an axis: where it is and what it prints.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Tick {
    pub value: f64,
    pub label: String,
}

/// How [`render`] draws an axis: the range it spans (the data's, padded) and its ticks.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct AxisExtent {
    pub domain: [f64; 2],
    pub ticks: Vec<Tick>,
}

impl Scale {
    fn extent(&self) -> AxisExtent {
        let unlog = |v: f64| if self.log { 10f64.powf(v) } else { v };
        let (values, log_spaced) = self.ticks();
        let labels = tick_labels(&values, log_spaced);
        AxisExtent {
            domain: [unlog(self.lo), unlog(self.hi)],
            ticks: values.into_iter().zip(labels).map(|(value, label)| Tick { value, label }).collect(),
        }
    }
}

/// The x and y scales of `panel` drawn at horizontal offset `ox`.
fn scales(panel: &Panel, ox: f64) -> (Scale, Scale) {
    let all: Vec<(f64, f64)> = panel.layers.iter().flat_map(layer_points).collect();
    let xs = Scale::new(all.iter().map(|p| p.0), panel.x.log, ox + LEFT, ox + W - RIGHT);
    let ys = Scale::new(all.iter().map(|p| p.1), panel.y.log, H - BOTTOM, TOP);
    (xs, ys)
}

/// The x and y axes of `panel` as [`render`] draws them.
pub fn extents(panel: &Panel) -> (AxisExtent, AxisExtent) {
    let (xs, ys) = scales(panel, 0.0);
    (xs.extent(), ys.extent())
}

fn layer_points(layer: &Layer) -> Vec<(f64, f64)> {
    match layer {
        Layer::Points { points, .. } => points
            .iter()
            .flat_map(|&(x, y, stat, total)| {
                let e = total.or(stat).unwrap_or(0.0);
                [(x, y - e), (x, y + e)]
            })
            .collect(),
        Layer::Line { points, .. } => points.clone(),
    }
}

fn draw_panel(svg: &mut String, panel: &Panel, ox: f64) {
    let (xs, ys) = scales(panel, ox);
    let (x0, x1, y0, y1) = (ox + LEFT, ox + W - RIGHT, H - BOTTOM, TOP);
    let _ = write!(
        svg,
        r##"<rect x="{x0}" y="{y1}" width="{}" height="{}" fill="none" stroke="#333"/>"##,
        x1 - x0,
        y0 - y1
    );
    let _ = write!(
        svg,
        r#"<text x="{}" y="22" text-anchor="middle" font-size="{TITLE_FONT}" font-weight="bold">{}</text>"#,
        (x0 + x1) / 2.0,
        escape(&panel.title)
    );
    for t in xs.extent().ticks {
        let x = xs.map(t.value);
        let _ = write!(
            svg,
            r##"<line x1="{x:.1}" y1="{y0}" x2="{x:.1}" y2="{}" stroke="#333"/><text x="{x:.1}" y="{}" text-anchor="middle" font-size="{TICK_FONT}">{}</text>"##,
            y0 + 5.0,
            y0 + 20.0,
            t.label
        );
    }
    for t in ys.extent().ticks {
        let y = ys.map(t.value);
        let _ = write!(
            svg,
            r##"<line x1="{}" y1="{y:.1}" x2="{x0}" y2="{y:.1}" stroke="#333"/><text x="{}" y="{:.1}" text-anchor="end" font-size="{TICK_FONT}">{}</text>"##,
            x0 - 5.0,
            x0 - 8.0,
            y + 4.5,
            t.label
        );
    }
    let _ = write!(
        svg,
        r#"<text x="{}" y="{}" text-anchor="middle" font-size="{LABEL_FONT}">{}</text>"#,
        (x0 + x1) / 2.0,
        H - 12.0,
        escape(&panel.x.label)
    );
    let _ = write!(
        svg,
        r#"<text x="{}" y="{}" text-anchor="middle" font-size="{LABEL_FONT}" transform="rotate(-90 {} {})">{}</text>"#,
        ox + 18.0,
        (y0 + y1) / 2.0,
        ox + 18.0,
        (y0 + y1) / 2.0,
        escape(&panel.y.label)
    );
    let inside =
        |x: f64, y: f64| (!panel.x.log || x > 0.0) && (!panel.y.log || y > 0.0) && x.is_finite() && y.is_finite();
    for (i, layer) in panel.layers.iter().enumerate() {
        let ly = TOP + 8.0 + 19.0 * i as f64;
        let lx = x1 + 12.0;
        match layer {
            Layer::Points { label, color, points } => {
                for &(x, y, stat, total) in points.iter().filter(|p| inside(p.0, p.1)) {
                    let (px, py) = (xs.map(x), ys.map(y));
                    for (e, width) in [(total, 1.0), (stat, 2.5)] {
                        if let Some(e) = e.filter(|e| *e > 0.0) {
                            let (ya, yb) = (ys.map(y - e), ys.map(y + e));
                            let _ = write!(
                                svg,
                                r#"<line x1="{px:.1}" y1="{ya:.1}" x2="{px:.1}" y2="{yb:.1}" stroke="{color}" stroke-width="{width}"/>"#
                            );
                        }
                    }
                    let _ = write!(svg, r#"<circle cx="{px:.1}" cy="{py:.1}" r="3.5" fill="{color}"/>"#);
                }
                let _ = write!(
                    svg,
                    r#"<circle cx="{:.1}" cy="{:.1}" r="3.5" fill="{color}"/><text x="{:.1}" y="{:.1}" font-size="{LABEL_FONT}">{}</text>"#,
                    lx + 6.0,
                    ly - 4.0,
                    lx + 16.0,
                    ly,
                    escape(label)
                );
            }
            Layer::Line { label, color, dashed, points } => {
                let path: Vec<String> = points
                    .iter()
                    .filter(|p| inside(p.0, p.1))
                    .map(|&(x, y)| format!("{:.1},{:.1}", xs.map(x), ys.map(y)))
                    .collect();
                let dash = if *dashed { r#" stroke-dasharray="6 4""# } else { "" };
                if path.len() > 1 {
                    let _ = write!(
                        svg,
                        r#"<polyline points="{}" fill="none" stroke="{color}" stroke-width="1.6"{dash}/>"#,
                        path.join(" ")
                    );
                }
                let _ = write!(
                    svg,
                    r#"<line x1="{lx:.1}" y1="{:.1}" x2="{:.1}" y2="{:.1}" stroke="{color}" stroke-width="1.6"{dash}/><text x="{:.1}" y="{ly:.1}" font-size="{LABEL_FONT}">{}</text>"#,
                    ly - 4.0,
                    lx + 12.0,
                    ly - 4.0,
                    lx + 16.0,
                    escape(label)
                );
            }
        }
    }
}

/// Renders panels side by side as one SVG document.
pub fn render(panels: &[Panel]) -> String {
    render_with_notes(panels, &[])
}

/// Height of a line of notes under the panels.
const NOTE_LINE: f64 = 19.0;

/// [`render`], with `notes` printed under the panels, a line each.
pub fn render_with_notes(panels: &[Panel], notes: &[String]) -> String {
    let width = W * panels.len().max(1) as f64;
    let height = H + NOTE_LINE * notes.len() as f64;
    let mut svg = format!(
        r#"<svg xmlns="http://www.w3.org/2000/svg" width="{width}" height="{height}" viewBox="0 0 {width} {height}" font-family="DejaVu Sans, Arial, sans-serif"><rect width="100%" height="100%" fill="white"/>"#
    );
    for (i, p) in panels.iter().enumerate() {
        draw_panel(&mut svg, p, i as f64 * W);
    }
    for (i, note) in notes.iter().enumerate() {
        let _ = write!(
            svg,
            r##"<text x="10" y="{:.1}" font-size="{LABEL_FONT}" fill="#444">{}</text>"##,
            H + NOTE_LINE * i as f64 + 4.0,
            escape(note)
        );
    }
    svg.push_str("</svg>\n");
    svg
}

/// The SVG rendered to PNG at twice its size (for slides and previews).
pub fn rasterize(svg: &str) -> anyhow::Result<Vec<u8>> {
    let mut options = resvg::usvg::Options::default();
    options.fontdb_mut().load_system_fonts();
    let tree = resvg::usvg::Tree::from_str(svg, &options)?;
    let size = tree.size().to_int_size().scale_by(2.0).ok_or_else(|| anyhow::anyhow!("figure has no size"))?;
    let mut pixmap = resvg::tiny_skia::Pixmap::new(size.width(), size.height())
        .ok_or_else(|| anyhow::anyhow!("figure too large"))?;
    resvg::render(&tree, resvg::tiny_skia::Transform::from_scale(2.0, 2.0), &mut pixmap.as_mut());
    Ok(pixmap.encode_png()?)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn renders_points_error_bars_and_lines() {
        let panel = Panel {
            title: "t".into(),
            x: Axis::log("gd"),
            y: Axis::linear("sigma"),
            layers: vec![
                Layer::Points {
                    label: "a".into(),
                    color: PALETTE[0].into(),
                    points: vec![(0.01, 1.0, Some(0.1), Some(0.3)), (0.1, 2.0, None, None)],
                },
                Layer::Line {
                    label: "fit".into(),
                    color: PALETTE[0].into(),
                    dashed: true,
                    points: vec![(0.01, 1.0), (0.1, 2.0)],
                },
            ],
        };
        let svg = render(&[panel]);
        assert_eq!(svg.matches("<circle").count(), 3, "two points and a legend marker");
        // The first point's statistical bar (thick) and total bar (thin, three times as long).
        assert!(svg.contains(r#"stroke-width="2.5"/>"#) && svg.contains(r#"stroke-width="1"/>"#), "{svg}");
        assert!(svg.contains("<polyline") && svg.contains("stroke-dasharray"));
        assert!(svg.contains(">gd<") && svg.contains(">sigma<"));
        assert!(!svg.contains("NaN"));
    }

    #[test]
    fn a_narrow_linear_axis_gets_three_ticks_or_more() {
        for (lo, hi) in [(1.105e-4, 1.235e-4), (0.11, 0.235), (3.01, 4.24), (-1.2, 1.3)] {
            let t = linear_ticks(lo, hi);
            assert!(t.len() >= 3 && t.len() <= 8, "{lo} to {hi}: {t:?}");
            assert!(t.iter().all(|v| (lo..=hi).contains(v)), "{lo} to {hi}: {t:?}");
        }
    }

    #[test]
    fn ticks_are_round_numbers() {
        let ticks = linear_ticks(0.0, 1.0);
        assert_eq!(ticks, vec![0.0, 0.2, 0.4, 0.6000000000000001, 0.8, 1.0]);
        assert_eq!(tick_labels(&ticks, false), ["0", "0.2", "0.4", "0.6", "0.8", "1"]);
        assert_eq!(tick_labels(&[0.25, 0.5, 0.75], false), ["0.25", "0.5", "0.75"]);
        assert_eq!(tick_labels(&[1e-4, 2e-4], false), ["1e-4", "2e-4"]);
        assert_eq!(tick_labels(&[-1e4, 0.0, 1e4, 2e4], false), ["-1e4", "0", "1e4", "2e4"]);
    }

    #[test]
    fn every_tick_label_reads_as_its_own_value() {
        // Values near 1e-11 (e1 at alpha = 0 was labelled 00002, 00001, 00000).
        let small = linear_ticks(-2.2e-11, 2.3e-11);
        let labels = tick_labels(&small, false);
        assert_eq!(labels, ["-2e-11", "-1e-11", "0", "1e-11", "2e-11"]);
        let halves = tick_labels(&[1e-11, 1.5e-11, 2e-11], false);
        assert_eq!(halves, ["1e-11", "1.5e-11", "2e-11"]);
        for (lo, hi, log) in [
            (-2.2e-11, 2.3e-11, false),
            (3.4, 4.2, true),
            (0.011, 0.6, true),
            (1e-3, 10.0, true),
            (2.0, 9.0, false),
            (-0.17, 2.3, false),
        ] {
            let scale = Scale::new([lo, hi].into_iter(), log, 0.0, 1.0);
            let extent = scale.extent();
            assert!(extent.ticks.len() >= 3, "{lo} {hi}: {:?}", extent.ticks);
            for t in &extent.ticks {
                let read: f64 = t.label.parse().unwrap();
                assert!((read - t.value).abs() <= 1e-9 * t.value.abs().max(1e-300), "{lo} {hi}: {t:?}");
            }
        }
    }

    #[test]
    fn an_axis_of_rounding_noise_spans_a_round_range_around_zero() {
        let noise = Scale::new([-1.671e-12 - 1.975e-12, -1.671e-12 + 1.975e-12].into_iter(), false, 0.0, 1.0).extent();
        let [lo, hi] = noise.domain;
        assert!(lo < -0.4 && hi > 0.4, "{lo} {hi}");
        assert!(noise.ticks.iter().any(|t| t.label == "0"), "{:?}", noise.ticks);
        // A small value that is a measurement keeps its own range.
        let [lo, hi] = Scale::new([1e-3, 2e-3].into_iter(), false, 0.0, 1.0).extent().domain;
        assert!(lo > 9e-4 && hi < 2.1e-3, "{lo} {hi}");
    }

    #[test]
    fn a_log_axis_has_round_ticks_at_any_span() {
        let ticks = |lo: f64, hi: f64| Scale::new([lo, hi].into_iter(), true, 0.0, 1.0).ticks().0;
        // Less than a decade: the values' round numbers, printed plainly.
        let narrow = ticks(3.4, 4.2);
        assert!(narrow.len() >= 3 && narrow.iter().all(|v| (3.3..4.3).contains(v)), "{narrow:?}");
        assert_eq!(tick_labels(&narrow, false)[1], "3.6");
        // Two decades: 1, 2 and 5 of each; many: the decades.
        assert_eq!(ticks(0.01, 1.0), vec![0.01, 0.02, 0.05, 0.1, 0.2, 0.5, 1.0]);
        assert_eq!(ticks(1e-3, 10.0), vec![1e-3, 0.01, 0.1, 1.0, 10.0]);
        let log = ticks(0.011, 0.6);
        assert_eq!(tick_labels(&log, true), ["0.01", "0.02", "0.05", "0.1", "0.2", "0.5"]);
        // A decade and a bit (the one-site rates 0.03 to 0.3): the low end is labelled too.
        assert_eq!(ticks(0.0316, 0.316), vec![0.03, 0.05, 0.1, 0.2, 0.3]);
    }
}
