"""The local web server of ``terrell view``: the viewer's static page, the panorama and the colour tables.

HTTP only: what the panorama and table routes send is made by :mod:`terrell.viewer.payloads`.

Standard library only (:class:`http.server.ThreadingHTTPServer`). The server listens on 127.0.0.1 and
nowhere else, and answers only requests whose ``Host`` header names the loopback address and port it
serves (``127.0.0.1:PORT`` or ``localhost:PORT``): a page on another site cannot reach it through DNS
rebinding. It serves nothing but its own static files (an exact manifest made at start-up: no
directory listing, no path to anything else) and the panoramas it was given or sent.

Routes
------
``GET /``
    ``static/index.html`` (any query string is left to the page).
``GET /static/<relpath>``
    A file of the static directory, matched exactly against the manifest (no query string).
``GET /static/options.js``
    Made by the server: terrell's options, codes, defaults and constants for the page's JavaScript
    (:func:`terrell.viewer.payloads.options_script`).
``GET /api/panorama?max_width=N[&id=K]``
    JSON describing the mip pyramid (:class:`terrell.sampling.mipmap.MipPyramid`) of the current
    panorama (or panorama ``K``) from the first level at most ``N`` pixels wide down to the 2×1
    level: ``{"name", "id", "width", "height", "format", "levels": [{"width", "height", "offset",
    "length"}, ...], "url"}``. ``format`` is ``"srgb8"`` (8-bit sRGB codes, for an SRGB8 texture) for
    8-bit sources and ``"rgb16f-le"`` (float16 little-endian linear RGB) for every other.
``GET /api/panorama.bin?id=K&max_width=N``
    Those bytes (``application/octet-stream``).
``GET /api/tables?spectrum=S&beta=B`` and ``GET /api/tables.bin?spectrum=S&beta=B``
    The colour tables of the CPU renderer's Doppler stage
    (:meth:`terrell.colour.models.ColourShift.tables`) as JSON and as little-endian bytes.
``POST /api/upload``
    A new panorama: the raw file as the body, its name in ``X-Filename``; answers as
    ``/api/panorama``.

Every response carries ``Cache-Control: no-store``, ``X-Content-Type-Options: nosniff``, a
same-origin ``Content-Security-Policy`` (nothing loads from elsewhere) and
``Cross-Origin-Resource-Policy: same-origin``. Errors are a short ``text/plain`` line.
"""

from __future__ import annotations

import collections
import errno
import http.server
import json
import math
import os
import socketserver
import sys
import tempfile
import threading
import urllib.parse
import webbrowser
from http import HTTPStatus
from pathlib import Path
from typing import Any

import numpy as np

from terrell.colour.models import ColourShift, doppler_range
from terrell.errors import TerrellError
from terrell.io.images import SUPPORTED_INPUT_EXTENSIONS
from terrell.options import spectrum as spectrum_option
from terrell.sampling.panorama import Panorama
from terrell.sources import bundled_panorama_path, panorama_from_file
from terrell.viewer.payloads import options_script, pyramid_bytes, pyramid_description, start_level, table_key, table_payload

__all__ = ["ViewerServer", "view", "HOST", "MAX_UPLOAD_BYTES", "STATIC_DIR"]

#: The only address the server listens on.
HOST = "127.0.0.1"

#: The largest upload accepted (bytes); a larger ``Content-Length`` is answered 413 unread.
MAX_UPLOAD_BYTES = 1 << 30

#: The viewer's static files, shipped inside the package.
STATIC_DIR = Path(__file__).parent / "static"

#: Content types of the static files, by extension; files of other types are not served.
CONTENT_TYPES = {
    ".html": "text/html; charset=utf-8",
    ".js": "text/javascript; charset=utf-8",
    ".mjs": "text/javascript; charset=utf-8",
    ".glsl": "text/plain; charset=utf-8",
    ".txt": "text/plain; charset=utf-8",
    ".md": "text/plain; charset=utf-8",
    ".css": "text/css; charset=utf-8",
    ".json": "application/json; charset=utf-8",
    ".svg": "image/svg+xml; charset=utf-8",
    ".png": "image/png",
    ".jpg": "image/jpeg",
    ".jpeg": "image/jpeg",
    ".webp": "image/webp",
    ".ico": "image/x-icon",
}

