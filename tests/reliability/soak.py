#!/usr/bin/python3
"""Soak and overload figures for penumbrad: a daemon of its own on a fresh data directory,
driven by clients/loadtest/penumbra_load.py at one or more concurrencies, its resident memory
sampled every half second. Prints, per phase: requests, throughput, latency of the served
requests (p50/p95/p99), requests shed (503 with Retry-After), failures, bad or mismatched
frames, and the memory: after the warm-up, the peak, the end, and the growth over the second
half of the phase; then whether the daemon recovered (queue empty, a frame served) after it.

    tests/reliability/soak.py [--build build] [--phase 16:60 --phase 64:300] [--json FILE]
        [--flags "--queue-length 32 ..."] [--mix preview=60,...]

The reliability suite (test_overload.py) runs a short version of the same thing in CI; the
figures in the closing note come from the long one:

    tests/reliability/soak.py --phase 16:120 --phase 64:300
"""

import argparse
import json
import os
import shlex
import sys
import tempfile
import threading
import time

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)
sys.path.insert(0, os.path.join(os.path.dirname(os.path.dirname(HERE)), "clients", "loadtest"))
sys.dont_write_bytecode = True

import harness  # noqa: E402
import penumbra_load  # noqa: E402

# The memory the daemon is given in a soak: small caches and device budget (lavapipe's device
# memory is host memory), so that they fill within the first minute and their bounds, not the
# run's length, decide the resident memory. What grows after that is the index of the volumes
# the uploads keep adding (a few KiB each); a mix without uploads shows none.
DEFAULT_FLAGS = ["--host-cache-mib", "32", "--device-budget-mib", "64", "--frame-cache-mib", "32",
                 "--queue-length", "32"]
# Renders dominate, as in interactive use; uploads keep adding volumes to the store.
DEFAULT_MIX = "preview=60,final=5,tf=15,upload=5,stateless=15"


# What the daemon's bounded stores hold (bytes), from its /metrics: each fills up to its flag's
# bound over the first part of a run, as fast as the machine serves the load.
HELD_SERIES = ("penumbra_volume_host_cache_bytes", "penumbra_loaded_volume_cache_bytes",
               "penumbra_frame_cache_bytes", "penumbra_device_memory_used_bytes")


class MemorySampler:
    """Samples the daemon's VmRSS (KiB) every `period` seconds in a thread, and beside it what
    its bounded stores hold (KiB, HELD_SERIES)."""

    def __init__(self, daemon, period=0.5):
        self.daemon, self.period = daemon, period
        self.samples = []  # (seconds since start, RSS KiB, stores' KiB or None)
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)
        self.t0 = time.monotonic()

    def _held_kib(self):
        try:
            m = self.daemon.metrics()
            return sum(m[name] for name in HELD_SERIES) / 1024.0
        except (OSError, KeyError, ValueError, AttributeError):
            return None

    def _run(self):
        while not self._stop.is_set():
            try:
                rss = self.daemon.rss_kib()
            except (OSError, TypeError):
                rss = None
            if rss:
                self.samples.append((time.monotonic() - self.t0, rss, self._held_kib()))
            self._stop.wait(self.period)

    def __enter__(self):
        self._thread.start()
        return self

    def __exit__(self, *exc):
        self._stop.set()
        self._thread.join()

    def between(self, t_from, t_to):
        return [kib for t, kib, _ in self.samples if t_from <= t < t_to]

    def beyond_stores_between(self, t_from, t_to):
        """RSS less the most the stores have held so far (KiB), where that is known: memory
        that is not the caches and device budget filling towards their bounds (freed memory a
        process keeps is counted once, at the stores' high-water mark)."""
        out, most = [], 0.0
        for t, rss, held in self.samples:
            if held is not None:
                most = max(most, held)
                if t_from <= t < t_to:
                    out.append(rss - most)
        return out


