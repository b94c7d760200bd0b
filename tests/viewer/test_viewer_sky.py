"""The viewer's sky in a real browser: the Hipparcos stars as point sprites and the CMB, against
terrell's CPU render of the same state (docs/design.md §4, "Stars"; render/renderer.py _SkyComposite).

Both sides composite the same way: the panorama times its declared radiance plus the CMB, then the
stars, in linear light and absolute units, then one exposure and tone map. The GPU computes in float32
(directions, D, the Planck table's Hermite interpolation in logarithms) and samples a half-float copy of
the panorama; the CPU in float64. Stars are compared where they are: the pixels that the CPU's stars
change by at least :data:`STAR_PIXEL_CODES` codes.
"""

from __future__ import annotations

import urllib.parse

import numpy as np
import pytest
from tolerances import (
    GPU_EXPOSURE_EV_ATOL,
    ROUNDOFF,
    STAR_PIXEL_CODES,
    STAR_PIXEL_SHARE,
    STAR_PIXEL_TOLERANCE_CODES,
)
from viewer_states import gpu_render, view_fields

import terrell
from terrell.constants import REC709_LUMA
from terrell.options import DEFAULT_PANORAMA_RADIANCE, VIEWER_MAX_BETA
from terrell.projections.camera import orientation_matrix
from terrell.render.sky_composite import Sky
from terrell.sky import StarField

SIZE = (256, 144)

#: Mean absolute difference over the star pixels (codes).
STAR_PIXEL_MAE = 0.5
#: Star pixels on one side only (GPU or CPU): those whose change is at the STAR_PIXEL_CODES threshold on
#: one side and a code off it on the other. Measured 0–4 per case; a spurious star is ~25 pixels.
STAR_MASK_MISMATCH = 0.001
STAR_MASK_MISMATCH_PIXELS = 5
#: The sky rotation built here brings a star to the latitude asked for (degrees): float64 through
#: atan2 and arcsin, far below.
TURN_DEG_ATOL = 1e-6

BASE_STATE = {
    "beta": 0.0,
    "look": [0, 0, 0],
    "heading": None,
    "fov": 90,
    "effects": "full",
    "spectrum": "dominant-wavelength",
    "exposure": "auto",
    "tonemap": "clip",
    "projection": "perspective",
    "sampling": "anisotropic",
    "stars": "all",
    "cmb": False,
    "sky_frame": "icrs",
    "sky_rotation": None,
    # A dim photograph, so that the stars stand out (the summit is a daylight photo).
    "panorama_radiance": 1e-10,
}


@pytest.fixture(scope="module")
def stars() -> StarField:
    return StarField.hipparcos()


def cpu_render(panorama, stars: StarField, state: dict, *, with_stars: bool = True, exposure_ev=None) -> np.ndarray:
    """terrell.render of the viewer's state with its sky (or without its stars)."""
    exposure_ev = state["exposure"] if exposure_ev is None else exposure_ev
    if not with_stars and not state["cmb"]:
        # No sky at all: the panorama in its own units, so its radiance goes into the exposure.
        return cpu_render(
            panorama,
            stars,
            {**state, "stars": None, "panorama_radiance": 1.0},
            exposure_ev=exposure_ev + np.log2(state["panorama_radiance"]),
        )
    return terrell.render(
        panorama,
        size=SIZE,
        exposure_ev=exposure_ev,
        tonemap=state["tonemap"],
        **view_fields(state),
        stars=stars if with_stars and state["stars"] is not None else None,
        cmb=state["cmb"],
        sky_frame=state["sky_frame"],
        sky_rotation_deg=tuple(state["sky_rotation"]) if state["sky_rotation"] else None,
        magnitude_limit=state["stars"] if isinstance(state["stars"], (int, float)) else None,
        panorama_radiance=state["panorama_radiance"],
    )


