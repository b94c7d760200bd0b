"""Stars as exact point sources through the renderer, and the CMB (docs/design.md §4, "Stars").

References independent of the code under test: ERFA's ``ab`` (aberration of a star's direction for a
moving observer); colour-science's Planck's law and CIE table (``planck_reference``) for the seen
colour and flux, D²·Ω·B(λ, T/D). Each star's seen flux is read back from the image as Σ pixel radiance × pixel
solid angle over its splat, the solid angles written out here from each projection's closed form.
"""

from __future__ import annotations

import math

import erfa
import numpy as np
import pytest
from planck_reference import REFERENCE_RTOL, reference_xyz
from tolerances import FLOAT32_ROUNDOFF, SAME_EV_ATOL, SPLAT_ACCUMULATION_RTOL

import terrell
from terrell.colour.equal_energy import SPECTRUM_NORMALISATION, XYZ_E_TO_LINEAR_SRGB
from terrell.constants import CMB_TEMPERATURE_K, REC709_LUMA
from terrell.render.sky_composite import Sky
from terrell.sky import StarField
from terrell.sky.celestial import CELESTIAL_TO_WORLD, sky_to_world

#: How far a star's centroid may be from where ERFA puts it (the issue's bound).
CENTROID_PX = 0.5
#: A star's seen flux against the reference: the reference's own quadrature error plus float32
#: accumulation over the 25 pixels of a splat (a few 1e-7).
STAR_FLUX_RTOL = REFERENCE_RTOL + SPLAT_ACCUMULATION_RTOL
#: One star's flux in two renders (other projections, positions or views): each to its float32
#: accumulation, so twice that.
TWO_RENDERS_FLUX_RTOL = 2 * SPLAT_ACCUMULATION_RTOL

_LUMA = np.array(REC709_LUMA)
_XYZ_TO_RGB = XYZ_E_TO_LINEAR_SRGB / SPECTRUM_NORMALISATION
#: Sirius, Betelgeuse and Rigel.
BRIGHT = (32349, 27989, 24436)


def _equirect_solid_angles(width: int, height: int) -> np.ndarray:
    latitude = math.pi / 2 - (np.arange(height) + 0.5) * math.pi / height
    return np.repeat((np.cos(latitude) * (2 * math.pi / width) * (math.pi / height))[:, None], width, axis=1)


def _world_pixel(direction: np.ndarray, width: int, height: int) -> tuple[float, float]:
    """Equirect pixel coordinates (x right from the left edge, y down) of a world direction (design §2)."""
    longitude = math.atan2(direction[0], direction[2])
    latitude = math.asin(max(-1.0, min(1.0, direction[1])))
    return (longitude + math.pi) * width / (2 * math.pi), (math.pi / 2 - latitude) * height / math.pi


def _one_star(direction_world, temperature=6500.0, magnitude=0.0) -> StarField:
    """One star, given by its world direction with the ICRS frame (world → ICRS is the transpose)."""
    icrs = CELESTIAL_TO_WORLD.T @ np.asarray(direction_world, dtype=np.float64)
    return StarField(icrs[None, :], [temperature], [magnitude])


def _seen_flux(image: np.ndarray, solid_angles: np.ndarray) -> np.ndarray:
    """Σ radiance × solid angle over the image: the flux of what was drawn (rgb)."""
    return (image.astype(np.float64) * solid_angles[..., None]).sum(axis=(0, 1))


