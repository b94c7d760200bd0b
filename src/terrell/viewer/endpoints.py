"""The viewer server's endpoints: the page, its static files, the site's data files and the upload.

Each answers one route of :func:`terrell.viewer.routes.viewer_routes` from a
:class:`~terrell.viewer.store.ViewerStore`, through the :class:`~terrell.viewer.handler.Handler` that
has checked the request's head, its ``Host``, its method and its path's shape.

Limits
------
An upload needs one ``Content-Length`` of at most :data:`MAX_UPLOAD_BYTES` (411 without, 400 if it is
not a decimal number, 413 beyond, all answered before any of the body is read) and no
``Transfer-Encoding``; a file the server cannot decode is 400, one too large to decode in memory 413.
"""

from __future__ import annotations

import re
import tempfile
import urllib.parse
from pathlib import Path

from terrell.errors import TerrellError
from terrell.io.images import SUPPORTED_INPUT_EXTENSIONS
from terrell.sources import panorama_from_file
from terrell.viewer.handler import Handler
from terrell.viewer.store import ViewerStore

__all__ = ["MAX_UPLOAD_BYTES", "index", "static", "data", "upload"]

#: The largest upload accepted (bytes); a larger ``Content-Length`` is answered 413 unread.
MAX_UPLOAD_BYTES = 1 << 30

#: A Content-Length (RFC 9110 §8.6): decimal digits, ASCII only.
_DIGITS = re.compile(r"[0-9]+")


def index(store: ViewerStore, handler: Handler, relpath: str) -> None:
    """``GET /``: the page, ``static/index.html``."""
    handler.send_bytes(200, *store.index_page())


def static(store: ViewerStore, handler: Handler, relpath: str) -> None:
    """``GET /static/<relpath>``: a file of the page's, or one the server made (``options.js``)."""
    # Exact match of the path as sent against the manifest's names in canonical URL form
    # (urllib.parse.quote): no decoding, so no encoded dots, slashes or NULs can mean anything.
    found = store.static_file(relpath) if _plain_path(relpath) else None
    if found is None:
        handler.not_found()
        return
    handler.send_bytes(200, *found)


def data(store: ViewerStore, handler: Handler, relpath: str) -> None:
    """``GET /data/<relpath>``: one of the site's data files, by its exact name
    (:meth:`terrell.viewer.site.Site.data_paths`)."""
    found = store.data_file(relpath) if _plain_path(relpath) else None
    if found is None:
        handler.not_found()
        return
    handler.send_bytes(200, *found)


def upload(store: ViewerStore, handler: Handler, relpath: str) -> None:
    """``POST /api/upload``: a panorama file as the body, its name in ``X-Filename``; answered with its
    description (:meth:`~terrell.viewer.store.ViewerStore.add_panorama`)."""
    headers = handler.headers
    origin = headers.get_all("Origin") or []
    if origin and (len(origin) != 1 or origin[0].lower() not in handler.server.allowed_origins):
        handler.refuse(403, "forbidden: the upload must come from the viewer's own page")
        return

    # Judged from the headers alone, before any of the body is read.
    lengths = headers.get_all("Content-Length") or []
    if not lengths or headers.get_all("Transfer-Encoding"):
        handler.refuse(411, "Content-Length required (and no Transfer-Encoding)")
        return
    if len(lengths) > 1:
        handler.refuse(400, f"one Content-Length expected, got {len(lengths)}")
        return
    digits = lengths[0].strip()
    if _DIGITS.fullmatch(digits) is None:
        handler.refuse(400, f"bad Content-Length {lengths[0]!r}: a decimal number of bytes expected")
        return
    # Only as many digits as the limit has are turned into a number (int() of a 5000-digit string
    # is refused by Python, and slow before that).
    significant = digits.lstrip("0")
    if len(significant) > len(str(MAX_UPLOAD_BYTES)) or int(significant or "0") > MAX_UPLOAD_BYTES:
        handler.refuse(413, f"upload too large: at most {MAX_UPLOAD_BYTES} bytes")
        return
    length = int(significant or "0")
    name = _upload_name(headers.get("X-Filename", ""))
    extension = Path(name).suffix.lower()
    if extension not in SUPPORTED_INPUT_EXTENSIONS:
        # Read the body first, so that the browser sees this answer rather than a reset connection.
        handler.read_body(length)
        handler.send_text(
            400, f"X-Filename must name a file of type {', '.join(SUPPORTED_INPUT_EXTENSIONS)}, got {name!r}"
        )
        return
    with tempfile.TemporaryDirectory(prefix="terrell-upload-") as directory:
        file = Path(directory) / f"upload{extension}"
        with open(file, "wb") as out:
            received = handler.read_body(length, out)
        if received < length:
            handler.close_connection = True
            handler.send_text(400, f"upload ended after {received} of {length} bytes")
            return
        try:
            panorama = panorama_from_file(file)
        except (TerrellError, ValueError, TypeError) as exc:
            message = " ".join(str(exc).replace(str(file), name).split()) or type(exc).__name__
            handler.send_text(400, message)
            return
        except MemoryError:
            # A small file can declare a huge image (the decoder allocates what its header says).
            handler.send_text(413, f"{name!r} is too large to decode in this machine's memory")
            return
        finally:
            file.unlink(missing_ok=True)
    handler.send_json(store.add_panorama(panorama, name))


def _plain_path(relpath: str) -> bool:
    """Whether a path below a route names a file plainly: no empty, dot or hidden parts."""
    return not any(part in ("", ".", "..") or part.startswith(".") for part in relpath.split("/"))


def _upload_name(header: str) -> str:
    """The uploaded file's base name from ``X-Filename`` (which may be percent-encoded)."""
    name = urllib.parse.unquote(header.strip())
    name = name.replace("\\", "/").rsplit("/", 1)[-1]
    name = "".join(c for c in name if c.isprintable())
    return name[:255]
