"""The viewer's server under abuse: many clients at once, slow clients, dropped downloads, oversized
and malformed requests, memory over many requests, and seeded fuzzing of queries and uploads.

Every test runs a real :class:`ViewerServer` on a free port of 127.0.0.1 in a thread of this process
and talks to it over raw sockets, so that each request is exactly what the test says. stderr is
captured at the file-descriptor level (``capfd``), so a traceback from any thread, or a message from
a C decoder, would be seen. Time bounds are wide enough for a loaded two-core machine, except the
issue's own: one normal request answered within 1 s while twenty clients dribble their headers.
"""

from __future__ import annotations

import gc
import http.client
import json
import os
import select
import socket
import struct
import tempfile
import threading
import time
import urllib.parse
from datetime import timedelta
from pathlib import Path

import cv2
import numpy as np
import pytest
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st
from loopback import running

import terrell
from terrell.viewer import handler as handler_module
from terrell.viewer.endpoints import MAX_UPLOAD_BYTES
from terrell.viewer.handler import MAX_HEAD_BYTES
from terrell.viewer.server import ViewerServer

CSP = "default-src 'self'; img-src 'self' blob: data:; style-src 'self' 'unsafe-inline'"
STATIC_FILES = {
    "index.html": b"<!doctype html><title>abuse test viewer</title>",
    "a.js": b"export const a = 1;\n",
    "shaders/x.glsl": b"void main() {}\n",
    "style.css": b"body { margin: 0 }\n",
}

#: Seconds any one exchange may take before the test client gives up: far beyond what any answer
#: here needs (milliseconds), and below the server's own IDLE_TIMEOUT_S (60 s), so that a server
#: waiting for bytes it should not wait for shows up as a client timeout.
CLIENT_TIMEOUT_S = 20.0

#: Seconds for the server to get back to a state the test waits for (threads ended, connections
#: closed) on a loaded machine; what it waits for takes milliseconds.
SETTLE_S = 10.0

#: Slack on top of a server deadline before the test calls it missed: thread scheduling on a busy
#: two-core machine (the deadlines themselves are exact to a few milliseconds).
DEADLINE_SLACK_S = 3.0

#: The panorama of most tests: 256×128, so that panorama.bin (262 KB) takes many socket writes
#: (a loopback socket starts with 16 KiB of send buffer) while the whole module stays fast.
PANORAMA_SIZE = (256, 128)


# --- helpers -------------------------------------------------------------------------------------


def head(server, method: str, target: str, headers=(), *, host: str | None = "") -> bytes:
    """A request head as a browser would send it (``host=""``: the server's own address)."""
    lines = [f"{method} {target} HTTP/1.1"]
    if host is not None:
        lines.append(f"Host: {host or f'127.0.0.1:{server.port}'}")
    lines += [f"{k}: {v}" for k, v in headers]
    lines.append("Connection: close")
    return ("\r\n".join(lines) + "\r\n\r\n").encode("latin-1")


def exchange(server, data: bytes, *, method: str = "GET"):
    """(status, headers, body) of the answer to ``data``, sent as it is."""
    with socket.create_connection(("127.0.0.1", server.port), timeout=CLIENT_TIMEOUT_S) as sock:
        sock.sendall(data)
        response = http.client.HTTPResponse(sock, method=method)
        response.begin()
        return response.status, response.headers, response.read()


def request(server, method: str, target: str, *, headers=(), body: bytes = b"", host: str | None = ""):
    if body and not any(k.lower() == "content-length" for k, _ in headers):
        headers = (*headers, ("Content-Length", str(len(body))))
    return exchange(server, head(server, method, target, headers, host=host) + body, method=method)


def get(server, target: str, **kwargs):
    return request(server, "GET", target, **kwargs)


def answer(server, target: str) -> tuple[int, str, bytes]:
    """What a GET of ``target`` is answered: (status, content type, body)."""
    status, headers, body = get(server, target)
    return status, headers["Content-Type"], body


def assert_one_line_error(status: int, headers, body: bytes, expected: int) -> None:
    assert status == expected, (status, body)
    assert headers["Content-Type"] == "text/plain; charset=utf-8"
    assert headers["Content-Security-Policy"] == CSP
    assert body.endswith(b"\n") and body.count(b"\n") == 1 and len(body) > 1, body


