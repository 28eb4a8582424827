// Every plot of the dashboard, built with Observable Plot (vendored, global `Plot`).
//
// A sweep's plots are the panels of `GET /api/sweeps/{id}/figure.json`, drawn as the server
// computed them (the data, fits and theory lines, colours, axis ranges and ticks): nothing here
// knows a scene or a formula. A panel is `{id, title, x, y, layers}`; an axis `{label, log,
// domain, ticks: [{value, label}]}`; a layer `{kind: "points", label, color, points: [{x, y,
// error, point_id}]}` or `{kind: "line", label, color, dashed, points: [[x, y]]}`.
// A point's own plots draw its series rows (`t,strain,stress,e1,e3,energy,plastic_events`) and
// maps `{l, values}` with `values[x * l + y]`.
//
// Plots are drawn at the width they are shown at (never scaled down), with type of 13 px, so a
// phone shows the same size of tick labels as a laptop.

import { h, fmt } from "./dom.js";

const WIDTH = 560;
const HEIGHT = 340;
/** The goal's plot has a row of its own: wider, so that rounds close together stay apart. */
const GOAL_WIDTH = 900;
const TYPE = { fontSize: "13px" };
/** Below this magnitude a series is rounding noise around zero (as the figure crate's `NOISE`). */
const NOISE = 1e-6;

/** The width a plot of at most `most` px gets on this screen: the page's, less its margins. */
const fitted = (most) => Math.max(240, Math.min(most, document.documentElement.clientWidth - 72));

/**
 * Plot's options for figure axis `name` (`x`, `y`; `options` for its axis): its scale, range and
 * the server's ticks and their labels, and the marks that draw it. A tick the server did not give
 * is not drawn (Plot's own log ticks label some and leave others bare); the labels are the
 * server's, which print each value to the precision it needs. A log axis is drawn by its own
 * marks with the labels as their text: given a tick format, d3's log scale blanks the labels it
 * finds too dense (the 5s of a 1-2-5 axis over two decades).
 */
function axis(name, { label, log, domain, ticks }, options = {}) {
  const labels = new Map(ticks.map((t) => [t.value, t.label]));
  const values = ticks.map((t) => t.value);
  const text = (v) => labels.get(v) ?? "";
  if (!log) return { scale: { type: "linear", label, domain, ticks: values, tickFormat: text, ...options }, marks: [] };
  const [grid, drawn] = name === "x" ? [Plot.gridX, Plot.axisX] : [Plot.gridY, Plot.axisY];
  return { scale: { type: "log", label, domain, axis: null }, marks: [grid({ ticks: values }), drawn({ ticks: values, text, label, ...options })] };
}

/** `v` printed to `step` (the ticks' spacing): `1.5e-11`, `0.25`, `3`. As the figure crate's. */
function tickLabel(v, step, size) {
  if (v === 0) return "0";
  const digit = (x) => Math.floor(Math.log10(x));
  const exact = (scale) => {
    const first = -digit(step);
    for (let d = first; d < first + 4; d++) {
      const r = (step / scale) * 10 ** d;
      if (Math.abs(r - Math.round(r)) < 1e-6 * r) return d;
    }
    return -digit(step / scale);
  };
  if (size < 1e-3 || size >= 1e4) {
    const scale = 10 ** digit(size);
    return v.toExponential(Math.max(0, exact(scale))).replace(/\.?0+e/, "e").replace("e+", "e");
  }
  return String(Number(v.toFixed(Math.max(0, exact(1)))));
}

/** A linear axis over `values` with round ticks labelled to their spacing, and the margin they need. */
function seriesAxis(values, label) {
  const [lo, hi] = d3.extent(values);
  const ticks = d3.ticks(lo, hi, 5);
  const step = ticks.length > 1 ? ticks[1] - ticks[0] : Math.abs(ticks[0] ?? 1) || 1;
  const size = Math.max(...ticks.map(Math.abs));
  const labels = ticks.map((t) => tickLabel(t, step, size));
  return { axis: { label, ticks, tickFormat: (v, i) => labels[i] ?? tickLabel(v, step, size) }, width: Math.max(...labels.map((l) => l.length)) };
}

/** What an axis can show: finite, and positive on a log scale. */
const shown = (log) => (v) => Number.isFinite(v) && (!log || v > 0);

