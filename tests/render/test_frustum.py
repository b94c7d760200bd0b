"""Off-axis perspective frusta through the whole renderer (docs/design.md §2, "Perspective"): the
panorama's footprint filter, full colour, the stars, the CMB's apex and automatic exposure.

Oracles independent of the frustum's code:

1. **Crops.** An integer-pixel crop of a symmetric wide view is the frustum of the crop's edges (the
   atan of its tangent-plane edges): its pixel centres are the wide view's, so every pixel is the wide
   view's pixel, to the rounding of tan(atan(t)). The wide view is the ordinary ``fov_deg`` view,
   whose renders the golden hashes hold bit for bit.
2. **A quarter turn.** Rolled by +90°, a frustum (l, r, u, d) on W × H is seen by the frustum
   (−u, −d, r, l) on H × W as the first image turned anticlockwise (``np.rot90``): the camera's right
   becomes its down. Pixels that are not square then exchange their axes, so a footprint, a pixel's
   solid angle or a splat that mixed up f_x and f_y would break the symmetry.
3. **Exact solid angles.** A star's flux read back as Σ radiance × the pixel's solid angle, that
   solid angle the tangent plane's, 1/(f_x f_y)·(1 + X² + Y²)^(−3/2), itself checked against the
   exact solid angle of each pixel's rectangle on the tangent plane.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from planck_reference import REFERENCE_RTOL, reference_xyz
from tolerances import FLOAT32_ROUNDOFF, ROUNDOFF, SAME_EV_ATOL, SPLAT_ACCUMULATION_RTOL

import terrell
from terrell import options
from terrell.colour.equal_energy import SPECTRUM_NORMALISATION, XYZ_E_TO_LINEAR_SRGB
from terrell.constants import REC709_LUMA
from terrell.projections.camera import forward_vector, orientation_matrix
from terrell.render.sky_composite import Sky
from terrell.render.stars import STAR_PSF_RADIUS_PX
from terrell.sky import StarField
from terrell.sky.celestial import CELESTIAL_TO_WORLD

#: The wide view the crops are cut from. Its height is odd so that no pixel centre lies where
#: |x − W/2| = |y − H/2|: there the view's footprint is exactly round (the perspective map, the
#: rotation and the aberration are all conformal), the anisotropic filter's longer axis flips between
#: x and y, and which one a tie takes is decided by rounding alone (docs/design.md §8). With an even
#: height (96×64) 2 % of the pixel centres lie on that set, and a third of them flip.
WIDE_SIZE = (96, 63)
WIDE_FOV_DEG = 100.0
#: Crops (i0, i1, j0, j1) of the wide view, pixel columns i0 … i1 − 1 and rows j0 … j1 − 1: the whole
#: view (a symmetric frustum), one left of centre, a corner one wholly right of and below the axis,
#: a short wide strip, and two columns across the centre.
CROPS = [(0, 96, 0, 63), (10, 50, 5, 37), (61, 96, 30, 63), (0, 17, 40, 47), (47, 49, 0, 63)]
#: The motion and look of the crop views: fast, off the view's axis, turned and tilted.
MOTION = dict(beta=0.9, heading_deg=(25.0, 10.0))
LOOK_DEG = (10.0, -5.0, 0.0)

#: A Quest-like eye (OpenXR XrFovf, degrees) on a small image: asymmetric, pixels 18 % taller than
#: wide (f_x/f_y ≈ 1.175), rolled so that its axes are not the world's.
QUEST_FRUSTUM_DEG = (-52.0, 43.0, 48.0, -53.0)
QUEST_SIZE = (64, 60)
QUEST_LOOK_DEG = (10.0, -5.0, 20.0)

#: A pixel against its oracle, relative to the pixel's largest channel: the rays agree to ~1e-15
#: (tan∘atan, or cos(π/2) ≈ 6e-17 in a quarter turn), which the float64 pipeline carries to ~1e-15 of
#: the pixel's scale (in a channel that the gamut mapping cancels to ~1e-18, as that absolute residue),
#: and the float32 output rounds to the same float or its neighbour: a few float32 ulps.
PIXEL_RTOL = FLOAT32_ROUNDOFF

#: The stars' magnitude limit (as seen): about 150 stars in the wide view at β = 0.9 ahead.
MAGNITUDE_LIMIT = 4.5
#: The CMB's rapidity for the apex tests: γ = 1000, the spot ~1/γ = 1e-3 rad, a 20th of a pixel.
APEX_RAPIDITY = math.acosh(1000.0)

#: A star's flux read back against the reference: the reference's own quadrature error plus float32
#: accumulation over the 25 pixels of a splat (as tests/render/test_stars.py).
STAR_FLUX_RTOL = REFERENCE_RTOL + SPLAT_ACCUMULATION_RTOL
#: The solid angle at a pixel's centre against the pixel's exact solid angle, for the Quest eye (a
#: pixel ~1/50 of the tangent plane): the midpoint rule errs by ~(Δ²/24)·|∇²g|/g with
#: g = (1 + X² + Y²)^(−3/2), measured ≤ 1.3e-4 over the image.
CENTRE_RULE_RTOL = 2e-4
#: The Quest view differs from its own quarter turn by more than this (linear units): the comparison of
#: a turned frustum with the turned image can fail.
QUARTER_TURN_DIFFERENCE = 0.1
#: A star's splat centroid (radiance-weighted) against where the star lands, in pixels: the pixels'
#: solid angles differ only slightly over the splat's 5 px.
NON_SQUARE_CENTROID_PX = 0.1
#: The frustum's exposure differs from the ordinary view's by more than this (EV): the test tells which
#: view was measured.
FRUSTUM_EXPOSURE_DIFFERENCE_EV = 0.25

_LUMA = np.array(REC709_LUMA)
_XYZ_TO_RGB = XYZ_E_TO_LINEAR_SRGB / SPECTRUM_NORMALISATION


def _wide_focal() -> float:
    return 0.5 * WIDE_SIZE[0] / math.tan(math.radians(WIDE_FOV_DEG / 2))


def _crop_frustum_deg(i0: int, i1: int, j0: int, j1: int) -> tuple[float, float, float, float]:
    """The frustum (left, right, up, down), degrees, of the crop's edges in the wide view's tangent plane."""
    width, height = WIDE_SIZE
    focal = _wide_focal()
    edges = ((i0 - width / 2) / focal, (i1 - width / 2) / focal, (height / 2 - j0) / focal, (height / 2 - j1) / focal)
    return tuple(math.degrees(math.atan(t)) for t in edges)  # type: ignore[return-value]


def _quarter_turn(frustum_deg, size, look_deg):
    """The view that sees the image turned anticlockwise: rolled +90°, (l, r, u, d) → (−u, −d, r, l)."""
    left, right, up, down = frustum_deg
    return (-up, -down, right, left), (size[1], size[0]), (look_deg[0], look_deg[1], look_deg[2] + 90.0)


def _assert_same_pixels(actual: np.ndarray, expected: np.ndarray) -> None:
    """Pixel for pixel within PIXEL_RTOL of each expected pixel's largest channel (and something to compare)."""
    assert actual.shape == expected.shape
    expected = expected.astype(np.float64)
    scale = np.abs(expected).max(axis=-1, keepdims=True)
    assert scale.max() > 0.0
    excess = np.abs(actual.astype(np.float64) - expected) - PIXEL_RTOL * scale
    worst = np.unravel_index(excess.argmax(), excess.shape)
    assert excess.max() <= 0.0, f"{int((excess > 0).any(axis=-1).sum())} pixels differ, the worst at {worst}"


