"""The hardened HTTP layer of the viewer's server: a threading server on loopback and its request handler.

Standard library only (:class:`http.server.ThreadingHTTPServer`). :class:`LoopbackServer` listens on
127.0.0.1 and nowhere else, and its :class:`Handler` answers only requests whose ``Host`` header names
the loopback address and port it serves (``127.0.0.1:PORT`` or ``localhost:PORT``): a page on another
site cannot reach it through DNS rebinding. What it answers is a table of :class:`Route` entries (the
viewer's are :func:`terrell.viewer.routes.viewer_routes`), matched in order against the request's path;
a path no route matches is 404.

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
- A refused request's connection is closed after a short linger (:data:`LINGER_S`) that reads and
  drops what the client still sends, so that it reads the refusal rather than a reset connection.
- A client that goes away mid-answer costs nothing but its thread's end; no error reaches stderr. An
  unexpected exception is a 500 line to the client (or one line on stderr), never a traceback.

The upload's own limits (its ``Content-Length``) are :mod:`terrell.viewer.endpoints`'s.
"""

from __future__ import annotations

import email.message
import errno
import http.server
import io
import json
import re
import socket
import socketserver
import sys
import threading
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from http import HTTPStatus
from typing import IO, Any

from terrell.viewer.site import CONTENT_SECURITY_POLICY

__all__ = [
    "LoopbackServer",
    "Handler",
    "Route",
    "check_port",
    "HOST",
    "MAX_CONNECTIONS",
    "HEADER_TIMEOUT_S",
    "MAX_HEAD_BYTES",
    "IDLE_TIMEOUT_S",
    "LINGER_S",
]

#: The only address the server listens on.
HOST = "127.0.0.1"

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

#: Extra response headers, ``(name, value)`` pairs.
_Headers = tuple[tuple[str, str], ...]

_SECURITY_HEADERS: _Headers = (
    ("Cache-Control", "no-store"),
    ("X-Content-Type-Options", "nosniff"),
    ("Content-Security-Policy", CONTENT_SECURITY_POLICY),
    ("Cross-Origin-Resource-Policy", "same-origin"),
    ("Referrer-Policy", "no-referrer"),
)

#: Bytes read or written per step of a request body or a response.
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

#: ``Sec-Fetch-Site`` values of requests made by another site's page (a different port on localhost is
#: "same-site" but another origin all the same).
_FOREIGN_FETCH_SITES = frozenset({"cross-site", "same-site"})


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


def check_port(port: int) -> None:
    """Raise ValueError unless ``port`` is a TCP port number, 0..65535 (0 picks a free one)."""
    if isinstance(port, bool) or not isinstance(port, int) or not 0 <= port <= 65535:
        raise ValueError(f"port must be an integer in 0..65535, got {port!r}")


@dataclass(frozen=True)
class Route:
    """One entry of a server's route table: the paths it answers, the methods, and who may ask.

    Parameters
    ----------
    path : str
        The path it answers, exactly; with ``prefix``, the start (ending in ``/``) of the paths it answers.
    methods : tuple of str
        The methods it answers; any other of the server's methods is 405, with these as ``Allow``.
    endpoint : callable
        ``endpoint(handler, relpath)`` answers the request; ``relpath`` is the path after a prefix (``""``
        for an exact path).
    prefix : bool
        Whether ``path`` is a prefix.
    query : bool
        Whether the target may carry a query string (it is the endpoint's, or the page's, to read); if
        not, a target with one names nothing, 404.
    own_page_only : bool
        Whether a request a browser says another site's page made (``Sec-Fetch-Site``) is refused, 403.
    """

    path: str
    methods: tuple[str, ...]
    endpoint: Callable[[Handler, str], None]
    prefix: bool = False
    query: bool = False
    own_page_only: bool = False

    def match(self, path: str) -> str | None:
        """The part of ``path`` after this route's (``""`` for an exact match), or None if it is not this route's."""
        if self.prefix:
            return path[len(self.path) :] if path.startswith(self.path) else None
        return "" if path == self.path else None


