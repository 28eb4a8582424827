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
except ImportError:  # pandas is optional (`pip install ./clients/python[pandas]`): tables are then lists of dicts.
    pandas = None

try:
    import numpy
except ImportError:  # numpy is optional, except for maps.
    numpy = None

# A sweep with no point left to run.
FINISHED = ("done", "cancelled")


class ApiError(Exception):
    """A refusal or failure of the server, or no server to answer: the HTTP `status` (`None` when
    the server could not be reached) and the fields of its JSON error body, `error` (what went
    wrong), `field` (the bad input, e.g. `axes.gd[1]`, or `authorization`) and `allowed` (what it
    allows), each `None` when the reply has none."""

    def __init__(self, status, error, field=None, allowed=None):
        self.status, self.error, self.field, self.allowed = status, error, field, allowed
        text = str(error)
        # The server's error usually opens with the field (`axes.gd[1]: must be ...`): say each
        # thing once.
        if field and not text.startswith(f"{field}:") and field not in text:
            text = f"{field}: {text}"
        if allowed and allowed not in text:
            text += f" (allowed: {allowed})"
        super().__init__(text if status is None else f"HTTP {status}: {text}")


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
        """Submits the sweep `spec` (a dict, as in docs/SPECS.md) and returns the
        server's reply: `{"id", "points", "new", "reused", ...}`. With `dry_run=True` nothing is
        written and the reply is the plan: each point, new or stored, and its cost. A goal sweep
        (`"goal"` and `"budget"`, docs/ADAPTIVE.md) answers with its initial design and `goal`."""
        path = "/api/sweeps?dry_run=true" if dry_run else "/api/sweeps"
        return self._json(path, body=spec)

    def sweep(self, sweep_id):
        """The sweep's summary: name, scene, status, counts per point status, progress (0..1)."""
        return self._json(f"/api/sweeps/{int(sweep_id)}")

    def wait(self, sweep_id, poll=1.0, timeout=None):
        """Waits until the sweep has no point left to run (status `done` or `cancelled`) and
        returns its summary. A goal sweep is done when its planner stops; its summary's `goal`
        says whether the goal was `met`, the error reached and why it stopped (`reason`). On a
        terminal, a progress bar on stderr follows it (and a goal sweep's error against its goal,
        round by round). Raises `TimeoutError` after `timeout` seconds when given."""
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
        errors, convergence), in the CSV's column order: a pandas DataFrame, or without pandas a
        list of dicts. The cells have the same types either way ([`_table`])."""
        return _table(self._bytes(f"/api/sweeps/{int(sweep_id)}/results.csv"))

    def series(self, sweep_id):
        """Every point's time series in one long table, a `point_id` column first, then `t,
        strain, stress, e1, e3, energy, plastic_events`: a DataFrame, or without pandas a list of
        dicts of numbers."""
        return _table(self._bytes(f"/api/sweeps/{int(sweep_id)}/series.csv"))

    def fits(self, sweep_id):
        """The sweep-level fits over its done points, tidy: one row per fit and alpha, with
        columns `fit, alpha, points`, then each parameter and its error (`sigma_c`,
        `sigma_c_error`, ...), parameters in the order the server lists them. A DataFrame, or
        without pandas a list of dicts. (`GET /api/sweeps/{id}/fits` is the long form.)"""
        reply = self._json(f"/api/sweeps/{int(sweep_id)}/fits")
        rows, columns = {}, ["fit", "alpha", "points"]
        for f in reply["fits"]:
            row = rows.setdefault((f["fit"], f["alpha"]), {"fit": f["fit"], "alpha": f["alpha"], "points": f["points"]})
            row[f["name"]], row[f["name"] + "_error"] = f["value"], f["error"]
            for c in (f["name"], f["name"] + "_error"):
                if c not in columns:
                    columns.append(c)
        full = [{c: row.get(c) for c in columns} for row in rows.values()]
        if pandas is not None:
            return pandas.DataFrame(full, columns=columns)
        return full

    def compare(self, sweep_ids):
        """The results of 2 to 12 sweeps in one table (`/api/compare.csv`): `sweep_id` and
        `sweep_name` first, then the union of their columns, empty where a sweep has none. A
        DataFrame, or without pandas a list of dicts, typed as [`results`]."""
        ids = ",".join(str(int(i)) for i in sweep_ids)
        return _table(self._bytes(f"/api/compare.csv?sweeps={ids}"))

    def figure(self, sweep_id, path):
        """Saves the sweep's figure to `path`, drawn as its extension says: `.svg` or `.png`;
        returns `path`."""
        kind = os.path.splitext(path)[1].lower().lstrip(".")
        if kind not in ("svg", "png"):
            raise ValueError(f"path: a figure is saved as .svg or .png, got {path!r}")
        with self._open(f"/api/sweeps/{int(sweep_id)}/figure.{kind}") as reply, open(path, "wb") as out:
            shutil.copyfileobj(reply, out)
        return path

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
        except (urllib.error.URLError, OSError) as e:
            # A refused connection, an unknown host, a timeout: no server answered.
            reason = getattr(e, "reason", e)
            raise ApiError(None, f"cannot reach the server at {self.url}: {reason}") from None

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


# What `results.csv` puts before a text cell a spreadsheet would run as a formula (`'=...`).
FORMULA_STARTS = ("=", "+", "-", "@", "\t", "\r")