_SECURITY_HEADERS = (
    ("Cache-Control", "no-store"),
    ("X-Content-Type-Options", "nosniff"),
    ("Content-Security-Policy", "default-src 'self'; img-src 'self' blob: data:; style-src 'self' 'unsafe-inline'"),
    ("Cross-Origin-Resource-Policy", "same-origin"),
    ("Referrer-Policy", "no-referrer"),
)

_ALLOWED_METHODS = "GET, HEAD, POST"
_GET_ROUTES = ("/", "/api/panorama", "/api/panorama.bin", "/api/tables", "/api/tables.bin")
_POST_ROUTES = ("/api/upload",)

#: Panoramas held at once (the current one and the one before, so a page that asked for the old one
#: just before an upload still gets its bytes); older ones are dropped with their cached bytes.
_HELD_PANORAMAS = 2
#: Colour tables kept (the sigmoid model's is ~8 MiB at β = 0.9).
_CACHED_TABLES = 8
#: Bytes read or written per step of an upload or a response.
_CHUNK = 1 << 20

_MISSING_INDEX = """<!doctype html>
<html lang="en"><head><meta charset="utf-8"><title>terrell viewer</title></head>
<body><h1>terrell viewer</h1><p>The viewer's assets are missing: no <code>index.html</code> in the
package's <code>viewer/static</code> directory. Reinstall terrell.</p></body></html>
"""


