"""Tests of terrell.colour.spaces against published matrices (IEC 61966-2-1, SMPTE ST 2065-1, ACES).

The references are numbers printed in standards and specifications, not values computed by this code.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from tolerances import FLOAT32_ROUNDOFF, ROUNDOFF

from terrell.colour import (
    BRADFORD_MATRIX,
    D65_WHITE_XY,
    LINEAR_SRGB_TO_XYZ,
    REC709_PRIMARIES_XY,
    XYZ_TO_LINEAR_SRGB,
    bradford_adaptation,
    luminance,
    rgb_to_linear_srgb_matrix,
    rgb_to_xyz_matrix,
)

# --- references -------------------------------------------------------------------------------------

#: IEC 61966-2-1:1999 §5.2, linear sRGB → XYZ, printed to 4 decimals.
IEC_SRGB_TO_XYZ = np.array(
    [
        [0.4124, 0.3576, 0.1805],
        [0.2126, 0.7152, 0.0722],
        [0.0193, 0.1192, 0.9505],
    ]
)
#: IEC 61966-2-1:1999 §5.3, XYZ → linear sRGB, printed to 4 decimals (the inverse of the rounded
#: matrix above, not of the exact one).
IEC_XYZ_TO_SRGB = np.array(
    [
        [3.2406, -1.5372, -0.4986],
        [-0.9689, 1.8758, 0.0415],
        [0.0557, -0.2040, 1.0570],
    ]
)
#: Half a unit in the 4th decimal: the rounding of a 4-decimal published value.
FOUR_DECIMALS_ATOL = 0.5e-4 + 1e-12
#: The IEC inverse was computed from the 4-decimal forward matrix; inverting a matrix with entries
#: perturbed by ≤ 5e-5 moves entries of size ~3 by up to ~4e-4 (condition number ≈ 8).
IEC_INVERSE_ATOL = 5e-4
#: The inverse of IEC's 4-decimal forward matrix against IEC's 4-decimal inverse: half a unit in the 4th
#: decimal, plus 1e-5 for digits IEC's own inversion carried that the forward matrix's 4 decimals lost.
PUBLISHED_INVERSE_ATOL = FOUR_DECIMALS_ATOL + 1e-5
#: An adaptation times its reverse against the identity: two products through Bradford's cone matrix and
#: its inverse, each a few hundred ulps, compounded (float64 rounding, no more).
BRADFORD_ROUND_TRIP_ATOL = 1e-10

#: ACES primaries and white (SMPTE ST 2065-1; ACES TB-2014-004 for AP1).
AP0_PRIMARIES_XY = [[0.7347, 0.2653], [0.0, 1.0], [0.0001, -0.0770]]
AP1_PRIMARIES_XY = [[0.713, 0.293], [0.165, 0.830], [0.128, 0.044]]
ACES_WHITE_XY = [0.32168, 0.33767]
#: SMPTE ST 2065-1:2012 §4.1.2, ACES2065-1 (AP0) → XYZ normalised primary matrix, 10 decimals.
SMPTE_AP0_TO_XYZ = np.array(
    [
        [0.9525523959, 0.0000000000, 0.0000936786],
        [0.3439664498, 0.7281660966, -0.0721325464],
        [0.0000000000, 0.0000000000, 1.0088251844],
    ]
)
#: ACES TB-2014-004, AP1 → XYZ normalised primary matrix, 10 decimals.
ACES_AP1_TO_XYZ = np.array(
    [
        [0.6624541811, 0.1340042065, 0.1561876870],
        [0.2722287168, 0.6740817658, 0.0536895174],
        [-0.0055746495, 0.0040607335, 1.0103391003],
    ]
)
#: Rounding of a 10-decimal published value, plus float64 noise.
TEN_DECIMALS_ATOL = 1e-9
#: ACEScg (AP1, ACES white) → linear sRGB with Bradford adaptation, as printed to 5 decimals in the
#: ACES/OCIO configurations ("ACEScg to Linear Rec.709").
ACESCG_TO_SRGB = np.array(
    [
        [1.70505, -0.62179, -0.08326],
        [-0.13026, 1.14080, -0.01055],
        [-0.02400, -0.12897, 1.15297],
    ]
)
FIVE_DECIMALS_ATOL = 0.5e-5 + 1e-12
#: Display P3 (DCI-P3 primaries, D65) → linear sRGB, as printed to 4 decimals (CSS Color 4 examples).
DISPLAY_P3_PRIMARIES_XY = [[0.680, 0.320], [0.265, 0.690], [0.150, 0.060]]
DISPLAY_P3_TO_SRGB = np.array(
    [
        [1.2249, -0.2249, 0.0],
        [-0.0421, 1.0421, 0.0],
        [-0.0196, -0.0786, 1.0983],
    ]
)
#: B. Lindbloom's Bradford matrix D65 → D50 (brucelindbloom.com, "Chromatic Adaptation"), 7 decimals.
LINDBLOOM_BRADFORD_D65_TO_D50 = np.array(
    [
        [1.0478112, 0.0228866, -0.0501270],
        [0.0295424, 0.9904844, -0.0170491],
        [-0.0092345, 0.0150436, 0.7521316],
    ]
)
D50_WHITE_XY = [0.3457, 0.3585]
#: Lindbloom uses white XYZ tabulated from the illuminant spectra (D65 0.95047/1.08883, D50
#: 0.96422/0.82521); ours come from 4-decimal xy, which differ by ~1e-4 and move entries by ≤ 3e-4.
LINDBLOOM_WHITES_ATOL = 3e-4
#: ITU-R BT.709-6 item 3.2, luminance coefficients (4 decimals).
BT709_LUMA = np.array([0.2126, 0.7152, 0.0722])


def xy_to_xyz(xy):
    """Independent one-liner: xy → XYZ with Y = 1."""
    x, y = xy
    return np.array([x / y, 1.0, (1.0 - x - y) / y])


# --- fixed sRGB matrices --------------------------------------------------------------------------------


def test_srgb_to_xyz_matches_iec_61966_2_1():
    np.testing.assert_allclose(LINEAR_SRGB_TO_XYZ, IEC_SRGB_TO_XYZ, rtol=0, atol=FOUR_DECIMALS_ATOL)
    assert LINEAR_SRGB_TO_XYZ.dtype == np.float64
    assert LINEAR_SRGB_TO_XYZ.shape == (3, 3)


def test_xyz_to_srgb_is_exact_inverse_and_near_iec_inverse():
    np.testing.assert_allclose(XYZ_TO_LINEAR_SRGB @ LINEAR_SRGB_TO_XYZ, np.eye(3), atol=ROUNDOFF)
    np.testing.assert_allclose(XYZ_TO_LINEAR_SRGB, IEC_XYZ_TO_SRGB, rtol=0, atol=IEC_INVERSE_ATOL)
    # The published inverse is the inverse of the published (rounded) forward matrix, to 4 decimals:
    # this checks the transcription of both reference matrices.
    np.testing.assert_allclose(np.linalg.inv(IEC_SRGB_TO_XYZ), IEC_XYZ_TO_SRGB, rtol=0, atol=PUBLISHED_INVERSE_ATOL)


def test_srgb_white_is_d65_with_unit_luminance():
    white = LINEAR_SRGB_TO_XYZ @ np.ones(3)
    # The row sums of the IEC matrix, X = 0.9505, Y = 1.0000, Z = 1.0890: each is a sum of three
    # 4-decimal entries, so it carries up to three half-units of rounding.
    np.testing.assert_allclose(white, IEC_SRGB_TO_XYZ.sum(axis=1), rtol=0, atol=3 * FOUR_DECIMALS_ATOL)
    assert white[1] == pytest.approx(1.0, abs=ROUNDOFF)


def test_constants_are_read_only():
    for constant in (LINEAR_SRGB_TO_XYZ, XYZ_TO_LINEAR_SRGB, BRADFORD_MATRIX, D65_WHITE_XY, REC709_PRIMARIES_XY):
        with pytest.raises(ValueError):
            constant[0] = 0.0


# --- general RGB spaces ------------------------------------------------------------------------------


def test_rgb_to_xyz_matrix_recovers_the_srgb_matrix():
    np.testing.assert_allclose(rgb_to_xyz_matrix(REC709_PRIMARIES_XY, D65_WHITE_XY), LINEAR_SRGB_TO_XYZ, atol=ROUNDOFF)


def test_rgb_to_xyz_matrix_ap0_matches_smpte_st_2065_1():
    # AP0's blue primary has y < 0: the derivation must not divide by a primary's y.
    matrix = rgb_to_xyz_matrix(AP0_PRIMARIES_XY, ACES_WHITE_XY)
    np.testing.assert_allclose(matrix, SMPTE_AP0_TO_XYZ, rtol=0, atol=TEN_DECIMALS_ATOL)


def test_rgb_to_xyz_matrix_ap1_matches_aces():
    matrix = rgb_to_xyz_matrix(AP1_PRIMARIES_XY, ACES_WHITE_XY)
    np.testing.assert_allclose(matrix, ACES_AP1_TO_XYZ, rtol=0, atol=TEN_DECIMALS_ATOL)


def test_bradford_d65_to_d50_matches_lindbloom():
    matrix = bradford_adaptation(D65_WHITE_XY, D50_WHITE_XY)
    np.testing.assert_allclose(matrix, LINDBLOOM_BRADFORD_D65_TO_D50, rtol=0, atol=LINDBLOOM_WHITES_ATOL)


@settings(max_examples=50, deadline=None)
@given(
    src=st.tuples(st.floats(0.25, 0.45), st.floats(0.25, 0.45)),
    dst=st.tuples(st.floats(0.25, 0.45), st.floats(0.25, 0.45)),
)
def test_bradford_maps_white_to_white_and_inverts(src, dst):
    forward = bradford_adaptation(src, dst)
    np.testing.assert_allclose(forward @ xy_to_xyz(src), xy_to_xyz(dst), atol=ROUNDOFF)
    np.testing.assert_allclose(forward @ bradford_adaptation(dst, src), np.eye(3), atol=BRADFORD_ROUND_TRIP_ATOL)


def test_bradford_same_white_is_identity():
    np.testing.assert_allclose(bradford_adaptation(D65_WHITE_XY, D65_WHITE_XY), np.eye(3), atol=ROUNDOFF)


def test_rgb_to_linear_srgb_matrix_of_srgb_is_identity():
    np.testing.assert_allclose(rgb_to_linear_srgb_matrix(REC709_PRIMARIES_XY, D65_WHITE_XY), np.eye(3), atol=ROUNDOFF)


def test_ap0_white_becomes_srgb_white():
    # ACES white (1, 1, 1) is the ACES white point; after Bradford to D65 it must be sRGB white.
    matrix = rgb_to_linear_srgb_matrix(AP0_PRIMARIES_XY, ACES_WHITE_XY)
    np.testing.assert_allclose(matrix @ np.ones(3), np.ones(3), atol=ROUNDOFF)


def test_acescg_to_srgb_matches_published_matrix():
    matrix = rgb_to_linear_srgb_matrix(AP1_PRIMARIES_XY, ACES_WHITE_XY)
    np.testing.assert_allclose(matrix, ACESCG_TO_SRGB, rtol=0, atol=FIVE_DECIMALS_ATOL)


def test_display_p3_to_srgb_matches_published_matrix():
    # Same white (D65): no adaptation, only the primaries change.
    matrix = rgb_to_linear_srgb_matrix(DISPLAY_P3_PRIMARIES_XY, D65_WHITE_XY)
    np.testing.assert_allclose(matrix, DISPLAY_P3_TO_SRGB, rtol=0, atol=FOUR_DECIMALS_ATOL)


@pytest.mark.parametrize(
    ("primaries", "white", "message"),
    [
        ([[0.64, 0.33], [0.30, 0.60]], D65_WHITE_XY, "shape"),
        (REC709_PRIMARIES_XY, [0.3127], "shape"),
        (REC709_PRIMARIES_XY, [0.3127, 0.0], "y > 0"),
        ([[0.64, 0.33], [0.30, np.nan], [0.15, 0.06]], D65_WHITE_XY, "finite"),
        ([[0.1, 0.1], [0.2, 0.2], [0.3, 0.3]], D65_WHITE_XY, "collinear"),
        ("abc", D65_WHITE_XY, "primaries_xy"),
    ],
)
def test_rgb_to_xyz_matrix_rejects_bad_input(primaries, white, message):
    with pytest.raises(ValueError, match=message):
        rgb_to_xyz_matrix(primaries, white)


def test_bradford_rejects_bad_white():
    with pytest.raises(ValueError, match="dst_white_xy"):
        bradford_adaptation(D65_WHITE_XY, [0.3, -0.1])


# --- luminance ---------------------------------------------------------------------------------------


def test_luminance_coefficients_are_bt709():
    np.testing.assert_allclose(luminance(np.eye(3)), BT709_LUMA, rtol=0, atol=FOUR_DECIMALS_ATOL)
    assert luminance([1.0, 1.0, 1.0]) == pytest.approx(1.0, abs=ROUNDOFF)


def test_luminance_shapes_and_dtypes():
    image = np.full((4, 5, 3), 0.5, dtype=np.float32)
    y = luminance(image)
    assert y.shape == (4, 5)
    assert y.dtype == np.float32
    np.testing.assert_allclose(y, 0.5, rtol=FLOAT32_ROUNDOFF)
    assert luminance(np.ones((2, 3), dtype=np.uint8)).dtype == np.float64


def test_luminance_rejects_bad_input():
    with pytest.raises(ValueError, match=r"\(\.\.\., 3\)"):
        luminance(np.ones((4, 4)))
    with pytest.raises(TypeError, match="real numbers"):
        luminance(np.array(["a", "b", "c"]))
