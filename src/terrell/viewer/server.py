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
    A file of the static directory, matched exactly against the manifest (no query string), and
    ``static/options.js``, made by the server (:func:`terrell.viewer.payloads.options_script`).
``GET /data/<relpath>``
    The site's data files (:class:`terrell.viewer.site.Site`): ``data/site.json``, the panorama, the
    colour tables and the sky, each made when first asked for and kept. They are the very files
    ``terrell export`` writes (stored ``raw`` rather than compressed): the page is the same page.
``POST /api/upload``
    A panorama the browser cannot decode itself (EXR, Radiance, TIFF, 16-bit PNG): the raw file as the
    body, its name in ``X-Filename``; answers with its description as ``site.json`` gives the
    panorama's (its levels under ``data/uploads/<id>/``).

Every response carries ``Cache-Control: no-store``, ``X-Content-Type-Options: nosniff``, a
same-origin ``Content-Security-Policy`` (nothing loads from elsewhere) and
``Cross-Origin-Resource-Policy: same-origin``. Errors are a short ``text/plain`` line.

Limits
------
:mod:`http.server` is not hardened (its documentation says so); this one holds under abuse, as
``tests/viewer/test_server_abuse.py`` shows on loopback:

- One request per connection (HTTP/1.0), each connection answered by a thread of its own, at most
  :data:`MAX_CONNECTIONS` at once; one more is answered 503 at once by the accepting thread, which
  never waits on a client.
- The request line and headers must arrive within :data:`HEADER_TIMEOUT_S` of the connection being
  accepted (else 408, or a silent close if nothing came) and fit in :data:`MAX_HEAD_BYTES` (else 431):
  a client sending them a byte at a time holds one thread for at most that long and keeps no one else
  waiting. Any other read or write may stall :data:`IDLE_TIMEOUT_S` before the connection is dropped.
- A request line must be ``METHOD SP target SP HTTP/1.x`` (RFC 9112 §3; HTTP/2 and later are 505),
  a header ``name: value`` with a token for its name and no control characters in its value; anything
  else is 400, except a head beyond http.server's own limits (64 KiB a line: 414 for the request line,
  431 for a header; 100 headers: 431). A NUL or other odd byte inside the target is not malformed: the
  target simply names nothing, 404.
- An upload needs one ``Content-Length`` of at most :data:`MAX_UPLOAD_BYTES` (411 without, 400 if it is
  not a decimal number, 413 beyond, all answered before any of the body is read) and no
  ``Transfer-Encoding``.
- A refused request's connection is closed after a short linger (:data:`LINGER_S`) that reads and
  drops what the client still sends, so that it reads the refusal rather than a reset connection.
- A client that goes away mid-answer costs nothing but its thread's end; no error reaches stderr. An
  unexpected exception is a 500 line to the client (or one line on stderr), never a traceback.
