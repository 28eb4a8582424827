// A point's page: its parameters, status and progress, its results and what made them (build,
// machine, run), its time series (partial while it runs) and its maps.

import { getJSON, getCSV, getNpy, listen, coalesce } from "../api.js";
import { h, fill, fmt, pm, progressBar, statusText } from "../dom.js";
import * as plots from "../plots.js";

const SERIES_SHOWN = ["stress", "e1", "energy", "plastic_events"];

/** How the run reached its steady state, as definition rows. */
function convergenceRows(c) {
  if (!c) return [];
  const span = (v) => `${fmt(v)} (${c.unit})`;
  return [
    ["converged", c.converged ? "yes" : "no"],
    ["steady from", span(c.equilibration)],
    ["averaged over", `${fmt(c.window[0])} to ${fmt(c.window[1])} (${c.unit})`],
    ["replicas", c.replicas],
    ["targets met", c.target_met === null || c.target_met === undefined ? "no targets" : (c.target_met ? "yes" : "no")],
    ["stopped", c.stopped === "budget" ? `budget spent (max ${span(c.budget)})` : c.stopped],
    ["another seed stops elsewhere", c.stop_chance != null ? `${fmt(100 * c.stop_chance)} % (in the errors)` : "—"],
  ];
}

/**
 * A scalar as `value ± error`, with the correlation behind the error when it has one, and the
 * systematic error (what a run twice as long would move it by) apart from the statistical one.
 */
function scalarText(s, unit) {
  const sys = s.systematic != null ? ` ± ${fmt(s.systematic)} (ageing)` : "";
  const tau = s.tau != null ? ` (τ = ${fmt(s.tau)} ${unit}, ${fmt(s.n_eff)} independent samples)` : "";
  return `${pm(s.value, s.error ?? NaN)}${sys}${tau}`;
}

/** Where a point of a chain started, what continued it, what it extends. */
function chainLinks(point) {
  const link = (n) => h("a", { href: `/points/${n}` }, n);
  const parts = [];
  if (point.after_point != null) parts.push("starts from the end state of point ", link(point.after_point));
  if (point.next_points?.length) parts.push(parts.length ? " · " : "", "continued by point ", point.next_points.map(link));
  if (point.extends_point != null) parts.push(parts.length ? " · " : "", "extends point ", link(point.extends_point));
  return parts.length ? h("p", { class: "muted chain" }, ...parts) : "";
}

/** Which build and machine made the result, and what its run took. */
function madeBy(p) {
  if (!p) return h("p", { class: "muted", id: "made-by" }, "Made before workers sent where their results come from.");
  const dirty = p.git_dirty ? " (with modified sources)" : "";
  const rows = [
    ["commit", `${p.git_commit}${dirty}`],
    ["build", `${p.build_profile}, opt-level ${p.opt_level}`],
    ["CPU", `${p.cpu_model} (kernels: ${p.isa})`],
    ["host", p.host],
    ["wall time", `${fmt(p.wall_seconds)} s`],
    ["site-steps", fmt(p.site_steps)],
    ["finished", new Date(p.finished_at).toISOString()],
  ];
  return h("div", { class: "table" }, h("table", { id: "made-by" }, h("tbody", {}, rows.map(([k, v]) => h("tr", {}, h("th", {}, k), h("td", {}, v))))));
}

/**
 * How a running point's earlier leases ended and how its lease now began: from a snapshot, its
 * progress goes on; without one it started again from 0 (said here, as the bar then moved back).
 */
function leaseHistory(point) {
  const ended = (point.leases ?? []).filter((l) => l.ending !== "finished").length;
  if (!ended || point.status !== "leased") return "";
  const resumed = Math.min(point.resumes ?? 0, ended);
  const afresh = ended - resumed;
  const parts = [];
  if (resumed) parts.push(`resumed from a snapshot ${resumed === 1 ? "once" : `${resumed} times`}`);
  if (afresh) parts.push(`restarted from its start ${afresh === 1 ? "once" : `${afresh} times`} (no snapshot)`);
  return h("span", { class: "lease-history" }, ` · ${ended} earlier lease${ended === 1 ? "" : "s"} ended; ${parts.join(", ")}`);
}