def _tangents(frustum_deg, width, height, x, y):
    """Tangent-plane coordinates (X, Y) of image points (x, y) (design §2's mapping)."""
    tan_left, tan_right, tan_up, tan_down = np.tan(np.radians(frustum_deg))
    return tan_left + (x / width) * (tan_right - tan_left), tan_up - (y / height) * (tan_up - tan_down)


def _pixel_solid_angles(frustum_deg, width, height) -> np.ndarray:
    """Each pixel's solid angle at its centre: dX dY / (1 + X² + Y²)^(3/2) with dX = 1/f_x, dY = 1/f_y."""
    tan_left, tan_right, tan_up, tan_down = np.tan(np.radians(frustum_deg))
    x, y = np.meshgrid(np.arange(width) + 0.5, np.arange(height) + 0.5)
    big_x, big_y = _tangents(frustum_deg, width, height, x, y)
    return ((tan_right - tan_left) / width) * ((tan_up - tan_down) / height) / (1.0 + big_x**2 + big_y**2) ** 1.5


def _flux(image: np.ndarray, solid_angles: np.ndarray) -> np.ndarray:
    """Σ radiance × solid angle (rgb): the flux of what was drawn."""
    return (image.astype(np.float64) * solid_angles[..., None]).sum(axis=(0, 1))


