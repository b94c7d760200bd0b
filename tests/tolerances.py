"""Tolerances the tests share, each with its reason (a tolerance written in one test only stays there,
named where it is used).

Import as ``from tolerances import ROUNDOFF`` (``tests`` is on pytest's ``pythonpath``).
"""

from __future__ import annotations

import numpy as np

#: float64 machine epsilon, 2.2e-16: the spacing of doubles just above 1.
EPS = float(np.finfo(np.float64).eps)

#: Two float64 evaluations of one closed form in different orders, or a value carried through a
#: handful of operations and back, at unit scale: a few ulps (4.5 at 1.0).
FEW_ULPS = 1e-15

#: float64 results of different algorithms for one quantity (a closed form against an integral, a
#: matrix product against its elements, a round trip through trigonometry) at unit scale: a few
#: thousand ulps, what the cancellation of a dozen operations can cost, and still a million times
#: below any effect a test looks for.
ROUNDOFF = 1e-12

#: float32 results (the render loop's output, float32 tables) against float64 references: about 8
#: ulps of float32 (1.2e-7 each).
FLOAT32_ROUNDOFF = 1e-6

# --- the viewer's stars against the CPU's (tests/viewer/test_viewer_sky.py, test_viewer_xr.py) ---

#: A star's pixel: one whose code the CPU's stars change by at least this much (any channel).
STAR_PIXEL_CODES = 3

#: Pixels of a star may differ by rounding: the splat's weights and D in float32, the Planck table in
#: float32 logarithms (its values to ~2e-6 at the stars' temperatures), the sum's order. Measured on
#: SwiftShader: at most 1 code at 99.9 % or more of the star pixels of every case (99.92 % the least),
#: the rest where a star lies on a panorama pixel of ill-conditioned colour (the full-colour tests'
#: large differences, up to 114 codes at a handful of pixels).
STAR_PIXEL_TOLERANCE_CODES = 2
#: Share of star pixels within that tolerance.
STAR_PIXEL_SHARE = 0.98
