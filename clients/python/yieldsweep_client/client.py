"""The client: one object per server, one method per thing a notebook wants from it."""

import csv
import io
import json
import os
import shutil
import sys
import time
import urllib.error
import urllib.request

try:
    import pandas
except ImportError:  # pandas is optional: tables are then lists of dicts.
    pandas = None

try:
    import numpy
except ImportError:  # numpy is optional, except for maps.
    numpy = None

# A sweep with no point left to run.
FINISHED = ("done", "cancelled")


class ApiError(Exception):
    """A refusal or failure of the server: the HTTP `status` and the fields of its JSON error
    body, `error` (what went wrong), `field` (the bad input, e.g. `axes.gd[1]`, or
    `authorization`) and `allowed` (what it allows), each `None` when the reply has none."""

    def __init__(self, status, error, field=None, allowed=None):
        self.status, self.error, self.field, self.allowed = status, error, field, allowed
        where = f" (field {field}; allowed: {allowed})" if field else ""
        super().__init__(f"HTTP {status}: {error}{where}")


class Client:
    """A yieldsweep server at `url` (e.g. `http://127.0.0.1:8080`).

    `token` is the API token (`data/api.token` of the server), needed to submit and, on a server
    run with `--lock-reads`, to read; without it, the environment's `YIELDSWEEP_TOKEN`. Each
    request waits at most `timeout` seconds for the server.
    """

    def __init__(self, url, token=None, timeout=60):
        self.url = url.rstrip("/")
        self.token = token if token is not None else os.environ.get("YIELDSWEEP_TOKEN")
        self.timeout = timeout

    # Sweeps

    def submit(self, spec, dry_run=False):
        """Submits the sweep `spec` (a dict, as in the README's "Sweep specs") and returns the
        server's reply: `{"id", "points", "new", "reused", ...}`. With `dry_run=True` nothing is
        written and the reply is the plan: each point, new or stored, and its cost."""
        path = "/api/sweeps?dry_run=true" if dry_run else "/api/sweeps"
        return self._json(path, body=spec)

    def sweep(self, sweep_id):
        """The sweep's summary: name, scene, status, counts per point status, progress (0..1)."""
        return self._json(f"/api/sweeps/{int(sweep_id)}")

    def wait(self, sweep_id, poll=1.0, timeout=None):
        """Waits until the sweep has no point left to run (status `done` or `cancelled`) and
        returns its summary. On a terminal, a progress bar on stderr follows it. Raises
        `TimeoutError` after `timeout` seconds when given."""
        bar = _ProgressBar(sys.stderr) if sys.stderr.isatty() else None
        start = time.monotonic()
        while True:
            summary = self.sweep(sweep_id)
            if bar:
                bar.show(summary)
            if summary["status"] in FINISHED:
                if bar:
                    bar.close()
                return summary
            if timeout is not None and time.monotonic() - start > timeout:
                if bar:
                    bar.close()
                raise TimeoutError(f"sweep {sweep_id} still {summary['status']} after {timeout} s")
            time.sleep(poll)

    def results(self, sweep_id):
        """One row per point (the columns of `results.csv`: parameters, observables with their
        errors, convergence): a pandas DataFrame in the CSV's column order, or without pandas the
        rows of `results.json` as a list of dicts."""
        if pandas is not None:
            return pandas.read_csv(io.BytesIO(self._bytes(f"/api/sweeps/{int(sweep_id)}/results.csv")))
        return self._json(f"/api/sweeps/{int(sweep_id)}/results.json")

    def series(self, sweep_id):
        """Every point's time series in one long table, a `point_id` column first, then `t,
        strain, stress, e1, e3, energy, plastic_events`: a DataFrame, or without pandas a list of
        dicts of numbers."""
        text = self._bytes(f"/api/sweeps/{int(sweep_id)}/series.csv")
        if pandas is not None:
            return pandas.read_csv(io.BytesIO(text))
        return [{k: _number(v) for k, v in row.items()} for row in csv.DictReader(io.StringIO(text.decode()))]

    def fits(self, sweep_id):
        """The sweep-level fits over its done points: `{"sweep_id", "scene", "done_points",
        "fits": [{"fit", "alpha", "name", "value", "error", "points"}]}`."""
        return self._json(f"/api/sweeps/{int(sweep_id)}/fits")

    def bundle(self, sweep_id, path):
        """Downloads the sweep's data supplement (`bundle.zip`: spec, results, fits, series, maps,
        provenance, figure; its `README.txt` names each file) to `path`, streamed; returns
        `path`."""
        with self._open(f"/api/sweeps/{int(sweep_id)}/bundle.zip") as reply, open(path, "wb") as out:
            shutil.copyfileobj(reply, out)
        return path

    # Points

    def point(self, point_id):
        """One point: status, spec, result (scalars with errors, convergence, the names of its
        maps), links."""
        return self._json(f"/api/points/{int(point_id)}")

    def maps(self, point_id):
        """The point's maps as numpy arrays (float64, `L x L`, axis 0 = x), by name. Needs numpy."""
        if numpy is None:
            raise ImportError("Client.maps needs numpy for its arrays: python3 -m pip install numpy")
        names = (self.point(point_id).get("result") or {}).get("maps", [])
        return {
            name: numpy.load(io.BytesIO(self._bytes(f"/api/points/{int(point_id)}/maps/{name}.npy")))
            for name in names
        }

    # HTTP

    def _open(self, path, body=None):
        """The reply to `path` (a POST of `body` as JSON when given); an error reply raises
        `ApiError`."""
        headers = {"accept": "application/json"}
        data = None
        if body is not None:
            data = json.dumps(body).encode()
            headers["content-type"] = "application/json"
        if self.token:
            headers["authorization"] = f"Bearer {self.token}"
        request = urllib.request.Request(self.url + path, data=data, headers=headers)
        try:
            return urllib.request.urlopen(request, timeout=self.timeout)
        except urllib.error.HTTPError as e:
            raise _api_error(e) from None

    def _bytes(self, path, body=None):
        with self._open(path, body) as reply:
            return reply.read()

    def _json(self, path, body=None):
        return json.loads(self._bytes(path, body))


def _api_error(reply):
    """The `ApiError` of an HTTP error reply: its JSON error body, or its text."""
    text = reply.read().decode(errors="replace")
    try:
        body = json.loads(text)
    except ValueError:
        body = None
    if not isinstance(body, dict):
        return ApiError(reply.code, text.strip() or reply.reason)
    return ApiError(reply.code, body.get("error"), body.get("field"), body.get("allowed"))


def _number(cell):
    """A CSV cell as an int, a float, or `None` when empty."""
    if cell == "":
        return None
    try:
        return int(cell)
    except ValueError:
        return float(cell)


class _ProgressBar:
    """One line on a terminal, redrawn in place: `[#####.....] 50%  12/24 done, 1 failed`."""

    WIDTH = 30

    def __init__(self, stream):
        self.stream = stream

    def show(self, summary):
        counts = summary["counts"]
        filled = round(self.WIDTH * min(max(counts["progress"], 0.0), 1.0))
        bar = "#" * filled + "." * (self.WIDTH - filled)
        line = f"\rsweep {summary['id']} [{bar}] {100 * counts['progress']:3.0f}%  {counts['done']}/{counts['total']} done"
        if counts["failed"]:
            line += f", {counts['failed']} failed"
        if summary["status"] == "cancelled":
            line += ", cancelled"
        self.stream.write(line)
        self.stream.flush()

    def close(self):
        self.stream.write("\n")
        self.stream.flush()
