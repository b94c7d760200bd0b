"""What the viewer's server serves: the page's static files, the files it makes, the site's data and the uploads.

The server serves nothing but what its :class:`ViewerStore` holds: the page's own static files (an exact
manifest made at start-up: no directory listing, no path to anything else), ``static/options.js``
(:func:`terrell.viewer.payloads.options_script`), the data files of its :class:`~terrell.viewer.site.Site`
(the panorama, the colour tables and the sky, made when first asked for and kept) and the panoramas it
was sent, the last :data:`HELD_UPLOADS` of them.
"""

from __future__ import annotations

import collections
import os
import threading
import urllib.parse
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from terrell.sampling.panorama import Panorama
from terrell.viewer.payloads import options_script
from terrell.viewer.site import CONTENT_TYPES, STATIC_DIR, Site, static_manifest

__all__ = ["ViewerStore", "HELD_UPLOADS"]

#: Uploaded panoramas held at once (the current one and the one before, so a page that asked for the
#: old one just before an upload still gets its bytes); older ones are dropped with their files.
HELD_UPLOADS = 2

_MISSING_INDEX = """<!doctype html>
<html lang="en"><head><meta charset="utf-8"><title>terrell viewer</title></head>
<body><h1>terrell viewer</h1><p>The viewer's assets are missing: no <code>index.html</code> in the
package's <code>viewer/static</code> directory. Reinstall terrell.</p></body></html>
"""


class ViewerStore:
    """The files a viewer's server answers with, by the paths its routes name them.

    Parameters
    ----------
    panorama : Panorama
        The panorama the site shows.
    name : str
        The panorama's name on the page.
    source : path-like, optional
        The file ``panorama`` was read from (an 8-bit JPEG or PNG is handed to the page as it is).
    static_dir : path-like, optional
        The page's files (default :data:`~terrell.viewer.site.STATIC_DIR`). Its regular files of known
        types are listed once, here; a missing directory or ``index.html`` gives a page saying the
        assets are missing.
    defaults : mapping of str to str, optional
        The page's initial state, as its URL's query names it (:class:`~terrell.viewer.site.Site`).
    upload : str, optional
        The upload route as the page reads it from ``site.json`` (relative to the page); None for none.
    """

    def __init__(
        self,
        panorama: Panorama,
        *,
        name: str,
        source: str | os.PathLike[str] | None = None,
        static_dir: str | os.PathLike[str] | None = None,
        defaults: Mapping[str, str] | None = None,
        upload: str | None = None,
    ) -> None:
        self.static_dir = Path(STATIC_DIR if static_dir is None else static_dir)
        self.manifest = static_manifest(self.static_dir)
        #: The manifest by URL path (percent-encoded where needed), as ``/static/<relpath>`` must be.
        self.static_files = {urllib.parse.quote(rel): file for rel, file in self.manifest.items()}
        #: Files the server makes itself, by URL path under ``/static/`` (they take precedence).
        self.generated = {"options.js": options_script()}
        #: The panorama the site shows (uploads are the page's own, :meth:`add_panorama`).
        self.panorama = panorama
        #: The site's data files: the very files ``terrell export`` writes, made when asked for.
        self.site = Site(panorama, name=name, source=source, defaults=defaults, upload=upload)
        self._uploads_lock = threading.Lock()
        self._uploads: collections.deque[str] = collections.deque()
        self._next_id = 1

    def index_page(self) -> tuple[bytes, str]:
        """The bytes and content type of ``index.html`` (read on each request, so edits show on reload),
        or of a page saying that it is missing."""
        file = self.manifest.get("index.html")
        body = _read_file(file) if file is not None else None
        return (_MISSING_INDEX.encode("utf-8") if body is None else body), CONTENT_TYPES[".html"]

    def static_file(self, relpath: str) -> tuple[bytes, str] | None:
        """The bytes and content type of ``static/<relpath>``, by the exact URL path (made files first),
        or None if there is no such file."""
        if relpath in self.generated:
            return self.generated[relpath], CONTENT_TYPES[".js"]
        file = self.static_files.get(relpath)
        body = _read_file(file) if file is not None else None
        if file is None or body is None:
            return None
        return body, CONTENT_TYPES[file.suffix.lower()]

    def data_file(self, relpath: str) -> tuple[bytes, str] | None:
        """The bytes and content type of the site's ``data/<relpath>`` (made now if not kept), or None
        if it is not one of the site's files (:meth:`terrell.viewer.site.Site.data_paths`)."""
        path = "data/" + relpath
        body = self.site.data_file(path)
        if body is None:
            return None
        return body, CONTENT_TYPES.get(Path(path).suffix.lower(), "application/octet-stream")

    def add_panorama(self, panorama: Panorama, name: str) -> dict[str, Any]:
        """Add an uploaded ``panorama`` to the site under a new id and return its description (as
        ``site.json`` describes the site's panorama); the oldest upload beyond :data:`HELD_UPLOADS` is
        dropped."""
        with self._uploads_lock:
            prefix = f"data/uploads/{self._next_id}"
            self._next_id += 1
            self._uploads.append(prefix)
            dropped = self._uploads.popleft() if len(self._uploads) > HELD_UPLOADS else None
        if dropped is not None:
            self.site.forget(dropped + "/")
        return self.site.panorama_entry(panorama, name, prefix)


def _read_file(file: Path) -> bytes | None:
    """The file's bytes (read on each request, so edits show on reload), or None if it is gone."""
    try:
        return file.read_bytes()
    except OSError:
        return None
