// Every plot of the dashboard, built with Observable Plot (vendored, global `Plot`).
//
// Inputs are the rows of `GET /api/sweeps/{id}/results.json` (one per point: parameters,
// `status`, each scalar `NAME` and `NAME_err`), series rows (`t,strain,stress,e1,e3,energy,
// plastic_events`) and maps `{l, values}` with `values[x * l + y]`. Fits, when the server has
// them (`GET /api/sweeps/{id}/fits`), are read as:
//   herschel_bulkley: [{alpha, sigma_c, beta, A}]   gd = A (sigma - sigma_c)^beta
//   envelope:         [{alpha, slope, intercept}]   Delta sigma_c = slope p + intercept (slope = sin phi)
//   slip_angle:       {slope}                       theta(alpha) slope, degrees per unit alpha
// A missing part is simply not drawn.

import { h, fmt } from "./dom.js";

const WIDTH = 560;
const HEIGHT = 340;
const ALPHA_COLOURS = { type: "ordinal", scheme: "tableau10", legend: true, label: "α" };

/** The done rows that have every named column as a finite number, with `alphaKey` for colour. */
export function usable(rows, ...columns) {
  return rows
    .filter((r) => r.status === "done" && columns.every((c) => Number.isFinite(r[c])))
    .map((r) => ({ ...r, alphaKey: fmt(r.alpha ?? 0) }));
}

function figure(kind, plot, caption) {
  return h("figure", { "data-plot": kind }, plot, caption ? h("figcaption", {}, caption) : null);
}

/** Vertical error bars `y ± y_err`, clipped above zero when the axis is logarithmic. */
function errorBars(data, x, y, log) {
  const low = (d) => d[y] - (d[`${y}_err`] ?? 0);
  return Plot.ruleX(data.filter((d) => Number.isFinite(d[`${y}_err`])), {
    x, y1: (d) => (log && low(d) <= 0 ? d[y] / 10 : low(d)), y2: (d) => d[y] + d[`${y}_err`],
    stroke: "alphaKey", strokeWidth: 1.5,
  });
}

function meanLine(data, x, y) {
  return Plot.line(data, Plot.groupX({ y: "mean" }, { x, y, stroke: "alphaKey", sort: x }));
}

/** Herschel-Bulkley curves sigma(gd) = sigma_c + (gd / A)^(1/beta), over the measured gd range. */
function hbCurves(fits, gds) {
  const [lo, hi] = d3.extent(gds);
  const out = [];
  for (const f of fits ?? []) {
    if (![f.alpha, f.sigma_c, f.beta, f.A].every(Number.isFinite)) continue;
    for (const gd of d3.range(41).map((i) => lo * (hi / lo) ** (i / 40))) {
      out.push({ gd, sigma: f.sigma_c + (gd / f.A) ** (1 / f.beta), alphaKey: fmt(f.alpha) });
    }
  }
  return out;
}

/** sigma vs gd on log axes, one colour per alpha, error bars, the Herschel-Bulkley fit. */
export function flowCurve(rows, fits) {
  const data = usable(rows, "gd", "sigma");
  const log = data.every((d) => d.sigma > 0);
  const fit = hbCurves(fits?.herschel_bulkley, data.map((d) => d.gd));
  const plot = Plot.plot({
    width: WIDTH, height: HEIGHT, grid: true, color: ALPHA_COLOURS,
    x: { type: "log", label: "strain rate γ̇" },
    y: { type: log ? "log" : "linear", label: "stress ⟨σ⟩" },
    marks: [
      errorBars(data, "gd", "sigma", log),
      meanLine(data, "gd", "sigma"),
      Plot.dot(data, { x: "gd", y: "sigma", fill: "alphaKey", r: 3.5, tip: true, channels: { point: "point_id" } }),
      Plot.line(fit, { x: "gd", y: "sigma", stroke: "alphaKey", strokeDasharray: "5,3", z: "alphaKey" }),
    ],
  });
  const note = fit.length ? "dashed: Herschel-Bulkley fit γ̇ = A (σ − σc)^β" : "Herschel-Bulkley fit: not computed by the server yet";
  return figure("flow", plot, `Flow curves, ${data.length} points; bars: ±1 standard error; ${note}.`);
}

