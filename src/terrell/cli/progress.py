"""A heartbeat for long steps of the command line: no command is silent for more than 2 s.

Compiling the render loop on the first run after installing, reading a large panorama or rendering a
large view can each take many seconds. :func:`heartbeat` wraps such a step: if it is still running
after :data:`HEARTBEAT_S`, a line on stderr says what is going on, for how long so far and about how
long it takes, and another follows every :data:`HEARTBEAT_S` until the step ends. Steps that finish
sooner print nothing. As other progress displays do, it speaks only to a terminal (stderr a TTY), not
to a pipe or a log, unless ``TERRELL_PROGRESS=1`` asks for it there too (0 silences it everywhere).
"""

from __future__ import annotations

import contextlib
import os
import sys
import threading
import time
from collections.abc import Iterator

__all__ = ["HEARTBEAT_S", "COMPILE_ESTIMATE", "heartbeat"]

#: Longest silence allowed on the terminal, in seconds.
HEARTBEAT_S = 2.0

#: What the first run after installing costs, for the messages (measured on 2 cores: see the README's
#: cold-start table).
COMPILE_ESTIMATE = "the first run after installing compiles the render loop, about 30 s"


@contextlib.contextmanager
def heartbeat(what: str, note: str = "") -> Iterator[None]:
    """Print ``what… N s (note)`` to stderr every :data:`HEARTBEAT_S` while the block runs longer."""
    if not _wanted():
        yield
        return
    done = threading.Event()
    start = time.perf_counter()

    def beat() -> None:
        while not done.wait(HEARTBEAT_S):
            elapsed = time.perf_counter() - start
            detail = f" ({note})" if note else ""
            print(f"{what}… {elapsed:.0f} s{detail}", file=sys.stderr, flush=True)

    thread = threading.Thread(target=beat, name="terrell-heartbeat", daemon=True)
    thread.start()
    try:
        yield
    finally:
        done.set()
        thread.join()


def _wanted() -> bool:
    """Whether heartbeats are printed: ``TERRELL_PROGRESS`` if set, else whether stderr is a terminal."""
    setting = os.environ.get("TERRELL_PROGRESS", "")
    if setting in ("0", "1"):
        return setting == "1"
    return sys.stderr.isatty()
