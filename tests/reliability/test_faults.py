"""Faults: kill -9 during uploads and renders, a full disk, slow and disconnecting clients,
renders past their deadline. Each test asserts the status, the error code and message, and
that stored data is unchanged (harness.store_state: every volume file checked against its own
checksum), and records what it injected and what the daemon survived.

Run with tests/reliability/suite.py [BUILD_DIR] -k Faults (or the whole suite). The full-disk
tests mount a 4 MiB tmpfs and so need root (CI runs as root): without it they fail, saying so.
"""

import hashlib
import http.client
import json
import math
import os
import random
import select
import socket
import subprocess
import threading
import time
import unittest

import harness

PNG = b"\x89PNG\r\n\x1a\n"


# ---------------------------------------------------------------------------------------------
# Raw HTTP, for requests sent in pieces, cut short or abandoned


def request_bytes(d, method, path, body=b"", headers=None):
    h = d.headers(headers)
    h["Content-Length"] = str(len(body))
    lines = ["%s %s HTTP/1.1" % (method, path)] + ["%s: %s" % kv for kv in h.items()]
    return ("\r\n".join(lines) + "\r\n\r\n").encode() + body


def read_response(sock):
    """The response on a socket, or None when the connection ended first."""
    data = b""
    try:
        while b"\r\n\r\n" not in data:
            chunk = sock.recv(65536)
            if not chunk:
                return None
            data += chunk
        head, _, rest = data.partition(b"\r\n\r\n")
        lines = head.decode("latin-1").split("\r\n")
        status = int(lines[0].split()[1])
        headers = [tuple(p.strip() for p in line.split(":", 1)) for line in lines[1:]
                   if ":" in line]
        length = int(dict((k.lower(), v) for k, v in headers).get("content-length", "0"))
        while len(rest) < length:
            chunk = sock.recv(65536)
            if not chunk:
                return None
            rest += chunk
        return harness.Response(status, headers, rest[:length])
    except OSError:
        return None


def noise(edge, seed):
    """edge^3 seeded random uint8 values (fast; distinct seeds give distinct volumes)."""
    return random.Random(seed).randbytes(edge ** 3)


def table_csv(k, step=5):
    """An RGB phase table (angle, r, g, b), distinct for each k."""
    rows = ["angle, r, g, b"]
    for a in range(0, 181, step):
        c = math.cos(math.radians(a))
        rows.append("%d, %.6f, 1, %.6f" % (a, 1.5 + (0.2 + 0.001 * k) * c, 1.5 - 0.3 * c))
    return "\n".join(rows) + "\n"


def sha256(data):
    return hashlib.sha256(data).hexdigest()


def log_since_last_start(d):
    text = d.log_bytes().decode("utf-8", "replace")
    return text[text.rfind("==== start"):]


def table_ids(d):
    r = d.request("GET", "/v1/phase-tables")
    assert r.status == 200, r
    return sorted(t["id"] for t in r.json())


def stored_table_ids(data_dir):
    top = os.path.join(data_dir, "phase-tables")
    if not os.path.isdir(top):
        return []
    return sorted(n[:-6] for n in os.listdir(top) if n.endswith(".table"))


def metric(d, name):
    return d.metrics().get(name)


def p99(values):
    values = sorted(values)
    return values[min(len(values) - 1, int(math.ceil(0.99 * len(values))) - 1)]


class Upload(threading.Thread):
    """One upload on its own connection: `sent` is set once the body (or the part of it that
    is sent: `cut` bytes) is written; `response` is the answer, if one came."""

    def __init__(self, d, path, body, content_type="application/octet-stream", cut=None):
        super().__init__(daemon=True)
        self.data = request_bytes(d, "POST", path, body, {"Content-Type": content_type})
        if cut is not None:
            self.data = self.data[:len(self.data) - len(body) + cut]
        self.body, self.cut, self.port = body, cut, d.port
        self.sent = threading.Event()
        self.response = None

    def run(self):
        try:
            with socket.create_connection(("127.0.0.1", self.port), timeout=60) as s:
                s.sendall(self.data)
                self.sent.set()
                if self.cut is None:
                    self.response = read_response(s)
                else:
                    s.recv(1)  # waits for the daemon to die
        except OSError:
            pass
        finally:
            self.sent.set()


