#!/usr/bin/python3
"""Real datasets as users have them (issue 17): upload, first frame and frame time by volume size.

Starts its own penumbrad (default flags, a fresh data directory), then for each size uploads a
raw uint16 volume (a CT-like phantom: a body of soft tissue with a bony shell and noise, made
slab by slab so the client holds it once), and reports

  - upload: wall time and MB/s of POST /v1/volumes, and the daemon's peak resident memory
    above what it held before the upload (VmHWM reset through /proc/PID/clear_refs);
  - first frame: the first 512^2 render at quality.max_error 0.01 (store read, device upload,
    error estimate and frame), with the daemon's Load-Ms / Upload-Ms / Render-Ms headers;
  - frame: the median of --frames renders from camera positions one degree apart (no frame
    cache hit), its slices and its predicted error;

and the ratios against the smallest size, so that frame time is seen against voxel count.

With --copy-estimate, each volume with a low-resolution copy is rendered cold (a restarted
daemon: nothing in memory or on the device) --runs times as the first frame of its scene: with
the error estimate planned on the copy while the volume is read, then verified on it (the
default), and with --estimate-on-copy 0 (estimated on the volume alone, after the read and the
upload), as EXR. Each mode's median first-frame time, its parts, its plan and its predicted
error, and the error it achieves against a converged frame (4x the slices, a 2x finer light
buffer) of the warm daemon, relative RMSE of the radiance.

With --tiled, each volume is also rendered by a second daemon that holds it as 2 x 2 x 2 tiles
(--tile-voxels), the frame time against the one-image daemon's.

With --previews, the daemon is restarted on the same data directory (nothing on the device or
in host memory) and the browser client's preview frames (128^2 JPEG, 96 slices, a 64^2 light
buffer, quality.preview) are asked for every 100 ms, as a drag asks for them: the first one's
time and which copy of the volume it showed (X-Penumbra-Volume-Copy), the preview frames'
median and longest times while the full volume loads and uploads behind them, and when the
first preview of the full volume came, against the first full frame above (which waits for the
whole volume).

Usage: tests/bench/bench_volumes.py [--build build] [--sizes 256,512,1024x1024x512] [--frames 5]
       [--tiled] [--previews] [--json out.json]
"""
import argparse
import json
import math
import os
import re
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
import urllib.error
import urllib.request
import zlib

import numpy as np


def parse_size(text):
    parts = [int(p) for p in text.split("x")]
    return parts * 3 if len(parts) == 1 else parts


def phantom(nx, ny, nz):
    """uint16 samples, x fastest, as bytes: soft tissue (~1000) in an ellipsoid, a bony shell
    (~3000) near its skin, and noise, so that frames have structure and shadows."""
    out = bytearray()
    rng = np.random.default_rng(17)
    y, x = np.meshgrid((np.arange(ny) + 0.5) / ny - 0.5, (np.arange(nx) + 0.5) / nx - 0.5,
                       indexing="ij")
    for z0 in range(0, nz, 16):
        z = ((np.arange(z0, min(nz, z0 + 16)) + 0.5) / nz - 0.5)[:, None, None]
        r = np.sqrt((x / 0.45) ** 2 + (y / 0.35) ** 2 + (z / 0.48) ** 2)
        tissue = np.where(r < 1.0, 1000.0, 0.0)
        bone = np.where((r > 0.82) & (r < 0.9), 2000.0, 0.0)
        noise = rng.normal(0.0, 40.0, size=r.shape)
        v = np.clip(tissue + bone + noise * (r < 1.0), 0, 65535).astype("<u2")
        out += v.tobytes()
    return bytes(out)


