"""A viewer server on loopback for the tests: served from a thread while a ``with`` block lasts."""

from __future__ import annotations

import contextlib
import threading
from collections.abc import Iterator

from terrell.viewer.server import ViewerServer

#: How often the serving thread looks for a shutdown (s): short, so every test's server stops at once.
POLL_S = 0.02


@contextlib.contextmanager
def running(server: ViewerServer) -> Iterator[ViewerServer]:
    """``server`` answering in a daemon thread for the block; shut down and joined after it."""
    thread = threading.Thread(target=server.serve_forever, args=(POLL_S,), name=f"terrell-viewer-{server.port}", daemon=True)
    thread.start()
    try:
        yield server
    finally:
        server.shutdown()
        thread.join(5)
        assert not thread.is_alive()
