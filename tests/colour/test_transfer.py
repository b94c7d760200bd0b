"""The sRGB transfer curve and the exact 8-bit encoder used by the render loop.

Reference: the IEC 61966-2-1:1999 piecewise curve, written out again here in plain Python (not
through terrell's numpy version), and 8-bit codes as round(255 · encode(clip(v))).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from tolerances import FEW_ULPS, ROUNDOFF

from terrell.colour.transfer import SRGB8_TABLE_BINS, srgb8_encode_scalar, srgb8_tables, srgb_decode, srgb_encode

#: Relative distance from a code step at which the float64 formula's rounding (~1e-16) cannot flip it.
BOUNDARY_MARGIN = 1e-12


def iec_encode(linear: float) -> float:
    v = min(max(linear, 0.0), 1.0)
    return 12.92 * v if v <= 0.0031308 else 1.055 * math.pow(v, 1.0 / 2.4) - 0.055


def iec_code(linear: float) -> int:
    if linear != linear:
        return 0
    return int(math.floor(255.0 * iec_encode(linear) + 0.5))


def test_curve_matches_iec_and_round_trips():
    v = np.linspace(0.0, 1.0, 2001)
    np.testing.assert_allclose(srgb_encode(v), [iec_encode(x) for x in v], rtol=0, atol=FEW_ULPS)
    np.testing.assert_allclose(srgb_decode(srgb_encode(v)), v, rtol=ROUNDOFF, atol=FEW_ULPS)
    # Published anchor: 18 % grey encodes to 0.4614 (118/255 rounded).
    assert srgb_encode(0.18) == pytest.approx(0.46135612950044164, abs=ROUNDOFF)
    assert iec_code(0.18) == 118


def test_eight_bit_encoder_is_exact_at_every_step():
    thresholds, start_codes = srgb8_tables()
    assert start_codes.shape == (SRGB8_TABLE_BINS + 1,)
    for code in range(255):
        t = float(thresholds[code])
        # Just either side of each step; within an ulp or two of it the float formula itself may
        # round either way, so the reference is only meaningful a little further out.
        for v in (t * (1 - BOUNDARY_MARGIN), t * (1 + BOUNDARY_MARGIN)):
            assert srgb8_encode_scalar(float(v), thresholds, start_codes) == iec_code(float(v)), (code, v)


def test_eight_bit_encoder_on_random_and_special_values():
    thresholds, start_codes = srgb8_tables()
    rng = np.random.default_rng(7)
    values = np.concatenate(
        [
            rng.uniform(0, 1, 20000),
            10.0 ** rng.uniform(-6, 0, 20000),
            np.arange(SRGB8_TABLE_BINS + 1) / SRGB8_TABLE_BINS,
        ]
    )
    for v in values:
        assert srgb8_encode_scalar(float(v), thresholds, start_codes) == iec_code(float(v))
    for v, code in [(0.0, 0), (-1.0, 0), (-np.inf, 0), (np.nan, 0), (1.0, 255), (7.5, 255), (np.inf, 255)]:
        assert srgb8_encode_scalar(float(v), thresholds, start_codes) == code, v