def _apex_pixel() -> tuple[float, float]:
    """Where the wide view sees the direction of motion (image x, y)."""
    camera = orientation_matrix(*(math.radians(a) for a in LOOK_DEG)).T @ forward_vector(
        *(math.radians(a) for a in MOTION["heading_deg"])
    )
    focal = _wide_focal()
    return WIDE_SIZE[0] / 2 + focal * camera[0] / camera[2], WIDE_SIZE[1] / 2 - focal * camera[1] / camera[2]


# --- 1. crops of a wide view ---------------------------------------------------------------------


@pytest.mark.parametrize("effects", ["geometry", "full"])
@pytest.mark.parametrize("crop", CROPS)
def test_a_crop_of_a_wide_view_is_the_frustum_of_its_edges(summit, effects, crop):
    i0, i1, j0, j1 = crop
    common = dict(MOTION, look_deg=LOOK_DEG, effects=effects, encoding="linear")
    wide = terrell.render(summit, size=WIDE_SIZE, fov_deg=WIDE_FOV_DEG, **common)
    seen = terrell.render(summit, size=(i1 - i0, j1 - j0), frustum_deg=_crop_frustum_deg(*crop), **common)
    _assert_same_pixels(seen, wide[j0:j1, i0:i1])


def test_stars_in_a_crop_are_the_wide_views_stars(summit):
    i0, i1, j0, j1 = crop = (10, 50, 5, 37)
    common = dict(
        MOTION,
        look_deg=LOOK_DEG,
        stars=StarField.hipparcos(),
        magnitude_limit=MAGNITUDE_LIMIT,
        effects="full",
        encoding="linear",
        exposure_ev=0.0,
    )
    wide = terrell.render(None, size=WIDE_SIZE, fov_deg=WIDE_FOV_DEG, **common)
    frustum = _crop_frustum_deg(*crop)
    seen = terrell.render(None, size=(i1 - i0, j1 - j0), frustum_deg=frustum, **common)
    wide_crop = wide[j0:j1, i0:i1]
    # Some splat crosses the crop's edge: lit pixels on both sides of it, side by side.
    lit = wide.max(axis=-1) > 0.0
    across = [
        lit[j0:j1, i0 - 1] & lit[j0:j1, i0],
        lit[j0:j1, i1 - 1] & lit[j0:j1, i1],
        lit[j0 - 1, i0:i1] & lit[j0, i0:i1],
        lit[j1 - 1, i0:i1] & lit[j1, i0:i1],
    ]
    assert any(a.any() for a in across)
    # Away from the border by the splat's radius, pixel for pixel: splats wholly inside the crop.
    r = STAR_PSF_RADIUS_PX
    _assert_same_pixels(seen[r:-r, r:-r], wide_crop[r:-r, r:-r])
    assert (seen[r:-r, r:-r].max(axis=-1) > 0.0).sum() >= 25  # at least a star's worth inside
    # And the flux within the crop, border included, each image's pixels by their own solid angles.
    # (The wide view's pixels are those of its own edges' frustum, the whole view as a crop.)
    wide_solid = _pixel_solid_angles(_crop_frustum_deg(0, WIDE_SIZE[0], 0, WIDE_SIZE[1]), *WIDE_SIZE)
    np.testing.assert_allclose(
        _flux(seen, _pixel_solid_angles(frustum, i1 - i0, j1 - j0)),
        _flux(wide_crop, wide_solid[j0:j1, i0:i1]),
        rtol=PIXEL_RTOL,
    )


