"""The client against a real server: the release `yieldsweep-server` with two local workers on a
temporary data directory, a small sweep of one-site points and one small lattice point with a
map, and every method's answer checked against the raw HTTP reply it comes from. Each test runs
with pandas and numpy when they are installed, and again with the client told they are not.

The server binary: `$YIELDSWEEP_SERVER_BIN`, else `target/release/yieldsweep-server` under
`$CARGO_TARGET_DIR` or the repository; its logs are shown when `YIELDSWEEP_LOG` is set. Run:
`python3 -m unittest discover -s clients/python/tests`.
"""

import io
import json
import os
import subprocess
import sys
import tempfile
import unittest
import urllib.request
import zipfile
from unittest import mock

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

from yieldsweep_client import ApiError, Client  # noqa: E402
from yieldsweep_client import client as client_module  # noqa: E402

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__)))))

ONE_SITE = {
    "name": "client one-site",
    "base": {"model": "one_site", "window_strain": 20, "transient_strain": 5, "series_points": 20},
    "axes": {"alpha": [0.0, 0.3], "gd": [0.1, 1.0]},
}
LATTICE = {
    "name": "client lattice",
    "base": {"model": "lattice", "L": 8, "window_strain": 0.2, "transient_strain": 0.1, "maps": ["e1"],
             "series_points": 10},
}


def server_binary():
    given = os.environ.get("YIELDSWEEP_SERVER_BIN")
    if given:
        return given
    target = os.environ.get("CARGO_TARGET_DIR") or os.path.join(ROOT, "target")
    return os.path.join(target, "release", "yieldsweep-server")


class Server:
    """The release server on 127.0.0.1 (a free port), tokens of its own, two local workers."""

    def __init__(self):
        self.data = tempfile.TemporaryDirectory(prefix="yieldsweep-client-")
        self.token = "client-test-api-" + os.urandom(16).hex()
        env = dict(os.environ, YIELDSWEEP_API_TOKEN=self.token,
                   YIELDSWEEP_WORKER_TOKEN="client-test-worker-" + os.urandom(16).hex())
        self.process = subprocess.Popen(
            [server_binary(), "--bind", "127.0.0.1:0", "--data-dir", self.data.name, "--workers", "2"],
            stdout=subprocess.PIPE, stderr=None if os.environ.get("YIELDSWEEP_LOG") else subprocess.DEVNULL,
            text=True, env=env)
        self.url = None
        for line in self.process.stdout:
            if " listening on " in line:
                self.url = line.split(" on ")[1].split(" ")[0]
                break
        if self.url is None:
            raise RuntimeError("the server exited before printing its URL")

    def raw(self, path):
        """The bytes of a GET, as curl would see them."""
        request = urllib.request.Request(self.url + path, headers={"authorization": f"Bearer {self.token}"})
        with urllib.request.urlopen(request, timeout=60) as reply:
            return reply.read()

    def stop(self):
        self.process.terminate()
        self.process.wait(timeout=30)
        self.process.stdout.close()
        self.data.cleanup()


def setUpModule():
    global SERVER, CLIENT, ONE_SITE_ID, LATTICE_ID
    SERVER = Server()
    CLIENT = Client(SERVER.url, token=SERVER.token)
    ONE_SITE_ID = CLIENT.submit(ONE_SITE)["id"]
    LATTICE_ID = CLIENT.submit(LATTICE)["id"]
    for sweep in (ONE_SITE_ID, LATTICE_ID):
        assert CLIENT.wait(sweep, poll=0.2, timeout=120)["status"] == "done"


def tearDownModule():
    SERVER.stop()


