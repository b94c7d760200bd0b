"""A heartbeat for the command line: no command is silent for more than 2 s.

Compiling the render loop on the first run after installing, reading a large panorama or rendering a
large view can each take many seconds. :func:`heartbeat` wraps a command: while it runs, a line on
stderr says every :data:`HEARTBEAT_S` which step is going on, for how long so far, and about how long
it takes where that is known (:meth:`Heartbeat.step` names the steps). The first line comes
:data:`FIRST_BEAT_S` after the command starts, which leaves the interpreter's start and the imports
before it within the 2 s. As other progress displays do, it speaks only to a terminal (stderr a TTY),
not to a pipe or a log, unless ``TERRELL_PROGRESS=1`` asks for it there too (0 silences it everywhere).
"""

from __future__ import annotations

import contextlib
import os
import sys
import threading
import time
from collections.abc import Iterator

__all__ = ["HEARTBEAT_S", "FIRST_BEAT_S", "COMPILE_ESTIMATE", "Heartbeat", "heartbeat"]

#: Seconds between two lines while a step runs: a quarter under the 2 s of silence allowed, for the
#: beat's own delays (its thread waits for the interpreter, which numba's compiler holds in steps).
HEARTBEAT_S = 1.5

#: When the first line comes, in seconds after the command's code starts: Python's start and terrell's
#: imports (numba, OpenCV) take about another second before that.
FIRST_BEAT_S = 0.75

#: What the first run after installing costs, for the messages (measured on 2 cores: see the README's
#: cold-start table).
COMPILE_ESTIMATE = "the first run after installing compiles the render loop: about 15 s, and 9 s more for colour"


class Heartbeat:
    """The current step of a command, which the heartbeat's lines name."""

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self._what = "starting"
        self._note = ""
        self._since = time.perf_counter()

    def step(self, what: str, note: str = "") -> None:
        """Start a step: ``what`` is going on (``note``: e.g. how long it takes)."""
        with self._lock:
            self._what, self._note, self._since = what, note, time.perf_counter()

    def line(self) -> str:
        """The line that describes the step now."""
        with self._lock:
            detail = f" ({self._note})" if self._note else ""
            return f"{self._what}… {time.perf_counter() - self._since:.0f} s{detail}"


@contextlib.contextmanager
def heartbeat() -> Iterator[Heartbeat]:
    """Run the block with a heartbeat on stderr (if wanted: see the module); yields its
    :class:`Heartbeat`, whose steps the lines name."""
    beat = Heartbeat()
    if not _wanted():
        yield beat
        return
    done = threading.Event()

    def run() -> None:
        wait = FIRST_BEAT_S
        while not done.wait(wait):
            try:
                print(beat.line(), file=sys.stderr, flush=True)
            except (OSError, ValueError):
                # stderr swapped or closed under us (a native decoder's output capture ending just
                # then, terrell.io._native): this beat is lost, the next one goes out.
                pass
            wait = HEARTBEAT_S

    thread = threading.Thread(target=run, name="terrell-heartbeat", daemon=True)
    thread.start()
    try:
        yield beat
    finally:
        done.set()
        thread.join()


def _wanted() -> bool:
    """Whether heartbeats are printed: ``TERRELL_PROGRESS`` if set, else whether stderr is a terminal."""
    setting = os.environ.get("TERRELL_PROGRESS", "")
    if setting in ("0", "1"):
        return setting == "1"
    return sys.stderr.isatty()
