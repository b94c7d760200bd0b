"""The viewer on a phone, in a real browser with Playwright's device emulation (a Pixel 7: a narrow
viewport, touch, a mobile user agent): the controls are a sheet under the view that never covers it,
one finger drags the look and two pinch the zoom (real touch events, through the DevTools protocol),
and the "magic window" follows synthetic ``deviceorientation`` events as terrell's CPU render of the
same look says.

The device's attitude is turned into a look by an independent route: SciPy's rotations (the W3C's
intrinsic Z-X'-Y'' angles of the device in an east-north-up frame), the camera looking out of the back
of the screen, and terrell's own ``orientation_angles``.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation
from tolerances import GESTURE_DEG_ATOL
from viewer_actions import ViewerPage, poll
from viewer_states import DEFAULT_STATE, GEOMETRY_MAE_BOUND, cpu_render, gpu_render, mae

from terrell.projections.camera import orientation_angles

#: A Pixel 7 as Playwright's device list describes it.
PHONE = {
    "viewport": {"width": 412, "height": 839},
    "screen": {"width": 412, "height": 915},
    "device_scale_factor": 2.625,
    "is_mobile": True,
    "has_touch": True,
    "user_agent": (
        "Mozilla/5.0 (Linux; Android 14; Pixel 7) AppleWebKit/537.36 (KHTML, like Gecko) "
        "Chrome/156.0.0.0 Mobile Safari/537.36"
    ),
}

#: A drawing buffer for the render comparisons (small: software WebGL).
SIZE = (128, 160)
#: The look the URL holds at the end of a drag against the drag's (degrees): the URL's rounding.
URL_LOOK_DEG_ATOL = 1e-3
#: The page's look from a device orientation against expected_look's, in degrees: both float64, by
#: different formulas (a few ulps of 360°), with a wide margin.
DEVICE_LOOK_DEG_ATOL = 1e-6
#: Pitch and roll, which a sideways drag leaves to the device, before and after it (degrees): the same
#: reading, rounding only.
HELD_ANGLES_DEG_ATOL = 1e-9


@pytest.fixture
def phone(browser, viewer_server):
    context = browser.new_context(**PHONE)
    page = ViewerPage(browser, viewer_server.url, page=context.new_page())
    page.touch = context.new_cdp_session(page.page)
    yield page
    context.close()


def box(page, selector: str) -> dict:
    return page.page.locator(selector).bounding_box()


def touch(page, kind: str, points: list[tuple[float, float]]) -> None:
    """One touch event of ``points`` (CSS pixels), each finger its own id."""
    page.touch.send(
        "Input.dispatchTouchEvent",
        {"type": kind, "touchPoints": [{"x": x, "y": y, "id": k} for k, (x, y) in enumerate(points)]},
    )


def test_the_controls_are_a_sheet_that_never_covers_the_view(phone):
    phone.open()
    page = phone.page
    width, height = PHONE["viewport"]["width"], PHONE["viewport"]["height"]
    assert page.is_visible("#motion") and page.evaluate(
        "document.getElementById('panel').classList.contains('collapsed')"
    )
    for opened in (False, True):
        view, sheet = box(phone, "#view"), box(phone, "#panel")
        # The sheet is below the view, the whole width, inside the screen; nothing scrolls sideways.
        assert view["y"] + view["height"] <= sheet["y"] + 0.5, (opened, view, sheet)
        assert sheet["y"] + sheet["height"] <= height + 0.5 and sheet["width"] == pytest.approx(width)
        assert page.evaluate("document.documentElement.scrollWidth") <= width
        if not opened:
            closed_height = view["height"]
            page.tap("#panel-toggle")
    # Open, the sheet takes room from the view (at most about half the screen), and every control
    # it holds is reachable inside it.
    assert box(phone, "#view")["height"] < closed_height and box(phone, "#panel")["height"] <= 0.5 * height
    assert page.is_visible("#effects")
    # The drawing buffer follows the view's new size, in device pixels.
    poll(
        page,
        "document.getElementById('view').height",
        lambda h: abs(h - round(box(phone, "#view")["height"] * PHONE["device_scale_factor"])) <= 1,
    )
    assert phone.errors == []


def test_one_finger_drags_two_fingers_pinch(phone):
    phone.open()
    view = box(phone, "#view")
    x, y = view["x"] + view["width"] / 2, view["y"] + view["height"] / 2
    touch(phone, "touchStart", [(x, y)])
    for step in range(1, 6):
        touch(phone, "touchMove", [(x + 20 * step, y)])
    touch(phone, "touchEnd", [])
    # Dragging right turns the view left: 100 px of a 90° view as wide as the screen.
    expected = -100 * 90 / view["width"]
    assert phone.state()["look"][0] == pytest.approx(expected, abs=GESTURE_DEG_ATOL)
    # The URL holds the end of the drag.
    poll(
        phone.page,
        "new URLSearchParams(location.search).get('look')",
        lambda look: look and abs(float(look.split(",")[0]) - expected) < URL_LOOK_DEG_ATOL,
    )
    # Two fingers moving apart from 100 to 200 px: the field of view halves (90° → 45°).
    touch(phone, "touchStart", [(x - 50, y), (x + 50, y)])
    for step in range(1, 6):
        touch(phone, "touchMove", [(x - 50 - 10 * step, y), (x + 50 + 10 * step, y)])
    touch(phone, "touchEnd", [])
    assert phone.state()["fov"] == pytest.approx(45, abs=GESTURE_DEG_ATOL)
    assert phone.errors == []


def expected_look(alpha: float, beta: float, gamma: float) -> tuple[float, float, float]:
    """terrell's look (degrees) of a device at (alpha, beta, gamma), upright portrait screen: its camera
    → east-north-up rotation by SciPy, in terrell's world (x east, y up, z north)."""
    device = Rotation.from_euler("ZXY", [alpha, beta, gamma], degrees=True).as_matrix()
    camera_axes = device @ np.diag([1.0, 1.0, -1.0])  # right, up, and forward out of the back
    world = camera_axes[[0, 2, 1], :]  # (east, north, up) → (x, z, y)
    return tuple(math.degrees(a) for a in orientation_angles(world))


