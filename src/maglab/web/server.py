"""The designer's HTTP server: the standard library's ThreadingHTTPServer on 127.0.0.1, one per-session token,
the page and its assets from package data, and the JSON API of :mod:`maglab.web.api`.

Every request must carry the token (``?token=`` in the URL, or the ``X-Maglab-Token`` header for the API) and a
``Host`` of the loopback address (a page on another site cannot reach the API by DNS rebinding).
"""

import base64
import hmac
import json
import secrets
import sys
import threading
import time
import traceback
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from importlib import resources
from urllib.parse import parse_qs, urlsplit

import numpy as np
from threadpoolctl import threadpool_limits

from maglab.jsonable import to_jsonable
from maglab.web.api import FieldError

HOST = "127.0.0.1"
MAX_BODY_BYTES = 1 << 20
STATIC_TYPES = {"index.html": "text/html; charset=utf-8", "designer.js": "text/javascript; charset=utf-8",
                "plots.js": "text/javascript; charset=utf-8", "designer.css": "text/css; charset=utf-8"}


def _plain(value, packed=False):
    """JSON-ready data: float arrays through one ``tolist()`` (fast), or, ``packed``, as ``{"f64": BASE64}`` of
    their little-endian float64 bytes (non-finite values stay NaN/inf there); the rest through ``to_jsonable``."""
    if isinstance(value, dict):
        return {str(k): _plain(v, packed) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_plain(v, packed) for v in value]
    if isinstance(value, np.ndarray) and value.dtype.kind in "fi" and value.ndim == 1 and packed:
        return {"f64": base64.b64encode(value.astype("<f8").tobytes()).decode("ascii")}
    if isinstance(value, np.ndarray) and value.dtype.kind in "fi":
        values = value.astype(float)
        finite = np.isfinite(values)
        return values.tolist() if finite.all() else [v if ok else None for v, ok in zip(values.tolist(), finite)]
    return to_jsonable(value)


def json_bytes(value, packed=False):
    """Compact JSON bytes of ``value`` (complex as {re, im}, non-finite numbers as null; ``packed``: float arrays
    as base64, see :func:`_plain`)."""
    return json.dumps(_plain(value, packed), allow_nan=False, separators=(",", ":")).encode()


def _asset(name):
    return resources.files("maglab.web").joinpath("static", name).read_bytes()


