"""Footprint filtering at β = 0.99 ahead (docs/design.md §6 oracle 9).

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
    assert _error(renders["ss8"], renders["ss16"]) < REFERENCE_CONVERGENCE_RATIO * _error(
        renders["anisotropic"], renders["ss8"]
    )


@pytest.mark.parametrize("sampling", ["anisotropic", "trilinear"])
def test_filtered_render_matches_supersampled_far_better_than_bilinear(renders, sampling):
    filtered = _error(renders[sampling], renders["ss8"])
    plain = _error(renders["bilinear"], renders["ss8"])
    assert filtered < FILTERED_TO_BILINEAR_ERROR_RATIO * plain


def test_anisotropic_beats_isotropic_trilinear(renders):
    """Isotropic mip filtering over-blurs where the footprint is elongated (near the panorama's poles)."""
    assert _error(renders["anisotropic"], renders["ss8"]) < _error(renders["trilinear"], renders["ss8"])


#: Within 10° of a pole the filtered render's error against the supersampled reference must be at
#: most this fraction of plain bilinear's there. Measured with footprints measured on the sphere:
#: 0.37 (nadir), 0.46 (zenith); with footprints measured in raw equirect texels, which blur a "star"
#: into the poles: 0.44 and 0.89.
POLE_FILTERED_TO_BILINEAR_ERROR_RATIO = 0.6


@pytest.mark.parametrize("pitch_deg", [-90.0, 90.0])
def test_poles_are_not_blurred(summit, pitch_deg):
    """Near a pole the equirect map stretches rings by 1/cos φ; the filter must not turn that into blur."""
    kwargs = dict(beta=0.0, look_deg=(0.0, pitch_deg, 0.0), fov_deg=60.0, size=(160, 160), encoding="linear")
    reference = terrell.render(summit, sampling="bilinear", supersample=8, **kwargs)
    y, x = np.mgrid[0:160, 0:160] + 0.5
    near_pole = np.hypot(x - 80, y - 80) < 27  # 10° of a 60° view of 160 px ≈ 27 px

    def pole_error(sampling):
        return float(
            np.abs(terrell.render(summit, sampling=sampling, **kwargs) - reference).mean(axis=-1)[near_pole].mean()
        )

    assert pole_error("anisotropic") < POLE_FILTERED_TO_BILINEAR_ERROR_RATIO * pole_error("bilinear")