/** <e1> vs gd (log x): the volume grows with rate and with alpha. */
export function volumeCurve(rows) {
  const data = usable(rows, "gd", "e1");
  const plot = Plot.plot({
    width: WIDTH, height: HEIGHT, grid: true, color: ALPHA_COLOURS,
    x: { type: "log", label: "strain rate γ̇" }, y: { label: "volume ⟨e1⟩" },
    marks: [errorBars(data, "gd", "e1", false), meanLine(data, "gd", "e1"),
      Plot.dot(data, { x: "gd", y: "e1", fill: "alphaKey", r: 3.5, tip: true })],
  });
  return figure("volume", plot, `Volume curves, ${data.length} points.`);
}

/** Any scalar against the parameter that varies (when no specific plot applies). */
export function scalarVs(rows, x, scalar) {
  const data = usable(rows, x, scalar);
  const plot = Plot.plot({
    width: WIDTH, height: HEIGHT, grid: true, color: x === "alpha" ? undefined : ALPHA_COLOURS,
    x: { label: x }, y: { label: scalar },
    marks: [errorBars(data, x, scalar, false), meanLine(data, x, scalar),
      Plot.dot(data, { x, y: scalar, fill: "alphaKey", r: 3.5, tip: true })],
  });
  return figure(`scalar-${scalar}`, plot, `⟨${scalar}⟩ against ${x}, ${data.length} points.`);
}

/** Delta sigma_c = sigma_c(p) - sigma_c(0) vs p per alpha, with fitted lines (failure envelope). */
export function envelope(rows, fits) {
  const data = usable(rows, "p", "sigma");
  const atZero = d3.rollup(data.filter((d) => d.p === 0), (v) => d3.mean(v, (d) => d.sigma), (d) => d.alphaKey);
  const shifted = data.map((d) => ({ ...d, delta: d.sigma - (atZero.get(d.alphaKey) ?? 0) }));
  const lines = (fits?.envelope ?? []).filter((f) => Number.isFinite(f.slope));
  const [p0, p1] = d3.extent(shifted, (d) => d.p);
  const fitted = lines.flatMap((f) => [p0, p1].map((p) => ({ p, delta: f.slope * p + (f.intercept ?? 0), alphaKey: fmt(f.alpha) })));
  const plot = Plot.plot({
    width: WIDTH, height: HEIGHT, grid: true, color: ALPHA_COLOURS,
    x: { label: "pressure p" }, y: { label: "Δσc = σc(p) − σc(0)" },
    marks: [
      Plot.ruleY([0], { stroke: "#999" }),
      lines.length
        ? Plot.line(fitted, { x: "p", y: "delta", stroke: "alphaKey", strokeDasharray: "5,3" })
        : Plot.linearRegressionY(shifted, { x: "p", y: "delta", stroke: "alphaKey", ci: 0 }),
      Plot.dot(shifted, { x: "p", y: "delta", fill: "alphaKey", r: 3.5, tip: true }),
    ],
  });
  const note = lines.length
    ? `dashed: the server's fits, slopes sin φ = ${lines.map((f) => `${fmt(f.slope)} (α=${fmt(f.alpha)})`).join(", ")}`
    : "lines: least squares per α (the server's fits not available yet)";
  return figure("envelope", plot, `Failure envelope, ${shifted.length} points; ${note}.`);
}

/** The slip angle (theta+ - theta-)/2 in degrees, from the scalars the scene reports. */
function slipAngle(r) {
  if (Number.isFinite(r.theta_plus) && Number.isFinite(r.theta_minus)) return (r.theta_plus - r.theta_minus) / 2;
  if (Number.isFinite(r.delta)) return 45 + r.delta;
  return r.theta;
}

