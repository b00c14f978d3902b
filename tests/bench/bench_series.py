#!/usr/bin/python3
"""Time series playback over HTTP (issue 17, volume.series): per-frame latency with prefetch.

Starts its own penumbrad (default flags, a fresh data directory), uploads --frames raw uint16
volumes (the CT-like phantom of bench_volumes.py, each frame's tissue a little denser), then
plays them back twice as the browser client's preview does (128 x 128, 96 slices, light 64,
JPEG, the camera one degree further each frame so no frame comes from the frame cache), one
request every --interval-ms (a player at that frame rate), and reports per frame the latency
(request to response), and the daemon's Load-Ms (store read), Upload-Ms (device upload),
Queue-Ms and Render-Ms, as medians over the frames after the first:

  - series: the scenes name volume.series and index, so the daemon prefetches the next frames
    while it is idle between requests;
  - by id (the baseline, on a second fresh daemon in the same run): the same frames named by
    volume.id, so each frame's first showing reads and uploads its volume.

Usage: tests/bench/bench_series.py [--build build] [--size 128] [--frames 8] [--interval-ms 300]
"""
import argparse
import json
import math
import statistics
import sys
import time

import numpy as np

from bench_volumes import Daemon, header_ms, phantom


def frame_scene(volume, azimuth_deg):
    a = math.radians(35.0 + azimuth_deg)
    return {"volume": volume,
            "camera": {"position": [2.6 * math.cos(a), 1.2, 2.6 * math.sin(a)],
                       "target": [0, 0, 0]},
            "light": {"direction": [0.3, 1.0, 0.4]},
            "image": {"width": 128, "height": 128, "format": "jpeg"},
            "quality": {"slices": 96, "light_resolution": 64}}


def play(daemon, volumes, interval_ms):
    """Two passes through the frames, one request every interval_ms; per-frame figures."""
    rows = []
    next_at = time.time()
    for k in range(2 * len(volumes)):
        time.sleep(max(0.0, next_at - time.time()))
        next_at = time.time() + interval_ms / 1000.0
        t0 = time.time()
        _, h, _ = daemon.request("POST", "/v1/render",
                                 json.dumps(frame_scene(volumes[k % len(volumes)], k)).encode())
        rows.append({"latency_ms": (time.time() - t0) * 1000,
                     **{name: header_ms(h, name) for name in
                        ("Load-Ms", "Upload-Ms", "Queue-Ms", "Render-Ms")}})
    return rows


def summary(name, rows, frames):
    """The first pass after its first frame (each frame's first showing) and the second pass."""
    first, second = rows[1:frames], rows[frames:]
    mean = lambda rs, key: statistics.mean(r[key] for r in rs)
    uploaded = sum(1 for r in rows[1:] if r["Upload-Ms"] > 0)
    print(f"| {name} | {rows[0]['latency_ms']:.0f} | {mean(first, 'latency_ms'):.0f} |"
          f" {max(r['latency_ms'] for r in first):.0f} | {mean(first, 'Load-Ms'):.1f} |"
          f" {mean(first, 'Upload-Ms'):.1f} | {mean(first, 'Queue-Ms'):.1f} |"
          f" {mean(first, 'Render-Ms'):.1f} | {mean(second, 'latency_ms'):.0f} |"
          f" {uploaded} of {len(rows) - 1} |")
    return {"latency_ms": mean(first, "latency_ms")}


def main():
    parser = argparse.ArgumentParser()
    parser.add_argument("--build", default="build")
    parser.add_argument("--size", type=int, default=128)
    parser.add_argument("--frames", type=int, default=8)
    parser.add_argument("--interval-ms", type=float, default=300.0)
    args = parser.parse_args()
    n = args.size
    base = np.frombuffer(phantom(n, n, n), dtype="<u2")
    bodies = [np.clip(base.astype(np.int64) + 25 * i * (base > 500), 0, 65535).astype("<u2")
              .tobytes() for i in range(args.frames)]
    print(f"{args.frames} frames of {n}^3 uint16 ({len(bodies[0]) / 2**20:.0f} MiB each),"
          f" one request every {args.interval_ms:.0f} ms, 128 x 128 previews")
    print("| named by | first frame ms | first pass: latency ms (mean) | (max) | load ms |"
          " device upload ms | queue ms | render ms | second pass: latency ms (mean) |"
          " frames that uploaded |")
    print("|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|")
    results = {}
    for mode in ("series", "by id"):
        daemon = Daemon(args.build)
        try:
            ids = []
            for body in bodies:
                _, _, answer = daemon.request("POST", f"/v1/volumes?dims={n},{n},{n}&dtype=uint16",
                                              body, "application/octet-stream")
                ids.append(json.loads(answer)["id"])
            volumes = ([{"series": ids, "index": i} for i in range(len(ids))] if mode == "series"
                       else [{"id": i} for i in ids])
            results[mode] = summary(mode, play(daemon, volumes, args.interval_ms), len(ids))
        finally:
            daemon.stop()
    print(f"\nfirst pass latency, series / by id:"
          f" {results['series']['latency_ms'] / results['by id']['latency_ms']:.2f}")


if __name__ == "__main__":
    sys.exit(main())
