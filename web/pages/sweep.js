// A sweep's page: its progress, its figure (the server's `figure.json`, redrawn as points
// finish), maps, downloads, and every point.

import { getJSON, getNpy, listen, coalesce } from "../api.js";
import { h, fmt, fmtDuration, statusCounts } from "../dom.js";
import * as plots from "../plots.js";
import { cancelButton } from "./list.js";

/** Parameters a sweep may vary, in the order the points table shows them. */
const AXES = ["alpha", "gd", "p", "sigma", "B", "k", "L", "dt"];
const MAPS_SHOWN = 8;

function describe(row) {
  return parameterColumns([row]).map((a) => `${a}=${fmt(row[a])}`).join(", ");
}

/**
 * The parameter columns worth a column: those set on some row. `sigma` is a parameter only under
 * stress control and `gd` only under strain control; otherwise they are results, shown as such.
 */
function parameterColumns(rows) {
  const stress = rows.some((r) => r.control === "stress");
  return AXES.filter((a) => a !== (stress ? "gd" : "sigma") && rows.some((r) => r[a] != null));
}

function pointsTable(rows, points) {
  const progress = new Map(points.map((p) => [p.id, p.progress]));
  const columns = parameterColumns(rows);
  const head = ["point", "status", "progress", ...columns, "seed", "⟨σ⟩ ± stat ± sys", "⟨e1⟩ ± stat ± sys", "converged", "steady from"];
  // Statistical error, then the systematic one (what a run twice as long would change) when stated.
  const sys = (r, s) => (Number.isFinite(r[`${s}_sys`]) ? ` ± ${fmt(r[`${s}_sys`])}` : "");
  const pm = (r, s) => (Number.isFinite(r[s]) ? `${fmt(r[s])} ± ${fmt(r[`${s}_err`])}${sys(r, s)}` : "");
  return h("table", { id: "points" },
    h("thead", {}, h("tr", {}, head.map((t) => h("th", {}, t)))),
    h("tbody", {}, rows.map((r) => h("tr", { "data-point-id": r.point_id },
      h("td", {}, h("a", { href: `/points/${r.point_id}` }, r.point_id)),
      h("td", { class: `status-${r.status}` }, r.status),
      h("td", { class: "num" }, `${Math.round(100 * (r.status === "done" ? 1 : progress.get(r.point_id) ?? 0))}%`),
      columns.map((a) => h("td", { class: "num" }, fmt(r[a]))),
      h("td", { class: "num" }, r.seed),
      h("td", { class: "num" }, pm(r, "sigma")),
      h("td", { class: "num" }, pm(r, "e1")),
      // A point that did not converge is flagged where its numbers are read.
      h("td", { class: r.converged === false ? "form-error" : "" }, r.converged == null ? "" : (r.converged ? "yes" : "no")),
      h("td", { class: "num" }, fmt(r.equilibration_strain ?? r.equilibration_time))))));
}