export function hasSlipAngle(rows) {
  return rows.some((r) => Number.isFinite(slipAngle(r)));
}

/**
 * theta vs alpha with Mohr-Coulomb (45° + phi/2) and Karimi-Barrat (cos 2theta' = sin(phi0)/2,
 * deviation 45° - theta') lines, using phi = phi0 = 1.1 alpha (the paper's) unless the fits
 * carry the measured envelope slope.
 */
export function slipOrientation(rows, fits) {
  const data = rows.filter((r) => r.status === "done").map((r) => ({ ...r, theta: slipAngle(r), alphaKey: fmt(r.alpha ?? 0) }))
    .filter((r) => Number.isFinite(r.theta) && Number.isFinite(r.alpha));
  const [a0, a1] = d3.extent(data, (d) => d.alpha);
  const deg = 180 / Math.PI;
  const phi = (alpha) => 1.1 * alpha;
  const theory = d3.range(21).map((i) => a0 + ((a1 - a0) * i) / 20).flatMap((alpha) => [
    { alpha, theta: 45 + (deg * phi(alpha)) / 2, theory: "Mohr-Coulomb 45° + φ/2" },
    { alpha, theta: 45 + 45 - (deg * Math.acos(Math.sin(phi(alpha)) / 2)) / 2, theory: "Karimi-Barrat cos 2θ′ = sin φ0 / 2" },
  ]);
  const slope = fits?.slip_angle?.slope;
  const plot = Plot.plot({
    width: WIDTH, height: HEIGHT, grid: true,
    color: { legend: true, domain: ["Mohr-Coulomb 45° + φ/2", "Karimi-Barrat cos 2θ′ = sin φ0 / 2", "fit"], range: ["#d95f02", "#7570b3", "#1b9e77"] },
    x: { label: "α" }, y: { label: "slip angle θ (degrees)" },
    marks: [
      Plot.ruleY([45], { stroke: "#999" }),
      Plot.line(theory, { x: "alpha", y: "theta", stroke: "theory", strokeDasharray: "6,3" }),
      Plot.linearRegressionY(data, { x: "alpha", y: "theta", stroke: () => "fit", ci: 0 }),
      Plot.dot(data, { x: "alpha", y: "theta", fill: "#1d2330", r: 3.5, tip: true }),
    ],
  });
  return figure("slip", plot, `Slip orientation, ${data.length} points; theory lines with φ = φ0 = 1.1 α (paper)${
    Number.isFinite(slope) ? `; fitted slope ${fmt(slope)}°/α` : "; green: least-squares line"}.`);
}

/** Stress-strain curves, one per point (annealed samples: the overshoot). */
export function stressStrain(curves) {
  const data = curves.flatMap(({ row, series }) => series.map((s) => ({ ...s, alphaKey: fmt(row.alpha ?? 0), point: row.point_id })));
  const plot = Plot.plot({
    width: WIDTH, height: HEIGHT, grid: true, color: ALPHA_COLOURS,
    x: { label: "strain" }, y: { label: "stress σ" },
    marks: [Plot.line(data, { x: "strain", y: "stress", stroke: "alphaKey", z: "point" })],
  });
  return figure("stress-strain", plot, `Stress-strain curves of ${curves.length} points.`);
}

/** One time-series column against strain (strain control) or time (stress control). */
export function seriesPlot(series, x, y) {
  const plot = Plot.plot({
    width: 380, height: 240, grid: true, x: { label: x }, y: { label: y },
    marks: [Plot.line(series, { x, y, stroke: "#2c5d9e" })],
  });
  return figure(`series-${y}`, plot, null);
}

const MAP_LABELS = { accumulated_e2: "accumulated e2 (1 = nominal)", e1: "e1 (volume)", activity: "basin jumps per site" };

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