class Daemon:
    def __init__(self, build, flags=()):
        self.dir = tempfile.mkdtemp(prefix="penumbra_bench_volumes_")
        self.build, self.flags = build, flags
        self.launch()

    def restart(self):
        """A fresh process on the same data directory: nothing on the device or in memory."""
        self.proc.terminate()
        self.proc.wait(60)
        self.log.close()
        self.launch()

    def launch(self):
        build, flags = self.build, self.flags
        exe = os.path.join(build, "penumbrad")
        self.log = open(os.path.join(self.dir, "log"), "w+")
        self.proc = subprocess.Popen([exe, "--port", "0", "--data-dir",
                                      os.path.join(self.dir, "data"), *flags],
                                     stdout=self.log, stderr=subprocess.STDOUT)
        deadline = time.time() + 60
        self.port = None
        while time.time() < deadline and self.port is None:
            self.log.seek(0)
            m = re.search(r"listening on http://[^:]+:(\d+)/", self.log.read())
            if m:
                self.port = int(m.group(1))
            elif self.proc.poll() is not None:
                raise SystemExit("penumbrad exited: see " + self.log.name)
            else:
                time.sleep(0.05)
        if self.port is None:
            raise SystemExit("penumbrad did not start")

    def status_kib(self, field):
        with open(f"/proc/{self.proc.pid}/status") as f:
            for line in f:
                if line.startswith(field + ":"):
                    return int(line.split()[1])
        return -1

    def reset_peak(self):
        with open(f"/proc/{self.proc.pid}/clear_refs", "w") as f:
            f.write("5")

    def request(self, method, path, body=None, content_type="application/json", timeout=600):
        req = urllib.request.Request(f"http://127.0.0.1:{self.port}{path}", data=body,
                                     method=method, headers={"Content-Type": content_type})
        with urllib.request.urlopen(req, timeout=timeout) as r:
            return r.status, dict(r.headers), r.read()

    def stop(self):
        self.proc.terminate()
        try:
            self.proc.wait(60)
        except subprocess.TimeoutExpired:
            self.proc.kill()
        if not os.environ.get("BENCH_KEEP_DIR"):
            shutil.rmtree(self.dir, ignore_errors=True)


def scene(volume_id, azimuth_deg):
    a = math.radians(35.0 + azimuth_deg)
    return {"volume": {"id": volume_id},
            "camera": {"position": [2.6 * math.cos(a), 1.2, 2.6 * math.sin(a)],
                       "target": [0, 0, 0]},
            "light": {"direction": [0.3, 1.0, 0.4]},
            "image": {"width": 512, "height": 512, "format": "png"},
            "quality": {"max_error": 0.01}}


def header_ms(headers, name):
    value = headers.get("X-Penumbra-" + name)
    try:
        return float(value)
    except (TypeError, ValueError):
        return float("nan")


def frames(daemon, volume_id, count):
    """The first frame's wall time and headers, then `count` frames one degree apart."""
    t0 = time.time()
    _, first_headers, _ = daemon.request("POST", "/v1/render",
                                         json.dumps(scene(volume_id, 0)).encode())
    first_ms = (time.time() - t0) * 1000
    times, slices, predicted, tiles = [], [], [], set()
    for i in range(count):
        t0 = time.time()
        _, h, _ = daemon.request("POST", "/v1/render", json.dumps(scene(volume_id, i + 1)).encode())
        times.append((time.time() - t0) * 1000)
        slices.append(h.get("X-Penumbra-Slices", "?"))
        predicted.append(h.get("X-Penumbra-Predicted-Error", "?"))
        tiles.add(h.get("X-Penumbra-Volume-Tiles", "?"))
    return first_ms, first_headers, times, slices, predicted, tiles


def read_exr(data):
    """A scanline EXR of FLOAT channels, uncompressed or ZIP (what penumbrad writes), as a
    (height, width, channels) array in the file's channel order (alphabetical: A, B, G, R)."""
    assert data[:4] == b"\x76\x2f\x31\x01", "not an EXR file"
    pos, attrs = 8, {}
    while data[pos] != 0:
        end = data.index(b"\0", pos)
        name = data[pos:end].decode()
        tend = data.index(b"\0", end + 1)
        size = int.from_bytes(data[tend + 1:tend + 5], "little")
        attrs[name] = data[tend + 5:tend + 5 + size]
        pos = tend + 5 + size
    pos += 1
    channels, c = [], attrs["channels"]
    i = 0
    while c[i] != 0:
        end = c.index(b"\0", i)
        assert int.from_bytes(c[end + 1:end + 5], "little") == 2, "FLOAT channels only"
        channels.append(c[i:end].decode())
        i = end + 1 + 16
    xmin, ymin, xmax, ymax = np.frombuffer(attrs["dataWindow"], "<i4")
    width, height = int(xmax - xmin + 1), int(ymax - ymin + 1)
    compression = attrs["compression"][0]
    assert compression in (0, 3), "uncompressed or ZIP only"
    lines_per_chunk = 16 if compression == 3 else 1
    chunks = (height + lines_per_chunk - 1) // lines_per_chunk
    offsets = np.frombuffer(data[pos:pos + 8 * chunks], "<u8")
    image = np.zeros((height, width, len(channels)), np.float32)
    for offset in (int(o) for o in offsets):
        y = int.from_bytes(data[offset:offset + 4], "little", signed=True) - ymin
        size = int.from_bytes(data[offset + 4:offset + 8], "little")
        block = data[offset + 8:offset + 8 + size]
        lines = min(lines_per_chunk, height - y)
        raw_size = lines * width * len(channels) * 4
        if compression == 3 and size < raw_size:
            # Undo the predictor (each byte the previous one plus its delta, offset 128) ...
            u = np.frombuffer(zlib.decompress(block), np.uint8).astype(np.int64)
            u[1:] -= 128
            t = (np.cumsum(u) & 0xFF).astype(np.uint8)
            # ... and the split: the even bytes first, then the odd ones.
            half = (len(t) + 1) // 2
            raw = np.empty(len(t), np.uint8)
            raw[0::2], raw[1::2] = t[:half], t[half:]
        else:
            raw = np.frombuffer(block, np.uint8)
        values = np.frombuffer(raw.tobytes(), "<f4").reshape(lines, len(channels), width)
        image[y:y + lines] = values.transpose(0, 2, 1)
    return image, channels