class ViewerServer(http.server.ThreadingHTTPServer):
    """The viewer's web server, listening on 127.0.0.1 only.

    Parameters
    ----------
    panorama : Panorama or path-like
        The panorama to show, or a file (anything :func:`terrell.sources.panorama_from_file` reads).
    port : int
        TCP port, 0..65535; 0 picks a free one (see :attr:`url`).
    static_dir : path-like, optional
        The page's files (default :data:`STATIC_DIR`). Its regular files of known types are listed
        once, here; a missing directory or ``index.html`` gives a page saying the assets are missing.
    name : str, optional
        The panorama's name on the page (default: the file name, or ``"panorama"``).
    verbose : bool
        Log each request on stderr (default: quiet).

    Raises
    ------
    InputError
        If the panorama file cannot be read.
    OSError
        If the port cannot be bound (in use, or not allowed), with a one-line message.

    Notes
    -----
    Use :meth:`serve_forever` (in any thread) and :meth:`shutdown` (from another thread, or after
    ``serve_forever`` returned), or the server as a context manager, which shuts it down on exit.
    """

    daemon_threads = True
    block_on_close = False

    def __init__(
        self,
        panorama: Panorama | str | os.PathLike[str],
        *,
        port: int = 0,
        static_dir: str | os.PathLike[str] | None = None,
        name: str | None = None,
        verbose: bool = False,
    ) -> None:
        if isinstance(port, bool) or not isinstance(port, int) or not 0 <= port <= 65535:
            raise ValueError(f"port must be an integer in 0..65535, got {port!r}")
        if not isinstance(panorama, Panorama):
            path = Path(panorama)
            panorama = panorama_from_file(path)
            name = path.name if name is None else name
        self.verbose = bool(verbose)
        self.static_dir = Path(STATIC_DIR if static_dir is None else static_dir)
        self.manifest = _manifest(self.static_dir)
        #: The manifest by URL path (percent-encoded where needed), as ``/static/<relpath>`` must be.
        self.static_files = {urllib.parse.quote(rel): file for rel, file in self.manifest.items()}
        #: Files the server makes itself, by URL path under ``/static/`` (they take precedence).
        self.generated = {"options.js": options_script()}
        self._lock = threading.Lock()
        self._build_lock = threading.Lock()
        self._panoramas: collections.OrderedDict[int, tuple[str, Panorama]] = collections.OrderedDict()
        self._pyramid_bytes: dict[tuple[int, int], np.ndarray] = {}
        self._tables: collections.OrderedDict[tuple, tuple[dict, bytes]] = collections.OrderedDict()
        self._next_id = 1
        self._serving = False
        self._closed = False
        self.add_panorama(panorama, "panorama" if name is None else name)
        try:
            super().__init__((HOST, port), _Handler)
        except OSError as exc:
            reason = "address already in use" if exc.errno == errno.EADDRINUSE else (exc.strerror or str(exc))
            error = OSError(f"cannot listen on {HOST}:{port}: {reason}")
            error.errno = exc.errno
            raise error from None
        self.port = int(self.server_address[1])
        self.allowed_hosts = frozenset({f"{HOST}:{self.port}", f"localhost:{self.port}"})
        self.allowed_origins = frozenset(f"http://{h}" for h in self.allowed_hosts)

    # --- lifecycle ---------------------------------------------------------------------------------

    def server_bind(self) -> None:
        """Bind without :class:`http.server.HTTPServer`'s reverse DNS look-up of the address."""
        socketserver.TCPServer.server_bind(self)
        self.server_name = HOST
        self.server_port = int(self.server_address[1])

    @property
    def url(self) -> str:
        """The page's address, ``http://127.0.0.1:PORT/``."""
        return f"http://{HOST}:{self.port}/"

    def serve_forever(self, poll_interval: float = 0.5) -> None:
        """Answer requests until :meth:`shutdown` (from another thread) or an exception (Ctrl-C)."""
        self._serving = True
        try:
            super().serve_forever(poll_interval)
        finally:
            self._serving = False

    def shutdown(self) -> None:
        """Stop :meth:`serve_forever` if it runs (waiting for it) and close the socket; idempotent.

        Call it from another thread than the one in ``serve_forever``, or after that returned.
        """
        if self._serving:
            super().shutdown()
        if not self._closed:
            self._closed = True
            self.server_close()

    def __exit__(self, *exc_info: Any) -> None:
        self.shutdown()

    # --- panoramas ---------------------------------------------------------------------------------

    def add_panorama(self, panorama: Panorama, name: str) -> int:
        """Hold ``panorama`` as the current one under a new id (returned); drops the oldest beyond two."""
        with self._lock:
            ident = self._next_id
            self._next_id += 1
            self._panoramas[ident] = (str(name), panorama)
            while len(self._panoramas) > _HELD_PANORAMAS:
                old, _ = self._panoramas.popitem(last=False)
                for key in [k for k in self._pyramid_bytes if k[0] == old]:
                    del self._pyramid_bytes[key]
            return ident

    @property
    def current_id(self) -> int:
        """Id of the current (most recently added) panorama."""
        with self._lock:
            return next(reversed(self._panoramas))

    def panorama(self, ident: int | None = None) -> tuple[int, str, Panorama] | None:
        """``(id, name, panorama)`` of panorama ``ident`` (default: the current one), or None if unknown."""
        with self._lock:
            if ident is None:
                ident = next(reversed(self._panoramas))
            entry = self._panoramas.get(ident)
        return None if entry is None else (ident, entry[0], entry[1])

    def pyramid_description(self, ident: int, max_width: int | None = None) -> dict | None:
        """The JSON of ``/api/panorama`` for panorama ``ident`` (None if unknown).

        The levels start at the first one at most ``max_width`` pixels wide (the 2×1 level if none
        is; default: level 0) and run down to the 2×1 level.
        """
        found = self.panorama(ident)
        if found is None:
            return None
        ident, name, panorama = found
        return pyramid_description(panorama.pyramid, name, ident, max_width)

    def pyramid_bytes(self, ident: int, max_width: int | None = None) -> np.ndarray | None:
        """The bytes of ``/api/panorama.bin``: levels ``start…`` in the description's format, one array.

        Float16 values above 65504 (the largest float16) are clipped to it. Made once per (id, start level)
        and kept while the panorama is held. None if ``ident`` is unknown.
        """
        found = self.panorama(ident)
        if found is None:
            return None
        _, _, panorama = found
        pyramid = panorama.pyramid
        start = start_level(pyramid, max_width)
        key = (ident, start)
        with self._lock:
            cached = self._pyramid_bytes.get(key)
            if cached is not None:
                return cached
            out = pyramid_bytes(pyramid, start)
            out.flags.writeable = False
            if ident in self._panoramas:
                self._pyramid_bytes[key] = out
            return out

    # --- colour tables -----------------------------------------------------------------------------

    def tables(self, spectrum: str, beta: float) -> tuple[dict, bytes]:
        """The JSON and bytes of ``/api/tables`` for ``spectrum`` and speed ``beta`` (0 ≤ β < 1).

        The arrays are exactly the CPU renderer's, ``ColourShift(spectrum, doppler_min=lo,
        doppler_max=hi).tables()`` with ``lo, hi = doppler_range(beta)`` (default band), converted
        to little-endian float32 (the float64 tables are rounded to float32) except ``bin_start``
        (int32). Cached per spectrum and table range, so speeds whose tables coincide share one entry.
        """
        spectrum_option.check(spectrum)
        if not (math.isfinite(beta) and 0.0 <= beta < 1.0):
            raise ValueError(f"beta must satisfy 0 <= beta < 1, got {beta!r}")
        lo, hi = doppler_range(beta)
        # One build at a time: a second request for the same tables waits and finds them in
        # ColourShift's own caches (the sigmoid table of a β = 0.9 view takes seconds).
        with self._build_lock:
            shift = ColourShift(spectrum, doppler_min=lo, doppler_max=hi)
        key = table_key(spectrum, shift)
        with self._lock:
            cached = self._tables.get(key)
            if cached is not None:
                self._tables.move_to_end(key)
                return cached
        result = table_payload(spectrum, shift)
        with self._lock:
            self._tables[key] = result
            while len(self._tables) > _CACHED_TABLES:
                self._tables.popitem(last=False)
        return result


