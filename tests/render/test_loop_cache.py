"""The render kernels are cached: a fresh process loads each from numba's cache rather than compiling.

The three kernels are one body compiled with three colour stages (terrell.render.loop), each
under a name of its own; a cache that could not key them apart, or could not cache them at all, would
make every run after installing pay the first run's compile again.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys

#: Renders a view with each kernel, then prints each kernel's cache hits and misses (numba's
#: dispatcher statistics: a miss is a compile).
_SCRIPT = """
import json
import numpy as np
import terrell
from terrell.render import loop
panorama = terrell.Panorama(np.full((32, 64, 3), 0.5, np.float32))
terrell.render(panorama, beta=0.5, size=(8, 6))
terrell.render(panorama, beta=0.5, size=(8, 6), effects="full")
terrell.render(terrell.TemperaturePanorama(5000.0, height=8), beta=0.5, size=(8, 6))
names = ("render_kernel", "render_colour_kernel", "render_planck_kernel")
stats = {name: getattr(loop, name).stats for name in names}
print(json.dumps({name: [sum(s.cache_hits.values()), sum(s.cache_misses.values())] for name, s in stats.items()}))
"""


def _run() -> dict[str, list[int]]:
    env = {key: value for key, value in os.environ.items() if key != "NUMBA_DISABLE_JIT"}
    done = subprocess.run([sys.executable, "-c", _SCRIPT], env=env, capture_output=True, text=True, check=True)
    return json.loads(done.stdout.strip().splitlines()[-1])


def test_each_render_kernel_loads_from_the_cache_in_a_new_process():
    # The first process compiles what is not cached yet (nothing, if other tests ran first); the second
    # must find all three kernels in the cache.
    _run()
    for name, (hits, misses) in _run().items():
        assert (hits, misses) == (1, 0), f"{name}: {hits} cache hits, {misses} misses (compiled)"
