// The dashboard's one door to the server: JSON and CSV fetches, the event stream, .npy maps,
// each with the API token when one is set (token.js).

import { authHeaders, refused, token } from "./token.js";

export class HttpError extends Error {
  constructor(url, status, body) {
    super(body?.error ? `${body.error}` : `${url}: HTTP ${status}`);
    this.status = status;
    this.body = body;
  }
}

/** The response if it is a success, else its error; a 401 is said at the token field unless `quiet`. */
async function answer(url, response, quiet = false) {
  if (response.ok) return response;
  let body = null;
  try { body = await response.json(); } catch { /* not JSON: the status says enough */ }
  if (response.status === 401 && !quiet) refused();
  throw new HttpError(url, response.status, body);
}

const get = (url) => fetch(url, { headers: authHeaders() });

export async function getJSON(url) {
  return (await answer(url, await get(url))).json();
}

/**
 * A request with a JSON body (none for `undefined`), answered with JSON. A `quiet` request is
 * one the user did not ask for (the submit form's dry run): its 401 is not said at the token field.
 */
export async function sendJSON(method, url, body, { quiet = false } = {}) {
  const response = await fetch(url, {
    method,
    headers: { "content-type": "application/json", ...authHeaders() },
    body: body === undefined ? undefined : typeof body === "string" ? body : JSON.stringify(body),
  });
  return (await answer(url, response, quiet)).json();
}

export const postJSON = (url, body) => sendJSON("POST", url, body);

/**
 * Rows of a CSV with a header line (the series files), as objects of typed values. Not
 * `d3.csvParse`: it builds its row objects with `new Function`, which the server's
 * Content-Security-Policy (no `unsafe-eval`) refuses.
 */
export async function getCSV(url) {
  const text = await (await answer(url, await get(url))).text();
  const [columns = [], ...rows] = d3.csvParseRows(text);
  return rows.map((row) => d3.autoType(Object.fromEntries(columns.map((c, i) => [c, row[i]]))));
}

/** A float64 `.npy` map: `{l, values}` with `values[x * l + y]` (axis 0 = x). */
export async function getNpy(url) {
  const buffer = await (await answer(url, await get(url))).arrayBuffer();
  const bytes = new Uint8Array(buffer);
  if (bytes[0] !== 0x93 || String.fromCharCode(...bytes.slice(1, 6)) !== "NUMPY") throw new Error(`${url} is not .npy`);
  const view = new DataView(buffer);
  const major = bytes[6];
  const headerLength = major === 1 ? view.getUint16(8, true) : view.getUint32(8, true);
  const start = (major === 1 ? 10 : 12) + headerLength;
  const header = new TextDecoder().decode(bytes.slice(major === 1 ? 10 : 12, start));
  if (!header.includes("'<f8'") || header.includes("'fortran_order': True")) throw new Error(`${url}: not C-ordered float64`);
  const shape = header.match(/'shape':\s*\((\d+),\s*(\d+)\)/);
  const l = Number(shape[1]);
  return { l, values: new Float64Array(buffer.slice(start, start + 8 * l * Number(shape[2]))) };
}

/**
 * Calls `onChange(event)` for each server-sent event (point progress, completions, sweeps
 * finishing, edited or deleted), and keeps the header's live indicator honest about the connection.
 */
export function listen(onChange) {
  const live = document.getElementById("live");
  const t = token();
  const source = new EventSource(t ? `/api/events?token=${encodeURIComponent(t)}` : "/api/events");
  source.onopen = () => { live.textContent = "● live"; };
  source.onerror = () => { live.textContent = "○ reconnecting…"; };
  for (const kind of ["point", "sweep", "sweep_changed"]) {
    source.addEventListener(kind, (e) => onChange(JSON.parse(e.data)));
  }
  return source;
}

/** A failure is said in the header, not swallowed. */
export function report(error) {
  console.error(error);
  document.getElementById("live").textContent = `⚠ ${error.message ?? error}`;
}

/**
 * The async redraw `f`, never running twice at once, at most once per `ms` after the previous
 * one ended, and always once more after the last call: a burst of events costs one redraw.
 * Its failures are reported.
 */
export function coalesce(f, ms) {
  let busy = false;
  let again = false;
  const trigger = async () => {
    if (busy) { again = true; return; }
    busy = true;
    try { await f(); } catch (e) { report(e); }
    setTimeout(() => {
      busy = false;
      if (again) { again = false; trigger(); }
    }, ms);
  };
  return trigger;
}
