// The dashboard in Debian's headless Chromium (driven by playwright-core) against a real
// `yieldsweep-server` with two real local workers, on a fresh database in a temporary directory.
// Run by scripts/test; screenshots land in target/screenshots/ (and in docs/screenshots/ with
// YIELDSWEEP_DOC_SCREENSHOTS=1). Needs target/release/yieldsweep-server and -worker built.

import { test, before, after } from "node:test";
import assert from "node:assert/strict";
import { spawn } from "node:child_process";
import { mkdtempSync, mkdirSync, copyFileSync, readFileSync, rmSync } from "node:fs";
import { tmpdir } from "node:os";
import { join, dirname } from "node:path";
import { fileURLToPath } from "node:url";
import { chromium } from "playwright-core";

const root = join(dirname(fileURLToPath(import.meta.url)), "..", "..");
const shots = join(root, "target", "screenshots");
const CHROMIUM_FLAGS = ["--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run", "--disable-background-networking",
  "--disable-component-update", "--disable-sync"];

/**
 * One-site sweep: 2 alphas x 8 rates = 16 points of 0.1 to 1.5 s each (a one-site step is
 * ~0.2 µs here; steps = strain / (gd dt)), so the list sees the bar move; 4 rates per alpha are
 * what the Herschel-Bulkley fit needs. One seed: the smooth potential draws no random numbers,
 * so a second seed would collapse into the first.
 */
const FLOW = {
  name: "browser test: one-site flow curves", scene: "one_site_flow_curve",
  // Long enough (about 2 s of compute for the slowest point) that the list sees the bar between
  // 0 and 1: it refreshes at most every 400 ms, and at window 2000 the sweep once finished
  // between two refreshes.
  base: { k: 0.1, dt: 0.01, transient_strain: 20, window_strain: 20000 },
  axes: { alpha: [0, 0.5], gd: { logspace: [-1.5, -0.5, 8] } }, seeds: 1,
};
/** Tiny local-friction envelope (one site, stochastic potential): 2 alphas x 3 pressures. */
const ENVELOPE = {
  name: "browser test: local friction envelope", scene: "local_friction",
  base: { critical: "flow", gd: 0.05, transient_strain: 2, window_strain: 50 },
  axes: { alpha: [0, 0.5], p: [0, 0.5, 1] }, seeds: 1,
};
/** Lattice points long enough to be cancelled while they run. */
const LONG = {
  name: "browser test: to be cancelled", scene: "steady_state",
  // About 35 s a point: the sweep must still be running while the test tabs to its button.
  base: { model: "lattice", L: 64, gd: 0.1, transient_strain: 1, window_strain: 200 },
  axes: { alpha: [0, 0.1, 0.2, 0.3] }, seeds: 1,
};
/** Tiny slip-orientation sweep (the scene's own protocol): 3 lattice points, L = 16. */
const SLIP = {
  name: "browser test: slip orientation", scene: "slip_orientation",
  base: { L: 16, gd: 0.1, transient_strain: 0.2, window_strain: 0.05, windows: 2 },
  axes: { alpha: [-0.2, 0, 0.2] }, seeds: 1,
};
/** Tiny annealed sweep: 2 lattice points, L = 16, short preparation, anneal and loading. */
const ANNEALED = {
  name: "browser test: annealed samples", scene: "annealed",
  base: { L: 16, gd: 0.01, prep_strain: 0.2, anneal_time: 1, anneal_diffusion: 0.2, load_strain: 0.3, map_window: 0.05 },
  axes: { alpha: [0, 0.4] }, seeds: 1,
};
/** One small open-ended lattice average: its steady state detected, its targets met. */
const CONVERGING = {
  name: "browser test: convergence", scene: "flow_curve",
  base: { L: 16, gd: 0.3, alpha: 0.2, preset: "draft" },
  axes: {}, seeds: 1,
};
/** One tiny lattice point with maps. */
const MAPS = {
  name: "browser test: maps", scene: "steady_state",
  base: { model: "lattice", L: 16, gd: 0.1, alpha: 0.3, transient_strain: 0.1, window_strain: 0.2, maps: ["accumulated_e2", "e1"] },
  axes: {}, seeds: 1,
};

/**
 * Lattice points (draft preset: f32, 2 replicas) with fixed windows, so that their site-steps are
 * the planned ones: a warm-up sweep of 2 for the cost per site-step, then the estimated sweep of
 * 4, points of the same length (about 1.5 s on an idle machine; a point also costs some fixed
 * time, so the warm-up's must not be shorter than the estimated ones).
 */
const costed = (name, alphas) => ({
  name, scene: "flow_curve",
  base: { preset: "draft", L: 32, B: 4, gd: 0.1, transient_strain: 1, window_strain: 40 },
  axes: { alpha: alphas }, seeds: 1,
});

let server;
let url;
let dataDir;
let apiToken;
let browser;
let page;
let flowId;

/** A request to `base` with the API token (a POST when there is a body). */
async function call(base, token, path, body) {
  const headers = { authorization: `Bearer ${token}` };
  const r = await fetch(`${base}${path}`, body
    ? { method: "POST", headers: { ...headers, "content-type": "application/json" }, body: JSON.stringify(body) } : { headers });
  assert.ok(r.ok, `${path}: HTTP ${r.status} ${await r.clone().text()}`);
  return r.json();
}

const api = (path, body) => call(url, apiToken, path, body);

/** Starts the release server with `args`; resolves to {child, url, out} once it listens. */
async function startServer(args) {
  const bin = join(root, "target", "release", "yieldsweep-server");
  const child = spawn(bin, ["--bind", "127.0.0.1:0", ...args],
    { stdio: ["ignore", "pipe", process.env.YIELDSWEEP_LOG ? "inherit" : "ignore"] });
  // A test run that dies (a timeout, an uncaught error) still takes its server down with it.
  process.on("exit", () => child.exitCode === null && child.kill("SIGTERM"));
  const started = { child, out: "" };
  started.url = await new Promise((resolve, reject) => {
    child.stdout.on("data", (chunk) => {
      started.out += chunk;
      const m = started.out.match(/listening on (http:\/\/[\d.:]+)/);
      if (m) resolve(m[1]);
    });
    child.on("exit", (code) => reject(new Error(`server exited (${code}) before listening: ${started.out}`)));
  });
  return started;
}

async function stopServer(child) {
  if (child && child.exitCode === null) {
    const exited = new Promise((r) => child.on("exit", r));
    child.kill("SIGTERM");
    await exited;
  }
}

/** A page that fails the test on any uncaught error in it. */
async function newPage() {
  const p = await browser.newPage({ viewport: { width: 1366, height: 800 }, acceptDownloads: true });
  p.on("pageerror", (e) => { throw e; });
  return p;
}

async function until(what, check, seconds = 60) {
  const end = Date.now() + seconds * 1000;
  for (;;) {
    const value = await check();
    if (value) return value;
    if (Date.now() > end) throw new Error(`timed out after ${seconds} s waiting for ${what}`);
    await new Promise((r) => setTimeout(r, 100));
  }
}

async function shoot(name, of = page) {
  const file = join(shots, `${name}.png`);
  await of.screenshot({ path: file, fullPage: true });
  if (process.env.YIELDSWEEP_DOC_SCREENSHOTS === "1") copyFileSync(file, join(root, "docs", "screenshots", `${name}.png`));
}

