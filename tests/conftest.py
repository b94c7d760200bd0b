"""Shared fixtures: the bundled real panorama and the real test data shipped in tests/data."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import pytest
from browser import CHROMIUM_ARGS, CHROMIUM_MESSAGE, find_chromium

import terrell

DATA = Path(__file__).parent / "data"


@pytest.fixture(scope="session")
def summit_srgb8() -> np.ndarray:
    """The bundled summit panorama, 4096×2048, as decoded 8-bit sRGB (RGB order), read by OpenCV."""
    bgr = cv2.imread(str(terrell.bundled_panorama_path()), cv2.IMREAD_COLOR)
    assert bgr is not None
    return np.ascontiguousarray(bgr[:, :, ::-1])


@pytest.fixture(scope="session")
def summit(summit_srgb8) -> terrell.Panorama:
    """The bundled summit panorama as a Panorama (linear light, mip pyramid built)."""
    return terrell.Panorama(summit_srgb8)


@pytest.fixture(scope="session")
def summit_1k(summit) -> terrell.Panorama:
    """The summit panorama area-averaged to 1024×512 in linear light (for supersampled references)."""
    return terrell.Panorama(cv2.resize(summit.image, (1024, 512), interpolation=cv2.INTER_AREA))


@pytest.fixture(scope="session")
def cube_dir() -> Path:
    """Directory of the six real summit cube faces (Pannellum order face0..face5)."""
    return DATA / "cube-summit"


@pytest.fixture(scope="session")
def chromium_path() -> str:
    path = find_chromium()
    if path is None:
        pytest.fail(CHROMIUM_MESSAGE, pytrace=False)
    return path


@pytest.fixture(scope="session")
def browser(chromium_path):
    from playwright.sync_api import sync_playwright

    with sync_playwright() as playwright:
        browser = playwright.chromium.launch(executable_path=chromium_path, args=CHROMIUM_ARGS)
        yield browser
        browser.close()
