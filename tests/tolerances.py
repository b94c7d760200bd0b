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

#: An absolute floor beside a relative float32 tolerance, for pixels at or near 0 where a relative bound
#: allows nothing: about float32's ε (1.2e-7) at unit scale.
FLOAT32_ATOL = 1e-7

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

# --- texels decoded from sRGB codes (tests/sampling) ---

#: One 16-bit sRGB code, in encoded units: the rounding of the mips held as 16-bit sRGB codes.
CODE16 = 1.0 / 65535.0

#: An absolute floor beside FLOAT32_ROUNDOFF's relative tolerance, for decoded values at or near 0
#: (code 0 decodes to exactly 0, where a relative tolerance allows nothing); far below the linear
#: value of the smallest non-zero 16-bit code (1.2e-6).
NEAR_ZERO_ATOL = 1e-9

#: Mips held as 16-bit sRGB codes, in linear light: half a code is at most 1.7e-5 (the curve's slope is
#: 2.3 at white), so a level, or a blend of two, is within this of the unrounded means.
CODE16_LINEAR_ATOL = 1e-4

# --- stars (tests/render/test_stars.py, test_frustum.py) ---

#: float32 accumulation of a star's flux over the 25 pixels of its splat (a few 1e-7), with a margin;
#: a star's flux read back is within this plus the reference's own quadrature error
#: (``planck_reference.REFERENCE_RTOL``).
SPLAT_ACCUMULATION_RTOL = 5e-6

# --- automatic exposure (tests/render/test_tonemap_exposure.py, test_frustum.py) ---

#: An exposure computed here from the same preview as ``auto_exposure_ev`` computes it, in EV: float64
#: sums over the preview's pixels in another order (~1e-13 relative), with a margin.
SAME_EV_ATOL = 1e-9

# --- video ---

#: H.264 (crf 18, yuv420p) on solid colours, in 8-bit codes: the encoder's quantisation and the 4:2:0
#: chroma's rounding, a few codes (tests/film/test_recording.py, test_rig_source.py).
VIDEO_CODES = 6

# --- the viewer in a browser (tests/viewer, tests/widget) ---

#: An angle the page computes from a drag, a pinch or a key (degrees): the gesture's whole CSS pixels
#: times the page's float64 arithmetic; a hundredth of a degree.
GESTURE_DEG_ATOL = 0.01

#: The page's automatic exposure (its own preview, measured on the GPU in float32 render targets)
#: against terrell.auto_exposure_ev of the same view, in EV: a hundredth of a stop.
GPU_EXPOSURE_EV_ATOL = 0.01
