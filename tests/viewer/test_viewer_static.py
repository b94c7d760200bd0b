"""The viewer as a static site (``terrell export``) in a real browser, served by a plain static file host
from a subfolder, as GitHub Pages or ``python -m http.server`` serve it.

The site is the small summit as an 8-bit JPEG: the page decodes it and builds the mips itself. What is
checked: it loads from its folder alone (no request outside it, the content-security policy in its
``<meta>``); the JPEG's levels the page builds are terrell's, byte for byte; its colour matches terrell's
CPU render at speeds across the whole slider, for every spectral model, with the tolerances of the
server-backed viewer's tests; and its pixels are the server-backed viewer's own, state for state,
within one code.
"""

from __future__ import annotations

import hashlib
import json

import cv2
import numpy as np
import pytest
from viewer_actions import SITE_FOLDER, ViewerPage, drop_file, poll, running_server, solid_png
from viewer_states import DEFAULT_STATE, FULL_MAE_BOUND, SIZE, cpu_render, gpu_render, mae

import terrell
from terrell.colour.models import SPECTRA
from terrell.options import VIEWER_MAX_BETA
from terrell.viewer.payloads import pyramid_level_bytes
from terrell.viewer.site import CONTENT_SECURITY_POLICY


@pytest.fixture(scope="module")
def jpeg_panorama(small_jpeg) -> terrell.Panorama:
    """The JPEG as terrell reads it (its 8-bit codes are level 0)."""
    return terrell.load_panorama(small_jpeg)


@pytest.fixture(scope="module")
def static_page(browser, static_host):
    """The static site's page, its drawing buffer fixed at SIZE, and every URL it asked for."""
    page = ViewerPage(browser, static_host.site_url)
    requests: list[str] = []
    page.page.on("request", lambda r: requests.append(r.url))
    page.requests = requests
    page.open()
    page.page.evaluate(f"terrell.setCanvasSize({SIZE[0]}, {SIZE[1]})")
    yield page
    page.close()


@pytest.fixture(scope="module")
def server_page(browser, small_jpeg):
    """``terrell view`` of the same JPEG: the server-backed page, at the same size."""
    with running_server(small_jpeg) as server:
        page = ViewerPage(browser, server.url).open()
        page.page.evaluate(f"terrell.setCanvasSize({SIZE[0]}, {SIZE[1]})")
        yield page
        page.close()


# --- the folder --------------------------------------------------------------------------------------


def test_the_site_loads_from_its_folder_alone(static_page, static_host, static_site):
    info = static_page.page.evaluate("terrell.info()")
    assert info["panorama"]["name"] == "summit-512.jpg" and info["panorama"]["format"] == "srgb8"
    # The JPEG itself, decoded by the browser; no server to upload to.
    assert info["site"]["panorama"]["image"]["url"] == "data/panorama.jpg" and info["site"]["upload"] is None
    static_page.set_state(
        {"beta": 0.9, "effects": "full", "spectrum": "sigmoid", "stars": "all", "cmb": True, "exposure": "auto"}
    )
    static_page.render()
    assert static_page.errors == []
    # Every request the page made is inside the site's folder on its own host, and the host was asked
    # for nothing else (a "/favicon.ico" or an absolute "/static/…" would show here).
    assert static_page.requests and all(url.startswith(static_host.site_url) for url in static_page.requests), (
        static_page.requests
    )
    assert all(path.startswith(f"/{SITE_FOLDER}/") for path in static_host.requested), static_host.requested
    # It fetched only the table files its speed needed, not all of them.
    fetched = {url for url in static_page.requests if "/tables/sigmoid/" in url}
    chunks = json.loads((static_site / "data/site.json").read_text())["tables"]["sigmoid"]["log_table"]["chunks"]
    assert 0 < len(fetched) < len(chunks)


def test_the_page_declares_the_servers_policy(static_site):
    # A static host sends no headers: the page's <meta> carries the same policy terrell view sends.
    html = (static_site / "index.html").read_text(encoding="utf-8")
    assert f'<meta http-equiv="Content-Security-Policy" content="{CONTENT_SECURITY_POLICY}">' in html
    # Relative URLs only: a site in a subfolder must not reach for the host's root.
    for text in [html, *(f.read_text(encoding="utf-8") for f in (static_site / "static").rglob("*.js"))]:
        assert '"/static/' not in text and "'/static/" not in text and '"/data/' not in text and '"/api/' not in text


def test_the_pages_mips_are_terrells(static_page, jpeg_panorama):
    # The browser's decode of the JPEG and mips.js's box filter give every level's 8-bit codes exactly
    # as terrell.viewer.payloads sends them from terrell's own pyramid.
    digests = static_page.page.evaluate(
        """async () => {
            const { Site } = await import("./static/site.js");
            const site = await Site.load();
            const { levels } = await site.panorama();
            const hex = (buffer) => [...new Uint8Array(buffer)].map((b) => b.toString(16).padStart(2, "0")).join("");
            return Promise.all(
                levels.map(async (level) => [level.width, hex(await crypto.subtle.digest("SHA-256", level.data))])
            );
        }"""
    )
    pyramid = jpeg_panorama.pyramid
    expected = [
        [int(pyramid.widths[k]), hashlib.sha256(pyramid_level_bytes(pyramid, k).tobytes()).hexdigest()]
        for k in range(pyramid.levels)
    ]
    assert digests == expected


