"""Security and bad input against a real penumbrad: the token on every route that needs it,
CORS, path traversal in every name and id, integer overflow in volume sizes, oversized and
malformed requests. Every refusal is checked for its status, its error code, a message that
says what was wrong, that the stored data (harness.store_state) is unchanged, that no file
outside the data directory was touched, and that the daemon still serves.

One daemon per configuration; each test seeds its store with two volumes and a phase table so
that "unchanged" means something.
"""

import base64
import gzip
import os
import re
import socket
import struct
import time
import unittest

import harness
from harness import assert_error

ROOT = harness.ROOT
TOKEN = "s3cret-Token_1"
SERVER_CPP = os.path.join(ROOT, "server", "http", "src", "server.cpp")


# ---------------------------------------------------------------------------------------------
# Helpers


def table_csv(tilt=0.5):
    """A valid RGB phase table (angle in degrees, then r, g, b); tilt makes distinct ones."""
    import math
    rows = ["angle, r, g, b"]
    for a in range(0, 181, 5):
        c = math.cos(math.radians(a))
        rows.append("%d, %.6f, 1, %.6f" % (a, 1.5 + tilt * c, 1.5 - tilt * c))
    return ("\n".join(rows) + "\n").encode()


def nrrd(sizes, dtype="uint8", encoding="raw", extra="", data=b""):
    words = sizes.split()
    head = "NRRD0004\ntype: %s\ndimension: %d\nsizes: %s\nencoding: %s\n%s\n" % (
        dtype, len(words), sizes, encoding, extra)
    return head.encode() + data


def nifti1(dims, datatype=2, bitpix=8, data=b"", vox_offset=352.0):
    """A NIfTI-1 single file: dims is dim[0..7] (int16 each)."""
    h = bytearray(348)
    struct.pack_into("<i", h, 0, 348)
    dims = list(dims) + [1] * (8 - len(dims))
    struct.pack_into("<8h", h, 40, *dims)
    struct.pack_into("<hh", h, 70, datatype, bitpix)
    struct.pack_into("<8f", h, 76, 1, 1, 1, 1, 1, 1, 1, 1)
    struct.pack_into("<fff", h, 108, vox_offset, 1.0, 0.0)
    h[344:348] = b"n+1\0"
    return bytes(h) + b"\0\0\0\0" + data


def nifti2(dims, datatype=2, bitpix=8, data=b"", vox_offset=544):
    """A NIfTI-2 single file: dims is dim[0..7] (int64 each)."""
    h = bytearray(540)
    struct.pack_into("<i", h, 0, 540)
    h[4:12] = b"n+2\0\r\n\x1a\n"
    struct.pack_into("<hh", h, 12, datatype, bitpix)
    dims = list(dims) + [1] * (8 - len(dims))
    struct.pack_into("<8q", h, 16, *dims)
    struct.pack_into("<8d", h, 104, 1, 1, 1, 1, 1, 1, 1, 1)
    struct.pack_into("<q", h, 168, vox_offset)
    struct.pack_into("<dd", h, 176, 1.0, 0.0)
    return bytes(h) + b"\0\0\0\0" + data


def raw_request(daemon, data, half_close=False, timeout=20, linger=None):
    """Sends raw bytes on a new connection and reads one answer. Returns a harness.Response
    (status None when the daemon closed the connection without answering); with linger,
    .closed says whether the daemon closed the connection within that many seconds after."""
    s = socket.create_connection(("127.0.0.1", daemon.port), timeout=timeout)
    try:
        try:
            s.sendall(data)
            if half_close:
                s.shutdown(socket.SHUT_WR)
        except (BrokenPipeError, ConnectionResetError, OSError):
            # Answered (and closed) before it read everything: read the answer. OSError:
            # shutdown() on a connection the daemon has closed already (ENOTCONN).
            pass
        buf = b""
        while b"\r\n\r\n" not in buf:
            try:
                chunk = s.recv(65536)
            except (ConnectionResetError, socket.timeout):
                chunk = b""
            if not chunk:
                r = harness.Response(0, [], buf)
                r.status = None
                r.closed = True
                return r
            buf += chunk
        head, body = buf.split(b"\r\n\r\n", 1)
        lines = head.decode("latin-1").split("\r\n")
        status = int(lines[0].split()[1])
        headers = [tuple(x.strip() for x in line.split(":", 1)) for line in lines[1:] if ":" in line]
        length = int(dict((k.lower(), v) for k, v in headers).get("content-length", "0"))
        while len(body) < length:
            chunk = s.recv(65536)
            if not chunk:
                break
            body += chunk
        r = harness.Response(status, headers, body[:length])
        r.closed = None
        if linger is None:
            return r
        s.settimeout(linger)
        try:
            r.closed = s.recv(65536) == b""
        except socket.timeout:
            r.closed = False
        except ConnectionResetError:
            r.closed = True
        return r
    finally:
        s.close()


def tree(top, skip=()):
    """{relative path: (size, mtime_ns)} of everything under top, folders and links included,
    leaving out the paths in skip (and everything under them)."""
    out = {}
    for folder, dirs, files in os.walk(top, followlinks=False):
        rel_folder = os.path.relpath(folder, top)
        dirs[:] = [d for d in dirs if os.path.normpath(os.path.join(rel_folder, d)) not in skip]
        for name in dirs + files:
            rel = os.path.normpath(os.path.join(rel_folder, name))
            if rel in skip:
                continue
            st = os.lstat(os.path.join(folder, name))
            out[rel] = (st.st_size, st.st_mtime_ns)
    return out


