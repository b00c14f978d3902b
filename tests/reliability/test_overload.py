"""Overload: past its capacity penumbrad sheds load with 503 and Retry-After, serves every
request it accepts with the right frame, keeps its memory within the bounds its flags set,
and recovers when the load drops.

The long soak (minutes at 16 and 64 clients) is tests/reliability/soak.py; this is its short
version, bounded for CI.
"""

import os
import threading
import time

import harness
import soak

MIB = 1024


class Overload(harness.DaemonTestCase):
    # Small bounds, so that they, not the machine, decide the resident memory.
    HOST_CACHE_MIB, DEVICE_MIB, FRAME_CACHE_MIB = 16, 48, 16
    # Memory the daemon may use besides its caches and device budget once it is warm: request
    # threads' stacks as they are touched, bodies being received, frames being encoded, heap
    # fragmentation. Measured: ~60-70 MiB above the idle daemon at 64 clients.
    SLACK_MIB = 160

    def test_sheds_past_capacity_with_right_frames_bounded_memory_and_recovers(self):
        d = self.daemon(["--queue-length", "4", "--host-cache-mib", str(self.HOST_CACHE_MIB),
                         "--device-budget-mib", str(self.DEVICE_MIB),
                         "--frame-cache-mib", str(self.FRAME_CACHE_MIB)])
        d.render(harness.scene())  # the device and shaders warm, outside the measurement
        idle_kib = d.rss_kib()
        before = harness.store_state(d.data_dir)

        phases = soak.run_phases(d, [(64, 30)], warmup_s=8, log=lambda text: print("\n" + text))
        p = phases[0]
        harness.record("overload (64 clients, queue 4, 30 s)", {
            k: p[k] for k in ("requests", "served", "shed", "served_p50_ms", "served_p99_ms",
                              "failures", "mismatches", "recovered_s")})
        harness.record("overload memory MiB (idle, peak, second-half growth, beyond the stores)", [
            round(idle_kib / MIB, 1), p["memory"]["peak_mib"],
            p["memory"]["second_half_growth_mib"], p["memory"]["beyond_stores_growth_mib"]])

        # Shed: 64 clients against 4 queue slots must be refused in part, each refusal a 503
        # with Retry-After (penumbra_load counts a 503 without it as a failure).
        self.assertGreater(p["shed"], 0, p)
        self.assertEqual(p["failures"], 0, p["errors"])
        self.assertGreater(p["served"], p["shed"], p)
        # Every frame served is whole and right: the same request always gives the same bytes.
        self.assertEqual(p["bad_frames"], 0, p)
        self.assertEqual(p["mismatches"], 0, p)
        # Memory: within the bounds the flags set, and levelled off in the second half.
        bound_mib = (idle_kib / MIB + self.HOST_CACHE_MIB + self.DEVICE_MIB +
                     self.FRAME_CACHE_MIB + self.SLACK_MIB)
        self.assertLess(p["memory"]["peak_mib"], bound_mib, p["memory"])
        # No leak: the memory beyond the caches and device budget (which fill towards their
        # bounds as fast as the machine serves, on a slow one into the second half) levels
        # off. What still grows is the store's index of the volumes uploaded meanwhile, a few
        # KiB each (~1 MiB over the second half here). A frame's provenance left in OIIO's
        # string table was ~1.5 KB a frame.
        growth = p["memory"]["beyond_stores_growth_mib"]
        shed = p["shed"]
        if growth >= 12:
            # A step once, or a leak? The growth was 18.6 MiB once in CI (0.1-2.9 MiB in six
            # other runs; four 30 s phases in a row grew 11.0, 3.2, -0.8 and 2.4 MiB, levelling
            # off). The step's cause is not pinned down; glibc giving a thread a new arena
            # under a late burst of contention is the likely one. A leak goes on growing, so
            # 30 s more of the same load must leave the memory beyond the stores within 12 MiB
            # of where the first phase's second half had it.
            more = soak.run_phases(d, [(64, 30)], warmup_s=8, log=lambda text: print("\n" + text))
            harness.record("overload memory MiB after a step (growth, 30 s more)", [
                growth, round(more[0]["memory"]["beyond_stores_peak_mib"] -
                              p["memory"]["beyond_stores_peak_mib"], 1)])
            self.assertLess(more[0]["memory"]["beyond_stores_peak_mib"] -
                            p["memory"]["beyond_stores_peak_mib"], 12,
                            (p["memory"], more[0]["memory"]))
            shed += more[0]["shed"]
        # Recovered: the queue empties and a new frame is served once the load stops.
        self.assertIsNotNone(p["recovered_s"], "the queue did not drain after the load")
        self.assertLessEqual(p["threads_after"], 128 + 32, "request threads beyond the pool")

        # The metrics agree with what the clients saw.
        metrics = d.metrics()
        refused = (metrics["penumbra_queue_full_total"] +
                   metrics["penumbra_deadline_exceeded_total"])
        self.assertEqual(refused, shed, "queue_full + deadline_exceeded against the 503s")

        # Nothing stored before the load changed (uploads during it only added volumes), and
        # the index matches the files on disk.
        after = harness.store_state(d.data_dir)
        for path, digest in before.items():
            self.assertEqual(after.get(path), digest, path)
        self.assertEqual(d.volume_ids(), harness.stored_volume_ids(d.data_dir))
        self.assertServing(d)

    def test_a_client_that_ignores_retry_after_gets_quick_refusals_not_a_stall(self):
        """Clients that retry at once (no back-off) get fast 503s while the queue is full;
        the requests that are accepted still finish, and the daemon drains."""
        d = self.daemon(["--queue-length", "2"])
        report = soak.run_load(d, 48, 15, mix="preview=50,stateless=50",
                               extra=["--backoff", "0", "--preview-size", "128"])
        print("\nno back-off, 48 clients, queue 2: %d requests, %d shed, %d served (p99 %s ms)"
              % (report["requests"], report["shed"], report["all"]["served"],
                 report["all"]["served_p99_ms"]))
        harness.record("no back-off (48 clients, queue 2, 15 s): requests, shed, served",
                       [report["requests"], report["shed"], report["all"]["served"]])
        self.assertEqual(report["failures"], 0, report["errors"])
        self.assertEqual(report["mismatches"], 0)
        self.assertGreater(report["shed"], 0)
        self.assertGreater(report["all"]["served"], 0)
        t0 = time.monotonic()
        self.assertIsNotNone(soak.recovered(d), "the queue did not drain")
        self.assertLess(time.monotonic() - t0, 30)
        self.assertServing(d)


