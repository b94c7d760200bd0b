"""Servers on loopback for the tests, served from a thread while a ``with`` block lasts: a viewer
server, and a plain static file host (what a teacher's web space or ``python -m http.server`` is)."""

from __future__ import annotations

import contextlib
import functools
import http.server
import os
import threading
from collections.abc import Iterator

from terrell.viewer.server import ViewerServer

#: How often the serving thread looks for a shutdown (s): short, so every test's server stops at once.
POLL_S = 0.02


@contextlib.contextmanager
def running(server: ViewerServer) -> Iterator[ViewerServer]:
    """``server`` answering in a daemon thread for the block; shut down and joined after it."""
    thread = threading.Thread(
        target=server.serve_forever, args=(POLL_S,), name=f"terrell-viewer-{server.port}", daemon=True
    )
    thread.start()
    try:
        yield server
    finally:
        server.shutdown()
        thread.join(5)
        assert not thread.is_alive()


class StaticHost(http.server.ThreadingHTTPServer):
    """A static file host of ``root`` on 127.0.0.1 (the standard library's, quiet): it serves files
    and nothing else, and records every path it was asked for (:attr:`requested`)."""

    daemon_threads = True

    def __init__(self, root: str | os.PathLike[str]) -> None:
        self.requested: list[str] = []
        handler = functools.partial(_QuietHandler, directory=os.fspath(root))
        super().__init__(("127.0.0.1", 0), handler)
        self.url = f"http://127.0.0.1:{self.server_address[1]}/"


class _QuietHandler(http.server.SimpleHTTPRequestHandler):
    def log_message(self, format: str, *args) -> None:  # noqa: A002 - the base class's name
        pass

    def send_head(self):
        self.server.requested.append(self.path)
        return super().send_head()


@contextlib.contextmanager
def hosting(root: str | os.PathLike[str]) -> Iterator[StaticHost]:
    """A :class:`StaticHost` of ``root`` answering in a daemon thread for the block."""
    host = StaticHost(root)
    thread = threading.Thread(target=host.serve_forever, args=(POLL_S,), name="static-host", daemon=True)
    thread.start()
    try:
        yield host
    finally:
        host.shutdown()
        host.server_close()
        thread.join(5)