def orientation(page, alpha: float, beta: float, gamma: float) -> None:
    page.page.evaluate(
        "([a, b, g]) => window.dispatchEvent(new DeviceOrientationEvent('deviceorientation', "
        "{alpha: a, beta: b, gamma: g, absolute: false}))",
        [alpha, beta, gamma],
    )


def test_the_magic_window_follows_the_device(phone, small_panorama):
    phone.open("look=25,0,0")
    page = phone.page
    page.tap("#motion")
    poll(page, "document.getElementById('motion').textContent", lambda text: text == "stop motion")
    # The first reading sets where the view starts: the yaw it had (alpha's zero is the device's own).
    start = (30.0, 80.0, 5.0)
    orientation(phone, *start)
    yaw0, pitch0, roll0 = expected_look(*start)
    assert phone.state()["look"] == pytest.approx([25, pitch0, roll0], abs=DEVICE_LOOK_DEG_ATOL)
    for reading in [(70.0, 60.0, -20.0), (-40.0, 110.0, 10.0), (200.0, 30.0, 45.0)]:
        orientation(phone, *reading)
        yaw, pitch, roll = expected_look(*reading)
        look = phone.state()["look"]
        # The yaw turns as the device does; pitch and roll are the device's own.
        assert math.remainder(look[0] - (25 + yaw - yaw0), 360) == pytest.approx(0, abs=DEVICE_LOOK_DEG_ATOL), reading
        assert look[1:] == pytest.approx([pitch, roll], abs=DEVICE_LOOK_DEG_ATOL), reading
        # And the view is terrell's render of that look.
        page.evaluate(f"terrell.setCanvasSize({SIZE[0]}, {SIZE[1]})")
        state = {**DEFAULT_STATE, "beta": 0.6, "look": look}
        gpu = gpu_render(phone, state)
        cpu = cpu_render(small_panorama, state, size=SIZE)
        assert mae(gpu, cpu) <= GEOMETRY_MAE_BOUND, (reading, mae(gpu, cpu))
    # A sideways drag turns the view about the vertical while the device holds the rest.
    before = phone.state()["look"]
    view = box(phone, "#view")
    x, y = view["x"] + view["width"] / 2, view["y"] + view["height"] / 2
    touch(phone, "touchStart", [(x, y)])
    touch(phone, "touchMove", [(x + 41.2, y + 30)])
    touch(phone, "touchEnd", [])
    orientation(phone, 200.0, 30.0, 45.0)
    after = phone.state()["look"]
    assert math.remainder(after[0] - before[0] + 41.2 * 90 / view["width"], 360) == pytest.approx(
        0, abs=DEVICE_LOOK_DEG_ATOL
    )
    assert after[1:] == pytest.approx(before[1:], abs=HELD_ANGLES_DEG_ATOL)
    # Off again: the device no longer moves the view. (Clicked: after the synthetic touches above,
    # headless Chromium takes a tap on another element for part of their gesture.)
    page.click("#motion")
    assert page.evaluate("document.getElementById('motion').textContent") == "look by moving"
    orientation(phone, 0.0, 90.0, 0.0)
    assert phone.state()["look"] == after
    assert phone.errors == []
