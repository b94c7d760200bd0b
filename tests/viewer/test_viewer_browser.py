"""The web viewer in a real browser (Chromium, WebGL2 in software): it loads cleanly, its GPU render
matches terrell's CPU render of the same view, its URL holds the whole state, and its controls work.

The GPU path samples a half-float copy of terrell's mip pyramid and computes in float32; the CPU path
reads float32 texels and computes in float64. Measured on SwiftShader (256×144, the 512×256 summit):
geometry and searchlight MAE ≤ 0.011/255 (a handful of pixels differ by one code or, at the poles, where
the GPU clamps rows instead of crossing over, by more). Full colour: MAE ≤ 0.12/255; the rare large
differences are colours at which the spectral model is ill-conditioned — near-grey colours whose
dominant wavelength, or the sigmoid fit of near-white sky, moves a lot for a 1e-4 relative change of
the input — so the half-float rounding of the texels (2^-11 relative) moves them. Rendering the CPU view
from a pyramid rounded to float16 shrinks those MAEs by 3–4× (dominant 0.008 → 0.002, sigmoid
0.113 → 0.037), which is how we know the cause.
"""

from __future__ import annotations

import urllib.parse

import numpy as np
import pytest
from tolerances import GESTURE_DEG_ATOL, GPU_EXPOSURE_EV_ATOL
from viewer_states import DEFAULT_STATE, FULL_MAE_BOUND, GEOMETRY_MAE_BOUND, SIZE, cpu_render, gpu_render, mae

import terrell
from terrell.physics.boost import Velocity

#: The heading shift-clicked at the view's centre against the look (degrees): the click lands within a
#: pixel of the centre (0.1° in a 90° view 800 px wide); half a degree is a wide margin.
CENTRE_CLICK_DEG_ATOL = 0.5
#: β from the rapidity slider (JavaScript's Math.tanh of the slider's value) against numpy's tanh: a few
#: ulps; a wide margin.
SLIDER_BETA_RTOL = 1e-9
#: Near β = 1 one slider step is a change of rapidity 1e-4, Δβ = (1 − β²)·1e-4 ≈ 2.5e-9: below this.
FINE_STEP_MAX = 1e-8
#: Each option of the panel changes the picture by more than this MAE (×255).
OPTION_CHANGE_MAE = 1.0

# --- loading ------------------------------------------------------------------------------------------


def test_page_loads_without_errors(viewer):
    viewer.open()
    info = viewer.page.evaluate("terrell.info()")
    assert info["panorama"]["width"] == 512 and info["panorama"]["format"] == "rgb16f-le"
    # A float panorama comes as its levels, one file each; the page read from level 0 on.
    levels = info["site"]["panorama"]["levels"]
    assert [level["width"] for level in levels] == [512 >> k for k in range(len(levels))] and levels[0][
        "url"
    ] == "data/panorama/level-0.bin"
    assert info["site"]["upload"] == "api/upload"
    viewer.render()
    assert viewer.page.evaluate("Number.isFinite(terrell.lastFrameMs)")
    hud = viewer.page.inner_text("#hud")
    assert "β" in hud and "γ" in hud and "apparent" in hud
    assert viewer.errors == []


# --- GPU against CPU ------------------------------------------------------------------------------------

# Measured MAE (×255) on SwiftShader in the comment of each case.
GEOMETRY_CASES = [
    {"beta": 0.0},  # 0.007
    {"beta": 0.5},  # 0.009
    {"beta": 0.9},  # 0.010
    {"beta": 0.99},  # 0.010
    {"beta": 0.9, "look": [-20, 5, 0], "heading": [30, 10]},  # 0.007
    {"beta": 0.7, "projection": "equirect"},  # 0.065 (the poles: rows clamp on the GPU)
    {"beta": 0.5, "projection": "fisheye", "fov": 200, "look": [40, -10, 15]},
    {"beta": 0.5, "effects": "searchlight", "exposure": -2},  # 0.01
    {"beta": 0.9, "effects": "searchlight", "heading": [120, -20], "exposure": -3},  # 0.000
    {"beta": 0.99, "effects": "searchlight", "exposure": "auto"},  # 0.003
    # The controls' top speed (η = 7.25): 1 − β is sent exactly, not formed in float32 on the GPU.
    {"beta": 0.999999},
    {"beta": 0.999999, "effects": "searchlight", "exposure": "auto"},
    {"beta": 0.6, "effects": "searchlight", "exposure": "auto", "tonemap": "reinhard"},  # 0.007
    {"beta": 0.9, "effects": "searchlight", "exposure": -4, "tonemap": "aces", "look": [90, 0, 0], "heading": [0, 0]},
]


