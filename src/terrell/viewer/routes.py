"""The viewer server's route table: every path it answers, with the methods and callers each takes.

:class:`~terrell.viewer.handler.Handler` matches a request's path against the table in order and hands
it to the first route that matches (any other path is 404), after the route's checks: the callers it
refuses, its methods (405 with an ``Allow`` header of them) and whether its target may carry a query
string (404 if not).

Routes
------
``GET /``
    ``static/index.html`` (any query string is left to the page).
``GET /static/<relpath>``
    A file of the static directory, matched exactly against the manifest (no query string), and
    ``static/options.js``, made by the server (:func:`terrell.viewer.payloads.options_script`).
``GET /data/<relpath>``
    The site's data files (:class:`terrell.viewer.site.Site`): ``data/site.json``, the panorama, the
    colour tables and the sky, each made when first asked for and kept. They are the very files
    ``terrell export`` writes (stored ``raw`` rather than compressed): the page is the same page.
``POST /api/upload``
    A panorama the browser cannot decode itself (EXR, Radiance, TIFF, 16-bit PNG): the raw file as the
    body, its name in ``X-Filename``; answers with its description as ``site.json`` gives the
    panorama's (its levels under ``data/uploads/<id>/``).

``HEAD`` is answered wherever ``GET`` is, with the headers alone.
"""

from __future__ import annotations

from functools import partial

from terrell.viewer import endpoints
from terrell.viewer.handler import Route
from terrell.viewer.store import ViewerStore

__all__ = ["UPLOAD_URL", "viewer_routes"]

#: The upload's path.
_UPLOAD_PATH = "/api/upload"

#: The upload route as the page reads it from ``site.json`` (relative to the page).
UPLOAD_URL = _UPLOAD_PATH.lstrip("/")

#: What the files' routes answer.
_READ = ("GET", "HEAD")


def viewer_routes(store: ViewerStore) -> tuple[Route, ...]:
    """The viewer's routes, answered from ``store``, in the order they are matched."""
    return (
        # The page stays open to links from anywhere (a teacher's link to a view), its query its own.
        Route("/", _READ, partial(endpoints.index, store), query=True),
        Route("/static/", _READ, partial(endpoints.static, store), prefix=True),
        # The data files and the upload answer the viewer's own page only: another site's page could
        # otherwise make the server make every colour table, or decode files, for seconds at a time.
        Route("/data/", _READ, partial(endpoints.data, store), prefix=True, own_page_only=True),
        # The upload's query string, if any, means nothing.
        Route(_UPLOAD_PATH, ("POST",), partial(endpoints.upload, store), query=True, own_page_only=True),
    )
