"""numba's options for terrell's compiled helpers, written once.

Helpers of the render, stitch and colour loops are inlined by LLVM (``forceinline``: LLVM's
``alwaysinline``) rather than by numba's IR inliner, whose copies of whole scopes made the first compile
take minutes, and they keep no reference counts (``_nrt=False``): they only read arrays their caller
holds, and a counted call would count the caller's arrays up and down once per sample, with atomic
operations on counters every thread shares. :data:`INTERNAL` helpers, never called from Python, also
skip the CPython and C wrappers numba would otherwise compile for each.

This module imports nothing of terrell: every floor may use it.
"""

from __future__ import annotations

__all__ = ["INLINE", "INTERNAL"]

#: Helpers that Python (the tests) may call too.
INLINE: dict = dict(cache=True, error_model="numpy", forceinline=True, _nrt=False)

#: Helpers called only from compiled code.
INTERNAL: dict = dict(INLINE, no_cpython_wrapper=True, no_cfunc_wrapper=True)