def gpu_without_stars(page, state: dict, ev: float) -> np.ndarray:
    """The GPU's view of the state without its stars at exposure ``ev`` (no sky at all: the panorama in
    its own units, its radiance in the exposure, as :func:`cpu_render` does)."""
    if state["cmb"]:
        return gpu_render(page, {**state, "stars": None, "exposure": ev})
    return gpu_render(
        page,
        {**state, "stars": None, "panorama_radiance": 1.0, "exposure": ev + float(np.log2(state["panorama_radiance"]))},
    )


def star_pixels(with_stars: np.ndarray, without: np.ndarray) -> np.ndarray:
    """The mask of the pixels the stars change by at least STAR_PIXEL_CODES."""
    return np.abs(with_stars.astype(np.int16) - without.astype(np.int16)).max(axis=-1) >= STAR_PIXEL_CODES


STAR_CASES = [
    {"effects": "geometry", "exposure": 33},
    {"effects": "geometry", "exposure": 33, "stars": 3.0},  # a few bright stars: the limit at rest
    {"beta": 0.9, "stars": 2.0, "look": [100, -30, 0]},  # Orion's and Canis Major's brightest, ahead
    {"beta": 0.9},
    {"beta": 0.9, "effects": "searchlight", "heading": [40, 10], "look": [-10, 20, 5]},
    {"beta": 0.99, "effects": "doppler"},
    {"beta": 0.9, "stars": 4.0},  # the seen-magnitude limit
    {"beta": 0.5, "projection": "equirect", "sky_frame": "galactic"},  # over the seam and the poles
    {"beta": 0.5, "projection": "equirect", "look": [0, 0, 0], "sky_rotation": [30, 60, 0], "exposure": 31},
    {"beta": 0.7, "projection": "fisheye", "fov": 200, "look": [120, 30, 0], "cmb": True},
    {"beta": 0.999, "look": [180, -20, 0], "tonemap": "reinhard"},  # behind: red and faint
]


@pytest.mark.parametrize("case", STAR_CASES, ids=lambda c: ",".join(f"{k}={v}" for k, v in c.items()))
def test_stars_match_cpu_at_star_positions(render_page, small_panorama, stars, case):
    state = {**BASE_STATE, **case}
    gpu = gpu_render(render_page, state)
    ev = render_page.page.evaluate("terrell.exposureEv()")
    if state["exposure"] == "auto":
        # The GPU measures the sky's composite on its own preview as auto_exposure_ev does.
        sky = Sky(
            stars=stars,
            cmb=state["cmb"],
            frame=state["sky_frame"],
            panorama_radiance=state["panorama_radiance"],
            rotation_deg=state["sky_rotation"],
            magnitude_limit=state["stars"] if isinstance(state["stars"], (int, float)) else None,
        )
        expected_ev = terrell.auto_exposure_ev(small_panorama, aspect=SIZE[0] / SIZE[1], sky=sky, **view_fields(state))
        assert ev == pytest.approx(expected_ev, abs=GPU_EXPOSURE_EV_ATOL)
    cpu = cpu_render(small_panorama, stars, state, exposure_ev=ev)
    mask = star_pixels(cpu, cpu_render(small_panorama, stars, state, with_stars=False, exposure_ev=ev))
    assert mask.sum() >= 20, f"only {mask.sum()} star pixels"
    diff = np.abs(gpu.astype(np.int16) - cpu.astype(np.int16)).max(axis=-1)[mask]
    share = float((diff <= STAR_PIXEL_TOLERANCE_CODES).mean())
    assert share >= STAR_PIXEL_SHARE, share
    assert diff.mean() <= STAR_PIXEL_MAE, diff.mean()
    # Nor does the GPU draw stars the CPU does not (a magnitude limit, a copy over the seam): the pixels
    # its stars change are the CPU's, but for pixels at the threshold (changed by 2 codes on one side,
    # 3 on the other).
    gpu_mask = star_pixels(gpu, gpu_without_stars(render_page, state, ev))
    print(
        f"{case}: {mask.sum()} star pixels, within ±{STAR_PIXEL_TOLERANCE_CODES}: {share:.4f}, "
        f"±1: {(diff <= 1).mean():.4f}, MAE {diff.mean():.3f}, max {diff.max()}, "
        f"star pixels on one side only {(gpu_mask ^ mask).sum()}"
    )
    assert (gpu_mask ^ mask).sum() <= STAR_MASK_MISMATCH * mask.sum() + STAR_MASK_MISMATCH_PIXELS, (
        (gpu_mask & ~mask).sum(),
        (mask & ~gpu_mask).sum(),
    )
    whole = np.abs(gpu.astype(np.int16) - cpu.astype(np.int16)).max(axis=-1)
    assert (whole <= STAR_PIXEL_TOLERANCE_CODES).mean() >= STAR_PIXEL_SHARE and whole.mean() <= STAR_PIXEL_MAE
    assert render_page.errors == []


