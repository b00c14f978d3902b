"""The reliability suite's harness: a real penumbrad on a loopback port with its own data
directory, raw HTTP requests, and an independent check of the data directory on disk.

Python 3 standard library only (run with /usr/bin/python3). The daemon binary comes from
PENUMBRAD, else $PENUMBRA_BUILD_DIR/penumbrad, else build/penumbrad.

What a test can assert with it:
  * Daemon.request(...) -> Response: the status, the headers and the JSON error body
    ({"error": {"code", "message", "field"}}); assert_error() checks all three.
  * store_state(data_dir): every stored file, its size and SHA-256; for each volume file
    (volumes/<id>.pvol) the header parsed and the payload's SHA-256 recomputed against the
    header's payload_sha256, as the file format (server/store/src/volume_file.h) defines it.
    Two states compared equal means nothing stored was lost, added or changed.
  * Daemon.rss_kib(), Daemon.threads(): the process's resident memory and thread count.
  * record(name, value): figures for the suite's summary (printed by run.sh, and written as
    JSON to $RELIABILITY_FIGURES when it is set).
"""

import hashlib
import http.client
import json
import os
import re
import signal
import socket
import struct
import subprocess
import tempfile
import threading
import time
import unittest

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))


def daemon_binary():
    if os.environ.get("PENUMBRAD"):
        return os.environ["PENUMBRAD"]
    build = os.environ.get("PENUMBRA_BUILD_DIR", os.path.join(ROOT, "build"))
    return os.path.join(build, "penumbrad")


# ---------------------------------------------------------------------------------------------
# Figures for the closing summary

_figures = {}
_figures_lock = threading.Lock()


def record(name, value):
    """Keeps a figure (a number, a string or a small dict) for the suite's summary."""
    with _figures_lock:
        _figures[name] = value


def figures():
    with _figures_lock:
        return dict(_figures)


def count(name, n=1):
    """Adds n to a counted figure, e.g. count('bad inputs tried')."""
    with _figures_lock:
        _figures[name] = _figures.get(name, 0) + n


# ---------------------------------------------------------------------------------------------
# Responses


class Response:
    def __init__(self, status, headers, body):
        self.status = status
        self.headers = {k.lower(): v for k, v in headers}
        self.body = body

    def header(self, name, default=None):
        return self.headers.get(name.lower(), default)

    def json(self):
        return json.loads(self.body.decode("utf-8"))

    def error(self):
        """The {"code", "message", "field"} object of an error body, or None."""
        try:
            body = self.json()
        except (ValueError, UnicodeDecodeError):
            return None
        return body.get("error") if isinstance(body, dict) else None

    def __repr__(self):
        return "Response(%d, %r)" % (self.status, self.body[:300])


def assert_error(test, response, status, code, field=None, message_has=()):
    """The response is the daemon's JSON error with this status and code (and field, and
    every string of message_has within its message)."""
    test.assertEqual(response.status, status, response)
    error = response.error()
    test.assertIsNotNone(error, "no JSON error body: %r" % response)
    test.assertEqual(error.get("code"), code, response)
    test.assertTrue(error.get("message"), "an empty message: %r" % response)
    if field is not None:
        test.assertEqual(error.get("field"), field, response)
    for text in (message_has if isinstance(message_has, (list, tuple)) else (message_has,)):
        test.assertIn(text, error.get("message", ""), response)


# ---------------------------------------------------------------------------------------------
# The daemon