def wait_until(predicate, timeout: float = SETTLE_S) -> bool:
    end = time.monotonic() + timeout
    while not predicate():
        if time.monotonic() > end:
            return False
        time.sleep(0.01)
    return True


def encoded(image: np.ndarray, extension: str) -> bytes:
    ok, data = cv2.imencode(extension, image[:, :, ::-1])
    assert ok
    return data.tobytes()


def rss_bytes() -> int:
    """This process's resident set size now (Linux: VmRSS of /proc/self/status)."""
    for line in Path("/proc/self/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1]) * 1024
    raise AssertionError("no VmRSS in /proc/self/status")


def tree(root: Path) -> set[tuple[str, int]]:
    """Every file and directory under ``root`` with its size (directories: -1)."""
    out = set()
    for dirpath, dirnames, filenames in os.walk(root):
        for name in dirnames:
            out.add((os.path.join(dirpath, name), -1))
        for name in filenames:
            path = os.path.join(dirpath, name)
            out.add((path, os.lstat(path).st_size))
    return out


# --- fixtures ------------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def static_dir(tmp_path_factory) -> Path:
    d = tmp_path_factory.mktemp("abuse-static")
    for rel, content in STATIC_FILES.items():
        (d / rel).parent.mkdir(parents=True, exist_ok=True)
        (d / rel).write_bytes(content)
    return d


@pytest.fixture(scope="module")
def panorama() -> terrell.Panorama:
    width, height = PANORAMA_SIZE
    return terrell.Panorama(np.random.default_rng(11).uniform(0.01, 4.0, (height, width, 3)).astype(np.float32))


@pytest.fixture(scope="module")
def server(static_dir, panorama):
    """The module's server: its panorama never changes (tests that upload use their own)."""
    with running(ViewerServer(panorama, static_dir=static_dir, name="abuse")) as s:
        yield s


@pytest.fixture(scope="module")
def big_server(static_dir):
    """A server of a 2560×1280 float panorama: its level 0 is 19.7 MB, more than four times the largest
    loopback send buffer (tcp_wmem's 4 MiB), so a download cut short fails in the server's writes."""
    image = np.random.default_rng(5).uniform(0.0, 2.0, (1280, 2560, 3)).astype(np.float32)
    with running(ViewerServer(terrell.Panorama(image), static_dir=static_dir)) as s:
        yield s


@pytest.fixture()
def upload_server(static_dir, panorama):
    with running(ViewerServer(panorama, static_dir=static_dir)) as s:
        yield s


# --- many clients at once ------------------------------------------------------------------------

#: Concurrent clients of the load test (the issue's number), and for how long they ask.
LOAD_CLIENTS = 64
LOAD_SECONDS = 10.0
#: Answers each client must get at least, one every two seconds: no client is starved. Here each
#: gets about ninety; a server that served them one after another behind a slow one would not.
MIN_ANSWERS_PER_CLIENT = 5


def load_targets(server) -> list[str]:
    return [
        "/",
        "/?beta=0.9&effects=full",
        "/static/a.js",
        "/static/shaders/x.glsl",
        "/static/options.js",
        "/data/site.json",
        "/data/panorama/level-0.bin",  # 197 KB
        "/data/panorama/level-1.bin",
        "/data/tables/primaries/8.bin",
        "/data/tables/dominant-wavelength.bin",
        "/nothing",  # 404
        "/data/site.json?x=1",  # 404
        "/api/upload",  # 405: a GET
    ]


def test_64_concurrent_clients_get_every_answer_right(server, capfd):
    targets = load_targets(server)
    # The answers one client alone gets, which every client must get under load too.
    expected = {target: answer(server, target) for target in targets}
    assert sorted({status for status, _, _ in expected.values()}) == [200, 404, 405]
    capfd.readouterr()

    barrier = threading.Barrier(LOAD_CLIENTS + 1)
    counts = [0] * LOAD_CLIENTS
    failures: list[tuple] = []
    end = [0.0]

    def client(index: int) -> None:
        barrier.wait()
        k = index
        while time.monotonic() < end[0]:
            target = targets[k % len(targets)]
            k += 1
            try:
                got = answer(server, target)
            except (OSError, http.client.HTTPException) as exc:
                failures.append((target, repr(exc)))
                continue
            if got != expected[target]:
                failures.append((target, got[0], got[1], len(got[2])))
            counts[index] += 1

    threads = [threading.Thread(target=client, args=(i,), daemon=True) for i in range(LOAD_CLIENTS)]
    for thread in threads:
        thread.start()
    end[0] = time.monotonic() + LOAD_SECONDS
    barrier.wait()
    for thread in threads:
        thread.join(LOAD_SECONDS + 2 * CLIENT_TIMEOUT_S)
    assert not any(thread.is_alive() for thread in threads)
    assert failures == [], failures[:5]
    assert min(counts) >= MIN_ANSWERS_PER_CLIENT, counts
    assert wait_until(lambda: server.connections == 0)
    assert capfd.readouterr().err == ""


def test_connections_beyond_the_limit_are_answered_503_at_once(server, monkeypatch, capfd):
    # The cap itself is MAX_CONNECTIONS (256); the rule is the same with a small one, read per
    # connection, so that the test holds a handful of sockets rather than hundreds.
    limit = 8
    monkeypatch.setattr(handler_module, "MAX_CONNECTIONS", limit)
    idle = [socket.create_connection(("127.0.0.1", server.port), timeout=CLIENT_TIMEOUT_S) for _ in range(limit)]
    try:
        assert wait_until(lambda: server.connections == limit)
        start = time.monotonic()
        with socket.create_connection(("127.0.0.1", server.port), timeout=CLIENT_TIMEOUT_S) as sock:
            response = http.client.HTTPResponse(sock)
            response.begin()
            assert_one_line_error(response.status, response.headers, response.read(), 503)
            assert response.headers["Retry-After"] == "1"
            assert sock.recv(1) == b""  # and closed
        assert time.monotonic() - start < DEADLINE_SLACK_S  # at once: not after an idle one's deadline
        assert server.connections == limit
        # One slot freed: the next request is answered as usual.
        idle.pop().close()
        assert wait_until(lambda: server.connections == limit - 1)
        assert get(server, "/static/a.js")[2] == STATIC_FILES["a.js"]
    finally:
        for sock in idle:
            sock.close()
    assert wait_until(lambda: server.connections == 0)
    assert capfd.readouterr().err == ""


# --- slow clients --------------------------------------------------------------------------------

#: Slow clients and the bound on a normal request's answer while they dribble (the issue's numbers).
SLOW_CLIENTS = 20
SLOWLORIS_BOUND_S = 1.0
#: Seconds between two bytes of each slow client.
DRIBBLE_S = 0.05


def test_slow_clients_do_not_delay_a_normal_request(server, capfd):
    slow_head = head(server, "GET", "/", [("X-Slow", "z" * 5000)])[:-4]  # never ends
    slow = [socket.create_connection(("127.0.0.1", server.port), timeout=CLIENT_TIMEOUT_S) for _ in range(SLOW_CLIENTS)]
    stop = threading.Event()

    def dribble() -> None:
        position = 0
        while not stop.is_set() and position < len(slow_head):
            for sock in slow:
                sock.send(slow_head[position : position + 1])
            position += 1
            stop.wait(DRIBBLE_S)

    thread = threading.Thread(target=dribble, daemon=True)
    thread.start()
    expected = answer(server, "/data/site.json")
    try:
        assert wait_until(lambda: server.connections >= SLOW_CLIENTS)
        for _ in range(5):
            start = time.monotonic()
            got = answer(server, "/data/site.json")
            elapsed = time.monotonic() - start
            assert got == expected
            assert elapsed < SLOWLORIS_BOUND_S, elapsed
            time.sleep(0.1)
        # The slow ones are still there, still unanswered: they held their threads, not the server.
        assert server.connections >= SLOW_CLIENTS
    finally:
        stop.set()
        thread.join(5)
        for sock in slow:
            sock.close()
    assert wait_until(lambda: server.connections == 0)
    assert capfd.readouterr().err == ""


#: The head deadline these tests set instead of HEADER_TIMEOUT_S (10 s), to see it pass quickly.
SHORT_HEADER_TIMEOUT_S = 1.0


def test_a_head_sent_a_byte_at_a_time_is_cut_off_at_its_deadline(server, monkeypatch, capfd):
    monkeypatch.setattr(handler_module, "HEADER_TIMEOUT_S", SHORT_HEADER_TIMEOUT_S)
    data = head(server, "GET", "/", [("X-Slow", "z" * 200)])
    with socket.create_connection(("127.0.0.1", server.port), timeout=CLIENT_TIMEOUT_S) as sock:
        start = time.monotonic()
        # A byte every 0.1 s: each read waits a fraction of IDLE_TIMEOUT_S, yet the head would take
        # 24 s in all. The server answers when its deadline for the whole head has passed.
        for position in range(len(data)):
            sock.send(data[position : position + 1])
            if select.select([sock], [], [], 0.1)[0]:
                break
        response = http.client.HTTPResponse(sock)
        response.begin()
        elapsed = time.monotonic() - start
        assert_one_line_error(response.status, response.headers, response.read(), 408)
    assert SHORT_HEADER_TIMEOUT_S - 0.05 <= elapsed <= SHORT_HEADER_TIMEOUT_S + DEADLINE_SLACK_S, elapsed
    # A connection that sends nothing at all is closed at the deadline without an answer.
    with socket.create_connection(("127.0.0.1", server.port), timeout=CLIENT_TIMEOUT_S) as sock:
        start = time.monotonic()
        assert sock.recv(1024) == b""
        elapsed = time.monotonic() - start
    assert SHORT_HEADER_TIMEOUT_S - 0.05 <= elapsed <= SHORT_HEADER_TIMEOUT_S + DEADLINE_SLACK_S, elapsed
    assert wait_until(lambda: server.connections == 0)
    assert capfd.readouterr().err == ""


# --- clients that go away ------------------------------------------------------------------------


def test_a_client_leaving_mid_download_does_no_harm(big_server, capfd):
    s = big_server
    target = "/data/panorama/level-0.bin"
    expected = s.site.data_file(target[1:])
    assert len(expected) > 3 * 4194304  # Linux's largest send buffer by default (tcp_wmem)
    data = head(s, "GET", target)
    for how in ("close after 64 KiB", "reset after 64 KiB", "close before reading") * 3:
        sock = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 16384)  # the server's writes soon wait on us
        sock.settimeout(CLIENT_TIMEOUT_S)
        sock.connect(("127.0.0.1", s.port))
        sock.sendall(data)
        if how != "close before reading":
            got = 0
            while got < 65536:
                chunk = sock.recv(65536)
                assert chunk, "the server ended the download early"
                got += len(chunk)
        if how.startswith("reset"):
            sock.setsockopt(socket.SOL_SOCKET, socket.SO_LINGER, struct.pack("ii", 1, 0))  # RST, no FIN
        sock.close()
    # Every writer met the broken connection and ended (none waits out IDLE_TIMEOUT_S), quietly.
    assert wait_until(lambda: s.connections == 0)
    status, headers, body = get(s, target)
    assert status == 200 and headers["Content-Type"] == "application/octet-stream"
    assert body == expected
    assert capfd.readouterr().err == ""