def view(
    panorama: Panorama | str | os.PathLike[str] | None = None,
    *,
    port: int = 0,
    open_browser: bool = True,
    query: str = "",
) -> int:
    """Serve the viewer until Ctrl-C: what ``terrell view`` runs.

    Parameters
    ----------
    panorama : Panorama or path-like, optional
        What to show (default: :func:`terrell.bundled_panorama_path`).
    port : int
        TCP port on 127.0.0.1; 0 picks a free one.
    open_browser : bool
        Open the page in the default browser (:func:`webbrowser.open`, in the background).
    query : str
        A query string for the page's address (without ``?``), e.g. ``"beta=0.9"``.

    Returns
    -------
    int
        0 once stopped (by KeyboardInterrupt).

    Raises
    ------
    InputError
        If the panorama cannot be read.
    OSError
        If the port cannot be bound (one-line message).

    Notes
    -----
    A program that embeds the viewer and stops it itself uses :class:`ViewerServer` directly: it is a
    context manager, and :meth:`ViewerServer.shutdown` from another thread ends ``serve_forever``.
    """
    if panorama is None:
        panorama = bundled_panorama_path()
    server = ViewerServer(panorama, port=port)
    try:
        url = server.url + (f"?{query.lstrip('?')}" if query else "")
        print(f"terrell viewer: {url}", flush=True)
        print("press Ctrl-C to stop", flush=True)
        if open_browser:
            # In the background: a console browser (no display) would otherwise block serving.
            threading.Thread(target=_open_browser, args=(url,), daemon=True).start()
        try:
            server.serve_forever()
        except KeyboardInterrupt:
            pass
    finally:
        server.shutdown()
    print("stopped", flush=True)
    return 0


def _open_browser(url: str) -> None:
    try:
        webbrowser.open(url)
    except Exception:  # noqa: BLE001 - no browser is not an error: the URL is printed
        pass


