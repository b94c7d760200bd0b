"""Footprint filtering at β = 0.99 ahead (DESIGN.md §6 oracle 9).

Ahead, the map minifies the panorama by 1/D ≈ 14 (β = 0.99), so one output pixel covers ~50×50
texels of the 4096-wide summit panorama. The reference is an 8×8 supersampled render (each sample a
plain bilinear lookup, averaged: a box filter over the pixel), which our mip/anisotropic filter
should approach and a plain bilinear render should miss by far.
"""

from __future__ import annotations

import numpy as np
import pytest

import terrell

#: The filtered render's error against the supersampled reference must be at most this fraction of
#: the plain bilinear render's error ("clearly better": measured ≈ 0.2 on this view).
FILTERED_TO_BILINEAR_ERROR_RATIO = 0.5
#: And the supersampled reference itself must be converged well below the filtered error: 8×8
#: against 16×16 differs by < 1/4 of the filtered error (measured ≈ 0.2).
REFERENCE_CONVERGENCE_RATIO = 0.25


@pytest.fixture(scope="module")
def renders(summit):
    kwargs = dict(beta=0.99, size=(256, 144), encoding="linear")
    return {
        "ss8": terrell.render(summit, sampling="bilinear", supersample=8, **kwargs),
        "ss16": terrell.render(summit, sampling="bilinear", supersample=16, **kwargs),
        "anisotropic": terrell.render(summit, sampling="anisotropic", **kwargs),
        "trilinear": terrell.render(summit, sampling="trilinear", **kwargs),
        "bilinear": terrell.render(summit, sampling="bilinear", **kwargs),
    }


def _error(a, b):
    return float(np.abs(a - b).mean())


def test_reference_is_converged(renders):
    assert _error(renders["ss8"], renders["ss16"]) < REFERENCE_CONVERGENCE_RATIO * _error(renders["anisotropic"], renders["ss8"])


@pytest.mark.parametrize("sampling", ["anisotropic", "trilinear"])
def test_filtered_render_matches_supersampled_far_better_than_bilinear(renders, sampling):
    filtered = _error(renders[sampling], renders["ss8"])
    plain = _error(renders["bilinear"], renders["ss8"])
    assert filtered < FILTERED_TO_BILINEAR_ERROR_RATIO * plain


def test_anisotropic_beats_isotropic_trilinear(renders):
    """Isotropic mip filtering over-blurs where the footprint is elongated (near the panorama's poles)."""
    assert _error(renders["anisotropic"], renders["ss8"]) < _error(renders["trilinear"], renders["ss8"])