class LoopbackServer(http.server.ThreadingHTTPServer):
    """A threading HTTP server on 127.0.0.1 only, answering the routes it is given through :class:`Handler`.

    Parameters
    ----------
    port : int
        TCP port, 0..65535; 0 picks a free one (see :attr:`url`).
    routes : sequence of Route
        What it answers, matched in this order.
    verbose : bool
        Log each request on stderr (default: quiet).

    Raises
    ------
    ValueError
        If ``port`` is not a port number.
    OSError
        If the port cannot be bound (in use, or not allowed), with a one-line message.

    Notes
    -----
    Use :meth:`serve_forever` (in any thread) and :meth:`shutdown` (from another thread, or after
    ``serve_forever`` returned), or the server as a context manager, which shuts it down on exit.
    The limits it keeps under abuse are the module's (:data:`MAX_CONNECTIONS`,
    :data:`HEADER_TIMEOUT_S`, :data:`MAX_HEAD_BYTES`, :data:`IDLE_TIMEOUT_S`), read when each
    connection arrives.
    """

    daemon_threads = True
    block_on_close = False
    request_queue_size = _LISTEN_BACKLOG

    def __init__(self, *, port: int = 0, routes: Sequence[Route], verbose: bool = False) -> None:
        check_port(port)
        self.verbose = bool(verbose)
        #: The route table, matched in order.
        self.routes = tuple(routes)
        #: Every method some route answers, in the table's order (any other is 405 whatever the path).
        self.methods = tuple(dict.fromkeys(method for route in self.routes for method in route.methods))
        self._serving = False
        self._closed = False
        self._connections = 0
        self._connections_lock = threading.Lock()
        try:
            super().__init__((HOST, port), Handler)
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

    def process_request(self, request: socket.socket | tuple[bytes, socket.socket], client_address: Any) -> None:
        """Answer the connection in a new thread, or with 503 here and now if :data:`MAX_CONNECTIONS`
        are being answered (this runs in the accepting thread, which must never wait on a client)."""
        with self._connections_lock:
            accepted = self._connections < MAX_CONNECTIONS
            if accepted:
                self._connections += 1
        if not accepted:
            # A TCP server's request is the connection's socket (the tuple is a datagram server's).
            assert isinstance(request, socket.socket)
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

    def process_request_thread(self, request: socket.socket | tuple[bytes, socket.socket], client_address: Any) -> None:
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