@pytest.mark.parametrize("beta", [0.0, 0.9])
def test_bright_stars_land_where_erfa_puts_them(beta):
    # Sirius, Betelgeuse and Rigel alone, in an equirect view of the whole sky, the camera moving
    # towards (yaw 30°, pitch 10°) of the world: each star's splat centroid against erfa.ab's
    # proper direction of its catalogue direction (no light deflection: s = 1e30 au).
    all_stars = StarField.hipparcos()
    keep = np.isin(all_stars.ids, BRIGHT)
    stars = StarField(
        all_stars.directions[keep], all_stars.temperature_k[keep], all_stars.magnitude[keep], all_stars.ids[keep]
    )
    width, height = 2048, 1024
    heading = (30.0, 10.0)
    image = terrell.render(
        None,
        stars=stars,
        beta=beta,
        heading_deg=heading,
        projection="equirect",
        size=(width, height),
        encoding="linear",
        exposure_ev=0.0,
    )
    weights = (image.astype(np.float64) @ _LUMA) * _equirect_solid_angles(width, height)
    to_world = sky_to_world("icrs")
    yaw, pitch = (math.radians(a) for a in heading)
    velocity_world = beta * np.array(
        [math.cos(pitch) * math.sin(yaw), math.sin(pitch), math.cos(pitch) * math.cos(yaw)]
    )
    velocity_icrs = to_world.T @ velocity_world
    for direction in stars.directions:
        seen_icrs = erfa.ab(direction, velocity_icrs, 1e30, math.sqrt(1.0 - beta * beta))
        x, y = _world_pixel(to_world @ seen_icrs, width, height)
        i0, j0 = int(x) - 3, int(y) - 3
        patch = weights[j0 : j0 + 7, i0 : i0 + 7]
        jj, ii = np.mgrid[j0 : j0 + 7, i0 : i0 + 7]
        centroid = ((patch * (ii + 0.5)).sum() / patch.sum(), (patch * (jj + 0.5)).sum() / patch.sum())
        assert math.dist(centroid, (x, y)) <= CENTROID_PX


@pytest.mark.parametrize("yaw, label", [(0.0, "ahead"), (180.0, "behind")])
@pytest.mark.parametrize("beta", [0.0, 0.9])
def test_a_star_has_the_flux_and_colour_of_d2_omega_b_at_t_over_d(beta, yaw, label):
    # F′_λ = D⁻³ F_λ(λ/D) = D²·Ω·B(λ, T/D): its colour is a blackbody's at T/D, its flux D² × Ω ×
    # the integral; so its luminance goes as D⁻² (bolometric) × the visible share at T/D.
    width, height = 512, 256
    direction = [math.sin(math.radians(yaw + 10.0)), 0.2, math.cos(math.radians(yaw + 10.0))]
    direction = np.array(direction) / np.linalg.norm(direction)
    star = _one_star(direction, temperature=6500.0, magnitude=1.0)
    image = terrell.render(
        None,
        stars=star,
        beta=beta,
        heading_deg=(0.0, 0.0),
        projection="equirect",
        size=(width, height),
        effects="full",
        encoding="linear",
        exposure_ev=0.0,
    )
    flux = _seen_flux(image, _equirect_solid_angles(width, height))
    # D = 1/(γ(1 + β·d)) for the star's object-frame direction d (design §3), motion along the heading.
    heading = np.array([0.0, 0.0, 1.0])
    doppler = 1.0 / ((1.0 / math.sqrt(1.0 - beta * beta)) * (1.0 + beta * heading @ direction))
    expected = reference_xyz(np.array(6500.0 / doppler)) @ _XYZ_TO_RGB.T * doppler**2 * star.solid_angle_sr[0]
    assert (doppler < 0.5 if label == "ahead" else doppler > 2.0) or beta == 0.0
    if np.all(expected >= 0.0):
        np.testing.assert_allclose(flux, expected, rtol=STAR_FLUX_RTOL)
    np.testing.assert_allclose(flux @ _LUMA, expected @ _LUMA, rtol=STAR_FLUX_RTOL)