@pytest.mark.parametrize("where", ["inside", "on the first column", "on the last row"])
def test_the_cmb_apex_in_a_crop_is_the_wide_views(where):
    # γ = 1000: the spot is a 20th of a pixel, so its pixels are sampled up to 64² times
    # (terrell.render.apex), tile by tile in each view, the tiles of the crop not the wide view's.
    ax, ay = _apex_pixel()
    ia, ja = int(ax), int(ay)
    crop = {"inside": (ia - 9, ia + 8, ja - 5, ja + 12), "on the first column": (ia, ia + 20, ja - 10, ja + 10),
            "on the last row": (ia - 13, ia + 7, ja - 18, ja + 1)}[where]  # fmt: skip
    i0, i1, j0, j1 = crop
    common = dict(
        cmb=True,
        rapidity=APEX_RAPIDITY,
        heading_deg=MOTION["heading_deg"],
        look_deg=LOOK_DEG,
        effects="full",
        encoding="linear",
        exposure_ev=0.0,
    )
    wide = terrell.render(None, size=WIDE_SIZE, fov_deg=WIDE_FOV_DEG, **common)
    seen = terrell.render(None, size=(i1 - i0, j1 - j0), frustum_deg=_crop_frustum_deg(*crop), **common)
    # The spot is in the crop, and is the wide view's brightest pixel.
    assert np.unravel_index(np.argmax(wide @ _LUMA), wide.shape[:2]) == (ja, ia)
    _assert_same_pixels(seen, wide[j0:j1, i0:i1])


# --- 2. a quarter turn: pixels that are not square --------------------------------------------------


def _quarter_turn_pair(panorama, **kwargs):
    turned_frustum, turned_size, turned_look = _quarter_turn(QUEST_FRUSTUM_DEG, QUEST_SIZE, QUEST_LOOK_DEG)
    first = terrell.render(panorama, size=QUEST_SIZE, frustum_deg=QUEST_FRUSTUM_DEG, look_deg=QUEST_LOOK_DEG, **kwargs)
    turned = terrell.render(panorama, size=turned_size, frustum_deg=turned_frustum, look_deg=turned_look, **kwargs)
    return first, turned


