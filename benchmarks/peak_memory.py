"""Peak extra resident memory of one call, for the benchmark scripts (Linux: /proc/self/statm)."""

from __future__ import annotations

import os
import threading
import time
from collections.abc import Callable

__all__ = ["peak_extra_mib"]


def peak_extra_mib(call: Callable[[], object], *, interval_s: float = 0.001) -> float:
    """Run ``call`` once while sampling the resident set every ``interval_s``; return the largest
    resident set seen minus the one before the call, in MiB. Run it after the timed calls: the sampler
    takes a little of a core."""
    before = _rss_bytes()
    peak = [before]
    stop = threading.Event()

    def sample() -> None:
        while not stop.is_set():
            peak[0] = max(peak[0], _rss_bytes())
            time.sleep(interval_s)

    sampler = threading.Thread(target=sample, daemon=True)
    sampler.start()
    try:
        call()
    finally:
        stop.set()
        sampler.join()
    return (max(peak[0], _rss_bytes()) - before) / 2**20


def _rss_bytes() -> int:
    with open("/proc/self/statm") as f:
        return int(f.read().split()[1]) * os.sysconf("SC_PAGE_SIZE")