before(async () => {
  mkdirSync(shots, { recursive: true });
  if (process.env.YIELDSWEEP_DOC_SCREENSHOTS === "1") mkdirSync(join(root, "docs", "screenshots"), { recursive: true });
  dataDir = mkdtempSync(join(tmpdir(), "yieldsweep-browser-"));
  const started = await startServer(["--data-dir", dataDir, "--workers", "2"]);
  server = started.child;
  url = started.url;
  // Written on this first start, and printed once.
  apiToken = readFileSync(join(dataDir, "api.token"), "utf8").trim();
  await until("the token lines", async () => started.out.includes("worker token"), 10);
  assert.ok(started.out.includes(`api token (saved in ${join(dataDir, "api.token")}): ${apiToken}`), started.out);
  browser = await chromium.launch({ executablePath: "/usr/bin/chromium", headless: true, args: CHROMIUM_FLAGS });
  page = await newPage();
});

after(async () => {
  await browser?.close();
  await stopServer(server);
  if (dataDir) rmSync(dataDir, { recursive: true, force: true });
});

test("without the API token the submit form says so at the token field; with it the server is reached", async () => {
  await page.goto(`${url}/submit`);
  const example = "fig2_one_site_flow_curves.draft.json";
  await page.selectOption("#example", example);
  await page.locator(`form[data-example="${example}"]`).waitFor();
  // B = 500 is refused by validation, so the last, authorised, submission creates nothing either.
  await page.locator('[id="f-base.B"]').fill("500");
  const submit = () => page.locator('button[type="submit"]').click();
  const tokenError = page.locator("#token-error");
  const said = async (what, pattern) => {
    await until(what, async () => pattern.test(await tokenError.textContent()), 10);
    assert.equal(await page.locator("#token").getAttribute("aria-invalid"), "true");
  };
  await submit();
  await said("the token field to say the token is needed", /needs the API token/);
  await shoot("token-needed");
  await page.locator("#token").fill("wrong-token-0123456789");
  await submit();
  await said("the token field to say the token was refused", /refused this token/);
  assert.equal((await api("/api/sweeps")).length, 0, "nothing was submitted");
  await page.locator("#token").fill(apiToken);
  await page.locator("#token-remember").check();
  assert.equal(await tokenError.textContent(), "", "typing a token clears the message");
  await submit();
  const fieldError = page.locator('[id="e-base.B"]');
  await until("the server's validation error", async () => (await fieldError.textContent()).length > 0, 10);
  assert.equal(await page.evaluate(() => localStorage.getItem("yieldsweep.apiToken")), apiToken, "remembered");
  await page.reload();
  assert.equal(await page.locator("#token").inputValue(), apiToken, "still there after a reload");
});

test("the list shows a new sweep and its progress bar advances", async () => {
  await page.goto(`${url}/`);
  await page.locator("#live", { hasText: "live" }).waitFor();
  const created = await api("/api/sweeps", FLOW);
  flowId = created.id;
  assert.equal(created.points, 16);
  const bar = page.locator(`tr[data-sweep-id="${flowId}"] progress`);
  await bar.waitFor();
  // The bar's values, in the order the page showed them.
  const seen = [];
  await until("the sweep to finish in the list", async () => {
    const p = await bar.evaluate((b) => b.value);
    if (p > 0 && p < 1 && !seen.some((v) => v > 0 && v < 1)) await shoot("sweeps-running");
    if (seen.at(-1) !== p) seen.push(p);
    return (await page.locator(`tr[data-sweep-id="${flowId}"]`).getAttribute("data-status")) === "done" && p === 1;
  }, 120);
  assert.ok(seen.some((v) => v > 0 && v < 1), `no intermediate progress among ${seen}`);
  assert.ok(seen.every((v, i) => i === 0 || v >= seen[i - 1]), `the bar went back: ${seen}`);
  console.log(`progress values seen in the list: ${seen.map((v) => v.toFixed(2)).join(" ")}`);
  await page.locator(`tr[data-sweep-id="${flowId}"] td`, { hasText: "one_site_flow_curve" }).waitFor();
});

test("the sweep page draws the flow curve from figure.json: a dot per point and the server's fit curves", async () => {
  await page.goto(`${url}/sweeps/${flowId}`);
  const dots = page.locator('figure[data-plot="flow"] g[aria-label="dot"] circle');
  await until("sixteen dots in the flow curve", async () => (await dots.count()) === 16, 30);
  assert.equal(await page.locator('figure[data-plot="volume"] g[aria-label="dot"] circle').count(), 16);
  const { fits } = await api(`/api/sweeps/${flowId}/fits`);
  const fitted = new Set(fits.filter((f) => f.fit === "herschel_bulkley").map((f) => f.alpha));
  assert.equal(fitted.size, 2, `Herschel-Bulkley fits for both alphas: ${JSON.stringify(fits)}`);
  // Per alpha, the Herschel-Bulkley curve of figure.json, drawn through each of its points in its
  // colour, dashed.
  const { panels } = await api(`/api/sweeps/${flowId}/figure.json`);
  const curves = panels.find((p) => p.id === "flow").layers.filter((l) => l.kind === "line");
  assert.equal(curves.length, 2, JSON.stringify(panels));
  const drawn = await page.locator('figure[data-plot="flow"] g[aria-label="line"]').evaluateAll((gs) => gs.map((g) => ({
    color: g.getAttribute("stroke"), dashed: g.getAttribute("stroke-dasharray") !== null,
    vertices: g.querySelector("path").getAttribute("d").split(/[ML]/).filter(Boolean).length })));
  assert.deepEqual(drawn, curves.map((c) => ({ color: c.color, dashed: true, vertices: c.points.length })));
  const legend = await page.locator('figure[data-plot="flow"] .legend').textContent();
  assert.ok(curves.every((c) => legend.includes(c.label)) && legend.includes("α = 0.5"), legend);
  assert.match(await page.locator('figure[data-plot="flow"] figcaption').textContent(), /16 points; .*dashed: HB: σc = /);
  for (const kind of ["fits", "figure"]) {
    const href = await page.locator(`a[data-download="${kind}"]`).getAttribute("href");
    const r = await fetch(`${url}${href}`);
    assert.equal(r.status, 200, `${href}`);
  }
  const axis = await page.locator('figure[data-plot="flow"] g[aria-label="x-axis tick label"] text').allTextContents();
  assert.ok(axis.length >= 2, `x tick labels: ${axis}`);
  await shoot("sweep");
});

test("the envelope page draws Delta sigma_c vs p with the server's fitted line per alpha", async () => {
  const created = await api("/api/sweeps", ENVELOPE);
  await until("the envelope sweep to finish", async () => (await api(`/api/sweeps/${created.id}`)).status === "done", 120);
  await page.goto(`${url}/sweeps/${created.id}`);
  const dots = page.locator('figure[data-plot="envelope"] g[aria-label="dot"] circle');
  await until("six dots in the envelope", async () => (await dots.count()) === 6, 30);
  const { fits } = await api(`/api/sweeps/${created.id}/fits`);
  assert.equal(fits.filter((f) => f.fit === "local_friction" && f.name === "sin_phi").length, 2, JSON.stringify(fits));
  assert.equal(await page.locator('figure[data-plot="envelope"] g[aria-label="line"] path').count(), 2, "the fitted line per alpha");
  assert.match(await page.locator('figure[data-plot="envelope"] figcaption').textContent(), /6 points; .*dashed: slope -?[\d.]+; slope/);
  await shoot("envelope");
});

