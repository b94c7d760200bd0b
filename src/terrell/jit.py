"""numba's options for terrell's compiled helpers, and the threads that run the compiled loops, written once.

Helpers of the render, stitch and colour loops are inlined by LLVM (``forceinline``: LLVM's
``alwaysinline``) rather than by numba's IR inliner, whose copies of whole scopes made the first compile
take minutes, and they keep no reference counts (``_nrt=False``): they only read arrays their caller
holds, and a counted call would count the caller's arrays up and down once per sample, with atomic
operations on counters every thread shares. :data:`INTERNAL` helpers, never called from Python, also
skip the CPython and C wrappers numba would otherwise compile for each.

The loops (render, stitch, cube maps) are ``nogil`` functions over a range of work items (tiles or
rows) that :func:`run_tiles` hands to plain threads, rather than numba's ``parallel=True``: the
parallel loop's compiler passes cost more than the whole rest of a compile, and a fresh install pays
for them before its first image.

This module imports nothing of terrell: every floor may use it.
"""

from __future__ import annotations

import concurrent.futures
import functools
import math
from typing import Any

import numba
import numpy as np

__all__ = ["CALLABLE", "INLINE", "INLINE_CONTRACT", "INTERNAL", "OUTLINED", "LOOP", "UNCOUNTED_LOOP", "run_tiles"]

#: Compiled functions that Python calls too and that are compiled on their own (no ``forceinline``):
#: array functions such as a projection's rays, and the scalar helpers those call.
CALLABLE: dict[str, Any] = dict(cache=True, error_model="numpy")

#: Helpers that Python (the tests) may call too.
INLINE: dict[str, Any] = dict(CALLABLE, forceinline=True, _nrt=False)

#: :data:`INLINE` with a·b + c contracted into fused multiply-adds (one rounding instead of two, and a
#: shorter chain of dependent steps; no other fast-math liberty): the colour stages
#: (:mod:`terrell.colour.kernels`).
INLINE_CONTRACT: dict[str, Any] = dict(INLINE, fastmath={"contract"})

#: Helpers called only from compiled code.
INTERNAL: dict[str, Any] = dict(INLINE, no_cpython_wrapper=True, no_cfunc_wrapper=True)

#: Loops called from Python: compiled once into the cache, the GIL released (:func:`run_tiles` hands
#: them to plain threads).
LOOP: dict[str, Any] = dict(CALLABLE, nogil=True)

#: :data:`LOOP` with no reference counts, for loops that only read and write arrays their caller holds
#: (the render loops, :mod:`terrell.render.loop`): none are counted per tile or per sample.
UNCOUNTED_LOOP: dict[str, Any] = dict(LOOP, _nrt=False)

#: Helpers called only from compiled code and left for LLVM to inline or call (no ``forceinline``): the
#: rare paths that many lookups share, such as the paged texel addressing, whose copies inlined into
#: every lookup would lengthen the first compile for loops that never take them.
OUTLINED: dict[str, Any] = dict(CALLABLE, _nrt=False, no_cpython_wrapper=True, no_cfunc_wrapper=True)


#: Ranges of work handed out per thread and call: a few each, taken as threads come free, so a thread
#: slowed by a busy neighbour on the machine does not hold the image up (numba's prange split its
#: range into one fixed part per thread).
_RANGES_PER_THREAD = 8

#: Bytes a scratch array's start is aligned to (:func:`run_tiles`).
_ALIGNMENT = 64


def run_tiles(kernel, tiles: int, *arguments, scratch: tuple[int, ...] | None = None, start: int = 0) -> None:
    """Run ``kernel(first, last, *arguments)`` over work items ``start`` … ``tiles − 1`` on numba's thread
    count (``NUMBA_NUM_THREADS``), a range at a time. The kernels release the GIL (``nogil=True``), so
    the threads run at once. With a ``scratch`` shape, every call gets a float64 array of its own of
    that shape after ``last``, 64-byte aligned (kernels compiled without reference counting cannot
    allocate one)."""
    count = tiles - start
    threads = max(1, min(numba.config.NUMBA_NUM_THREADS, count))  # type: ignore[attr-defined]

    def own() -> tuple:
        return () if scratch is None else (_aligned_empty(scratch),)

    if threads == 1:
        kernel(start, tiles, *own(), *arguments)
        return
    step = max(1, -(-count // (threads * _RANGES_PER_THREAD)))
    ranges = [(first, min(tiles, first + step)) for first in range(start, tiles, step)]
    for future in [_pool(threads).submit(kernel, first, last, *own(), *arguments) for first, last in ranges]:
        future.result()


def _aligned_empty(shape: tuple[int, ...]) -> np.ndarray:
    """An uninitialised float64 array of ``shape`` that starts on a 64-byte boundary (a cache line,
    and one AVX-512 vector: a vectorised loop over its rows splits no vector across two lines;
    numpy's own start is 16-byte aligned)."""
    size = math.prod(shape)
    buffer = np.empty(size + _ALIGNMENT // 8)
    offset = (-buffer.ctypes.data % _ALIGNMENT) // 8
    return buffer[offset : offset + size].reshape(shape)


@functools.lru_cache(maxsize=1)
def _pool(threads: int) -> concurrent.futures.ThreadPoolExecutor:
    return concurrent.futures.ThreadPoolExecutor(max_workers=threads, thread_name_prefix="terrell-loop")