export async function render(main, id) {
  const title = h("h1", {}, `Sweep ${id}`);
  const status = h("p");
  const progress = h("progress", { max: "1", "aria-label": "progress of the sweep" });
  const pct = h("span");
  const downloads = h("p", { class: "downloads" },
    h("a", { href: `/api/sweeps/${id}/results.csv`, download: `sweep-${id}-results.csv`, "data-download": "csv" }, "results.csv"),
    h("a", { href: `/api/sweeps/${id}/results.json`, download: `sweep-${id}-results.json` }, "results.json"),
    h("a", { href: `/api/sweeps/${id}/fits.csv`, "data-friction": `/api/sweeps/${id}/fits.csv`, download: `sweep-${id}-fits.csv`, "data-download": "fits" }, "fits.csv"),
    h("a", { href: `/api/sweeps/${id}/fits`, "data-friction": `/api/sweeps/${id}/fits`, download: `sweep-${id}-fits.json` }, "fits.json"),
    h("a", { href: `/api/sweeps/${id}/figure.svg`, "data-friction": `/api/sweeps/${id}/figure.svg`, download: `sweep-${id}-figure.svg`, "data-download": "figure" }, "figure.svg"),
    h("a", { href: `/api/sweeps/${id}/figure.json`, "data-friction": `/api/sweeps/${id}/figure.json`, download: `sweep-${id}-figure.json`, "data-download": "figure-json" }, "figure.json"));
  const plotArea = h("div", { class: "plots", id: "plots" });
  const notes = h("div", { class: "figure-notes", id: "figure-notes" });
  // A slip sweep's theory lines take their friction angles from sweeps of the same material, or
  // the paper's: the choice is the fits' and figure's `?friction=`, and the notes say what was used.
  const friction = h("select", { id: "friction", "aria-label": "friction angles of the theory lines" },
    h("option", { value: "matched" }, "friction angles from sweeps of the same B"),
    h("option", { value: "paper" }, "the paper's friction angles (φ = φ0 = 1.1 α)"));
  const frictionRow = h("p", { hidden: "" }, friction);
  const query = () => (frictionRow.hidden ? "" : `?friction=${friction.value}`);
  const withQuery = () => {
    for (const a of downloads.querySelectorAll("[data-friction]")) a.href = `${a.dataset.friction}${query()}`;
  };
  const mapArea = h("div", { class: "maps", id: "maps" });
  const noMaps = h("p", { class: "muted" }, "No maps yet (lattice points list the ones they record in \"maps\").");
  const tableArea = h("div");
  const actions = h("span");
  main.replaceChildren(title, status, h("p", {}, progress, " ", pct, " ", actions), downloads,
    h("h2", {}, "Plots"), frictionRow, plotArea, notes, h("h2", {}, "Maps"), mapArea, h("h2", {}, "Points"), tableArea);

  const maps = new Map();
  const mapNames = new Map();
  /** The figure was fetched after the sweep had finished, so it cannot change any more. */
  let figureFinal = false;
  let cancel = null;
  const refresh = coalesce(async () => {
    const [summary, rows, points] = await Promise.all([
      getJSON(`/api/sweeps/${id}`), getJSON(`/api/sweeps/${id}/results.json`), getJSON(`/api/sweeps/${id}/points`)]);
    const scene = summary.scene;
    title.textContent = `${summary.name || `Sweep ${id}`} — ${scene}`;
    document.title = `${summary.name} · yieldsweep`;
    status.replaceChildren(h("span", { class: `status-${summary.status}`, "data-status": summary.status }, summary.status), " · ", statusCounts(summary.counts),
      summary.eta_seconds === null ? "" : h("span", { class: "eta" }, ` · about ${fmtDuration(summary.eta_seconds)} left`));
    progress.value = summary.counts.progress;
    pct.textContent = `${Math.round(100 * summary.counts.progress)}%`;
    if (!cancel) { cancel = cancelButton(summary, () => refresh()); actions.append(cancel); }
    cancel.disabled = !(summary.status === "queued" || summary.status === "running");
    if (scene === "slip_orientation" && frictionRow.hidden) { frictionRow.hidden = false; withQuery(); }
    if (!figureFinal) {
      figureFinal = summary.status === "done";
      const figure = await getJSON(`/api/sweeps/${id}/figure.json${query()}`);
      plotArea.replaceChildren(...figure.panels.map(plots.panel));
      notes.replaceChildren(...(figure.notes ?? []).map((n) => h("p", { class: "muted" }, n)));
    }
    // Only lattice points have maps; which ones, the point's result says (scenes add their own).
    const mapped = points.filter((p) => p.status === "done" && p.spec?.model !== "one_site").slice(0, MAPS_SHOWN);
    for (const p of mapped) {
      if (!mapNames.has(p.id)) mapNames.set(p.id, (await getJSON(`/api/points/${p.id}`)).result?.maps ?? []);
      for (const name of mapNames.get(p.id)) {
        const key = `${p.id}/${name}`;
        if (maps.has(key)) continue;
        const row = rows.find((r) => r.point_id === p.id) ?? {};
        const map = await getNpy(`/api/points/${p.id}/maps/${name}.npy`);
        maps.set(key, plots.heatmap(map, name, h("span", {}, h("a", { href: `/points/${p.id}` }, `point ${p.id}`), `: ${name}, ${describe(row)}`)));
        mapArea.append(maps.get(key));
      }
    }
    if (maps.size) noMaps.remove(); else mapArea.append(noMaps);
    tableArea.replaceChildren(pointsTable(rows, points));
  }, 1000);
  friction.addEventListener("change", () => { figureFinal = false; withQuery(); refresh(); });
  refresh();
  listen(refresh);
}
