// The sweeps list: every sweep with its scene, tags and note, status counts, a live progress bar,
// the time left (the server's ETA) and a cancel button; a tag filter and a "show archived" toggle
// (both in the address, `/?tag=paper&archived=true`, so a filtered list can be shared), columns
// to sort by, and ticked sweeps compared on /compare. Rows are updated in place on each event (removed when a
// sweep is deleted or filtered out), so keyboard focus stays where it was.

import { getJSON, postJSON, listen, coalesce, report, HttpError } from "../api.js";
import { h, fill, fmtDuration, statusCounts } from "../dom.js";
import { sortable } from "../sorting.js";

const running = (s) => s.status === "queued" || s.status === "running";

/** A cancel button for a sweep; `after` is called with the server's new summary. */
export function cancelButton(sweep, after) {
  return h("button", {
    type: "button", "data-action": "cancel", disabled: !running(sweep), "aria-label": `Cancel sweep ${sweep.id} (${sweep.name})`,
    onclick: async (e) => {
      const button = e.target;
      button.disabled = true;
      try {
        after(await postJSON(`/api/sweeps/${sweep.id}/cancel`, {}));
      } catch (err) {
        button.disabled = false;
        // A 401 is said at the token field already.
        if (!(err instanceof HttpError && err.status === 401)) report(err);
      }
    },
  }, "Cancel");
}

/** A sweep's tags as chips; clicking one filters the list by it (when `pick` is given). */
export function tagChips(tags, pick) {
  return tags.map((t) => (pick
    ? h("button", { type: "button", class: "tag", "data-tag": t, title: `show only sweeps tagged ${t}`, onclick: () => pick(t) }, t)
    : h("span", { class: "tag", "data-tag": t }, t)));
}

/** The row of one sweep, and how to bring it up to date. */
function sweepRow(s, refresh, pick, picked) {
  const cells = { status: h("td"), counts: h("td"), progress: h("progress", { max: "1", "aria-label": `progress of sweep ${s.id}` }), pct: h("span"), eta: h("td", { class: "num eta" }), about: h("div", { class: "about" }) };
  const scene = h("td", {}, s.scene);
  const button = cancelButton(s, refresh);
  const check = h("input", { type: "checkbox", "data-compare": s.id, "aria-label": `compare sweep ${s.id}`, onchange: picked });
  const tr = h("tr", { "data-sweep-id": s.id },
    h("td", {}, check),
    h("td", { class: "num" }, s.id),
    h("td", {}, h("a", { href: `/sweeps/${s.id}` }, s.name || `sweep ${s.id}`), cells.about),
    scene, cells.status, cells.counts,
    h("td", {}, cells.progress, " ", cells.pct), cells.eta,
    h("td", {}, button));
  const update = (s) => {
    tr.dataset.status = s.status;
    tr.classList.toggle("archived", s.archived_at != null);
    cells.status.className = `status-${s.status}`;
    cells.status.textContent = s.archived_at != null ? `${s.status} · archived` : s.status;
    fill(cells.counts, statusCounts(s.counts));
    cells.progress.value = s.counts.progress;
    cells.pct.textContent = `${Math.round(100 * s.counts.progress)}%`;
    cells.eta.textContent = fmtDuration(s.eta_seconds);
    const note = s.note.split("\n")[0];
    fill(cells.about, ...tagChips(s.tags, pick),
      note ? h("span", { class: "note muted", title: s.note }, note.length > 80 ? `${note.slice(0, 80)}…` : note) : null);
    if (!running(s)) button.disabled = true;
  };
  update(s);
  return { tr, update, check };
}

export async function render(main) {
  const body = h("tbody");
  const empty = h("tr", {}, h("td", { colspan: 9, class: "muted" }, "No sweep here."));
  const address = new URLSearchParams(location.search);
  const tag = h("input", { type: "search", id: "tag-filter", placeholder: "tag", "aria-label": "show only sweeps with this tag", size: 14, value: address.get("tag") ?? "" });
  const archived = h("input", { type: "checkbox", id: "show-archived", checked: address.get("archived") === "true" });
  const filterError = h("span", { class: "form-error", id: "filter-error" });
  const compare = h("button", { type: "button", id: "compare", disabled: true, title: "overlay two or more ticked sweeps" }, "Compare");
  fill(main, 
    h("h1", {}, "Sweeps"),
    h("p", { class: "filters" }, h("a", { class: "button", href: "/submit" }, "New sweep"),
      h("label", {}, "tag ", tag), h("label", {}, archived, " show archived"), compare, filterError),
    h("div", { class: "table" }, h("table", { id: "sweeps" },
      h("thead", {}, h("tr", {}, ["", "#", "name", "scene", "status", "points", "progress", "time left", ""].map((t) => h("th", {}, t)))),
      body)));
  const applyView = sortable(main.querySelector("#sweeps"), "sweeps");
  const rows = new Map();
  const ticked = () => [...rows].filter(([, r]) => r.check.checked).map(([id]) => id).sort((a, b) => a - b);
  const picked = () => { compare.disabled = ticked().length < 2; };
  compare.addEventListener("click", () => { location.href = `/compare?sweeps=${ticked().join(",")}`; });
  const refresh = coalesce(async () => {
    const query = new URLSearchParams({ archived: archived.checked ? "true" : "false" });
    if (tag.value.trim()) query.set("tag", tag.value.trim());
    const here = new URLSearchParams(location.search);
    for (const [name, value] of [["tag", tag.value.trim()], ["archived", archived.checked ? "true" : ""]]) {
      if (value) here.set(name, value); else here.delete(name);
    }
    history.replaceState(null, "", `${location.pathname}${here.size ? `?${here}` : ""}`);
    let sweeps;
    try {
      sweeps = await getJSON(`/api/sweeps?${query}`);
      filterError.textContent = "";
    } catch (e) {
      if (!(e instanceof HttpError && e.status === 400)) throw e;
      filterError.textContent = e.message;
      sweeps = [];
    }
    const shown = new Set(sweeps.map((s) => s.id));
    for (const [id, row] of rows) if (!shown.has(id)) { row.tr.remove(); rows.delete(id); }
    for (const s of sweeps) {
      if (!rows.has(s.id)) {
        rows.set(s.id, sweepRow(s, () => refresh(), (t) => { tag.value = t; refresh(); }, picked));
        // Newest first: before the first row of an older sweep.
        const older = [...body.children].find((tr) => Number(tr.dataset.sweepId) < s.id);
        body.insertBefore(rows.get(s.id).tr, older ?? null);
      }
      rows.get(s.id).update(s);
    }
    picked();
    if (sweeps.length) empty.remove(); else body.append(empty);
    applyView();
  }, 400);
  tag.addEventListener("input", refresh);
  archived.addEventListener("change", refresh);
  refresh();
  listen(refresh);
}
