#!/usr/bin/python3
"""Load test for penumbrad (or a balancer in front of several): a bounded run of a realistic
request mix, with throughput, latency percentiles per request kind, status counts, frame
checks and the daemons' own /metrics before and after.

Python 3 standard library only. Run it with /usr/bin/python3 (Debian's), e.g.

    clients/loadtest/penumbra_load.py --url http://127.0.0.1:8080 --duration 30 --concurrency 8

Request kinds (--mix sets their weights, e.g. preview=60,final=5,tf=15,upload=5,stateless=15):
  preview    an interactive low-resolution frame (--preview-size, JPEG) of a stored volume,
             the camera orbiting a little further on each request
  final      a full-resolution PNG frame (--final-size) of a stored volume, finer max_error
  tf         a transfer-function edit: a preview whose transfer function changed
  upload     POST /v1/volumes of a new small raw volume (random uint8, --upload-size^3); its
             id joins the pool the render kinds draw from
  stateless  a render of a builtin volume (cloud, sphere, shell), nothing stored
  scene      an interactive session through /v1/scenes: PUT a camera, GET the frame (the
             scene is state on one replica: a 404 after a failover recreates it, counted
             as 'scene_recreated'); weight 0 unless asked for

Every render request carries X-Penumbra-Volume: the volume id (or 'builtin:NAME:SIZE'), the
routing key a balancer hashes on (deploy/nginx.conf, deploy/k8s/ingress.yaml); penumbrad
itself ignores the header.

Every frame is checked: the PNG or JPEG signature, the dimensions asked for, PNG chunk CRCs
and the inflated size of the image data; and the same request body must always give the
same bytes (frames are deterministic: any replica renders the same frame), else it counts
as a 'mismatch'.

A 503 with Retry-After is the daemon shedding load (its render queue is full): it is counted
as 'shed', not as a failure, and the client waits as asked (--backoff caps the wait) before
its next request. A 503 without Retry-After, any other 5xx, a transport error, a bad frame or
a mismatch is a failure, and the exit status is 1 if there was any. Latency is given for all
requests and for the served (2xx) ones alone. --json FILE writes everything as JSON; --samples adds one record per request
(for tests that look at windows of time, such as a replica killed mid-run).
"""

import argparse
import hashlib
import http.client
import json
import math
import os
import random
import struct
import sys
import threading
import time
import urllib.parse
import zlib

KINDS = ("preview", "final", "tf", "upload", "stateless", "scene")
DEFAULT_MIX = "preview=60,final=5,tf=15,upload=5,stateless=15"
SELECTED_METRICS = (
    "penumbra_http_requests_total",
    "penumbra_frames_total",
    "penumbra_frame_cache_hits_total",
    "penumbra_frame_cache_misses_total",
    "penumbra_queue_full_total",
    "penumbra_deadline_exceeded_total",
    "penumbra_superseded_total",
    "penumbra_render_ms_count",
    "penumbra_render_ms_sum",
    "penumbra_volumes",
    "penumbra_volume_host_cache_bytes",
    "penumbra_frame_cache_bytes",
    "penumbra_loaded_volume_cache_bytes",
    "penumbra_device_memory_used_bytes",
)


# ---------------------------------------------------------------------------------------------
# Frame checks


