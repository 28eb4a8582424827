// The sweeps list: every sweep with its scene, status counts, a live progress bar, the time left
// (the server's ETA) and a cancel button. Rows are updated in place on each event, so keyboard focus stays where it was.

import { getJSON, postJSON, listen, coalesce, report, HttpError } from "../api.js";
import { h, fmtDuration, statusCounts } from "../dom.js";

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

/** The row of one sweep, and how to bring it up to date. */
function sweepRow(s, refresh) {
  const cells = { status: h("td"), counts: h("td"), progress: h("progress", { max: "1", "aria-label": `progress of sweep ${s.id}` }), pct: h("span"), eta: h("td", { class: "num eta" }) };
  const scene = h("td", {}, s.scene);
  const button = cancelButton(s, refresh);
  const tr = h("tr", { "data-sweep-id": s.id },
    h("td", { class: "num" }, s.id),
    h("td", {}, h("a", { href: `/sweeps/${s.id}` }, s.name || `sweep ${s.id}`)),
    scene, cells.status, cells.counts,
    h("td", {}, cells.progress, " ", cells.pct), cells.eta,
    h("td", {}, button));
  const update = (s) => {
    tr.dataset.status = s.status;
    cells.status.className = `status-${s.status}`;
    cells.status.textContent = s.status;
    cells.counts.replaceChildren(statusCounts(s.counts));
    cells.progress.value = s.counts.progress;
    cells.pct.textContent = `${Math.round(100 * s.counts.progress)}%`;
    cells.eta.textContent = fmtDuration(s.eta_seconds);
    if (!running(s)) button.disabled = true;
  };
  update(s);
  return { tr, update };
}

export async function render(main) {
  const body = h("tbody");
  const empty = h("tr", {}, h("td", { colspan: 8, class: "muted" }, "No sweep yet."));
  main.replaceChildren(
    h("h1", {}, "Sweeps"),
    h("p", {}, h("a", { class: "button", href: "/submit" }, "New sweep")),
    h("table", { id: "sweeps" },
      h("thead", {}, h("tr", {}, ["#", "name", "scene", "status", "points", "progress", "time left", ""].map((t) => h("th", {}, t)))),
      body));
  const rows = new Map();
  const refresh = coalesce(async () => {
    const sweeps = await getJSON("/api/sweeps");
    for (const s of sweeps) {
      if (!rows.has(s.id)) {
        rows.set(s.id, sweepRow(s, () => refresh()));
        body.prepend(rows.get(s.id).tr);
      }
      rows.get(s.id).update(s);
    }
    if (sweeps.length) empty.remove(); else body.append(empty);
  }, 400);
  refresh();
  listen(refresh);
}