def _table(csv_bytes):
    """A CSV reply as a table of typed columns, the same with or without pandas: a column whose
    every cell is a number is of ints (floats if any is not an integer, or any is empty: NaN),
    one of `true`/`false` is of bools, any other of text (an empty cell: `None`); the formula
    quote of a text cell is removed. Columns keep the CSV's order. A DataFrame with pandas, else
    a list of dicts."""
    reader = csv.reader(io.StringIO(csv_bytes.decode()))
    names = next(reader, [])
    cells = list(reader)
    # A name the CSV repeats (a lattice's `replicas`: the spec's, then the convergence's, the
    # same number) is kept once, the first: a dict cannot hold it twice.
    kept = [i for i, name in enumerate(names) if name not in names[:i]]
    header = [names[i] for i in kept]
    columns = [_column([row[i] if i < len(row) else "" for row in cells]) for i in kept]
    if pandas is not None:
        frame = pandas.DataFrame({name: pandas.Series(col, dtype=_dtype(col)) for name, col in zip(header, columns)})
        return frame[header] if header else frame
    return [dict(zip(header, values)) for values in zip(*columns)] if header else []


def _column(cells):
    """One column's cells, typed as [`_table`] says."""
    filled = [c for c in cells if c != ""]
    try:
        ints = [int(c) for c in filled]
        if len(filled) == len(cells):
            return ints
    except ValueError:
        pass
    try:
        [float(c) for c in filled]
        if filled:
            return [float(c) if c != "" else float("nan") for c in cells]
    except ValueError:
        pass
    if filled and all(c in ("true", "false") for c in filled) and len(filled) == len(cells):
        return [c == "true" for c in cells]
    return [None if c == "" else c[1:] if c[:1] == "'" and c[1:2] in FORMULA_STARTS else c for c in cells]


def _dtype(column):
    """The pandas dtype of a typed column: the same type its cells have without pandas."""
    kinds = {type(v) for v in column}
    if kinds == {int}:
        return "int64"
    if kinds == {float}:
        return "float64"
    if kinds == {bool}:
        return "bool"
    return "object"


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
        goal = summary.get("goal")
        if goal:
            line += f", round {goal['rounds']}"
            if goal.get("error") is not None and goal.get("bound") is not None:
                line += f", goal error {goal['error']:.3g} of {goal['bound']:.3g}"
            if goal.get("reason"):
                line += f" ({goal['reason']})"
        if summary["status"] == "cancelled":
            line += ", cancelled"
        self.stream.write(line)
        self.stream.flush()

    def close(self):
        self.stream.write("\n")
        self.stream.flush()