/** A layer's marks: a line, or dots (linked to their point, with a tip) and their error bars. */
function marks(layer, logX, logY) {
  const [okX, okY] = [shown(logX), shown(logY)];
  if (layer.kind === "line") {
    const points = layer.points.filter(([x, y]) => okX(x) && okY(y));
    return [Plot.line(points, { x: (p) => p[0], y: (p) => p[1], stroke: layer.color, strokeWidth: 1.6, strokeDasharray: layer.dashed ? "6,4" : null })];
  }
  const points = layer.points.filter((p) => okX(p.x) && okY(p.y));
  // A bar of `e` (the statistical error, or the total with the systematic one): thick for the
  // first, thin and as long as the second behind it.
  const bar = (e, strokeWidth) => Plot.ruleX(points.filter((p) => p[e] > 0), {
    x: "x", y1: (p) => (logY && p.y - p[e] <= 0 ? p.y / 10 : p.y - p[e]), y2: (p) => p.y + p[e], stroke: layer.color, strokeWidth,
  });
  return [
    bar("total", 1),
    bar("error", 2.5),
    Plot.dot(points, {
      x: "x", y: "y", fill: layer.color, r: 3.5, tip: true,
      href: (p) => (p.point_id == null ? null : `/points/${p.point_id}`),
      channels: { series: { value: () => layer.label, label: "" }, "± stat": "error", "± total": "total", point: "point_id" },
    }),
  ];
}

/** The legend: each layer's label beside a dot or a (dashed) line in its colour. */
function legend(layers) {
  return h("ul", { class: "legend" }, layers.map((l) => h("li", {},
    h("span", { class: l.kind === "line" ? `swatch-line${l.dashed ? " dashed" : ""}` : "swatch-dot", style: `--c: ${l.color}` }),
    l.label)));
}

/** A plot (with what goes beside it) as a figure named `kind`, with its caption. */
function figure(kind, plot, caption) {
  return h("figure", { "data-plot": kind }, plot, caption ? h("figcaption", {}, caption) : null);
}

/** A panel of `figure.json` drawn at most `most` px wide, with `extra` marks over its layers. */
function panelPlot(p, extra = [], most = WIDTH) {
  const longest = (a) => Math.max(...a.ticks.map((t) => t.label.length), 1);
  const [x, y] = [axis("x", p.x), axis("y", p.y, { labelAnchor: "top" })];
  // An x tick near either end has half its label beside the plot: the margins hold it.
  return Plot.plot({
    width: fitted(most), height: HEIGHT, grid: true, style: TYPE, marginBottom: 40,
    marginLeft: Math.max(16 + 8 * longest(p.y), 4 + 4.5 * longest(p.x)), marginRight: Math.max(20, 4 + 4.5 * longest(p.x)),
    x: x.scale, y: y.scale,
    marks: [...x.marks, ...y.marks, ...p.layers.flatMap((l) => marks(l, p.x.log, p.y.log)), ...extra],
  });
}

/** One panel of a sweep's figure, with its legend and a caption saying what is drawn. */
export function panel(p) {
  const plot = panelPlot(p);
  const dots = p.layers.filter((l) => l.kind === "points");
  const n = dots.reduce((sum, l) => sum + l.points.length, 0);
  const dashed = p.layers.filter((l) => l.kind === "line" && l.dashed).map((l) => l.label);
  const some = (field) => dots.some((l) => l.points.some((m) => m[field] > 0));
  const bars = some("error") ? `bars: ±1 standard error${some("total") ? " (thick), with the systematic error (thin)" : ""}` : null;
  const notes = [`${n} points`, bars, dashed.length ? `dashed: ${dashed.join("; ")}` : null];
  return figure(p.id, [plot, legend(p.layers)], `${p.title}: ${notes.filter(Boolean).join("; ")}.`);
}

/**
 * A goal sweep's error against core-hours (`GET /api/sweeps/{id}/goal`: its `panel`, drawn as
 * any panel), with a dotted grey rule where each round after the first began, labelled with its
 * number (`rounds[].core_hours`).
 */
export function goalPanel(view) {
  const [lo, hi] = view.panel.x.domain;
  const starts = view.rounds.filter((r) => r.number > 1 && r.core_hours != null && r.core_hours >= lo && r.core_hours <= hi);
  const plot = panelPlot(view.panel, [
    Plot.ruleX(starts, { x: "core_hours", stroke: "#777", strokeDasharray: "2,3" }),
    // Staggered down three lines, so that the labels of rounds close together do not overlap.
    ...[0, 1, 2].map((line) => Plot.text(starts.filter((r) => r.number % 3 === (line + 2) % 3), {
      x: "core_hours", frameAnchor: "top", dy: 4 + 15 * line, dx: 3, textAnchor: "start", fill: "#555", text: (r) => `round ${r.number}` })),
  ], GOAL_WIDTH);
  const groups = view.groups.length > 1 ? ", one colour per alpha group" : "";
  const caption = `${view.panel.title}: the stated error (solid) and the error the goal asks for (dashed)${groups}, each held until it next changed; dotted: where a round began.`;
  return figure("goal", [plot, legend(view.panel.layers)], caption);
}

