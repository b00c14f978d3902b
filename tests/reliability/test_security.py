"""Security against a real penumbrad: the token on every route that needs it, CORS, path
traversal in every name and id (integer overflow in volume sizes, oversized and malformed
requests: test_inputs.py). Every refusal is checked for its status, its error code, a
message that says what was wrong, that the stored data (harness.store_state) is unchanged,
that no file outside the data directory was touched, and that the daemon still serves.

One daemon per configuration; each test seeds its store with two volumes and a phase table so
that "unchanged" means something.
"""

import base64
import os
import re
import unittest

import harness
from harness import assert_error
from security_common import TOKEN, SERVER_CPP, table_csv, nrrd, raw_request, tree, SecurityCase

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


if __name__ == "__main__":
    unittest.main()
