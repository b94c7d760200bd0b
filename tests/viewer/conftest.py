"""Fixtures of the browser tests of the web viewer: Chromium, a small panorama, a running server.

One browser per test session (per xdist worker: the root conftest's ``browser``, tests/browser.py);
Chromium is found at /usr/bin/chromium or at ``TERRELL_CHROMIUM``. Without it the tests fail (they
are part of the suite, not optional). WebGL2 runs in software (SwiftShader through ANGLE), so no GPU
is needed.
"""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import pytest
from loopback import hosting
from viewer_actions import SITE_FOLDER, ViewerPage, running_server

import terrell
from terrell.colour.transfer import srgb_decode, srgb_encode

#: Size of the test panorama (the bundled summit, area-averaged in linear light).
PANORAMA_SIZE = (512, 256)


@pytest.fixture(scope="session")
def small_panorama() -> terrell.Panorama:
    """The bundled summit panorama at 512×256: decoded to linear light, then area-averaged (INTER_AREA)."""
    bgr = cv2.imread(str(terrell.bundled_panorama_path()), cv2.IMREAD_COLOR)
    assert bgr is not None
    linear = srgb_decode(bgr[:, :, ::-1] / 255.0).astype(np.float32)
    small = cv2.resize(linear, PANORAMA_SIZE, interpolation=cv2.INTER_AREA)
    return terrell.Panorama(np.ascontiguousarray(small, dtype=np.float32))


@pytest.fixture(scope="session")
def small_jpeg(tmp_path_factory, small_panorama) -> Path:
    """The small summit as an 8-bit JPEG (quality 95): what a static site gives the browser to decode."""
    linear = small_panorama.pyramid.level(0)
    codes = np.rint(srgb_encode(linear) * 255.0).astype(np.uint8)
    path = tmp_path_factory.mktemp("jpeg") / "summit-512.jpg"
    assert cv2.imwrite(str(path), codes[:, :, ::-1], [cv2.IMWRITE_JPEG_QUALITY, 95])
    return path


@pytest.fixture(scope="session")
def static_site(tmp_path_factory, small_jpeg) -> Path:
    """The small JPEG exported as ``terrell export`` writes a site (compressed files), in SITE_FOLDER
    of a host root; the site's folder is returned."""
    from terrell.viewer.site import Site, export_site

    root = tmp_path_factory.mktemp("host")
    folder = root / SITE_FOLDER
    folder.parent.mkdir(parents=True)
    site = Site(terrell.load_panorama(small_jpeg), name=small_jpeg.name, source=small_jpeg, encoding="shuffle-gzip")
    export_site(site, folder)
    return folder


@pytest.fixture(scope="session")
def static_host(static_site):
    """A plain static file host (the standard library's) of the static site's root; ``.site_url`` is
    the site's page."""
    with hosting(static_site.parents[len(Path(SITE_FOLDER).parts) - 1]) as host:
        host.site_url = host.url + SITE_FOLDER + "/"
        yield host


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
