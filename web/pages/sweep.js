// A sweep's page: its progress, tags and note (edited here, with archive and delete), a goal
// sweep's goal and its error against core-hours (`GET /api/sweeps/{id}/goal`), its figure (the
// server's `figure.json`, redrawn as points finish), maps, downloads, and every point.

import { getJSON, getNpy, listen, coalesce, sendJSON, report, HttpError } from "../api.js";
import { h, fill, fmt, fmtDuration, pm, statusCounts, statusText } from "../dom.js";
import * as plots from "../plots.js";
import { sortable, filterField } from "../sorting.js";
import { cancelButton, tagChips } from "./list.js";

const MAPS_SHOWN = 8;

let schema;
/** The server's schema (`/api/schema`), fetched once; again after a failure. */
function serverSchema() {
  schema ??= getJSON("/api/schema").catch((e) => { schema = undefined; throw e; });
  return schema;
}

/**
 * Parameters a sweep may vary, in the order the points table shows them: the point fields the
 * server's schema gives an axis label.
 */
export function sweepAxes() {
  return serverSchema().then((s) => s.point.filter((f) => f.axis_label).map((f) => f.name));
}

/** The column head of each scalar a point reports, by name: its symbol in the schema (`⟨σ⟩`). */
export function scalarSymbols() {
  return serverSchema().then((s) => Object.fromEntries(s.scalars.map((x) => [x.name, x.symbol])));
}

function describe(row, axes) {
  return parameterColumns([row], axes).map((a) => `${a}=${fmt(row[a])}`).join(", ");
}

/**
 * The parameter columns worth a column: those of `axes` set on some row. `sigma` is a parameter
 * only under stress control and `gd` only under strain control; otherwise they are results, shown
 * as such.
 */
export function parameterColumns(rows, axes) {
  const stress = rows.some((r) => r.control === "stress");
  return axes.filter((a) => a !== (stress ? "gd" : "sigma") && rows.some((r) => r[a] != null));
}

/**
 * A goal sweep's goal, as its summary says: the goal, the error reached against the one it must
 * reach, the rounds, the core-hours spent of the budget, and why the planner stopped.
 */
export function goalLine(goal) {
  const [name, wanted] = Object.entries(goal.goal ?? {})[0] ?? ["goal", ""];
  const error = goal.error == null || goal.bound == null
    ? "no fit yet"
    : `error ${fmt(goal.error)} of ${fmt(goal.bound)}${goal.value == null ? "" : ` (value ${fmt(goal.value)})`}`;
  const stop = goal.reason == null ? "planning" : { met: "goal met", budget: "stopped: budget spent", no_candidate: "stopped: no point would help" }[goal.reason] ?? goal.reason;
  return `Goal ${name} to ${wanted}: ${error} · round ${goal.rounds} · ${fmt(goal.core_hours)} of ${fmt(goal.budget_core_hours)} core-hours · ${stop}`;
}

function pointsTable(rows, points, axes, symbols) {
  const progress = new Map(points.map((p) => [p.id, p.progress]));
  // A goal sweep's points: the round that chose each, and why.
  const chosen = new Map(points.filter((p) => p.round != null).map((p) => [p.id, p]));
  const columns = parameterColumns(rows, axes);
  const head = ["point", "status", "progress", ...(chosen.size ? ["round", "why"] : []), ...columns, "seed", `${symbols.sigma} ± stat ± sys`, `${symbols.e1} ± stat ± sys`, "converged", "steady from"];
  // Statistical error, then the systematic one (what a run twice as long would change) when stated.
  const sys = (r, s) => (Number.isFinite(r[`${s}_sys`]) ? ` ± ${fmt(r[`${s}_sys`])}` : "");
  const value = (r, s) => (Number.isFinite(r[s]) ? `${pm(r[s], r[`${s}_err`])}${sys(r, s)}` : "");
  return h("div", { class: "table" }, h("table", { id: "points" },
    h("thead", {}, h("tr", {}, head.map((t) => h("th", {}, t)))),
    h("tbody", {}, rows.map((r) => h("tr", { "data-point-id": r.point_id },
      h("td", {}, h("a", { href: `/points/${r.point_id}` }, r.point_id)),
      h("td", { class: `status-${r.status}` }, statusText(r.status)),
      h("td", { class: "num" }, `${Math.round(100 * (r.status === "done" ? 1 : progress.get(r.point_id) ?? 0))}%`),
      chosen.size ? [h("td", { class: "num" }, chosen.get(r.point_id)?.round ?? ""), h("td", {}, chosen.get(r.point_id)?.why ?? "")] : [],
      columns.map((a) => h("td", { class: "num" }, fmt(r[a]))),
      h("td", { class: "num" }, r.seed),
      h("td", { class: "num" }, value(r, "sigma")),
      h("td", { class: "num" }, value(r, "e1")),
      // A point that did not converge is flagged where its numbers are read.
      h("td", { class: r.converged === false ? "form-error" : "" }, r.converged == null ? "" : (r.converged ? "yes" : "no")),
      h("td", { class: "num" }, fmt(r.equilibration_strain ?? r.equilibration_time)))))));
}

