"""The viewer's WebXR flight in a real browser with an emulated headset: Meta's Immersive Web Emulation
Runtime (IWER, vendored in tests/viewer/vendor/iwer) installed over Chromium's own ``navigator.xr``, with
the Meta Quest 3 profile, entered through the page's own "Enter VR" button — the way Babylon.js tests
its WebXR path.

Each eye's pixels are read back inside the XR frame and compared with ``terrell.render`` of that eye's
pose and frustum (``frustum_deg``, from the eye's projection matrix), with the tolerances of the desktop
viewer's tests. IWER's own eyes are parallel with one symmetric frustum, which could not tell a
transposed matrix or swapped eyes from right ones; so each eye here gets an asymmetric frustum of its
own, as a real headset's canted displays have (IWER's XRView.projectionMatrix, overridden).
"""

from __future__ import annotations

import base64
import math
from pathlib import Path

import numpy as np
import pytest
from tolerances import ROUNDOFF, STAR_PIXEL_CODES, STAR_PIXEL_SHARE, STAR_PIXEL_TOLERANCE_CODES
from viewer_actions import ViewerPage, poll
from viewer_states import FULL_MAE_BOUND, GEOMETRY_MAE_BOUND, mae

import terrell

#: The vendored runtime (tests/viewer/vendor/iwer/NOTICE.md).
IWER = Path(__file__).parent / "vendor" / "iwer" / "iwer.min.js"

#: xr.js's rapidity per second at full stick, and the longest time step a frame takes.
RAPIDITY_PER_S = 1.0
MAX_FRAME_S = 0.1
#: Frame time over which an eased speed that has settled moves less than 1e-3 in rapidity.
SETTLE_S = 0.3
#: Settled is the rapidity moving less than this over the last SETTLE_S of frame time.
SETTLED_RAPIDITY = 1e-3
#: Slack on the rapidity's largest step per frame (the stick's rate times the longest frame): rounding.
RATE_SLACK = 1e-9
#: The eyes' tangents read back from their projection matrices (float32 in WebXR) against IWER's.
TANGENT_RTOL = 1e-5
#: The flight's first look against the desktop's (degrees): the head pose at rest, rounding only.
HEAD_START_DEG_ATOL = 1e-6
#: The look after a head turn, set as a quaternion, which WebXR carries in float32 (degrees).
HEAD_TURN_DEG_ATOL = 1e-3
#: The two eyes see different things: their pictures differ by more than this MAE (×255).
EYES_DIFFER_MAE = 1
#: The rest of an eye's view (but the star pixels) against the CPU's: within a code on average (×255).
NON_STAR_MAE = 1.0

#: The window, CSS pixels: IWER renders the session into it, both eyes side by side (80×90 each).
WINDOW = (160, 90)

#: Each eye's frustum: tangents (left, right, up, down), asymmetric and different per eye (the left
#: eye sees further left, the right further right, as canted displays do).
TANGENTS = {"left": (-1.05, 0.80, 0.95, -1.10), "right": (-0.80, 1.05, 0.95, -1.10)}

INSTALL = f"""
window.xrDevice = new IWER.XRDevice(IWER.metaQuest3);
xrDevice.installRuntime({{ forceInstall: true }});
xrDevice.stereoEnabled = true;
// Each eye's own asymmetric frustum (WebGL's column-major matrix; near 0.1, far 1000).
const tangents = {dict((eye, list(t)) for eye, t in TANGENTS.items())};
const base = Object.getOwnPropertyDescriptor(IWER.XRView.prototype, "projectionMatrix");
Object.defineProperty(IWER.XRView.prototype, "projectionMatrix", {{ configurable: true, get() {{
  const m = base.get.call(this);
  const [l, r, u, d] = tangents[this.eye];
  const near = 0.1, far = 1000;
  m.fill(0);
  m[0] = 2 / (r - l); m[5] = 2 / (u - d); m[8] = (r + l) / (r - l); m[9] = (u + d) / (u - d);
  m[10] = -(far + near) / (far - near); m[11] = -1; m[14] = -2 * far * near / (far - near);
  return m;
}} }});
"""