/**
 * A one-site goal sweep of two alpha groups: sigma_c to 0.3 % takes a few rounds (4 in
 * docs/ADAPTIVE.md, about a second of compute in all).
 */
const GOAL = {
  name: "goal sweep", scene: "one_site_flow_curve", base: { preset: "draft" },
  axes: { alpha: [0, 0.5], gd: { range: [0.01, 1], scale: "log" } },
  goal: { "herschel_bulkley.sigma_c": "0.3%" }, budget: { core_hours: 0.5 },
};

test("a goal sweep's page says its goal, draws its error against core-hours live, and each point's round", async () => {
  const created = await api("/api/sweeps", GOAL);
  // Opened as soon as it is submitted: the plot comes as the first round lands, and follows.
  await page.goto(`${url}/sweeps/${created.id}`);
  const figure = page.locator('figure[data-plot="goal"]');
  await until("the goal's plot", async () => (await figure.count()) === 1, 60);
  await until("the goal sweep's planner to stop", async () => (await api(`/api/sweeps/${created.id}`)).goal?.reason, 120);
  const { goal } = await api(`/api/sweeps/${created.id}`);
  assert.equal(goal.reason, "met", JSON.stringify(goal));
  const line = page.locator("#goal");
  await until("the goal line", async () => /goal met/.test((await line.textContent()) ?? ""), 30);
  const text = await line.textContent();
  assert.match(text, /^Goal herschel_bulkley\.sigma_c to 0\.3%: error [\d.e-]+ of [\d.e-]+ \(value [\d.]+\) · round \d+ · [\d.e-]+ of 0\.5 core-hours · goal met$/, text);
  assert.ok(!/null|undefined|NaN/.test(text), text);
  // Per alpha group its error (solid) and its goal (dashed), in its colour; a rule per round after the first.
  const view = await api(`/api/sweeps/${created.id}/goal`);
  const lines = await figure.locator('g[aria-label="line"]').evaluateAll((gs) => gs.map((g) => ({
    stroke: g.getAttribute("stroke"), dashed: g.getAttribute("stroke-dasharray") !== null })));
  assert.equal(lines.length, 4, JSON.stringify(lines));
  assert.deepEqual(lines.map((l) => l.dashed), [false, true, false, true], JSON.stringify(lines));
  assert.notEqual(lines[0].stroke, lines[2].stroke, "one colour per alpha group");
  const legend = await figure.locator(".legend li").allTextContents();
  assert.deepEqual(legend, ["α = 0: error", "α = 0: goal", "α = 0.5: error", "α = 0.5: goal"]);
  const marks = (await figure.locator('g[aria-label="text"] text').allTextContents()).sort();
  assert.deepEqual(marks, view.rounds.filter((r) => r.number > 1).map((r) => `round ${r.number}`), `${marks} of ${view.rounds.length} rounds`);
  assert.ok(goal.rounds >= 2 && marks.length === goal.rounds - 1, `${goal.rounds} rounds, marks ${marks}`);
  const yTicks = await figure.locator('g[aria-label="y-axis tick label"] text').allTextContents();
  assert.ok(yTicks.length >= 2 && yTicks.every((t) => Number.isFinite(Number(t.replace("−", "-")))), `y ticks: ${yTicks}`);
  assert.match(await figure.locator("figcaption").textContent(), /stated error \(solid\).*dashed.*one colour per alpha group/);
  const heads = await page.locator("#points thead th").allTextContents();
  assert.deepEqual(heads.slice(3, 5), ["round", "why"], heads.join(" | "));
  const rounds = await page.locator("#points tbody tr td:nth-child(4)").allTextContents();
  const points = (await api(`/api/sweeps/${created.id}/points`)).filter((p) => p.round != null);
  assert.equal(rounds.filter((r) => /^\d+$/.test(r)).length, points.length, rounds.join(","));
  const whys = await page.locator("#points tbody tr td:nth-child(5)").allTextContents();
  assert.ok(whys.every((w) => w.length > 0), whys.join(" | "));
  await shoot("goal-sweep");
});

test("scene sweeps draw their plots: slip angle vs alpha, annealed stress-strain curves and window maps", async () => {
  const slip = await api("/api/sweeps", SLIP);
  const annealed = await api("/api/sweeps", ANNEALED);
  for (const id of [slip.id, annealed.id]) {
    await until(`sweep ${id} to finish`, async () => (await api(`/api/sweeps/${id}`)).status === "done", 120);
  }
  await page.goto(`${url}/sweeps/${slip.id}`);
  const slipDots = page.locator('figure[data-plot="slip"] g[aria-label="dot"] circle');
  await until("three dots of theta vs alpha", async () => (await slipDots.count()) === 3, 30);
  const { fits } = await api(`/api/sweeps/${slip.id}/fits`);
  assert.ok(fits.some((f) => f.fit === "slip_slope"), `a fitted slope: ${JSON.stringify(fits)}`);
  assert.equal(await page.locator('figure[data-plot="slip"] g[aria-label="line"] path').count(), 3,
    "Mohr-Coulomb, Karimi-Barrat and the server's fitted line");
  assert.match(await page.locator('figure[data-plot="slip"] .legend').textContent(), /fit: -?[\d.]+°\/α.*Mohr-Coulomb.*Karimi-Barrat/);
  await shoot("slip");
  // Where the theories' friction angles came from is said under the plot, and can be chosen.
  const notes = page.locator("#figure-notes");
  await until("the friction sources said", async () => /φ = .*φ0 = /s.test(await notes.textContent()), 10);
  await page.locator("#friction").selectOption("paper");
  await until("the paper's values, as asked", async () => (await notes.textContent()).includes("asked for (friction=paper)"), 10);
  assert.match(await page.locator('[data-download="fits"]').getAttribute("href"), /fits\.csv\?friction=paper$/);
  await page.goto(`${url}/sweeps/${annealed.id}`);
  const curves = page.locator('figure[data-plot="stress-strain"] g[aria-label="line"] path');
  await until("two stress-strain curves", async () => (await curves.count()) === 2, 30);
  await page.locator('figure[data-map="window_c"] g[aria-label="raster"] image').first().waitFor({ timeout: 30_000 });
  await shoot("annealed");
});

test("the cancel button, reached by keyboard, cancels a running sweep", async () => {
  const created = await api("/api/sweeps", LONG);
  await page.goto(`${url}/`);
  const row = page.locator(`tr[data-sweep-id="${created.id}"]`);
  await until("the sweep to run", async () => (await row.getAttribute("data-status")) === "running", 60);
  const button = row.locator('button[data-action="cancel"]');
  // Keyboard reach from the row's own link. Tabbing in from the top of the page crosses the
  // header's password field, where (once a token is typed) each further Tab took seconds in
  // headless Chromium, observed in CI; the cause is not known.
  await row.locator("a").first().focus();
  await until("the cancel button to take the focus by Tab", async () => {
    await page.keyboard.press("Tab");
    return button.evaluate((b) => b === document.activeElement);
  }, 20);
  await page.keyboard.press("Enter");
  await until("the sweep to show cancelled", async () => (await row.getAttribute("data-status")) === "cancelled", 30);
  assert.ok(await button.isDisabled());
  const summary = await api(`/api/sweeps/${created.id}`);
  assert.equal(summary.counts.queued + summary.counts.leased, 0, JSON.stringify(summary.counts));
});

