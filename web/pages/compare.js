// Comparing sweeps (`/compare?sweeps=1,2`): the server's overlay of their figures
// (`/api/compare/figure.json`, each sweep in its colour family, drawn as a sweep's figure is) and
// their joined results table (`/api/compare`, with a CSV link), redrawn as points finish.

import { getJSON, listen, coalesce, HttpError } from "../api.js";
import { h, fill, fmt, pm, statusText } from "../dom.js";
import * as plots from "../plots.js";
import { parameterColumns, scalarSymbols, sweepAxes } from "./sweep.js";
import { sortable, filterField } from "../sorting.js";

function table(rows, axes, symbols) {
  const columns = parameterColumns(rows, axes);
  const value = (r, s) => pm(r[s], r[`${s}_err`]);
  return h("div", { class: "table" }, h("table", { id: "compared" },
    h("thead", {}, h("tr", {}, ["sweep", "point", "status", ...columns, "seed", `${symbols.sigma} ± stat`, `${symbols.e1} ± stat`].map((t) => h("th", {}, t)))),
    h("tbody", {}, rows.map((r) => h("tr", { "data-sweep-id": r.sweep_id, "data-point-id": r.point_id },
      h("td", {}, h("a", { href: `/sweeps/${r.sweep_id}` }, `#${r.sweep_id} ${r.sweep_name}`)),
      h("td", {}, h("a", { href: `/points/${r.point_id}` }, r.point_id)),
      h("td", { class: `status-${r.status}` }, statusText(r.status)),
      columns.map((a) => h("td", { class: "num" }, fmt(r[a]))),
      h("td", { class: "num" }, r.seed),
      h("td", { class: "num" }, value(r, "sigma")),
      h("td", { class: "num" }, value(r, "e1")))))));
}

export async function render(main) {
  const ids = new URLSearchParams(location.search).get("sweeps") ?? "";
  const query = `sweeps=${encodeURIComponent(ids)}`;
  const plotArea = h("div", { class: "plots", id: "plots" });
  const tableArea = h("div");
  let applyView = () => {};
  const filter = filterField("points", "show only the points whose row holds this text", () => applyView());
  fill(main, 
    h("h1", {}, `Comparing sweeps ${ids.split(",").map((i) => `#${i}`).join(", ")}`),
    h("p", { class: "downloads" },
      h("a", { href: `/api/compare.csv?${query}`, download: "compare.csv", "data-download": "compare-csv" }, "compare.csv"),
      h("a", { href: `/api/compare?${query}`, download: "compare.json" }, "compare.json"),
      h("a", { href: `/api/compare/figure.svg?${query}`, download: "compare.svg", "data-download": "compare-figure" }, "figure.svg")),
    h("h2", {}, "Plots"), plotArea, h("h2", {}, "Points"), h("p", { class: "filters" }, filter), tableArea);
  const refresh = coalesce(async () => {
    const [rows, axes, symbols] = await Promise.all([getJSON(`/api/compare?${query}`), sweepAxes(), scalarSymbols()]);
    try {
      const { panels } = await getJSON(`/api/compare/figure.json?${query}`);
      fill(plotArea, ...panels.map(plots.panel));
    } catch (e) {
      // Sweeps of different scenes still have a joined table.
      if (!(e instanceof HttpError && e.status === 400)) throw e;
      fill(plotArea, h("p", { class: "form-error", id: "figure-error" }, e.message));
    }
    fill(tableArea, table(rows, axes, symbols));
    applyView = sortable(tableArea.querySelector("table"), "points");
  }, 1000);
  refresh();
  listen(refresh);
}