class ClientTests(unittest.TestCase):
    """With whatever of pandas and numpy is installed."""

    def rows(self, table):
        """A table's rows as dicts, whether the client gave a DataFrame or a list."""
        if isinstance(table, list):
            return table
        return [{k: (None if v != v else v) for k, v in row.items()} for row in table.to_dict("records")]

    def test_submit_dry_run_writes_nothing(self):
        before = len(json.loads(SERVER.raw("/api/sweeps")))
        plan = CLIENT.submit(ONE_SITE, dry_run=True)
        self.assertTrue(plan["dry_run"])
        self.assertEqual(plan["total"], 4)
        self.assertTrue(all(p["stored"] == "done" for p in plan["points"]), plan)
        self.assertEqual(len(json.loads(SERVER.raw("/api/sweeps"))), before)

    def test_results_are_the_servers_rows(self):
        raw = json.loads(SERVER.raw(f"/api/sweeps/{ONE_SITE_ID}/results.json"))
        rows = self.rows(CLIENT.results(ONE_SITE_ID))
        self.assertEqual(len(rows), 4)
        for mine, theirs in zip(rows, raw):
            self.assertEqual(set(mine), set(theirs))
            for column in ("point_id", "alpha", "gd", "sigma", "sigma_err", "e1", "status"):
                self.assertEqual(mine[column], theirs[column], column)
        if client_module.pandas is not None:
            header = SERVER.raw(f"/api/sweeps/{ONE_SITE_ID}/results.csv").decode().splitlines()[0].split(",")
            self.assertEqual(list(CLIENT.results(ONE_SITE_ID).columns), header, "the CSV's column order")

    def test_series_is_every_points_series_with_its_id(self):
        rows = self.rows(CLIENT.series(ONE_SITE_ID))
        self.assertEqual(list(rows[0]), ["point_id", "t", "strain", "stress", "e1", "e3", "energy", "plastic_events"])
        points = [p["id"] for p in json.loads(SERVER.raw(f"/api/sweeps/{ONE_SITE_ID}/points"))]
        self.assertEqual(sorted({r["point_id"] for r in rows}), sorted(points))
        for point in points:
            own = SERVER.raw(f"/api/points/{point}/series.csv").decode().splitlines()[1:]
            mine = [r for r in rows if r["point_id"] == point]
            self.assertEqual(len(mine), len(own))
            self.assertGreater(len(own), 5)
            for row, line in zip(mine, own):
                self.assertEqual([float(row[k]) for k in list(row)[1:]], [float(x) for x in line.split(",")])

    def test_fits_are_the_servers_in_tidy_form(self):
        raw = json.loads(SERVER.raw(f"/api/sweeps/{ONE_SITE_ID}/fits"))["fits"]
        rows = self.rows(CLIENT.fits(ONE_SITE_ID))
        self.assertEqual(len(rows), len({(f["fit"], f["alpha"]) for f in raw}))
        if rows:
            self.assertEqual(list(rows[0])[:3], ["fit", "alpha", "points"])
        for f in raw:
            (row,) = [r for r in rows if (r["fit"], r["alpha"]) == (f["fit"], f["alpha"])]
            self.assertEqual((row[f["name"]], row[f["name"] + "_error"], row["points"]),
                             (f["value"], f["error"], f["points"]))

    def test_compare_joins_the_sweeps_and_unquotes_formulas(self):
        named = CLIENT.submit(dict(ONE_SITE, name="=HYPERLINK(\"http://x\")"))["id"]
        raw = SERVER.raw(f"/api/compare.csv?sweeps={ONE_SITE_ID},{named}").decode()
        self.assertIn("'=HYPERLINK", raw, "the CSV quotes a formula")
        rows = self.rows(CLIENT.compare([ONE_SITE_ID, named]))
        self.assertEqual(len(rows), 8)
        self.assertEqual(list(rows[0])[:2], ["sweep_id", "sweep_name"])
        self.assertEqual({r["sweep_name"] for r in rows}, {ONE_SITE["name"], "=HYPERLINK(\"http://x\")"})

    def test_figures_are_the_routes_bytes(self):
        with tempfile.TemporaryDirectory() as out:
            svg = CLIENT.figure(ONE_SITE_ID, os.path.join(out, "f.svg"))
            with open(svg, "rb") as f:
                self.assertEqual(f.read(), SERVER.raw(f"/api/sweeps/{ONE_SITE_ID}/figure.svg"))
            png = CLIENT.figure(ONE_SITE_ID, os.path.join(out, "f.png"))
            with open(png, "rb") as f:
                self.assertEqual(f.read(8), b"\x89PNG\r\n\x1a\n")
            with self.assertRaisesRegex(ValueError, "svg or .png"):
                CLIENT.figure(ONE_SITE_ID, os.path.join(out, "f.pdf"))

    def test_maps_are_the_stored_arrays(self):
        (point,) = json.loads(SERVER.raw(f"/api/sweeps/{LATTICE_ID}/points"))
        if client_module.numpy is None:
            with self.assertRaisesRegex(ImportError, "needs numpy"):
                CLIENT.maps(point["id"])
            return
        maps = CLIENT.maps(point["id"])
        self.assertEqual(list(maps), ["e1"])
        self.assertEqual(maps["e1"].shape, (8, 8))
        self.assertEqual(maps["e1"].dtype.name, "float64")
        raw = client_module.numpy.load(io.BytesIO(SERVER.raw(f"/api/points/{point['id']}/maps/e1.npy")))
        self.assertTrue((maps["e1"] == raw).all())

    def test_bundle_holds_the_routes_bytes(self):
        with tempfile.TemporaryDirectory() as out:
            path = CLIENT.bundle(LATTICE_ID, os.path.join(out, "sweep.zip"))
            with zipfile.ZipFile(path) as z:
                self.assertIsNone(z.testzip())
                (point,) = json.loads(SERVER.raw(f"/api/sweeps/{LATTICE_ID}/points"))
                self.assertEqual(z.namelist(), [
                    "README.txt", "spec.json", "results.csv", "fits.json", "series.csv",
                    f"maps/{point['id']}_e1.npy", "provenance.json", "figure.svg"])
                self.assertEqual(z.read("results.csv"), SERVER.raw(f"/api/sweeps/{LATTICE_ID}/results.csv"))
                self.assertEqual(z.read("series.csv"), SERVER.raw(f"/api/sweeps/{LATTICE_ID}/series.csv"))
                self.assertEqual(z.read(f"maps/{point['id']}_e1.npy"), SERVER.raw(f"/api/points/{point['id']}/maps/e1.npy"))
                self.assertEqual(json.loads(z.read("fits.json")), json.loads(SERVER.raw(f"/api/sweeps/{LATTICE_ID}/fits")))
                self.assertEqual(z.read("figure.svg"), SERVER.raw(f"/api/sweeps/{LATTICE_ID}/figure.svg"))
                self.assertEqual(json.loads(z.read("spec.json"))["base"], LATTICE["base"])
                provenance = json.loads(z.read("provenance.json"))
                stored = CLIENT.point(point["id"])
                self.assertEqual(provenance["points"], [
                    {"point_id": point["id"], "key": stored["key"],
                     "solver_version": provenance["solver_version"], "provenance": stored["provenance"]}])
                # What made the result, as the worker said it.
                self.assertEqual(provenance["points"][0]["provenance"]["build_profile"], "release")
                for name in z.namelist()[1:]:
                    self.assertIn(name.split("/")[0], z.read("README.txt").decode(), "README names it")

    def test_refusals_carry_the_servers_error(self):
        bad = dict(ONE_SITE, axes={"gd": [0.1, -1]})
        with self.assertRaises(ApiError) as refused:
            CLIENT.submit(bad)
        self.assertEqual((refused.exception.status, refused.exception.field), (422, "axes.gd[1]"))
        self.assertTrue(refused.exception.allowed)
        with self.assertRaises(ApiError) as unknown:
            CLIENT.sweep(999)
        self.assertEqual(unknown.exception.status, 404)
        with mock.patch.dict(os.environ, {"YIELDSWEEP_TOKEN": ""}):
            with self.assertRaises(ApiError) as anonymous:
                Client(SERVER.url).submit(ONE_SITE)
        self.assertEqual((anonymous.exception.status, anonymous.exception.field), (401, "authorization"))

    def test_an_error_says_each_thing_once(self):
        bad = dict(ONE_SITE, axes={"gd": [0.1, -1]})
        with self.assertRaises(ApiError) as refused:
            CLIENT.submit(bad)
        text = str(refused.exception)
        self.assertTrue(text.startswith("HTTP 422: axes.gd[1]"), text)
        self.assertEqual(text.count("axes.gd[1]"), 1, text)
        self.assertEqual(text.count(refused.exception.allowed), 1, text)

    def test_an_unreachable_server_raises_api_error_naming_it(self):
        # A port nothing listens on: the server's own, after a server stopped (port 9 is discard).
        client = Client("http://127.0.0.1:9", timeout=5)
        with self.assertRaises(ApiError) as unreachable:
            client.sweep(1)
        self.assertIsNone(unreachable.exception.status)
        self.assertIn("cannot reach the server at http://127.0.0.1:9", str(unreachable.exception))

    def test_the_token_comes_from_the_environment(self):
        with mock.patch.dict(os.environ, {"YIELDSWEEP_TOKEN": SERVER.token}):
            self.assertEqual(Client(SERVER.url).submit(ONE_SITE)["reused"], 4)

    def test_wait_draws_a_progress_bar_on_a_terminal_only(self):
        class Terminal(io.StringIO):
            def isatty(self):
                return True

        for stream, drawn in ((Terminal(), True), (io.StringIO(), False)):
            with mock.patch.object(sys, "stderr", stream):
                CLIENT.wait(ONE_SITE_ID)
            self.assertEqual("100%  4/4 done" in stream.getvalue(), drawn, stream.getvalue())


    def test_a_goal_sweep_is_waited_for_until_its_planner_stops(self):
        class Terminal(io.StringIO):
            def isatty(self):
                return True

        spec = {
            "name": "client goal", "scene": "one_site_flow_curve", "base": {"preset": "draft"},
            "axes": {"alpha": [0.0], "gd": {"range": [0.01, 1], "scale": "log"}},
            "goal": {"herschel_bulkley.sigma_c": "1%"}, "budget": {"core_hours": 0.5},
        }
        reply = CLIENT.submit(spec)
        self.assertEqual(reply["goal"]["rounds"], 1, reply)
        stream = Terminal()
        with mock.patch.object(sys, "stderr", stream):
            summary = CLIENT.wait(reply["id"], poll=0.2, timeout=120)
        goal = summary["goal"]
        self.assertEqual((summary["status"], goal["reason"], goal["met"]), ("done", "met", True), summary)
        self.assertLessEqual(goal["error"], goal["bound"])
        self.assertIn("goal error", stream.getvalue())
        self.assertIn("(met)", stream.getvalue())