def relative_rmse(frame, truth, channels):
    """Relative RMSE of the colour channels (the reference's RMS the denominator)."""
    rgb = [channels.index(c) for c in "RGB"]
    a, b = frame[..., rgb].astype(np.float64), truth[..., rgb].astype(np.float64)
    return float(np.sqrt(np.sum((a - b) ** 2) / np.sum(b ** 2)))


def copy_estimate(daemon, volume_id, runs):
    """Cold first frames with the estimate planned on the copy and without, and their errors."""
    exr_scene = scene(volume_id, 0)
    exr_scene["image"]["format"] = "exr"
    body = json.dumps(exr_scene).encode()
    out = {}
    base_flags = daemon.flags
    for mode, flags in (("on_copy", base_flags), ("volume_alone", [*base_flags, "--estimate-on-copy", "0"])):
        daemon.flags = flags
        times, heads, frame = [], [], None
        for _ in range(runs):
            daemon.restart()
            t0 = time.time()
            _, h, data = daemon.request("POST", "/v1/render", body)
            times.append((time.time() - t0) * 1000)
            heads.append(h)
            frame = data
        median = statistics.median(times)
        h = heads[times.index(sorted(times)[len(times) // 2])]
        out[mode] = {"first_frame_ms": round(median, 1), "all_ms": [round(t, 1) for t in times],
                     "parts": {k: header_ms(h, k) for k in ("Load-Ms", "Upload-Ms",
                                                           "Estimate-Copy-Ms", "Estimate-Ms",
                                                           "Render-Ms")},
                     "slices": int(h.get("X-Penumbra-Slices", "0")),
                     "light": int(h.get("X-Penumbra-Light-Resolution", "0")),
                     "predicted": h.get("X-Penumbra-Predicted-Error", "?"),
                     "frame": frame}
    converged_scene = dict(exr_scene)
    converged_scene["quality"] = {"slices": 4 * out["on_copy"]["slices"],
                                  "light_resolution": min(2 * max(out["on_copy"]["light"], 64),
                                                          2048)}
    _, _, truth_data = daemon.request("POST", "/v1/render", json.dumps(converged_scene).encode())
    truth, channels = read_exr(truth_data)
    daemon.flags = base_flags  # the next sizes on a daemon of the given flags
    daemon.restart()
    for mode in out:
        frame, _ = read_exr(out[mode].pop("frame"))
        out[mode]["achieved"] = round(relative_rmse(frame, truth, channels), 5)
    out["converged"] = converged_scene["quality"]
    out["on_copy_over_volume_alone"] = round(out["on_copy"]["first_frame_ms"] /
                                             out["volume_alone"]["first_frame_ms"], 3)
    return out


def preview_scene(volume_id, azimuth_deg):
    """The browser client's preview of a drag: small, a fixed plan, quality.preview."""
    s = scene(volume_id, azimuth_deg)
    s["image"] = {"width": 128, "height": 128, "format": "jpeg"}
    s["quality"] = {"slices": 96, "light_resolution": 64, "preview": True}
    return s


def previews(daemon, volume_id, limit_s=120.0):
    """Preview frames every 100 ms from a cold daemon until one shows the full volume."""
    daemon.restart()
    start = time.time()
    times, copies, parts, full_after_s, step = [], [], [], None, 0
    while time.time() - start < limit_s:
        t0 = time.time()
        _, h, _ = daemon.request("POST", "/v1/render",
                                 json.dumps(preview_scene(volume_id, step * 0.5)).encode())
        times.append((time.time() - t0) * 1000)
        copies.append(h.get("X-Penumbra-Volume-Copy", "?"))
        parts.append("queue {:.0f} / load {:.0f} / upload {:.0f} / render {:.0f}".format(
            *(header_ms(h, k) for k in ("Queue-Ms", "Load-Ms", "Upload-Ms", "Render-Ms"))))
        step += 1
        if copies[-1] == "full":
            full_after_s = time.time() - start
            break
        time.sleep(max(0.0, 0.1 - (time.time() - t0)))
    loading = times[:-1] if full_after_s is not None else times
    return {"preview_first_ms": round(times[0], 1), "preview_first_copy": copies[0],
            "previews_while_loading": len(loading),
            "preview_ms_median_while_loading": round(statistics.median(loading), 1) if loading else None,
            "preview_ms_max_while_loading": round(max(loading), 1) if loading else None,
            "preview_longest_parts": parts[times.index(max(loading))] if loading else None,
            "preview_full_after_s": None if full_after_s is None else round(full_after_s, 2)}


def main():
    parser = argparse.ArgumentParser()
    parser.add_argument("--build", default="build")
    parser.add_argument("--sizes", default="256,512,1024x1024x512")
    parser.add_argument("--frames", type=int, default=5)
    parser.add_argument("--json")
    parser.add_argument("--previews", action="store_true",
                        help="also measure preview frames from a cold daemon (quality.preview: the "
                             "volume's low-resolution copy while the full one loads)")
    parser.add_argument("--copy-estimate", action="store_true",
                        help="also compare cold first frames planned on the copy with frames "
                             "estimated on the volume alone (--estimate-on-copy 0)")
    parser.add_argument("--runs", type=int, default=3,
                        help="cold first frames per mode with --copy-estimate (median)")
    parser.add_argument("--tiled", action="store_true",
                        help="also render each volume held as 2 x 2 x 2 tiles (a daemon with "
                             "--tile-voxels half its longest axis) and compare frame times")
    args = parser.parse_args()

    daemon = Daemon(args.build)
    rows = []
    try:
        for text in args.sizes.split(","):
            nx, ny, nz = parse_size(text)
            body = phantom(nx, ny, nz)
            mib = len(body) / 2**20
            daemon.reset_peak()
            idle_kib = daemon.status_kib("VmRSS")
            t0 = time.time()
            status, _, answer = daemon.request(
                "POST", f"/v1/volumes?dims={nx},{ny},{nz}&dtype=uint16", body,
                "application/octet-stream")
            upload_s = time.time() - t0
            peak_mib = (daemon.status_kib("VmHWM") - idle_kib) / 1024
            del body
            info = json.loads(answer)
            volume_id = info["id"]
            downsampled = info.get("downsample", [1, 1, 1]) != [1, 1, 1]

            first_ms, first_headers, times, slices, predicted, tiles = frames(
                daemon, volume_id, args.frames)
            row = {"dims": [nx, ny, nz], "voxels": nx * ny * nz, "body_mib": round(mib, 1),
                   "status": status, "stored_dims": info["dims"], "downsampled": downsampled,
                   "upload_s": round(upload_s, 2), "upload_mb_s": round(mib * 1.048576 / upload_s, 1),
                   "upload_peak_rss_mib": round(peak_mib, 1),
                   "first_frame_ms": round(first_ms, 1),
                   "first_load_ms": header_ms(first_headers, "Load-Ms"),
                   "first_upload_ms": header_ms(first_headers, "Upload-Ms"),
                   "first_estimate_ms": header_ms(first_headers, "Estimate-Ms"),
                   "first_render_ms": header_ms(first_headers, "Render-Ms"),
                   "frame_ms_median": round(statistics.median(times), 1),
                   "frame_ms_all": [round(t, 1) for t in times],
                   "slices": slices, "predicted_error": predicted, "tiles": sorted(tiles)}
            if args.previews:
                row.update(previews(daemon, volume_id))
            if args.copy_estimate and nx * ny * nz > 33554432:  # the default --preview-voxels
                row["copy_estimate"] = copy_estimate(daemon, volume_id, args.runs)
            if args.tiled:
                side = (max(nx, ny, nz) + 1) // 2
                tiled = Daemon(args.build, ["--tile-voxels", str(side)])
                try:
                    tiled.request("POST", f"/v1/volumes?dims={nx},{ny},{nz}&dtype=uint16",
                                  phantom(nx, ny, nz), "application/octet-stream")
                    _, _, t_times, t_slices, _, t_tiles = frames(tiled, volume_id, args.frames)
                finally:
                    tiled.stop()
                row["tiled_frame_ms_median"] = round(statistics.median(t_times), 1)
                row["tiled_tiles"] = sorted(t_tiles)
                row["tiled_slices"] = t_slices
                row["tiled_over_one_image"] = round(row["tiled_frame_ms_median"] /
                                                    row["frame_ms_median"], 2)
            rows.append(row)
            print(json.dumps(row), flush=True)
    finally:
        daemon.stop()

    base = rows[0]
    print()
    print("| dims | voxels | body MiB | stored | upload s | MB/s | peak RSS above idle MiB |"
          " first frame ms (load / device upload / estimate / render) | frame ms (median) |"
          " slices | predicted error | voxels / smallest | frame time / smallest |")
    print("|---|---:|---:|---|---:|---:|---:|---|---:|---|---|---:|---:|")
    for r in rows:
        print(f"| {'x'.join(map(str, r['dims']))} | {r['voxels']} | {r['body_mib']} |"
              f" {'x'.join(map(str, r['stored_dims']))} | {r['upload_s']} | {r['upload_mb_s']} |"
              f" {r['upload_peak_rss_mib']} | {r['first_frame_ms']} ({r['first_load_ms']:.0f} /"
              f" {r['first_upload_ms']:.0f} / {r['first_estimate_ms']:.0f} /"
              f" {r['first_render_ms']:.0f}) | {r['frame_ms_median']} |"
              f" {'/'.join(sorted(set(r['slices'])))} | {'/'.join(sorted(set(r['predicted_error'])))} |"
              f" {r['voxels'] / base['voxels']:.1f}x | {r['frame_ms_median'] / base['frame_ms_median']:.2f}x |")
    if args.previews:
        print()
        print("| dims | first preview ms (copy) | previews while loading | their median ms |"
              " their longest ms (queue / load / upload / render) | full volume in previews after s |"
              " first full frame ms |"
              " first preview / first full frame |")
        print("|---|---|---:|---:|---:|---:|---:|---:|")
        for r in rows:
            print(f"| {'x'.join(map(str, r['dims']))} | {r['preview_first_ms']}"
                  f" ({r['preview_first_copy']}) | {r['previews_while_loading']} |"
                  f" {r['preview_ms_median_while_loading']} | {r['preview_ms_max_while_loading']}"
                  f" ({r['preview_longest_parts']}) |"
                  f" {r['preview_full_after_s']} | {r['first_frame_ms']} |"
                  f" {r['preview_first_ms'] / r['first_frame_ms']:.3f} |")
    if args.copy_estimate:
        print()
        print("| dims | first frame | ms (median) | load / upload / estimate on copy / estimate /"
              " render ms | slices | light | predicted | achieved vs converged |"
              " on copy / volume alone |")
        print("|---|---|---:|---|---:|---:|---:|---:|---:|")
        for r in rows:
            c = r.get("copy_estimate")
            if not c:
                continue
            for mode in ("on_copy", "volume_alone"):
                m = c[mode]
                p = m["parts"]
                print(f"| {'x'.join(map(str, r['dims']))} | {mode.replace('_', ' ')} |"
                      f" {m['first_frame_ms']} | {p['Load-Ms']:.0f} / {p['Upload-Ms']:.0f} /"
                      f" {p['Estimate-Copy-Ms']:.0f} / {p['Estimate-Ms']:.0f} /"
                      f" {p['Render-Ms']:.0f} | {m['slices']} | {m['light']} | {m['predicted']} |"
                      f" {m['achieved']} |"
                      f" {c['on_copy_over_volume_alone'] if mode == 'on_copy' else ''} |")
    if args.tiled:
        print()
        print("| dims | tiles | frame ms (median) | one image frame ms | tiled / one image |")
        print("|---|---|---:|---:|---:|")
        for r in rows:
            print(f"| {'x'.join(map(str, r['dims']))} | {'/'.join(r['tiled_tiles'])} |"
                  f" {r['tiled_frame_ms_median']} | {r['frame_ms_median']} |"
                  f" {r['tiled_over_one_image']}x |")
    if args.json:
        with open(args.json, "w") as f:
            json.dump(rows, f, indent=1)


if __name__ == "__main__":
    sys.exit(main())