class SecurityCase(harness.DaemonTestCase):
    """A daemon with a seeded store, and assertions that record what they tried."""

    def seeded(self, flags=(), token=""):
        d = self.daemon(flags, token=token)
        self.ids = []
        for seed in (1, 2):
            r = d.upload_raw(harness.random_volume(16, seed), (16, 16, 16))
            self.assertEqual(r.status, 201, r)
            self.ids.append(r.json()["id"])
        r = d.request("POST", "/v1/phase-tables", table_csv(0.5), {"Content-Type": "text/csv"})
        self.assertEqual(r.status, 201, r)
        self.table = r.json()["id"]
        self.state = harness.store_state(d.data_dir)
        self.assertEqual(len(self.state), 3, self.state)
        return d

    def assertStoreUnchanged(self, d):
        self.assertEqual(harness.store_state(d.data_dir), self.state,
                         "the stored data changed")
        self.assertEqual(harness.leftovers(d.data_dir), [])

    def refused(self, d, method, path, body=None, status=None, code=None, field=None,
                message_has=(), headers=None, auth=True, counter="bad inputs tried"):
        """One bad request: refused with this status and code, a message, nothing stored."""
        r = d.request(method, path, body, headers, auth=auth)
        harness.count(counter)
        assert_error(self, r, status, code, field=field, message_has=message_has)
        self.assertLess(len(r.error()["message"]), 600, "an overlong message: %r" % r)
        self.assertTrue(d.alive(), "penumbrad exited: " + d.log_tail())
        return r

    def refused_one_of(self, d, method, path, body, statuses, field, text, headers=None,
                       label=None):
        """A bad request refused with one of these statuses (sizes may be too large or out
        of range), an error code, the field and a message holding text."""
        with self.subTest(label or path):
            r = d.request(method, path, body, headers)
            harness.count("bad inputs tried")
            self.assertIn(r.status, statuses, r)
            error = r.error()
            self.assertIsNotNone(error, r)
            assert_error(self, r, r.status, error.get("code"), field, text)
            self.assertLess(len(error["message"]), 600, r)
            self.assertTrue(d.alive(), "penumbrad exited: " + d.log_tail())
            return r


# ---------------------------------------------------------------------------------------------
# The token


def route_table():
    """(pattern, methods) of server.cpp's routes(): what the token must guard."""
    with open(SERVER_CPP) as f:
        text = f.read()
    return re.findall(r'\{std::regex\("([^"]+)"\),\s*"([A-Z,]+)"\}', text)


class TokenTest(SecurityCase):
    BAD_AUTH = [
        None,                                   # no Authorization header
        "Bearer wrong",
        "Bearer " + TOKEN[:-1],                 # a prefix
        "Bearer " + TOKEN + "x",                # a suffix
        "Bearer x" + TOKEN,
        "Bearer " + TOKEN.upper(),              # the token is case-sensitive
        "Bearer " + TOKEN + " " + TOKEN,
        "Basic " + base64.b64encode(("user:" + TOKEN).encode()).decode(),
        "Basic " + TOKEN,
        "Token " + TOKEN,
        TOKEN,                                  # no scheme
        "Bearer",                               # no token
        "Bearer ",
        "Bearer\t" + TOKEN,                     # the separator is a space
        "BearerX " + TOKEN,
    ]
    # Scheme names are case-insensitive (RFC 7235 2.1) and credentials follow one or more
    # spaces (RFC 6750 2.1: "Bearer" 1*SP b64token): all of these are the token.
    GOOD_AUTH = ["Bearer " + TOKEN, "bearer " + TOKEN, "BEARER " + TOKEN, "Bearer  " + TOKEN]

    def requests(self, d):
        """Every route that needs the token, with bodies that would change the store if the
        token were not checked: (method, path, body, content type)."""
        vol, scn, tab = self.ids[0], self.scene_id, self.table
        scene = harness.scene(volume=self.ids[1], size=32, slices=32)
        parts = {"camera": {"position": [2, 1, 2]}, "light": {"direction": [0, 1, 0]},
                 "transfer_function": {"points": [{"value": 0, "color": [1, 1, 1],
                                                   "opacity": 0.2}]},
                 "phase": {"model": "hg", "g": 0.3}, "image": {"width": 40, "height": 40},
                 "quality": {"slices": 40}}
        out = [
            ("GET", "/readyz", None), ("GET", "/metrics", None), ("GET", "/v1/device", None),
            ("GET", "/v1/openapi.json", None), ("GET", "/v1/volumes", None),
            ("POST", "/v1/volumes?dims=16,16,16&dtype=uint8", harness.random_volume(16, 3)),
            ("GET", "/v1/volumes/" + vol, None), ("DELETE", "/v1/volumes/" + vol, None),
            ("POST", "/v1/render", scene),
            ("POST", "/v1/phase", {"phase": {"model": "hg", "g": 0.5}}),
            ("GET", "/v1/phase-tables", None),
            ("POST", "/v1/phase-tables", table_csv(0.25)),
            ("GET", "/v1/phase-tables/" + tab, None), ("DELETE", "/v1/phase-tables/" + tab, None),
            ("GET", "/v1/scenes", None), ("POST", "/v1/scenes", scene),
            ("GET", "/v1/scenes/" + scn, None),
            ("PATCH", "/v1/scenes/" + scn, {"image": {"width": 48, "height": 48}}),
            ("DELETE", "/v1/scenes/" + scn, None),
            ("GET", "/v1/scenes/%s/frame" % scn, None), ("GET", "/v1/scenes/%s/phase" % scn, None),
            # Not routes, or not their methods: still no answer but 401 without the token.
            ("GET", "/v1/nothing", None), ("PUT", "/v1/render", scene), ("POST", "/", scene),
            ("DELETE", "/index.html", None), ("GET", "/v1", None), ("GET", "/v1/", None),
        ]
        out += [("PUT", "/v1/scenes/%s/%s" % (scn, part), body) for part, body in parts.items()]
        return out

    def test_every_route_needs_the_token_and_refusals_store_nothing(self):
        d = self.seeded(["--cors-origins", "http://a.test"], token=TOKEN)
        r = d.request("POST", "/v1/scenes", harness.scene(volume=self.ids[0], size=32))
        self.assertEqual(r.status, 201, r)
        self.scene_id = r.json()["id"]
        scene_before = d.request("GET", "/v1/scenes/" + self.scene_id).json()
        outside = tree(self.work, skip={"data0"})
        requests = self.requests(d)

        # Every route of server.cpp but /healthz and the static files is in the list.
        for pattern, methods in route_table():
            if pattern in ("/healthz", "/(?!v1/).*"):
                continue
            for method in methods.split(","):
                self.assertTrue(
                    any(m == method and re.fullmatch(pattern, p.split("?")[0])
                        for m, p, _ in requests),
                    "%s %s is not checked for the token" % (method, pattern))

        unauthorized = None
        for auth in self.BAD_AUTH:
            for method, path, body in requests:
                r = d.request(method, path, body,
                              {"Authorization": auth} if auth is not None else {}, auth=False)
                harness.count("security checks")
                assert_error(self, r, 401, "unauthorized",
                             message_has="Authorization: Bearer")
                self.assertEqual(r.header("WWW-Authenticate"), "Bearer", r)
                # The same answer whatever the request: nothing about the store leaks.
                unauthorized = unauthorized or r.body
                self.assertEqual(r.body, unauthorized, (method, path))
        # The token is not taken from the query either.
        for path in ("/v1/volumes?token=" + TOKEN, "/v1/volumes?access_token=" + TOKEN):
            r = d.request("GET", path, auth=False)
            harness.count("security checks")
            assert_error(self, r, 401, "unauthorized")
        # A second Authorization header does not help a wrong first one.
        r = raw_request(d, ("GET /v1/volumes HTTP/1.1\r\nHost: x\r\nAuthorization: Bearer no\r\n"
                            "Authorization: Bearer %s\r\nConnection: close\r\n\r\n"
                            % TOKEN).encode())
        harness.count("security checks")
        assert_error(self, r, 401, "unauthorized")
        # A refused body is never read: the answer closes the connection, so that no request
        # can be read from the middle of it.
        smuggled = ("GET /v1/volumes HTTP/1.1\r\nHost: x\r\nAuthorization: Bearer %s\r\n\r\n"
                    % TOKEN).encode()
        r = raw_request(d, b"POST /v1/render HTTP/1.1\r\nHost: x\r\nContent-Length: %d\r\n\r\n"
                        % len(smuggled) + smuggled)
        harness.count("security checks")
        assert_error(self, r, 401, "unauthorized")
        self.assertEqual(r.header("Connection"), "close", r.headers)

        # Nothing of the refused uploads, deletes, patches or puts happened.
        self.assertStoreUnchanged(d)
        self.assertEqual(tree(self.work, skip={"data0"}), outside)
        self.assertEqual(d.volume_ids(), sorted(self.ids))
        self.assertEqual(d.request("GET", "/v1/scenes/" + self.scene_id).json(), scene_before)
        self.assertEqual(d.request("GET", "/v1/scenes").json(), [self.scene_id])

        # The right token, however the scheme is spelt, opens every read-only route.
        for auth in self.GOOD_AUTH:
            r = d.request("GET", "/v1/volumes", headers={"Authorization": auth}, auth=False)
            harness.count("security checks")
            self.assertEqual(r.status, 200, (auth, r))
        for path in ("/v1/volumes", "/v1/volumes/" + self.ids[0], "/v1/phase-tables/" + self.table,
                     "/v1/scenes/" + self.scene_id, "/v1/scenes/%s/phase" % self.scene_id,
                     "/v1/device", "/readyz", "/metrics", "/v1/openapi.json"):
            self.assertEqual(d.request("GET", path).status, 200, path)

        # Without a token: /healthz, and GET/HEAD of the browser client's files (so that the
        # page can load and ask for the token); a missing file is a plain 404.
        for method, path, status in (("GET", "/healthz", 200), ("GET", "/", 200),
                                     ("HEAD", "/", 200), ("GET", "/index.html", 200),
                                     ("GET", "/no-such-file.js", 404)):
            r = d.request(method, path, auth=False)
            harness.count("security checks")
            self.assertEqual(r.status, status, (method, path, r))
        self.assertStoreUnchanged(d)
        self.assertServing(d)


