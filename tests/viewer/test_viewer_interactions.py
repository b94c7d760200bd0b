"""The web viewer's interactions in a real browser (Chromium, WebGL2 in software): the screenshot button,
opening a panorama by drag-and-drop and by the open… button (and the error of a bad file), the keys,
pinch zoom, fullscreen and shift-click to set the heading.

The tests that open a panorama use a server of their own (one for the module): the page decodes a JPEG
or PNG itself, and sends any other file to the server, which decodes it.
"""

from __future__ import annotations

import re
import urllib.parse

import colour
import cv2
import numpy as np
import pytest
from tolerances import GESTURE_DEG_ATOL
from viewer_actions import drop_file, poll, solid_png

# --- helpers ----------------------------------------------------------------------------------------------


def open_small(viewer, query: str = ""):
    """Open the page with a tiny drawing buffer (its CSS size, which the controls use, stays 800×600):
    each control's frame then renders fast in software."""
    viewer.open(query)
    viewer.page.evaluate("terrell.setCanvasSize(32, 18)")
    return viewer


def query_params(page) -> dict[str, list[str]]:
    return urllib.parse.parse_qs(urllib.parse.urlparse(page.url).query)


@pytest.fixture
def upload_viewer(viewer, upload_server):
    """conftest's ``viewer`` page, opening ``upload_server``'s viewer."""
    viewer.base = upload_server.url
    return viewer


def network_errors_only(errors: list[str]) -> list[str]:
    """The errors other than the console's report of a failed request (expected for a bad upload)."""
    return [e for e in errors if "Failed to load resource" not in e]


# --- screenshot ---------------------------------------------------------------------------------------


def test_screenshot_downloads_the_frame_as_png(viewer):
    viewer.open("beta=0.5&look=20,-5,0&effects=searchlight&exposure=-1")
    page = viewer.page
    page.evaluate("terrell.setCanvasSize(256, 144)")
    viewer.render()
    with page.expect_download() as info:
        page.click("#screenshot")
    download = info.value
    # The panorama's name (less any extension) and the speed, as a PNG. (The shared server's current
    # panorama is the summit unless another module's test opened a file on it first.)
    name = page.evaluate("terrell.info().panorama.name")
    assert download.suggested_filename == re.sub(r"\.[a-z]+$", "", name) + "-beta0.5.png"
    data = open(download.path(), "rb").read()
    assert data[:8] == b"\x89PNG\r\n\x1a\n"
    decoded = cv2.imdecode(np.frombuffer(data, dtype=np.uint8), cv2.IMREAD_UNCHANGED)
    assert decoded is not None and decoded.dtype == np.uint8
    assert decoded.shape[:2] == (144, 256)
    if decoded.ndim == 3 and decoded.shape[2] == 4:
        assert (decoded[:, :, 3] == 255).all()  # an opaque canvas (alpha: false)
    rgb = decoded[:, :, 2::-1] if decoded.ndim == 3 else np.repeat(decoded[:, :, None], 3, axis=2)
    # The same frame, pixel for pixel: the canvas is sRGB 8 bit and PNG is lossless.
    pixels = viewer.pixels()
    assert rgb.std() > 1  # a real image, not a blank canvas
    assert np.array_equal(rgb, pixels)
    assert viewer.errors == []


# --- opening a panorama -------------------------------------------------------------------------------

COLOUR = (200, 120, 40)
#: The URL writes numbers to four decimals (trailing zeros dropped): a unit in the last.
URL_FOUR_DECIMALS_ATOL = 1e-4
#: The heading picked at a clicked pixel (degrees): the click lands within half a pixel of the point aimed
#: at (0.06° in a 90° view 800 px wide).
CLICKED_HEADING_DEG_ATOL = 0.1


def assert_solid(pixels: np.ndarray, rgb) -> None:
    difference = np.abs(pixels.astype(int) - np.array(rgb))
    assert difference.max() <= 1, (difference.max(), pixels.reshape(-1, 3)[difference.max(axis=2).argmax()])