def quaternion(yaw_deg: float, pitch_deg: float) -> list[float]:
    """WebXR's orientation (x, y, z, w) of a head turned right by yaw and up by pitch: a turn about +y
    by −yaw (WebXR looks along −z), then about the head's +x by +pitch."""
    y, p = math.radians(-yaw_deg) / 2, math.radians(pitch_deg) / 2
    qy = np.array([0.0, math.sin(y), 0.0, math.cos(y)])
    qx = np.array([math.sin(p), 0.0, 0.0, math.cos(p)])
    # Hamilton product qy · qx (x, y, z, w order).
    x1, y1, z1, w1 = qy
    x2, y2, z2, w2 = qx
    return [w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2, w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2,
            w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2, w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2]  # fmt: skip


@pytest.fixture
def headset(browser, viewer_server):
    """A page of the viewer in a context whose pages have IWER's Quest 3 installed, the window small."""
    context = browser.new_context(viewport={"width": WINDOW[0], "height": WINDOW[1]}, device_scale_factor=1)
    context.add_init_script(path=str(IWER))
    context.add_init_script(script=INSTALL)
    page = ViewerPage(browser, viewer_server.url, page=context.new_page())
    yield page
    context.close()


def enter(page, query: str) -> None:
    page.open(query)
    assert page.page.evaluate("terrell.xr.supported()")
    poll(page.page, "!document.getElementById('vr').hidden", bool)
    page.page.click("#vr")
    poll(page.page, "terrell.xr.active()", bool)
    page.page.evaluate("terrell.xr.setHud(false)")


def capture(page) -> dict:
    shot = page.page.evaluate("terrell.xr.capture()")
    assert shot is not None
    for view in shot["views"]:
        x, y, w, h = view["viewport"]
        rgba = np.frombuffer(base64.b64decode(view["pixels"]), dtype=np.uint8).reshape(h, w, 4)
        view["image"] = rgba[::-1, :, :3].copy()  # rows top first
    return shot


def eye_render(panorama, shot: dict, view: dict) -> np.ndarray:
    """terrell.render of one eye: its frustum's angles, its look, the flight's speed and heading."""
    state = shot["state"]
    _, _, w, h = view["viewport"]
    frustum = tuple(math.degrees(math.atan(t)) for t in view["tangents"])
    heading = tuple(state["heading"]) if state["heading"] else (state["look"][0], state["look"][1])
    return terrell.render(
        panorama, size=(w, h), beta=state["beta"], look_deg=tuple(view["look_deg"]), heading_deg=heading,
        projection="perspective", frustum_deg=frustum, effects=state["effects"], spectrum=state["spectrum"],
        exposure_ev=shot["exposure"], tonemap=state["tonemap"],
    )  # fmt: skip


def assert_eyes_match(panorama, shot: dict, full: bool) -> None:
    assert [v["eye"] for v in shot["views"]] == ["left", "right"]
    for view in shot["views"]:
        assert view["tangents"] == pytest.approx(TANGENTS[view["eye"]], rel=TANGENT_RTOL)
        gpu, cpu = view["image"], eye_render(panorama, shot, view)
        assert gpu.std() > 1
        if full:
            assert mae(gpu, cpu) <= FULL_MAE_BOUND, (view["eye"], mae(gpu, cpu))
            assert np.percentile(np.abs(gpu.astype(int) - cpu.astype(int)), 99) <= 1
        else:
            assert mae(gpu, cpu) <= GEOMETRY_MAE_BOUND, (view["eye"], mae(gpu, cpu))
    # The two eyes see different things (their frusta differ): a swapped pair would fail above.
    assert mae(shot["views"][0]["image"], shot["views"][1]["image"]) > EYES_DIFFER_MAE


def test_each_eye_is_terrells_render_of_its_pose_and_frustum(headset, small_panorama):
    enter(headset, "beta=0.9&look=30,0,0&effects=full&exposure=-5")
    shot = capture(headset)
    # The flight starts where the desktop view was: the head's yaw is the desktop's.
    assert shot["state"]["look"] == pytest.approx([30, 0, 0], abs=HEAD_START_DEG_ATOL)
    assert_eyes_match(small_panorama, shot, full=True)
    # Turn the head: right and up. The view follows as the CPU render of the new look says.
    headset.page.evaluate("q => xrDevice.quaternion.set(...q)", quaternion(40, 15))
    poll(headset.page, "terrell.xr.state().look[0]", lambda yaw: abs(yaw - 70) < HEAD_TURN_DEG_ATOL)
    shot = capture(headset)
    assert shot["state"]["look"][:2] == pytest.approx([70, 15], abs=HEAD_TURN_DEG_ATOL)
    assert_eyes_match(small_panorama, shot, full=True)
    assert headset.errors == []