class _Handler(http.server.BaseHTTPRequestHandler):
    """Routes requests of a :class:`ViewerServer`; every method goes through :meth:`_dispatch`."""

    server: ViewerServer
    server_version = "terrell"
    sys_version = ""
    protocol_version = "HTTP/1.0"
    timeout = 60

    def version_string(self) -> str:
        return self.server_version

    def do_GET(self) -> None:  # noqa: N802 - http.server's naming
        self._dispatch()

    do_HEAD = do_POST = do_GET

    def __getattr__(self, name: str):
        # Any other method (PUT, DELETE, OPTIONS, made-up ones) gets the same checks, then 405.
        if name.startswith("do_"):
            return self._dispatch
        raise AttributeError(name)

    # --- logging and errors ------------------------------------------------------------------------

    def log_message(self, format: str, *args: Any) -> None:  # noqa: A002 - the base class's name
        if getattr(self.server, "verbose", False):
            sys.stderr.write(f"terrell viewer: {self.address_string()} {format % args}\n")

    def send_error(self, code: int, message: str | None = None, explain: str | None = None) -> None:
        """The base class's errors (bad request lines, long headers) as one text line: the status's
        phrase only, never an echo of the request."""
        self.close_connection = True
        try:
            phrase = HTTPStatus(code).phrase.lower()
        except ValueError:
            phrase = "error"
        self._text(code, phrase)

    # --- responses ---------------------------------------------------------------------------------

    def _send(self, status: int, body: bytes | np.ndarray, content_type: str, headers: tuple = ()) -> None:
        buffer = memoryview(body).cast("B") if isinstance(body, np.ndarray) else memoryview(body)
        self.send_response(status)
        self.send_header("Content-Type", content_type)
        self.send_header("Content-Length", str(buffer.nbytes))
        for key, value in (*_SECURITY_HEADERS, *headers):
            self.send_header(key, value)
        self.end_headers()
        if self.command != "HEAD":
            for begin in range(0, buffer.nbytes, _CHUNK):
                self.wfile.write(buffer[begin : begin + _CHUNK])

    def _text(self, status: int, message: str, headers: tuple = ()) -> None:
        line = " ".join(str(message).split())
        self._send(status, (line + "\n").encode("utf-8"), "text/plain; charset=utf-8", headers)

    def _json(self, obj: dict) -> None:
        self._send(200, json.dumps(obj, separators=(",", ":")).encode("utf-8"), "application/json; charset=utf-8")

    def _not_found(self) -> None:
        self._text(404, "not found")

    # --- routing -----------------------------------------------------------------------------------

    def _dispatch(self) -> None:
        try:
            if not self._host_ok():
                self.close_connection = True
                self._text(403, "forbidden: the Host header must be the viewer's own address")
                return
            if self.command not in ("GET", "HEAD", "POST"):
                self.close_connection = True
                self._text(405, "method not allowed", (("Allow", _ALLOWED_METHODS),))
                return
            self._route()
        except (BrokenPipeError, ConnectionResetError):
            self.close_connection = True
        except Exception as exc:  # noqa: BLE001 - one line to the client, never a traceback on stderr
            self.close_connection = True
            self.log_message("error: %s: %s", type(exc).__name__, exc)
            try:
                self._text(500, f"internal error: {type(exc).__name__}")
            except OSError:
                pass

    def _host_ok(self) -> bool:
        hosts = self.headers.get_all("Host") or []
        return len(hosts) == 1 and hosts[0].lower() in self.server.allowed_hosts

    def _target(self) -> str:
        """The request target as sent (http.server folds a leading ``//`` of ``self.path`` into ``/``)."""
        words = self.requestline.split()
        return words[1] if len(words) >= 2 else self.path

    def _route(self) -> None:
        target = self._target()
        path, has_query, query = target.partition("?")
        if not path.startswith("/") or "//" in path or any(c in target for c in "\\\0#"):
            self._not_found()
            return
        if path.startswith("/static/"):
            if self.command == "POST":
                self._text(405, "method not allowed", (("Allow", "GET, HEAD"),))
            elif has_query:
                self._not_found()
            else:
                self._static(path[len("/static/") :])
            return
        if path in _GET_ROUTES and self.command == "POST":
            self._text(405, "method not allowed", (("Allow", "GET, HEAD"),))
            return
        if path in _POST_ROUTES and self.command != "POST":
            self._text(405, "method not allowed", (("Allow", "POST"),))
            return
        if path == "/":
            self._index()
            return
        if path not in _GET_ROUTES and path not in _POST_ROUTES:
            self._not_found()
            return
        params = _parse_query(query)
        if params is None:
            self._text(400, "bad query string: each parameter at most once")
        elif path == "/api/panorama":
            self._panorama_json(params)
        elif path == "/api/panorama.bin":
            self._panorama_bin(params)
        elif path in ("/api/tables", "/api/tables.bin"):
            self._tables(params, binary=path.endswith(".bin"))
        else:
            self._upload()

    def _index(self) -> None:
        file = self.server.manifest.get("index.html")
        body = _read_file(file) if file is not None else None
        if body is None:
            body = _MISSING_INDEX.encode("utf-8")
        self._send(200, body, CONTENT_TYPES[".html"])

    def _static(self, relpath: str) -> None:
        # Exact match of the path as sent against the manifest's names in canonical URL form
        # (urllib.parse.quote): no decoding, so no encoded dots, slashes or NULs can mean anything.
        parts = relpath.split("/")
        if any(part in ("", ".", "..") or part.startswith(".") for part in parts):
            self._not_found()
            return
        if relpath in self.server.generated:
            self._send(200, self.server.generated[relpath], CONTENT_TYPES[".js"])
            return
        file = self.server.static_files.get(relpath)
        body = _read_file(file) if file is not None else None
        if body is None:
            self._not_found()
            return
        self._send(200, body, CONTENT_TYPES[file.suffix.lower()])

    # --- API ---------------------------------------------------------------------------------------

    def _panorama_args(self, params: dict[str, str], *, id_required: bool) -> tuple[int | None, int | None] | None:
        """(id, max_width) from the query, or None after answering 400/404."""
        max_width = None
        if "max_width" in params:
            max_width = _positive_int(params["max_width"])
            if max_width is None:
                self._text(400, f"max_width must be a positive integer, got {params['max_width']!r}")
                return None
        ident = None
        if "id" in params or id_required:
            ident = _positive_int(params.get("id", ""))
            if ident is None or self.server.panorama(ident) is None:
                self._text(404, "no such panorama")
                return None
        return ident, max_width

    def _panorama_json(self, params: dict[str, str]) -> None:
        args = self._panorama_args(params, id_required=False)
        if args is None:
            return
        ident, max_width = args
        description = self.server.pyramid_description(self.server.current_id if ident is None else ident, max_width)
        if description is None:
            self._text(404, "no such panorama")
            return
        self._json(description)

    def _panorama_bin(self, params: dict[str, str]) -> None:
        args = self._panorama_args(params, id_required=True)
        if args is None:
            return
        ident, max_width = args
        data = self.server.pyramid_bytes(ident, max_width)
        if data is None:
            self._text(404, "no such panorama")
            return
        self._send(200, data, "application/octet-stream")

    def _tables(self, params: dict[str, str], *, binary: bool) -> None:
        spectrum = params.get("spectrum", "")
        try:
            spectrum_option.check(spectrum)
        except ValueError as exc:
            self._text(400, str(exc))
            return
        text = params.get("beta", "")
        try:
            beta = float(text)
        except ValueError:
            beta = math.nan
        if not (math.isfinite(beta) and 0.0 <= beta < 1.0):
            self._text(400, f"beta must be a number with 0 <= beta < 1, got {text!r}")
            return
        description, data = self.server.tables(spectrum, beta)
        if binary:
            self._send(200, data, "application/octet-stream")
            return
        query = urllib.parse.urlencode({"spectrum": spectrum, "beta": repr(beta)})
        self._json({**description, "url": f"/api/tables.bin?{query}"})

    def _upload(self) -> None:
        origin = self.headers.get_all("Origin") or []
        if origin and (len(origin) != 1 or origin[0].lower() not in self.server.allowed_origins):
            self.close_connection = True
            self._text(403, "forbidden: the upload must come from the viewer's own page")
            return

        length_text = self.headers.get("Content-Length")
        if length_text is None or "chunked" in self.headers.get("Transfer-Encoding", "").lower():
            self.close_connection = True
            self._text(411, "Content-Length required")
            return
        if not length_text.strip().isdigit():
            self.close_connection = True
            self._text(400, f"bad Content-Length {length_text!r}")
            return
        length = int(length_text)
        if length > MAX_UPLOAD_BYTES:
            self.close_connection = True
            self._text(413, f"upload too large: at most {MAX_UPLOAD_BYTES} bytes")
            return
        name = _upload_name(self.headers.get("X-Filename", ""))
        extension = Path(name).suffix.lower()
        if extension not in SUPPORTED_INPUT_EXTENSIONS:
            # Read the body first, so that the browser sees this answer rather than a reset connection.
            self._discard(length)
            self._text(400, f"X-Filename must name a file of type {', '.join(SUPPORTED_INPUT_EXTENSIONS)}, got {name!r}")
            return
        with tempfile.TemporaryDirectory(prefix="terrell-upload-") as directory:
            file = Path(directory) / f"upload{extension}"
            with open(file, "wb") as out:
                left = length
                while left > 0:
                    chunk = self.rfile.read(min(left, _CHUNK))
                    if not chunk:
                        break
                    out.write(chunk)
                    left -= len(chunk)
            if left > 0:
                self.close_connection = True
                self._text(400, f"upload ended after {length - left} of {length} bytes")
                return
            try:
                panorama = panorama_from_file(file)
            except (TerrellError, ValueError, TypeError) as exc:
                message = " ".join(str(exc).replace(str(file), name).split()) or type(exc).__name__
                self._text(400, message)
                return
            finally:
                file.unlink(missing_ok=True)
        ident = self.server.add_panorama(panorama, name)
        self._json(self.server.pyramid_description(ident))

    def _discard(self, length: int) -> None:
        while length > 0:
            chunk = self.rfile.read(min(length, _CHUNK))
            if not chunk:
                return
            length -= len(chunk)


