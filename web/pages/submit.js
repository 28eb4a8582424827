// The submit form, built from the project's example sweep specs (`examples/sweeps/`, served at
// `/examples`) and the server's field schema (`/api/schema`): the scenes, the fields the picker
// offers for the chosen scene, and each field's hint (meaning, unit, range, default) come from
// the server, so no field list lives here. Each field is one input named by its path in the spec
// (`base.alpha`, `axes.gd`, `seeds`), so the server's error, which names that path, is shown
// beside the input it is about.

import { getJSON, postJSON, sendJSON, HttpError } from "../api.js";
import { h, fill, fmt, fmtDuration } from "../dom.js";

/** Fields a user does not set in base or axes: the scene is set once, start_from by the server. */
const NOT_PICKED = new Set(["scene", "start_from"]);

/** A range as the schema gives it, in interval notation (`(0, 100]`, `even integer in [4, 4096]`). */
function rangeText(r) {
  if (!r) return "";
  const lo = r.min === null ? "(-inf" : `${r.min_exclusive ? "(" : "["}${r.min}`;
  const hi = r.max_rule ?? r.max ?? "inf";
  const closeHi = r.max === null && !r.max_rule ? ")" : "]";
  const kind = r.even ? "even integer in " : r.integer ? "integer in " : "";
  return `${kind}${lo}, ${hi}${closeHi}`;
}

/**
 * The default of `field` in a setting (scene, model, preset, and the control or critical the
 * schema's settings name), from the schema; undefined if it has none there.
 */
function defaultFor(field, setting) {
  const here = field.defaults.filter((d) => d.scene === setting.scene && (!setting.model || d.model === setting.model));
  const d = here.find((e) => e.control === setting.control && e.critical === setting.critical) ?? here[0];
  if (!d) return undefined;
  return d.by_preset && setting.preset in d.by_preset ? d.by_preset[setting.preset] : d.value;
}

/** The hint beside a field: its meaning, unit, range and default in the chosen setting. */
function hintText(field, setting) {
  if (!field) return "";
  const parts = [field.meaning];
  if (field.unit) parts.push(`unit: ${field.unit}`);
  const range = rangeText(field.range);
  if (range) parts.push(`range: ${range}`);
  if (field.values) parts.push(`one of: ${field.values.join(", ")}`);
  const d = defaultFor(field, setting);
  if (d !== undefined) parts.push(`default here: ${JSON.stringify(d)}`);
  return parts.join(" · ");
}

/** An input's text as the JSON value it stands for: numbers, lists and objects as JSON, else a string. */
function parseValue(text) {
  try {
    return JSON.parse(text);
  } catch {
    return text;
  }
}

const show = (v) => (typeof v === "string" ? v : JSON.stringify(v));

/**
 * The JSON value of an input that must hold JSON (an axis, the seeds): the value, or `undefined`
 * with the reason said beside the input, so that a typo is refused where it was made instead of
 * being sent on as a string.
 */
function strictValue(input, what) {
  const error = input.closest(".row")?.querySelector(".field-error");
  try {
    const value = JSON.parse(input.value.trim());
    if (error?.dataset.local) { error.textContent = ""; delete error.dataset.local; input.removeAttribute("aria-invalid"); }
    return value;
  } catch {
    if (error) { error.textContent = `not JSON: write ${what}`; error.dataset.local = "1"; }
    input.setAttribute("aria-invalid", "true");
    return undefined;
  }
}

const AXIS_FORMS = 'a list ([0, 0.1, 0.2]), {"linspace": [a, b, n]} or {"logspace": [a, b, n]}';

/** One labelled input with its hint and error line; `remove` adds a remove button. */
function fieldRow(path, label, control, remove) {
  control.id = `f-${path}`;
  control.name = path;
  control.setAttribute("aria-describedby", `h-${path} e-${path}`);
  return h("div", { class: "row", "data-path": path },
    h("label", { for: control.id }, label),
    control,
    remove ? h("button", { type: "button", "aria-label": `Remove ${path}`, onclick: remove }, "Remove") : h("span"),
    h("div", { class: "field-hint", id: `h-${path}` }),
    h("div", { class: "field-error", id: `e-${path}`, "aria-live": "polite" }));
}

/**
 * A group of `base.*` or `axes.*` rows, with a picker to add a field: the schema's fields that
 * apply to the chosen scene (`setting()` says which), each row hinted from the schema.
 */
