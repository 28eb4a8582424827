// Every plot of the dashboard, built with Observable Plot (vendored, global `Plot`).
//
// A sweep's plots are the panels of `GET /api/sweeps/{id}/figure.json`, drawn as the server
// computed them (the data, fits and theory lines, colours, axis ranges and ticks): nothing here
// knows a scene or a formula. A panel is `{id, title, x, y, layers}`; an axis `{label, log,
// domain, ticks: [{value, label}]}`; a layer `{kind: "points", label, color, points: [{x, y,
// error, point_id}]}` or `{kind: "line", label, color, dashed, points: [[x, y]]}`.
// A point's own plots draw its series rows (`t,strain,stress,e1,e3,energy,plastic_events`) and
// maps `{l, values}` with `values[x * l + y]`.

import { h, fmt } from "./dom.js";

const WIDTH = 560;
const HEIGHT = 340;

/** A number as an axis prints it when the server gave no label: 0.95, not Plot's SI `950m`. */
const plain = (v) => String(Number(v.toPrecision(3)));

/** Plot's options for a figure axis: its scale, range and the server's ticks and their labels. */
function axis({ label, log, domain, ticks }) {
  const labels = new Map(ticks.map((t) => [t.value, t.label]));
  return { type: log ? "log" : "linear", label, domain, ticks: ticks.map((t) => t.value), tickFormat: (v) => labels.get(v) ?? plain(v) };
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
  const low = (p) => p.y - p.error;
  return [
    Plot.ruleX(points.filter((p) => p.error > 0), {
      x: "x", y1: (p) => (logY && low(p) <= 0 ? p.y / 10 : low(p)), y2: (p) => p.y + p.error, stroke: layer.color, strokeWidth: 1.5,
    }),
    Plot.dot(points, {
      x: "x", y: "y", fill: layer.color, r: 3.5, tip: true,
      href: (p) => (p.point_id == null ? null : `/points/${p.point_id}`),
      channels: { series: { value: () => layer.label, label: "" }, "±": "error", point: "point_id" },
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

/** One panel of a sweep's figure, with its legend and a caption saying what is drawn. */
export function panel(p) {
  const plot = Plot.plot({
    width: WIDTH, height: HEIGHT, grid: true, x: axis(p.x), y: axis(p.y),
    marks: p.layers.flatMap((l) => marks(l, p.x.log, p.y.log)),
  });
  const dots = p.layers.filter((l) => l.kind === "points");
  const n = dots.reduce((sum, l) => sum + l.points.length, 0);
  const dashed = p.layers.filter((l) => l.kind === "line" && l.dashed).map((l) => l.label);
  const notes = [`${n} points`, dots.some((l) => l.points.some((m) => m.error > 0)) ? "bars: ±1 standard error" : null,
    dashed.length ? `dashed: ${dashed.join("; ")}` : null];
  return figure(p.id, [plot, legend(p.layers)], `${p.title}: ${notes.filter(Boolean).join("; ")}.`);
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
  const plot = Plot.plot({ width: 380, height: 240, grid: true, x: { label: x }, y: { label: y }, marks });
  const caption = convergence && y === "stress"
    ? `Steady from ${x} ${fmt(convergence.equilibration)} (red${convergence.converged ? "" : ", dashed: not converged"}); shaded: averaged.`
    : null;
  return figure(`series-${y}`, plot, caption);
}

const MAP_LABELS = {
  accumulated_e2: "accumulated e2 (1 = nominal)", e1: "e1 (volume)", activity: "basin jumps per site",
  window_a: "strain rate in window A (1 = nominal)", window_b: "strain rate in window B (1 = nominal)",
  window_c: "strain rate in window C (1 = nominal)", e1_change: "change of e1 over the loading",
};

/** A map as a viridis raster with its colour bar; x to the right, y up (axis 0 = x). */
export function heatmap({ l, values }, name, caption) {
  const rows = new Array(l * l);
  for (let x = 0; x < l; x++) for (let y = 0; y < l; y++) rows[y * l + x] = values[x * l + y];
  const plot = Plot.plot({
    width: 300, height: 300, marginLeft: 36, marginBottom: 30, aspectRatio: 1,
    x: { domain: [0, l], label: "x" }, y: { domain: [0, l], label: "y" },
    color: { scheme: "viridis", legend: true, label: MAP_LABELS[name] ?? name, width: 280 },
    marks: [Plot.raster(rows, { width: l, height: l, imageRendering: "pixelated" }), Plot.frame()],
  });
  return h("figure", { "data-map": name }, plot, h("figcaption", {}, caption));
}
