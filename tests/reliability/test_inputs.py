"""Bad input against a real penumbrad: integer overflow in volume sizes and crafted volume
files (NRRD, NIfTI-1 and -2 headers), oversized and malformed HTTP (bodies, JSON bombs, broken
framing, slow and half-closed connections). Every refusal is checked as in test_security.py:
its status, its error code, a message that says what was wrong, the stored data unchanged, and
that the daemon still serves.
"""

import gzip
import unittest

import harness
from harness import assert_error
from security_common import nrrd, nifti1, nifti2, raw_request, SecurityCase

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