def memory_summary(sampler, t_start, t_end, warmup_s):
    """MiB: the first sample after the warm-up, the peak, the last, and the growth from the
    peak of the phase's first half to the peak of its second half (a leak shows as growth that
    does not level off; caches filling level off, on a fast machine in the first half). And
    the same growth of the memory beyond the bounded stores (MemorySampler), which their
    filling does not move whenever it happens: a leak's measure on a slow machine too."""
    mib = 1024.0
    mid = t_start + (t_end - t_start) / 2
    warm = sampler.between(t_start + warmup_s, t_end) or sampler.between(t_start, t_end)
    first = sampler.between(t_start, mid)
    second = sampler.between(mid, t_end)
    first_beyond = sampler.beyond_stores_between(t_start, mid)
    second_beyond = sampler.beyond_stores_between(mid, t_end)
    return {
        "after_warmup_mib": round(warm[0] / mib, 1) if warm else None,
        "peak_mib": round(max(warm) / mib, 1) if warm else None,
        "end_mib": round(warm[-1] / mib, 1) if warm else None,
        "first_half_peak_mib": round(max(first) / mib, 1) if first else None,
        "second_half_peak_mib": round(max(second) / mib, 1) if second else None,
        "second_half_growth_mib": round((max(second) - max(first)) / mib, 1)
        if first and second else None,
        "beyond_stores_growth_mib": round((max(second_beyond) - max(first_beyond)) / mib, 1)
        if first_beyond and second_beyond else None,
        "beyond_stores_peak_mib": round(max(second_beyond) / mib, 1) if second_beyond else None,
        "samples": len(warm),
    }


def run_load(daemon, concurrency, seconds, mix=DEFAULT_MIX, extra=()):
    """One penumbra_load run against the daemon; its JSON report."""
    with tempfile.NamedTemporaryFile(suffix=".json", delete=False) as f:
        out = f.name
    argv = ["--url", "http://127.0.0.1:%d" % daemon.port, "--duration", str(seconds),
            "--concurrency", str(concurrency), "--mix", mix, "--json", out, "--quiet",
            "--timeout", "120"] + list(extra)
    if daemon.token:
        argv += ["--token", daemon.token]
    try:
        penumbra_load.main(argv)
        with open(out) as f:
            return json.load(f)
    finally:
        os.unlink(out)


def recovered(daemon, timeout=30):
    """After the load: seconds until the queue is empty and a new frame (no cache hit) is
    served; None if that did not happen within `timeout`."""
    t0 = time.monotonic()
    while time.monotonic() - t0 < timeout:
        r = daemon.request("GET", "/readyz")
        if r.status == 200 and r.json().get("queue_depth") == 0:
            frame = daemon.render(harness.scene(size=48, slices=48, light=1.2345))
            if frame.status == 200:
                return round(time.monotonic() - t0, 2)
        time.sleep(0.1)
    return None


def run_phases(daemon, phases, mix=DEFAULT_MIX, warmup_s=10.0, log=print):
    """phases: [(concurrency, seconds)]. Returns one dict of figures per phase."""
    results = []
    with MemorySampler(daemon) as sampler:
        for concurrency, seconds in phases:
            t_start = time.monotonic() - sampler.t0
            report = run_load(daemon, concurrency, seconds, mix)
            t_end = time.monotonic() - sampler.t0
            a = report["all"]
            phase = {
                "concurrency": concurrency,
                "seconds": report["duration_s"],
                "requests": report["requests"],
                "throughput_rps": report["throughput_rps"],
                "served": a.get("served"),
                "served_p50_ms": a.get("served_p50_ms"),
                "served_p95_ms": a.get("served_p95_ms"),
                "served_p99_ms": a.get("served_p99_ms"),
                "shed": report["shed"],
                "failures": report["failures"],
                "bad_frames": report["bad_frame_count"],
                "mismatches": report["mismatches"],
                "uploaded": report["uploaded"],
                "status": report["status"],
                "errors": report["errors"],
                "kinds": {k: {"requests": v["requests"], "served_p50_ms": v["served_p50_ms"],
                              "served_p99_ms": v["served_p99_ms"], "shed": v["shed"]}
                          for k, v in report["kinds"].items()},
                "memory": memory_summary(sampler, t_start, t_end,
                                         min(warmup_s, (t_end - t_start) / 4)),
                "recovered_s": recovered(daemon),
                "threads_after": daemon.threads(),
                "held_mib": held_mib(daemon),
            }
            results.append(phase)
            log(format_phase(phase))
    return results