def _brightest(stars: StarField, count: int) -> np.ndarray:
    return np.argsort(stars.magnitude)[:count]


def _turn_to_latitude(direction: np.ndarray, latitude_deg: float) -> list[float]:
    """A sky rotation (yaw 0, pitch, roll) that brings ``direction`` to ``latitude_deg``: the roll
    puts it in the x = 0 plane (it is applied first), the pitch then turns it up or down."""
    x, y, _ = direction
    roll = float(np.degrees(np.arctan2(-x, y)))  # R_z(−roll) takes x to 0
    rolled = orientation_matrix(0.0, 0.0, np.radians(roll)) @ direction
    assert abs(rolled[0]) < ROUNDOFF
    pitch = latitude_deg - float(np.degrees(np.arctan2(rolled[1], rolled[2])))
    # R_x(−pitch) turns the angle atan2(y, z) of a direction in that plane by pitch.
    turned = orientation_matrix(0.0, np.radians(pitch), np.radians(roll)) @ direction
    assert abs(np.degrees(np.arcsin(turned[1])) - latitude_deg) < TURN_DEG_ATOL, np.degrees(np.arcsin(turned[1]))
    return [0.0, pitch, roll]


@pytest.mark.parametrize("where", ["seam", "pole"])
def test_a_star_over_the_seam_or_a_pole_goes_on_across_it(render_page, small_panorama, stars, where):
    # Sirius turned onto the equirect seam (0.3 px from it), or another bright star turned to within
    # half a row of the north pole: its splat continues across (the next column round, or the row
    # reflected half a turn round), on the GPU as on the CPU.
    world = stars.directions @ terrell.sky.celestial.sky_to_world("icrs").T
    width, height = SIZE
    if where == "seam":
        index = int(_brightest(stars, 1)[0])
        longitude = np.degrees(np.arctan2(world[index, 0], world[index, 2]))
        rotation = [180.0 - longitude - 0.3 * 360.0 / width, 0.0, 0.0]
    else:
        # Sirius rolled onto the x = 0 plane, then pitched up to 0.6 rows below the pole.
        index = int(_brightest(stars, 1)[0])
        # (and a third of a pixel off the meridian, off a pixel boundary)
        rotation = _turn_to_latitude(world[index], 90.0 - 0.6 * 180.0 / height)
        rotation[0] = 0.37 * 360.0 / width
    state = {
        **BASE_STATE,
        "projection": "equirect",
        "stars": float(stars.magnitude[index]) + 0.01,
        "sky_rotation": rotation,
        "panorama_radiance": 1e-14,
        "effects": "geometry",
    }
    # An exposure that puts the star's brightest pixel at about half of white.
    linear = terrell.render(
        None,
        size=SIZE,
        projection="equirect",
        effects="geometry",
        exposure_ev=0.0,
        encoding="linear",
        stars=stars.brighter_than(state["stars"]),
        sky_rotation_deg=tuple(rotation),
    )
    state["exposure"] = float(np.log2(0.5 / linear.max()))
    gpu = gpu_render(render_page, state)
    cpu = cpu_render(small_panorama, stars, state)
    mask = star_pixels(cpu, cpu_render(small_panorama, stars, state, with_stars=False))
    rows, columns = np.nonzero(mask)
    if where == "seam":
        assert columns.min() == 0 and columns.max() == width - 1, "the star should straddle the seam"
    else:
        # The top row, and its continuation half a turn round.
        top = columns[rows == 0]
        assert top.size and np.ptp(top) > width // 4, "the star should straddle the pole"
    diff = np.abs(gpu.astype(np.int16) - cpu.astype(np.int16)).max(axis=-1)
    assert diff[mask].max() <= STAR_PIXEL_TOLERANCE_CODES, diff[mask].max()
    assert (diff <= STAR_PIXEL_TOLERANCE_CODES).mean() >= STAR_PIXEL_SHARE