def test_a_star_keeps_its_flux_at_every_sub_pixel_position_and_in_every_projection():
    # Energy conservation of the splat: the star's flux read back is the same wherever it falls.
    def star_at(yaw):
        direction = np.array([math.sin(math.radians(yaw)), 0.05, math.cos(math.radians(yaw))])
        return _one_star(direction / np.linalg.norm(direction))

    width, height = 256, 128
    fluxes = []
    for step in range(8):
        yaw = 3.0 + step * (360.0 / width) / 8  # an eighth of a pixel at a time
        image = terrell.render(
            None, stars=star_at(yaw), projection="equirect", size=(width, height), encoding="linear", exposure_ev=0.0
        )
        fluxes.append(_seen_flux(image, _equirect_solid_angles(width, height)) @ _LUMA)
    np.testing.assert_allclose(fluxes, fluxes[0], rtol=FLOAT32_ROUNDOFF)
    # Perspective and fisheye: Σ radiance × the pixel's solid angle (f/|q|³; sin α/(f² α)) is the same flux.
    for projection, fov in (("perspective", 60.0), ("fisheye", 180.0)):
        image = terrell.render(None, stars=star_at(12.0), projection=projection, fov_deg=fov, size=(width, height),
                               encoding="linear", exposure_ev=0.0).astype(np.float64)  # fmt: skip
        px = np.arange(width) + 0.5 - width / 2
        py = height / 2 - (np.arange(height) + 0.5)
        x, y = np.meshgrid(px, py)
        if projection == "perspective":
            focal = 0.5 * width / math.tan(math.radians(fov / 2))
            solid = focal / (x * x + y * y + focal * focal) ** 1.5
        else:
            focal = 0.5 * width / math.radians(fov / 2)
            alpha = np.hypot(x, y) / focal
            solid = np.sin(alpha) / (focal * focal * alpha)
        assert _seen_flux(image, solid) @ _LUMA == pytest.approx(fluxes[0], rel=TWO_RENDERS_FLUX_RTOL), projection


def test_the_magnitude_limit_applies_to_the_magnitude_seen():
    # A magnitude-6.5 star of 6500 K just off the heading is not drawn at rest with a limit of 6, but
    # is at β = 0.9 ahead: seen at D ≈ 0.23, D²·B(545 nm, T/D)/B(545 nm, T) ≈ 1.9, 0.7 mag brighter.
    star = _one_star([0.05, 0.0, 1.0] / np.linalg.norm([0.05, 0.0, 1.0]), magnitude=6.5)
    kwargs = dict(stars=star, projection="equirect", size=(128, 64), effects="full", encoding="linear", exposure_ev=0.0,
                  magnitude_limit=6.0)  # fmt: skip
    assert terrell.render(None, beta=0.0, **kwargs).max() == 0.0
    assert terrell.render(None, beta=0.9, **kwargs).max() > 0.0


def test_the_cmb_ahead_at_gamma_1000_is_a_visible_blackbody():
    # Isotropic 2.7255 K in the object frame; straight ahead at rapidity η it is a blackbody at
    # T·e^η: at γ = 1000 (η = 7.6) about 5400 K, in absolute units.
    eta = math.acosh(1000.0)
    ahead = terrell.render(None, cmb=True, rapidity=eta, size=(3, 3), fov_deg=1e-3, effects="full", encoding="linear")[
        1, 1
    ]
    expected = reference_xyz(np.array(CMB_TEMPERATURE_K * math.exp(eta))) @ _XYZ_TO_RGB.T
    assert np.all(expected > 0.0)  # ~5450 K: inside the sRGB gamut, so every channel is compared
    np.testing.assert_allclose(ahead.astype(np.float64), expected, rtol=STAR_FLUX_RTOL)
    assert 5000.0 < CMB_TEMPERATURE_K * math.exp(eta) < 6000.0
    # At rest it is black in the visible.
    assert terrell.render(None, cmb=True, size=(8, 8), encoding="linear").max() == 0.0


def test_sky_input_is_validated():
    with pytest.raises(ValueError, match="sky frame"):
        terrell.render(None, cmb=True, sky_frame="ecliptic", size=(4, 4))
    with pytest.raises(TypeError, match="StarField"):
        terrell.render(None, stars=[1, 2, 3], size=(4, 4))
    with pytest.raises(ValueError, match="panorama_radiance"):
        terrell.render(None, cmb=True, panorama_radiance=0.0, size=(4, 4))
    with pytest.raises(ValueError, match="unit vectors"):
        StarField([[1.0, 1.0, 0.0]], [5000.0], [1.0])