class BodyBudget(harness.DaemonTestCase):
    def test_uploads_past_the_body_budget_wait_for_room_and_memory_stays_bounded(self):
        """24 clients upload 4 MiB volumes, 12 at once, into a 16 MiB body budget: those past
        it wait until bodies ahead of them are done (nothing is refused while room comes
        within --body-wait-ms), every volume is stored whole, and memory stays within the
        budget's reach instead of 12 bodies and their volumes at once."""
        d = self.daemon(["--inflight-body-mib", "16", "--host-cache-mib", "32"])
        d.upload_raw(bytes(8 ** 3), (8, 8, 8))  # the store exists and is not empty
        idle_kib = d.rss_kib()
        before = harness.store_state(d.data_dir)
        edge = 160  # 160^3 uint8 = 3.9 MiB; stored and cached as float32
        bodies = [os.urandom(edge ** 3) for _ in range(24)]
        results = [None] * len(bodies)
        peak = [idle_kib]

        def upload(i):
            results[i] = d.upload_raw(bodies[i], (edge, edge, edge), timeout=120)

        def sample(stop):
            while not stop.is_set():
                peak[0] = max(peak[0], d.rss_kib() or 0)
                stop.wait(0.05)

        stop = threading.Event()
        sampler = threading.Thread(target=sample, args=(stop,))
        sampler.start()
        for start in (0, 12):  # two rounds of 12 at once
            threads = [threading.Thread(target=upload, args=(i,)) for i in range(start, start + 12)]
            for t in threads:
                t.start()
            for t in threads:
                t.join()
        stop.set()
        sampler.join()

        for r in results:
            self.assertEqual(r.status, 201, r)
        stored = [r.json()["id"] for r in results]
        metrics = d.metrics()
        harness.record("body budget: 24 uploads of 4 MiB, 12 at once, 16 MiB budget "
                       "(stored, waited, peak MiB over idle)",
                       [len(stored), metrics["penumbra_body_budget_waits_total"],
                        round((peak[0] - idle_kib) / MIB, 1)])
        self.assertGreater(metrics["penumbra_body_budget_waits_total"], 0,
                           "12 bodies of 4 MiB at once fitted a 16 MiB budget")
        self.assertEqual(metrics["penumbra_body_budget_refused_total"], 0)
        self.assertEqual(metrics["penumbra_request_body_bytes"], 0)
        # Stored: each file whole (store_state checks checksums), the index matching.
        after = harness.store_state(d.data_dir)
        for path, digest in before.items():
            self.assertEqual(after.get(path), digest)
        self.assertEqual(sorted(set(stored) | {p[8:-5] for p in before}),
                         harness.stored_volume_ids(d.data_dir))
        self.assertEqual(d.volume_ids(), harness.stored_volume_ids(d.data_dir))
        # Memory: at most 16 MiB of bodies at once, each becoming a float32 volume (4x) and its
        # stored copy, plus the 32 MiB host cache; 12 at once unbounded would add ~12 x 25 MiB.
        self.assertLess(peak[0] / MIB, idle_kib / MIB + 32 + 16 * 6 + 64)
        self.assertServing(d)

    def test_a_body_that_finds_no_room_in_time_is_refused_unread(self):
        """A body held half-sent keeps the budget full: the next one waits --body-wait-ms,
        then gets 503 busy with Retry-After and a message naming the budget, and nothing of
        it is stored; once the first finishes, uploads are admitted again."""
        d = self.daemon(["--inflight-body-mib", "16", "--body-wait-ms", "500"])
        before = harness.store_state(d.data_dir)
        holder = d.connect()
        n = 12 << 20
        holder.sendall(("POST /v1/volumes?dims=256,256,192&dtype=uint8 HTTP/1.1\r\nHost: x\r\n"
                        "Content-Type: application/octet-stream\r\nContent-Length: %d\r\n\r\n"
                        % n).encode() + bytes(1 << 20))
        time.sleep(0.3)
        # The second request's headers only: its body is never asked for.
        second = d.connect()
        second.sendall(b"POST /v1/volumes?dims=128,128,512&dtype=uint8 HTTP/1.1\r\nHost: x\r\n"
                       b"Content-Type: application/octet-stream\r\nContent-Length: 8388608\r\n"
                       b"\r\n")
        answer = read_response(second)
        second.close()
        harness.count("bad inputs tried")
        self.assertEqual(answer.status, 503, answer)
        harness.assert_error(self, answer, 503, "busy", "body",
                             message_has=["--inflight-body-mib", "16 MiB"])
        self.assertEqual(answer.header("Retry-After"), "1")
        self.assertEqual(answer.header("Connection"), "close")
        self.assertEqual(harness.store_state(d.data_dir), before)
        # The holder finishes: its volume is stored, and the budget is free again.
        holder.sendall(bytes(n - (1 << 20)))
        done = read_response(holder)
        holder.close()
        self.assertEqual(done.status, 201, done)
        r = d.upload_raw(bytes(64 ** 3), (64, 64, 64))
        self.assertEqual(r.status, 201, r)
        metrics = d.metrics()
        self.assertEqual(metrics["penumbra_body_budget_refused_total"], 1)
        self.assertEqual(metrics["penumbra_request_body_bytes"], 0)
        self.assertServing(d)