def test_the_cmb_ahead_at_the_top_speed_matches_cpu(render_page, small_panorama, stars):
    # At the controls' top speed (γ ≈ 707) the CMB ahead is a ~3900 K blackbody within ~1/γ of the
    # apex: a 1° view shows its glow, a photo of negligible radiance behind it, in Gaussian spectra
    # (they hold no light at the millimetre waves the window sees there; the dominant-wavelength
    # model's flat band reaches 0.85 mm, and D⁻⁵ ≈ 6e15 would make the photo as bright as the glow,
    # its band's edge inside the view: a test of that edge, not of the CMB). The glow spans many
    # stops, so the test tone-maps by luminance (Reinhard): clipping each channel of the overexposed
    # centre would magnify float32 rounding (a gamut-mapped green of exactly 0 at the cold edge, where
    # only the CMFs' red tail sees the spectrum, comes out ~1e-7 of the luminance on the GPU).
    state = {
        **BASE_STATE,
        "beta": VIEWER_MAX_BETA,
        "fov": 1.0,
        "stars": None,
        "cmb": True,
        "panorama_radiance": 1e-12,
        "tonemap": "reinhard",
        "spectrum": "gaussian",
    }
    gpu = gpu_render(render_page, state)
    ev = render_page.page.evaluate("terrell.exposureEv()")
    expected_ev = terrell.auto_exposure_ev(
        small_panorama,
        aspect=SIZE[0] / SIZE[1],
        beta=VIEWER_MAX_BETA,
        fov_deg=1.0,
        effects="full",
        spectrum="gaussian",
        sky=Sky(cmb=True, panorama_radiance=1e-12),
    )
    assert ev == pytest.approx(expected_ev, abs=GPU_EXPOSURE_EV_ATOL)
    cpu = cpu_render(small_panorama, stars, state, exposure_ev=ev)
    assert cpu.mean() > 20  # the glow is there
    diff = np.abs(gpu.astype(np.int16) - cpu.astype(np.int16))
    assert diff.max() <= STAR_PIXEL_TOLERANCE_CODES and diff.mean() <= STAR_PIXEL_MAE, (diff.max(), diff.mean())
    assert render_page.errors == []