def test_there_is_no_starbow():
    # Stimets & Sheldon (1981): no ring of colour appears. Isotropic stars of one temperature at
    # β = 0.99: summed over rings of the angle θ′ from the direction of motion, the seen colour goes
    # monotonically from blue ahead to red (each star is a blackbody at T/D, and D grows with θ′),
    # with no ring bluer or redder than its neighbours. Where T/D leaves the sRGB gamut (behind, below
    # ~1900 K) the gamut mapping desaturates towards grey, so there the rings are only checked red
    # (red the largest share).
    rng = np.random.default_rng(11)
    directions = rng.normal(size=(20000, 3))
    directions /= np.linalg.norm(directions, axis=1, keepdims=True)
    temperature, beta = 5800.0, 0.99
    stars = StarField(directions @ CELESTIAL_TO_WORLD, np.full(20000, temperature), np.full(20000, 4.0))
    width, height = 512, 256
    image = terrell.render(
        None,
        stars=stars,
        beta=beta,
        heading_deg=(0.0, 0.0),
        projection="equirect",
        size=(width, height),
        effects="full",
        encoding="linear",
        exposure_ev=0.0,
    ).astype(np.float64)
    longitude = (np.arange(width) + 0.5) / width * 2 * math.pi - math.pi
    latitude = math.pi / 2 - (np.arange(height) + 0.5) / height * math.pi
    theta = np.degrees(np.arccos(np.cos(latitude)[:, None] * np.cos(longitude)[None, :]))
    flux = image * _equirect_solid_angles(width, height)[..., None]
    edges = np.arange(0.0, 181.0, 15.0)
    rings = np.array([flux[(theta >= a) & (theta < b)].sum(axis=0) for a, b in zip(edges[:-1], edges[1:], strict=True)])
    blue, red = rings[:, 2] / rings.sum(axis=1), rings[:, 0] / rings.sum(axis=1)
    # The rings whose stars are all in gamut: T/D at the ring's outer edge, D = γ(1 − β cos θ′).
    outer_doppler = (1.0 - beta * np.cos(np.radians(edges[1:]))) / math.sqrt(1.0 - beta * beta)
    in_gamut = np.all(reference_xyz(temperature / outer_doppler) @ _XYZ_TO_RGB.T >= 0.0, axis=1)
    count = int(np.argmin(in_gamut)) if not in_gamut.all() else in_gamut.size
    assert count >= 3 and np.all(in_gamut[:count])
    assert np.all(np.diff(blue[: count + 1]) < 0.0) and np.all(np.diff(red[: count + 1]) > 0.0)
    assert blue[0] > 0.4 and np.all(red[count:] > 0.5)  # red dominates every ring behind


def test_a_star_at_the_edge_of_the_image_keeps_only_the_share_that_falls_inside():
    # A star half a pixel outside a perspective view's left edge: its splat's in-image part only
    # (what a wider view would show there), not its whole flux pushed into the edge column.
    width, height, fov = 64, 64, 60.0
    focal = 0.5 * width / math.tan(math.radians(fov / 2))
    x = -0.5  # image x of the star (pixels from the left edge), on the middle row
    direction = np.array([(x - width / 2) / focal, 0.0, 1.0])
    direction /= np.linalg.norm(direction)
    star = _one_star(direction)
    image = terrell.render(
        None, stars=star, size=(width, height), fov_deg=fov, encoding="linear", exposure_ev=0.0
    ).astype(np.float64)
    px = np.arange(width) + 0.5 - width / 2
    py = height / 2 - (np.arange(height) + 0.5)
    xx, yy = np.meshgrid(px, py)
    solid = focal / (xx * xx + yy * yy + focal * focal) ** 1.5
    seen = _seen_flux(image, solid) @ _LUMA
    # The whole flux, from the same star well inside a wider view.
    wide = terrell.render(
        None, stars=star, size=(width, height), fov_deg=120.0, encoding="linear", exposure_ev=0.0
    ).astype(np.float64)
    focal_wide = 0.5 * width / math.tan(math.radians(60.0))
    whole = _seen_flux(wide, focal_wide / (xx * xx + yy * yy + focal_wide**2) ** 1.5) @ _LUMA
    # The Gaussian's share right of x = 0 for a centre at −0.5 px (σ = 0.7 px, over the 5×5 stamp).
    weights = np.exp(-((np.arange(-3, 2) + 0.5 + 0.5) ** 2) / (2 * 0.7**2))
    inside = weights[np.arange(-3, 2) >= 0].sum() / weights.sum()
    assert seen == pytest.approx(whole * inside, rel=TWO_RENDERS_FLUX_RTOL) and 0.1 < inside < 0.5