def read_response(sock, timeout=30):
    """Reads one HTTP response from a raw socket (Content-Length bodies)."""
    sock.settimeout(timeout)
    data = b""
    while b"\r\n\r\n" not in data:
        chunk = sock.recv(65536)
        if not chunk:
            break
        data += chunk
    head, _, body = data.partition(b"\r\n\r\n")
    lines = head.decode("latin-1").split("\r\n")
    status = int(lines[0].split()[1]) if lines and len(lines[0].split()) > 1 else 0
    headers = [tuple(x.strip() for x in l.split(":", 1)) for l in lines[1:] if ":" in l]
    length = int(dict((k.lower(), v) for k, v in headers).get("content-length", 0))
    while len(body) < length:
        chunk = sock.recv(65536)
        if not chunk:
            break
        body += chunk
    return harness.Response(status, headers, body)


class NamedVolumes(harness.DaemonTestCase):
    def test_builtin_volumes_of_many_sizes_stay_within_the_host_cache(self):
        """A client walking through builtin sizes (each a new volume the daemon makes) is held
        to --host-cache-mib: the least recently used leave, and a builtin asked for again
        after it left is made again and gives the same frame. Before the bound, every size
        asked for stayed in memory for the daemon's life (20 sizes of ~3.5 MiB here)."""
        cache_mib = 12
        # No frame cache: a frame asked for again is rendered again, from the volume.
        d = self.daemon(["--host-cache-mib", str(cache_mib), "--device-budget-mib", "48",
                         "--frame-cache-mib", "0"])
        first = d.render(harness.scene(size=32, slices=16, builtin="sphere", builtin_size=96))
        self.assertEqual(first.status, 200, first)
        idle_kib = d.rss_kib()
        peak_kib, held = idle_kib, []
        for edge in range(97, 117):  # 97^3..116^3 float32: 3.5 to 5.9 MiB each, 92 MiB in all
            r = d.render(harness.scene(size=32, slices=16, builtin="sphere", builtin_size=edge))
            self.assertEqual(r.status, 200, (edge, r))
            held.append(d.metrics()["penumbra_loaded_volume_cache_bytes"] / 2.0 ** 20)
            peak_kib = max(peak_kib, d.rss_kib())
        harness.record("builtin volumes: 20 sizes, cache MiB held at most, RSS growth MiB",
                       [round(max(held), 1), round((peak_kib - idle_kib) / 1024.0, 1)])
        self.assertLessEqual(max(held), cache_mib, held)
        self.assertGreater(max(held), cache_mib / 3.0, held)  # it does keep what fits
        # RSS: the cache, the device's copies within --device-budget-mib, one volume being
        # made, and slack; all 20 kept would be 92 MiB above idle, and their device copies
        # up to 48 more.
        self.assertLess((peak_kib - idle_kib) / 1024.0, cache_mib + 48 + 40)
        # The first size left the cache long ago: made again, the same frame.
        again = d.render(harness.scene(size=32, slices=16, builtin="sphere", builtin_size=96))
        self.assertEqual(again.status, 200, again)
        self.assertEqual(again.header("X-Penumbra-Cache"), "miss")
        self.assertEqual(again.body, first.body)
        self.assertServing(d)