"""

from __future__ import annotations

import collections
import email.message
import errno
import http.server
import io
import json
import os
import re
import socket
import socketserver
import sys
import tempfile
import threading
import time
import urllib.parse
import webbrowser
from collections.abc import Mapping
from http import HTTPStatus
from pathlib import Path
from typing import Any

import numpy as np

from terrell.errors import TerrellError
from terrell.io.images import SUPPORTED_INPUT_EXTENSIONS
from terrell.sampling.panorama import Panorama
from terrell.sources import bundled_panorama_path, panorama_from_file
from terrell.viewer.payloads import options_script
from terrell.viewer.site import CONTENT_SECURITY_POLICY, CONTENT_TYPES, STATIC_DIR, Site, static_manifest

__all__ = [
    "ViewerServer",
    "view",
    "HOST",
    "MAX_UPLOAD_BYTES",
    "MAX_CONNECTIONS",
    "HEADER_TIMEOUT_S",
    "MAX_HEAD_BYTES",
    "IDLE_TIMEOUT_S",
    "LINGER_S",
    "STATIC_DIR",
]

#: The only address the server listens on.
HOST = "127.0.0.1"

#: The largest upload accepted (bytes); a larger ``Content-Length`` is answered 413 unread.
MAX_UPLOAD_BYTES = 1 << 30

#: Connections answered at once, each by its own thread; one more is answered 503 at once. A page
#: opens a dozen at a time, so this is reached only by a flood, and it bounds the threads and the
#: memory a flood can take (each waiting connection holds at most :data:`MAX_HEAD_BYTES` of head).
MAX_CONNECTIONS = 256

#: Seconds a connection has, from being accepted, to send its whole request line and headers. A
#: browser sends them in one packet, so this is generous; it is what stops a client that sends a byte
#: now and then ("slowloris") from holding its thread for ever, since a per-read timeout restarts
#: with every byte.
HEADER_TIMEOUT_S = 10.0

#: Most bytes of request line and headers together (431 beyond). A browser sends under 8 KiB;
#: http.server alone would take 64 KiB a line and 100 lines (6.5 MB a connection). Twice its 64 KiB
#: request line, so that a long request line is still answered 414 by http.server itself.
MAX_HEAD_BYTES = 1 << 17

#: Seconds any other single read or write may wait: an upload that stalls, or a client that stops
#: reading its answer, is dropped after this long.
IDLE_TIMEOUT_S = 60.0

#: Seconds spent reading and dropping what a refused client still sends before its connection is
#: closed (a "lingering close"): closing a socket with unread input resets the connection, and the
#: reset can overtake the refusal on its way to the client.
LINGER_S = 1.0

_SECURITY_HEADERS = (
    ("Cache-Control", "no-store"),
    ("X-Content-Type-Options", "nosniff"),
    ("Content-Security-Policy", CONTENT_SECURITY_POLICY),
    ("Cross-Origin-Resource-Policy", "same-origin"),
    ("Referrer-Policy", "no-referrer"),
)

_ALLOWED_METHODS = "GET, HEAD, POST"
_POST_ROUTES = ("/api/upload",)
#: The upload route as the page reads it from ``site.json`` (relative to the page).
UPLOAD_URL = _POST_ROUTES[0].lstrip("/")

#: Uploaded panoramas held at once (the current one and the one before, so a page that asked for the
#: old one just before an upload still gets its bytes); older ones are dropped with their files.
_HELD_UPLOADS = 2
#: Bytes read or written per step of an upload or a response.
_CHUNK = 1 << 20

#: Connections the kernel queues for ``accept`` (socketserver's default is 5): a burst of connects
#: beyond the queue has its handshakes dropped and retried by the clients a second later.
_LISTEN_BACKLOG = 128

#: A request line as RFC 9112 §3 has it: a token, one space, a target without whitespace, one space,
#: ``HTTP/`` and a one-digit major and minor version of at least 1.0 (HTTP/2 and above are left to
#: http.server, which answers 505). The target's bytes are judged by the router.
_REQUEST_LINE = re.compile(r"[!#$%&'*+.^_`|~0-9A-Za-z-]+ \S+ HTTP/[1-9]\.[0-9]")
#: A header name (an RFC 9110 §5.6.2 token).
_TOKEN = re.compile(r"[!#$%&'*+.^_`|~0-9A-Za-z-]+")
#: Characters no header value may hold: the controls other than HTAB (RFC 9110 §5.5), including the
#: CR LF of an obsolete folded line.
_CONTROL = re.compile(r"[\x00-\x08\x0a-\x1f\x7f]")
#: A Content-Length (RFC 9110 §8.6): decimal digits, ASCII only.
_DIGITS = re.compile(r"[0-9]+")


def _busy_response() -> bytes:
    """The whole 503 answer of a connection beyond :data:`MAX_CONNECTIONS`, headers and body."""
    body = b"busy: too many connections at once, try again\n"
    lines = [
        "HTTP/1.0 503 Service Unavailable",
        "Server: terrell",
        "Content-Type: text/plain; charset=utf-8",
        f"Content-Length: {len(body)}",
        *(f"{key}: {value}" for key, value in _SECURITY_HEADERS),
        "Retry-After: 1",
    ]
    return ("\r\n".join(lines) + "\r\n\r\n").encode("latin-1") + body


#: What a connection beyond :data:`MAX_CONNECTIONS` is sent, made once.
_BUSY_RESPONSE = _busy_response()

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
        The panorama to show, or a file (anything :func:`terrell.sources.panorama_from_file` reads; an
        8-bit JPEG or PNG is handed to the page as it is, which decodes it).
    port : int
        TCP port, 0..65535; 0 picks a free one (see :attr:`url`).
    static_dir : path-like, optional
        The page's files (default :data:`~terrell.viewer.site.STATIC_DIR`). Its regular files of known
        types are listed once, here; a missing directory or ``index.html`` gives a page saying the
        assets are missing.
    name : str, optional
        The panorama's name on the page (default: the file name, or ``"panorama"``).
    defaults : mapping of str to str, optional
        The page's initial state, as its URL's query names it (:class:`~terrell.viewer.site.Site`).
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
    The limits it keeps under abuse are the module's (:data:`MAX_CONNECTIONS`,
    :data:`HEADER_TIMEOUT_S`, :data:`MAX_HEAD_BYTES`, :data:`IDLE_TIMEOUT_S`, :data:`MAX_UPLOAD_BYTES`),
    read when each connection arrives.
    """

    daemon_threads = True
    block_on_close = False
    request_queue_size = _LISTEN_BACKLOG

    def __init__(
        self,
        panorama: Panorama | str | os.PathLike[str],
        *,
        port: int = 0,
        static_dir: str | os.PathLike[str] | None = None,
        name: str | None = None,
        defaults: Mapping[str, str] | None = None,
        verbose: bool = False,
    ) -> None:
        if isinstance(port, bool) or not isinstance(port, int) or not 0 <= port <= 65535:
            raise ValueError(f"port must be an integer in 0..65535, got {port!r}")
        source = None
        if not isinstance(panorama, Panorama):
            source = Path(panorama)
            panorama = panorama_from_file(source)
            name = source.name if name is None else name
        self.verbose = bool(verbose)
        self.static_dir = Path(STATIC_DIR if static_dir is None else static_dir)
        self.manifest = static_manifest(self.static_dir)
        #: The manifest by URL path (percent-encoded where needed), as ``/static/<relpath>`` must be.
        self.static_files = {urllib.parse.quote(rel): file for rel, file in self.manifest.items()}
        #: Files the server makes itself, by URL path under ``/static/`` (they take precedence).
        self.generated = {"options.js": options_script()}
        #: The panorama the site shows (uploads are the page's own, :meth:`add_panorama`).
        self.panorama = panorama
        #: The site's data files: the very files ``terrell export`` writes, made when asked for.
        self.site = Site(
            panorama, name="panorama" if name is None else name, source=source, defaults=defaults, upload=UPLOAD_URL
        )
        self._lock = threading.Lock()
        self._uploads: collections.deque[str] = collections.deque()
        self._next_id = 1
        self._serving = False
        self._closed = False
        self._connections = 0
        self._connections_lock = threading.Lock()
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

    # --- connections -------------------------------------------------------------------------------

    @property
    def connections(self) -> int:
        """Connections being answered now (each by a thread of its own), at most :data:`MAX_CONNECTIONS`."""
        with self._connections_lock:
            return self._connections

    def process_request(self, request: socket.socket, client_address: Any) -> None:
        """Answer the connection in a new thread, or with 503 here and now if :data:`MAX_CONNECTIONS`
        are being answered (this runs in the accepting thread, which must never wait on a client)."""
        with self._connections_lock:
            accepted = self._connections < MAX_CONNECTIONS
            if accepted:
                self._connections += 1
        if not accepted:
            try:
                # A fresh socket's send buffer is empty, so this short answer goes out whole at once.
                request.setblocking(False)
                request.send(_BUSY_RESPONSE)
            except OSError:
                pass
            self.shutdown_request(request)
            return
        try:
            super().process_request(request, client_address)
        except BaseException:
            self._release_connection()
            raise

    def process_request_thread(self, request: socket.socket, client_address: Any) -> None:
        try:
            super().process_request_thread(request, client_address)
        finally:
            self._release_connection()

    def _release_connection(self) -> None:
        with self._connections_lock:
            self._connections -= 1

    def handle_error(self, request: Any, client_address: Any) -> None:
        """An exception that escaped a handler (a bug: the handler answers every error it expects), as
        one line on stderr instead of socketserver's traceback."""
        error = sys.exc_info()[1]
        where = f"{client_address[0]}:{client_address[1]}" if isinstance(client_address, tuple) else "a client"
        reason = " ".join(str(error).split())
        sys.stderr.write(f"terrell viewer: error answering {where}: {type(error).__name__}: {reason}\n")

    # --- uploads ---------------------------------------------------------------------------------

    def add_panorama(self, panorama: Panorama, name: str) -> dict:
        """Add an uploaded ``panorama`` to the site under a new id and return its description (as
        ``site.json`` describes the site's panorama); the oldest upload beyond two is dropped."""
        with self._lock:
            prefix = f"data/uploads/{self._next_id}"
            self._next_id += 1
            self._uploads.append(prefix)
            dropped = self._uploads.popleft() if len(self._uploads) > _HELD_UPLOADS else None
        if dropped is not None:
            self.site.forget(dropped + "/")
        return self.site.panorama_entry(panorama, name, prefix)