@pytest.mark.parametrize("case", GEOMETRY_CASES, ids=lambda c: ",".join(f"{k}={v}" for k, v in c.items()))
def test_geometry_and_searchlight_match_cpu(render_page, small_panorama, case):
    state = {**DEFAULT_STATE, **case}
    gpu = gpu_render(render_page, state)
    cpu = cpu_render(small_panorama, state)
    assert gpu.shape == cpu.shape
    assert mae(gpu, cpu) <= GEOMETRY_MAE_BOUND, mae(gpu, cpu)
    if state["exposure"] == "auto":
        # The GPU measures its own 256-px preview: the same EV as terrell's auto_exposure_ev.
        ev = terrell.auto_exposure_ev(
            small_panorama,
            aspect=SIZE[0] / SIZE[1],
            beta=state["beta"],
            look_deg=tuple(state["look"]),
            heading_deg=tuple(state["heading"]) if state["heading"] else None,
            effects=state["effects"],
        )
        assert render_page.page.evaluate("terrell.exposureEv()") == pytest.approx(ev, abs=GPU_EXPOSURE_EV_ATOL)


FULL_CASES = [
    {"beta": 0.0},  # 0.007
    {"beta": 0.5},  # 0.008
    {"beta": 0.9, "exposure": -6},  # 0.007
    {"beta": 0.9, "look": [180, 0, 0], "heading": [0, 0]},  # 0.000 (behind: redshifted to black)
    {"beta": 0.99, "exposure": "auto"},  # 0.004
    {"beta": 0.9, "exposure": -6, "spectrum": "primaries"},  # 0.000
    {"beta": 0.9, "exposure": -6, "spectrum": "gaussian"},  # 0.000
    {"beta": 0.9, "exposure": -6, "spectrum": "fourier"},  # 0.002
    {"beta": 0.9, "exposure": -6, "spectrum": "sigmoid"},  # 0.113
    {"beta": 0.6, "exposure": "auto", "tonemap": "aces", "heading": [30, 10]},  # 0.012
    {"beta": 0.7, "exposure": "auto", "projection": "fisheye", "fov": 200},  # 0.072
    {"beta": 0.9, "effects": "doppler"},  # 0.013
    {"beta": 0.5, "effects": "doppler", "spectrum": "sigmoid"},
]


@pytest.mark.parametrize("case", FULL_CASES, ids=lambda c: ",".join(f"{k}={v}" for k, v in c.items()))
def test_full_colour_matches_cpu(render_page, small_panorama, case):
    state = {**DEFAULT_STATE, "effects": "full", **case}
    gpu = gpu_render(render_page, state)
    cpu = cpu_render(small_panorama, state)
    assert mae(gpu, cpu) <= FULL_MAE_BOUND, mae(gpu, cpu)
    # All but a few ill-conditioned pixels within one code.
    assert np.percentile(np.abs(gpu.astype(int) - cpu.astype(int)), 99) <= 1


def test_tables_follow_beta(render_page):
    """Moving β beyond the tables' Doppler range fetches new ones (matrix tables depend on D)."""
    render_page.set_state({**DEFAULT_STATE, "effects": "full", "spectrum": "primaries", "beta": 0.3})
    render_page.render()
    low = render_page.page.evaluate("terrell.info().tables.range")
    render_page.set_state({"beta": 0.999})
    render_page.render()
    high = render_page.page.evaluate("terrell.info().tables.range")
    assert high[0] < low[0] and high[1] > low[1]
    lo, hi = Velocity.from_beta((0.0, 0.0, 0.999)).doppler_range
    assert high[0] <= lo * 1.0001 and high[1] >= hi * 0.9999


# --- the URL ----------------------------------------------------------------------------------------------


