// Every plot of the dashboard, built with Observable Plot (vendored, global `Plot`).
//
// Inputs are the rows of `GET /api/sweeps/{id}/results.json` (one per point: parameters,
// `status`, each scalar `NAME` and `NAME_err`), series rows (`t,strain,stress,e1,e3,energy,
// plastic_events`), maps `{l, values}` with `values[x * l + y]`, and the sweep's fits when the
// server has them: the core's `FitRow`s (`core/src/analysis/sweep.rs`), `{fit, alpha, name,
// value, error, points}`. A plot whose fit rows are missing draws the data alone and says so.

import { h, fmt } from "./dom.js";

const WIDTH = 560;
const HEIGHT = 340;
const ALPHA_COLOURS = { type: "ordinal", scheme: "tableau10", legend: true, label: "α" };

/** The colour key of a value of alpha: the legend names the variable (`α = 0.2`). */
const alphaKey = (alpha) => `α = ${fmt(alpha ?? 0)}`;

/** A log axis with plain tick labels (0.95, not Plot's SI `950m`). */
const logAxis = (label) => ({ type: "log", label, tickFormat: (v) => String(Number(v.toPrecision(3))) });

/** The done rows that have every named column as a finite number, with `alphaKey` for colour. */
export function usable(rows, ...columns) {
  return rows
    .filter((r) => r.status === "done" && columns.every((c) => Number.isFinite(r[c])))
    .map((r) => ({ ...r, alphaKey: alphaKey(r.alpha) }));
}

function figure(kind, plot, caption) {
  return h("figure", { "data-plot": kind }, plot, caption ? h("figcaption", {}, caption) : null);
}

/**
 * Vertical error bars `y ± y_err`, clipped above zero when the axis is logarithmic, coloured by
 * alpha unless `colour` is given.
 */
function errorBars(data, x, y, log, colour = "alphaKey") {
  const low = (d) => d[y] - (d[`${y}_err`] ?? 0);
  return Plot.ruleX(data.filter((d) => Number.isFinite(d[`${y}_err`])), {
    x, y1: (d) => (log && low(d) <= 0 ? d[y] / 10 : low(d)), y2: (d) => d[y] + d[`${y}_err`],
    stroke: colour, strokeWidth: 1.5,
  });
}

function meanLine(data, x, y, colour = "alphaKey") {
  return Plot.line(data, Plot.groupX({ y: "mean" }, { x, y, stroke: colour, sort: x }));
}

/** The fit rows named `fit`, as a Map from alpha to `{name: value}`. */
function fitsByAlpha(fits, ...names) {
  const out = new Map();
  for (const f of fits ?? []) {
    if (!names.includes(f.fit) || f.alpha === null || f.alpha === undefined) continue;
    if (!out.has(f.alpha)) out.set(f.alpha, {});
    out.get(f.alpha)[f.name] = f.value;
  }
  return out;
}

/** The value of the fit row `fit`/`name` that is about no single alpha. */
function fitAcross(fits, fit, name) {
  return (fits ?? []).find((f) => f.fit === fit && f.name === name && (f.alpha === null || f.alpha === undefined))?.value;
}

/** Herschel-Bulkley curves sigma(gd) = sigma_c + (gd / A)^(1/beta), over the measured gd range. */
function hbCurves(fits, gds) {
  const [lo, hi] = d3.extent(gds);
  const out = [];
  for (const [alpha, f] of fitsByAlpha(fits, "herschel_bulkley")) {
    if (![f.sigma_c, f.beta, f.A].every(Number.isFinite)) continue;
    for (const gd of d3.range(41).map((i) => lo * (hi / lo) ** (i / 40))) {
      out.push({ gd, sigma: f.sigma_c + (gd / f.A) ** (1 / f.beta), alphaKey: alphaKey(alpha) });
    }
  }
  return out;
}

