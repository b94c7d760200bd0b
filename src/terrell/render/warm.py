"""Compiling the render loops ahead of need: ``python -m terrell.render.warm FAMILY …`` (issue 27, "the
first minute").

``python -m terrell.render.warm all`` (or a list of families) compiles every loop the renders use,
each family in a process of its own, at once, with a line every 1.5 s: ``make test`` runs it first,
since the test workers would otherwise each compile the same loops at the same time. One family in
one process is what :mod:`terrell.render.compile_cache` starts beside the first image's compile.

References: docs/design.md §7 (measuring the first minute).
"""

from __future__ import annotations

import contextlib
import os
import sys
import time
from typing import Any

import numpy as np

from terrell.render.compile_cache import NICE_ENV, WARM_FAMILIES, compile_lock, spawn
from terrell.render.renderer import render
from terrell.sampling.panorama import Panorama
from terrell.sampling.spectral import TemperaturePanorama

__all__ = ["warm", "main"]

#: Seconds between the lines of a parallel warm-up (as the command line's heartbeat, terrell.cli.progress).
_HEARTBEAT_S = 1.5


def warm(family: str) -> None:
    """Compile the loops of ``family`` (one of :data:`WARM_FAMILIES`) by rendering tiny views of a
    tiny panorama: the very signatures real views use, so numba caches what they will load."""
    if family not in WARM_FAMILIES:
        raise ValueError(f"family must be one of {', '.join(WARM_FAMILIES)}, got {family!r}")
    small: dict[str, Any] = dict(beta=0.5, size=(16, 8), heading_deg=(0.0, 0.0))
    if family == "planck":
        render(TemperaturePanorama(np.full((8, 16), 3000.0)), effects="full", **small)
        return
    panorama = Panorama(np.full((8, 16, 3), 128, dtype=np.uint8))
    if family == "geometry":
        render(panorama, **small)
        return
    # Colour: the loop, the sigmoid's table builder (compiled at its first view otherwise), then the
    # geometry loop with the magnification filters (the first bicubic or lanczos view's: ~16 s).
    for spectrum in ("dominant-wavelength", "sigmoid"):
        render(panorama, effects="full", spectrum=spectrum, **small)
    render(panorama, sampling="lanczos", **small)


def main(argv: list[str] | None = None) -> int:
    """``python -m terrell.render.warm FAMILY`` compiles one family in this process; ``all``, or two
    or more families, each in a process of its own, at once (returns when all are done; the exit
    status is the worst)."""
    arguments = sys.argv[1:] if argv is None else argv
    families = list(WARM_FAMILIES) if arguments in ([], ["all"]) else arguments
    unknown = [name for name in families if name not in WARM_FAMILIES]
    if unknown:
        print(
            f"terrell.render.warm: expected families among {', '.join(WARM_FAMILIES)} or all, got {' '.join(unknown)}",
            file=sys.stderr,
        )
        return 2
    if len(families) > 1:
        started = time.perf_counter()
        print(f"compiling terrell's render loops ({', '.join(families)}) in parallel: about 20 s, once", flush=True)
        children = [spawn(name) for name in families]
        # A line every HEARTBEAT_S while they compile: no command is silent for more than 2 s.
        while any(child.poll() is None for child in children):
            time.sleep(_HEARTBEAT_S)
            running = [name for name, child in zip(families, children, strict=True) if child.poll() is None]
            if running:
                print(f"compiling {', '.join(running)}… {time.perf_counter() - started:.0f} s", flush=True)
        status = max(child.returncode for child in children)
        print(f"compiled in {time.perf_counter() - started:.0f} s", flush=True)
        return status
    family = families[0]
    if os.environ.get(NICE_ENV):
        with contextlib.suppress(OSError, ValueError):
            os.nice(int(os.environ[NICE_ENV]))
    with compile_lock(family):
        warm(family)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