def test_url_round_trip(viewer):
    query = (
        "beta=0.7&look=10,5,-3&heading=20,-3&fov=70&effects=full&spectrum=sigmoid&exposure=-2.5&tonemap=aces"
        "&projection=fisheye"
    )
    viewer.open(query)
    assert viewer.state() == {
        "beta": 0.7,
        "look": [10, 5, -3],
        "heading": [20, -3],
        "fov": 70,
        "effects": "full",
        "spectrum": "sigmoid",
        "exposure": -2.5,
        "tonemap": "aces",
        "projection": "fisheye",
        "sampling": "anisotropic",
        # No sky (tests/viewer/test_viewer_sky.py has its own round trip).
        "stars": None,
        "cmb": False,
        "sky_frame": "icrs",
        "sky_rotation": None,
        "panorama_radiance": terrell.options.DEFAULT_PANORAMA_RADIANCE,
    }
    viewer.set_state({"beta": 0.95, "exposure": "auto", "heading": None, "projection": "equirect"})
    params = urllib.parse.parse_qs(urllib.parse.urlparse(viewer.page.url).query)
    assert params["beta"] == ["0.95"]
    assert params["exposure"] == ["auto"]
    assert params["projection"] == ["equirect"]
    assert "heading" not in params  # along the view
    assert params["look"] == ["10,5,-3"]
    # The URL reproduces the view in a new page.
    state = viewer.state()
    other = type(viewer)(viewer.page.context.browser, viewer.page.url.split("?")[0])
    try:
        other.open(urllib.parse.urlparse(viewer.page.url).query)
        assert other.state() == state
        assert other.errors == []
    finally:
        other.close()
    assert viewer.errors == []


# --- controls ---------------------------------------------------------------------------------------------


def test_drag_wheel_and_keys(viewer):
    viewer.open()
    page = viewer.page
    box = page.locator("#view").bounding_box()
    x, y = box["x"] + 200, box["y"] + 300
    page.mouse.move(x, y)
    page.mouse.down()
    page.mouse.move(x + 100, y, steps=5)
    page.mouse.up()
    # Dragging right turns the view left: 100 px of a 90° view 800 px wide is 11.25°.
    assert viewer.state()["look"][0] == pytest.approx(-11.25, abs=GESTURE_DEG_ATOL)
    page.mouse.wheel(0, 200)
    fov = viewer.state()["fov"]
    assert fov > 90
    page.locator("#view").focus()
    page.keyboard.press("ArrowRight")
    assert viewer.state()["look"][0] == pytest.approx(-11.25 + fov / 18, abs=GESTURE_DEG_ATOL)
    page.keyboard.press("+")
    assert viewer.state()["fov"] < fov
    # Shift-click fixes the heading on what is seen there (the centre: along the view).
    page.keyboard.down("Shift")
    page.mouse.click(box["x"] + box["width"] / 2, box["y"] + box["height"] / 2)
    page.keyboard.up("Shift")
    heading = viewer.state()["heading"]
    assert heading is not None and heading[0] == pytest.approx(viewer.state()["look"][0], abs=CENTRE_CLICK_DEG_ATOL)
    assert page.is_checked("#lock-heading")
    page.uncheck("#lock-heading")
    assert viewer.state()["heading"] is None
    assert viewer.errors == []


def test_rapidity_slider_has_fine_steps_near_one(viewer):
    viewer.open()
    page = viewer.page
    slider = page.locator("#rapidity")
    slider.evaluate("(el) => { el.value = '6'; el.dispatchEvent(new Event('input', {bubbles: true})); }")
    beta = viewer.state()["beta"]
    assert beta == pytest.approx(np.tanh(6.0), rel=SLIDER_BETA_RTOL)
    slider.focus()
    page.keyboard.press("ArrowRight")
    step = viewer.state()["beta"] - beta
    # One slider step near β = 1 is a change of rapidity 1e-4: Δβ = (1 − β²)·1e-4 ≈ 2.5e-9.
    assert 0 < step < FINE_STEP_MAX
    assert viewer.state()["beta"] < 1
    assert page.inner_text("#hud-beta").startswith("0.99998")
    assert viewer.errors == []


def test_toggles_change_the_image(viewer):
    viewer.open("beta=0.9&exposure=-5")
    page = viewer.page
    page.evaluate("terrell.setCanvasSize(256, 144)")
    viewer.render()
    images = {"geometry": viewer.pixels()}
    for selector, value, key in [
        ("#effects", "searchlight", "searchlight"),
        ("#effects", "full", "full"),
        ("#spectrum", "sigmoid", "sigmoid"),
        ("#projection", "fisheye", "fisheye"),
        ("#tonemap", "aces", "aces"),
    ]:
        page.select_option(selector, value)
        viewer.render()
        images[key] = viewer.pixels()
    names = list(images)
    for before, after in zip(names, names[1:], strict=False):
        assert mae(images[before], images[after]) > OPTION_CHANGE_MAE, (before, after)
    state = viewer.state()
    assert (state["effects"], state["spectrum"], state["projection"], state["tonemap"]) == (
        "full",
        "sigmoid",
        "fisheye",
        "aces",
    )
    page.check("#auto-exposure")
    assert viewer.state()["exposure"] == "auto"
    assert viewer.errors == []
