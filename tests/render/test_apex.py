"""Temperature panoramas near the apex at high rapidity: each pixel is the mean over the pixel
(terrell.render.apex, and the loop's per-tile sample count in terrell.render.loop).

The oracle integrates the pixel itself: 128 × 128 rays through each pixel of a window about the apex
(the projections' own definitions, docs/design.md §2), D = γ(1 − β) + γβ(1 − n·d) in float64 at each,
and colour-science's Planck's law and CIE 1931 table (planck_reference) for the colour of T/D, as
luminance; the mean over the rays is the pixel's value. Before the apex was refined, one sample at the
pixel's centre gave the central pixels of a 1280×720, 100° view at γ = 1008 a 160th of their mean
(and a window with no centre within the spot, none of it).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from planck_reference import reference_xyz

import terrell
from terrell.colour.equal_energy import SPECTRUM_NORMALISATION, XYZ_E_TO_LINEAR_SRGB
from terrell.constants import CMB_TEMPERATURE_K, REC709_LUMA
from terrell.physics.boost import Velocity
from terrell.projections.camera import focal_length, forward_vector
from terrell.projections.equirect import equirect_to_direction
from terrell.render.apex import APEX_REACH, apex_sampling

#: How far a pixel's value may be from the oracle's mean, as a share of the window's brightest pixel:
#: render/apex.py spaces the samples for ~4e-3 of the peak (under one 8-bit code); measured ≤ 1e-3.
APEX_MEAN_TOLERANCE = 4e-3
#: The apex scales (bisected on Planck's law) against Wien's closed form at x ≈ 38: Planck is Wien's to
#: e⁻³⁸, hc/k is written to 10 digits and the bisection ends at π/2⁶⁰, all below 1e-9; the bound is wide.
WIEN_ANGLE_RTOL = 1e-6
#: The searchlight's scales against their closed form: acos(1 − δ) with δ ~ 1e-5 turns the rounding of
#: 1 − δ (ε/δ relative in δ) into ~1e-11 in the angle; the bisection's end is far below.
SEARCHLIGHT_ANGLE_RTOL = 1e-9

#: The oracle's rays per pixel side (spacing 1/128 of a pixel: at γ × pixel angle ≤ 12 below a tenth
#: of the spot's scale, converged to ~1e-5 of the peak).
_ORACLE_RAYS = 128

#: The focal length (pixels) of a 1280-wide 100° perspective view, which the small views below share.
_FOCAL_1280 = 640.0 / math.tan(math.radians(50.0))

#: Luminance of linear sRGB per unit of ∫B·cmf (the project's XYZ of equal-energy white → sRGB).
_LUMINANCE_OF_XYZ = np.array(REC709_LUMA) @ XYZ_E_TO_LINEAR_SRGB / SPECTRUM_NORMALISATION

#: ln T grid of the reference (colour-science's Planck's law holds from 300 K: colder parts of the
#: views below are e⁻⁷⁰ and less of their apex).
_LOG_T = np.linspace(math.log(300.0), math.log(1e5), 3000)


@pytest.fixture(scope="module")
def log_luminance():
    """ln luminance of a blackbody (absolute units) on the ln T grid."""
    return np.log(reference_xyz(np.exp(_LOG_T)) @ _LUMINANCE_OF_XYZ)


def _rays(projection: str, x: np.ndarray, y: np.ndarray, width: int, height: int, focal: float) -> np.ndarray:
    """Camera-space unit rays through image points (x, y) (rows downwards; looking along +z)."""
    if projection == "equirect":
        return equirect_to_direction(x, y, width, height)
    cx, cy = x - 0.5 * width, 0.5 * height - y
    if projection == "perspective":
        ray = np.stack([cx, cy, np.full_like(cx, focal)], axis=-1)
        return ray / np.linalg.norm(ray, axis=-1, keepdims=True)
    # Equidistant fisheye: the angle from the axis is r / f.
    r = np.hypot(cx, cy)
    alpha = r / focal
    scale = np.sin(alpha) / np.where(r > 0.0, r, 1.0)
    return np.stack([cx * scale, cy * scale, np.cos(alpha)], axis=-1)


def _oracle(log_luminance, projection, width, height, focal, eta, heading, columns, rows) -> np.ndarray:
    """Mean luminance of the CMB over each pixel of ``rows`` × ``columns``."""
    sub = (np.arange(_ORACLE_RAYS) + 0.5) / _ORACLE_RAYS
    x = (np.asarray(columns)[:, None] + sub).ravel()
    y = (np.asarray(rows)[:, None] + sub).ravel()
    d = _rays(projection, *np.meshgrid(x, y), width, height, focal)
    # D = γ(1 − β) + γβ·|d − n|²/2, both terms exact from η (docs/design.md §3).
    small = math.exp(-2.0 * eta)
    one_minus_beta = 2.0 * small / (1.0 + small)
    doppler = math.cosh(eta) * (one_minus_beta + math.tanh(eta) * 0.5 * np.sum((d - heading) ** 2, axis=-1))
    luminance = np.exp(np.interp(np.log(CMB_TEMPERATURE_K / doppler), _LOG_T, log_luminance, left=-np.inf))
    return luminance.reshape(len(rows), _ORACLE_RAYS, len(columns), _ORACLE_RAYS).mean(axis=(1, 3))


@pytest.mark.parametrize("gamma", [300.0, 1008.0, 5000.0])
@pytest.mark.parametrize("projection", ["perspective", "fisheye", "equirect"])
def test_the_cmb_spot_smaller_than_a_pixel_gives_each_pixel_its_mean(log_luminance, projection, gamma):
    # Perspective and fisheye views with the pixels of a 1280-wide 100° view (1.9e-3 rad: the spot,
    # ~1/γ, is 0.7 to 0.1 of a pixel), the equirect at 2048×1024 (3.1e-3 rad). The apex falls on a
    # pixel corner, so no pixel centre sees its peak.
    if projection == "equirect":
        width, height, fov_deg = 2048, 1024, None
    else:
        width, height = 64, 36
        half = 0.5 * width / _FOCAL_1280
        fov_deg = math.degrees(2.0 * (math.atan(half) if projection == "perspective" else half))
    focal = focal_length(projection, width, math.radians(fov_deg) if fov_deg else 1.0)
    eta = math.acosh(gamma)
    options = dict(size=(width, height), projection=projection, effects="full", encoding="linear")
    if fov_deg is not None:
        options["fov_deg"] = fov_deg
    image = terrell.render(None, cmb=True, rapidity=eta, **options).astype(np.float64)
    columns, rows = np.arange(width // 2 - 4, width // 2 + 4), np.arange(height // 2 - 4, height // 2 + 4)
    expected = _oracle(log_luminance, projection, width, height, focal, eta, np.array([0.0, 0.0, 1.0]), columns, rows)
    seen = image[rows[:, None], columns] @ np.array(REC709_LUMA)
    peak = expected.max()
    assert peak > 0.0
    assert np.abs(seen - expected).max() <= APEX_MEAN_TOLERANCE * peak
    # Nothing of it anywhere else: the spot is within the window.
    outside = image @ np.array(REC709_LUMA)
    outside[rows[:, None], columns] = 0.0
    assert outside.max() <= APEX_MEAN_TOLERANCE * peak


def test_the_spot_across_the_equirect_seam_is_refined_on_both_sides(log_luminance):
    # Heading yaw 180°: the apex is on the left and right edges of the image at once.
    width, height, gamma = 2048, 1024, 1008.0
    eta = math.acosh(gamma)
    image = terrell.render(
        None,
        cmb=True,
        rapidity=eta,
        heading_deg=(180.0, 0.0),
        size=(width, height),
        projection="equirect",
        effects="full",
        encoding="linear",
    ).astype(np.float64)
    heading = forward_vector(math.pi, 0.0)
    columns, rows = np.r_[0:4, width - 4 : width], np.arange(height // 2 - 4, height // 2 + 4)
    expected = _oracle(log_luminance, "equirect", width, height, 1.0, eta, heading, columns, rows)
    seen = image[rows[:, None], columns] @ np.array(REC709_LUMA)
    assert expected[:, 0].max() > 0.1 * expected.max() and expected[:, -1].max() > 0.1 * expected.max()
    assert np.abs(seen - expected).max() <= APEX_MEAN_TOLERANCE * expected.max()


def test_the_apex_scales_are_the_wien_tails_closed_form():
    # Colder than ~1000 K at the apex (x = hc/λkT ≈ 38 at 700 nm), Planck's law is Wien's to e⁻³⁸:
    # ln B(λ, T/D) falls by x·(D/D_apex − 1), with D/D_apex = 1 + β(1 + β)γ²(1 − cos θ) exactly. So
    # θ_e (a fall by 1) and θ_R (by ln 1/APEX_REACH) have closed forms.
    gamma = 100.0
    eta = math.acosh(gamma)
    beta = math.tanh(eta)
    x = 1.438776877e7 / (700.0 * CMB_TEMPERATURE_K * math.exp(eta))  # hc/k in nm·K (2019 SI)
    assert x > 30.0

    def angle(fall: float) -> float:
        return math.acos(1.0 - fall / (x * beta * (1.0 + beta) * gamma**2))

    scale, reach = apex_sampling(CMB_TEMPERATURE_K, Velocity.from_rapidity(eta), -4, True)
    assert scale == pytest.approx(angle(1.0), rel=WIEN_ANGLE_RTOL)
    assert reach == pytest.approx(angle(math.log(1.0 / APEX_REACH)), rel=WIEN_ANGLE_RTOL)
    # The searchlight alone (no colour shift): f = D⁻⁴, so D/D_apex = e^{1/4} and APEX_REACH^{−1/4}.
    scale, reach = apex_sampling(CMB_TEMPERATURE_K, Velocity.from_rapidity(eta), -4, False)
    assert scale == pytest.approx(
        math.acos(1.0 - (math.exp(0.25) - 1.0) / (beta * (1.0 + beta) * gamma**2)), rel=SEARCHLIGHT_ANGLE_RTOL
    )
    assert reach == pytest.approx(
        math.acos(1.0 - (APEX_REACH**-0.25 - 1.0) / (beta * (1.0 + beta) * gamma**2)), rel=SEARCHLIGHT_ANGLE_RTOL
    )


def test_nothing_is_refined_where_nothing_depends_on_d():
    # At rest, for geometry (neither colour nor radiance changes with D), and for a black panorama.
    assert apex_sampling(5000.0, Velocity.from_rapidity(0.0), -4, True) == (0.0, 0.0)
    assert apex_sampling(5000.0, Velocity.from_rapidity(3.0), 0, False) == (0.0, 0.0)
    assert apex_sampling(0.0, Velocity.from_rapidity(3.0), -4, True) == (0.0, 0.0)