def test_drop_a_local_panorama(upload_viewer, upload_server):
    viewer = upload_viewer.open()
    page = viewer.page
    requests = []
    page.on("request", lambda r: requests.append(r.url))
    drop_file(page, solid_png(COLOUR), "orange.png")
    poll(page, "terrell.info().panorama.name", lambda name: name == "orange.png")
    # The browser decoded it itself: nothing went to the server.
    assert not [url for url in requests if "upload" in url]
    assert page.evaluate("[terrell.info().panorama.width, terrell.info().panorama.height]") == [64, 32]
    assert "orange.png (64×32)" in page.inner_text("#hud-name")
    assert "opened orange.png" in page.inner_text("#message")
    # β = 0, geometry: every pixel is the file's colour (decoded to linear light and encoded back).
    page.evaluate("terrell.setCanvasSize(96, 54)")
    viewer.render()
    assert_solid(viewer.pixels(), COLOUR)
    # A screenshot is named after the file, without its extension.
    with page.expect_download() as info:
        page.click("#screenshot")
    assert info.value.suggested_filename == "orange-beta0.png"
    # A new page opens the site's own panorama: a dropped file is the page's alone.
    other = type(viewer)(page.context.browser, upload_server.url).open()
    try:
        assert other.page.evaluate("terrell.info().panorama.name") == "summit-512"
    finally:
        other.close()
    assert viewer.errors == []


def test_drop_an_hdr_panorama_goes_to_the_server(upload_viewer, tmp_path):
    # A Radiance file the browser cannot decode: terrell view's server decodes it, as terrell reads it.
    viewer = upload_viewer.open()
    page = viewer.page
    path = tmp_path / "glow.hdr"
    assert cv2.imwrite(str(path), np.full((16, 32, 3), (0.25, 0.5, 2.0), dtype=np.float32))
    drop_file(page, path.read_bytes(), "glow.hdr", mime="application/octet-stream")
    poll(page, "terrell.info().panorama.name", lambda name: name == "glow.hdr")
    assert page.evaluate("terrell.info().panorama.format") == "rgb16f-le"
    page.evaluate("terrell.setCanvasSize(32, 18)")
    viewer.render()
    # Linear (0.5, 0.5, 0.25) × 2^0 through the clip tone map: sRGB codes 255, 255, 188 (the file's BGR).
    expected = np.rint(255 * colour.models.eotf_inverse_sRGB(np.minimum([2.0, 0.5, 0.25], 1.0))).astype(int)
    assert_solid(viewer.pixels(), tuple(expected))
    assert viewer.errors == []


def test_dropping_a_bad_file_shows_an_error_and_keeps_the_panorama(upload_viewer):
    viewer = upload_viewer.open()
    page = viewer.page
    page.evaluate("terrell.setCanvasSize(96, 54)")
    viewer.render()
    image_before = viewer.pixels()
    name_before = page.evaluate("terrell.info().panorama.name")
    garbage = np.random.default_rng(7).integers(0, 256, 4096, dtype=np.uint8).tobytes()
    for name in ("x.png", "x.exr"):  # the browser's decoder, then the server's
        drop_file(page, garbage, name)
        # The page reports the error in its message box (class "error"), naming the file.
        poll(page, "document.getElementById('message').className", lambda kind: kind == "error")
        message = poll(
            page,
            "document.getElementById('message').textContent",
            lambda text, name=name: text.startswith(f"cannot open {name}:"),
        )
        assert page.is_visible("#message")
        assert len(message) > len(f"cannot open {name}: ")  # with the decoder's reason
        page.evaluate("document.getElementById('message').className = ''")
        # The old panorama stays.
        assert page.evaluate("terrell.info().panorama.name") == name_before
        viewer.render()
        assert np.array_equal(viewer.pixels(), image_before)
    # (The console reports the failed upload, HTTP 400; nothing else went wrong.)
    assert network_errors_only(viewer.errors) == []


def test_open_button_opens_a_file_chooser(upload_viewer, tmp_path):
    viewer = upload_viewer.open()
    page = viewer.page
    path = tmp_path / "teal.png"
    path.write_bytes(solid_png((30, 160, 150), size=(128, 64)))
    with page.expect_file_chooser() as info:
        page.click("#open")
    chooser = info.value
    assert not chooser.is_multiple()
    assert chooser.element.evaluate("el => el.id") == "file"
    chooser.set_files(str(path))
    poll(page, "terrell.info().panorama.name", lambda name: name == "teal.png")
    assert page.evaluate("[terrell.info().panorama.width, terrell.info().panorama.height]") == [128, 64]
    page.evaluate("terrell.setCanvasSize(96, 54)")
    viewer.render()
    assert_solid(viewer.pixels(), (30, 160, 150))
    # The input is cleared, so choosing the same file again opens it again.
    assert page.evaluate("document.getElementById('file').value") == ""
    assert viewer.errors == []


