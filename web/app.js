// The dashboard's entry: picks the page for the address. Each page is a full load of
// index.html, so links are real links and the back button needs nothing special.

import * as list from "./pages/list.js";
import * as sweep from "./pages/sweep.js";
import * as point from "./pages/point.js";
import * as submit from "./pages/submit.js";
import * as compare from "./pages/compare.js";
import { h, fill } from "./dom.js";
import { setup as setupToken } from "./token.js";

setupToken();
const main = document.getElementById("main");
const path = location.pathname;
let m;
try {
  if (path === "/" || path === "") await list.render(main);
  else if (path === "/submit") await submit.render(main);
  else if (path === "/compare") await compare.render(main);
  else if ((m = path.match(/^\/sweeps\/(\d+)$/))) await sweep.render(main, m[1]);
  else if ((m = path.match(/^\/points\/(\d+)$/))) await point.render(main, m[1]);
  else fill(main, h("h1", {}, "Not found"), h("p", {}, h("a", { href: "/" }, "All sweeps")));
} catch (e) {
  fill(main, h("h1", {}, "Could not load this page"), h("p", { class: "form-error" }, String(e.message ?? e)));
}
