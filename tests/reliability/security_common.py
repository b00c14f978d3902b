"""Shared by the security and bad-input suites (test_security.py, test_inputs.py): the crafted
files and raw HTTP exchanges they send, a snapshot of a folder tree, and SecurityCase: a daemon
with a seeded store and assertions that a refusal stored nothing and says what was wrong.
"""

import os
import socket
import struct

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