@pytest.mark.parametrize("effects", ["geometry", "full"])
def test_a_quarter_turn_exchanges_the_axes_of_a_frustum(summit, effects):
    first, turned = _quarter_turn_pair(summit, **MOTION, effects=effects, encoding="linear")
    _assert_same_pixels(turned, np.rot90(first))
    # Not a symmetry of any image: the view itself is not its own quarter turn.
    assert (
        np.abs(
            first[: QUEST_SIZE[0] // 2, : QUEST_SIZE[1] // 2].astype(np.float64)
            - np.rot90(first)[: QUEST_SIZE[0] // 2, : QUEST_SIZE[1] // 2]
        ).max()
        > QUARTER_TURN_DIFFERENCE
    )


def test_stars_and_the_cmb_apex_turn_with_a_frustum():
    # The stars' splats (in pixels, divided by each pixel's solid angle) and the apex's refinement
    # (from the pixels' corner rays) turn with the image.
    stars = dict(stars=StarField.hipparcos(), magnitude_limit=MAGNITUDE_LIMIT, **MOTION)
    apex = dict(cmb=True, rapidity=APEX_RAPIDITY, heading_deg=MOTION["heading_deg"])
    for kwargs in (stars, apex):
        first, turned = _quarter_turn_pair(None, **kwargs, effects="full", encoding="linear", exposure_ev=0.0)
        _assert_same_pixels(turned, np.rot90(first))
        assert (first.max(axis=-1) > 0.0).any()


# --- 3. a star's flux through pixels that are not square ----------------------------------------


def _exact_pixel_solid_angles(frustum_deg, width, height) -> np.ndarray:
    """The exact solid angle of each pixel's rectangle [X0, X1] × [Y1, Y0] on the tangent plane z = 1:
    F(X1, Y0) − F(X0, Y0) − F(X1, Y1) + F(X0, Y1) with F(X, Y) = atan(XY / √(1 + X² + Y²))."""
    x_edges, y_edges = np.meshgrid(np.arange(width + 1.0), np.arange(height + 1.0))
    big_x, big_y = _tangents(frustum_deg, width, height, x_edges, y_edges)
    corner = np.arctan(big_x * big_y / np.sqrt(1.0 + big_x**2 + big_y**2))
    # Rows run downwards (Y falls) and columns rightwards (X grows): a positive area each.
    return corner[:-1, 1:] - corner[:-1, :-1] - corner[1:, 1:] + corner[1:, :-1]


def test_the_pixel_solid_angle_of_a_frustum_is_the_tangent_planes():
    width, height = 128, 120
    exact = _exact_pixel_solid_angles(QUEST_FRUSTUM_DEG, width, height)
    np.testing.assert_allclose(_pixel_solid_angles(QUEST_FRUSTUM_DEG, width, height), exact, rtol=CENTRE_RULE_RTOL)
    # The pixels tile the frustum: their sum is its rectangle's solid angle.
    tan_left, tan_right, tan_up, tan_down = np.tan(np.radians(QUEST_FRUSTUM_DEG))

    def corner(big_x, big_y):
        return math.atan(big_x * big_y / math.sqrt(1.0 + big_x**2 + big_y**2))

    whole = (
        corner(tan_right, tan_up) - corner(tan_left, tan_up) - corner(tan_right, tan_down) + corner(tan_left, tan_down)
    )
    assert exact.sum() == pytest.approx(whole, rel=ROUNDOFF)


def test_a_star_keeps_its_flux_through_pixels_that_are_not_square():
    # At rest (geometry: the rest colour and flux Ω·∫B·cmf), anywhere in the Quest eye and at any
    # sub-pixel position: Σ radiance × the pixel's solid angle is the star's flux.
    width, height = 128, 120
    expected = reference_xyz(np.array(6500.0)) @ _XYZ_TO_RGB.T
    solid = _pixel_solid_angles(QUEST_FRUSTUM_DEG, width, height)
    for x, y in ((64.0, 60.0), (20.3, 17.8), (101.55, 95.1), (70.9, 30.25)):
        big_x, big_y = _tangents(QUEST_FRUSTUM_DEG, width, height, x, y)
        direction = np.array([big_x, big_y, 1.0]) / math.sqrt(1.0 + big_x**2 + big_y**2)
        star = StarField((CELESTIAL_TO_WORLD.T @ direction)[None, :], [6500.0], [1.0])
        image = terrell.render(
            None, stars=star, size=(width, height), frustum_deg=QUEST_FRUSTUM_DEG, encoding="linear", exposure_ev=0.0
        )
        np.testing.assert_allclose(_flux(image, solid), expected * star.solid_angle_sr[0], rtol=STAR_FLUX_RTOL)
        # Where the star lands: the splat's centroid is at (x, y).
        weights = image.astype(np.float64) @ _LUMA
        jj, ii = np.mgrid[0:height, 0:width]
        centroid = ((weights * (ii + 0.5)).sum() / weights.sum(), (weights * (jj + 0.5)).sum() / weights.sum())
        assert math.dist(centroid, (x, y)) < NON_SQUARE_CENTROID_PX


# --- automatic exposure, and the fov's part ------------------------------------------------------


def test_automatic_exposure_measures_the_frustums_view(summit):
    # Looking well up (the sky): the log-average of the frustum's own preview, and not the ordinary view's.
    frustum = (-20.0, 25.0, 80.0, 35.0)
    view = terrell.View(beta=0.5, frustum_deg=frustum)
    ev = terrell.auto_exposure_ev(summit, view)
    width = options.AUTO_EXPOSURE_PREVIEW
    height = round(width * 9 / 16)  # auto_exposure_ev's default aspect
    preview = terrell.render(
        summit, beta=0.5, frustum_deg=frustum, size=(width, height), encoding="linear", exposure_ev=0.0
    )
    log_average = math.exp(float(np.mean(np.log(options.LOG_AVERAGE_DELTA + preview.astype(np.float64) @ _LUMA))))
    assert ev == pytest.approx(math.log2(options.AUTO_EXPOSURE_KEY / log_average), abs=SAME_EV_ATOL)
    assert abs(ev - terrell.auto_exposure_ev(summit, terrell.View(beta=0.5))) > FRUSTUM_EXPOSURE_DIFFERENCE_EV
    # With a sky the composite is measured through the same frustum (at rest the CMB adds nothing
    # visible: the panorama's exposure less log2 of its radiance).
    radiance = 2.5e-8
    at_rest = terrell.View(frustum_deg=frustum)
    with_sky = terrell.auto_exposure_ev(summit, at_rest, sky=Sky(cmb=True, panorama_radiance=radiance))
    assert with_sky == pytest.approx(terrell.auto_exposure_ev(summit, at_rest) - math.log2(radiance), abs=SAME_EV_ATOL)


def test_a_symmetric_frustum_is_the_ordinary_view(summit):
    # l = −r, d = −u with tan r / tan u = W / H: the horizontal fov 2r, to rounding.
    width, height = 96, 63
    right = WIDE_FOV_DEG / 2
    up = math.degrees(math.atan(math.tan(math.radians(right)) * height / width))
    common = dict(MOTION, look_deg=LOOK_DEG, size=(width, height), encoding="linear")
    _assert_same_pixels(terrell.render(summit, frustum_deg=(-right, right, up, -up), **common),
                        terrell.render(summit, fov_deg=WIDE_FOV_DEG, **common))  # fmt: skip


def test_with_a_frustum_the_fov_is_not_used(summit):
    common = dict(beta=0.6, frustum_deg=QUEST_FRUSTUM_DEG, size=(16, 15), encoding="linear")
    np.testing.assert_array_equal(
        terrell.render(summit, fov_deg=20.0, **common), terrell.render(summit, fov_deg=170.0, **common)
    )
    assert terrell.View(frustum_deg=QUEST_FRUSTUM_DEG, fov_deg=500.0).frustum_deg == QUEST_FRUSTUM_DEG


# --- validation -----------------------------------------------------------------------------------


@pytest.mark.parametrize(
    "frustum, message",
    [
        ((10.0, -10.0, 20.0, -20.0), r"left < right, got left 10° and right -10°"),
        ((5.0, 5.0, 20.0, -20.0), r"left < right, got left 5° and right 5°"),
        ((-10.0, 10.0, -20.0, 20.0), r"down < up, got up -20° and down 20°"),
        ((-90.0, 10.0, 20.0, -20.0), r"frustum_deg left must be in \(-90°, 90°\), got -90°"),
        ((-10.0, 10.0, 20.0, -95.0), r"frustum_deg down must be in \(-90°, 90°\), got -95°"),
        ((-10.0, 90.0, 20.0, -20.0), r"frustum_deg right must be in \(-90°, 90°\), got 90°"),
        ((math.nan, 10.0, 20.0, -20.0), r"4 finite angles \(left, right, up, down\) in degrees, got \(nan"),
        (
            (-10.0, 10.0, math.inf, -20.0),
            r"4 finite angles \(left, right, up, down\) in degrees, got \(-10.0, 10.0, inf",
        ),
        ((-10.0, 10.0, 20.0), r"4 finite angles \(left, right, up, down\) in degrees, got \(-10.0, 10.0, 20.0\)"),
        ("wide", r"4 angles \(left, right, up, down\) in degrees, got 'wide'"),
        (45.0, r"4 angles \(left, right, up, down\) in degrees, got 45.0"),
    ],
)
def test_a_bad_frustum_is_refused_with_what_was_expected(frustum, message):
    with pytest.raises(ValueError, match=message):
        terrell.View(frustum_deg=frustum)
    with pytest.raises(ValueError, match=message):
        terrell.render(np.full((8, 16, 3), 0.5, np.float32), frustum_deg=frustum, size=(4, 4))
    with pytest.raises(ValueError, match=message):
        terrell.auto_exposure_ev(np.full((8, 16, 3), 0.5, np.float32), frustum_deg=frustum)


@pytest.mark.parametrize("projection", ["equirect", "fisheye"])
def test_a_frustum_needs_the_perspective_projection(projection):
    with pytest.raises(
        ValueError, match=f"frustum_deg is for projection='perspective' only, got projection='{projection}'"
    ):
        terrell.render(
            np.full((8, 16, 3), 0.5, np.float32), projection=projection, frustum_deg=QUEST_FRUSTUM_DEG, size=(4, 4)
        )