def test_the_cmb_spot_smaller_than_a_pixel_matches_cpu(render_page, small_panorama, stars):
    # A 90° view at the top speed: the CMB's ~3900 K spot (~1/γ across) is a tenth of a pixel, so
    # both sides take the mean of many samples over the pixels about the apex (render/apex.py; the
    # shader per pixel, the CPU per 16-pixel tile) rather than the one at each pixel's centre, which
    # at this size falls outside the spot: the glow is there, and the same on both.
    state = {**BASE_STATE, "beta": VIEWER_MAX_BETA, "fov": 90.0, "stars": None, "cmb": True, "panorama_radiance": 1e-12}
    gpu_render(render_page, state)
    ev = render_page.page.evaluate("terrell.exposureEv()")
    expected_ev = terrell.auto_exposure_ev(
        small_panorama,
        aspect=SIZE[0] / SIZE[1],
        beta=VIEWER_MAX_BETA,
        fov_deg=90.0,
        effects="full",
        sky=Sky(cmb=True, panorama_radiance=1e-12),
    )
    assert ev == pytest.approx(expected_ev, abs=GPU_EXPOSURE_EV_ATOL)  # the previews are refined alike
    # Compared at an exposure that puts the spot's pixels at about half scale: the automatic one
    # (+57 EV, for a frame dark but for four pixels) is past the shader's tone-map input limit.
    linear = terrell.render(
        small_panorama, size=SIZE, encoding="linear", **view_fields(state), cmb=True, panorama_radiance=1e-12
    )
    centre = (slice(SIZE[1] // 2 - 2, SIZE[1] // 2 + 2), slice(SIZE[0] // 2 - 2, SIZE[0] // 2 + 2))
    fixed = {
        **state,
        "exposure": float(np.log2(0.5 / (linear[centre] @ np.array(REC709_LUMA)).max())),
        "tonemap": "clip",
    }
    gpu = gpu_render(render_page, fixed)
    cpu = cpu_render(small_panorama, stars, fixed)
    assert cpu[centre].max() > 100  # the glow is there
    diff = np.abs(gpu.astype(np.int16) - cpu.astype(np.int16))
    assert diff.max() <= STAR_PIXEL_TOLERANCE_CODES and diff.mean() <= STAR_PIXEL_MAE, (diff.max(), diff.mean())
    assert render_page.errors == []


def test_sky_url_round_trip_and_controls(viewer):
    query = "beta=0.9&stars=4.5&cmb=1&sky_frame=galactic&sky_rotation=10,-5,2&panorama_radiance=1e-9"
    viewer.open(query)
    state = viewer.state()
    assert (state["stars"], state["cmb"], state["sky_frame"], state["sky_rotation"], state["panorama_radiance"]) == (
        4.5,
        True,
        "galactic",
        [10, -5, 2],
        1e-9,
    )
    page = viewer.page
    assert page.is_checked("#stars") and page.is_checked("#cmb")
    assert page.input_value("#magnitude") == "4.5" and page.input_value("#sky-frame") == "galactic"
    viewer.render()
    assert page.evaluate("terrell.info()")["sky"]["stars"] == 117955
    # The controls: every star, the CMB off, the ICRS frame; the URL follows.
    page.fill("#magnitude", "")
    page.dispatch_event("#magnitude", "change")
    page.uncheck("#cmb")
    page.select_option("#sky-frame", "icrs")
    params = urllib.parse.parse_qs(urllib.parse.urlparse(page.url).query)
    assert params["stars"] == ["all"] and "cmb" not in params and "sky_frame" not in params
    assert params["sky_rotation"] == ["10,-5,2"] and params["panorama_radiance"] == ["1e-9"]
    page.uncheck("#stars")
    state = viewer.state()
    assert state["stars"] is None and not state["cmb"]
    assert "stars" not in urllib.parse.parse_qs(urllib.parse.urlparse(page.url).query)
    # Nonsense in the URL leaves the defaults.
    other = type(viewer)(page.context.browser, page.url.split("?")[0])
    try:
        other.open("stars=bright&cmb=maybe&sky_frame=ecliptic&sky_rotation=1,2&panorama_radiance=-1")
        state = other.state()
        assert (
            state["stars"],
            state["cmb"],
            state["sky_frame"],
            state["sky_rotation"],
            state["panorama_radiance"],
        ) == (None, False, "icrs", None, DEFAULT_PANORAMA_RADIANCE)
        assert other.errors == []
    finally:
        other.close()
    assert viewer.errors == []


def test_the_sky_leaves_no_state_behind(render_page):
    # A view without a sky renders the same before and after views with one (the float target, the
    # last pass's texture unit, the origin and the blending are all put back).
    plain = {
        **BASE_STATE,
        "beta": 0.9,
        "stars": None,
        "cmb": False,
        "exposure": -1,
        "panorama_radiance": DEFAULT_PANORAMA_RADIANCE,
    }
    before = gpu_render(render_page, plain)
    for projection in ("perspective", "equirect"):
        gpu_render(render_page, {**plain, "stars": "all", "cmb": True, "projection": projection, "exposure": "auto"})
    after = gpu_render(render_page, plain)
    np.testing.assert_array_equal(after, before)
    assert render_page.errors == []
