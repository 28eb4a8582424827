"""What the scripts that drive the real service share: a release server on a fresh data directory
with tokens of its own (given by environment, so it writes no token files), and JSON over HTTP
with the API token.

Used by scripts/continuation-study and scripts/adaptive-study.
"""
import json
import os
import subprocess
import tempfile
import urllib.request

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


class Service:
    """yieldsweep-server on 127.0.0.1 (a free port) with `workers` local workers, on the data
    directory `data` (a fresh one by default); `stop()` ends it."""

    def __init__(self, workers, prefix="yieldsweep-", stderr=None, data=None):
        self.data = data or tempfile.mkdtemp(prefix=prefix)
        self.token = "script-api-" + os.urandom(16).hex()
        env = dict(os.environ, YIELDSWEEP_API_TOKEN=self.token, YIELDSWEEP_WORKER_TOKEN="script-worker-" + os.urandom(16).hex())
        self.process = subprocess.Popen(
            [os.path.join(ROOT, "target/release/yieldsweep-server"), "--bind", "127.0.0.1:0", "--data-dir", self.data,
             "--workers", str(workers)],
            stdout=subprocess.PIPE, stderr=stderr, text=True, env=env)
        self.url = None
        while self.url is None:
            line = self.process.stdout.readline()
            if not line:
                raise SystemExit("the server exited before printing its URL")
            if " listening on " in line:
                self.url = line.split(" on ")[1].split(" ")[0]

    def raw(self, path, body=None):
        """The bytes of `path`'s answer (a POST of `body` as JSON when given)."""
        data = None if body is None else json.dumps(body).encode()
        headers = {"content-type": "application/json", "authorization": f"Bearer {self.token}"}
        with urllib.request.urlopen(urllib.request.Request(self.url + path, data=data, headers=headers), timeout=60) as r:
            return r.read()

    def json(self, path, body=None):
        return json.loads(self.raw(path, body))

    def stop(self):
        self.process.terminate()
        self.process.wait(timeout=30)


def build():
    subprocess.run(["cargo", "build", "--release", "-q", "-p", "yieldsweep-server", "-p", "yieldsweep-worker"],
                   cwd=ROOT, check=True)
