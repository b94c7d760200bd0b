"""The render loops' compile cache: compiling the colour loop in a second process while the first image
compiles (issue 27, "the first minute"); :mod:`terrell.render.warm` compiles them ahead of need.

numba compiles a loop at its first call and caches it on disk (``cache=True``). After installing,
the first geometry view compiles :data:`~terrell.render.loop.render_kernel` (~13 s on 2 cores) and
the first colour view :data:`~terrell.render.loop.render_colour_kernel` (~11 s more). Compiling is
one thread; the render itself is short. So when a process is about to compile the geometry loop on an
empty cache it starts ``python -m terrell.render.warm colour`` beside it: a second process (niced)
that compiles the colour loop, then the sigmoid's table builder and the geometry loop with the
magnification filters, on the spare core into the same cache, where the first colour (or bicubic,
lanczos) view then finds them. A process that needs one of those loops while that compile is still
running waits for it rather than compiling the same loop twice (the command line's heartbeat goes
on naming the step it is in). ``TERRELL_BACKGROUND_COMPILE=0`` turns the background compile off;
``make test`` compiles every loop first with ``python -m terrell.render.warm all``.

References: docs/design.md §7 (measuring the first minute).
"""

from __future__ import annotations

import contextlib
import hashlib
import os
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

from terrell.render.loop import MAGNIFYING_KERNELS, render_colour_kernel, render_kernel

__all__ = ["BACKGROUND_ENV", "NICE_ENV", "WARM_FAMILIES", "before_first_call", "is_cached", "compile_lock", "spawn"]

#: Environment variable that turns the background compile off when set to 0.
BACKGROUND_ENV = "TERRELL_BACKGROUND_COMPILE"
#: What ``python -m terrell.render.warm FAMILY`` compiles: each family's first views.
WARM_FAMILIES = ("geometry", "colour", "planck")
#: Longest wait (s) for a background compile before compiling in this process after all (a compile
#: takes ~10 s on 2 cores; a stuck or slow one must not hold a render up for ever).
_WAIT_LIMIT_S = 120.0
#: How often (s) a waiting process looks again.
_POLL_S = 0.25
#: Niceness of a background compile: the render in front, whose threads want both cores, goes first.
_BACKGROUND_NICE = 5
#: Set in a background compile's environment: the niceness it takes at its start.
NICE_ENV = "TERRELL_COMPILE_NICE"

#: What the background compile (family "colour", terrell.render.warm) compiles, in its order: the
#: first colour view's loop, then the first bicubic or lanczos view's (the sigmoid's table builder
#: between them is no loop of its own).
_BACKGROUND_KERNELS = (render_colour_kernel, MAGNIFYING_KERNELS[render_kernel])

_seen: set[int] = set()
#: The background compile this process started (kept, so that it is not reaped while it runs).
_background: subprocess.Popen | None = None


def is_cached(kernel) -> bool:
    """Whether numba's cache holds ``kernel`` compiled from the current source (its index is there
    and not stale). Unknown (numba's cache internals moved) counts as cached: nothing is started."""
    try:
        return bool(kernel._cache._cache_file._load_index())
    except Exception:  # noqa: BLE001 - private numba API: any change means "don't know"
        return True


def before_first_call(kernel) -> None:
    """Called by the renderer before it runs ``kernel``; the first time in a process, on an empty
    cache: the geometry loop starts the colour loop's compile beside it (and after it the magnifying
    geometry loop's), and each of those waits for that compile if it is running."""
    if id(kernel) in _seen:
        return
    _seen.add(id(kernel))
    if kernel is render_kernel and not is_cached(kernel):
        if os.environ.get(BACKGROUND_ENV, "1") != "0" and not is_cached(render_colour_kernel):
            _start_background("colour")
    elif kernel in _BACKGROUND_KERNELS and not is_cached(kernel):
        _wait_for("colour", lambda: is_cached(kernel))


@contextlib.contextmanager
def compile_lock(family: str):
    """Hold the lock file of ``family`` (this process's pid) while the block runs."""
    path = _lock_path(family)
    temporary = path.with_suffix(f".{os.getpid()}.tmp")
    temporary.write_text(str(os.getpid()))
    os.replace(temporary, path)
    try:
        yield
    finally:
        with contextlib.suppress(OSError):
            if path.read_text() == str(os.getpid()):
                path.unlink()


def spawn(family: str, *, nice: int = 0) -> subprocess.Popen:
    """``python -m terrell.render.warm FAMILY`` as a process of its own (its own session: it outlives
    this one, and a Ctrl-C here does not interrupt its write to the cache), silent, starting no
    background compile of its own."""
    environment = dict(os.environ, **{BACKGROUND_ENV: "0"})
    if nice:
        environment[NICE_ENV] = str(nice)
    return subprocess.Popen(
        [sys.executable, "-m", "terrell.render.warm", family], env=environment,
        stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True,
    )  # fmt: skip


# --- private helpers --------------------------------------------------------------------------------


def _lock_path(family: str) -> Path:
    """The file that says a compile of ``family`` is running: one per cache (numba's cache folder,
    or the package's own) and family, in the temporary folder."""
    cache = os.environ.get("NUMBA_CACHE_DIR", "") + "|" + str(Path(__file__).resolve().parent)
    digest = hashlib.sha256(cache.encode()).hexdigest()[:16]
    return Path(tempfile.gettempdir()) / f"terrell-compile-{family}-{digest}.pid"


def _running(family: str) -> bool:
    """Whether another process holds the lock of ``family`` and is alive."""
    try:
        pid = int(_lock_path(family).read_text())
        if pid == os.getpid():
            return False
        if _background is not None and _background.pid == pid:
            # This process's own child: once it exits it stays a zombie (alive to a signal) until reaped.
            return _background.poll() is None
        os.kill(pid, 0)
    except (OSError, ValueError):
        return False
    return True


def _start_background(family: str) -> None:
    """Start the compile of ``family`` beside this process unless one is running already."""
    global _background
    if _running(family):
        return
    with contextlib.suppress(OSError):
        _background = spawn(family, nice=_BACKGROUND_NICE)


def _wait_for(family: str, done: Callable[[], bool]) -> None:
    """Wait while the compile of ``family`` runs in another process, until ``done()`` or the limit."""
    started = time.perf_counter()
    while _running(family) and not done() and time.perf_counter() - started < _WAIT_LIMIT_S:
        time.sleep(_POLL_S)