function group(prefix, legend, entries, schema, setting, onChange) {
  const fields = new Map(schema.point.map((f) => [f.name, f]));
  const rows = h("div");
  const add = (key, value) => {
    const row = fieldRow(`${prefix}.${key}`, key, h("input", { type: "text", value: show(value), size: 40 }),
      () => { row.remove(); refresh(); onChange(); });
    rows.append(row);
  };
  const picker = h("select", { "aria-label": `field to add to ${prefix}` });
  const refresh = () => {
    const now = setting();
    const present = new Set([...rows.querySelectorAll(".row")].map((r) => r.dataset.path.slice(prefix.length + 1)));
    const offered = schema.point.filter((f) => !NOT_PICKED.has(f.name) && !present.has(f.name)
      && f.applies.some((c) => c.scene === now.scene));
    const chosen = picker.value;
    fill(picker, ...offered.map((f) => h("option", { value: f.name, title: f.meaning }, f.name)));
    if (offered.some((f) => f.name === chosen)) picker.value = chosen;
    for (const row of rows.querySelectorAll(".row")) {
      row.querySelector(".field-hint").textContent = hintText(fields.get(row.dataset.path.slice(prefix.length + 1)), now);
    }
  };
  for (const [k, v] of Object.entries(entries ?? {})) add(k, v);
  refresh();
  const fieldset = h("fieldset", { "data-path": prefix }, h("legend", {}, legend), rows,
    h("div", { class: "add" }, picker,
      h("button", { type: "button", onclick: () => { add(picker.value, prefix === "axes" ? "[]" : ""); refresh(); onChange(); } }, "Add field")),
    h("div", { class: "field-error", id: `e-${prefix}`, "aria-live": "polite" }));
  // An axis must be JSON; a base field may be a bare word (`draft`), sent as a string.
  const value = () => Object.fromEntries([...rows.querySelectorAll("input")]
    .filter((i) => i.value.trim() !== "")
    .map((i) => [i.name.slice(prefix.length + 1), prefix === "axes" ? strictValue(i, AXIS_FORMS) : parseValue(i.value.trim())])
    .filter(([, v]) => v !== undefined));
  return { fieldset, value, refresh };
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

/** Clears the server's errors; those found in the form itself (`data-local`) stay until fixed. */
function clearErrors(form) {
  for (const e of form.querySelectorAll(".field-error:not([data-local]), .form-error")) e.textContent = "";
  for (const i of form.querySelectorAll("[aria-invalid]")) {
    if (!i.closest(".row")?.querySelector(".field-error[data-local]")) i.removeAttribute("aria-invalid");
  }
}

/** The server's error beside the field it names; `focus` moves there (on submit, not while typing). */
function showError(form, body, focus = true) {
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
    if (focus) input.focus();
  }
}

/** How a rate was found: on how many of this server's done points, or the default. */
function rateText(r) {
  const source = r.measured_on ? `measured on ${r.measured_on} done points` : "default, none done yet";
  const search = r.searches_measured_on ? `, searches ${fmt(r.search_ratio)}× their first run` : "";
  return `${r.kind}: ${fmt(r.seconds_per_site_step * 1e9)} ns per site-step (${source}${search})`;
}

/** The dry run's reply as the estimate shown before the submit button. */
function estimateText(plan) {
  const e = plan.estimate;
  const steps = e.site_steps;
  const range = steps.least === steps.most ? "" : ` (least ${fmt(steps.least)}, most ${fmt(steps.most)})`;
  const wall = e.wall_seconds === null ? "no worker connected now"
    : `${e.wall_seconds < 1 ? "" : "about "}${fmtDuration(e.wall_seconds)} on the ${e.workers} worker${e.workers === 1 ? "" : "s"} connected now`;
  return [
    `${plan.total} points: ${plan.new} new, ${plan.reused} reused (done), ${plan.shared} shared (queued or running).`,
    `New: ${fmt(steps.expected)} site-steps expected${range}; ${fmt(e.core_hours)} core-hours; ${wall}.`,
    ...e.rates.map(rateText),
    ...goalText(plan.goal),
    ...(plan.warnings ?? []).map((w) => `Note: ${w}`),
  ];
}

/**
 * A goal sweep's dry run: the cost range of the whole goal (`goal.cost_range`), and how the
 * server made it; the estimate above is its initial design's.
 */
function goalText(goal) {
  const r = goal?.cost_range;
  if (!r) return [];
  const budget = r.high_core_hours >= r.budget_core_hours ? " (the budget: some runs spent it all)" : "";
  return [
    `The goal: ${fmt(r.low_core_hours)} to ${fmt(r.high_core_hours)} core-hours${budget}, likely ${fmt(r.likely_core_hours)}, of a budget of ${fmt(r.budget_core_hours)}; the points above are its initial design; ${r.runs_met} of ${r.runs} simulated runs met the goal within the budget.`,
    `How: ${r.how}.`,
  ];
}

/**
 * Asks the server for a dry run of `collect()` a moment after the last change and shows its
 * estimate in `out`, and the server's error beside the field it names at once (not only after
 * Submit); a reply to an older spec is dropped. The dry run writes nothing, so the form asks for
 * it without waiting for a token: a server that still wants one is said in the estimate, not as
 * a refusal at the token field.
 */