function definitions(entries) {
  return h("dl", { class: "params" }, entries.flatMap(([k, v]) => [h("dt", {}, k), h("dd", {}, typeof v === "object" ? JSON.stringify(v) : fmt(v))]));
}

export async function render(main, id) {
  const head = h("div");
  const results = h("div");
  const seriesArea = h("div", { class: "series", id: "series" });
  const mapArea = h("div", { class: "maps", id: "maps" });
  fill(main, head, h("div", { class: "columns" }, results, h("div", {}, h("h2", {}, "Time series"), seriesArea)),
    h("h2", {}, "Maps"), mapArea);
  let mapsDrawn = false;
  const refresh = coalesce(async () => {
    const point = await getJSON(`/api/points/${id}`);
    const spec = point.result?.spec ?? point.spec;
    fill(head, 
      h("h1", {}, `Point ${id}`),
      h("p", {}, h("span", { class: `status-${point.status}`, "data-status": point.status }, statusText(point.status)),
        point.phase ? ` · ${point.phase}` : "", point.attempts ? ` · ${point.attempts} earlier attempt${point.attempts === 1 ? "" : "s"} expired or failed` : "",
        leaseHistory(point), " · ",
        progressBar(point.status === "done" ? 1 : point.progress, `progress of point ${id}`),
        point.sweeps?.length ? h("span", {}, " · sweep ", point.sweeps.map((s) => h("a", { href: `/sweeps/${s}` }, s))) : ""),
      chainLinks(point),
      point.last_error ? h("p", { class: "form-error" }, point.last_error) : "");
    const scalars = point.result?.scalars ?? [];
    fill(results, 
      h("h2", {}, "Parameters"), definitions(Object.entries(spec)),
      h("h2", {}, "Results"),
      point.result
        ? definitions([...scalars.map((s) => [s.name, scalarText(s, point.result.convergence?.unit ?? "strain")]),
          ...convergenceRows(point.result.convergence),
          ["seed", point.result.seed], ["solver_version", point.result.solver_version], ["steps", point.result.steps]])
        : h("p", { class: "muted" }, "Not finished yet."),
      ...(point.result?.warnings ?? []).map((w) => h("p", { class: "muted" }, `warning: ${w}`)),
      ...(point.result ? [h("h2", {}, "Made by"), madeBy(point.provenance)] : []),
      h("p", { class: "downloads" }, h("a", { href: `/api/points/${id}/series.csv`, download: `point-${id}-series.csv` }, "series.csv"),
        point.state ? [" · ", h("a", { href: point.state.url, download: `point-${id}-state.npz` }, "final state (npz)")] : ""));
    const series = await getCSV(`/api/points/${id}/series.csv`);
    const x = spec.control === "stress" ? "t" : "strain";
    // The annealed scene's series is its loading; its convergence is the preparation's.
    const steady = spec.scene === "annealed" ? null : point.result?.convergence;
    // A column that never changes (no plastic event in a short elastic run), or only by rounding
    // noise around zero (e1 at alpha = 0), is said, not drawn.
    const constant = (y) => series.every((r) => r[y] === series[0][y]);
    const said = (y) => (constant(y) ? `${y}: ${fmt(series[0][y])} throughout`
      : plots.noise(series.map((r) => r[y])) ? `${y}: 0 throughout (below 1e-6: rounding noise)` : null);
    fill(seriesArea, ...(series.length
      ? SERIES_SHOWN.map((y) => (said(y) ? h("p", { class: "muted" }, said(y)) : plots.seriesPlot(series, x, y, steady)))
      : [h("p", { class: "muted" }, point.status === "done" ? "This point kept no series." : "No series rows yet.")]));
    if (point.status === "done" && !mapsDrawn) {
      mapsDrawn = true;
      const names = point.result?.maps ?? [];
      for (const name of names) {
        mapArea.append(plots.heatmap(await getNpy(`/api/points/${id}/maps/${name}.npy`), name, `${name}, L = ${spec.L}`));
      }
      if (!names.length) mapArea.append(h("p", { class: "muted" }, "This point records no maps."));
    }
  }, 1000);
  refresh();
  listen((e) => { if (e.point_id === Number(id)) refresh(); });
}
