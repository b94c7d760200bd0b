"""Shared by the browser tests of the viewer: a page of the viewer, a server of a panorama, waiting on
a page, and handing it files (drag and drop)."""

from __future__ import annotations

import base64
import contextlib

import cv2
import numpy as np
from loopback import running

__all__ = ["SITE_FOLDER", "ViewerPage", "running_server", "poll", "solid_png", "drop_file"]

#: Where the static site's folder lies below its host's root: a subfolder, as on GitHub Pages
#: (user.github.io/repo/), so that any request outside the folder shows.
SITE_FOLDER = "pages/flight"


@contextlib.contextmanager
def running_server(panorama, name: str = "summit-512"):
    """A :class:`ViewerServer` on a free port, serving in a thread while the context lasts."""
    from terrell.viewer.server import ViewerServer

    with running(ViewerServer(panorama, port=0, name=name)) as server:
        yield server


class ViewerPage:
    """A page of the viewer with its console errors and page errors collected."""

    def __init__(self, browser, url: str, viewport=(800, 600), *, page=None) -> None:
        """A new page of ``browser`` (``viewport`` in CSS pixels), or the given Playwright ``page``
        (one of a context of its own: an emulated headset or phone)."""
        self.page = page or browser.new_page(
            viewport={"width": viewport[0], "height": viewport[1]}, device_scale_factor=1
        )
        self.errors: list[str] = []
        self.page.on(
            "console", lambda m: self.errors.append(f"console.{m.type}: {m.text}") if m.type == "error" else None
        )
        self.page.on("pageerror", lambda e: self.errors.append(f"pageerror: {e}"))
        self.base = url

    def open(self, query: str = "") -> ViewerPage:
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
                for (let i = 0; i < p.data.length; i += 8192)
                    s += String.fromCharCode.apply(null, p.data.subarray(i, i + 8192));
                return [p.width, p.height, btoa(s)]; }"""
        )
        import base64

        width, height, data = encoded
        return np.frombuffer(base64.b64decode(data), dtype=np.uint8).reshape(height, width, 4)[:, :, :3].copy()

    def close(self) -> None:
        self.page.close()


def poll(page, expression: str, predicate, timeout_ms: int = 10_000):
    """Evaluate ``expression`` until ``predicate(value)``; the value (asserts on timeout).

    (Polled from Python: the page's CSP forbids the eval that ``wait_for_function`` needs.)
    """
    value = None
    for _ in range(max(1, timeout_ms // 50)):
        value = page.evaluate(expression)
        if predicate(value):
            return value
        page.wait_for_timeout(50)
    raise AssertionError(f"timed out waiting on {expression!r}: last value {value!r}")


def solid_png(rgb: tuple[int, int, int], size=(64, 32)) -> bytes:
    """A PNG of one sRGB colour, ``size`` = (width, height)."""
    image = np.empty((size[1], size[0], 3), dtype=np.uint8)
    image[:] = rgb[::-1]  # BGR
    ok, data = cv2.imencode(".png", image)
    assert ok
    return data.tobytes()


def drop_file(page, data: bytes, name: str, mime: str = "image/png") -> None:
    """Drag a file made in the page from ``data`` onto the canvas: dragenter, dragover, drop."""
    page.evaluate(
        """([b64, name, mime]) => {
            const bytes = Uint8Array.from(atob(b64), (c) => c.charCodeAt(0));
            const transfer = new DataTransfer();
            transfer.items.add(new File([bytes], name, { type: mime }));
            const canvas = document.getElementById("view");
            const fire = (type) =>
                canvas.dispatchEvent(new DragEvent(type, { dataTransfer: transfer, bubbles: true, cancelable: true }));
            window.__dragenter = fire("dragenter");
            window.__overlay = !document.getElementById("drop").hidden;
            window.__dragover = fire("dragover");
            window.__drop = fire("drop");
        }""",
        [base64.b64encode(data).decode("ascii"), name, mime],
    )
    # The page handled (preventDefault: the browser does not navigate to the file) all three, and
    # showed its drop overlay while dragging, hidden again after the drop.
    assert page.evaluate("[__dragenter, __overlay, __dragover, __drop]") == [False, True, False, False]
    assert page.is_hidden("#drop")