test("the CSV link downloads the same rows as the API", async () => {
  await page.goto(`${url}/sweeps/${flowId}`);
  const [download] = await Promise.all([page.waitForEvent("download"), page.locator('a[data-download="csv"]').click()]);
  const csv = readFileSync(await download.path(), "utf8").trim().split("\n");
  const json = await api(`/api/sweeps/${flowId}/results.json`);
  const header = csv[0].split(",");
  assert.deepEqual([...header].sort(), Object.keys(json[0]).sort());
  assert.equal(csv.length - 1, json.length);
  const id = header.indexOf("point_id");
  const sigma = header.indexOf("sigma");
  csv.slice(1).forEach((line, i) => {
    const cells = line.split(",");
    assert.equal(Number(cells[id]), json[i].point_id);
    assert.equal(Number(cells[sigma]), json[i].sigma);
  });
});

test("a heatmap renders with its colour bar and is not blank", async () => {
  const created = await api("/api/sweeps", MAPS);
  await until("the lattice point to finish", async () => (await api(`/api/sweeps/${created.id}`)).status === "done", 120);
  const [point] = await api(`/api/sweeps/${created.id}/points`);
  assert.equal(point.status, "done", point.last_error ?? "");
  for (const [where, name] of [[`/sweeps/${created.id}`, "sweep-maps"], [`/points/${point.id}`, "point"]]) {
    await page.goto(`${url}${where}`);
    for (const map of MAPS.base.maps) {
      const image = page.locator(`figure[data-map="${map}"] g[aria-label="raster"] image`);
      await image.waitFor({ timeout: 30_000 });
      const colours = await image.evaluate(async (el) => {
        const img = new Image();
        img.src = el.getAttribute("href");
        await img.decode();
        const canvas = document.createElement("canvas");
        [canvas.width, canvas.height] = [img.width, img.height];
        const g = canvas.getContext("2d");
        g.drawImage(img, 0, 0);
        const px = g.getImageData(0, 0, img.width, img.height).data;
        const distinct = new Set();
        for (let i = 0; i < px.length; i += 4) distinct.add((px[i] << 16) | (px[i + 1] << 8) | px[i + 2]);
        return { distinct: distinct.size, width: img.width };
      });
      assert.equal(colours.width, 16);
      assert.ok(colours.distinct > 8, `${map}: only ${colours.distinct} colours`);
      assert.ok(await page.locator(`figure[data-map="${map}"] svg`).count() >= 2, "no colour bar beside the raster");
    }
    if (name === "point") await page.locator('figure[data-plot="series-stress"] g[aria-label="line"] path').waitFor();
    await shoot(name);
  }
});

test("a point says how it converged and marks its steady state on the stress series", async () => {
  const created = await api("/api/sweeps", CONVERGING);
  await until("the lattice point to finish", async () => (await api(`/api/sweeps/${created.id}`)).status === "done", 120);
  const [point] = await api(`/api/sweeps/${created.id}/points`);
  const { result, provenance } = await api(`/api/points/${point.id}`);
  await page.goto(`${url}/points/${point.id}`);
  const caption = page.locator('figure[data-plot="series-stress"] figcaption');
  await caption.waitFor();
  // What made the result: the worker's build and machine, in a small table.
  const made = await page.locator("#made-by").textContent();
  for (const what of [provenance.git_commit, provenance.isa, provenance.host, provenance.build_profile]) {
    assert.ok(made.includes(what), `${what} not in "${made}"`);
  }
  const steady = result.convergence.equilibration;
  assert.match(await caption.textContent(), new RegExp(`Steady from strain ${String(Number(steady.toPrecision(4)))}`));
  // The steady state's start is a rule on the stress series, the averaged part a shaded band.
  assert.ok(await page.locator('figure[data-plot="series-stress"] g[aria-label="rule"]').count() === 1);
  assert.ok(await page.locator('figure[data-plot="series-stress"] g[aria-label="rect"]').count() === 1);
  const text = await page.locator("dl.params").last().textContent();
  assert.match(text, new RegExp(`converged${result.convergence.converged ? "yes" : "no"}`));
  assert.match(text, /replicas2/);
  assert.match(text, /τ = /, "the correlation behind an error is shown");
  const sigma = result.scalars.find((s) => s.name === "sigma");
  assert.ok(Number.isFinite(sigma.systematic), "a searched mean states its systematic error");
  assert.match(text, /\(ageing\)/, "the systematic error is shown apart from the statistical one");
  await shoot("point-convergence");
  // The sweep's table flags the point's convergence where its numbers are read.
  await page.goto(`${url}/sweeps/${created.id}`);
  const row = page.locator(`#points tr[data-point-id="${point.id}"]`);
  await row.waitFor();
  assert.match(await row.textContent(), new RegExp(result.convergence.converged ? "yes" : "no"));
});

test("a bad submission shows the server's error beside the offending field", async () => {
  await page.goto(`${url}/submit`);
  const example = "fig2_one_site_flow_curves.draft.json";
  await page.selectOption("#example", example);
  await page.locator(`form[data-example="${example}"]`).waitFor();
  const b = page.locator('[id="f-base.B"]');
  await b.fill("500");
  // Choosing the example already shown (the page's default) must not redraw the form over the
  // typed value; it did, after a slow fetch, and the valid example was submitted instead.
  await page.selectOption("#example", example);
  await page.waitForLoadState("networkidle");
  assert.equal(await b.inputValue(), "500");
  await page.locator('button[type="submit"]').click();
  const error = page.locator('[id="e-base.B"]');
  await until("the field error", async () => (await error.textContent()).length > 0, 10);
  assert.match(await error.textContent(), /must be in .*500/);
  assert.equal(await b.getAttribute("aria-invalid"), "true");
  assert.equal(new URL(page.url()).pathname, "/submit");
  await shoot("submit-error");
  // An error inside an axis (`axes.alpha[1]`) lands beside that axis's input.
  await b.fill("1");
  await page.locator('[id="f-axes.alpha"]').fill("[0, 5]");
  await page.locator('button[type="submit"]').click();
  const axisError = page.locator('[id="e-axes.alpha"]');
  await until("the axis error", async () => (await axisError.textContent()).length > 0, 10);
  assert.match(await axisError.textContent(), /5/);
  assert.equal(await error.textContent(), "");
});

