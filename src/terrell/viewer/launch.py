"""``terrell view``: serve the viewer on loopback until Ctrl-C, and open the page in a browser."""

from __future__ import annotations

import os
import threading
import webbrowser
from collections.abc import Mapping

from terrell.sampling.panorama import Panorama
from terrell.sources import bundled_panorama_path
from terrell.viewer.server import ViewerServer

__all__ = ["view"]


def view(
    panorama: Panorama | str | os.PathLike[str] | None = None,
    *,
    port: int = 0,
    open_browser: bool = True,
    defaults: Mapping[str, str] | None = None,
) -> int:
    """Serve the viewer until Ctrl-C: what ``terrell view`` runs.

    Parameters
    ----------
    panorama : Panorama or path-like, optional
        What to show (default: :func:`terrell.bundled_panorama_path`).
    port : int
        TCP port on 127.0.0.1; 0 picks a free one.
    open_browser : bool
        Open the page in the default browser (:func:`webbrowser.open`, in the background).
    defaults : mapping of str to str, optional
        The page's initial state, as its URL's query names it (e.g. ``{"beta": "0.9", "cmb": "1"}``).

    Returns
    -------
    int
        0 once stopped (by KeyboardInterrupt).

    Raises
    ------
    InputError
        If the panorama cannot be read.
    OSError
        If the port cannot be bound (one-line message).

    Notes
    -----
    A program that embeds the viewer and stops it itself uses :class:`~terrell.viewer.ViewerServer`
    directly: it is a context manager, and :meth:`~terrell.viewer.ViewerServer.shutdown` from another
    thread ends ``serve_forever``.
    """
    if panorama is None:
        panorama = bundled_panorama_path()
    server = ViewerServer(panorama, port=port, defaults=defaults)
    try:
        url = server.url
        print(f"terrell viewer: {url}", flush=True)
        print("press Ctrl-C to stop", flush=True)
        if open_browser:
            # In the background: a console browser (no display) would otherwise block serving.
            threading.Thread(target=_open_browser, args=(url,), daemon=True).start()
        try:
            server.serve_forever()
        except KeyboardInterrupt:
            pass
    finally:
        server.shutdown()
    print("stopped", flush=True)
    return 0


def _open_browser(url: str) -> None:
    try:
        webbrowser.open(url)
    except Exception:  # noqa: BLE001 - no browser is not an error: the URL is printed
        pass