def check_png(data, width, height):
    """None if `data` is a whole PNG of width x height, else what is wrong."""
    if data[:8] != b"\x89PNG\r\n\x1a\n":
        return "not a PNG (signature)"
    pos, idat, ihdr = 8, [], None
    while pos + 12 <= len(data):
        (length,) = struct.unpack(">I", data[pos : pos + 4])
        ctype = data[pos + 4 : pos + 8]
        body = data[pos + 8 : pos + 8 + length]
        if len(body) != length or pos + 12 + length > len(data):
            return "truncated PNG chunk"
        (crc,) = struct.unpack(">I", data[pos + 8 + length : pos + 12 + length])
        if zlib.crc32(ctype + body) & 0xFFFFFFFF != crc:
            return "bad CRC in PNG chunk %r" % ctype
        if ctype == b"IHDR":
            ihdr = struct.unpack(">IIBBBBB", body)
        elif ctype == b"IDAT":
            idat.append(body)
        elif ctype == b"IEND":
            break
        pos += 12 + length
    else:
        return "PNG without IEND"
    if ihdr is None:
        return "PNG without IHDR"
    w, h, depth, color = ihdr[:4]
    if (w, h) != (width, height):
        return "PNG is %dx%d, asked for %dx%d" % (w, h, width, height)
    channels = {0: 1, 2: 3, 3: 1, 4: 2, 6: 4}.get(color)
    if channels is None:
        return "PNG colour type %d" % color
    try:
        raw = zlib.decompress(b"".join(idat))
    except zlib.error as e:
        return "PNG image data does not inflate: %s" % e
    expected = h * (1 + (w * channels * depth + 7) // 8)
    if len(raw) != expected:
        return "PNG image data is %d bytes, not %d" % (len(raw), expected)
    return None


def png_pixels(data):
    """(width, height, channels, rows of bytes) of an 8-bit, non-interlaced PNG: the image
    fully decoded (unfiltered), for checks that look at the pixels themselves."""
    pos, idat, ihdr = 8, [], None
    while pos + 12 <= len(data):
        (length,) = struct.unpack(">I", data[pos : pos + 4])
        ctype, body = data[pos + 4 : pos + 8], data[pos + 8 : pos + 8 + length]
        if ctype == b"IHDR":
            ihdr = struct.unpack(">IIBBBBB", body)
        elif ctype == b"IDAT":
            idat.append(body)
        pos += 12 + length
    w, h, depth, color, _, _, interlace = ihdr
    if depth != 8 or interlace:
        raise ValueError("png_pixels: 8-bit, non-interlaced PNGs only")
    bpp = {0: 1, 2: 3, 4: 2, 6: 4}[color]
    raw = zlib.decompress(b"".join(idat))
    stride = w * bpp
    rows, prev = [], bytearray(stride)
    for y in range(h):
        ftype = raw[y * (stride + 1)]
        line = bytearray(raw[y * (stride + 1) + 1 : (y + 1) * (stride + 1)])
        for i in range(stride):
            a = line[i - bpp] if i >= bpp else 0
            b = prev[i]
            c = prev[i - bpp] if i >= bpp else 0
            if ftype == 1:
                line[i] = (line[i] + a) & 0xFF
            elif ftype == 2:
                line[i] = (line[i] + b) & 0xFF
            elif ftype == 3:
                line[i] = (line[i] + (a + b) // 2) & 0xFF
            elif ftype == 4:
                p = a + b - c
                pa, pb, pc = abs(p - a), abs(p - b), abs(p - c)
                line[i] = (line[i] + (a if pa <= pb and pa <= pc else b if pb <= pc else c)) & 0xFF
        rows.append(bytes(line))
        prev = line
    return w, h, bpp, rows


def check_jpeg(data, width, height):
    if data[:2] != b"\xff\xd8":
        return "not a JPEG (SOI)"
    if data[-2:] != b"\xff\xd9":
        return "JPEG without EOI (truncated?)"
    pos = 2
    while pos + 4 <= len(data):
        if data[pos] != 0xFF:
            return "bad JPEG marker at %d" % pos
        marker = data[pos + 1]
        (length,) = struct.unpack(">H", data[pos + 2 : pos + 4])
        if marker in (0xC0, 0xC1, 0xC2):
            h, w = struct.unpack(">HH", data[pos + 5 : pos + 9])
            if (w, h) != (width, height):
                return "JPEG is %dx%d, asked for %dx%d" % (w, h, width, height)
            return None
        pos += 2 + length
    return "JPEG without a frame header"


def check_frame(data, fmt, width, height):
    return check_png(data, width, height) if fmt == "png" else check_jpeg(data, width, height)


# ---------------------------------------------------------------------------------------------
# The requests


def camera(angle_deg, elevation=0.45, distance=3.2):
    a = math.radians(angle_deg)
    return {
        "projection": "perspective",
        "position": [
            round(distance * math.cos(a), 4),
            round(distance * elevation, 4),
            round(distance * math.sin(a), 4),
        ],
        "target": [0, 0, 0],
        "up": [0, 1, 0],
        "fov_y_deg": 30,
    }


def transfer_function(step):
    """One of 8 transfer functions: a ramp whose start and opacity a user drags."""
    lo = 0.05 + 0.05 * (step % 4)
    opacity = 0.1 + 0.05 * ((step // 4) % 2)
    return {
        "points": [
            {"value": 0.0, "color": [1, 1, 1], "opacity": 0.0},
            {"value": lo, "color": [1.0, 0.9, 0.8], "opacity": 0.0},
            {"value": 1.0, "color": [1, 1, 1], "opacity": opacity},
        ]
    }


def scene_document(volume, cam, size, fmt, max_error, tf=None):
    doc = {
        "volume": volume,
        "camera": cam,
        "light": {"type": "directional", "direction": [0.6, 0.8, 0.3], "intensity": 2.0,
                  "ambient": 0.15},
        "image": {"width": size, "height": size, "format": fmt},
        "quality": {"max_error": max_error},
    }
    if tf is not None:
        doc["transfer_function"] = tf
    return doc


def random_volume_bytes(rng, n):
    """A blob: a random sphere of random density, some noise (so every upload is new)."""
    cx, cy, cz = (rng.uniform(0.3, 0.7) * n for _ in range(3))
    r2 = (rng.uniform(0.2, 0.45) * n) ** 2
    peak = rng.randint(120, 255)
    out = bytearray(n * n * n)
    i = 0
    for z in range(n):
        for y in range(n):
            dyz = (y - cy) ** 2 + (z - cz) ** 2
            for x in range(n):
                d = ((x - cx) ** 2 + dyz) / r2
                out[i] = max(0, min(255, int(peak * (1 - d)) + rng.randint(0, 7))) if d < 1 else 0
                i += 1
    return bytes(out)


class Target:
    """One HTTP connection per worker, reopened after errors."""

    def __init__(self, url, token, timeout):
        u = urllib.parse.urlsplit(url)
        if u.scheme != "http":
            sys.exit("penumbra_load: only http:// URLs")
        self.host, self.port = u.hostname, u.port or 80
        self.prefix = u.path.rstrip("/")
        self.token, self.timeout = token, timeout
        self.conn = None
        self.retries = 0  # stale kept-alive connections retried
        self.retry_after = None  # the last answer's Retry-After header, if it had one

    def request(self, method, path, body=None, headers=None):
        """(status, headers dict lowercased, body bytes); status 0 on a transport error."""
        h = dict(headers or {})
        if self.token:
            h["Authorization"] = "Bearer " + self.token
        if body is not None and "Content-Type" not in h:
            h["Content-Type"] = "application/json"
        for attempt in (0, 1):
            reused = self.conn is not None
            try:
                if self.conn is None:
                    self.conn = http.client.HTTPConnection(self.host, self.port,
                                                           timeout=self.timeout)
                self.conn.request(method, self.prefix + path, body=body, headers=h)
                resp = self.conn.getresponse()
                data = resp.read()
                hdrs = {k.lower(): v for k, v in resp.getheaders()}
                self.retry_after = hdrs.get("retry-after")
                if hdrs.get("connection", "").lower() == "close":
                    self.close()
                return resp.status, hdrs, data
            except (http.client.RemoteDisconnected, BrokenPipeError, ConnectionResetError) as e:
                # A kept-alive connection that the server closed while idle: one more try on
                # a fresh connection (what every HTTP client does), counted in the report.
                # On a fresh connection it is a real failure.
                self.close()
                if not reused or attempt == 1:
                    return 0, {"x-error": type(e).__name__}, b""
                self.retries += 1
            except (OSError, http.client.HTTPException) as e:
                self.close()
                return 0, {"x-error": type(e).__name__ + ": " + str(e)}, b""
        return 0, {"x-error": "unreachable"}, b""

    def close(self):
        if self.conn is not None:
            self.conn.close()
            self.conn = None


class Run:
    def __init__(self, args):
        self.args = args
        self.lock = threading.Lock()
        self.samples = []  # (start_s, latency_ms, kind, status, error or "")
        self.frame_digests = {}  # body digest -> frame digest
        self.mismatches = 0
        self.bad_frames = []
        self.scene_recreated = 0
        self.volumes = []  # ids the render kinds draw from
        self.uploaded = 0
        self.client_retries = 0
        self.not_sent = 0  # --rate: requests due when the run ended, never sent

    # -- one request of each kind -------------------------------------------------------------

    def render(self, target, doc, route_key, fmt, size, kind):
        body = json.dumps(doc, sort_keys=True).encode()
        headers = {"X-Penumbra-Volume": route_key}
        if self.args.deadline_ms:
            headers["X-Penumbra-Deadline-Ms"] = str(self.args.deadline_ms)
        status, hdrs, data = target.request("POST", "/v1/render", body, headers)
        return status, self.check(kind, body, status, hdrs, data, fmt, size)

    def check(self, kind, key_bytes, status, hdrs, data, fmt, size):
        if status == 0:
            return hdrs.get("x-error", "transport error")
        if status != 200:
            return ""
        problem = check_frame(data, fmt, size, size)
        if problem:
            with self.lock:
                self.bad_frames.append("%s: %s" % (kind, problem))
            return "bad frame: " + problem
        key = hashlib.sha256(key_bytes).hexdigest()
        digest = hashlib.sha256(data).hexdigest()
        with self.lock:
            seen = self.frame_digests.setdefault(key, digest)
            if seen != digest:
                self.mismatches += 1
                return "mismatch: the same request gave another frame"
        return ""

    def pick_volume(self, rng):
        with self.lock:
            pool = list(self.volumes)
        return rng.choice(pool)

    def do(self, kind, target, rng, state):
        a = self.args
        state["step"] += 1
        if kind in ("preview", "tf", "final"):
            vid = self.pick_volume(rng)
            if kind == "final":
                cam = camera(rng.randrange(0, 360, 30))
                doc = scene_document({"id": vid}, cam, a.final_size, "png", a.final_error)
                return self.render(target, doc, vid, "png", a.final_size, kind)
            # Interactive: the camera orbits 10 degrees per request (36 views, so repeated
            # views hit the frame cache as they would when a user circles back).
            state["angle"] = (state["angle"] + 10) % 360
            tf = transfer_function(state["step"]) if kind == "tf" else None
            doc = scene_document({"id": vid}, camera(state["angle"]), a.preview_size, "jpeg",
                                 a.preview_error, tf)
            return self.render(target, doc, vid, "jpeg", a.preview_size, kind)
        if kind == "stateless":
            name = rng.choice(("cloud", "sphere", "shell"))
            vol = {"builtin": name, "size": a.builtin_size}
            doc = scene_document(vol, camera(rng.randrange(0, 360, 45)), a.preview_size, "png",
                                 a.preview_error)
            return self.render(target, doc, "builtin:%s:%d" % (name, a.builtin_size), "png",
                               a.preview_size, kind)
        if kind == "upload":
            return self.upload(target, rng)
        if kind == "scene":
            return self.scene_step(target, rng, state)
        raise ValueError(kind)

    def upload(self, target, rng):
        n = self.args.upload_size
        data = random_volume_bytes(rng, n)
        path = "/v1/volumes?dims=%d,%d,%d&dtype=uint8&spacing=1,1,1" % (n, n, n)
        status, hdrs, body = target.request(
            "POST", path, data, {"Content-Type": "application/octet-stream"})
        if status in (200, 201):
            try:
                vid = json.loads(body)["id"]
            except (ValueError, KeyError):
                return status, "upload answer without an id"
            with self.lock:
                self.uploaded += 1
                if len(self.volumes) < self.args.max_pool:
                    self.volumes.append(vid)
            return status, ""
        return status, hdrs.get("x-error", "") if status == 0 else ""

    def scene_step(self, target, rng, state):
        a = self.args
        vid = state.get("scene_volume") or self.pick_volume(rng)
        headers = {"X-Penumbra-Volume": vid}
        if "scene" not in state:
            doc = scene_document({"id": vid}, camera(0), a.preview_size, "jpeg", a.preview_error)
            status, hdrs, body = target.request("POST", "/v1/scenes", json.dumps(doc).encode(),
                                                headers)
            if status != 201:
                return status, hdrs.get("x-error", "") if status == 0 else ""
            state["scene"], state["scene_volume"] = json.loads(body)["id"], vid
        state["angle"] = (state["angle"] + 10) % 360
        sid = state["scene"]
        cam = json.dumps(camera(state["angle"])).encode()
        status, hdrs, _ = target.request("PUT", "/v1/scenes/%s/camera" % sid, cam, headers)
        if status == 200 or status == 204:
            status, hdrs, data = target.request("GET", "/v1/scenes/%s/frame" % sid, None, headers)
            key = b"scene:" + vid.encode() + cam
            return status, self.check("scene", key, status, hdrs, data, "jpeg", a.preview_size)
        if status == 404:  # the replica holding the scene is gone: start a new one
            del state["scene"]
            with self.lock:
                self.scene_recreated += 1
        return status, hdrs.get("x-error", "") if status == 0 else ""

    # -- the run ------------------------------------------------------------------------------

    def record(self, start, latency_ms, kind, status, error):
        with self.lock:
            self.samples.append((start, latency_ms, kind, status, error))

    def worker(self, index, stop_at, tokens):
        rng = random.Random(self.args.seed * 1000 + index)
        target = Target(self.args.url, self.args.token, self.args.timeout)
        state = {"step": index * 7, "angle": (index * 40) % 360}
        kinds, weights = zip(*self.mix)
        while True:
            if tokens is not None:
                scheduled = tokens.get()
                if scheduled is None:
                    break
                if time.time() > stop_at:  # the clients fell behind the rate: a bounded run
                    with self.lock:
                        self.not_sent += 1
                    continue
            else:
                scheduled = time.time()
                if scheduled >= stop_at:
                    break
            kind = rng.choices(kinds, weights)[0]
            target.retry_after = None
            status, error = self.do(kind, target, rng, state)
            end = time.time()
            shed = status == 503 and not error
            if shed and target.retry_after is None:
                error = "503 without Retry-After"
            # In rate mode latency counts from the scheduled start (no coordinated omission).
            self.record(scheduled, (end - scheduled) * 1000.0, kind, status, error or "")
            if shed and target.retry_after is not None and tokens is None and self.args.backoff:
                # A well-behaved client waits as asked (at most --backoff seconds) before its
                # next request; the wait is not part of any request's latency.
                try:
                    wait = min(float(target.retry_after), self.args.backoff)
                except ValueError:
                    wait = self.args.backoff
                time.sleep(max(0.0, min(wait, stop_at - time.time())))
        target.close()
        with self.lock:
            self.client_retries += target.retries

    def run(self):
        a = self.args
        self.mix = parse_mix(a.mix)
        self.seed_volumes()
        before = {u: fetch_metrics(u, a.token) for u in a.metrics_url}
        start = time.time()
        stop_at = start + a.duration
        threads, tokens = [], None
        if a.rate:
            import queue

            tokens = queue.Queue()
            workers = a.concurrency

            def dispatch():
                n = 0
                while True:
                    t = start + n / a.rate
                    if t >= stop_at:
                        break
                    delay = t - time.time()
                    if delay > 0:
                        time.sleep(delay)
                    tokens.put(t)
                    n += 1
                for _ in range(workers):
                    tokens.put(None)

            threads.append(threading.Thread(target=dispatch, daemon=True))
        for i in range(a.concurrency):
            threads.append(threading.Thread(target=self.worker, args=(i, stop_at, tokens),
                                            daemon=True))
        for t in threads:
            t.start()
        for t in threads:
            t.join(a.duration + a.timeout + 30)
        elapsed = time.time() - start
        after = {u: fetch_metrics(u, a.token) for u in a.metrics_url}
        return self.report(start, elapsed, before, after)

    def seed_volumes(self):
        a = self.args
        target = Target(a.url, a.token, a.timeout)
        rng = random.Random(a.seed)
        self.volumes.extend(a.volume or [])
        for _ in range(max(0, a.volumes - len(self.volumes))):
            status, error = self.upload(target, rng)
            if status not in (200, 201):
                sys.exit("penumbra_load: cannot upload a seed volume (%s %s)" % (status, error))
        with self.lock:
            self.uploaded = 0  # seed uploads are not part of the measured mix
        target.close()
        if not self.volumes:
            sys.exit("penumbra_load: no volumes (--volumes 0 and no --volume)")

    def report(self, start, elapsed, before, after):
        with self.lock:
            samples = list(self.samples)
        out = {
            "url": self.args.url,
            "duration_s": round(elapsed, 3),
            "concurrency": self.args.concurrency,
            "rate": self.args.rate,
            "requests": len(samples),
            "throughput_rps": round(len(samples) / elapsed, 2) if elapsed > 0 else 0,
            "failures": sum(1 for s in samples if is_failure(s)),
            "shed": sum(1 for s in samples if s[3] == 503 and not s[4]),
            "status": count_by(samples, lambda s: str(s[3])),
            "kinds": {},
            "bad_frames": self.bad_frames[:20],
            "bad_frame_count": len(self.bad_frames),
            "mismatches": self.mismatches,
            "scene_recreated": self.scene_recreated,
            "uploaded": self.uploaded,
            "client_retries": self.client_retries,
            "not_sent": self.not_sent,
            "volumes": list(self.volumes),
            "errors": count_by([s for s in samples if s[4]], lambda s: s[4][:80]),
            "start_epoch_s": start,
            "metrics": {u: {"before": before[u], "after": after[u],
                            "delta": metrics_delta(before[u], after[u])} for u in before},
        }
        for kind in KINDS:
            ks = [s for s in samples if s[2] == kind]
            if ks:
                out["kinds"][kind] = summarize(ks, elapsed)
        out["all"] = summarize(samples, elapsed) if samples else {}
        if self.args.samples:
            out["samples"] = [
                {"t": round(s[0] - start, 4), "ms": round(s[1], 2), "kind": s[2],
                 "status": s[3], "error": s[4]}
                for s in samples
            ]
        return out


def count_by(items, key):
    counts = {}
    for it in items:
        k = key(it)
        counts[k] = counts.get(k, 0) + 1
    return dict(sorted(counts.items()))


def percentile(sorted_values, q):
    if not sorted_values:
        return None
    i = min(len(sorted_values) - 1, max(0, math.ceil(q / 100.0 * len(sorted_values)) - 1))
    return round(sorted_values[i], 2)


def summarize(samples, elapsed):
    lat = sorted(s[1] for s in samples)
    served = sorted(s[1] for s in samples if 200 <= s[3] < 300)
    return {
        "requests": len(samples),
        "rps": round(len(samples) / elapsed, 2) if elapsed > 0 else 0,
        "p50_ms": percentile(lat, 50),
        "p95_ms": percentile(lat, 95),
        "p99_ms": percentile(lat, 99),
        "max_ms": round(lat[-1], 2),
        "failures": sum(1 for s in samples if is_failure(s)),
        "shed": sum(1 for s in samples if s[3] == 503 and not s[4]),
        "status": count_by(samples, lambda s: str(s[3])),
        # Latency of the requests that were served (2xx), without the fast 503 answers.
        "served": len(served),
        "served_p50_ms": percentile(served, 50),
        "served_p95_ms": percentile(served, 95),
        "served_p99_ms": percentile(served, 99),
    }


def is_failure(s):
    """A transport error, a bad or mismatched frame, or a 5xx other than load shedding (a 503
    with Retry-After, which the daemon answers by design when its queue is full)."""
    return bool(s[4]) or s[3] == 0 or (s[3] >= 500 and s[3] != 503)


def parse_mix(text):
    mix = []
    for part in text.split(","):
        name, _, weight = part.partition("=")
        name = name.strip()
        if name not in KINDS:
            sys.exit("penumbra_load: unknown request kind %r (kinds: %s)" % (name, ", ".join(KINDS)))
        w = float(weight or 1)
        if w > 0:
            mix.append((name, w))
    if not mix:
        sys.exit("penumbra_load: --mix has no kind with a positive weight")
    return mix


def fetch_metrics(url, token):
    """The selected series of a Prometheus text page: {"name{labels}": value}."""
    u = urllib.parse.urlsplit(url)
    if not u.path or u.path == "/":
        url = url.rstrip("/") + "/metrics"
        u = urllib.parse.urlsplit(url)
    conn = http.client.HTTPConnection(u.hostname, u.port or 80, timeout=10)
    try:
        conn.request("GET", u.path, headers={"Authorization": "Bearer " + token} if token else {})
        resp = conn.getresponse()
        text = resp.read().decode("utf-8", "replace")
    except OSError as e:
        return {"error": str(e)}
    finally:
        conn.close()
    series = {}
    for line in text.splitlines():
        if not line or line.startswith("#"):
            continue
        name_labels, _, value = line.rpartition(" ")
        name = name_labels.split("{", 1)[0]
        if name in SELECTED_METRICS:
            try:
                series[name_labels] = float(value)
            except ValueError:
                pass
    return series


def metrics_delta(before, after):
    if "error" in before or "error" in after:
        return {}
    delta = {}
    for k, v in after.items():
        d = v - before.get(k, 0.0)
        if d:
            delta[k] = round(d, 3)
    return delta


def print_report(r, out):
    w = out.write
    w("penumbra load test: %s, %.1f s, %s\n" % (
        r["url"], r["duration_s"],
        "rate %s/s (%d workers)" % (r["rate"], r["concurrency"]) if r["rate"]
        else "concurrency %d" % r["concurrency"]))
    w("requests %d (%.1f/s), failures %d, shed %d (503 + Retry-After), status %s\n" % (
        r["requests"], r["throughput_rps"], r["failures"], r["shed"],
        " ".join("%s:%d" % kv for kv in r["status"].items())))
    w("%-10s %8s %8s %9s %9s %9s %9s %8s\n" % (
        "kind", "requests", "req/s", "p50 ms", "p95 ms", "p99 ms", "max ms", "failed"))
    for kind, k in list(r["kinds"].items()) + [("all", r["all"])]:
        if not k:
            continue
        w("%-10s %8d %8.2f %9s %9s %9s %9s %8d\n" % (
            kind, k["requests"], k["rps"], k["p50_ms"], k["p95_ms"], k["p99_ms"], k["max_ms"],
            k["failures"]))
    a = r["all"]
    if a:
        w("served (2xx): %d, p50 %s ms, p95 %s ms, p99 %s ms\n" % (
            a["served"], a["served_p50_ms"], a["served_p95_ms"], a["served_p99_ms"]))
    w("frames: %d bad, %d mismatched; uploads %d; scenes recreated %d; stale keep-alive "
      "connections retried %d\n" % (r["bad_frame_count"], r["mismatches"], r["uploaded"],
                                    r["scene_recreated"], r["client_retries"]))
    if r["not_sent"]:
        w("the clients fell behind --rate: %d requests due were never sent (add --concurrency)\n"
          % r["not_sent"])
    for e, n in r["errors"].items():
        w("  error x%d: %s\n" % (n, e))
    for url, m in r["metrics"].items():
        if "error" in m["after"]:
            w("metrics %s: %s\n" % (url, m["after"]["error"]))
            continue
        w("metrics %s (after, change during the run):\n" % url)
        for k in sorted(m["after"]):
            w("  %-78s %12g  %+g\n" % (k, m["after"][k], m["delta"].get(k, 0)))


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                formatter_class=argparse.RawDescriptionHelpFormatter,
                                epilog=__doc__.split("\n\n", 1)[1])
    p.add_argument("--url", default="http://127.0.0.1:8080",
                   help="the daemon or balancer (loopback)")
    p.add_argument("--duration", type=float, default=20, help="seconds of load (default 20)")
    p.add_argument("--concurrency", type=int, default=4,
                   help="clients at once (closed loop), or workers in --rate mode (default 4)")
    p.add_argument("--rate", type=float, default=0,
                   help="requests per second, open loop (0: as fast as the clients go)")
    p.add_argument("--mix", default=DEFAULT_MIX, help="kind=weight,... (default %s)" % DEFAULT_MIX)
    p.add_argument("--volumes", type=int, default=4,
                   help="small volumes uploaded before the run (default 4)")
    p.add_argument("--volume", action="append", help="an id already stored (repeatable)")
    p.add_argument("--max-pool", type=int, default=16, help="volumes the renders draw from")
    p.add_argument("--upload-size", type=int, default=24, help="edge of uploaded volumes")
    p.add_argument("--builtin-size", type=int, default=48, help="size of builtin volumes")
    p.add_argument("--preview-size", type=int, default=96, help="interactive frames (pixels)")
    p.add_argument("--final-size", type=int, default=256, help="final frames (pixels)")
    p.add_argument("--preview-error", type=float, default=0.05, help="quality.max_error")
    p.add_argument("--final-error", type=float, default=0.01, help="quality.max_error")
    p.add_argument("--deadline-ms", type=int, default=0, help="X-Penumbra-Deadline-Ms")
    p.add_argument("--timeout", type=float, default=60, help="seconds per request")
    p.add_argument("--backoff", type=float, default=5,
                   help="after a 503, wait its Retry-After, at most this many seconds, before "
                        "the next request (closed loop only; 0: retry at once)")
    p.add_argument("--token", default=os.environ.get("PENUMBRA_TOKEN", ""))
    p.add_argument("--metrics-url", action="append", default=[],
                   help="a daemon's /metrics to read before and after (repeatable; default: "
                        "--url's)")
    p.add_argument("--no-metrics", action="store_true", help="read no /metrics")
    p.add_argument("--seed", type=int, default=1)
    p.add_argument("--json", help="write the report as JSON to this file ('-': stdout)")
    p.add_argument("--samples", action="store_true", help="one record per request in --json")
    p.add_argument("--quiet", action="store_true", help="no text report")
    a = p.parse_args(argv)
    if a.concurrency < 1 or a.duration <= 0:
        p.error("--concurrency >= 1 and --duration > 0")
    if a.no_metrics:
        a.metrics_url = []
    elif not a.metrics_url:
        a.metrics_url = [a.url.rstrip("/") + "/metrics"]
    report = Run(a).run()
    if not a.quiet:
        print_report(report, sys.stdout if a.json != "-" else sys.stderr)
    if a.json:
        text = json.dumps(report, indent=1)
        if a.json == "-":
            print(text)
        else:
            with open(a.json, "w") as f:
                f.write(text + "\n")
    return 0 if report["failures"] == 0 and report["mismatches"] == 0 else 1


if __name__ == "__main__":
    sys.exit(main())
