"""Benchmark: the whole Hipparcos catalogue (117 955 stars) splatted into a 1920×1080 view.

Run by hand (``python benchmarks/bench_stars.py``), not in the tests. Times, as medians of 7 calls after
a warm-up (compilation), the star loop alone (:func:`terrell.render.stars.splat_stars`: aberration,
Doppler factor, the Planck colour at T/D, the projection's inverse and the 5×5 splat of every star) in
each projection at β = 0 and β = 0.9, a whole ``terrell.render`` of the stars on black, and of the CMB
at γ = 1008 with and without its apex sampled finely (:mod:`terrell.render.apex`). The issue's
target: ≤ 50 ms on 2 cores for all stars at 1080p. Prints a Markdown table.
"""

from __future__ import annotations

import importlib
import math
import os
import statistics
import time

import numpy as np

import terrell
from terrell.physics.boost import Velocity
from terrell.projections.camera import focal_length, orientation_matrix, projection_code
from terrell.render.stars import splat_stars
from terrell.sky import sky_to_world

WIDTH, HEIGHT, REPEAT = 1920, 1080, 7


def _median_ms(call) -> float:
    call()
    times = []
    for _ in range(REPEAT):
        start = time.perf_counter()
        call()
        times.append(time.perf_counter() - start)
    return 1e3 * statistics.median(times)


def main() -> None:
    stars = terrell.StarField.hipparcos()
    directions = np.ascontiguousarray(stars.directions @ sky_to_world("galactic").T)
    rows = []
    for projection, fov, model in (
        ("perspective", 90.0, "equidistant"),
        ("equirect", 360.0, "equidistant"),
        ("fisheye", 180.0, "equidistant"),
    ):
        for beta in (0.0, 0.9):
            motion = Velocity.from_rapidity(math.atanh(beta), (0.0, 0.0, 1.0))
            loop_motion = motion.kernel_motion
            focal = focal_length(projection, WIDTH, math.radians(fov), model)
            code = projection_code(projection, model)
            out = np.zeros((HEIGHT, WIDTH, 3), dtype=np.float32)
            drawn = []

            # This iteration's values bound now (the call runs within the iteration anyway).
            def call(out=out, drawn=drawn, loop_motion=loop_motion, gamma=motion.gamma, code=code, focal=focal):
                out[...] = 0.0
                drawn.append(splat_stars(directions, stars.temperature_k, stars.solid_angle_sr, math.inf, loop_motion,
                                         gamma, orientation_matrix(0.0, 0.0, 0.0), code, focal, 1.0, out))  # fmt: skip

            rows.append((f"star loop, {projection}, β = {beta}", _median_ms(call), drawn[-1]))
    rows.append(("terrell.render(None, stars=…), perspective, β = 0.9, full",
                 _median_ms(lambda: terrell.render(None, stars=stars, beta=0.9, effects="full", size=(WIDTH, HEIGHT),
                                                   exposure_ev=20.0)),
                 None))  # fmt: skip
    # The CMB alone at γ = 1008, 1280×720, 100° (the sky film's last frame): its spot at the apex is a
    # third of a pixel, and the loop takes each pixel's mean there (terrell.render.apex); the same
    # view with that refinement off, one sample a pixel, for its cost.
    cmb_view = dict(rapidity=math.acosh(1008.0), size=(1280, 720), fov_deg=100.0, effects="full", exposure_ev="auto",
                    auto_exposure="percentile")  # fmt: skip
    rows.append(("terrell.render(None, cmb=True), 1280×720, γ = 1008, full, auto exposure",
                 _median_ms(lambda: terrell.render(None, cmb=True, **cmb_view)), None))  # fmt: skip
    renderer = importlib.import_module("terrell.render.renderer")
    refined = renderer.apex_sampling
    renderer.apex_sampling = lambda *arguments: (0.0, 0.0)
    try:
        rows.append(("the same, one sample a pixel at the apex (its refinement off)",
                     _median_ms(lambda: terrell.render(None, cmb=True, **cmb_view)), None))  # fmt: skip
    finally:
        renderer.apex_sampling = refined
    print(f"{len(stars)} stars → {WIDTH}×{HEIGHT}, {os.cpu_count()} cores, medians of {REPEAT}\n")
    print("| case | time (ms) | stars drawn |")
    print("| --- | ---: | ---: |")
    for name, ms, drawn in rows:
        print(f"| {name} | {ms:.1f} | {'' if drawn is None else drawn} |")


if __name__ == "__main__":
    main()