# ---------------------------------------------------------------------------------------------
# CORS


class CorsTest(SecurityCase):
    def cors(self, d, method, path, origin, auth=True, headers=None):
        h = dict(headers or {})
        if origin is not None:
            h["Origin"] = origin
        r = d.request(method, path, headers=h, auth=auth)
        harness.count("security checks")
        self.assertIsNone(r.header("Access-Control-Allow-Credentials"), r.headers)
        return r

    def test_configured_origins_only(self):
        d = self.seeded(["--cors-origins", "http://a.test,http://b.test"], token=TOKEN)
        for origin in ("http://a.test", "http://b.test"):
            r = self.cors(d, "GET", "/v1/volumes", origin)
            self.assertEqual(r.status, 200, r)
            self.assertEqual(r.header("Access-Control-Allow-Origin"), origin)
            self.assertIn("Origin", r.header("Vary", ""))
            exposed = r.header("Access-Control-Expose-Headers", "")
            for header in ("ETag", "Retry-After", "X-Penumbra-Predicted-Error",
                           "X-Penumbra-Render-Ms", "X-Penumbra-Cache"):
                self.assertIn(header, exposed)
        # Origins compare exactly: scheme, host, port, no path, no suffix or case games.
        for origin in ("http://c.test", "null", "http://a.test.evil.example", "http://A.TEST",
                       "https://a.test", "http://a.test:8080", "http://a.test/", "",
                       "http://a.test, http://c.test", "*", "http://evil.example/http://a.test"):
            r = self.cors(d, "GET", "/v1/volumes", origin)
            self.assertEqual(r.status, 200, r)
            self.assertIsNone(r.header("Access-Control-Allow-Origin"), (origin, r.headers))
        r = self.cors(d, "GET", "/v1/volumes", None)
        self.assertIsNone(r.header("Access-Control-Allow-Origin"))

        # A 401 to an allowed origin carries the allow header (the page can read the error
        # and ask for the token) and nothing else.
        r = self.cors(d, "GET", "/v1/volumes", "http://a.test", auth=False)
        assert_error(self, r, 401, "unauthorized")
        self.assertEqual(r.header("Access-Control-Allow-Origin"), "http://a.test")

        # Preflight: answered without the token (browsers send none), with no body and the
        # same answer whether or not the id exists; only allowed origins get the allow header.
        preflight = {"Access-Control-Request-Method": "POST",
                     "Access-Control-Request-Headers": "authorization, content-type"}
        answers = set()
        for path in ("/v1/render", "/v1/volumes/" + self.ids[0], "/v1/volumes/" + "0" * 64,
                     "/v1/phase-tables/" + self.table, "/v1/scenes/nothing", "/metrics"):
            r = self.cors(d, "OPTIONS", path, "http://a.test", auth=False, headers=preflight)
            self.assertEqual(r.status, 204, r)
            self.assertEqual(r.body, b"")
            self.assertEqual(r.header("Access-Control-Allow-Origin"), "http://a.test")
            methods = r.header("Access-Control-Allow-Methods", "")
            allowed = r.header("Access-Control-Allow-Headers", "").lower()
            for m in ("GET", "POST", "PUT", "PATCH", "DELETE"):
                self.assertIn(m, methods)
            for header in ("authorization", "content-type", "x-penumbra-deadline-ms",
                           "x-penumbra-volume"):
                self.assertIn(header, allowed)
            answers.add(tuple(sorted((k, v) for k, v in r.headers.items() if k != "date")))
        self.assertEqual(len(answers), 1, answers)
        r = self.cors(d, "OPTIONS", "/v1/render", "http://c.test", auth=False, headers=preflight)
        self.assertEqual(r.status, 204, r)
        self.assertIsNone(r.header("Access-Control-Allow-Origin"))
        # An OPTIONS with a body (a valid upload) stores nothing.
        r = d.request("OPTIONS", "/v1/volumes?dims=16,16,16&dtype=uint8",
                      harness.random_volume(16, 7), {"Origin": "http://a.test"}, auth=False)
        harness.count("security checks")
        self.assertEqual((r.status, r.body), (204, b""))
        self.assertStoreUnchanged(d)
        self.assertServing(d)

    def test_no_origins_configured_and_any_origin(self):
        d = self.seeded()
        for origin in ("http://a.test", "null", "*"):
            r = self.cors(d, "GET", "/v1/volumes", origin)
            self.assertEqual(r.status, 200, r)
            self.assertIsNone(r.header("Access-Control-Allow-Origin"), r.headers)
            r = self.cors(d, "OPTIONS", "/v1/render", origin,
                          headers={"Access-Control-Request-Method": "POST"})
            self.assertEqual((r.status, r.body), (204, b""))
            self.assertIsNone(r.header("Access-Control-Allow-Origin"), r.headers)
        d.stop()

        # '*': any origin may read answers; no credentials are ever allowed (the token is an
        # explicit header, never a cookie).
        d = self.daemon(["--cors-origins", "*"])
        for origin in ("http://a.test", "https://x.example:8443", "null"):
            r = self.cors(d, "GET", "/v1/volumes", origin)
            self.assertEqual(r.status, 200, r)
            self.assertIn(r.header("Access-Control-Allow-Origin"), (origin, "*"), r.headers)
            if r.header("Access-Control-Allow-Origin") != "*":
                self.assertIn("Origin", r.header("Vary", ""))
        r = self.cors(d, "GET", "/v1/volumes", None)
        self.assertIsNone(r.header("Access-Control-Allow-Origin"))
        self.assertServing(d)