class Daemon:
    """One penumbrad process at a time on a data directory that restarts keep."""

    def __init__(self, data_dir, flags=(), token=""):
        self.data_dir = data_dir
        self.flags = list(flags)
        self.token = token
        self.port = None
        self.process = None
        self.log_path = os.path.join(os.path.dirname(data_dir.rstrip("/")),
                                     os.path.basename(data_dir.rstrip("/")) + ".log")
        self._log = None

    # -- lifecycle

    def start(self, extra_flags=(), wait=True, timeout=60):
        """Starts penumbrad on --port 0 and reads the port it prints: the kernel picks it at
        the daemon's own bind, so suites running side by side never race for one. With
        wait=False returns once the port is known, before /healthz is asked."""
        assert self.process is None, "already running"
        self._close_log()
        self._log = open(self.log_path, "ab")
        args = [daemon_binary(), "--port", "0", "--data-dir", self.data_dir,
                "--access-log", "0"] + self.flags + list(extra_flags)
        if self.token:
            args += ["--token", self.token]
        self._log.write(("\n==== start: %s\n" % " ".join(args)).encode())
        self._log.flush()
        start_at = self._log.tell()
        self.port = None
        self.process = subprocess.Popen(args, stdout=self._log, stderr=self._log,
                                        stdin=subprocess.DEVNULL)
        listening = re.compile(rb"penumbrad listening on http://[0-9.]+:([0-9]+)/")
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline and self.process.poll() is None:
            m = listening.search(self.log_bytes()[start_at:])
            if m:
                self.port = int(m.group(1))
                break
            time.sleep(0.05)
        if self.port is None:
            if self.process.poll() is None:
                self.kill9()
                raise RuntimeError("penumbrad printed no port in %d s; log: %s"
                                   % (timeout, self.log_tail()))
            self.process = None
            raise RuntimeError("penumbrad exited at start; log: %s" % self.log_tail())
        if not wait:
            return self
        while time.monotonic() < deadline:
            if self.process.poll() is not None:
                self.process = None
                raise RuntimeError("penumbrad exited at start; log: %s" % self.log_tail())
            try:
                if self.request("GET", "/healthz", timeout=2).status == 200:
                    return self
            except OSError:
                pass
            time.sleep(0.05)
        self.kill9()
        raise RuntimeError("penumbrad did not answer /healthz in %d s; log: %s"
                           % (timeout, self.log_tail()))

    def stop(self, timeout=30):
        """SIGTERM and wait; returns the exit status."""
        if self.process is None:
            return None
        self.process.send_signal(signal.SIGTERM)
        try:
            rc = self.process.wait(timeout)
        except subprocess.TimeoutExpired:
            self.process.kill()
            rc = self.process.wait()
        self.process = None
        self._close_log()
        return rc

    def _close_log(self):
        if self._log is not None:
            self._log.close()
            self._log = None

    def kill9(self):
        if self.process is None:
            return
        self.process.send_signal(signal.SIGKILL)
        self.process.wait()
        self.process = None
        self._close_log()

    def restart(self, extra_flags=()):
        self.stop()
        return self.start(extra_flags)

    def alive(self):
        return self.process is not None and self.process.poll() is None

    def log_bytes(self):
        with open(self.log_path, "rb") as f:
            return f.read()

    def log_tail(self, n=3000):
        return self.log_bytes()[-n:].decode("utf-8", "replace")

    # -- process figures

    def _status_field(self, name):
        with open("/proc/%d/status" % self.process.pid) as f:
            for line in f:
                if line.startswith(name + ":"):
                    return int(line.split()[1])
        return None

    def rss_kib(self):
        return self._status_field("VmRSS")

    def threads(self):
        return self._status_field("Threads")

    # -- HTTP

    def headers(self, extra=None):
        h = {"Host": "127.0.0.1:%d" % self.port}
        if self.token:
            h["Authorization"] = "Bearer " + self.token
        h.update(extra or {})
        return {k: v for k, v in h.items() if v is not None}

    def request(self, method, path, body=None, headers=None, timeout=60, auth=True):
        """One request on a new connection. headers: extra headers (a value None removes
        one); auth=False sends no token."""
        h = self.headers(headers) if auth else dict(headers or {}, Host="127.0.0.1")
        if isinstance(body, (dict, list)):
            body = json.dumps(body).encode()
            h.setdefault("Content-Type", "application/json")
        elif isinstance(body, str):
            body = body.encode()
        conn = http.client.HTTPConnection("127.0.0.1", self.port, timeout=timeout)
        try:
            conn.request(method, path, body=body, headers=h)
            r = conn.getresponse()
            return Response(r.status, r.getheaders(), r.read())
        finally:
            conn.close()

    def render(self, scene, headers=None, timeout=120):
        return self.request("POST", "/v1/render", scene, headers, timeout)

    def upload_raw(self, data, dims, dtype="uint8", timeout=120):
        """POST /v1/volumes of raw bytes; returns the Response."""
        path = "/v1/volumes?dims=%s&dtype=%s" % (",".join(map(str, dims)), dtype)
        return self.request("POST", path, data, {"Content-Type": "application/octet-stream"},
                            timeout)

    def metrics(self):
        """The daemon's unlabelled /metrics series: {name: value}."""
        out = {}
        for line in self.request("GET", "/metrics").body.decode().splitlines():
            if line and not line.startswith("#") and "{" not in line:
                name, _, value = line.rpartition(" ")
                out[name] = float(value)
        return out

    def volume_ids(self):
        r = self.request("GET", "/v1/volumes")
        assert r.status == 200, r
        body = r.json()
        return sorted(v["id"] for v in (body["volumes"] if isinstance(body, dict) else body))

    def connect(self):
        """A raw TCP connection to the daemon (for requests cut short or sent slowly)."""
        return socket.create_connection(("127.0.0.1", self.port), timeout=30)


def scene(volume=None, size=64, slices=64, light=1.0, builtin="cloud", builtin_size=32,
          fmt="png", light_resolution=None):
    """A small, cheap scene: a stored volume by id, else a builtin one."""
    vol = {"id": volume} if volume else {"builtin": builtin, "size": builtin_size}
    quality = {"slices": slices}
    if light_resolution:
        quality["light_resolution"] = light_resolution
    return {
        "volume": vol,
        "camera": {"position": [2.2, 1.4, 2.6], "target": [0, 0, 0], "up": [0, 1, 0],
                   "fov_y_deg": 35},
        "light": {"direction": [0.4, 0.8, 0.3], "intensity": light},
        "transfer_function": {"points": [
            {"value": 0.0, "color": [1, 1, 1], "opacity": 0.0},
            {"value": 1.0, "color": [1, 0.9, 0.8], "opacity": 0.6}]},
        "image": {"width": size, "height": size, "format": fmt},
        "quality": quality,
    }