#: The idle timeout the next test sets instead of IDLE_TIMEOUT_S (60 s).
SHORT_IDLE_TIMEOUT_S = 1.0


def test_a_client_that_stops_reading_is_dropped_after_the_idle_timeout(big_server, monkeypatch, capfd):
    monkeypatch.setattr(handler_module, "IDLE_TIMEOUT_S", SHORT_IDLE_TIMEOUT_S)
    s = big_server
    sock = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
    sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, 16384)
    try:
        sock.connect(("127.0.0.1", s.port))
        start = time.monotonic()
        sock.sendall(head(s, "GET", "/data/panorama/level-0.bin"))
        # We read nothing and keep the connection open: the server's writes stall, then give up.
        assert wait_until(lambda: s.connections == 1)
        assert wait_until(lambda: s.connections == 0, SHORT_IDLE_TIMEOUT_S + DEADLINE_SLACK_S)
        assert time.monotonic() - start >= SHORT_IDLE_TIMEOUT_S - 0.05
    finally:
        sock.close()
    assert get(s, "/static/a.js")[2] == STATIC_FILES["a.js"]
    assert capfd.readouterr().err == ""


# --- uploads: size and length --------------------------------------------------------------------


@pytest.mark.parametrize(
    "length", [str(MAX_UPLOAD_BYTES + 1), str(10**30), "9" * 5000, "0" * 40 + str(MAX_UPLOAD_BYTES + 1)]
)
def test_an_oversize_upload_is_refused_before_its_body_is_read(upload_server, capfd, length):
    s = upload_server
    with socket.create_connection(("127.0.0.1", s.port), timeout=CLIENT_TIMEOUT_S) as sock:
        # The headers only: not one byte of the body is ever sent. A server that read the body before
        # answering would wait for it (IDLE_TIMEOUT_S, 60 s) and this client would time out first.
        start = time.monotonic()
        sock.sendall(head(s, "POST", "/api/upload", [("X-Filename", "huge.png"), ("Content-Length", length)]))
        response = http.client.HTTPResponse(sock, method="POST")
        response.begin()
        body = response.read()
        elapsed = time.monotonic() - start
        assert_one_line_error(response.status, response.headers, body, 413)
        assert body == f"upload too large: at most {MAX_UPLOAD_BYTES} bytes\n".encode()
        assert sock.recv(1) == b""  # the server has closed its side
    assert elapsed < DEADLINE_SLACK_S
    assert not [p for p in s.site.data_paths() if p.startswith("data/uploads/")]  # nothing was added
    assert capfd.readouterr().err == ""


