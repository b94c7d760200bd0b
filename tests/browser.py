"""The test Chromium: where it is and how it is launched (headless, offline, WebGL2 in software through
SwiftShader, so no GPU is needed). The session's one browser per xdist worker is the root conftest's
``browser`` fixture, shared by the viewer's and the notebook widget's browser tests (a second
Playwright in the same worker would find the first one's event loop running and refuse).
"""

from __future__ import annotations

import os
import shutil
from pathlib import Path

__all__ = ["CHROMIUM_MESSAGE", "CHROMIUM_ARGS", "find_chromium"]

CHROMIUM_MESSAGE = (
    "the viewer tests need Chromium: apt-get install chromium (Debian) or set TERRELL_CHROMIUM=/path/to/chrome"
)

#: Flags for a headless, offline, software-WebGL2 Chromium.
CHROMIUM_ARGS = [
    "--no-sandbox",
    "--use-angle=swiftshader",
    "--enable-unsafe-swiftshader",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
]


def find_chromium() -> str | None:
    """The Chromium executable: ``TERRELL_CHROMIUM``, /usr/bin/chromium, or chromium on PATH."""
    candidates = [
        os.environ.get("TERRELL_CHROMIUM"),
        "/usr/bin/chromium",
        shutil.which("chromium"),
        shutil.which("chromium-browser"),
    ]
    for candidate in candidates:
        if candidate and Path(candidate).is_file() and os.access(candidate, os.X_OK):
            return candidate
    return None