def held_mib(daemon):
    """What the daemon's bounded stores hold now (MiB), and the volumes stored."""
    m = daemon.metrics()
    mib = 1024.0 * 1024.0
    return {"host_cache": round(m.get("penumbra_volume_host_cache_bytes", 0) / mib, 1),
            "device": round(m.get("penumbra_device_memory_used_bytes", 0) / mib, 1),
            "volumes_stored": int(m.get("penumbra_volumes", 0))}


def format_phase(p):
    m = p["memory"]
    return ("%3d clients %5.0f s: %6d requests (%5.1f/s), served %d: p50 %s p95 %s p99 %s ms; "
            "shed %d; failures %d; bad frames %d; mismatched %d\n"
            "                 memory MiB: after warm-up %s, peak %s, end %s, second-half growth "
            "%s (beyond the stores %s); recovered in %s s; %s threads\n"
            "                 held: host cache %s MiB, device %s MiB, %d volumes stored" % (
                p["concurrency"], p["seconds"], p["requests"], p["throughput_rps"], p["served"],
                p["served_p50_ms"], p["served_p95_ms"], p["served_p99_ms"], p["shed"],
                p["failures"], p["bad_frames"], p["mismatches"], m["after_warmup_mib"],
                m["peak_mib"], m["end_mib"], m["second_half_growth_mib"],
                m["beyond_stores_growth_mib"], p["recovered_s"],
                p["threads_after"], p["held_mib"]["host_cache"], p["held_mib"]["device"],
                p["held_mib"]["volumes_stored"]))


def main(argv):
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--build", default=os.path.join(harness.ROOT, "build"))
    p.add_argument("--phase", action="append", default=[],
                   help="CLIENTS:SECONDS, repeatable (default 16:60 and 64:180)")
    p.add_argument("--flags", default=" ".join(DEFAULT_FLAGS), help="penumbrad flags")
    p.add_argument("--mix", default=DEFAULT_MIX)
    p.add_argument("--json", help="write the figures as JSON here")
    a = p.parse_args(argv)
    os.environ["PENUMBRA_BUILD_DIR"] = os.path.abspath(a.build)
    phases = [tuple(int(x) for x in s.split(":")) for s in (a.phase or ["16:60", "64:180"])]
    work = tempfile.mkdtemp(prefix="penumbra-soak-")
    daemon = harness.Daemon(os.path.join(work, "data"), shlex.split(a.flags))
    daemon.start()
    try:
        print("penumbrad %s, flags: %s, mix: %s" % (harness.daemon_binary(), a.flags, a.mix))
        print("memory at start: %.1f MiB" % (daemon.rss_kib() / 1024.0))
        results = run_phases(daemon, phases, a.mix)
        alive = daemon.alive()
        state = harness.store_state(daemon.data_dir)
        ids = daemon.volume_ids()
        consistent = sorted(ids) == harness.stored_volume_ids(daemon.data_dir)
        print("after all phases: daemon %s; %d volumes stored, each file's checksum verified; "
              "index %s the files on disk" % ("alive" if alive else "DEAD", len(state),
                                              "matches" if consistent else "DOES NOT MATCH"))
    finally:
        rc = daemon.stop()
        if os.environ.get("KEEP") != "1":
            os.system("rm -rf " + shlex.quote(work))
    if a.json:
        with open(a.json, "w") as f:
            json.dump({"flags": a.flags, "mix": a.mix, "phases": results, "exit_status": rc},
                      f, indent=1)
    ok = alive and consistent and all(
        r["failures"] == 0 and r["mismatches"] == 0 and r["bad_frames"] == 0 and r["recovered_s"]
        is not None for r in results)
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