/** A request of the sweep's own buttons: a 401 is said at the token field, the rest in the header. */
async function act(button, request) {
  button.disabled = true;
  try {
    return await request();
  } catch (err) {
    if (!(err instanceof HttpError && err.status === 401)) report(err);
    return null;
  } finally {
    button.disabled = false;
  }
}

/**
 * The sweep's tags and note with a form to edit them, and its archive and delete buttons.
 * `show(summary)` brings it up to date; `changed(summary)` is called after an edit.
 */
function lifecycle(id, changed) {
  const about = h("p", { class: "about", id: "about" });
  const tags = h("input", { id: "edit-tags", size: 40, placeholder: "paper, L:64", "aria-describedby": "tags-hint" });
  const note = h("textarea", { id: "edit-note", rows: 3, cols: 60, maxlength: 4096 });
  const error = h("p", { class: "form-error", id: "edit-error" });
  const save = h("button", { type: "submit", "data-action": "save" }, "Save");
  const form = h("form", { id: "edit", onsubmit: async (e) => {
    e.preventDefault();
    error.textContent = "";
    const body = { tags: tags.value.split(/[\s,]+/).filter(Boolean), note: note.value };
    const done = await act(save, () => sendJSON("PATCH", `/api/sweeps/${id}`, body).catch((err) => {
      if (err instanceof HttpError && err.status !== 401) { error.textContent = err.message; return null; }
      throw err;
    }));
    if (done) changed(done);
  } },
  h("div", { class: "row" }, h("label", { for: "edit-tags" }, "tags"), tags,
    h("span", { class: "field-hint", id: "tags-hint" }, "separated by commas or spaces; each 1-40 of A-Z a-z 0-9 _ . : -")),
  h("div", { class: "row" }, h("label", { for: "edit-note" }, "note"), note), save, error);
  let archived = false;
  const archive = h("button", { type: "button", "data-action": "archive", onclick: async () => {
    const done = await act(archive, () => sendJSON("PATCH", `/api/sweeps/${id}`, { archived: !archived }));
    if (done) changed(done);
  } }, "Archive");
  const remove = h("button", { type: "button", "data-action": "delete", onclick: async () => {
    if (!confirm(`Delete sweep ${id}? Its points that no other sweep uses are deleted with it; shared ones stay.`)) return;
    if (await act(remove, () => sendJSON("DELETE", `/api/sweeps/${id}`))) location.href = "/";
  } }, "Delete");
  let filled = false;
  const show = (summary) => {
    archived = summary.archived_at != null;
    archive.textContent = archived ? "Unarchive" : "Archive";
    fill(about, ...tagChips(summary.tags), archived ? h("span", { class: "muted" }, " archived ") : null,
      summary.note ? h("span", { class: "note" }, summary.note) : null);
    if (!filled) { tags.value = summary.tags.join(", "); note.value = summary.note; filled = true; }
  };
  const edit = h("details", { class: "edit" }, h("summary", {}, "Edit tags and note"), form);
  return { about, edit, buttons: [archive, remove], show, refill: () => { filled = false; } };
}