# ---------------------------------------------------------------------------------------------
# Path traversal in names and ids


class TraversalTest(SecurityCase):
    def setUp(self):
        super().setUp()
        w = self.work
        self.allow = os.path.join(w, "allow")
        os.makedirs(self.allow)
        os.makedirs(os.path.join(w, "allow2"))
        os.makedirs(os.path.join(w, "canary"))
        small = nrrd("8 8 8", data=bytes(range(256)) * 2)
        for path in ("allow/ok.nrrd", "secret.nrrd", "allow2/secret.nrrd", "canary/secret.nrrd"):
            with open(os.path.join(w, path), "wb") as f:
                f.write(small)
        with open(os.path.join(w, "secret.raw"), "wb") as f:
            f.write(bytes(512))
        with open(os.path.join(w, "canary", "keep.txt"), "w") as f:
            f.write("canary\n")
        os.symlink("../secret.nrrd", os.path.join(self.allow, "link.nrrd"))
        os.symlink("../canary", os.path.join(self.allow, "linkdir"))
        os.symlink("../secret.raw", os.path.join(self.allow, "rawlink"))
        for name, data_file in (("up.nhdr", "../secret.raw"), ("abs.nhdr", w + "/secret.raw"),
                                ("viaLink.nhdr", "rawlink"), ("list.nhdr", "LIST")):
            with open(os.path.join(self.allow, name), "wb") as f:
                f.write(nrrd("8 8 8", extra="data file: %s\n" % data_file))

    def outside(self):
        return tree(self.work, skip={"data0", "data0.log"})

    def test_ids_in_paths(self):
        d = self.seeded(["--import-allowlist", self.allow])
        r = d.request("POST", "/v1/scenes", harness.scene(volume=self.ids[0], size=32))
        self.assertEqual(r.status, 201, r)
        scene_id = r.json()["id"]
        before = self.outside()
        vol = self.ids[0]
        bad_ids = [
            "..%2F..%2Fetc%2Fpasswd", "..%2f" + vol, "%2e%2e", "%2E%2E%2F%2E%2E%2Fcanary",
            "..", ".", "...", vol + "%00", "%00", vol + "%00.pvol", vol + ".pvol", vol.upper(),
            vol + "a", vol[:-1], "g" * 64, "x" * 5000, "%252e%252e%252f", "..%5C..%5Cwindows",
            vol + "%0d%0aSet-Cookie:%20x=1", "%ff%fe", "~root", "%24(id)", "%2e%2e%2fvolumes%2f" + vol,
            self.table + "%2f..", "volumes%2f" + vol + ".pvol",
        ]
        routes = [("GET", "/v1/volumes/%s", None), ("DELETE", "/v1/volumes/%s", None),
                  ("GET", "/v1/phase-tables/%s", None), ("DELETE", "/v1/phase-tables/%s", None),
                  ("GET", "/v1/scenes/%s", None), ("DELETE", "/v1/scenes/%s", None),
                  ("PATCH", "/v1/scenes/%s", {"image": {"width": 40}}),
                  ("PUT", "/v1/scenes/%s/camera", {"fov_y_deg": 40}),
                  ("GET", "/v1/scenes/%s/frame", None), ("GET", "/v1/scenes/%s/phase", None)]
        for bad in bad_ids:
            for method, pattern, body in routes:
                r = self.refused(d, method, pattern % bad, body, 404, "not_found")
                self.assertIsNone(r.header("Set-Cookie"), r.headers)
                # A malformed id is not echoed back at length.
                self.assertNotIn("x" * 200, r.error()["message"])
        # What an id names inside the data directory is not reachable either.
        for path in ("/volumes/" + vol + ".pvol", "/v1/volumes/../volumes/" + vol,
                     "/../" + os.path.basename(d.data_dir) + "/volumes/" + vol + ".pvol"):
            r = self.refused(d, "GET", path, None, 404, "not_found")
        # The real ids still work and nothing was removed.
        self.assertStoreUnchanged(d)
        self.assertEqual(self.outside(), before)
        self.assertEqual(d.request("GET", "/v1/scenes/" + scene_id).status, 200)
        self.assertEqual(d.request("GET", "/v1/volumes/" + vol).status, 200)
        self.assertServing(d)

    def test_ids_and_paths_in_documents(self):
        d = self.seeded(["--import-allowlist", self.allow])
        before = self.outside()
        base = harness.scene(size=32, slices=32)

        def with_volume(volume):
            s = dict(base)
            s["volume"] = volume
            s["transfer_function"] = {"points": [{"value": 0, "color": [1, 1, 1], "opacity": 0},
                                                 {"value": 255, "color": [1, 1, 1],
                                                  "opacity": 0.5}]}
            return s

        # Volume ids: only the id alphabet (no '/', '.', NUL), at most 128 characters.
        for bad in ("../../etc/passwd", "a/b", "..", ".", "", "x" * 129, "id\u0000",
                    "..\\..\\x", self.ids[0] + "/../x", "%2e%2e"):
            for path in ("/v1/render", "/v1/scenes"):
                r = self.refused(d, "POST", path, with_volume({"id": bad}), 422,
                                 "invalid_value", "volume.id", "volume.id")
        self.refused(d, "POST", "/v1/render", with_volume({"id": "0" * 64}), 404, "not_found",
                     "volume.id")
        # Phase table ids in scenes: content hashes only.
        for bad in ("../" + self.table, self.table + "/..", "x" * 64, "../../etc/passwd"):
            s = dict(base)
            s["phase"] = {"model": "mie", "mie": {"table": bad}}
            r = self.refused(d, "POST", "/v1/render", s, 422, "invalid_value", "phase.mie.table",
                             "phase.mie.table")

        # volume.path: only under --import-allowlist, symbolic links resolved first.
        w = self.work
        r = d.render(with_volume({"path": os.path.join(self.allow, "ok.nrrd")}))
        self.assertEqual(r.status, 200, r)
        forbidden = ["/etc/passwd", w + "/secret.nrrd", self.allow + "/../secret.nrrd",
                     self.allow + "/./../secret.nrrd", self.allow + "//..//secret.nrrd",
                     w + "/allow2/secret.nrrd",  # a sibling whose name starts like the allowlist
                     self.allow + "/link.nrrd", self.allow + "/linkdir/secret.nrrd",
                     "../secret.nrrd", "secret.nrrd", "allow/../secret.nrrd",
                     "file://" + w + "/secret.nrrd", "~/secret.nrrd", w, "/"]
        for path in forbidden:
            self.refused(d, "POST", "/v1/render", with_volume({"path": path}), 403, "forbidden",
                         "volume.path", "import allowlist")
        for bad in ("", "x" * 5000, self.allow + "/ok.nrrd\u0000.png"):
            self.refused(d, "POST", "/v1/render", with_volume({"path": bad}), 422,
                         "invalid_value", "volume.path", "volume.path")
        # A scene may hold a path; its frame is refused the same way.
        r = d.request("POST", "/v1/scenes", with_volume({"path": w + "/secret.nrrd"}))
        if r.status == 201:
            self.refused(d, "GET", "/v1/scenes/%s/frame" % r.json()["id"], None, 403,
                         "forbidden", "volume.path")
            d.request("DELETE", "/v1/scenes/" + r.json()["id"])
        else:
            assert_error(self, r, 403, "forbidden", "volume.path")
        # Detached NRRD data in the allowlist must lie beside its header, links resolved.
        for name, code, status, text in (("up.nhdr", "forbidden", 403, "header's own folder"),
                                         ("abs.nhdr", "forbidden", 403, "header's own folder"),
                                         ("viaLink.nhdr", "forbidden", 403, "leads outside"),
                                         ("list.nhdr", "unsupported", 422, "LIST")):
            self.refused(d, "POST", "/v1/render",
                         with_volume({"path": os.path.join(self.allow, name)}), status, code,
                         message_has=text)
        # Uploads never read detached data at all.
        for data_file in ("../secret.raw", w + "/secret.raw", "/etc/passwd", "LIST", "%d.raw"):
            self.refused(d, "POST", "/v1/volumes",
                         nrrd("8 8 8", extra="data file: %s\n" % data_file), 422, "unsupported",
                         "body", "detached", {"Content-Type": "application/octet-stream"})
        # Phase-table uploads take no name of any kind.
        self.refused(d, "POST", "/v1/phase-tables?name=..%2F..%2Fx", table_csv(0.3), 400,
                     "unknown_field", "name")
        self.refused(d, "POST", "/v1/phase-tables",
                     b'{"header": ["angle", "r"], "rows": [[0, 1], [180, 1]], "name": "../x"}',
                     400, "unknown_field", "name", "name")

        self.assertStoreUnchanged(d)
        self.assertEqual(self.outside(), before)
        self.assertServing(d)