/** sigma vs gd on log axes, one colour per alpha, error bars, the Herschel-Bulkley fit. */
export function flowCurve(rows, fits) {
  const data = usable(rows, "gd", "sigma");
  const log = data.every((d) => d.sigma > 0);
  const fit = hbCurves(fits, data.map((d) => d.gd));
  const plot = Plot.plot({
    width: WIDTH, height: HEIGHT, grid: true, color: ALPHA_COLOURS,
    x: logAxis("strain rate γ̇"),
    y: log ? logAxis("stress ⟨σ⟩") : { label: "stress ⟨σ⟩" },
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
    x: logAxis("strain rate γ̇"), y: { label: "volume ⟨e1⟩" },
    marks: [errorBars(data, "gd", "e1", false), meanLine(data, "gd", "e1"),
      Plot.dot(data, { x: "gd", y: "e1", fill: "alphaKey", r: 3.5, tip: true })],
  });
  return figure("volume", plot, `Volume curves, ${data.length} points.`);
}

/** Any scalar against the parameter that varies; one colour per alpha unless alpha is the x axis. */
export function scalarVs(rows, x, scalar) {
  const data = usable(rows, x, scalar);
  const colour = x === "alpha" ? "#2c5d9e" : "alphaKey";
  const plot = Plot.plot({
    width: WIDTH, height: HEIGHT, grid: true, color: x === "alpha" ? undefined : ALPHA_COLOURS,
    x: { label: x }, y: { label: scalar },
    marks: [errorBars(data, x, scalar, false, colour), meanLine(data, x, scalar, colour),
      Plot.dot(data, { x, y: scalar, fill: colour, r: 3.5, tip: true })],
  });
  return figure(`scalar-${scalar}`, plot, `⟨${scalar}⟩ against ${x}, ${data.length} points.`);
}

/**
 * Delta sigma_c = sigma_c(p) - sigma_c(0) vs p per alpha, with the fitted lines (failure envelope,
 * local friction). With the server's fits, sigma_c(0) is the fitted intercept and the line's slope
 * is sin phi; without, sigma_c(0) is the point at p = 0 and the line is a least-squares one.
 */
export function envelope(rows, fits) {
  const data = usable(rows, "p", "sigma");
  const fitted = fitsByAlpha(fits, "envelope", "local_friction");
  const measuredAtZero = d3.rollup(data.filter((d) => d.p === 0), (v) => d3.mean(v, (d) => d.sigma), (d) => d.alpha ?? 0);
  const zero = (alpha) => fitted.get(alpha)?.sigma_c0 ?? measuredAtZero.get(alpha) ?? 0;
  const shifted = data.map((d) => ({ ...d, delta: d.sigma - zero(d.alpha ?? 0) }));
  const [p0, p1] = d3.extent(shifted, (d) => d.p);
  const lines = [...fitted].filter(([, f]) => Number.isFinite(f.sin_phi))
    .flatMap(([alpha, f]) => [p0, p1].map((p) => ({ p, delta: f.sin_phi * p, alphaKey: alphaKey(alpha) })));
  const plot = Plot.plot({
    width: WIDTH, height: HEIGHT, grid: true, color: ALPHA_COLOURS,
    x: { label: "pressure p" }, y: { label: "Δσc = σc(p) − σc(0)" },
    marks: [
      Plot.ruleY([0], { stroke: "#999" }),
      lines.length
        ? Plot.line(lines, { x: "p", y: "delta", stroke: "alphaKey", z: "alphaKey", strokeDasharray: "5,3" })
        : Plot.linearRegressionY(shifted, { x: "p", y: "delta", stroke: "alphaKey", ci: 0 }),
      Plot.dot(shifted, { x: "p", y: "delta", fill: "alphaKey", r: 3.5, tip: true }),
    ],
  });
  const slopes = [...fitted].filter(([, f]) => Number.isFinite(f.sin_phi)).map(([a, f]) => `${fmt(f.sin_phi)} (α=${fmt(a)})`);
  const note = slopes.length
    ? `dashed: the server's fits, slopes sin φ = ${slopes.join(", ")}`
    : "lines: least squares per α (the server's fits not available yet)";
  return figure("envelope", plot, `Envelope σc(p), ${shifted.length} points; ${note}.`);
}

/** The slip angle theta = 45° + delta in degrees, from the scalars the scene reports. */
function slipAngle(r) {
  if (Number.isFinite(r.delta)) return 45 + r.delta;
  if (Number.isFinite(r.theta_plus) && Number.isFinite(r.theta_minus)) return (r.theta_plus - r.theta_minus) / 2;
  return undefined;
}

export function hasSlipAngle(rows) {
  return rows.some((r) => Number.isFinite(slipAngle(r)));
}