# --- keys -------------------------------------------------------------------------------------------------


def test_arrow_and_zoom_keys(viewer):
    open_small(viewer)
    page = viewer.page
    page.locator("#view").focus()
    step = 90 / 18  # the page's step: a eighteenth of the field of view
    page.keyboard.press("ArrowLeft")
    assert viewer.state()["look"] == pytest.approx([-step, 0, 0])
    assert query_params(page)["look"] == ["-5,0,0"]
    page.keyboard.press("ArrowUp")
    page.keyboard.press("ArrowUp")
    assert viewer.state()["look"] == pytest.approx([-step, 2 * step, 0])
    page.keyboard.press("ArrowRight")
    page.keyboard.press("ArrowRight")
    page.keyboard.press("ArrowDown")
    assert viewer.state()["look"] == pytest.approx([step, step, 0])
    assert query_params(page)["look"] == ["5,5,0"]
    # Looking up stops at the zenith.
    for _ in range(20):
        page.keyboard.press("ArrowUp")
    assert viewer.state()["look"][1] == 90
    # + zooms in, - zooms out, by 10 % of the field of view; the step follows the field of view.
    page.keyboard.press("+")
    assert viewer.state()["fov"] == pytest.approx(90 / 1.1)
    assert query_params(page)["fov"] == [f"{90 / 1.1:.4f}".rstrip("0")]
    page.keyboard.press("ArrowLeft")
    assert viewer.state()["look"][0] == pytest.approx(step - 90 / 1.1 / 18)
    page.keyboard.press("-")
    page.keyboard.press("-")
    assert viewer.state()["fov"] == pytest.approx(90 * 1.1)
    assert float(query_params(page)["fov"][0]) == pytest.approx(99, abs=URL_FOUR_DECIMALS_ATOL)
    # Keys typed into a field of the panel are the field's, not the view's.
    state = viewer.state()
    page.locator("#exposure").focus()
    page.keyboard.press("-")
    page.keyboard.press("ArrowLeft")
    assert viewer.state() == state
    assert viewer.errors == []


# --- pinch --------------------------------------------------------------------------------------------


def touch(cdp, kind: str, points) -> None:
    cdp.send(
        "Input.dispatchTouchEvent",
        {"type": kind, "touchPoints": [{"x": x, "y": y, "id": i} for i, (x, y) in enumerate(points)]},
    )


def test_pinch_zooms(viewer):
    open_small(viewer)
    page = viewer.page
    cdp = page.context.new_cdp_session(page)
    # Spreading two fingers from 100 px to 200 px apart zooms in: the field of view halves.
    touch(cdp, "touchStart", [(300, 300), (400, 300)])
    touch(cdp, "touchMove", [(275, 300), (425, 300)])
    touch(cdp, "touchMove", [(250, 300), (450, 300)])
    touch(cdp, "touchEnd", [])
    state = poll(page, "terrell.state()", lambda s: s["fov"] != 90)
    assert state["fov"] == pytest.approx(45, abs=GESTURE_DEG_ATOL)
    assert state["look"] == [0, 0, 0]  # a pinch is no drag
    assert query_params(page)["fov"] == ["45"]
    # Pinching them together (216 → 72 px apart) zooms out, by the ratio of the distances.
    touch(cdp, "touchStart", [(280, 200), (400, 380)])
    touch(cdp, "touchMove", [(320, 260), (360, 320)])
    touch(cdp, "touchEnd", [])
    state = poll(page, "terrell.state()", lambda s: s["fov"] > 45)
    assert state["fov"] == pytest.approx(135, abs=GESTURE_DEG_ATOL)
    assert state["look"] == [0, 0, 0]
    # One finger drags the view as the mouse does: 80 px of a 135° view 800 px wide is 13.5°.
    touch(cdp, "touchStart", [(300, 300)])
    touch(cdp, "touchMove", [(380, 300)])
    touch(cdp, "touchEnd", [])
    state = poll(page, "terrell.state()", lambda s: s["look"][0] != 0)
    assert state["look"][0] == pytest.approx(-13.5, abs=GESTURE_DEG_ATOL)
    assert state["fov"] == pytest.approx(135, abs=GESTURE_DEG_ATOL)
    assert viewer.errors == []