test("the submit form offers the schema's fields: a sweep with preset and windows, added through the picker", async () => {
  await page.goto(`${url}/submit`);
  const example = "fig5_slip_angles.draft.json";
  await page.selectOption("#example", example);
  await page.locator(`form[data-example="${example}"]`).waitFor();
  // The example sets both: remove them, so that they come from the picker (the old form's
  // hard-coded list had neither), and shrink the sweep to one small point.
  for (const path of ["base.preset", "base.windows"]) await page.locator(`button[aria-label="Remove ${path}"]`).click();
  await page.locator('[id="f-base.L"]').fill("16");
  await page.locator('[id="f-axes.alpha"]').fill("[0.2]");
  await page.locator('[id="f-seeds"]').fill("1");
  const picker = page.locator('select[aria-label="field to add to base"]');
  const offered = await picker.locator("option").allTextContents();
  assert.ok(offered.includes("preset") && offered.includes("windows"), `${offered}`);
  assert.ok(!offered.includes("k") && !offered.includes("anneal_time"), `fields of other scenes offered: ${offered}`);
  const addField = async (name, value) => {
    await picker.selectOption(name);
    await page.locator('fieldset[data-path="base"] .add button').click();
    await page.locator(`[id="f-base.${name}"]`).fill(value);
  };
  await addField("preset", "draft");
  await addField("windows", "3");
  // The hints come from the schema: meaning, range and the default for this scene and preset.
  const hint = await page.locator('[id="h-base.windows"]').textContent();
  assert.match(hint, /slip windows.*range: integer in \[1, 10000\].*default here: \d+/, hint);
  assert.match(await page.locator('[id="h-base.L"]').textContent(), /even integer in \[4, 4096\].*default here: 64/);
  await shoot("submit-schema-hints");
  await page.locator('button[type="submit"]').click();
  await page.waitForURL(/\/sweeps\/\d+$/, { timeout: 10_000 });
  const id = new URL(page.url()).pathname.split("/").pop();
  await api(`/api/sweeps/${id}/cancel`, {});
  const points = await api(`/api/sweeps/${id}/points`);
  assert.equal(points.length, 1, JSON.stringify(points));
  for (const p of points) {
    assert.equal(p.spec.preset, "draft", JSON.stringify(p.spec));
    assert.equal(p.spec.windows, 3, JSON.stringify(p.spec));
  }
});

test("a panel of figure.json draws as the server gave it: linked dots, error bars, lines, ticks, legend", async () => {
  await page.goto(`${url}/`);
  const drawn = await page.evaluate(async () => {
    const plots = await import("/assets/plots.js");
    const ticks = (values) => values.map((value) => ({ value, label: String(value) }));
    const fig = plots.panel({
      id: "test", title: "A test panel",
      x: { label: "rate", log: true, domain: [0.9, 1.1], ticks: ticks([0.95, 1, 1.05]) },
      y: { label: "stress", log: false, domain: [0, 3], ticks: ticks([0, 1, 2, 3]) },
      layers: [
        { kind: "points", label: "α = 0.2", color: "#0072B2", points: [
          { x: 0.95, y: 1, error: 0.1, point_id: 7 }, { x: 1.05, y: 2, error: null, point_id: 8 }, { x: -1, y: 2, error: null, point_id: 9 }] },
        { kind: "line", label: "fit", color: "#D55E00", dashed: true, points: [[0.95, 1], [1, 1.5], [1.05, 2]] },
      ],
    });
    document.body.append(fig);
    const count = (mark) => fig.querySelectorAll(`g[aria-label="${mark}"] > *`).length;
    return {
      dots: fig.querySelectorAll('g[aria-label="dot"] circle').length, bars: count("rule"), lines: count("line"),
      links: [...fig.querySelectorAll('g[aria-label="dot"] a')].map((a) => a.getAttribute("href")),
      xTicks: [...fig.querySelectorAll('g[aria-label="x-axis tick label"] text')].map((t) => t.textContent),
      legend: fig.querySelector(".legend").textContent, caption: fig.querySelector("figcaption").textContent,
    };
  });
  assert.equal(drawn.dots, 2, "the point off the log axis is left out");
  assert.equal(drawn.bars, 1);
  assert.equal(drawn.lines, 1);
  assert.deepEqual(drawn.links, ["/points/7", "/points/8"]);
  assert.deepEqual(drawn.xTicks, ["0.95", "1", "1.05"]);
  assert.equal(drawn.legend, "α = 0.2fit");
  assert.equal(drawn.caption, "A test panel: 3 points; bars: ±1 standard error; dashed: fit.");
});

test("with --lock-reads the dashboard reads with its token, the event stream and downloads included", async () => {
  const token = "locked-reads-token-0123456789";
  const lockedDir = mkdtempSync(join(tmpdir(), "yieldsweep-browser-locked-"));
  const locked = await startServer(["--data-dir", lockedDir, "--workers", "0", "--lock-reads", "--api-token", token]);
  const p = await newPage();
  try {
    for (const [path, status] of [["/api/sweeps", 401], ["/metrics", 401], ["/healthz", 200], ["/assets/app.js", 200]]) {
      assert.equal((await fetch(`${locked.url}${path}`)).status, status, path);
    }
    const created = await call(locked.url, token, "/api/sweeps", FLOW);
    await p.goto(`${locked.url}/`);
    await until("the token field to ask for the token", async () => /needs the API token/.test(await p.locator("#token-error").textContent()), 10);
    await p.locator("#token").fill(token);
    await p.reload();
    const row = p.locator(`tr[data-sweep-id="${created.id}"]`);
    await row.waitFor({ timeout: 10_000 });
    // The live indicator turns on only when the event stream was let in (by its ?token=).
    await p.locator("#live", { hasText: "● live" }).waitFor({ timeout: 10_000 });
    await row.locator('button[data-action="cancel"]').click();
    await until("the sweep to show cancelled", async () => (await row.getAttribute("data-status")) === "cancelled", 20);
    await p.goto(`${locked.url}/sweeps/${created.id}`);
    const [download] = await Promise.all([p.waitForEvent("download"), p.locator('a[data-download="csv"]').click()]);
    const csv = readFileSync(await download.path(), "utf8").trim().split("\n");
    assert.equal(csv.length, 1 + created.points, "a header and a row per point");
    assert.ok(csv[0].startsWith("point_id,status"), csv[0]);
  } finally {
    await p.close();
    await stopServer(locked.child);
    rmSync(lockedDir, { recursive: true, force: true });
  }
});

