// Building elements: `h("td", {class: "num"}, "3")`. Attributes starting with `on` are listeners.
// Children that are null, undefined or false are left out (`cond ? el : null`), here and in
// `fill`: the DOM's own append and replaceChildren would print them as the text "null".

const present = (c) => c !== null && c !== undefined && c !== false;

export function h(tag, attrs = {}, ...children) {
  const el = document.createElement(tag);
  for (const [k, v] of Object.entries(attrs ?? {})) {
    if (!present(v)) continue;
    if (k.startsWith("on")) el.addEventListener(k.slice(2), v);
    else el.setAttribute(k, v === true ? "" : v);
  }
  fill(el, ...children);
  return el;
}

/** Replaces the children of `el` by `children` (nested lists flattened, absent ones left out). */
export function fill(el, ...children) {
  el.replaceChildren(...children.flat(Infinity).filter(present).map((c) => (c instanceof Node ? c : String(c))));
  return el;
}

/** A status as a user reads it: a leased point is one a worker is running. */
export function statusText(status) {
  return status === "leased" ? "running" : status;
}

/** A number as a person reads it in a table: 4 significant digits, exponent when needed. */
export function fmt(x) {
  if (x === null || x === undefined || x === "") return "";
  if (typeof x !== "number") return String(x);
  if (x === 0) return "0";
  const a = Math.abs(x);
  return a >= 1e-3 && a < 1e5 ? String(Number(x.toPrecision(4))) : x.toExponential(3);
}

/**
 * `value ± error` as a table prints it; a value indistinguishable from 0 at its error (within
 * one error, as `<e1>` at alpha = 0 is, by symmetry) prints as `0 ± error`.
 */
export function pm(value, error) {
  if (!Number.isFinite(value)) return "";
  if (!Number.isFinite(error)) return fmt(value);
  return `${Math.abs(value) <= error ? "0" : fmt(value)} ± ${fmt(error)}`;
}

/** A duration in seconds as a person reads it: `45 s`, `12 min`, `3.4 h`, `2.1 d`. */
export function fmtDuration(seconds) {
  if (seconds === null || seconds === undefined) return "";
  if (seconds < 1) return "under 1 s";
  if (seconds < 90) return `${Math.round(seconds)} s`;
  if (seconds < 5400) return `${Math.round(seconds / 60)} min`;
  if (seconds < 172800) return `${Number((seconds / 3600).toPrecision(2))} h`;
  return `${Number((seconds / 86400).toPrecision(2))} d`;
}

export function progressBar(fraction, label) {
  const pct = Math.round(100 * (fraction ?? 0));
  return h("span", { class: "progress" },
    h("progress", { max: "1", value: String(fraction ?? 0), "aria-label": label }),
    " ", h("span", { class: "pct" }, `${pct}%`));
}

export function statusCounts(c) {
  return h("span", { class: "counts" },
    h("span", {}, `${c.done}/${c.total} done`),
    c.leased ? h("span", {}, `${c.leased} running`) : null,
    c.queued ? h("span", {}, `${c.queued} queued`) : null,
    c.failed ? h("span", { class: "status-failed" }, `${c.failed} failed`) : null,
    c.cancelled ? h("span", { class: "status-cancelled" }, `${c.cancelled} cancelled`) : null);
}
