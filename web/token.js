// The API token: a field in the page header, kept for this tab (sessionStorage) or, when the
// user ticks "remember", on this browser (localStorage). api.js sends it as
// `Authorization: Bearer` on every request, and in the query of the event stream (`?token=`,
// the one route that takes it there: an EventSource cannot send headers). Download links send
// no headers either, so with a token set they are fetched and handed over as a file. A 401 is
// said at the field.

const KEY = "yieldsweep.apiToken";

/** The token, or "" when none is set. */
export function token() {
  return (localStorage.getItem(KEY) ?? sessionStorage.getItem(KEY) ?? "").trim();
}

/** The headers that carry the token (none without one). */
export function authHeaders() {
  const t = token();
  return t ? { authorization: `Bearer ${t}` } : {};
}

/** Says at the token field that the server wants the token, or refused the one given. */
export function refused() {
  const input = document.getElementById("token");
  const error = document.getElementById("token-error");
  if (!input || !error) return;
  error.textContent = token()
    ? "The server refused this token: paste its API token (data/api.token on the server)."
    : "This needs the API token: paste the server's data/api.token here.";
  input.setAttribute("aria-invalid", "true");
  input.focus();
}

function save(value, remember) {
  localStorage.removeItem(KEY);
  sessionStorage.removeItem(KEY);
  if (value) (remember ? localStorage : sessionStorage).setItem(KEY, value);
}

/** A download of `link` with the token: fetched, then given to the browser as a file. */
async function download(link) {
  const response = await fetch(link.href, { headers: authHeaders() });
  if (response.status === 401) { refused(); return; }
  if (!response.ok) throw new Error(`${link.getAttribute("href")}: HTTP ${response.status}`);
  const url = URL.createObjectURL(await response.blob());
  const file = document.createElement("a");
  file.href = url;
  file.download = link.getAttribute("download");
  document.body.append(file);
  file.click();
  file.remove();
  setTimeout(() => URL.revokeObjectURL(url), 60_000);
}

/** Wires the header's token field and the downloads; call once per page load. */
export function setup() {
  const input = document.getElementById("token");
  const remember = document.getElementById("token-remember");
  const error = document.getElementById("token-error");
  input.value = token();
  remember.checked = localStorage.getItem(KEY) !== null;
  const changed = () => {
    save(input.value.trim(), remember.checked);
    error.textContent = "";
    input.removeAttribute("aria-invalid");
  };
  input.addEventListener("input", changed);
  remember.addEventListener("change", changed);
  document.addEventListener("click", (e) => {
    const link = e.target.closest?.("a[download]");
    if (!link || link.href.startsWith("blob:") || !token()) return;
    e.preventDefault();
    download(link).catch((err) => {
      console.error(err);
      error.textContent = String(err.message ?? err);
    });
  });
}