export async function render(main, id) {
  const title = h("h1", {}, `Sweep ${id}`);
  const status = h("p");
  const goal = h("p", { id: "goal", hidden: "" });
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
  // A goal sweep's error against core-hours, above the scene's figure.
  const goalArea = h("div", { class: "plots", id: "goal-plot", hidden: "" });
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
  const noMaps = h("p", { class: "muted" });
  const mapsHeading = h("h2", {}, "Maps");
  const tableArea = h("div");
  let applyView = () => {};
  const filter = filterField("points", "show only the points whose row holds this text", () => applyView());
  const actions = h("span");
  const life = lifecycle(id, (summary) => { life.refill(); life.show(summary); });
  fill(main, title, life.about, status, goal, h("p", {}, progress, " ", pct, " ", actions, " ", ...life.buttons), life.edit, downloads,
    h("h2", {}, "Plots"), frictionRow, goalArea, plotArea, notes, mapsHeading, mapArea, h("h2", {}, "Points"), h("p", { class: "filters" }, filter), tableArea);

  const maps = new Map();
  const mapNames = new Map();
  /** The figure was fetched after the sweep had finished, so it cannot change any more. */
  let figureFinal = false;
  /** Likewise the goal's history, fetched after its planner stopped and its points ended. */
  let goalFinal = false;
  let cancel = null;
  let gone = false;
  const refresh = coalesce(async () => {
    if (gone) return;
    const [summary, rows, points, axes, symbols] = await Promise.all([
      getJSON(`/api/sweeps/${id}`), getJSON(`/api/sweeps/${id}/results.json`), getJSON(`/api/sweeps/${id}/points`), sweepAxes(), scalarSymbols()]);
    const scene = summary.scene;
    title.textContent = `${summary.name || `Sweep ${id}`} — ${scene}`;
    document.title = `${summary.name} · yieldsweep`;
    fill(status, h("span", { class: `status-${summary.status}`, "data-status": summary.status }, summary.status), " · ", statusCounts(summary.counts),
      summary.eta_seconds === null ? "" : h("span", { class: "eta" }, ` · about ${fmtDuration(summary.eta_seconds)} left`));
    goal.hidden = !summary.goal;
    if (summary.goal) goal.textContent = goalLine(summary.goal);
    progress.value = summary.counts.progress;
    pct.textContent = `${Math.round(100 * summary.counts.progress)}%`;
    life.show(summary);
    if (!cancel) { cancel = cancelButton(summary, () => refresh()); actions.append(cancel); }
    cancel.disabled = !(summary.status === "queued" || summary.status === "running");
    if (scene === "slip_orientation" && frictionRow.hidden) { frictionRow.hidden = false; withQuery(); }
    if (summary.goal && !goalFinal) {
      goalFinal = summary.goal.reason != null && summary.status !== "running";
      const view = await getJSON(`/api/sweeps/${id}/goal`);
      goalArea.hidden = false;
      fill(goalArea, view.panel
        ? plots.goalPanel(view)
        : h("p", { class: "muted", id: "goal-plot-empty" }, "The goal's error against core-hours is drawn here once a group's first round has landed and been fitted."));
    }
    if (!figureFinal) {
      figureFinal = summary.status === "done";
      const figure = await getJSON(`/api/sweeps/${id}/figure.json${query()}`);
      fill(plotArea, ...figure.panels.map(plots.panel));
      fill(notes, ...(figure.notes ?? []).map((n) => h("p", { class: "muted" }, n)));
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
        maps.set(key, plots.heatmap(map, name, h("span", {}, h("a", { href: `/points/${p.id}` }, `point ${p.id}`), `: ${name}, ${describe(row, axes)}`)));
        mapArea.append(maps.get(key));
      }
    }
    // One-site points make no maps: their sweep has no maps section. A lattice point records
    // the maps its spec lists (scenes add their own).
    const lattice = points.some((p) => p.spec?.model !== "one_site");
    mapsHeading.hidden = mapArea.hidden = !lattice;
    noMaps.textContent = summary.status === "done" || summary.status === "cancelled"
      ? "No point of this sweep recorded maps (a lattice point records those listed in its \"maps\" field)."
      : "No maps yet: they come as lattice points finish (those listed in a point's \"maps\" field).";
    if (maps.size || !lattice) noMaps.remove(); else mapArea.append(noMaps);
    fill(tableArea, pointsTable(rows, points, axes, symbols));
    applyView = sortable(tableArea.querySelector("table"), "points");
  }, 1000);
  friction.addEventListener("change", () => { figureFinal = false; withQuery(); refresh(); });
  refresh();
  listen((e) => {
    if (e.type === "sweep_changed" && e.deleted && String(e.sweep_id) === String(id)) {
      gone = true;
      fill(main, h("h1", {}, `Sweep ${id} was deleted`), h("p", {}, h("a", { href: "/" }, "All sweeps")));
    } else refresh();
  });
}