# ---------------------------------------------------------------------------------------------
# Integer overflow in sizes


class DimsTest(SecurityCase):
    def test_volume_sizes_that_overflow(self):
        d = self.seeded()
        octet = {"Content-Type": "application/octet-stream"}
        # Raw uploads: the query names the size; each refused before any body is trusted.
        big = (413, 422)
        cases = [
            ("65536,65536,65536", "float32", 4096, big, "dims", "65536"),
            ("2147483648,2147483648,2", "uint8", 4096, big, "dims", "2147483648"),
            ("4294967296,4294967296,2", "float32", 4096, big, "dims", "4294967296"),
            ("18446744073709551616,1,1", "uint8", 16, big, "dims", "64-bit"),
            ("99999999999999999999999999,2,2", "uint8", 16, big, "dims", "dims"),
            ("4294967297,1,1", "uint8", 16, big, "dims", "4294967297"),
            ("0,16,16", "uint8", 0, (422,), "dims", "axis 0"),
            ("16,0,16", "uint8", 0, (422,), "dims", "axis 1"),
            ("-1,16,16", "uint8", 16, (422,), "dims", "-1"),
            ("-4294967296,-4294967296,1", "uint8", 16, (422,), "dims", "-4294967296"),
            ("a,b,c", "uint8", 16, (422,), "dims", "three integers"),
            ("16,16", "uint8", 16, (422,), "dims", "three integers"),
            ("16,16,16,16", "uint8", 16, (422,), "dims", "three integers"),
            ("16.5,16,16", "uint8", 16, (422,), "dims", "three integers"),
            ("0x10,16,16", "uint8", 16, (422,), "dims", "three integers"),
            ("1e3,1,1", "uint8", 16, (422,), "dims", "three integers"),
            ("16,16,16%00", "uint8", 16, (422,), "dims", "dims"),
            ("", "uint8", 16, (422,), "dims", "dims"),
        ]
        for dims, dtype, size, statuses, field, text in cases:
            self.refused_one_of(d, "POST", "/v1/volumes?dims=%s&dtype=%s" % (dims, dtype),
                                bytes(size), statuses, field, text, octet)
        for query, field, text in (
                ("dims=16,16,16&dtype=float128", "dtype", "float128"),
                ("dims=16,16,16", "dtype", "dtype"), ("dtype=uint8", "dims", "dims"),
                ("dims=16,16,16&dtype=uint8&spacing=nan,1,1", "spacing", "spacing"),
                ("dims=16,16,16&dtype=uint8&spacing=-1,1,1", "spacing", "spacing"),
                ("dims=16,16,16&dtype=uint8&spacing=1e400,1,1", "spacing", "spacing"),
                ("dims=16,16,16&dtype=uint8&spacing=0,1,1", "spacing", "spacing"),
                ("dims=16,16,16&dtype=uint8&endian=middle", "endian", "middle"),
                ("dims=16,16,16&dtype=uint8&volume=-1", "volume", "volume"),
                ("dims=16,16,16&dtype=uint8&volume=99999999999999999999", "volume", "volume"),
                ("dims=16,16,16&dtype=uint8&offset=9", "offset", "offset")):
            self.refused_one_of(d, "POST", "/v1/volumes?" + query, bytes(4096), (400, 422),
                                field, text, octet)
        # The body must hold exactly the samples the dims promise.
        for size in (4095, 4097, 0, 4096 * 4):
            self.refused(d, "POST", "/v1/volumes?dims=16,16,16&dtype=uint8", bytes(size), 422,
                         "size_mismatch", "body", "4096", octet)
        self.assertStoreUnchanged(d)

        # NRRD headers: the same sizes through "sizes:".
        for sizes, dtype, text in (("65536 65536 65536", "float", "65536"),
                                   ("4294967296 4294967296 2", "float", "4294967296"),
                                   ("2147483648 2147483648 2", "uint8", "2147483648"),
                                   ("18446744073709551616 1 1", "uint8", "sizes"),
                                   ("0 16 16", "uint8", "0"), ("-16 16 16", "uint8", "-16"),
                                   ("a b c", "uint8", "sizes"), ("16 16 16.5", "uint8", "sizes"),
                                   ("1 1 1 1 1 1 1 1 1 1 1 1 1 1 1 1 1 1", "uint8", "dimension"),
                                   ("16 16 16", "uint8", "4096")):
            data = bytes(64) if dtype == "uint8" else bytes(256)
            self.refused_one_of(d, "POST", "/v1/volumes", nrrd(sizes, dtype, data=data),
                                (400, 413, 422), None, text, octet)
        # A gzip NRRD whose sizes promise more than its data.
        r = d.request("POST", "/v1/volumes",
                      nrrd("2048 2048 2048", "float", "gzip", data=gzip.compress(bytes(1 << 20))),
                      octet)
        harness.count("bad inputs tried")
        self.assertIn(r.status, (413, 422), r)
        assert_error(self, r, r.status, r.error()["code"])
        self.assertStoreUnchanged(d)

        # NIfTI-1 (int16 dims) and NIfTI-2 (int64 dims).
        ok1 = nifti1([3, 4, 4, 4], data=bytes(64))
        ok2 = nifti2([3, 4, 4, 4], data=bytes(64))
        for case in (
                ("32767^3 float32", nifti1([3, 32767, 32767, 32767], 16, 32, bytes(64)),
                 "32767x32767x32767"),
                ("negative dim", nifti1([3, -4, 4, 4], data=bytes(64)), "dim[1]"),
                ("zero dim", nifti1([3, 4, 0, 4], data=bytes(64)), "dim[2]"),
                ("rank 9", nifti1([9, 4, 4, 4], data=bytes(64)), "dim[0]"),
                ("rank -1", nifti1([-1, 4, 4, 4], data=bytes(64)), "dim[0]"),
                ("short data", nifti1([3, 4, 4, 5], data=bytes(64)), "NIfTI"),
                # A 4-D file is read one volume at a time: the chosen one must be in the file.
                ("volume past the data", nifti1([4, 4, 4, 4, 32767], data=bytes(64)), "NIfTI",
                 "?volume=32766"),
                ("volume past 2^31", nifti1([4, 4, 4, 4, 32767], data=bytes(64)), "volume",
                 "?volume=2147483648"),
                ("vox_offset NaN", nifti1([3, 4, 4, 4], data=bytes(64), vox_offset=float("nan")),
                 "vox_offset"),
                ("vox_offset 1e30", nifti1([3, 4, 4, 4], data=bytes(64), vox_offset=1e30),
                 "vox_offset"),
                ("2^62 dims", nifti2([3, 2 ** 62, 2 ** 62, 4], data=bytes(64)), str(2 ** 62)),
                ("2^32 x 2^32 x 2", nifti2([3, 2 ** 32, 2 ** 32, 2], 16, 32, bytes(64)),
                 str(2 ** 32)),
                ("INT64_MIN", nifti2([3, -2 ** 63, 4, 4], data=bytes(64)), "dim[1]"),
                ("INT64_MAX volumes", nifti2([4, 4, 4, 4, 2 ** 63 - 1], data=bytes(64)), "NIfTI",
                 "?volume=2147483647"),
                ("vox_offset -1", nifti2([3, 4, 4, 4], data=bytes(64), vox_offset=-1),
                 "vox_offset"),
                ("vox_offset 2^62", nifti2([3, 4, 4, 4], data=bytes(64), vox_offset=2 ** 62),
                 "vox_offset"),
                ("bitpix mismatch", nifti1([3, 4, 4, 4], 16, 8, bytes(64)), "bitpix"),
                ("truncated header", ok1[:200], "not NRRD, NIfTI"),
                ("truncated header 2", ok2[:400], "540")):
            label, body, text = case[:3]
            query = case[3] if len(case) > 3 else ""
            self.refused_one_of(d, "POST", "/v1/volumes" + query, body, (400, 413, 415, 422),
                                None, text, octet, label)
        # The same geometry that fits is stored: the refusals above were about the sizes.
        r = d.request("POST", "/v1/volumes", ok2, octet)
        self.assertEqual(r.status, 201, r)
        self.assertEqual(r.json()["dims"], [4, 4, 4])
        d.request("DELETE", "/v1/volumes/" + r.json()["id"])
        self.assertStoreUnchanged(d)
        self.assertServing(d)


