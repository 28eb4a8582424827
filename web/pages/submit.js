// The submit form, built from the project's example sweep specs (`examples/sweeps/`, served at
// `/examples`). Each field is one input named by its path in the spec (`base.alpha`, `axes.gd`,
// `seeds`), so the server's error, which names that path, is shown beside the input it is about.

import { getJSON, postJSON, HttpError } from "../api.js";
import { h } from "../dom.js";

const SCENES = ["steady_state", "one_site_flow_curve", "flow_curve", "slip_orientation", "failure_envelope",
  "local_friction", "non_uniform_yielding", "annealed"];
const POINT_FIELDS = ["model", "alpha", "B", "p", "gd", "control", "sigma", "k", "potential", "L", "dt", "integrator",
  "transient_strain", "window_strain", "transient_time", "window_time", "series_points", "maps", "seed"];

/** An input's text as the JSON value it stands for: numbers, lists and objects as JSON, else a string. */
function parseValue(text) {
  try {
    return JSON.parse(text);
  } catch {
    return text;
  }
}

const show = (v) => (typeof v === "string" ? v : JSON.stringify(v));

/** One labelled input with its error line; `remove` adds a remove button. */
function fieldRow(path, label, control, remove) {
  control.id = `f-${path}`;
  control.name = path;
  control.setAttribute("aria-describedby", `e-${path}`);
  return h("div", { class: "row", "data-path": path },
    h("label", { for: control.id }, label),
    control,
    remove ? h("button", { type: "button", "aria-label": `Remove ${path}`, onclick: remove }, "Remove") : h("span"),
    h("div", { class: "field-error", id: `e-${path}`, "aria-live": "polite" }));
}

/** A group of `base.*` or `axes.*` rows, with a picker to add a field. */
function group(prefix, legend, entries, onChange) {
  const rows = h("div");
  const add = (key, value) => {
    const row = fieldRow(`${prefix}.${key}`, key, h("input", { type: "text", value: show(value), size: 40 }),
      () => { row.remove(); refreshPicker(); onChange(); });
    rows.append(row);
  };
  const picker = h("select", { "aria-label": `field to add to ${prefix}` });
  const refreshPicker = () => {
    const present = new Set([...rows.querySelectorAll(".row")].map((r) => r.dataset.path.slice(prefix.length + 1)));
    picker.replaceChildren(...POINT_FIELDS.filter((f) => !present.has(f)).map((f) => h("option", { value: f }, f)));
  };
  for (const [k, v] of Object.entries(entries ?? {})) add(k, v);
  refreshPicker();
  const fieldset = h("fieldset", { "data-path": prefix }, h("legend", {}, legend), rows,
    h("div", { class: "add" }, picker,
      h("button", { type: "button", onclick: () => { add(picker.value, prefix === "axes" ? "[]" : ""); refreshPicker(); onChange(); } }, "Add field")),
    h("div", { class: "field-error", id: `e-${prefix}`, "aria-live": "polite" }));
  const value = () => Object.fromEntries([...rows.querySelectorAll("input")]
    .filter((i) => i.value.trim() !== "")
    .map((i) => [i.name.slice(prefix.length + 1), parseValue(i.value.trim())]));
  return { fieldset, value };
}

/** The row or group an error's field path belongs to: the path, then each shorter prefix. */
function placeFor(form, path) {
  for (let p = path ?? ""; p; p = p.replace(/(\[\d+\]|\.[^.[]*)$/, "")) {
    const place = form.querySelector(`[data-path="${CSS.escape(p)}"]`);
    if (place) return place;
    if (!/(\[\d+\]|\.[^.[]*)$/.test(p)) break;
  }
  return null;
}

function clearErrors(form) {
  for (const e of form.querySelectorAll(".field-error, .form-error")) e.textContent = "";
  for (const i of form.querySelectorAll("[aria-invalid]")) i.removeAttribute("aria-invalid");
}

function showError(form, body) {
  // The error names its field already (`base.B: ...`); beside the field, the reason is enough.
  const reason = (body?.error ?? "refused").replace(`${body?.field}: `, "");
  const text = body?.allowed && !reason.includes(body.allowed) ? `${reason} (allowed: ${body.allowed})` : reason;
  const place = placeFor(form, body?.field);
  if (!place) {
    form.querySelector(".form-error").textContent = body?.field ? `${body.field}: ${text}` : text;
    return;
  }
  place.querySelector(":scope > .field-error").textContent = text;
  const input = place.querySelector("input, select");
  if (input && place.classList.contains("row")) {
    input.setAttribute("aria-invalid", "true");
    input.focus();
  }
}

export async function render(main) {
  const examples = await getJSON("/examples");
  const chooser = h("select", { id: "example" },
    examples.map((e) => h("option", { value: e.file }, `${e.name} (${e.file.includes(".draft.") ? "draft size" : "paper size"})`)));
  const formArea = h("div");
  main.replaceChildren(h("h1", {}, "New sweep"),
    h("p", {}, h("label", { for: "example" }, "Start from an example: "), chooser),
    formArea);
  // The example whose form is drawn or loading. A change event for it again (scripts fire one
  // even when the value did not change) must not redraw the form over what was typed into it.
  let shown = null;
  const build = async () => {
    const file = chooser.value;
    if (file === shown) return;
    shown = file;
    let spec;
    try {
      spec = await getJSON(`/examples/${file}`);
    } catch (err) {
      shown = null; // choosing it again retries
      throw err;
    }
    // Another example was chosen while this one loaded: its build draws the form, not this one.
    if (chooser.value !== file) return;
    const preview = h("pre", { class: "preview", "aria-label": "the JSON that will be sent" });
    const name = h("input", { type: "text", value: spec.name ?? "", size: 50 });
    const scene = h("select", {}, SCENES.map((s) => h("option", { value: s, selected: s === spec.scene }, s)));
    const seeds = h("input", { type: "text", value: show(spec.seeds ?? 1), size: 10 });
    const update = () => { preview.textContent = JSON.stringify(collect(), null, 2); };
    const base = group("base", "base: parameters every point shares", spec.base, update);
    const axes = group("axes", "axes: values to sweep (a list, {\"linspace\": [a, b, n]} or {\"logspace\": [a, b, n]})", spec.axes, update);
    const collect = () => ({ name: name.value, scene: scene.value, base: base.value(), axes: axes.value(), seeds: parseValue(seeds.value.trim()) });
    const submit = h("button", { type: "submit", class: "primary" }, "Submit sweep");
    const form = h("form", { id: "submit-form", novalidate: true, "data-example": file },
      fieldRow("name", "name", name), fieldRow("scene", "scene", scene),
      base.fieldset, axes.fieldset, fieldRow("seeds", "seeds", seeds),
      h("p", {}, submit), h("p", { class: "form-error", role: "alert" }),
      h("h2", {}, "Request body"), preview);
    form.addEventListener("input", update);
    form.addEventListener("submit", async (e) => {
      e.preventDefault();
      clearErrors(form);
      submit.disabled = true;
      try {
        const created = await postJSON("/api/sweeps", collect());
        location.assign(`/sweeps/${created.id}`);
      } catch (err) {
        if (err instanceof HttpError && err.status === 401) {
          // Said at the token field (api.js); here, only that nothing was sent through.
          form.querySelector(".form-error").textContent = "Not submitted: the server needs the API token (the field at the top).";
          return;
        }
        showError(form, err instanceof HttpError ? err.body : { error: String(err) });
      } finally {
        submit.disabled = false;
      }
    });
    formArea.replaceChildren(form);
    update();
  };
  chooser.addEventListener("change", build);
  await build();
}