class WithoutPandasOrNumpy(ClientTests):
    """The same, with the client told pandas and numpy are missing."""

    def setUp(self):
        for name in ("pandas", "numpy"):
            patch = mock.patch.object(client_module, name, None)
            patch.start()
            self.addCleanup(patch.stop)

    def test_tables_are_lists_of_dicts(self):
        self.assertIsInstance(CLIENT.results(ONE_SITE_ID), list)
        series = CLIENT.series(ONE_SITE_ID)
        self.assertIsInstance(series[0]["point_id"], int)
        self.assertIsInstance(series[0]["stress"], float)


def column_types(rows):
    """Per column, the Python types of its cells that are not missing (`None` or NaN)."""
    types = {}
    for row in rows:
        for k, v in row.items():
            types.setdefault(k, set())
            if v is not None and v == v:
                types[k].add(type(v).__name__)
    return types


@unittest.skipIf(client_module.pandas is None, "pandas is not installed")
class SameTypesWithAndWithoutPandas(unittest.TestCase):
    """The same table, read with pandas and without: the same columns, order and cell types (a
    target was a dict without pandas and a string with it; the keys were alphabetical)."""

    def test_results_series_fits_and_comparisons(self):
        reads = {
            "results": lambda: CLIENT.results(ONE_SITE_ID),
            "lattice results": lambda: CLIENT.results(LATTICE_ID),
            "series": lambda: CLIENT.series(ONE_SITE_ID),
            "fits": lambda: CLIENT.fits(ONE_SITE_ID),
            "compare": lambda: CLIENT.compare([ONE_SITE_ID, LATTICE_ID]),
        }
        for what, read in reads.items():
            frame = read()
            with mock.patch.object(client_module, "pandas", None):
                plain = read()
            framed = ClientTests.rows(None, frame)
            if plain:
                self.assertEqual(list(frame.columns), list(plain[0]), what)
            self.assertEqual(column_types(framed), column_types(plain), what)
            self.assertEqual(len(framed), len(plain), what)
        # The lattice point's targets: the CSV's text, with pandas or without.
        self.assertIsInstance(CLIENT.results(LATTICE_ID)["target"][0], str)
        with mock.patch.object(client_module, "pandas", None):
            self.assertIsInstance(CLIENT.results(LATTICE_ID)[0]["target"], str)


if __name__ == "__main__":
    unittest.main()