def test_geometry_and_the_sky_in_the_headset(headset, small_panorama):
    enter(headset, "beta=0.99&effects=searchlight&exposure=auto")
    shot = capture(headset)
    assert_eyes_match(small_panorama, shot, full=False)
    # Stars and the CMB in each eye too (the sky's composite, per eye), once the catalogue is read.
    headset.page.evaluate("terrell.xr.exit()")
    poll(headset.page, "terrell.xr.active()", lambda active: not active)
    headset.set_state(
        {"beta": 0.9, "stars": "all", "cmb": True, "panorama_radiance": 1e-10, "effects": "full", "exposure": "auto"}
    )
    headset.page.click("#vr")
    poll(headset.page, "terrell.xr.active()", bool)
    headset.page.evaluate("terrell.xr.setHud(false)")
    poll(headset.page, "terrell.info().sky !== null", bool, timeout_ms=30_000)
    shot = capture(headset)
    assert shot["state"]["stars"] == "all" and shot["state"]["cmb"]
    stars = terrell.StarField.hipparcos()
    for view in shot["views"]:
        state = shot["state"]
        _, _, w, h = view["viewport"]
        seen = dict(
            size=(w, h),
            beta=state["beta"],
            look_deg=tuple(view["look_deg"]),
            heading_deg=(state["look"][0], state["look"][1]),
            frustum_deg=tuple(math.degrees(math.atan(t)) for t in view["tangents"]),
            effects="full",
            exposure_ev=shot["exposure"],
            cmb=True,
            panorama_radiance=1e-10,
        )
        cpu = terrell.render(small_panorama, stars=stars, **seen)
        starless = terrell.render(small_panorama, **seen)
        # The star pixels (those the CPU's stars change), as the desktop's sky tests bound them
        # (test_viewer_sky.py): nearly all within 2 codes; and the rest of the view within a code.
        lit = np.abs(cpu.astype(int) - starless.astype(int)).max(axis=2) >= STAR_PIXEL_CODES
        assert lit.sum() > 100, lit.sum()
        close = np.abs(view["image"].astype(int) - cpu.astype(int)).max(axis=2) <= STAR_PIXEL_TOLERANCE_CODES
        assert close[lit].mean() >= STAR_PIXEL_SHARE, (view["eye"], close[lit].mean())
        assert mae(view["image"][~lit], cpu[~lit]) <= NON_STAR_MAE
    assert headset.errors == []