@pytest.mark.parametrize(
    "headers, status",
    [
        ([], 411),
        ([("Transfer-Encoding", "chunked")], 411),
        ([("Transfer-Encoding", "chunked"), ("Content-Length", "10")], 411),
        ([("Transfer-Encoding", "gzip"), ("Content-Length", "10")], 411),
        ([("Content-Length", "")], 400),
        ([("Content-Length", "abc")], 400),
        ([("Content-Length", "-1")], 400),
        ([("Content-Length", "+5")], 400),
        ([("Content-Length", "1e3")], 400),
        ([("Content-Length", "0x10")], 400),
        ([("Content-Length", "1.0")], 400),
        ([("Content-Length", "1 2")], 400),
        ([("Content-Length", "5, 5")], 400),
        ([("Content-Length", "\xb2")], 400),  # "²": a digit to str.isdigit, not to int()
        ([("Content-Length", "5"), ("Content-Length", "5")], 400),
        ([("Content-Length", "5"), ("Content-Length", "6")], 400),
    ],
    ids=lambda v: repr(v) if isinstance(v, list) else str(v),
)
def test_an_upload_without_one_valid_length_is_refused(upload_server, capfd, headers, status):
    data = head(upload_server, "POST", "/api/upload", [("X-Filename", "a.png"), *headers])
    assert_one_line_error(*exchange(upload_server, data, method="POST"), status)
    assert capfd.readouterr().err == ""