# --- colour across the slider, against the CPU -------------------------------------------------------

#: Speeds across the slider, to its top (η = 7.25, D from 1/1414 to 1414, beyond the tables' 1024).
SLIDER_BETAS = (0.3, 0.9, 0.99, 0.99999, VIEWER_MAX_BETA)
#: The static and the served page's pictures: the share of pixels that may differ (by one code), where
#: the two hold a model's table from different first nodes (seen at 2 pixels of 110 592).
DIFFERING_SHARE = 1e-3


@pytest.mark.parametrize("spectrum", SPECTRA)
def test_colour_matches_the_cpu_at_every_speed(static_page, jpeg_panorama, spectrum):
    for beta in SLIDER_BETAS:
        # Looking across the motion, where D spans its widest range in one view.
        state = {
            **DEFAULT_STATE,
            "beta": beta,
            "effects": "full",
            "spectrum": spectrum,
            "exposure": "auto",
            "look": [60, 0, 0],
            "heading": [0, 0],
        }
        gpu = gpu_render(static_page, state)
        cpu = cpu_render(jpeg_panorama, state)
        assert mae(gpu, cpu) <= FULL_MAE_BOUND, (beta, mae(gpu, cpu))
        assert np.percentile(np.abs(gpu.astype(int) - cpu.astype(int)), 99) <= 1, beta


# --- the same pixels as the server-backed viewer -----------------------------------------------------

SHARED_STATES = [
    {"beta": 0.9, "effects": "full", "exposure": -6},
    {"beta": 0.99, "effects": "full", "spectrum": "gaussian", "exposure": "auto", "tonemap": "aces"},
    {"beta": 0.7, "effects": "full", "spectrum": "sigmoid", "exposure": "auto", "projection": "fisheye", "fov": 200},
    {"beta": 0.5, "effects": "searchlight", "exposure": -1, "projection": "equirect", "tonemap": "reinhard"},
    {"beta": 0.9, "effects": "full", "stars": "all", "cmb": True, "exposure": "auto", "panorama_radiance": 1e-10},
    {
        "beta": VIEWER_MAX_BETA,
        "effects": "full",
        "cmb": True,
        "exposure": "auto",
        "look": [0, 10, 0],
        "heading": [0, 0],
    },
]


@pytest.mark.parametrize("case", SHARED_STATES, ids=lambda c: ",".join(f"{k}={v}" for k, v in c.items()))
def test_the_static_site_shows_what_the_server_shows(static_page, server_page, case):
    state = {**DEFAULT_STATE, **case}
    static = gpu_render(static_page, state)
    served = gpu_render(server_page, state)
    assert static.std() > 1  # a real image
    # The same files, so the same pixels but where the two pages hold a model's table from different
    # first nodes (fetched earlier for another speed whose range covers this one): the same nodes, the
    # interpolation's position then rounded differently in float32 — at most one code (the issue's
    # bound), seen at 2 pixels of 110 592.
    difference = np.abs(static.astype(int) - served.astype(int))
    assert difference.max() <= 1 and (difference > 0).mean() < DIFFERING_SHARE, (
        difference.max(),
        (difference > 0).mean(),
    )


def test_a_screenshot_of_the_static_site(static_page):
    static_page.set_state({**DEFAULT_STATE, "beta": 0.9, "effects": "full", "exposure": -5})
    static_page.render()
    with static_page.page.expect_download() as info:
        static_page.page.click("#screenshot")
    assert info.value.suggested_filename == "summit-512-beta0.9.png"
    shot = cv2.imread(info.value.path(), cv2.IMREAD_COLOR)[:, :, ::-1]
    # The PNG is the canvas, pixel for pixel.
    np.testing.assert_array_equal(shot, static_page.pixels())


# --- opening files -----------------------------------------------------------------------------------


def test_a_local_jpeg_opens_and_an_exr_is_explained(browser, static_host, small_jpeg):
    page = ViewerPage(browser, static_host.site_url).open()
    try:
        drop_file(page.page, solid_png((40, 90, 200), size=(64, 32)), "blue.png")
        poll(page.page, "terrell.info().panorama.name", lambda name: name == "blue.png")
        page.page.evaluate("terrell.setCanvasSize(32, 18)")
        page.render()
        assert np.abs(page.pixels().astype(int) - (40, 90, 200)).max() <= 1
        drop_file(page.page, b"\x76\x2f\x31\x01not really an exr", "studio.exr", mime="application/octet-stream")
        message = poll(
            page.page,
            "document.getElementById('message').textContent",
            lambda text: text.startswith("cannot open studio.exr"),
        )
        assert "terrell view" in message, message
        assert page.page.evaluate("terrell.info().panorama.name") == "blue.png"
        assert page.errors == []
    finally:
        page.close()