function estimator(out, collect, form) {
  let timer = null;
  let asked = 0;
  return () => {
    clearTimeout(timer);
    timer = setTimeout(async () => {
      const mine = ++asked;
      out.dataset.state = "loading";
      let lines;
      let state = "ready";
      let refusal = null;
      try {
        lines = estimateText(await sendJSON("POST", "/api/sweeps?dry_run=true", collect(), { quiet: true }));
      } catch (err) {
        state = "error";
        refusal = err instanceof HttpError && err.status !== 401 ? err.body : null;
        lines = [err instanceof HttpError && err.status === 401
          ? "No estimate: this server asks for the API token even for a dry run (the field at the top)."
          : `No estimate: ${err.message}`];
      }
      if (mine !== asked) return;
      clearErrors(form);
      if (refusal?.field) showError(form, refusal, false);
      fill(out, ...lines.map((l) => h("div", {}, l)));
      out.dataset.state = state;
    }, 400);
  };
}

export async function render(main) {
  const [examples, schema] = await Promise.all([getJSON("/examples"), getJSON("/api/schema")]);
  const chooser = h("select", { id: "example" },
    examples.map((e) => {
      const size = e.file.includes(".draft.") ? "draft size" : "paper size";
      return h("option", { value: e.file }, e.name.includes(`(${size})`) ? e.name : `${e.name} (${size})`);
    }));
  const formArea = h("div");
  fill(main, h("h1", {}, "New sweep"),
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
    const scene = h("select", {}, schema.scenes.map((s) => h("option", { value: s, selected: s === spec.scene }, s)));
    const seeds = h("input", { type: "text", value: spec.goal ? "" : show(spec.seeds ?? 1), size: 10 });
    // A goal sweep's goal and budget (docs/ADAPTIVE.md): JSON, left out when empty.
    const goal = h("input", { type: "text", value: spec.goal ? show(spec.goal) : "", size: 40, placeholder: '{"herschel_bulkley.sigma_c": "0.5%"}' });
    const budget = h("input", { type: "text", value: spec.budget ? show(spec.budget) : "", size: 20, placeholder: '{"core_hours": 1}' });
    const goalHint = () => {
      const served = schema.goals?.[scene.value] ?? [];
      goal.closest(".row").querySelector(".field-hint").textContent = served.length
        ? `optional: a goal sweep, whose planner picks the rates (axes.gd as {"range": [lo, hi], "scale": "log"}) and seeds (leave seeds empty) until the goal's error is reached; goals of ${scene.value}: ${served.join(", ")}`
        : `no goal: ${scene.value} serves none`;
      budget.closest(".row").querySelector(".field-hint").textContent = "a goal sweep's budget in core-hours, at this server's cost rates";
    };
    const estimate = h("div", { id: "estimate", class: "estimate", "aria-live": "polite", "aria-label": "estimate of the sweep's cost" });
    const reestimate = estimator(estimate, () => collect(), formArea);
    const update = () => {
      preview.textContent = JSON.stringify(collect(), null, 2);
      base.refresh();
      axes.refresh();
      goalHint();
      reestimate();
    };
    // The scene, model and preset the hints' defaults are for: the form's own, as typed.
    const setting = () => {
      const b = base?.value() ?? spec.base ?? {};
      return { scene: scene.value, model: b.model, preset: b.preset ?? schema.presets[0], control: b.control, critical: b.critical };
    };
    let base = null;
    let axes = null;
    base = group("base", "base: parameters every point shares", spec.base, schema, setting, update);
    axes = group("axes", "axes: values to sweep (a list, {\"linspace\": [a, b, n]} or {\"logspace\": [a, b, n]})", spec.axes, schema, setting, update);
    // Optional fields (the seeds, a goal and its budget) are left out when empty.
    const optional = (input, what) => (input.value.trim() === "" ? undefined : strictValue(input, what));
    const collect = () => ({ name: name.value, scene: scene.value, base: base.value(), axes: axes.value(),
      seeds: optional(seeds, "a number of seeds (3) or a list of them ([1, 2, 5])"),
      goal: optional(goal, 'a goal ({"herschel_bulkley.sigma_c": "0.5%"})'),
      budget: optional(budget, 'a budget ({"core_hours": 1})') });
    const submit = h("button", { type: "submit", class: "primary" }, "Submit sweep");
    const form = h("form", { id: "submit-form", novalidate: true, "data-example": file },
      fieldRow("name", "name", name), fieldRow("scene", "scene", scene),
      base.fieldset, axes.fieldset, fieldRow("seeds", "seeds", seeds),
      fieldRow("goal", "goal", goal), fieldRow("budget", "budget", budget),
      h("h2", {}, "Estimate"), estimate,
      h("p", {}, submit), h("p", { class: "form-error", role: "alert" }),
      h("h2", {}, "Request body"), preview);
    form.addEventListener("input", update);
    scene.addEventListener("change", update);
    form.addEventListener("submit", async (e) => {
      e.preventDefault();
      clearErrors(form);
      const body = collect();
      const typo = form.querySelector(".field-error[data-local]");
      if (typo) {
        form.querySelector(".form-error").textContent = "Not submitted: a field is not valid JSON (said beside it).";
        typo.closest(".row")?.querySelector("input")?.focus();
        return;
      }
      submit.disabled = true;
      try {
        const created = await postJSON("/api/sweeps", body);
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
    fill(formArea, form);
    update();
  };
  chooser.addEventListener("change", build);
  await build();
}