# --- fullscreen ---------------------------------------------------------------------------------------

#: Records the elements asked to go fullscreen, and the exits, then does them (headless Chromium does).
RECORD_FULLSCREEN = """
window.__fullscreen = [];
const request = Element.prototype.requestFullscreen;
Element.prototype.requestFullscreen = function (...args) {
  window.__fullscreen.push(this === document.documentElement ? "html" : (this.id || this.tagName));
  return request.apply(this, args);
};
const exit = Document.prototype.exitFullscreen;
Document.prototype.exitFullscreen = function (...args) {
  window.__fullscreen.push("exit");
  return exit.apply(this, args);
};
"""


def test_fullscreen_button_enters_and_exits(viewer):
    viewer.page.add_init_script(RECORD_FULLSCREEN)
    open_small(viewer)
    page = viewer.page
    page.click("#fullscreen")
    # The whole page goes fullscreen (the canvas with the HUD and the controls over it).
    assert poll(page, "document.fullscreenElement === document.documentElement", bool)
    assert page.evaluate("__fullscreen") == ["html"]
    page.click("#fullscreen")
    assert poll(page, "document.fullscreenElement === null", bool)
    assert page.evaluate("__fullscreen") == ["html", "exit"]
    assert page.is_hidden("#message")  # no error reported
    assert viewer.errors == []


# --- shift-click --------------------------------------------------------------------------------------


def shift_click(page, x: float, y: float) -> None:
    page.keyboard.down("Shift")
    page.mouse.click(x, y)
    page.keyboard.up("Shift")


def test_shift_click_sets_the_heading_and_the_lock_holds_it(viewer):
    open_small(viewer, "beta=0.6&look=30,0,0")
    page = viewer.page
    box = page.locator("#view").bounding_box()
    cx, cy = box["x"] + box["width"] / 2, box["y"] + box["height"] / 2
    # At the centre, along the view: aberration leaves the direction of motion where it is.
    shift_click(page, cx, cy)
    state = viewer.state()
    assert state["heading"] == pytest.approx([30, 0], abs=CLICKED_HEADING_DEG_ATOL)
    assert state["look"] == [30, 0, 0]  # a shift-click does not drag
    assert [float(v) for v in query_params(page)["heading"][0].split(",")] == pytest.approx(
        [30, 0], abs=CLICKED_HEADING_DEG_ATOL
    )
    assert page.is_checked("#lock-heading")
    assert "yaw 30.0°" in page.inner_text("#heading-text")
    # Dragging the view with the heading locked turns the view, not the heading.
    page.mouse.move(cx - 100, cy)
    page.mouse.down()
    page.mouse.move(cx + 60, cy + 40, steps=4)
    page.mouse.up()
    state = viewer.state()
    assert state["look"][0] == pytest.approx(30 - 160 * 90 / box["width"], abs=GESTURE_DEG_ATOL)
    assert state["look"][1] == pytest.approx(40 * 90 / box["width"], abs=GESTURE_DEG_ATOL)
    assert state["heading"] == pytest.approx([30, 0], abs=CLICKED_HEADING_DEG_ATOL)
    assert [float(v) for v in query_params(page)["heading"][0].split(",")] == pytest.approx(
        [30, 0], abs=CLICKED_HEADING_DEG_ATOL
    )
    assert viewer.errors == []


def test_shift_click_off_centre_at_rest_heads_at_the_clicked_direction(viewer):
    """At β = 0 the clicked pixel's direction is its camera ray: yaw = look + atan(dx / f)."""
    open_small(viewer, "look=30,0,0")
    page = viewer.page
    box = page.locator("#view").bounding_box()
    focal = 0.5 * box["width"] / np.tan(np.radians(45))
    dx, dy = -150, 0
    shift_click(page, box["x"] + box["width"] / 2 + dx, box["y"] + box["height"] / 2 + dy)
    heading = viewer.state()["heading"]
    assert heading == pytest.approx([30 + np.degrees(np.arctan(dx / focal)), 0], abs=CLICKED_HEADING_DEG_ATOL)
    assert viewer.errors == []