def view(
    panorama: Panorama | str | os.PathLike[str] | None = None,
    *,
    port: int = 0,
    open_browser: bool = True,
    defaults: Mapping[str, str] | None = None,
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
    defaults : mapping of str to str, optional
        The page's initial state, as its URL's query names it (e.g. ``{"beta": "0.9", "cmb": "1"}``).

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
    server = ViewerServer(panorama, port=port, defaults=defaults)
    try:
        url = server.url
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


class _HeadTimeout(Exception):
    """The request line and headers did not all arrive within :data:`HEADER_TIMEOUT_S`."""


class _HeadTooLarge(Exception):
    """The request line and headers ran past :data:`MAX_HEAD_BYTES`."""


class _SocketReader(io.RawIOBase):
    """A connection's input for the handler's buffered ``rfile``: while the request head (line and
    headers) arrives, every read waits at most until the head's deadline and the head may take at
    most ``head_limit`` bytes; after :meth:`end_head`, reads wait at most ``idle_timeout`` each.

    A deadline for the whole head, not only per read, is what a slow client cannot stretch: it is set
    once, when the connection is accepted, and every byte that arrives brings it no nearer.
    """

    def __init__(self, sock: socket.socket, *, idle_timeout: float, head_timeout: float, head_limit: int) -> None:
        super().__init__()
        self._sock = sock
        self._idle_timeout = idle_timeout
        self._deadline: float | None = time.monotonic() + head_timeout
        self._head_left = head_limit
        #: Bytes of the head received so far.
        self.head_bytes = 0

    def readable(self) -> bool:
        return True

    def readinto(self, buffer: Any) -> int:
        if self._deadline is None:
            return self._sock.recv_into(buffer)
        if self._head_left <= 0:
            raise _HeadTooLarge
        left = self._deadline - time.monotonic()
        if left <= 0:
            raise _HeadTimeout
        self._sock.settimeout(min(self._idle_timeout, left))
        try:
            # Never read past the head's allowance (the buffer may read ahead into a body).
            count = self._sock.recv_into(buffer, min(len(buffer), self._head_left))
        except TimeoutError:
            if time.monotonic() >= self._deadline:
                raise _HeadTimeout from None
            raise
        self._head_left -= count
        self.head_bytes += count
        return count

    def end_head(self) -> None:
        """The head is read (or refused): from now on only the idle timeout holds, reads and writes."""
        if self._deadline is not None:
            self._deadline = None
            self._sock.settimeout(self._idle_timeout)


class _Handler(http.server.BaseHTTPRequestHandler):
    """Routes requests of a :class:`ViewerServer`; every method goes through :meth:`_dispatch`."""

    server: ViewerServer
    server_version = "terrell"
    sys_version = ""
    protocol_version = "HTTP/1.0"
    # Errors answered before a request line is understood are answered as HTTP/1.0, with a status line
    # and headers (http.server's default of HTTP/0.9 sends the bare body).
    default_request_version = "HTTP/1.0"

    def version_string(self) -> str:
        return self.server_version

    # --- the connection ----------------------------------------------------------------------------

    def setup(self) -> None:
        # The limits are read per connection (socketserver applies ``timeout`` to the socket).
        self.timeout = IDLE_TIMEOUT_S
        super().setup()
        # http.server's buffered socket file gives way to one over a reader that keeps the head's limits.
        self.rfile.close()
        self._reader = _SocketReader(
            self.connection, idle_timeout=self.timeout, head_timeout=HEADER_TIMEOUT_S, head_limit=MAX_HEAD_BYTES
        )
        self.rfile = io.BufferedReader(self._reader)
        self._linger = False

    def handle_one_request(self) -> None:
        # What the answer of an error before parse_request needs (http.server sets them there).
        self.requestline, self.request_version, self.command = "", self.default_request_version, ""
        try:
            try:
                super().handle_one_request()
            except _HeadTimeout:
                if self._reader.head_bytes:
                    self._refuse(
                        408, f"request timeout: the request line and headers must arrive within {HEADER_TIMEOUT_S:g} s"
                    )
                else:
                    # Nothing came (a browser's spare connection, say): close without an answer, which a
                    # client that then sent a request on it could take for its own.
                    self.close_connection = True
            except _HeadTooLarge:
                self._refuse(
                    431, f"request header fields too large: at most {MAX_HEAD_BYTES} bytes of request line and headers"
                )
        except OSError:
            # The client went away (reset, broken pipe) or stalled past the idle timeout, perhaps while
            # being refused: nobody to answer.
            self.close_connection = True

    def parse_request(self) -> bool:
        line = str(self.raw_requestline, "iso-8859-1").rstrip("\r\n")
        if _REQUEST_LINE.fullmatch(line) is None:
            # http.server would also take HTTP/0.9's two words (and answer them with a bare body, no
            # status or headers), any run of whitespace between words, and versions such as HTTP/0.8.
            self.requestline = line
            self.send_error(HTTPStatus.BAD_REQUEST)
            return False
        if not super().parse_request():
            return False
        if not _headers_ok(self.headers):
            self.send_error(HTTPStatus.BAD_REQUEST)
            return False
        self._reader.end_head()
        return True

    def finish(self) -> None:
        super().finish()
        if self._linger:
            self._drain()

    def _drain(self) -> None:
        """Lingering close: end our side, then read and drop what the client still sends, until it
        closes or :data:`LINGER_S` has passed."""
        end = time.monotonic() + LINGER_S
        buffer = bytearray(1 << 16)
        try:
            self.connection.shutdown(socket.SHUT_WR)
            while (left := end - time.monotonic()) > 0:
                self.connection.settimeout(left)
                if not self.connection.recv_into(buffer):
                    return
        except OSError:
            pass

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
        try:
            phrase = HTTPStatus(code).phrase.lower()
        except ValueError:
            phrase = "error"
        self._refuse(code, phrase)

    def _refuse(self, status: int, message: str, headers: tuple = ()) -> None:
        """Answer a request refused before it was read whole, and close its connection after a linger."""
        self.close_connection = True
        self._linger = True
        self._reader.end_head()
        self._text(status, message, headers)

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
                self._refuse(403, "forbidden: the Host header must be the viewer's own address")
                return
            if self.command not in ("GET", "HEAD", "POST"):
                self._refuse(405, "method not allowed", (("Allow", _ALLOWED_METHODS),))
                return
            self._route()
        except (ConnectionError, TimeoutError):
            # The client went away mid-answer, or stopped reading or sending for IDLE_TIMEOUT_S.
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
        if path == "/":
            if self.command == "POST":
                self._refuse(405, "method not allowed", (("Allow", "GET, HEAD"),))
            else:
                self._index()
            return
        if path.startswith("/static/"):
            self._get_only(has_query, self._static, path[len("/static/") :])
            return
        if path.startswith("/data/") or path in _POST_ROUTES:
            # The data files and the upload answer the viewer's own page only. Browsers say where a
            # request comes from (Fetch Metadata); another site's page could otherwise make the server
            # make every colour table, or decode files, for seconds at a time. The page itself, "/",
            # stays open to links from anywhere (a teacher's link to a view), and clients that send no
            # such header (scripts, curl) are not browsers being misused.
            if (self.headers.get("Sec-Fetch-Site") or "").strip().lower() in _FOREIGN_FETCH_SITES:
                self._refuse(403, "forbidden: the viewer's data and API answer its own page only")
                return
        if path.startswith("/data/"):
            self._get_only(has_query, self._data, path[len("/data/") :])
            return
        if path not in _POST_ROUTES:
            self._not_found()
            return
        if self.command != "POST":
            self._text(405, "method not allowed", (("Allow", "POST"),))
            return
        self._upload()

    def _get_only(self, has_query: bool, serve, relpath: str) -> None:
        """A file route: GET or HEAD of a path with no query string."""
        if self.command == "POST":
            self._refuse(405, "method not allowed", (("Allow", "GET, HEAD"),))
        elif has_query:
            self._not_found()
        else:
            serve(relpath)

    def _index(self) -> None:
        file = self.server.manifest.get("index.html")
        body = _read_file(file) if file is not None else None
        if body is None:
            body = _MISSING_INDEX.encode("utf-8")
        self._send(200, body, CONTENT_TYPES[".html"])

    def _static(self, relpath: str) -> None:
        # Exact match of the path as sent against the manifest's names in canonical URL form
        # (urllib.parse.quote): no decoding, so no encoded dots, slashes or NULs can mean anything.
        if not _plain_path(relpath):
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

    def _data(self, relpath: str) -> None:
        # The site's data files by their exact names (terrell.viewer.site.Site.data_paths).
        if not _plain_path(relpath):
            self._not_found()
            return
        path = "data/" + relpath
        body = self.server.site.data_file(path)
        if body is None:
            self._not_found()
            return
        self._send(200, body, CONTENT_TYPES.get(Path(path).suffix.lower(), "application/octet-stream"))

    # --- API ---------------------------------------------------------------------------------------

    def _upload(self) -> None:
        origin = self.headers.get_all("Origin") or []
        if origin and (len(origin) != 1 or origin[0].lower() not in self.server.allowed_origins):
            self._refuse(403, "forbidden: the upload must come from the viewer's own page")
            return

        # Judged from the headers alone, before any of the body is read.
        lengths = self.headers.get_all("Content-Length") or []
        if not lengths or self.headers.get_all("Transfer-Encoding"):
            self._refuse(411, "Content-Length required (and no Transfer-Encoding)")
            return
        if len(lengths) > 1:
            self._refuse(400, f"one Content-Length expected, got {len(lengths)}")
            return
        digits = lengths[0].strip()
        if _DIGITS.fullmatch(digits) is None:
            self._refuse(400, f"bad Content-Length {lengths[0]!r}: a decimal number of bytes expected")
            return
        # Only as many digits as the limit has are turned into a number (int() of a 5000-digit string
        # is refused by Python, and slow before that).
        significant = digits.lstrip("0")
        if len(significant) > len(str(MAX_UPLOAD_BYTES)) or int(significant or "0") > MAX_UPLOAD_BYTES:
            self._refuse(413, f"upload too large: at most {MAX_UPLOAD_BYTES} bytes")
            return
        length = int(significant or "0")
        name = _upload_name(self.headers.get("X-Filename", ""))
        extension = Path(name).suffix.lower()
        if extension not in SUPPORTED_INPUT_EXTENSIONS:
            # Read the body first, so that the browser sees this answer rather than a reset connection.
            self._discard(length)
            self._text(
                400, f"X-Filename must name a file of type {', '.join(SUPPORTED_INPUT_EXTENSIONS)}, got {name!r}"
            )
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
            except MemoryError:
                # A small file can declare a huge image (the decoder allocates what its header says).
                self._text(413, f"{name!r} is too large to decode in this machine's memory")
                return
            finally:
                file.unlink(missing_ok=True)
        self._json(self.server.add_panorama(panorama, name))

    def _discard(self, length: int) -> None:
        while length > 0:
            chunk = self.rfile.read(min(length, _CHUNK))
            if not chunk:
                return
            length -= len(chunk)


# --- helpers ----------------------------------------------------------------------------------------


#: ``Sec-Fetch-Site`` values of requests made by another site's page (a different port on localhost is
#: "same-site" but another origin all the same).
_FOREIGN_FETCH_SITES = frozenset({"cross-site", "same-site"})


def _plain_path(relpath: str) -> bool:
    """Whether a path below a route names a file plainly: no empty, dot or hidden parts."""
    return not any(part in ("", ".", "..") or part.startswith(".") for part in relpath.split("/"))


def _read_file(file: Path) -> bytes | None:
    """The file's bytes (read on each request, so edits show on reload), or None if it is gone."""
    try:
        return file.read_bytes()
    except OSError:
        return None


def _headers_ok(headers: email.message.Message) -> bool:
    """Whether every header line was ``name: value`` with a token name and no control in the value.

    http.client's parser takes a line without a colon (or a ``From`` line) as the end of the headers
    and the start of a body, noting a defect; folded lines are joined to the one before.
    """
    if headers.defects or headers.get_unixfrom() is not None or headers.get_payload():
        return False
    return all(_TOKEN.fullmatch(name) and _CONTROL.search(value) is None for name, value in headers.items())


def _upload_name(header: str) -> str:
    """The uploaded file's base name from ``X-Filename`` (which may be percent-encoded)."""
    name = urllib.parse.unquote(header.strip())
    name = name.replace("\\", "/").rsplit("/", 1)[-1]
    name = "".join(c for c in name if c.isprintable())
    return name[:255]