const MOHR_COULOMB = "Mohr-Coulomb δ = φ/2";
const KARIMI_BARRAT = "Karimi-Barrat cos 2θ′ = sin φ0 / 2";
const FITTED = "fitted line";

/**
 * theta vs alpha with the Mohr-Coulomb and Karimi-Barrat lines and the fitted line. The server's
 * fits carry the theories' values for the friction angles measured in the model (and say which);
 * without them, the lines use the paper's phi = phi0 = 1.1 alpha and a least-squares fit.
 */
export function slipOrientation(rows, fits) {
  const data = rows.filter((r) => r.status === "done").map((r) => ({ ...r, theta: slipAngle(r), alphaKey: alphaKey(r.alpha) }))
    .filter((r) => Number.isFinite(r.theta) && Number.isFinite(r.alpha));
  const [a0, a1] = d3.extent(data, (d) => d.alpha);
  const deg = 180 / Math.PI;
  const phiPerAlpha = fitAcross(fits, "friction_used", "phi_per_alpha") ?? 1.1;
  const phi0PerAlpha = fitAcross(fits, "friction_used", "phi0_per_alpha") ?? 1.1;
  const theory = d3.range(21).map((i) => a0 + ((a1 - a0) * i) / 20).flatMap((alpha) => [
    { alpha, theta: 45 + (deg * phiPerAlpha * alpha) / 2, line: MOHR_COULOMB },
    { alpha, theta: 90 - (deg * Math.acos(Math.sin(phi0PerAlpha * alpha) / 2)) / 2, line: KARIMI_BARRAT },
  ]);
  const slope = fitAcross(fits, "slip_slope", "ddelta_dalpha_deg");
  const intercept = fitAcross(fits, "slip_slope", "delta_at_alpha0_deg");
  const fitted = Number.isFinite(slope)
    ? [a0, a1].map((alpha) => ({ alpha, theta: 45 + intercept + slope * alpha, line: FITTED }))
    : null;
  const plot = Plot.plot({
    width: WIDTH, height: HEIGHT, grid: true,
    color: { legend: true, domain: [MOHR_COULOMB, KARIMI_BARRAT, FITTED], range: ["#d95f02", "#7570b3", "#1b9e77"] },
    x: { label: "α" }, y: { label: "slip angle θ = 45° + δ (degrees)" },
    marks: [
      Plot.ruleY([45], { stroke: "#999" }),
      Plot.line(theory, { x: "alpha", y: "theta", stroke: "line", strokeDasharray: "6,3" }),
      fitted
        ? Plot.line(fitted, { x: "alpha", y: "theta", stroke: "line" })
        : Plot.linearRegressionY(data, { x: "alpha", y: "theta", stroke: () => FITTED, ci: 0 }),
      Plot.ruleX(data.filter((d) => Number.isFinite(d.delta_err)), { x: "alpha", y1: (d) => d.theta - d.delta_err, y2: (d) => d.theta + d.delta_err }),
      Plot.dot(data, { x: "alpha", y: "theta", fill: "#1d2330", r: 3.5, tip: true }),
    ],
  });
  const source = fitAcross(fits, "friction_used", "phi_per_alpha") === undefined ? "the paper's; no fits yet" : "as the server's fits used them";
  return figure("slip", plot, `Slip orientation, ${data.length} points; theory lines with φ = ${fmt(phiPerAlpha)} α, φ0 = ${
    fmt(phi0PerAlpha)} α (${source}); ${fitted ? `fitted slope ${fmt(slope)}°/α` : "green: least-squares line"}.`);
}

/** Stress-strain curves, one per point (annealed samples: the overshoot). */
export function stressStrain(curves) {
  const data = curves.flatMap(({ row, series }) => series.map((s) => ({ ...s, alphaKey: alphaKey(row.alpha), point: row.point_id })));
  const plot = Plot.plot({
    width: WIDTH, height: HEIGHT, grid: true, color: ALPHA_COLOURS,
    x: { label: "strain" }, y: { label: "stress σ" },
    marks: [Plot.line(data, { x: "strain", y: "stress", stroke: "alphaKey", z: "point" })],
  });
  return figure("stress-strain", plot, `Stress-strain curves of ${curves.length} points.`);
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