def random_volume(edge, seed):
    """edge^3 uint8 values, a smooth blob with seeded noise (distinct seeds: distinct ids)."""
    rng = _Lcg(seed)
    out = bytearray(edge ** 3)
    c = (edge - 1) / 2.0
    i = 0
    for z in range(edge):
        for y in range(edge):
            for x in range(edge):
                r2 = ((x - c) ** 2 + (y - c) ** 2 + (z - c) ** 2) / (c * c)
                base = max(0.0, 1.0 - r2) * 200
                out[i] = min(255, int(base) + (rng.next() & 31))
                i += 1
    return bytes(out)


class _Lcg:
    def __init__(self, seed):
        self.state = (seed * 6364136223846793005 + 1442695040888963407) & (2 ** 64 - 1)

    def next(self):
        self.state = (self.state * 6364136223846793005 + 1442695040888963407) & (2 ** 64 - 1)
        return self.state >> 33


# ---------------------------------------------------------------------------------------------
# The data directory, checked independently of the daemon


def sha256_file(path):
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for chunk in iter(lambda: f.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


def check_volume_file(path):
    """Parses a volume file (volume_file.h): magic, header length, JSON header, file size and
    the payload's SHA-256. Returns the header dict; raises AssertionError naming the fault."""
    with open(path, "rb") as f:
        data = f.read()
    name = os.path.basename(path)
    if data[:8] != b"PENVOL1\n":
        raise AssertionError("%s: bad magic" % name)
    (header_bytes,) = struct.unpack("<I", data[8:12])
    header = json.loads(data[12:12 + header_bytes].decode("utf-8"))
    payload = data[12 + header_bytes:]
    if header["id"] + ".pvol" != name:
        raise AssertionError("%s: header id %s" % (name, header["id"]))
    if len(payload) != header["payload_bytes"]:
        raise AssertionError("%s: payload %d bytes, header says %d"
                             % (name, len(payload), header["payload_bytes"]))
    if hashlib.sha256(payload).hexdigest() != header["payload_sha256"]:
        raise AssertionError("%s: payload checksum mismatch" % name)
    return header


def store_state(data_dir):
    """{relative path: (size, sha256)} of every stored file (volumes, phase tables), after
    checking every volume file. Temporary and lock files are left out."""
    state = {}
    for sub in ("volumes", "phase-tables"):
        top = os.path.join(data_dir, sub)
        if not os.path.isdir(top):
            continue
        for name in sorted(os.listdir(top)):
            path = os.path.join(top, name)
            if not os.path.isfile(path) or name.endswith((".part", ".tmp", ".lock")):
                continue
            if sub == "volumes" and name.endswith(".pvol"):
                check_volume_file(path)
            state[sub + "/" + name] = (os.path.getsize(path), sha256_file(path))
    return state


def stored_volume_ids(data_dir):
    top = os.path.join(data_dir, "volumes")
    if not os.path.isdir(top):
        return []
    return sorted(n[:-5] for n in os.listdir(top) if n.endswith(".pvol"))


def leftovers(data_dir):
    """Temporary files left in the data directory (crash leftovers the daemon should clean)."""
    out = []
    for sub in ("tmp", "volumes", "phase-tables"):
        top = os.path.join(data_dir, sub)
        if os.path.isdir(top):
            out += [sub + "/" + n for n in os.listdir(top)
                    if n.endswith((".part", ".tmp")) or sub == "tmp"]
    return sorted(out)


# ---------------------------------------------------------------------------------------------
# A test case with a daemon on a fresh data directory


class DaemonTestCase(unittest.TestCase):
    """setUp makes a temporary directory; self.daemon(flags) starts a daemon in it. The log
    of a failed test is printed; every daemon is stopped at the end."""

    def setUp(self):
        self.work = tempfile.mkdtemp(prefix="penumbra-reliability-")
        self.daemons = []
        self._problems_before = self._problems()

    def _problems(self):
        result = getattr(getattr(self, "_outcome", None), "result", None)
        return len(result.failures) + len(result.errors) if result else 0

    def daemon(self, flags=(), token="", data_dir=None, start=True):
        d = Daemon(data_dir or os.path.join(self.work, "data%d" % len(self.daemons)), flags,
                   token)
        self.daemons.append(d)
        if start:
            d.start()
        return d

    def tearDown(self):
        failed = self._problems() > self._problems_before  # this test's, not the run's
        for d in self.daemons:
            d.stop()
        if failed or os.environ.get("KEEP") == "1":
            for d in self.daemons:
                if os.path.exists(d.log_path):
                    print("---- %s (last lines)\n%s" % (d.log_path, d.log_tail()))
        if os.environ.get("KEEP") != "1":
            subprocess.run(["rm", "-rf", self.work], check=False)

    def assertServing(self, d):
        """The daemon still answers and still renders."""
        self.assertTrue(d.alive(), "penumbrad exited: " + d.log_tail())
        r = d.render(scene(size=32, slices=32))
        self.assertEqual(r.status, 200, r)
        self.assertEqual(r.body[:8], b"\x89PNG\r\n\x1a\n")