class Handler(http.server.BaseHTTPRequestHandler):
    """Answers one request of a :class:`LoopbackServer` through its route table; every method goes
    through the same checks (:meth:`_dispatch`).

    The methods an endpoint answers with are :meth:`send_bytes`, :meth:`send_text`, :meth:`send_json`,
    :meth:`not_found` and :meth:`refuse`; it reads a body with :meth:`read_body`.
    """

    server: LoopbackServer
    # Set by handle_one_request (typeshed leaves it out, and __getattr__ would answer for it).
    raw_requestline: bytes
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
        super().setup()
        # The limits are read per connection, as it arrives.
        idle_timeout = IDLE_TIMEOUT_S
        self.connection.settimeout(idle_timeout)
        # http.server's buffered socket file gives way to one over a reader that keeps the head's limits.
        self.rfile.close()
        self._reader = _SocketReader(
            self.connection, idle_timeout=idle_timeout, head_timeout=HEADER_TIMEOUT_S, head_limit=MAX_HEAD_BYTES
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
                    self.refuse(
                        408, f"request timeout: the request line and headers must arrive within {HEADER_TIMEOUT_S:g} s"
                    )
                else:
                    # Nothing came (a browser's spare connection, say): close without an answer, which a
                    # client that then sent a request on it could take for its own.
                    self.close_connection = True
            except _HeadTooLarge:
                self.refuse(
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

    def read_body(self, length: int, out: IO[bytes] | None = None) -> int:
        """Read up to ``length`` bytes of the request's body, a chunk at a time, into ``out`` (or drop
        them); the number of bytes read, fewer than ``length`` if the client ended its body early."""
        left = length
        while left > 0:
            chunk = self.rfile.read(min(left, _CHUNK))
            if not chunk:
                break
            if out is not None:
                out.write(chunk)
            left -= len(chunk)
        return length - left

    def do_GET(self) -> None:  # noqa: N802 - http.server's naming
        self._dispatch()

    do_HEAD = do_POST = do_GET

    def __getattr__(self, name: str) -> Callable[[], None]:
        # Any other method (PUT, DELETE, OPTIONS, made-up ones) gets the same checks, then 405.
        if name.startswith("do_"):
            return self._dispatch
        raise AttributeError(name)

    # --- logging and errors ------------------------------------------------------------------------

    def log_message(self, format: str, *args: Any) -> None:  # noqa: A002 - the base class's name
        if self.server.verbose:
            sys.stderr.write(f"terrell viewer: {self.address_string()} {format % args}\n")

    def send_error(self, code: int, message: str | None = None, explain: str | None = None) -> None:
        """The base class's errors (bad request lines, long headers) as one text line: the status's
        phrase only, never an echo of the request."""
        try:
            phrase = HTTPStatus(code).phrase.lower()
        except ValueError:
            phrase = "error"
        self.refuse(code, phrase)

    def refuse(self, status: int, message: str, headers: _Headers = ()) -> None:
        """Answer a request refused before it was read whole, and close its connection after a linger."""
        self.close_connection = True
        self._linger = True
        self._reader.end_head()
        self.send_text(status, message, headers)

    # --- responses ---------------------------------------------------------------------------------

    def send_bytes(self, status: int, body: bytes, content_type: str, headers: _Headers = ()) -> None:
        """Answer with ``body`` (no body for HEAD), the security headers and ``headers``."""
        buffer = memoryview(body)
        self.send_response(status)
        self.send_header("Content-Type", content_type)
        self.send_header("Content-Length", str(buffer.nbytes))
        for key, value in (*_SECURITY_HEADERS, *headers):
            self.send_header(key, value)
        self.end_headers()
        if self.command != "HEAD":
            for begin in range(0, buffer.nbytes, _CHUNK):
                self.wfile.write(buffer[begin : begin + _CHUNK])

    def send_text(self, status: int, message: str, headers: _Headers = ()) -> None:
        """Answer with ``message`` as one line of plain text (its whitespace runs made single spaces)."""
        line = " ".join(str(message).split())
        self.send_bytes(status, (line + "\n").encode("utf-8"), "text/plain; charset=utf-8", headers)

    def send_json(self, obj: dict[str, Any]) -> None:
        """Answer 200 with ``obj`` as compact JSON."""
        self.send_bytes(200, json.dumps(obj, separators=(",", ":")).encode("utf-8"), "application/json; charset=utf-8")

    def not_found(self) -> None:
        """Answer 404."""
        self.send_text(404, "not found")

    # --- routing -----------------------------------------------------------------------------------

    def _dispatch(self) -> None:
        try:
            if not self._host_ok():
                self.refuse(403, "forbidden: the Host header must be the viewer's own address")
                return
            if self.command not in self.server.methods:
                self.refuse(405, "method not allowed", (("Allow", ", ".join(self.server.methods)),))
                return
            self._route()
        except (ConnectionError, TimeoutError):
            # The client went away mid-answer, or stopped reading or sending for IDLE_TIMEOUT_S.
            self.close_connection = True
        except Exception as exc:  # noqa: BLE001 - one line to the client, never a traceback on stderr
            self.close_connection = True
            self.log_message("error: %s: %s", type(exc).__name__, exc)
            try:
                self.send_text(500, f"internal error: {type(exc).__name__}")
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
        path, query_mark, _ = target.partition("?")
        # Only a plain absolute path can name anything: no empty part, backslash, NUL or fragment.
        if not path.startswith("/") or "//" in path or any(c in target for c in "\\\0#"):
            self.not_found()
            return
        for route in self.server.routes:
            relpath = route.match(path)
            if relpath is not None:
                break
        else:
            self.not_found()
            return
        if route.own_page_only and (self.headers.get("Sec-Fetch-Site") or "").strip().lower() in _FOREIGN_FETCH_SITES:
            # Browsers say where a request comes from (Fetch Metadata); clients that send no such header
            # (scripts, curl) are not browsers being misused.
            self.refuse(403, "forbidden: the viewer's data and API answer its own page only")
            return
        if self.command not in route.methods:
            allow = (("Allow", ", ".join(route.methods)),)
            if self.command == "POST":
                # A POST's body is left unread: refused, with a lingering close.
                self.refuse(405, "method not allowed", allow)
            else:
                self.send_text(405, "method not allowed", allow)
            return
        if query_mark and not route.query:
            self.not_found()
            return
        route.endpoint(self, relpath)


# --- helpers ----------------------------------------------------------------------------------------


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


def _headers_ok(headers: email.message.Message) -> bool:
    """Whether every header line was ``name: value`` with a token name and no control in the value.

    http.client's parser takes a line without a colon (or a ``From`` line) as the end of the headers
    and the start of a body, noting a defect; folded lines are joined to the one before.
    """
    if headers.defects or headers.get_unixfrom() is not None or headers.get_payload():
        return False
    return all(_TOKEN.fullmatch(name) and _CONTROL.search(value) is None for name, value in headers.items())
