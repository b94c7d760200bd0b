"""Measure the fast (table) colour path against the exact path, per spectral model, as ΔE2000.

Run by hand (``python benchmarks/colour_table_errors.py``), not in the tests (which assert the
issue's aim, ΔE2000 ≤ 1, on a smaller grid). Over a grid of linear sRGB colours (every rgb on an
11-level grid, black left out) and Doppler factors D in [0.05, 20] (121 values, off the tables'
ln D nodes), it compares :func:`terrell.colour.models.doppler_shift_rgb_fast` (the render loop's
compiled stages and tables) with :func:`terrell.colour.models.doppler_shift_rgb` (closed forms and
direct integration), both without the searchlight factor and before gamut mapping.

The judge is colour-science's CIELAB (D65 white) and ΔE2000, with both colours scaled so that the
exact one's largest XYZ is 1 — or, for colours the shift makes more than 1000× darker than the
input, so that 1/1000 of the input's largest XYZ is 1 (an error on a colour that dark is judged as
a dark colour, not blown up to full brightness). Prints a Markdown table.
"""

from __future__ import annotations

import time
import warnings

import numpy as np

from terrell.colour.models import SPECTRA, doppler_shift_rgb, doppler_shift_rgb_fast
from terrell.colour.spaces import D65_WHITE_XY, LINEAR_SRGB_TO_XYZ

with warnings.catch_warnings():
    warnings.simplefilter("ignore")
    import colour

LEVELS = np.linspace(0.0, 1.0, 11)
COLOURS = np.stack(np.meshgrid(LEVELS, LEVELS, LEVELS, indexing="ij"), axis=-1).reshape(-1, 3)[1:]
DOPPLERS = np.geomspace(0.05, 20.0, 121) * 1.000731
FLOOR = 1e-3


def delta_e(candidate, reference, rest):
    xyz_c = candidate @ LINEAR_SRGB_TO_XYZ.T
    xyz_r = reference @ LINEAR_SRGB_TO_XYZ.T
    floor = FLOOR * np.max(rest @ LINEAR_SRGB_TO_XYZ.T, axis=-1, keepdims=True)
    scale = 1.0 / np.maximum(np.max(np.abs(xyz_r), axis=-1, keepdims=True), floor)
    white = colour.XYZ_to_xy(colour.xy_to_XYZ(D65_WHITE_XY))
    return colour.delta_E(
        colour.XYZ_to_Lab(xyz_c * scale, white), colour.XYZ_to_Lab(xyz_r * scale, white), method="CIE 2000"
    )


def main() -> int:
    print(f"{COLOURS.shape[0]} colours × {DOPPLERS.size} Doppler factors in [0.05, 20]")
    print("| spectrum | worst ΔE2000 | 99th percentile | median | at rgb, D | identity at D = 1 (max abs) |")
    print("| --- | ---: | ---: | ---: | --- | ---: |")
    for spectrum in SPECTRA:
        colours = COLOURS if spectrum != "sigmoid" else COLOURS[::3]  # the sigmoid's exact path is slow
        rgb = np.repeat(colours, DOPPLERS.size, axis=0)
        doppler = np.tile(DOPPLERS, colours.shape[0])
        t0 = time.perf_counter()
        exact = doppler_shift_rgb(rgb, doppler, spectrum=spectrum, searchlight=False)
        fast = doppler_shift_rgb_fast(rgb, doppler, spectrum=spectrum, searchlight=False)
        errors = delta_e(fast, exact, rgb)
        worst = int(np.argmax(errors))
        identity = np.abs(doppler_shift_rgb_fast(colours, 1.0, spectrum=spectrum, searchlight=False) - colours).max()
        where = f"({', '.join(f'{v:.2f}' for v in rgb[worst])}), {doppler[worst]:.3g}"
        print(
            f"| {spectrum} | {errors[worst]:.3g} | {np.percentile(errors, 99):.3g} | {np.median(errors):.2g} "
            f"| {where} | "
            f"{identity:.1e} |  ({time.perf_counter() - t0:.0f} s)"
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