# ---------------------------------------------------------------------------------------------


class KillNine(harness.DaemonTestCase):
    """kill -9 while uploads are being received, parsed, written, fsynced and renamed, and
    while renders are queued and running; then a restart on the same data directory."""

    def check_after_restart(self, d, before_kill):
        """The restarted daemon: its index is the disk's, nothing is left over or damaged,
        and the disk is what it was when the daemon died."""
        self.assertEqual(harness.leftovers(d.data_dir), [], "leftovers after the restart")
        self.assertEqual(harness.store_state(d.data_dir), before_kill)
        self.assertEqual(d.volume_ids(), harness.stored_volume_ids(d.data_dir))
        self.assertEqual(table_ids(d), stored_table_ids(d.data_dir))
        log = log_since_last_start(d)
        self.assertNotIn("damaged", log)
        self.assertNotIn("corrupt", log)

    def test_kill9_during_uploads_then_restart(self):
        d = self.daemon(["--threads", "32"])
        acked_volumes, acked_tables = {}, {}  # id -> payload / text sha256
        for seed in (1, 2):
            body = noise(20, seed)
            r = d.upload_raw(body, (20, 20, 20))
            self.assertEqual(r.status, 201, r)
            acked_volumes[r.json()["id"]] = sha256(body)
        # Where the kill landed for the big upload (128^3: parsed, hashed, written, fsynced).
        landed = {"before its file": 0, "mid-write (a .part left)": 0,
                  "renamed, not answered": 0, "answered": 0}
        delays = ["mid-body", 0, 5, 15, 30, 60, 100, 160, 230, 300]
        faults = 0
        for rnd, delay in enumerate(delays):
            before = harness.store_state(d.data_dir)
            edge = 128 if rnd % 2 == 0 else 112
            big = noise(edge, 1000 + rnd)
            smalls = [noise(24, 100 * rnd + i) for i in range(3)]
            table = table_csv(rnd).encode()
            cut_body = noise(96, 5000 + rnd)
            cut_all = delay == "mid-body"
            uploads = [Upload(d, "/v1/volumes?dims=%d,%d,%d&dtype=uint8" % ((edge,) * 3), big,
                              cut=len(big) // 2 if cut_all else None)]
            uploads += [Upload(d, "/v1/volumes?dims=24,24,24&dtype=uint8", b,
                               cut=len(b) // 3 if cut_all else None) for b in smalls]
            uploads.append(Upload(d, "/v1/phase-tables", table, "text/csv",
                                  cut=len(table) // 2 if cut_all else None))
            uploads.append(Upload(d, "/v1/volumes?dims=96,96,96&dtype=uint8", cut_body,
                                  cut=len(cut_body) // 2))
            for u in uploads:
                u.start()
            for u in uploads:
                self.assertTrue(u.sent.wait(30))
            time.sleep((delay if not cut_all else 200) / 1000.0)
            d.kill9()
            faults += 1
            for u in uploads:
                u.join(30)

            # Before the restart: every volume file on disk is whole (its checksum holds),
            # nothing stored before is changed, and only this round's uploads were added.
            partial = [p for p in harness.leftovers(d.data_dir) if p.endswith(".part")]
            state = harness.store_state(d.data_dir)
            for path, entry in before.items():
                self.assertEqual(state.get(path), entry, "%s changed by the kill" % path)
            allowed = {sha256(b) for b in [big] + smalls}
            for path in set(state) - set(before):
                if path.startswith("volumes/"):
                    header = harness.check_volume_file(os.path.join(d.data_dir, path))
                    self.assertIn(header["payload_sha256"], allowed, path)
                else:
                    self.assertEqual(state[path][1], sha256(table), path)
            self.assertNotIn(sha256(cut_body),
                             [harness.check_volume_file(os.path.join(d.data_dir, p))
                              ["payload_sha256"] for p in state if p.startswith("volumes/")])
            # Every upload answered 201 is on disk.
            for u in uploads:
                if u.response is None:
                    continue
                self.assertIn(u.response.status, (201,), u.response)
                info = u.response.json()
                if u.body is table:
                    acked_tables[info["id"]] = sha256(table)
                else:
                    acked_volumes[info["id"]] = sha256(u.body)
            for vid, digest in acked_volumes.items():
                path = os.path.join(d.data_dir, "volumes", vid + ".pvol")
                self.assertTrue(os.path.exists(path), "acknowledged volume %s lost" % vid)
                self.assertEqual(harness.check_volume_file(path)["payload_sha256"], digest)
            for tid, digest in acked_tables.items():
                self.assertEqual(state.get("phase-tables/%s.table" % tid, (0, ""))[1], digest,
                                 "acknowledged phase table %s lost" % tid)
            big_ids = [p for p in set(state) - set(before)
                       if p.startswith("volumes/") and harness.check_volume_file(
                           os.path.join(d.data_dir, p))["payload_sha256"] == sha256(big)]
            if uploads[0].response is not None:
                landed["answered"] += 1
            elif big_ids:
                landed["renamed, not answered"] += 1
            elif any(p.startswith("tmp/") and p.endswith(".part") for p in partial):
                landed["mid-write (a .part left)"] += 1
            else:
                landed["before its file"] += 1

            d.start()
            self.check_after_restart(d, state)
            # Each volume stored this round, and one from before, renders.
            new_ids = sorted(p[8:-5] for p in set(state) - set(before)
                             if p.startswith("volumes/"))
            for vid in new_ids + [sorted(acked_volumes)[rnd % len(acked_volumes)]]:
                r = d.render(harness.scene(volume=vid, size=32, slices=24))
                self.assertEqual(r.status, 200, r)
                self.assertEqual(r.body[:8], PNG)
        harness.count("faults injected", faults)
        harness.count("faults survived", faults)
        harness.record("kill -9 during uploads: rounds", len(delays))
        harness.record("kill -9 during uploads: where the 2 MiB upload was", landed)
        harness.record("kill -9 during uploads: acknowledged and kept",
                       "%d volumes, %d phase tables" % (len(acked_volumes), len(acked_tables)))

    def test_kill9_during_renders_then_restart(self):
        d = self.daemon(["--threads", "32", "--queue-length", "4"])
        ids = []
        for seed in (7, 8):
            r = d.upload_raw(noise(32, seed), (32, 32, 32))
            self.assertEqual(r.status, 201, r)
            ids.append(r.json()["id"])
        before = harness.store_state(d.data_dir)
        results = [None] * 14

        def render(i):
            s = harness.scene(volume=ids[i % 2], size=96, slices=160)
            s["light"]["intensity"] = 1.0 + 0.01 * i  # distinct frames: no cache hits
            if i == 13:  # a Mie table computed (and written to the mie-cache) meanwhile
                s["phase"] = {"model": "mie", "mie": {"radius_um": 2.5, "wavelengths": 12}}
            try:
                results[i] = d.render(s, timeout=30)
            except (OSError, http.client.HTTPException):
                # The kill cuts a request while it is sent or its answer read: a reset socket
                # (OSError) or an answer shorter than its Content-Length (IncompleteRead).
                results[i] = "cut"

        threads = [threading.Thread(target=render, args=(i,), daemon=True) for i in range(14)]
        for t in threads:
            t.start()
        # Kill once frames wait behind the one rendering (an event, not a fixed sleep: explicit
        # plans render in tens of milliseconds since issue 15, so 0.8 s could find them done).
        until = time.monotonic() + 20.0
        while time.monotonic() < until and d.metrics().get("penumbra_queue_depth", 0.0) < 1.0:
            time.sleep(0.005)
        d.kill9()
        for t in threads:
            t.join(30)
        refused = [r for r in results if isinstance(r, harness.Response) and r.status == 503]
        for r in refused:
            harness.assert_error(self, r, 503, "queue_full", message_has="queue is full")
            self.assertTrue(r.header("Retry-After"))
        self.assertTrue(any(r == "cut" for r in results), "no render was in flight at the kill")
        self.assertEqual(harness.store_state(d.data_dir), before)
        # What a kill in the middle of a Mie cache write leaves (the window is too narrow to
        # hit on purpose): the restart removes it.
        cache = os.path.join(d.data_dir, "mie-cache")
        os.makedirs(cache, exist_ok=True)
        cut_short = os.path.join(cache, "mie-0123456789abcdef.json.4242-1.tmp")
        with open(cut_short, "w") as f:
            f.write('{"format": "penumbra-mie-table-1", "key": ')
        d.start()
        self.check_after_restart(d, before)
        self.assertFalse(os.path.exists(cut_short), "a cut-short Mie cache write survived")
        for vid in ids:
            r = d.render(harness.scene(volume=vid, size=32, slices=24))
            self.assertEqual(r.status, 200, r)
        mie = harness.scene(size=32, slices=24)
        mie["phase"] = {"model": "mie", "mie": {"radius_um": 2.5, "wavelengths": 12}}
        r = d.render(mie)
        self.assertEqual(r.status, 200, r)  # a cache file cut short is a miss, not an error
        harness.count("faults injected", 1)
        harness.count("faults survived", 1)
        harness.record("kill -9 during renders: in flight / refused (queue full)",
                       "%d / %d" % (sum(r == "cut" for r in results), len(refused)))


# ---------------------------------------------------------------------------------------------


class FullDisk(harness.DaemonTestCase):
    """The data directory on a 4 MiB tmpfs, filled by uploads until the disk is full."""

    def setUp(self):
        super().setUp()
        self.disk = os.path.join(self.work, "disk")
        os.mkdir(self.disk)
        r = subprocess.run(["mount", "-t", "tmpfs", "-o", "size=4m,mode=0755", "tmpfs",
                            self.disk], capture_output=True, text=True)
        if r.returncode != 0:
            subprocess.run(["rm", "-rf", self.work], check=False)
            self.fail("the full-disk tests mount a 4 MiB tmpfs as the data directory, which "
                      "needs root (CAP_SYS_ADMIN); run the suite as root. mount said: %s"
                      % (r.stderr.strip() or r.returncode))
        self.data = os.path.join(self.disk, "data")

    def tearDown(self):
        for d in self.daemons:
            d.stop()
        subprocess.run(["umount", "-l", self.disk], check=False)
        super().tearDown()

    def disk_daemon(self):
        """A daemon on the tmpfs; its log outside it (kept for a failure's report)."""
        d = self.daemon(data_dir=self.data, start=False)
        d.log_path = os.path.join(self.work, "disk-daemon.log")
        return d.start()

    def fill(self):
        """Fills what is left of the disk with a file outside the data directory."""
        path = os.path.join(self.disk, "filler")
        fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_APPEND, 0o644)
        try:
            for size in (1 << 20, 1 << 16, 1 << 12, 1 << 9, 1):
                try:
                    while os.write(fd, b"\0" * size) == size:
                        pass
                except OSError:
                    pass
        finally:
            os.close(fd)
        self.assertLess(self.free_bytes(), 4096)
        return path

    def free_bytes(self):
        st = os.statvfs(self.disk)
        return st.f_bavail * st.f_frsize

    def assert_refused_and_unchanged(self, response, before, what):
        harness.assert_error(self, response, 507, "storage_full")
        message = response.error()["message"]
        self.assertTrue("no space" in message or "disk is full" in message, message)
        self.assertTrue("MiB" in message or "KiB" in message, "%s: how much was needed? %s"
                        % (what, message))
        self.assertEqual(harness.store_state(self.data), before, what)
        self.assertEqual(harness.leftovers(self.data), [], what)
        harness.count("faults injected", 1)
        harness.count("faults survived", 1)

    def test_uploads_on_a_full_disk(self):
        d = self.disk_daemon()
        stored = {}
        refused = None
        for seed in range(40):
            body = noise(64, 300 + seed)  # 256 KiB each
            before = harness.store_state(self.data)
            r = d.upload_raw(body, (64, 64, 64))
            if r.status == 201:
                stored[r.json()["id"]] = sha256(body)
                continue
            self.assert_refused_and_unchanged(r, before, "volume upload on a full disk")
            refused = body
            break
        self.assertIsNotNone(refused, "40 uploads of 256 KiB fitted in 4 MiB")
        self.assertGreater(len(stored), 5)
        harness.record("full disk: volumes stored before 507", len(stored))
        filler = self.fill()
        before = harness.store_state(self.data)
        # Every kind of write is refused the same way, and changes nothing.
        r = d.upload_raw(noise(8, 1), (8, 8, 8))
        self.assert_refused_and_unchanged(r, before, "a 512-byte volume on a full disk")
        r = d.request("POST", "/v1/phase-tables", table_csv(1, step=1), {"Content-Type": "text/csv"})
        self.assert_refused_and_unchanged(r, before, "a phase table on a full disk")
        self.assertEqual(table_ids(d), [])
        # Serving goes on: the list, the metadata, renders of every stored volume.
        self.assertEqual(d.volume_ids(), sorted(stored))
        for vid in stored:
            r = d.render(harness.scene(volume=vid, size=32, slices=24))
            self.assertEqual(r.status, 200, r)
        self.assertServing(d)
        # A restart on the full disk loads everything (and renders it from disk).
        d.stop()
        d.start()
        self.assertEqual(d.volume_ids(), sorted(stored))
        self.assertNotIn("damaged", log_since_last_start(d))
        for vid in sorted(stored)[:3]:
            r = d.render(harness.scene(volume=vid, size=32, slices=24))
            self.assertEqual(r.status, 200, r)
        self.assertEqual(harness.store_state(self.data), before)
        # Deleting a volume frees its space: the refused upload now succeeds.
        gone = sorted(stored)[0]
        r = d.request("DELETE", "/v1/volumes/" + gone)
        self.assertEqual(r.status, 204, r)
        del stored[gone]
        r = d.upload_raw(refused, (64, 64, 64))
        self.assertEqual(r.status, 201, r)
        stored[r.json()["id"]] = sha256(refused)
        # And deleting another makes room for the phase table.
        gone = sorted(stored)[0]
        self.assertEqual(d.request("DELETE", "/v1/volumes/" + gone).status, 204)
        del stored[gone]
        r = d.request("POST", "/v1/phase-tables", table_csv(1, step=1), {"Content-Type": "text/csv"})
        self.assertEqual(r.status, 201, r)
        self.assertEqual(table_ids(d), [r.json()["id"]])
        self.assertEqual(d.volume_ids(), sorted(stored))
        self.assertEqual(d.volume_ids(), harness.stored_volume_ids(self.data))
        for vid, digest in stored.items():
            header = harness.check_volume_file(os.path.join(self.data, "volumes", vid + ".pvol"))
            self.assertEqual(header["payload_sha256"], digest)
        os.unlink(filler)

    def test_uploads_when_the_disk_has_no_inodes_left(self):
        # Room for bytes but not for one more file: creating the temporary file fails.
        r = subprocess.run(["mount", "-o", "remount,nr_inodes=48", self.disk],
                           capture_output=True, text=True)
        self.assertEqual(r.returncode, 0, r.stderr)
        d = self.disk_daemon()
        r = d.upload_raw(noise(16, 1), (16, 16, 16))
        self.assertEqual(r.status, 201, r)
        n = 0
        while True:
            try:
                open(os.path.join(self.disk, "inode%d" % n), "w").close()
                n += 1
            except OSError:
                break
        before = harness.store_state(self.data)
        r = d.upload_raw(noise(16, 2), (16, 16, 16))
        self.assert_refused_and_unchanged(r, before, "a volume with no inode left")
        r = d.request("POST", "/v1/phase-tables", table_csv(2), {"Content-Type": "text/csv"})
        self.assert_refused_and_unchanged(r, before, "a phase table with no inode left")
        self.assertServing(d)
        os.unlink(os.path.join(self.disk, "inode0"))
        r = d.request("POST", "/v1/phase-tables", table_csv(2), {"Content-Type": "text/csv"})
        self.assertEqual(r.status, 201, r)

    def test_mie_cache_on_a_full_disk(self):
        d = self.disk_daemon()
        r = d.upload_raw(noise(32, 9), (32, 32, 32))
        self.assertEqual(r.status, 201, r)
        vid = r.json()["id"]
        filler = self.fill()
        before = harness.store_state(self.data)
        cache = os.path.join(self.data, "mie-cache")
        # A Mie table computed on a full disk: rendered all the same, just not cached.
        scene = harness.scene(volume=vid, size=32, slices=24)
        scene["phase"] = {"model": "mie", "mie": {"radius_um": 3.0, "wavelengths": 10}}
        r = d.render(scene)
        self.assertEqual(r.status, 200, r)
        self.assertEqual(r.body[:8], PNG)
        names = sorted(os.listdir(cache)) if os.path.isdir(cache) else []
        self.assertEqual([n for n in names if not n.endswith(".json")], [],
                         "a cache write cut short by the full disk was left behind")
        for name in names:  # whatever is there is whole
            with open(os.path.join(cache, name)) as f:
                json.load(f)
        self.assertEqual(harness.store_state(self.data), before)
        harness.count("faults injected", 1)
        harness.count("faults survived", 1)
        # With room again, the next computed table is cached.
        os.unlink(filler)
        scene["phase"]["mie"]["radius_um"] = 3.5
        r = d.render(scene)
        self.assertEqual(r.status, 200, r)
        self.assertEqual(len([n for n in os.listdir(cache) if n.endswith(".json")]),
                         len(names) + 1)
        self.assertServing(d)


# ---------------------------------------------------------------------------------------------


class SlowClients(harness.DaemonTestCase):
    """Clients that send slowly (slowloris) or leave mid-request must not hold the request
    threads: a normal client is served promptly meanwhile and afterwards."""

    def timed_request(self, d, method="GET", path="/healthz", body=None, timeout=30):
        t0 = time.monotonic()
        try:
            r = d.request(method, path, body, timeout=timeout)
        except OSError as e:
            r = e
        return r, (time.monotonic() - t0) * 1000.0

    def test_slowloris_headers_do_not_hold_the_request_threads(self):
        d = self.daemon(["--threads", "4", "--header-timeout-s", "8"])
        stop = threading.Event()
        answers = []

        def trickle(i):
            try:
                s = d.connect()
            except OSError:
                return
            head = ("GET /healthz HTTP/1.1\r\nHost: x\r\nX-Slow-%d: %s\r\n\r\n"
                    % (i, "a" * 60)).encode()
            with s:
                for byte in head:
                    if stop.is_set():
                        return
                    if select.select([s], [], [], 0.5)[0]:
                        break  # the daemon answered (or closed): stop sending
                    try:
                        s.send(bytes([byte]))
                    except OSError:
                        break
                s.settimeout(5)
                answers.append(read_response(s))

        slow = [threading.Thread(target=trickle, args=(i,), daemon=True) for i in range(40)]
        started = time.monotonic()
        for t in slow:
            t.start()
        time.sleep(1.0)
        threads_held = d.threads()
        latencies = []
        for i in range(30):
            r, ms = self.timed_request(d, timeout=20)
            self.assertIsInstance(r, harness.Response, "a normal request failed: %r" % (r,))
            self.assertEqual(r.status, 200, r)
            latencies.append(ms)
            if i % 10 == 9:
                s = harness.scene(size=32, slices=24)
                s["light"]["intensity"] = 1.0 + i
                t0 = time.monotonic()
                r = d.render(s, timeout=20)
                self.assertEqual(r.status, 200, r)
                latencies.append((time.monotonic() - t0) * 1000.0)
            time.sleep(0.1)
        # The slow clients are cut off at the header timeout with 408 and a message.
        time.sleep(max(0.0, 9.5 - (time.monotonic() - started)))
        stop.set()
        for t in slow:
            t.join(10)
        cut = [a for a in answers if a is not None]
        self.assertEqual(len(cut), 40, "every slow client gets its 408")
        for a in cut:
            harness.assert_error(self, a, 408, "request_timeout",
                                 message_has="did not arrive whole within 8 s")
        self.assertLess(max(latencies), 3000, latencies)
        self.assertLessEqual(d.threads(), threads_held + 2)
        self.assertGreaterEqual(metric(d, "penumbra_http_cut_off_total"), 40)
        self.assertServing(d)
        harness.count("faults injected", 40)
        harness.count("faults survived", 40)
        harness.record("slowloris: 40 slow clients, 4 threads: normal request p99 ms",
                       round(p99(latencies), 1))
        harness.record("slowloris: normal request max ms", round(max(latencies), 1))

    def test_slow_body_is_cut_off_below_the_minimum_rate(self):
        # Bodies trickled at 512 B/s, below the 4 KiB/s minimum (the default), are cut off
        # once the 10 s grace is spent, with 408 (~11.5 s: 10 s + what 512 B/s earned).
        d = self.daemon(["--threads", "3"])
        before = harness.store_state(d.data_dir)
        body = noise(64, 77)
        socks = []
        for _ in range(2):
            s = d.connect()
            s.sendall(request_bytes(d, "POST", "/v1/volumes?dims=64,64,64&dtype=uint8", body,
                                    {"Content-Type": "application/octet-stream"})[:600])
            socks.append(s)
        t_end = time.monotonic() + 12.5
        sent = [0] * len(socks)
        latencies = []
        while time.monotonic() < t_end:
            for i, s in enumerate(socks):
                try:
                    s.send(body[sent[i]:sent[i] + 256])
                    sent[i] += 256
                except OSError:
                    pass
            r, ms = self.timed_request(d)  # a normal client meanwhile
            self.assertEqual(r.status, 200, r)
            latencies.append(ms)
            time.sleep(0.5)
        self.assertLess(max(latencies), 3000, latencies)
        answers = []
        for s in socks:
            s.settimeout(5)
            answers.append(read_response(s))
            s.close()
        for a in answers:
            self.assertIsNotNone(a, "no answer to a body cut off")
            harness.assert_error(self, a, 408, "request_timeout", message_has="slower than")
        self.assertEqual(harness.store_state(d.data_dir), before)
        self.assertEqual(harness.leftovers(d.data_dir), [])
        r, ms = self.timed_request(d)
        self.assertEqual(r.status, 200)
        self.assertServing(d)
        harness.count("faults injected", 2)
        harness.count("faults survived", 2)
        harness.record("slow bodies (512 B/s): normal request max ms", round(max(latencies), 1))

    def test_clients_that_disconnect_mid_request(self):
        d = self.daemon(["--threads", "4", "--queue-length", "8"])
        r = d.upload_raw(noise(32, 31), (32, 32, 32))
        self.assertEqual(r.status, 201)
        vid = r.json()["id"]
        before = harness.store_state(d.data_dir)
        threads0 = d.threads()
        # Uploads cut off mid-body, then closed: more of them than there are threads.
        body = noise(96, 32)
        for i in range(12):
            s = d.connect()
            s.sendall(request_bytes(d, "POST", "/v1/volumes?dims=96,96,96&dtype=uint8", body,
                                    {"Content-Type": "application/octet-stream"})[:300000 + i])
            s.close()
        r, ms = self.timed_request(d)
        self.assertEqual(r.status, 200, r)
        self.assertLess(ms, 2000)
        # Requests whose client closes before the answer: slow renders, then close.
        for i in range(8):
            s = d.connect()
            # Slow by their explicit 1024^2 light buffer (seconds each): explicit plans no
            # longer size the light buffer from the slice count, nor pay for an estimate.
            scene = harness.scene(volume=vid, size=128, slices=300, light_resolution=1024)
            scene["light"]["intensity"] = 2.0 + i
            s.sendall(request_bytes(d, "POST", "/v1/render", json.dumps(scene).encode(),
                                    {"Content-Type": "application/json"}))
            time.sleep(0.05)
            s.close()
        time.sleep(0.5)
        t0 = time.monotonic()
        r = d.render(harness.scene(volume=vid, size=32, slices=24))
        after_ms = (time.monotonic() - t0) * 1000.0
        self.assertEqual(r.status, 200, r)
        abandoned = metric(d, "penumbra_frames_abandoned_total")
        self.assertEqual(harness.store_state(d.data_dir), before)
        self.assertEqual(harness.leftovers(d.data_dir), [])
        self.assertLessEqual(d.threads(), threads0 + 2, "threads grew with clients that left")
        self.assertServing(d)
        harness.count("faults injected", 20)
        harness.count("faults survived", 20)
        harness.record("disconnects: render right after 8 abandoned slow renders, ms",
                       round(after_ms, 1))
        harness.record("disconnects: renders abandoned (of 8 whose client left)", abandoned)
        self.assertGreaterEqual(abandoned, 6, "renders whose client left were rendered anyway")


# ---------------------------------------------------------------------------------------------


class Deadlines(harness.DaemonTestCase):
    """A render past its deadline is answered 503 and its device work abandoned; the renders
    queued behind it are served, correctly."""

    # ~19 s rendered to its end, in 25 chunks (a 1024^2 light buffer, 16 slices a chunk): a
    # frame is abandoned between chunks, so the deadline cuts it within one chunk (~0.75 s).
    SLOW = dict(size=64, slices=400, builtin_size=64, light_resolution=1024)

    def wait_abandoned(self, d, at_least, timeout=20):
        """penumbra_frames_abandoned_total once it reaches at_least (or the timeout)."""
        until = time.monotonic() + timeout
        while True:
            n = metric(d, "penumbra_frames_abandoned_total")
            if n >= at_least or time.monotonic() > until:
                return n
            time.sleep(0.02)

    def test_overrunning_render_is_abandoned_without_harming_the_next(self):
        d = self.daemon(["--threads", "8"])
        quick = harness.scene(size=48, slices=48)
        warm = d.render(harness.scene(size=32, slices=16, builtin_size=64))  # builds the volume
        self.assertEqual(warm.status, 200, warm)
        results = {}

        def late():
            t0 = time.monotonic()
            results["late"] = d.render(harness.scene(**self.SLOW),
                                       headers={"X-Penumbra-Deadline-Ms": "1000"})
            results["late_ms"] = (time.monotonic() - t0) * 1000.0

        t = threading.Thread(target=late)
        t.start()
        time.sleep(0.2)
        t0 = time.monotonic()
        behind = d.render(quick)
        behind_ms = (time.monotonic() - t0) * 1000.0
        t.join(60)
        r = results["late"]
        harness.assert_error(self, r, 503, "deadline_exceeded", message_has="1000 ms deadline")
        self.assertEqual(r.header("Retry-After"), "1")
        self.assertLess(results["late_ms"], 3000)
        self.assertEqual(behind.status, 200, behind)
        self.assertGreaterEqual(self.wait_abandoned(d, 1), 1, "the overrunning render went on")
        # The daemon's own --deadline-ms, the same way. The next render is sent once the
        # device has dropped the overrunning one, so that it has the whole 1.5 s to itself.
        d.stop()
        d.start(["--deadline-ms", "1500"])
        warm = d.render(harness.scene(size=32, slices=16, light=0.5))  # builds the volumes
        self.assertEqual(warm.status, 200, warm)
        warm = d.render(harness.scene(size=32, slices=16, builtin_size=64, light=0.5))
        self.assertEqual(warm.status, 200, warm)
        r = d.render(harness.scene(**self.SLOW))
        refused_at = time.monotonic()
        harness.assert_error(self, r, 503, "deadline_exceeded", message_has="1500 ms deadline")
        self.assertTrue(r.header("Retry-After"))
        self.assertGreaterEqual(self.wait_abandoned(d, 1), 1, "the overrunning render went on")
        freed_ms = (time.monotonic() - refused_at) * 1000.0
        t0 = time.monotonic()
        after = d.render(quick)
        after_ms = (time.monotonic() - t0) * 1000.0
        self.assertEqual(after.status, 200, after)
        self.assertEqual(after.body, behind.body, "a render after an abandoned one differs")
        # The same scene on an idle daemon: the same bytes.
        d.stop()
        d.start()
        idle = d.render(quick)
        self.assertEqual(idle.status, 200)
        self.assertEqual(idle.header("X-Penumbra-Cache"), "miss")
        self.assertEqual(behind.body, idle.body)
        harness.record("deadline: device free again after the 503, ms", round(freed_ms, 1))
        harness.count("faults injected", 2)
        harness.count("faults survived", 2)
        harness.record("deadline: render queued behind an overrunning one, ms",
                       round(behind_ms, 1))
        harness.record("deadline: render right after an abandoned one, ms", round(after_ms, 1))
        # Rendered to its end, the overrunning frame takes ~19 s here: the frame behind it
        # would wait that long.
        self.assertLess(behind_ms, 4000, "the queue stalled behind the overrunning render")


if __name__ == "__main__":
    unittest.main()
