"""Celestial frames and star photometry (terrell.sky; docs/design.md §4, "Stars").

References: ERFA's ``icrs2g``/``g2icrs`` (the galactic frame) and published effective temperatures of
well-measured stars (Ballesteros' formula).
"""

from __future__ import annotations

import math

import erfa
import numpy as np
import pytest

from terrell.sky import ballesteros_temperature
from terrell.sky.celestial import ICRS_TO_GALACTIC, icrs_direction, sky_to_world
from terrell.sky.photometry import DEFAULT_STAR_TEMPERATURE_K, star_solid_angle

#: The galactic rotation from its defining angles against ERFA's (both from the same angles).
FRAME_ATOL = 1e-14
#: Ballesteros' formula is a blackbody fit to real stellar colours: within ~5 % of measured effective
#: temperatures from F to K stars (hotter stars' Balmer jump bends B−V away from a blackbody's).
BALLESTEROS_RTOL = 0.05
#: Two stars' solid angles' ratio against 10^(−0.4 Δm): the float64 rounding of the two powers and the
#: quotient, some tens of ulps.
FLUX_RATIO_RTOL = 1e-14


def test_the_galactic_frame_is_erfas_icrs2g():
    rng = np.random.default_rng(4)
    ra = rng.uniform(0.0, 2 * math.pi, 500)
    dec = np.arcsin(rng.uniform(-1.0, 1.0, 500))
    longitude, latitude = erfa.icrs2g(ra, dec)
    galactic = np.stack(
        [np.cos(latitude) * np.cos(longitude), np.cos(latitude) * np.sin(longitude), np.sin(latitude)], -1
    )
    np.testing.assert_allclose(icrs_direction(ra, dec) @ ICRS_TO_GALACTIC.T, galactic, rtol=0.0, atol=FRAME_ATOL)
    # In the world, the galactic centre is straight ahead and the north galactic pole up.
    to_world = sky_to_world("galactic")
    centre_ra, centre_dec = erfa.g2icrs(0.0, 0.0)
    np.testing.assert_allclose(to_world @ icrs_direction(centre_ra, centre_dec), [0.0, 0.0, 1.0], atol=FRAME_ATOL)
    pole_ra, pole_dec = erfa.g2icrs(0.0, math.pi / 2)
    np.testing.assert_allclose(to_world @ icrs_direction(pole_ra, pole_dec), [0.0, 1.0, 0.0], atol=FRAME_ATOL)
    # Longitude 90° (towards Cygnus) lies to the left (−x), as on a chart of the sky seen from inside.
    left_ra, left_dec = erfa.g2icrs(math.pi / 2, 0.0)
    np.testing.assert_allclose(to_world @ icrs_direction(left_ra, left_dec), [-1.0, 0.0, 0.0], atol=FRAME_ATOL)


@pytest.mark.parametrize(
    "name, b_minus_v, temperature", [("Sun", 0.653, 5772.0), ("Procyon", 0.42, 6530.0), ("Arcturus", 1.23, 4286.0)]
)
def test_ballesteros_against_published_temperatures(name, b_minus_v, temperature):
    # Sun: IAU 2015 nominal T_eff, B−V from Ramírez et al. (2012); Procyon and Arcturus: interferometric
    # T_eff (Aufdenberg et al. 2005; Ramírez & Allende Prieto 2011).
    assert float(ballesteros_temperature(b_minus_v)) == pytest.approx(temperature, rel=BALLESTEROS_RTOL), name


def test_ballesteros_is_kept_in_its_range_and_defaults_without_a_colour():
    assert float(ballesteros_temperature(5.0)) == float(ballesteros_temperature(2.0))
    assert float(ballesteros_temperature(-1.0)) == float(ballesteros_temperature(-0.4))
    assert float(ballesteros_temperature(np.nan)) == DEFAULT_STAR_TEMPERATURE_K


def test_stars_of_one_colour_keep_their_flux_ratios():
    # Ω·B(λ, T) for two stars of one temperature: the ratio 10^(−0.4 Δm) at every wavelength.
    omega = star_solid_angle([1.0, 3.5], [4500.0, 4500.0])
    assert omega[1] / omega[0] == pytest.approx(10 ** (-0.4 * 2.5), rel=FLUX_RATIO_RTOL)
