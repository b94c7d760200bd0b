"""Fixtures of the browser tests of the web viewer: Chromium, a small panorama, a running server.

One browser per test session (per xdist worker); Chromium is found at /usr/bin/chromium or at
``TERRELL_CHROMIUM``. Without it the tests fail (they are part of the suite, not optional).
WebGL2 runs in software (SwiftShader through ANGLE), so no GPU is needed.
"""

from __future__ import annotations

import contextlib
import os
import shutil
from pathlib import Path

import cv2
import numpy as np
import pytest

import terrell
from loopback import running
from terrell.colour.transfer import srgb_decode

CHROMIUM_MESSAGE = "the viewer tests need Chromium: apt-get install chromium (Debian) or set TERRELL_CHROMIUM=/path/to/chrome"

#: Flags for a headless, offline, software-WebGL2 Chromium.
CHROMIUM_ARGS = [
    "--no-sandbox",
    "--use-angle=swiftshader",
    "--enable-unsafe-swiftshader",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
]

#: Size of the test panorama (the bundled summit, area-averaged in linear light).
PANORAMA_SIZE = (512, 256)


def find_chromium() -> str | None:
    """The Chromium executable: ``TERRELL_CHROMIUM``, /usr/bin/chromium, or chromium on PATH."""
    candidates = [os.environ.get("TERRELL_CHROMIUM"), "/usr/bin/chromium", shutil.which("chromium"), shutil.which("chromium-browser")]
    for candidate in candidates:
        if candidate and Path(candidate).is_file() and os.access(candidate, os.X_OK):
            return candidate
    return None


@pytest.fixture(scope="session")
def chromium_path() -> str:
    path = find_chromium()
    if path is None:
        pytest.fail(CHROMIUM_MESSAGE, pytrace=False)
    return path


@pytest.fixture(scope="session")
def small_panorama() -> terrell.Panorama:
    """The bundled summit panorama at 512×256: decoded to linear light, then area-averaged (INTER_AREA)."""
    bgr = cv2.imread(str(terrell.bundled_panorama_path()), cv2.IMREAD_COLOR)
    assert bgr is not None
    linear = srgb_decode(bgr[:, :, ::-1] / 255.0).astype(np.float32)
    small = cv2.resize(linear, PANORAMA_SIZE, interpolation=cv2.INTER_AREA)
    return terrell.Panorama(np.ascontiguousarray(small, dtype=np.float32))


@contextlib.contextmanager
def running_server(panorama, name: str = "summit-512"):
    """A :class:`ViewerServer` on a free port, serving in a thread while the context lasts."""
    from terrell.viewer.server import ViewerServer

    with running(ViewerServer(panorama, port=0, name=name)) as server:
        yield server


@pytest.fixture(scope="session")
def viewer_server(small_panorama):
    """The session's shared server (the summit at 512×256). Tests that upload use ``upload_server``."""
    with running_server(small_panorama) as server:
        yield server


@pytest.fixture(scope="module")
def upload_server(small_panorama):
    """A server of the module's own: upload tests change its panorama, not the shared one's."""
    with running_server(small_panorama) as server:
        yield server


@pytest.fixture(scope="session")
def browser(chromium_path):
    from playwright.sync_api import sync_playwright

    with sync_playwright() as playwright:
        browser = playwright.chromium.launch(executable_path=chromium_path, args=CHROMIUM_ARGS)
        yield browser
        browser.close()


class ViewerPage:
    """A page of the viewer with its console errors and page errors collected."""

    def __init__(self, browser, url: str, viewport=(800, 600)) -> None:
        self.page = browser.new_page(viewport={"width": viewport[0], "height": viewport[1]}, device_scale_factor=1)
        self.errors: list[str] = []
        self.page.on("console", lambda m: self.errors.append(f"console.{m.type}: {m.text}") if m.type == "error" else None)
        self.page.on("pageerror", lambda e: self.errors.append(f"pageerror: {e}"))
        self.base = url

    def open(self, query: str = "") -> "ViewerPage":
        self.page.goto(self.base + (f"?{query}" if query else ""))
        self.page.evaluate("window.terrell.ready")
        return self

    def state(self) -> dict:
        return self.page.evaluate("terrell.state()")

    def set_state(self, partial: dict) -> None:
        self.page.evaluate("s => terrell.setState(s)", partial)

    def render(self) -> float:
        return self.page.evaluate("terrell.renderNow()")

    def pixels(self) -> np.ndarray:
        """The canvas as (H, W, 3) uint8, top row first (``terrell.readPixels``)."""
        encoded = self.page.evaluate(
            """() => { const p = terrell.readPixels(); let s = "";
                for (let i = 0; i < p.data.length; i += 8192) s += String.fromCharCode.apply(null, p.data.subarray(i, i + 8192));
                return [p.width, p.height, btoa(s)]; }"""
        )
        import base64

        width, height, data = encoded
        return np.frombuffer(base64.b64decode(data), dtype=np.uint8).reshape(height, width, 4)[:, :, :3].copy()

    def close(self) -> None:
        self.page.close()


@pytest.fixture
def viewer(browser, viewer_server):
    """A fresh viewer page (not yet opened: call ``.open(query)``)."""
    page = ViewerPage(browser, viewer_server.url)
    yield page
    page.close()


@pytest.fixture(scope="module")
def render_page(browser, viewer_server):
    """One opened viewer page, drawing buffer fixed at 256×144, shared by a module's render comparisons."""
    page = ViewerPage(browser, viewer_server.url).open()
    page.page.evaluate("terrell.setCanvasSize(256, 144)")
    yield page
    page.close()