/**
 * One time-series column against strain (strain control) or time (stress control). With the
 * point's `convergence`, the averaged part is shaded and the detected start of the steady state
 * marked (a dashed red line; solid when the run converged).
 */
export function seriesPlot(series, x, y, convergence) {
  const marks = [];
  if (convergence) {
    const [from, to] = convergence.window;
    marks.push(Plot.rectX([{ from, to }], { x1: "from", x2: "to", fill: "#2c5d9e", fillOpacity: 0.08 }));
    marks.push(Plot.ruleX([convergence.equilibration], {
      stroke: "#c0392b", strokeWidth: 1.5, strokeDasharray: convergence.converged ? null : "4,3",
    }));
  }
  marks.push(Plot.line(series, { x, y, stroke: "#2c5d9e" }));
  const xs = seriesAxis(series.map((r) => r[x]), x);
  const ys = seriesAxis(series.map((r) => r[y]), y);
  const plot = Plot.plot({
    width: fitted(380), height: 240, grid: true, style: TYPE, marginLeft: 14 + 8 * ys.width, marginRight: 4 * xs.width, marginBottom: 40,
    x: xs.axis, y: { ...ys.axis, labelAnchor: "top" }, marks,
  });
  const caption = convergence && y === "stress"
    ? `Steady from ${x} ${fmt(convergence.equilibration)} (red${convergence.converged ? "" : ", dashed: not converged"}); shaded: averaged.`
    : null;
  return figure(`series-${y}`, plot, caption);
}

/** What each map shows, short enough for its colour bar. */
const MAP_LABELS = {
  accumulated_e2: "shear e2 ÷ imposed shear", e1: "volume e1 (0 = unchanged)", activity: "basin jumps per site",
  e1_change: "change of e1 over the loading", window_a: "shear rate in window A ÷ imposed",
  window_b: "shear rate in window B ÷ imposed", window_c: "shear rate in window C ÷ imposed",
};

/** What a map relative to the imposed shear means, said under it. */
const RELATIVE = "1 = a site that sheared as the whole sample did, 0 = one that stood still";
const RELATIVE_MAPS = new Set(["accumulated_e2", "window_a", "window_b", "window_c"]);

/** Maps of a signed quantity, drawn blue-white-red centred at 0 (as `server/src/colormap.rs`). */
const DIVERGING = new Set(["e1", "e1_change"]);

/**
 * A map as a raster with its colour bar over the map's whole range (viridis), or centred at 0
 * for a signed quantity (red-blue); x to the right, y up (axis 0 = x).
 */
export function heatmap({ l, values }, name, caption) {
  const rows = new Array(l * l);
  for (let x = 0; x < l; x++) for (let y = 0; y < l; y++) rows[y * l + x] = values[x * l + y];
  const [lo, hi] = d3.extent(values);
  const m = Math.max(Math.abs(lo), Math.abs(hi)) || 1;
  const color = DIVERGING.has(name)
    ? { type: "diverging", scheme: "rdbu", reverse: true, pivot: 0, domain: [-m, m] }
    : { scheme: "viridis", domain: lo < hi ? [lo, hi] : [lo - 0.5, hi + 0.5] };
  const side = fitted(300);
  const plot = Plot.plot({
    width: side, height: side, marginLeft: 40, marginBottom: 36, aspectRatio: 1, style: TYPE,
    x: { domain: [0, l], label: "x" }, y: { domain: [0, l], label: "y" },
    color: { ...color, legend: true, label: MAP_LABELS[name] ?? name, width: side - 20, style: TYPE },
    marks: [Plot.raster(rows, { width: l, height: l, imageRendering: "pixelated" }), Plot.frame()],
  });
  return h("figure", { "data-map": name }, plot, h("figcaption", {}, caption, RELATIVE_MAPS.has(name) ? ` (${RELATIVE})` : null));
}

/** Whether every value of a series is rounding noise around zero (`<e1>` at alpha = 0). */
export const noise = (values) => values.every((v) => Math.abs(v) < NOISE);