class DesignerHandler(BaseHTTPRequestHandler):
    """Routes: ``GET /`` (page), ``GET /static/NAME``, ``GET /api/session``, ``GET /api/designs``,
    ``POST /api/evaluate | /api/twin | /api/export | /api/designs | /api/tune | /api/tune/status``."""

    server_version = "maglab-designer"
    # Headers and body go out in two writes: with Nagle's algorithm the body waits for the client's delayed ACK
    # (~40 ms on Linux loopback) on every answer.
    disable_nagle_algorithm = True

    def log_message(self, format, *args):   # noqa: A002 (BaseHTTPRequestHandler's signature); no access log
        pass

    # --- checks ---
    def _authorised(self):
        host = self.headers.get("Host", "")
        if host not in (f"{HOST}:{self.server.server_port}", f"localhost:{self.server.server_port}"):
            return False
        query = parse_qs(urlsplit(self.path).query)
        token = self.headers.get("X-Maglab-Token") or (query.get("token") or [""])[0]
        return hmac.compare_digest(token.encode(), self.server.token.encode())

    def _send(self, status, body, content_type="application/json", elapsed_ms=None, cpu_ms=None):
        self.send_response(status)
        if elapsed_ms is not None:
            self.send_header("Server-Timing", f"app;dur={elapsed_ms:.1f}, cpu;dur={cpu_ms:.1f}")
        self.send_header("Content-Type", content_type)
        self.send_header("Content-Length", str(len(body)))
        self.send_header("Cache-Control", "no-store")
        self.send_header("X-Content-Type-Options", "nosniff")
        self.end_headers()
        self.wfile.write(body)

    def _error(self, status, message, field=None):
        self._send(status, json_bytes({"error": message, "field": field}))

    # --- verbs ---
    def do_GET(self):   # noqa: N802 (http.server's naming)
        if not self._authorised():
            return self._error(403, "Forbidden: this designer answers only its own page (token and host).")
        path = urlsplit(self.path).path
        if path in ("/", "/index.html"):
            page = _asset("index.html").replace(b"__TOKEN__", self.server.token.encode())
            return self._send(200, page, STATIC_TYPES["index.html"])
        if path.startswith("/static/") and path[len("/static/"):] in STATIC_TYPES:
            name = path[len("/static/"):]
            return self._send(200, _asset(name), STATIC_TYPES[name])
        if path == "/api/session":
            return self._answer(self.server.session.describe)
        if path == "/api/designs":
            return self._answer(self.server.session.stored)
        return self._error(404, f"No such page: {path}.")

    def do_POST(self):   # noqa: N802
        if not self._authorised():
            return self._error(403, "Forbidden: this designer answers only its own page (token and host).")
        routes = {"/api/evaluate": self.server.session.evaluate, "/api/twin": self.server.session.twin,
                  "/api/export": self.server.session.export, "/api/designs": self.server.session.store,
                  "/api/tune": self.server.session.tune, "/api/tune/status": self.server.session.tune_status}
        path = urlsplit(self.path).path
        if path not in routes:
            return self._error(404, f"No such API: {path}.")
        length = int(self.headers.get("Content-Length") or 0)
        if not 0 < length <= MAX_BODY_BYTES:
            return self._error(400, f"The request body must be JSON of 1 to {MAX_BODY_BYTES} bytes. Got {length}.",
                               "request")
        try:
            request = json.loads(self.rfile.read(length))
        except (ValueError, UnicodeDecodeError) as error:
            return self._error(400, f"The request body is not valid JSON: {error}.", "request")
        packed = isinstance(request, dict) and request.get("arrays") == "base64"
        return self._answer(lambda: routes[path](request), packed)

    def _answer(self, call, packed=False):
        started, cpu_started = time.perf_counter(), time.thread_time()
        try:
            result = call()
        except FieldError as error:
            return self._error(400, str(error), error.field)
        except Exception as error:   # a bug: the traceback goes to stderr, the page gets one line and keeps working
            traceback.print_exc(file=sys.stderr)
            return self._error(500, f"Internal error of the designer ({type(error).__name__}): {error}")
        body = json_bytes(result, packed)
        return self._send(200, body, elapsed_ms=1e3 * (time.perf_counter() - started),
                          cpu_ms=1e3 * (time.thread_time() - cpu_started))


class DesignerServer(ThreadingHTTPServer):
    """A ThreadingHTTPServer on 127.0.0.1:``port`` (0 = a free port) serving one :class:`DesignerSession`."""

    daemon_threads = True

    def __init__(self, session, port=0, token=None):
        super().__init__((HOST, port), DesignerHandler)
        self.session = session
        self.token = token or secrets.token_urlsafe(24)
        # The analyses are made of small (< 30 x 30) matrices: BLAS threads only contend, badly on a loaded
        # machine (a Method B update took 4x longer with OpenBLAS's default threads on 2 cores). Restored on close.
        self._blas = threadpool_limits(limits=1, user_api="blas")

    def server_close(self):
        super().server_close()
        self._blas.restore_original_limits()

    @property
    def url(self):
        """The page's URL, with the token."""
        return f"http://{HOST}:{self.server_port}/?token={self.token}"

    def start_background(self):
        """Serve on a daemon thread (tests, benchmarks); returns the thread. ``shutdown()`` stops it."""
        thread = threading.Thread(target=self.serve_forever, name="maglab-designer", daemon=True)
        thread.start()
        return thread
