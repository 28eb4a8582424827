// Tables a reader can sort (click a column's heading; again for the other way) and filter (rows
// holding the text typed), with both in the page's address (`?points.sort=-seed&points.q=done`),
// so that a sorted, filtered view can be reloaded and shared. Tables that are redrawn as points
// finish call `sortable` again on each new table: the view is the address's.

const state = (key) => {
  const q = new URLSearchParams(location.search);
  return { sort: q.get(`${key}.sort`) ?? "", filter: q.get(`${key}.q`) ?? "" };
};

function remember(key, { sort, filter }) {
  const q = new URLSearchParams(location.search);
  for (const [name, value] of [[`${key}.sort`, sort], [`${key}.q`, filter]]) {
    if (value) q.set(name, value); else q.delete(name);
  }
  const search = q.toString();
  history.replaceState(null, "", `${location.pathname}${search ? `?${search}` : ""}`);
}

/** A cell's sort key: its number when it starts with one (`3.8 ± 0.1`, `47%`), else its text. */
function cellKey(td) {
  const text = (td?.textContent ?? "").trim();
  const n = Number.parseFloat(text.replace("−", "-").replace(/^#/, ""));
  return Number.isFinite(n) ? n : text.toLowerCase();
}

const compare = (a, b) => (typeof a === typeof b ? (a < b ? -1 : a > b ? 1 : 0) : typeof a === "number" ? -1 : 1);

/** Applies the address's sort and filter for `key` to `table`, and wires its headings. */
export function sortable(table, key) {
  const headings = [...table.tHead.rows[0].cells];
  const body = table.tBodies[0];
  const apply = () => {
    const { sort, filter } = state(key);
    const column = sort.replace(/^-/, "");
    const at = headings.findIndex((th) => th.dataset.column === column);
    for (const th of headings) th.removeAttribute("aria-sort");
    if (at >= 0) {
      const sign = sort.startsWith("-") ? -1 : 1;
      headings[at].setAttribute("aria-sort", sign > 0 ? "ascending" : "descending");
      const rows = [...body.rows].filter((r) => r.cells.length === headings.length);
      rows.sort((a, b) => sign * compare(cellKey(a.cells[at]), cellKey(b.cells[at])));
      body.append(...rows);
    }
    const words = filter.toLowerCase();
    for (const r of body.rows) r.hidden = words !== "" && !r.textContent.toLowerCase().includes(words);
  };
  headings.forEach((th, i) => {
    const name = th.textContent.trim() || `column ${i + 1}`;
    th.dataset.column = name;
    if (!th.textContent.trim()) return;
    const button = document.createElement("button");
    button.type = "button";
    button.className = "sort";
    button.textContent = name;
    button.title = `sort by ${name}`;
    button.addEventListener("click", () => {
      const { sort, filter } = state(key);
      remember(key, { sort: sort === name ? `-${name}` : name, filter });
      apply();
    });
    th.replaceChildren(button);
  });
  apply();
  return apply;
}

/** A search field filtering the rows of the tables of `key` (call `apply` after each redraw). */
export function filterField(key, label, apply) {
  const input = document.createElement("input");
  input.type = "search";
  input.className = "table-filter";
  input.placeholder = "filter rows";
  input.setAttribute("aria-label", label);
  input.value = state(key).filter;
  input.addEventListener("input", () => {
    remember(key, { sort: state(key).sort, filter: input.value.trim() });
    apply();
  });
  return input;
}