# --- malformed requests --------------------------------------------------------------------------


def malformed_cases() -> list[tuple[str, bytes, int]]:
    host = b"Host: 127.0.0.1:{port}\r\n"
    end = b"Connection: close\r\n\r\n"
    long_line = b"X-Long: " + b"a" * 70_000 + b"\r\n"  # beyond http.client's 64 KiB a line
    many = b"".join(b"X-%d: y\r\n" % i for i in range(150))  # beyond http.client's 100 headers
    # Legal lines, few enough, together beyond MAX_HEAD_BYTES.
    bulky = b"".join(b"X-%d: %s\r\n" % (i, b"b" * 2000) for i in range(MAX_HEAD_BYTES // 2000 + 2))
    noise = bytes(np.random.default_rng(3).integers(0, 256, 300, dtype=np.uint8)).replace(b"\n", b"")
    return [
        ("garbage line", b"hello\r\n" + host + end, 400),
        ("binary garbage", noise + b"\r\n\r\n", 400),
        ("empty request line", b"\r\n" + host + end, 400),
        ("four words", b"GET / / HTTP/1.1\r\n" + host + end, 400),
        ("HTTP/0.9 two words", b"GET /\r\n" + host + end, 400),
        ("HTTP/0.9", b"GET / HTTP/0.9\r\n" + host + end, 400),
        ("bad version", b"GET / HTTP/1.x\r\n" + host + end, 400),
        ("three-part version", b"GET / HTTP/1.1.1\r\n" + host + end, 400),
        ("two-digit version", b"GET / HTTP/11.1\r\n" + host + end, 400),
        ("lower-case version", b"GET / http/1.1\r\n" + host + end, 400),
        ("HTTP/2 in text", b"GET / HTTP/2.0\r\n" + host + end, 505),
        ("two spaces", b"GET  / HTTP/1.1\r\n" + host + end, 400),
        ("tab for space", b"GET\t/ HTTP/1.1\r\n" + host + end, 400),
        ("NUL in method", b"G\x00T / HTTP/1.1\r\n" + host + end, 400),
        ("method not a token", b"GE(T / HTTP/1.1\r\n" + host + end, 400),
        ("header without colon", b"GET / HTTP/1.1\r\n" + host + b"NoColonHere\r\n" + end, 400),
        ("first header without colon", b"GET / HTTP/1.1\r\nNoColonHere\r\n" + host + end, 400),
        ("space before colon", b"GET / HTTP/1.1\r\n" + host + b"X-A : b\r\n" + end, 400),
        ("empty header name", b"GET / HTTP/1.1\r\n" + host + b": b\r\n" + end, 400),
        ("name not a token", b"GET / HTTP/1.1\r\n" + host + b"X(A): b\r\n" + end, 400),
        ("folded header", b"GET / HTTP/1.1\r\n" + host + b"X-A: b\r\n c\r\n" + end, 400),
        ("From line", b"GET / HTTP/1.1\r\nFrom x\r\n" + host + end, 400),
        ("NUL in header value", b"GET / HTTP/1.1\r\n" + host + b"X-A: b\x00c\r\n" + end, 400),
        ("NUL in header name", b"GET / HTTP/1.1\r\n" + host + b"X\x00A: b\r\n" + end, 400),
        ("DEL in header value", b"GET / HTTP/1.1\r\n" + host + b"X-A: b\x7fc\r\n" + end, 400),
        ("bare CR in header value", b"GET / HTTP/1.1\r\n" + host + b"X-A: b\rc\r\n" + end, 400),
        ("escape in header value", b"GET / HTTP/1.1\r\n" + host + b"X-A: \x1b[31m\r\n" + end, 400),
        ("oversized header line", b"GET / HTTP/1.1\r\n" + host + long_line + end, 431),
        ("too many headers", b"GET / HTTP/1.1\r\n" + host + many + end, 431),
        ("head beyond MAX_HEAD_BYTES", b"GET / HTTP/1.1\r\n" + host + bulky + end, 431),
        ("request line beyond 64 KiB", b"GET /" + b"a" * 70_000 + b" HTTP/1.1\r\n" + host + end, 414),
        # Not malformed: a NUL or control byte inside the target only names nothing.
        ("NUL in target", b"GET /static/a.js\x00 HTTP/1.1\r\n" + host + end, 404),
        ("control byte in target", b"GET /\x01 HTTP/1.1\r\n" + host + end, 404),
    ]


@pytest.mark.parametrize(
    "data, status", [case[1:] for case in malformed_cases()], ids=[case[0] for case in malformed_cases()]
)
def test_a_malformed_request_is_a_one_line_error(server, capfd, data, status):
    data = data.replace(b"{port}", str(server.port).encode())
    assert_one_line_error(*exchange(server, data), status)
    assert get(server, "/static/a.js")[2] == STATIC_FILES["a.js"]
    assert capfd.readouterr().err == ""


def test_an_obsolete_but_plain_request_still_works(server):
    # What the strict parsing keeps: HTTP/1.0, no Connection header, a bare LF, a tab in a value,
    # Latin-1 text in a value (obs-text), an empty value.
    data = f"GET /static/a.js HTTP/1.0\nHost: 127.0.0.1:{server.port}\nX-A:\tb\xe9\nX-B:\n\n".encode("latin-1")
    status, headers, body = exchange(server, data)
    assert (status, body) == (200, STATIC_FILES["a.js"])


# --- memory --------------------------------------------------------------------------------------

#: Requests of the memory test, after a warm-up of a fifth as many.
MEMORY_REQUESTS = 1000
#: Most the process's resident memory may grow over those requests (measured here: -1 to +2.5 MiB,
#: the allocator's noise). A leak would show far above it: the mix asks for panorama.bin (262 KB)
#: every 13th request, so keeping those bodies would take 20 MB; a handler thread left alive per
#: request would keep tens of KB of stack each, tens of MB (the thread count is checked too).
MEMORY_GROWTH_BOUND = 8 << 20


def test_memory_stays_bounded_over_1000_requests(upload_server, capfd):
    s = upload_server
    small = encoded(np.random.default_rng(2).integers(0, 256, (16, 32, 3), dtype=np.uint8), ".png")
    upload = [("X-Filename", "small.png")]
    oversize = [("X-Filename", "huge.png"), ("Content-Length", str(MAX_UPLOAD_BYTES + 1))]
    malformed = b"hello\r\n\r\n"
    kinds = [
        lambda: get(s, "/"),
        lambda: get(s, "/static/a.js"),
        lambda: get(s, "/static/options.js"),
        lambda: get(s, "/data/site.json"),
        lambda: get(s, "/data/panorama/level-0.bin"),
        lambda: get(s, "/data/tables/primaries/8.bin"),
        lambda: get(s, "/data/tables/dominant-wavelength.bin"),
        lambda: get(s, "/nothing"),
        lambda: get(s, "/", host="evil.com"),
        lambda: exchange(s, malformed),
        lambda: request(s, "POST", "/api/upload", headers=upload, body=small),
        lambda: request(s, "POST", "/api/upload", headers=upload, body=small[:100]),
        lambda: exchange(s, head(s, "POST", "/api/upload", oversize), method="POST"),
    ]
    expected = [200, 200, 200, 200, 200, 200, 200, 404, 403, 400, 200, 400, 413]

    def run(count: int) -> None:
        for k in range(count):
            status = kinds[k % len(kinds)]()[0]
            assert status == expected[k % len(kinds)], (k % len(kinds), status)

    run(MEMORY_REQUESTS // 5)
    assert wait_until(lambda: s.connections == 0)
    threads = threading.active_count()  # perhaps with a handler thread at its very end
    gc.collect()
    before = rss_bytes()
    run(MEMORY_REQUESTS)
    assert wait_until(lambda: s.connections == 0)
    gc.collect()
    growth = rss_bytes() - before
    assert growth < MEMORY_GROWTH_BOUND, f"{growth / 2**20:.1f} MiB"
    assert wait_until(lambda: threading.active_count() <= threads)  # no thread left behind
    # Only the last two uploads are held, however many were sent.
    assert s._next_id > MEMORY_REQUESTS // len(kinds) and len(s._uploads) == 2
    assert (
        len([p for p in s.site.data_paths() if p.startswith("data/uploads/")]) == 2 * 5
    )  # two panoramas of 32×16: 5 levels each
    assert capfd.readouterr().err == ""


# --- fuzzing -------------------------------------------------------------------------------------

#: Hypothesis settings of the fuzz tests: the same cases on every run (derandomize, no example
#: database), a bounded count, and a deadline per case far beyond the milliseconds a case takes.
FUZZ = dict(
    derandomize=True, database=None, deadline=timedelta(seconds=5), suppress_health_check=[HealthCheck.too_slow]
)

any_text = st.text(st.characters(codec="utf-8", exclude_categories=("Cs",)), max_size=24)
#: Real names of the module server's files, which the fuzzer bends: other cases, percent-escapes of
#: plain letters, dots, slashes, NULs, suffixes and queries.
REAL_TARGETS = (
    "/data/site.json",
    "/data/panorama/level-0.bin",
    "/data/panorama/level-7.bin",
    "/data/tables/primaries/8.bin",
    "/data/tables/sigmoid/0.bin",
    "/data/tables/dominant-wavelength.bin",
    "/data/sky.json",
    "/static/a.js",
    "/static/options.js",
)
bends = st.sampled_from([
    lambda t: t, lambda t: t.upper(), lambda t: t.replace("a", "%61", 1), lambda t: t.replace("/", "//", 1),
    lambda t: t.replace("/data/", "/data/./"), lambda t: t.replace("/data/", "/data/x/../"), lambda t: t + "/",
    lambda t: t + "%00", lambda t: t.replace(".", "%2e"), lambda t: t[:-1], lambda t: t.replace("/", "%2f", 2),
])  # fmt: skip
targets = st.one_of(
    st.tuples(st.sampled_from(REAL_TARGETS), bends).map(lambda tb: tb[1](tb[0])),
    st.tuples(st.sampled_from(REAL_TARGETS), any_text).map(
        lambda ta: ta[0] + "?" + urllib.parse.quote(ta[1], safe="%&=+;/?:@!$'()*,")
    ),
    st.tuples(st.sampled_from(["/data/", "/data/tables/", "/data/uploads/", "/static/"]), any_text).map(
        lambda pa: pa[0] + urllib.parse.quote(pa[1], safe="%/.")
    ),
)


def test_fuzzed_targets_get_proper_answers(server, capfd):
    # A target is a file's exact name, answered with its very bytes, or it is nothing: 404, one line.
    exact = {target: get(server, target)[2] for target in REAL_TARGETS}
    seen: dict[int, int] = {}

    @settings(max_examples=150, **FUZZ)
    @given(target=targets)
    @example(target="/data/tables/primaries/8.bin?")
    @example(target="/data/%2e%2e/static/a.js")
    def check(target: str) -> None:
        status, headers, body = get(server, target)
        if status == 200:
            assert target in exact and body == exact[target], target
        else:
            assert status == 404, (target, status, body)
            assert_one_line_error(status, headers, body, status)
        seen[status] = seen.get(status, 0) + 1

    check()
    assert {200, 404} <= set(seen), seen
    assert get(server, "/static/a.js")[2] == STATIC_FILES["a.js"]
    assert server.connections == 0 or wait_until(lambda: server.connections == 0)
    assert capfd.readouterr().err == ""


def flipped(data: bytes, bits: list[int]) -> bytes:
    out = bytearray(data)
    for bit in bits:
        out[(bit // 8) % len(out)] ^= 1 << (bit % 8)
    return bytes(out)


@pytest.fixture(scope="module")
def sample_images() -> dict[str, bytes]:
    """Small 2:1 PNG and JPEG files made with OpenCV, the fuzzer's seeds."""
    rng = np.random.default_rng(9)
    smooth = cv2.resize(rng.integers(0, 256, (4, 8, 3), dtype=np.uint8), (32, 16), interpolation=cv2.INTER_LINEAR)
    return {".png": encoded(smooth, ".png"), ".jpg": encoded(smooth, ".jpg")}


upload_names = st.sampled_from([".png", ".jpg", ".jpeg", ".tif", ".exr", ".hdr"]).flatmap(
    lambda ext: st.sampled_from(
        [f"a{ext}", f"../../escape{ext}", f"/etc/x{ext}", f"..\\..\\x{ext}", f"%2e%2e%2fx{ext}"]
    )
) | any_text.map(urllib.parse.quote)


def test_fuzzed_uploads_get_proper_answers_and_write_only_a_temp_dir(
    upload_server, sample_images, capfd, monkeypatch, tmp_path, tmp_path_factory
):
    s = upload_server
    system_temp = Path(tempfile.gettempdir())
    scratch = tmp_path / "scratch"  # the only place uploads may be written
    scratch.mkdir()
    (tmp_path / "cwd").mkdir()
    monkeypatch.setattr(tempfile, "tempdir", str(scratch))
    monkeypatch.chdir(tmp_path / "cwd")
    system_before = {p.name for p in system_temp.glob("terrell-upload-*")}
    before = tree(tmp_path_factory.getbasetemp())
    seen: dict[int, int] = {}

    bodies = st.one_of(
        st.binary(max_size=2048),
        st.sampled_from(sorted(sample_images)).flatmap(
            lambda ext: st.tuples(st.just(ext), st.integers(0, len(sample_images[ext]))).map(
                lambda t: sample_images[t[0]][: t[1]]
            )
        ),
        st.sampled_from(sorted(sample_images)).flatmap(
            lambda ext: st.lists(st.integers(0, 8 * len(sample_images[ext]) - 1), min_size=1, max_size=3).map(
                lambda bits: flipped(sample_images[ext], bits)
            )
        ),
    )

    @settings(max_examples=100, **FUZZ)
    @given(body=bodies, name=upload_names)
    def check(body: bytes, name: str) -> None:
        headers = [("X-Filename", name), ("Content-Length", str(len(body)))]
        status, response_headers, reply = request(s, "POST", "/api/upload", headers=headers, body=body)
        if status == 200:
            description = json.loads(reply)
            assert description["width"] == 2 * description["height"]
            assert get(s, "/" + description["levels"][0]["url"])[0] == 200
        else:
            assert 400 <= status < 500, (status, reply)
            assert_one_line_error(status, response_headers, reply, status)
            assert b"terrell-upload" not in reply and str(scratch).encode() not in reply
        seen[status] = seen.get(status, 0) + 1

    check()
    assert {200, 400} <= set(seen), seen
    assert list(scratch.iterdir()) == []  # every upload's temporary directory is gone
    assert tree(tmp_path_factory.getbasetemp()) == before  # and nothing else was written
    assert {p.name for p in system_temp.glob("terrell-upload-*")} == system_before
    assert get(s, "/static/a.js")[2] == STATIC_FILES["a.js"]
    err = capfd.readouterr().err
    # C decoders may warn about the broken files (libpng, libjpeg); no Python traceback, no line of
    # the server's own about an error it did not expect.
    assert "Traceback" not in err and "terrell viewer:" not in err, err[-2000:]