test("the submit form shows the dry run's estimate; its core-hours are within 1.5 of what the sweep took", async () => {
  // A server of its own, so that only these points are measured and nothing else runs beside them.
  const dir = mkdtempSync(join(tmpdir(), "yieldsweep-cost-"));
  const own = await startServer(["--data-dir", dir, "--workers", "2"]);
  const token = readFileSync(join(dir, "api.token"), "utf8").trim();
  const ownApi = (path, body) => call(own.url, token, path, body);
  const busySeconds = async () => Number((await (await fetch(`${own.url}/metrics`)).text())
    .match(/^yieldsweep_point_duration_seconds_sum (\S+)$/m)[1]);
  const done = (id) => async () => (await ownApi(`/api/sweeps/${id}`)).status === "done";
  const p = await newPage();
  try {
    const warm = await ownApi("/api/sweeps", costed("warm-up", [0.05, 0.15]));
    await until("the warm-up sweep", done(warm.id), 60);
    const before = await busySeconds();
    await p.goto(`${own.url}/submit`);
    await p.locator("#token").fill(token);
    const example = "fig3_flow_curves.draft.json";
    await p.selectOption("#example", example);
    await p.locator(`form[data-example="${example}"]`).waitFor();
    const want = costed("estimated", [0, 0.1, 0.2, 0.3]);
    for (const name of ["gd", "transient_strain", "window_strain"]) {
      await p.locator('select[aria-label="field to add to base"]').selectOption(name);
      await p.locator('fieldset[data-path="base"] .add button').click();
      await p.locator(`[id="f-base.${name}"]`).fill(String(want.base[name]));
    }
    await p.locator('button[aria-label="Remove axes.gd"]').click();
    await p.locator('[id="f-axes.alpha"]').fill(JSON.stringify(want.axes.alpha));
    await p.locator('[id="f-name"]').fill(want.name);
    const estimate = p.locator("#estimate");
    // Refreshed after each change: the last one is for 4 new points measured on the warm-up's 2.
    await until("the estimate of the edited spec", async () => /4 new/.test(await estimate.textContent())
      && (await estimate.getAttribute("data-state")) === "ready", 20);
    const text = await estimate.textContent();
    assert.match(text, /measured on 2 done points/, text);
    assert.match(text, /on the 2 workers connected now/, text);
    await shoot("submit-estimate", p);
    const coreHours = Number(text.match(/([\d.e+-]+) core-hours/)[1]);
    await p.locator('button[type="submit"]').click();
    await p.waitForURL(/\/sweeps\/\d+$/, { timeout: 10_000 });
    const id = new URL(p.url()).pathname.split("/").pop();
    let etaSeen = false;
    await until("the estimated sweep", async () => {
      etaSeen ||= /left/.test((await p.locator(".eta").allTextContents()).join(""));
      return done(id)();
    }, 60);
    const took = (await busySeconds()) - before;
    const ratio = (coreHours * 3600) / took;
    console.log(`measured: estimate ${(coreHours * 3600).toFixed(2)} core-s, the sweep took ${took.toFixed(2)} s (ratio ${ratio.toFixed(2)})`);
    assert.ok(ratio > 1 / 1.5 && ratio < 1.5, `estimate ${coreHours * 3600} s against ${took} s`);
    assert.ok(etaSeen, "the sweep page showed no time left while it ran");
  } finally {
    await p.close();
    await stopServer(own.child);
    rmSync(dir, { recursive: true, force: true });
  }
});

/** A tiny one-site sweep at bulk modulus `B` over `alphas` (milliseconds a point). */
const oneSite = (name, B, alphas) => ({
  name, base: { model: "one_site", B, window_strain: 20, transient_strain: 5 }, axes: { alpha: alphas }, seeds: 1,
});

/** Submits `specs` and waits for each to finish; resolves to their ids. */
async function finished(specs) {
  const ids = [];
  for (const spec of specs) ids.push((await api("/api/sweeps", spec)).id);
  for (const id of ids) await until(`sweep ${id} to finish`, async () => (await api(`/api/sweeps/${id}`)).status === "done", 60);
  return ids;
}

/** The API token in this page's browser, for the buttons that change things. */
async function withToken() {
  await page.goto(`${url}/`);
  await page.evaluate((t) => localStorage.setItem("yieldsweep.apiToken", t), apiToken);
}

test("comparing two sweeps ticked on the list draws both, each in its colours, a dot per point", async () => {
  const [a, b] = await finished([oneSite("browser test: compare soft", 5, [0, 0.3]), oneSite("browser test: compare stiff", 20, [0, 0.3])]);
  await page.goto(`${url}/`);
  const compare = page.locator("#compare");
  await page.locator(`input[data-compare="${a}"]`).check();
  assert.ok(await compare.isDisabled(), "one sweep is no comparison");
  await page.locator(`input[data-compare="${b}"]`).check();
  await compare.click();
  await page.waitForURL(`${url}/compare?sweeps=${a},${b}`);
  const panel = page.locator("figure[data-plot]").first();
  const dots = panel.locator('g[aria-label="dot"] circle');
  await until("four dots in the comparison", async () => (await dots.count()) === 4, 30);
  const fills = await dots.evaluateAll((cs) => cs.map((c) => getComputedStyle(c).fill));
  assert.equal(new Set(fills).size, 2, `two colours: ${fills}`);
  const legend = await panel.locator(".legend").textContent();
  assert.ok(legend.includes(`#${a} B = 5`) && legend.includes(`#${b} B = 20`), legend);
  assert.equal(await page.locator("#compared tbody tr").count(), 4, "the joined table: a row per point");
  const href = await page.locator('a[data-download="compare-csv"]').getAttribute("href");
  const csv = (await (await fetch(`${url}${href}`)).text()).trim().split("\n");
  assert.ok(csv[0].startsWith("sweep_id,sweep_name,point_id"), csv[0]);
  assert.equal(csv.length, 5);
  await shoot("compare");
});

test("a deleted sweep is gone from the list, and the point it shared stays with the other sweep", async () => {
  const [a, b] = await finished([oneSite("browser test: to delete", 7, [0.05, 0.15]), oneSite("browser test: to keep", 7, [0.15, 0.25])]);
  const [own, shared] = (await api(`/api/sweeps/${a}/points`)).map((p) => p.id);
  await withToken();
  await page.goto(`${url}/sweeps/${a}`);
  await page.locator("summary", { hasText: "Edit tags and note" }).click();
  await page.locator("#edit-tags").fill("scratch, browser-test");
  await page.locator('button[data-action="save"]').click();
  await page.locator('#about .tag[data-tag="scratch"]').waitFor({ timeout: 10_000 });
  page.once("dialog", (d) => d.accept());
  await page.locator('button[data-action="delete"]').click();
  await page.waitForURL(`${url}/`);
  await page.locator(`tr[data-sweep-id="${b}"]`).waitFor({ timeout: 10_000 });
  assert.equal(await page.locator(`tr[data-sweep-id="${a}"]`).count(), 0, "the deleted sweep is not listed");
  assert.equal((await fetch(`${url}/api/points/${own}`)).status, 404, "its own point is gone");
  await page.goto(`${url}/points/${shared}`);
  await page.locator('[data-status="done"]').waitFor({ timeout: 10_000 });
  await page.goto(`${url}/sweeps/${b}`);
  await page.locator(`#points tr[data-point-id="${shared}"] td.status-done`).waitFor({ timeout: 10_000 });
});

/**
 * The sweeps the page-wide checks look at: one-site flow curves (log rate axis, Herschel-Bulkley
 * fits) and lattice points at alpha = 0 with maps, where <e1> is zero by symmetry and its
 * measured value rounding noise (about 1e-12). Submitted once, finished before the first check.
 */
const PAGES_FLOW = {
  name: "browser test: pages, one-site", scene: "one_site_flow_curve",
  base: { k: 0.1, dt: 0.01, transient_strain: 5, window_strain: 100 },
  axes: { alpha: [0, 0.4], gd: { logspace: [-1.5, -0.5, 4] } }, seeds: 1,
};
const PAGES_GOAL = { ...GOAL, name: "browser test: pages, a goal sweep" };
const PAGES_LATTICE = {
  name: "browser test: pages, lattice at alpha = 0", scene: "steady_state",
  base: { model: "lattice", L: 16, alpha: 0, transient_strain: 0.1, window_strain: 0.3, maps: ["accumulated_e2", "e1"] },
  axes: { gd: [0.05, 0.1, 0.2] }, seeds: 1,
};
let pagesSeen = null;

/** The pages every page-wide check visits, with the sweeps behind them finished. */
async function everyPage() {
  pagesSeen ??= (async () => {
    const [flow, lattice, goal] = await finished([PAGES_FLOW, PAGES_LATTICE, PAGES_GOAL]);
    const [point] = await api(`/api/sweeps/${lattice}/points`);
    return ["/", `/sweeps/${flow}`, `/sweeps/${lattice}`, `/sweeps/${goal}`, `/points/${point.id}`, "/submit", `/compare?sweeps=${flow},${lattice}`];
  })();
  return pagesSeen;
}