def test_a_star_over_a_pole_keeps_its_flux_in_an_equirect_view():
    # Past a pole an equirect's rows go on over it (half a turn round): a star at latitude 89.9° spreads
    # there rather than losing the rows beyond the top edge.
    width, height = 256, 128
    latitude = math.radians(89.9)
    star = _one_star([0.3 * math.cos(latitude), math.sin(latitude), 0.95 * math.cos(latitude)] / np.linalg.norm(
        [0.3 * math.cos(latitude), math.sin(latitude), 0.95 * math.cos(latitude)]))  # fmt: skip
    at_equator = _one_star([0.0, 0.0, 1.0])
    kwargs = dict(projection="equirect", size=(width, height), encoding="linear", exposure_ev=0.0)
    solid = _equirect_solid_angles(width, height)
    polar = _seen_flux(terrell.render(None, stars=star, **kwargs), solid) @ _LUMA
    equatorial = _seen_flux(terrell.render(None, stars=at_equator, **kwargs), solid) @ _LUMA
    assert polar == pytest.approx(equatorial, rel=TWO_RENDERS_FLUX_RTOL)


def test_automatic_exposure_with_a_sky_is_the_panoramas_in_absolute_units():
    # At rest the CMB adds nothing visible: the composite is the panorama × panorama_radiance, so its
    # log-average exposure is the panorama's own (terrell.auto_exposure_ev) less log2 of that radiance.
    panorama = terrell.Panorama(np.full((32, 64, 3), 0.4, dtype=np.float32))
    view = terrell.View(fov_deg=90.0)
    radiance = 2.5e-8
    own = terrell.auto_exposure_ev(panorama, view)
    with_sky = terrell.auto_exposure_ev(panorama, view, sky=Sky(cmb=True, panorama_radiance=radiance))
    assert with_sky == pytest.approx(own - math.log2(radiance), abs=SAME_EV_ATOL)


def test_a_star_field_copies_what_it_is_given():
    directions = np.array([[0.0, 0.0, 1.0]])
    temperature = np.array([5000.0])
    field = StarField(directions, temperature, np.array([1.0]))
    # The caller's arrays stay writable and the field's own (read-only) copies do not follow them.
    directions[0, 2] = 5.0
    temperature[0] = 6000.0
    assert field.directions[0, 2] == 1.0 and field.temperature_k[0] == 5000.0
    assert not field.directions.flags.writeable


def test_every_effect_treats_a_star_as_its_definition_says():
    # geometry: the rest flux and colour; searchlight: that × D⁻² (a point source's bolometric factor);
    # doppler: full's colour at the rest luminance; full: D²·Ω·B(λ, T/D) (tested above).
    width, height, beta = 256, 128, 0.9
    direction = np.array([0.3, 0.1, 1.0]) / np.linalg.norm([0.3, 0.1, 1.0])
    star = _one_star(direction, temperature=6500.0)
    solid = _equirect_solid_angles(width, height)
    flux = {effects: _seen_flux(terrell.render(None, stars=star, beta=beta, projection="equirect", size=(width, height),
                                               effects=effects, encoding="linear", exposure_ev=0.0), solid)
            for effects in ("geometry", "searchlight", "doppler", "full")}  # fmt: skip
    doppler = math.sqrt(1.0 - beta * beta) / (1.0 + beta * direction[2])  # 1/(γ(1 + β·d)), motion along +z
    rest = reference_xyz(np.array(6500.0)) @ _XYZ_TO_RGB.T * star.solid_angle_sr[0]
    np.testing.assert_allclose(flux["geometry"], rest, rtol=STAR_FLUX_RTOL)
    np.testing.assert_allclose(flux["searchlight"], rest * doppler**-2, rtol=STAR_FLUX_RTOL)
    assert flux["doppler"] @ _LUMA == pytest.approx(rest @ _LUMA, rel=STAR_FLUX_RTOL)
    np.testing.assert_allclose(
        flux["doppler"] / flux["doppler"].sum(), flux["full"] / flux["full"].sum(), rtol=STAR_FLUX_RTOL
    )
    assert doppler < 0.5