# ---------------------------------------------------------------------------------------------
# Oversized and malformed requests


class TransportTest(SecurityCase):
    def raw(self, d, data, status, code, field=None, message_has=(), **kw):
        """A raw request refused with this status and JSON error; returns the answer."""
        r = raw_request(d, data, **kw)
        harness.count("bad inputs tried")
        self.assertIsNotNone(r.status, "no answer to %r" % data[:200])
        assert_error(self, r, status, code, field=field, message_has=message_has)
        self.assertEqual(r.header("Content-Type"), "application/json", r.headers)
        self.assertTrue(d.alive(), "penumbrad exited: " + d.log_tail())
        return r

    def test_oversized_and_malformed_http(self):
        d = self.seeded(["--max-body-mib", "1"])
        r = d.request("POST", "/v1/scenes", harness.scene(volume=self.ids[0], size=32))
        self.assertEqual(r.status, 201, r)
        scene_id = r.json()["id"]
        octet = {"Content-Type": "application/octet-stream"}
        host = b"Host: 127.0.0.1\r\n"

        # The request line: at most 8192 bytes (httplib), answered in JSON.
        self.refused(d, "GET", "/v1/volumes/" + "a" * 9000, None, 414, "uri_too_long",
                     message_has="8192")
        self.refused(d, "GET", "/v1/volumes?dims=" + "9" * 9000, None, 414, "uri_too_long")
        self.refused(d, "GET", "/v1/volumes/" + "a" * 8000, None, 404, "not_found")
        # One header line past 8 KiB; too many header fields; too many bytes of them.
        self.raw(d, b"GET /v1/volumes HTTP/1.1\r\n" + host + b"X-Big: " + b"a" * 9000 +
                 b"\r\n\r\n", 400, "malformed_request", message_has="8 KiB")
        many = b"".join(b"X-H%d: 1\r\n" % i for i in range(150))
        self.raw(d, b"GET /v1/volumes HTTP/1.1\r\n" + host + many + b"\r\n", 431,
                 "headers_too_large", message_has="151 header fields")
        big = b"".join(b"X-H%d: %s\r\n" % (i, b"b" * 4000) for i in range(20))
        self.raw(d, b"GET /v1/volumes HTTP/1.1\r\n" + host + big + b"\r\n", 431,
                 "headers_too_large", message_has="64 KiB")
        fine = b"".join(b"X-H%d: 1\r\n" % i for i in range(60))
        r = raw_request(d, b"GET /v1/volumes HTTP/1.1\r\n" + host + fine + b"\r\n")
        self.assertEqual(r.status, 200, r)

        # Bodies past --max-body-mib 1 on every route that takes one.
        over = bytes((1 << 20) + 1)
        for method, path in (("POST", "/v1/volumes?dims=1048577,1,1&dtype=uint8"),
                             ("POST", "/v1/volumes"), ("POST", "/v1/render"),
                             ("POST", "/v1/phase-tables"), ("POST", "/v1/scenes"),
                             ("POST", "/v1/phase"), ("PATCH", "/v1/scenes/" + scene_id),
                             ("PUT", "/v1/scenes/%s/camera" % scene_id)):
            self.refused(d, method, path, over, 413, "body_too_large", "body", "1 MiB", octet)
        self.assertStoreUnchanged(d)
        # Exactly the limit is a body like any other.
        r = d.upload_raw(bytes(range(256)) * 4096, (128, 128, 64))
        self.assertEqual(r.status, 201, r)
        self.assertEqual(d.request("DELETE", "/v1/volumes/" + r.json()["id"]).status, 204)
        self.assertStoreUnchanged(d)

        # Content-Length: one plain number, and the body must be as long.
        upload = b"POST /v1/volumes?dims=16,16,16&dtype=uint8 HTTP/1.1\r\n" + host
        body = harness.random_volume(16, 5)
        # A body cut short by a client that closes its side: answered 400 or, as nginx does
        # (connections.h: a half-close counts as gone), not at all; nothing is stored.
        r = raw_request(d, upload + b"Content-Length: 4096\r\n\r\n" + body[:100],
                        half_close=True)
        harness.count("bad inputs tried")
        if r.status is not None:
            assert_error(self, r, 400, "malformed_request")
        self.assertStoreUnchanged(d)
        for value in (b"abc", b"-5", b"1e3", b"+4096", b"4096 4096", b"0x1000"):
            self.raw(d, upload + b"Content-Length: " + value + b"\r\nConnection: close\r\n\r\n" +
                     body, 400, "malformed_request", "Content-Length", "Content-Length")
        self.raw(d, upload + b"Content-Length: 4096\r\nContent-Length: 10\r\nConnection: close"
                 b"\r\n\r\n" + body, 400, "malformed_request", "Content-Length", "disagree")
        # Without a Content-Length a request has no body (httplib would read one until the
        # client closes, past --max-body-mib): what follows is the next request.
        r = raw_request(d, upload + b"\r\n" + bytes(2 << 20), half_close=True)
        harness.count("bad inputs tried")
        assert_error(self, r, 422, "size_mismatch", "body", "0 bytes")
        r = raw_request(d, upload + b"Content-Length: \r\nConnection: close\r\n\r\n" + body)
        harness.count("bad inputs tried")
        assert_error(self, r, 422, "size_mismatch", "body", "0 bytes")
        r = raw_request(d, b"POST /v1/render HTTP/1.1\r\n" + host + b"\r\n", timeout=5)
        harness.count("bad inputs tried")
        assert_error(self, r, 400, "malformed_json")
        self.assertStoreUnchanged(d)
        # Chunked bodies are not limited by httplib: refused unread, whatever their size.
        chunked = b"%x\r\n%s\r\n0\r\n\r\n" % (len(body), body)
        for te in (b"chunked", b"gzip, chunked", b"identity", b"CHUNKED"):
            self.raw(d, upload + b"Transfer-Encoding: " + te + b"\r\n\r\n" + chunked, 411,
                     "length_required", "Content-Length", "Content-Length")
        self.raw(d, upload + b"Transfer-Encoding: chunked\r\nContent-Length: 4096\r\n\r\n" +
                 chunked, 411, "length_required")
        huge_chunk = b"200000\r\n" + bytes(0x200000) + b"\r\n0\r\n\r\n"
        self.raw(d, upload + b"Transfer-Encoding: chunked\r\n\r\n" + huge_chunk, 411,
                 "length_required")
        # Nor are bodies with a Content-Encoding (httplib inflates them without a bound: 32 KiB
        # of gzip are 32 MiB of volume).
        bomb = gzip.compress(bytes(32 << 20))
        for encoding, data in ((b"gzip", bomb), (b"deflate", bomb), (b"br", body),
                               (b"x-unknown", body)):
            self.raw(d, upload.replace(b"16,16,16", b"512,512,128") + b"Content-Encoding: " +
                     encoding + b"\r\nContent-Length: %d\r\n\r\n" % len(data) + data, 415,
                     "unsupported_media_type", "Content-Encoding", "Content-Encoding")
        r = raw_request(d, upload + b"Content-Encoding: identity\r\nContent-Length: 4096\r\n"
                        b"Connection: close\r\n\r\n" + body)
        self.assertEqual(r.status, 201, r)
        self.assertEqual(d.request("DELETE", "/v1/volumes/" + r.json()["id"]).status, 204)
        self.assertStoreUnchanged(d)

        # A refusal before the body was read closes the connection: what is left of the body
        # is never read as another request (a proxy keeping connections open would otherwise
        # hand that request's answer to its next client).
        smuggled = b"GET /v1/volumes HTTP/1.1\r\n" + host + b"\r\n"
        for head in (b"POST /v1/nothing HTTP/1.1\r\n", b"PUT /v1/render HTTP/1.1\r\n",
                     b"POST /v1/volumes HTTP/1.1\r\nTransfer-Encoding: chunked\r\n"):
            r = raw_request(d, head + host + b"Content-Length: %d\r\n\r\n" % len(smuggled) +
                            smuggled)
            harness.count("bad inputs tried")
            self.assertIn(r.status, (404, 405, 411), r)
            self.assertEqual(r.header("Connection"), "close", r.headers)
            self.assertIsNone(r.header("Keep-Alive"), r.headers)
        # Answers after a body was read keep the connection.
        r = raw_request(d, b"POST /v1/render HTTP/1.1\r\n" + host + b"Content-Length: 2\r\n\r\n{}")
        self.assertEqual(r.status, 400, r)
        self.assertNotEqual(r.header("Connection"), "close", r.headers)

        self.assertStoreUnchanged(d)
        self.assertServing(d)

    def test_json_bombs_and_sizes(self):
        d = self.seeded(["--max-body-mib", "1"])
        r = d.request("POST", "/v1/scenes", harness.scene(volume=self.ids[0], size=32))
        self.assertEqual(r.status, 201, r)
        scene_id = r.json()["id"]
        # Nesting bombs (a merge patch or a copy of 100000 levels overflowed a request
        # thread's stack), huge arrays and strings, sizes beyond the limits.
        deep = "[" * 100000
        deep_object = '{"a":' * 100000 + "1" + "}" * 100000
        for method, path, text in (("POST", "/v1/render", deep),
                                   ("POST", "/v1/render", deep + "]" * 100000),
                                   ("POST", "/v1/render", '{"camera":' + deep_object + "}"),
                                   ("POST", "/v1/scenes", deep_object),
                                   ("POST", "/v1/phase", '{"phase":' + deep_object + "}"),
                                   ("PATCH", "/v1/scenes/" + scene_id,
                                    '{"camera":' + deep_object + "}"),
                                   ("PUT", "/v1/scenes/%s/camera" % scene_id, deep_object),
                                   ("PUT", "/v1/scenes/%s/light" % scene_id, deep)):
            self.refused(d, method, path, text, 400, "malformed_json", message_has="64 deep",
                         headers={"Content-Type": "application/json"})
        self.refused(d, "POST", "/v1/phase-tables", '{"rows": ' + deep + "]" * 100000 + "}",
                     400, "invalid_table")
        good = harness.scene(volume=self.ids[0], size=32, slices=32)

        def variant(part, key, value):
            s = {k: (dict(v) if isinstance(v, dict) else v) for k, v in good.items()}
            s.setdefault(part, {})[key] = value
            return s

        points = [{"value": i / 10000.0, "color": [1, 1, 1], "opacity": 0.1}
                  for i in range(10000)]
        for part, key, value, status, code in (
                ("transfer_function", "points", points[:257], 422, "out_of_range"),
                ("transfer_function", "points", points, 422, "out_of_range"),
                ("volume", "builtin", "x" * 500000, 422, "invalid_value"),
                ("image", "width", 4097, 422, "out_of_range"),
                ("image", "height", 10 ** 9, 422, "out_of_range"),
                ("image", "width", 2 ** 31, 422, "out_of_range"),
                ("image", "width", 2 ** 64, 422, "out_of_range"),
                ("image", "width", -1, 422, "out_of_range"),
                ("image", "width", 0, 422, "out_of_range"),
                ("image", "width", 1.5, 400, "invalid_type"),
                ("image", "width", "64", 400, "invalid_type"),
                ("quality", "slices", 10 ** 9, 422, "out_of_range"),
                ("quality", "light_resolution", 10 ** 6, 422, "out_of_range"),
                ("quality", "max_error", 0, 422, "out_of_range"),
                ("camera", "position", [1e308, 0, 0], 422, "out_of_range"),
                ("camera", "position", [0] * 100000, 422, "invalid_value")):
            with self.subTest(part=part, key=key):
                doc = variant(part, key, value)
                if part == "volume":
                    doc["volume"] = {"builtin": value}
                field = "%s.%s" % (part, key)
                r = self.refused(d, "POST", "/v1/render", doc, status, code, None, field)
                self.assertTrue(r.error()["field"].startswith(field), r)
        for value in ("abc", "0", "-1", "99999999999999999999", "1e3", "3600001"):
            self.refused(d, "POST", "/v1/render", good, 422, "invalid_value",
                         "X-Penumbra-Deadline-Ms", "X-Penumbra-Deadline-Ms",
                         {"X-Penumbra-Deadline-Ms": value})
        for samples in ("1", "10001", "1e9", "-1", "99999999999999999999", "x"):
            self.refused(d, "GET", "/v1/scenes/%s/phase?samples=%s" % (scene_id, samples), None,
                         422, "out_of_range", "samples", "samples")
        for samples in (1, 2 ** 63, -2 ** 63, 2 ** 64, 1e9, "181"):
            self.refused(d, "POST", "/v1/phase", {"phase": {"model": "hg"}, "samples": samples},
                         422, "out_of_range", "samples", "samples")

        self.assertStoreUnchanged(d)
        self.assertEqual(d.request("GET", "/v1/scenes/" + scene_id).status, 200)
        self.assertServing(d)

    def test_json_bodies_are_bounded(self):
        # With a larger body limit, JSON bodies still stop at 8 MiB (a DOM of a 1 GiB array
        # would take many times that in memory).
        d = self.seeded(["--max-body-mib", "16"])
        padded = b'{"volume": {"builtin": "box"}' + b" " * (9 << 20) + b"}"
        for path in ("/v1/render", "/v1/scenes", "/v1/phase"):
            self.refused(d, "POST", path, padded, 413, "body_too_large", "body", "8 MiB",
                         {"Content-Type": "application/json"})
        self.refused(d, "POST", "/v1/phase-tables", b"0, 1\n" * (2 << 20), 413, "too_large")
        self.assertStoreUnchanged(d)
        self.assertServing(d)


if __name__ == "__main__":
    unittest.main()
