"""Colour near grey in rendered views (issue 27; docs/design.md §4): a near-grey panorama and the bundled
photo's grey rock seen in Doppler colour keep their colours near each other at every speed, with every
spectral model, and exact grey is seen grey by the dominant-wavelength and sigmoid models.

Views are narrow ahead of and behind the motion, where D is stationary, so the spread about the view's
median measures scatter: 10°, and at high speed half a radian over γ (D(θ)/D(0) ≈ 1 + γ²θ² ahead: at
β = 0.99999 a 10° view would hold every D from 1/447 at its centre to 0.85 at its edges), against the
spread of the panorama's own texels; across the motion, where D changes
by a few per cent over the view, the scatter is measured against the same view of an exactly grey
panorama (tests/near_grey.py). Every colour measure is colour-science's.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from near_grey import (
    BLACK_LIGHTNESS,
    GREY_CHROMA_BOUND,
    SPREAD_RATIO_BOUND,
    chroma,
    near_grey_codes,
    scatter,
    spread,
)

import terrell
from terrell.options import SPECTRA

#: Speeds from slow to the last the colour tables reach along the axis (|ln D| ≤ ln 1024).
BETAS = (0.3, 0.5, 0.9, 0.99, 0.99999)
#: The view's look yaw with the heading at yaw 0: ahead, across and behind the motion.
DIRECTIONS = {"ahead": 0.0, "across": 90.0, "behind": 180.0}
SIZE = (64, 64)
FOV_DEG = 10.0
#: A patch of bare granite in the bundled summit panorama (yaw, pitch in degrees): grey rock with
#: lichen, chroma ≤ ~10 at rest.
ROCK_DEG = (-11.0, -50.0)


NOISE_CODES_ARRAY = near_grey_codes((128, 256))


@pytest.fixture(scope="module")
def noise_panorama():
    return terrell.Panorama(NOISE_CODES_ARRAY)


@pytest.fixture(scope="module")
def grey_panorama():
    return terrell.Panorama(near_grey_codes((128, 256), noise=0))


def _fov_deg(beta: float) -> float:
    """10°, or half a radian over γ where that is narrower (D nearly one value over the view)."""
    gamma = 1.0 / math.sqrt(1.0 - beta * beta)
    return min(FOV_DEG, math.degrees(0.5 / gamma))


def _view(panorama, beta, spectrum, look_yaw, heading=(0.0, 0.0), look_pitch=0.0, fov_deg=FOV_DEG):
    return terrell.render(
        panorama, beta=beta, heading_deg=heading, look_deg=(look_yaw, look_pitch, 0.0), fov_deg=fov_deg, size=SIZE,
        effects="doppler", spectrum=spectrum,
    )  # fmt: skip


def _displayable(codes: np.ndarray) -> bool:
    """The view's median colour is not cut by the 8-bit clip (no channel at 255 with another at 0)."""
    median = np.median(codes.reshape(-1, 3), axis=0)
    return not (median.max() >= 255 and median.min() <= 0)


@pytest.mark.parametrize("spectrum", SPECTRA)
def test_near_grey_noise_keeps_its_spread_ahead_and_behind(noise_panorama, spectrum):
    # At rest: the panorama's own colours (a view's interpolation between texels only narrows them).
    rest_ab, rest_de, _ = spread(NOISE_CODES_ARRAY)
    for name in ("ahead", "behind"):
        for beta in BETAS:
            codes = _view(noise_panorama, beta, spectrum, DIRECTIONS[name], fov_deg=_fov_deg(beta))
            ab, de2000, lightness = spread(codes)
            if lightness < BLACK_LIGHTNESS:
                continue  # the model's light has left the window
            assert de2000 <= SPREAD_RATIO_BOUND * rest_de, (name, beta, de2000, rest_de)
            if _displayable(codes):
                assert ab <= SPREAD_RATIO_BOUND * rest_ab, (name, beta, ab, rest_ab)


@pytest.mark.parametrize("spectrum", SPECTRA)
def test_near_grey_noise_does_not_scatter_across_the_motion(noise_panorama, grey_panorama, spectrum):
    yaw = DIRECTIONS["across"]
    rest = scatter(_view(noise_panorama, 0.0, spectrum, yaw), _view(grey_panorama, 0.0, spectrum, yaw))
    assert rest > 1.0
    for beta in BETAS:
        codes = _view(noise_panorama, beta, spectrum, yaw)
        if spread(codes)[2] < BLACK_LIGHTNESS or not _displayable(codes):
            continue
        assert scatter(codes, _view(grey_panorama, beta, spectrum, yaw)) <= SPREAD_RATIO_BOUND * rest, beta


@pytest.mark.parametrize("spectrum", ["dominant-wavelength", "sigmoid"])
def test_exact_grey_is_seen_grey_at_every_speed(grey_panorama, spectrum):
    for beta in BETAS:
        for yaw in DIRECTIONS.values():
            assert chroma(_view(grey_panorama, beta, spectrum, yaw)) <= GREY_CHROMA_BOUND, (beta, yaw)


@pytest.mark.parametrize("spectrum", SPECTRA)
def test_the_summit_rock_keeps_its_colours_together(summit, spectrum):
    summit_panorama = summit
    yaw, pitch = ROCK_DEG
    ahead = ((yaw, pitch), yaw, pitch)
    behind = ((yaw + 180.0, -pitch), yaw, pitch)
    for heading, look_yaw, look_pitch in (ahead, behind):
        rest_ab, rest_de, _ = spread(_view(summit_panorama, 0.0, spectrum, look_yaw, heading, look_pitch))
        assert rest_ab > 1.0
        for beta in (0.5, 0.9):
            codes = _view(summit_panorama, beta, spectrum, look_yaw, heading, look_pitch)
            ab, de2000, lightness = spread(codes)
            if lightness < BLACK_LIGHTNESS:
                continue
            assert de2000 <= SPREAD_RATIO_BOUND * rest_de, (heading, beta, de2000, rest_de)
            if _displayable(codes):
                assert ab <= SPREAD_RATIO_BOUND * rest_ab, (heading, beta, ab, rest_ab)