# --- helpers ----------------------------------------------------------------------------------------


def _manifest(static_dir: Path) -> dict[str, Path]:
    """Posix relative path → file, for the regular files of known type under ``static_dir``.

    Symbolic links, hidden files and hidden directories are left out; a missing directory gives {}.
    """
    manifest: dict[str, Path] = {}
    if not static_dir.is_dir():
        return manifest
    for root, dirs, files in os.walk(static_dir, followlinks=False):
        dirs[:] = sorted(d for d in dirs if not d.startswith(".") and not os.path.islink(os.path.join(root, d)))
        for name in sorted(files):
            file = Path(root) / name
            if name.startswith(".") or file.is_symlink() or not file.is_file():
                continue
            if file.suffix.lower() not in CONTENT_TYPES:
                continue
            manifest[file.relative_to(static_dir).as_posix()] = file
    return manifest


def _read_file(file: Path) -> bytes | None:
    """The file's bytes (read on each request, so edits show on reload), or None if it is gone."""
    try:
        return file.read_bytes()
    except OSError:
        return None




def _parse_query(query: str) -> dict[str, str] | None:
    """The query's parameters, or None if one appears twice."""
    pairs = urllib.parse.parse_qsl(query, keep_blank_values=True)
    params = dict(pairs)
    return params if len(params) == len(pairs) else None


def _positive_int(text: str) -> int | None:
    text = text.strip()
    if not text.isdigit() or len(text) > 12:
        return None
    value = int(text)
    return value if value > 0 else None


def _upload_name(header: str) -> str:
    """The uploaded file's base name from ``X-Filename`` (which may be percent-encoded)."""
    name = urllib.parse.unquote(header.strip())
    name = name.replace("\\", "/").rsplit("/", 1)[-1]
    name = "".join(c for c in name if c.isprintable())
    return name[:255]
