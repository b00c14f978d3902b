#!/usr/bin/python3
"""The figures of tests/deploy/replicas_test.sh, and its assertions on them.

    replicas_report.py LOAD_JSON NGINX_ACCESS_LOG KILL_EPOCH VICTIM_ADDR

LOAD_JSON: penumbra_load.py --json --samples; the access log in deploy/nginx.conf's
'penumbra' format. Prints requests, failures and p50/p99 latency before, during (the 3 s
after) and after the kill, nginx's retries, and which replica served which volume. Fails
(exit 1) if a volume's requests went to more than one replica before the kill, if any
request failed, or if the killed replica's volumes were not served by the others after it.
"""

import json
import math
import re
import sys

DURING_S = 3.0


def percentile(values, q):
    if not values:
        return float("nan")
    values = sorted(values)
    return values[min(len(values) - 1, max(0, math.ceil(q / 100 * len(values)) - 1))]


def failed(s):
    return bool(s["error"]) or s["status"] == 0 or s["status"] >= 500


LINE = re.compile(r"^(?P<t>[0-9.]+) (?P<method>\S+) (?P<uri>\S+) (?P<status>\d+) "
                  r"upstream=(?P<upstream>.*?) upstream_status=(?P<upstream_status>.*?) "
                  r"key=(?P<key>\S*) time=")


def parse_log(path):
    """deploy/nginx.conf's 'penumbra' lines; $upstream_addr lists every replica tried."""
    lines = []
    with open(path) as f:
        for line in f:
            m = LINE.match(line)
            if not m:
                continue
            upstreams = [u.strip() for u in re.split(r"[,:]\s|,", m["upstream"] + " ")
                         if u.strip() and u.strip() != "-"]
            lines.append({"t": float(m["t"]), "method": m["method"], "uri": m["uri"],
                          "status": int(m["status"]), "upstreams": upstreams,
                          "upstream_status": m["upstream_status"], "key": m["key"]})
    return lines


def main():
    load_path, log_path, kill_epoch, victim = sys.argv[1:5]
    kill_epoch = float(kill_epoch)
    with open(load_path) as f:
        load = json.load(f)
    start = load["start_epoch_s"]
    kill_t = kill_epoch - start
    samples = load["samples"]
    problems = []

    print("\nreplicas_test figures (3 replicas, nginx, %s clients, replica %s killed at t=%.1f s)"
          % (load["concurrency"], victim, kill_t))
    print("%-28s %8s %8s %9s %9s %9s" % ("window", "requests", "failed", "p50 ms", "p99 ms",
                                        "max ms"))
    windows = [("before the kill", 0, kill_t),
               ("during (%.0f s after the kill)" % DURING_S, kill_t, kill_t + DURING_S),
               ("after", kill_t + DURING_S, float("inf")),
               ("whole run", 0, float("inf"))]
    for name, lo, hi in windows:
        w = [s for s in samples if lo <= s["t"] < hi]
        lat = [s["ms"] for s in w]
        print("%-28s %8d %8d %9.1f %9.1f %9.1f" % (
            name, len(w), sum(1 for s in w if failed(s)), percentile(lat, 50),
            percentile(lat, 99), max(lat) if lat else float("nan")))
    bad = [s for s in samples if failed(s)]
    if bad:
        problems.append("%d requests failed, e.g. %s" % (len(bad), bad[:3]))
    if load["mismatches"] or load["bad_frame_count"]:
        problems.append("%d wrong frames, %d mismatches" % (load["bad_frame_count"],
                                                            load["mismatches"]))

    log = parse_log(log_path)
    renders = [l for l in log if l["uri"] == "/v1/render" and l["upstreams"]]
    retried = [l for l in log if len(l["upstreams"]) > 1]
    print("nginx: %d requests logged, %d sent again to another replica (%s)" % (
        len(log), len(retried),
        ", ".join(sorted({"%s %s" % (l["uri"], l["upstream_status"]) for l in retried}))
        or "none"))

    if not any(victim in l["upstreams"][:-1] for l in retried):
        problems.append("no request in flight on the killed replica was sent again")

    # Routing: the first replica nginx chose for each key (its hash), before and after.
    before, after = {}, {}
    for l in renders:
        if not l["key"]:
            continue
        # Before: the replica the hash chose (first tried). After: the one that answered.
        side = before if l["t"] < kill_epoch else after
        replica = l["upstreams"][0] if side is before else l["upstreams"][-1]
        counts = side.setdefault(l["key"], {})
        counts[replica] = counts.get(replica, 0) + 1
    print("which replica served which volume (requests; before the kill -> after):")
    for key in sorted(set(before) | set(after)):
        b = before.get(key, {})
        a = after.get(key, {})
        fmt = lambda d: ", ".join("%s x%d" % (u.split(":")[-1], n) for u, n in sorted(d.items()))
        print("  %-22s %-24s -> %s" % (key[:20] + ("..." if len(key) > 20 else ""),
                                       fmt(b) or "-", fmt(a) or "-"))
        if len(b) > 1:
            problems.append("volume %s went to %d replicas before the kill" % (key, len(b)))
    moved = [k for k, d in before.items() if victim in d]
    if not moved:
        problems.append("no volume was routed to the killed replica %s" % victim)
    for k in moved:
        served = {u: n for u, n in after.get(k, {}).items() if u != victim}
        if not served:
            problems.append("volume %s of the killed replica was not served after the kill" % k)
    keys = sorted(before)
    replicas_used = sorted({u for d in before.values() for u in d})
    print("  %d keys over %d replicas before the kill" % (len(keys), len(replicas_used)))
    if len(replicas_used) < 2:
        problems.append("every key hashed to one replica: the routing does not spread")

    for p in problems:
        print("replicas_test: FAIL:", p)
    return 1 if problems else 0


if __name__ == "__main__":
    sys.exit(main())