/** Opens `path` in `p` and waits until its plots, maps and tables have been drawn. */
async function settle(p, path) {
  await p.goto(`${url}${path}`);
  await p.waitForLoadState("networkidle");
  const drawn = { "/sweeps/": "figure[data-plot] svg", "/points/": "figure[data-map] svg", "/compare": "figure[data-plot] svg", "/submit": "#estimate[data-state]" };
  const key = Object.keys(drawn).find((k) => path.startsWith(k));
  if (key) await p.locator(drawn[key]).first().waitFor({ timeout: 30_000 });
  if (path.startsWith("/sweeps/")) await p.locator("#points tbody tr").first().waitFor({ timeout: 30_000 });
  if (path === "/") await p.locator("#sweeps tbody tr[data-sweep-id]").first().waitFor({ timeout: 30_000 });
}

test("no page shows the text null, and no page is wider than the screen at 400 px", async () => {
  const paths = await everyPage();
  const p = await newPage();
  try {
    for (const width of [1280, 400]) {
      await p.setViewportSize({ width, height: 800 });
      for (const path of paths) {
        await settle(p, path);
        const nulls = await p.evaluate(() => {
          const found = [];
          const walk = document.createTreeWalker(document.body, NodeFilter.SHOW_TEXT);
          for (let n = walk.nextNode(); n; n = walk.nextNode()) {
            if (/(^|[^\w"])null/.test(n.textContent) && !n.parentElement.closest("pre")) found.push(`${n.parentElement.tagName}: ${n.textContent}`);
          }
          return found;
        });
        assert.deepEqual(nulls, [], `${path} at ${width} px`);
        const [scroll, inner] = await p.evaluate(() => [document.documentElement.scrollWidth, window.innerWidth]);
        assert.ok(scroll <= inner, `${path} at ${width} px is ${scroll} px wide`);
        if (width === 400) {
          // The header's dark band reaches as far as its white text.
          const [band, content] = await p.locator("header.bar").evaluate((b) => [b.getBoundingClientRect().right,
            Math.max(...[...b.querySelectorAll("*")].map((e) => e.getBoundingClientRect().right))]);
          assert.ok(content <= band + 0.5, `${path}: the header's text reaches ${content} px, its band ${band} px`);
        }
      }
    }
  } finally {
    await p.close();
  }
});

test("every tick label of every plot reads as a number at its place on its axis", async () => {
  const paths = await everyPage();
  const p = await newPage();
  try {
    for (const width of [1280, 400]) {
      await p.setViewportSize({ width, height: 800 });
      for (const path of paths.filter((q) => /^\/(sweeps|points|compare)/.test(q))) {
        await settle(p, path);
        const axes = await p.evaluate(() => {
          const out = [];
          for (const fig of document.querySelectorAll("figure[data-plot], figure[data-map]")) {
            const plot = [...fig.children].find((c) => typeof c.scale === "function");
            const svg = plot?.tagName === "svg" ? plot : plot?.querySelector("svg:last-of-type");
            if (!svg) continue;
            const box = svg.getBoundingClientRect();
            const unit = box.width / svg.viewBox.baseVal.width;
            for (const name of ["x", "y"]) {
              const scale = plot.scale(name);
              const labels = [...svg.querySelectorAll(`g[aria-label="${name}-axis tick label"] text`)].map((t) => {
                const r = t.getBoundingClientRect();
                return { text: t.textContent, at: name === "x" ? (r.left + r.right) / 2 - box.left : (r.top + r.bottom) / 2 - box.top,
                  inside: r.left >= box.left - 0.5 && r.right <= box.right + 0.5 && r.top >= box.top - 0.5 && r.bottom <= box.bottom + 0.5 };
              });
              const value = (text) => Number(text.replace("−", "-"));
              out.push({ plot: fig.dataset.plot ?? fig.dataset.map, name, type: scale.type, labels: labels.map((l) => ({
                ...l, value: value(l.text), expected: scale.apply(value(l.text)) * unit })) });
            }
          }
          return out;
        });
        assert.ok(axes.length >= 2, `${path}: no plot`);
        for (const a of axes) {
          const where = `${path} at ${width} px, ${a.plot} ${a.name} (${a.type})`;
          assert.ok(a.labels.length >= 3, `${where}: ${a.labels.length} labels: ${a.labels.map((l) => l.text)}`);
          for (const l of a.labels) {
            assert.ok(l.text !== "" && Number.isFinite(l.value), `${where}: label "${l.text}" is not a number`);
            assert.ok(l.inside, `${where}: label "${l.text}" is clipped`);
            assert.ok(Math.abs(l.at - l.expected) < 3, `${where}: "${l.text}" drawn at ${l.at.toFixed(1)} px, its value is at ${l.expected.toFixed(1)} px`);
          }
          const values = a.labels.map((l) => l.value);
          assert.equal(new Set(values).size, values.length, `${where}: labels repeat: ${values}`);
        }
      }
    }
  } finally {
    await p.close();
  }
});

test("every response carries the security headers, and no page breaks the content security policy", async () => {
  const paths = await everyPage();
  const flow = paths[1].split("/").pop();
  for (const [path, type] of [["/", "text/html"], ["/api/sweeps", "application/json"], [`/api/sweeps/${flow}/figure.svg`, "image/svg+xml"]]) {
    const r = await fetch(`${url}${path}`);
    assert.equal(r.status, 200, path);
    assert.ok(r.headers.get("content-type").startsWith(type), `${path}: ${r.headers.get("content-type")}`);
    const csp = r.headers.get("content-security-policy") ?? "";
    assert.match(csp, /script-src 'self';/, `${path}: ${csp}`);
    assert.match(csp, /frame-ancestors 'none'/, path);
    assert.equal(r.headers.get("x-content-type-options"), "nosniff", path);
    assert.equal(r.headers.get("x-frame-options"), "DENY", path);
    assert.equal(r.headers.get("referrer-policy"), "no-referrer", path);
  }
  // No inline script and no inline handler in what the server sends.
  const html = await (await fetch(`${url}/`)).text();
  assert.doesNotMatch(html, /<script(?![^>]*\bsrc=)[^>]*>/, "an inline script");
  assert.doesNotMatch(html, /\son\w+=/, "an inline event handler");
  const p = await newPage();
  const violations = [];
  p.on("console", (m) => { if (/Content Security Policy/i.test(m.text())) violations.push(m.text()); });
  await p.addInitScript(() => {
    window.__violations = [];
    document.addEventListener("securitypolicyviolation", (e) => window.__violations.push(`${e.violatedDirective}: ${e.blockedURI}`));
  });
  try {
    for (const path of paths) {
      await settle(p, path);
      violations.push(...await p.evaluate(() => window.__violations.map((v) => `${location.pathname} ${v}`)));
    }
    assert.deepEqual(violations, []);
    // The policy is enforced: an inline script put into the page does not run.
    const ran = await p.evaluate(() => {
      const s = document.createElement("script");
      s.textContent = "window.__inline = true";
      document.body.append(s);
      return window.__inline === true;
    });
    assert.equal(ran, false);
  } finally {
    await p.close();
  }
});

test("the submit form takes a goal and its budget, and shows the goal's expected cost range", async () => {
  const p = await newPage();
  try {
    await p.goto(`${url}/submit`);
    const example = "fig2_one_site_flow_curves.draft.json";
    await p.selectOption("#example", example);
    await p.locator(`form[data-example="${example}"]`).waitFor();
    assert.match(await p.locator('[id="h-goal"]').textContent(), /goals of one_site_flow_curve: herschel_bulkley\.sigma_c, herschel_bulkley\.beta/);
    await p.locator('[id="f-axes.alpha"]').fill("[0, 0.5]");
    await p.locator('[id="f-axes.gd"]').fill('{"range": [0.01, 1], "scale": "log"}');
    await p.locator('[id="f-seeds"]').fill("");
    await p.locator('[id="f-goal"]').fill('{"herschel_bulkley.sigma_c": "0.3%"}');
    await p.locator('[id="f-budget"]').fill('{"core_hours": 0.5}');
    const estimate = p.locator("#estimate");
    await until("the goal's cost range", async () => /The goal: /.test(await estimate.textContent())
      && (await estimate.getAttribute("data-state")) === "ready", 30);
    const text = await estimate.textContent();
    assert.match(text, /^10 points: /, text);
    const range = text.match(/The goal: ([\d.e-]+) to ([\d.e-]+) core-hours, likely ([\d.e-]+), of a budget of 0\.5; .*; (\d+) of 7 simulated runs met the goal/);
    assert.ok(range, text);
    const [low, high, likely] = [1, 2, 3].map((i) => Number(range[i]));
    assert.ok(0 < low && low <= likely && likely <= high && high <= 0.5, text);
    assert.match(text, /How: low: the initial design; likely and high: /, text);
    assert.ok(!/null|undefined|NaN/.test(text), text);
    assert.equal(await p.locator(".field-error").evaluateAll((es) => es.map((e) => e.textContent).join("")), "", "nothing refused");
    await shoot("submit-goal", p);
  } finally {
    await p.close();
  }
});

test("the submit form shows the dry run's estimate without a token, and no token error", async () => {
  const p = await newPage();
  try {
    await p.goto(`${url}/submit`);
    await p.evaluate(() => { localStorage.clear(); sessionStorage.clear(); });
    await p.reload();
    const estimate = p.locator("#estimate");
    await until("the estimate", async () => (await estimate.getAttribute("data-state")) !== null
      && (await estimate.getAttribute("data-state")) !== "loading", 20);
    const text = await estimate.textContent();
    assert.equal(await estimate.getAttribute("data-state"), "ready", text);
    assert.match(text, /\d+ points: \d+ new/, text);
    assert.equal(await p.locator("#token-error").textContent(), "", "nothing was refused: no token error");
    assert.equal(await p.locator("#token").getAttribute("aria-invalid"), null);
  } finally {
    await p.close();
  }
});

/** The cells of the visible rows of `table` (a CSS selector), as text, row by row. */
const visibleRows = (p, table) => p.locator(`${table} tbody tr:not([hidden])`).evaluateAll((rows) =>
  rows.map((r) => [...r.cells].map((c) => c.textContent.trim())));

test("a table sorts by a click on its heading, filters by text, and a reload of its address restores both", async () => {
  const paths = await everyPage();
  const sweepPath = paths[1];
  const p = await newPage();
  try {
    await settle(p, sweepPath);
    const headings = await p.locator("#points thead th").evaluateAll((ths) => ths.map((th) => th.textContent.trim()));
    const sigma = headings.indexOf("⟨σ⟩ ± stat ± sys");
    const alpha = headings.indexOf("alpha");
    assert.ok(sigma > 0 && alpha > 0, `headings: ${headings}`);
    const before = await visibleRows(p, "#points");
    assert.ok(before.length >= 8, `${before.length} rows`);
    const numbers = (rows, at) => rows.map((r) => Number.parseFloat(r[at]));
    const ascending = (xs) => xs.every((x, i) => i === 0 || xs[i - 1] <= x);

    // A click sorts by the column, a second click the other way; the address says which.
    await p.locator("#points thead th button", { hasText: "⟨σ⟩" }).click();
    const up = await visibleRows(p, "#points");
    assert.ok(ascending(numbers(up, sigma)), `ascending <sigma>: ${numbers(up, sigma)}`);
    assert.notDeepEqual(up.map((r) => r[0]), before.map((r) => r[0]), "sorting by <sigma> changed the order");
    assert.equal(await p.locator("#points thead th").nth(sigma).getAttribute("aria-sort"), "ascending");
    await p.locator("#points thead th button", { hasText: "⟨σ⟩" }).click();
    const down = await visibleRows(p, "#points");
    assert.deepEqual(numbers(down, sigma), [...numbers(up, sigma)].reverse(), "the second click reverses it");
    assert.match(new URL(p.url()).searchParams.get("points.sort") ?? "", /^-⟨σ⟩/);

    // Typed text keeps the rows that hold it.
    const filter = p.locator("input.table-filter");
    await filter.fill("0.4");
    const kept = await visibleRows(p, "#points");
    assert.ok(kept.length > 0 && kept.length < down.length, `${kept.length} of ${down.length} rows kept`);
    assert.ok(kept.every((r) => r.join(" ").includes("0.4")), "every row kept holds the text");
    const wanted = down.filter((r) => r[alpha] === "0.4").map((r) => r[0]);
    assert.ok(wanted.every((id) => kept.some((r) => r[0] === id)), `every alpha = 0.4 row is kept: ${wanted}`);
    assert.equal(new URL(p.url()).searchParams.get("points.q"), "0.4");

    // The address alone gives the same view, reloaded.
    await p.reload();
    await p.locator("#points tbody tr:not([hidden])").first().waitFor({ timeout: 30_000 });
    assert.deepEqual(await visibleRows(p, "#points"), kept, "a reload restores the sorted, filtered rows");
    assert.equal(await p.locator("input.table-filter").inputValue(), "0.4");
    await shoot("sweep-table-sorted", p);

    // The sweeps list: a click on # sorts the sweeps newest first, and the address keeps it.
    await settle(p, "/");
    const ids = async () => (await visibleRows(p, "#sweeps")).map((r) => Number(r[1]));
    const listed = await ids();
    await p.locator("#sweeps thead th button", { hasText: "#" }).click();
    await p.locator("#sweeps thead th button", { hasText: "#" }).click();
    const newest = await ids();
    assert.deepEqual(newest, [...listed].sort((a, b) => b - a), `sweeps newest first: ${newest}`);
    await p.reload();
    await p.locator("#sweeps tbody tr[data-sweep-id]").first().waitFor();
    assert.deepEqual(await ids(), newest, "a reload keeps the list's order");
  } finally {
    await p.close();
  }
});

test("the pages at 400 px: the list, a sweep, the submit form and a point", async () => {
  const paths = await everyPage();
  const [list, flow, , point, submit] = paths;
  const p = await newPage();
  try {
    await p.setViewportSize({ width: 400, height: 800 });
    for (const [name, path] of [["narrow-list", list], ["narrow-sweep", flow], ["narrow-submit", submit], ["narrow-point", point]]) {
      await settle(p, path);
      const [scroll, inner] = await p.evaluate(() => [document.documentElement.scrollWidth, window.innerWidth]);
      assert.ok(scroll <= inner, `${path} at 400 px is ${scroll} px wide`);
      await shoot(name, p);
    }
  } finally {
    await p.close();
  }
});