def test_controllers_change_the_rapidity_eased_and_lock_the_heading(headset):
    enter(headset, "beta=0.5")
    eta0 = math.atanh(0.5)
    right = "xrDevice.controllers.right"
    # Thumbstick forward: faster; the rapidity rises smoothly, never jumping.
    start = headset.page.evaluate("terrell.xr.frames().length")
    headset.page.evaluate(f"{right}.updateAxes('thumbstick', 0, -1)")
    poll(headset.page, "terrell.xr.state().beta", lambda b: math.atanh(b) > eta0 + 0.3)
    headset.page.evaluate(f"{right}.updateAxes('thumbstick', 0, 0)")
    # Frame by frame the rapidity rose smoothly: never back, never by more than the stick's rate over
    # the longest step a frame takes (0.1 s), whatever the frame rate.
    etas = [frame[2] for frame in headset.page.evaluate("terrell.xr.frames()")[start:]]
    steps = np.diff(etas)
    assert len(etas) > 3 and steps.min() >= -ROUNDOFF and steps.max() <= RAPIDITY_PER_S * MAX_FRAME_S + RATE_SLACK, (
        steps.max()
    )
    # Let go, the speed eases on to its target and settles there, below the slider's top. The easing
    # runs on the frames' time (each step at most MAX_FRAME_S), not the wall clock, which a loaded
    # machine's slow frames stretch: settled is the rapidity moving less than 1e-3 over the last
    # SETTLE_S of frame time in the page's own frame log.
    pushed = headset.page.evaluate("terrell.xr.state().beta")

    def settled(frames):
        elapsed = 0.0
        for interval_ms, _, eta in reversed(frames):
            # The first frame has no interval (NaN).
            if isinstance(interval_ms, (int, float)) and math.isfinite(interval_ms):
                elapsed += min(interval_ms / 1000.0, MAX_FRAME_S)
            if elapsed >= SETTLE_S:
                return abs(frames[-1][2] - eta) < SETTLED_RAPIDITY
        return False

    frames = poll(headset.page, "terrell.xr.frames()", settled, timeout_ms=60_000)
    after = math.tanh(frames[-1][2])
    assert after > pushed and after < 1
    # The left trigger slows down.
    headset.page.evaluate("xrDevice.controllers.left.updateButtonValue('trigger', 1)")
    poll(headset.page, "terrell.xr.state().beta", lambda b: b < after - 0.01)
    headset.page.evaluate("xrDevice.controllers.left.updateButtonValue('trigger', 0)")
    # A locks the heading where the view looks; turning the head then leaves the motion as it was.
    assert headset.page.evaluate("terrell.xr.state().heading") is None
    headset.page.evaluate(f"{right}.setButtonValueImmediate('a-button', 1)")
    poll(headset.page, "terrell.xr.state().heading", lambda h: h is not None)
    headset.page.evaluate(f"{right}.setButtonValueImmediate('a-button', 0)")
    heading = headset.page.evaluate("terrell.xr.state().heading")
    headset.page.evaluate("q => xrDevice.quaternion.set(...q)", quaternion(-60, 0))
    poll(headset.page, "terrell.xr.state().look[0]", lambda yaw: abs(yaw + 60) < HEAD_TURN_DEG_ATOL)
    assert headset.page.evaluate("terrell.xr.state().heading") == heading
    # Pressed again, it unlocks.
    headset.page.wait_for_timeout(100)
    headset.page.evaluate(f"{right}.setButtonValueImmediate('a-button', 1)")
    poll(headset.page, "terrell.xr.state().heading", lambda h: h is None)
    assert headset.errors == []


def test_the_hud_shows_the_speed_and_leaving_returns_to_the_desktop(headset):
    enter(headset, "beta=0.9&look=10,5,0&fov=70&effects=full&exposure=-4")
    headset.page.evaluate("terrell.xr.setHud(true)")
    with_hud = capture(headset)
    text = headset.page.evaluate("terrell.xr.hudText()")
    assert "β 0.9" in text and "γ 2.294" in text and "D ahead 0.2294" in text and "behind 4.359" in text
    headset.page.evaluate("terrell.xr.setHud(false)")
    without = capture(headset)
    # The HUD covers a small part of each eye, below the view's centre.
    for a, b in zip(with_hud["views"], without["views"], strict=True):
        changed = np.abs(a["image"].astype(int) - b["image"].astype(int)).max(axis=2) > 8
        rows = np.nonzero(changed.any(axis=1))[0]
        assert 0 < changed.mean() < 0.25 and rows.min() > changed.shape[0] // 2
    # Speed up in VR, then leave: the desktop view as it was (look, fov), at the speed flown.
    headset.page.evaluate("xrDevice.controllers.right.updateAxes('thumbstick', 0, -1)")
    poll(headset.page, "terrell.xr.state().beta", lambda b: b > 0.95)
    headset.page.evaluate("xrDevice.controllers.right.updateAxes('thumbstick', 0, 0)")
    headset.page.evaluate("q => xrDevice.quaternion.set(...q)", quaternion(50, -20))
    poll(headset.page, "terrell.xr.state().look[0]", lambda yaw: abs(yaw - 60) < HEAD_TURN_DEG_ATOL)
    flown = headset.page.evaluate("terrell.xr.state().beta")
    headset.page.evaluate("terrell.xr.exit()")
    poll(headset.page, "terrell.xr.active()", lambda active: not active)
    state = headset.state()
    assert state["look"] == [10, 5, 0] and state["fov"] == 70
    assert state["beta"] >= flown - 1e-6 and headset.page.inner_text("#vr") == "Enter VR"
    headset.page.evaluate("terrell.setCanvasSize(64, 36)")
    headset.render()
    assert headset.pixels().std() > 1
    assert headset.errors == []
