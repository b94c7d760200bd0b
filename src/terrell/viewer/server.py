"""The local web server of ``terrell view``: the viewer's static page, the panorama and the colour tables.

:class:`ViewerServer` is the pieces of the server put together:

- :mod:`terrell.viewer.handler`, the hardened HTTP layer: it listens on 127.0.0.1 and nowhere else,
  answers only requests whose ``Host`` names that address and its port, and keeps its limits under
  abuse (connections, the request head's time and size, timeouts, one-line errors);
- :mod:`terrell.viewer.routes`, the route table the handler dispatches through;
- :mod:`terrell.viewer.endpoints`, what each route answers (and the upload's limits);
- :mod:`terrell.viewer.store`, what there is to serve: the page's own files, listed once at start-up,
  the site's data files (:mod:`terrell.viewer.site`, made by :mod:`terrell.viewer.payloads`) and the
  panoramas it was given or sent, and nothing else.

:func:`terrell.viewer.launch.view` runs it for ``terrell view``.
"""

from __future__ import annotations

import os
from collections.abc import Mapping
from pathlib import Path

from terrell.sampling.panorama import Panorama
from terrell.sources import panorama_from_file
from terrell.viewer.handler import LoopbackServer, check_port
from terrell.viewer.routes import UPLOAD_URL, viewer_routes
from terrell.viewer.store import ViewerStore

__all__ = ["ViewerServer"]


class ViewerServer(LoopbackServer, ViewerStore):
    """The viewer's web server, listening on 127.0.0.1 only: a loopback server answering the viewer's
    routes (:func:`~terrell.viewer.routes.viewer_routes`) from its own store.

    Parameters
    ----------
    panorama : Panorama or path-like
        The panorama to show, or a file (anything :func:`terrell.sources.panorama_from_file` reads; an
        8-bit JPEG or PNG is handed to the page as it is, which decodes it).
    port : int
        TCP port, 0..65535; 0 picks a free one (see :attr:`url`).
    static_dir : path-like, optional
        The page's files (default :data:`~terrell.viewer.site.STATIC_DIR`). Its regular files of known
        types are listed once, here; a missing directory or ``index.html`` gives a page saying the
        assets are missing.
    name : str, optional
        The panorama's name on the page (default: the file name, or ``"panorama"``).
    defaults : mapping of str to str, optional
        The page's initial state, as its URL's query names it (:class:`~terrell.viewer.site.Site`).
    verbose : bool
        Log each request on stderr (default: quiet).

    Raises
    ------
    ValueError
        If ``port`` is not a port number.
    InputError
        If the panorama file cannot be read.
    OSError
        If the port cannot be bound (in use, or not allowed), with a one-line message.

    Notes
    -----
    Use :meth:`serve_forever` (in any thread) and :meth:`shutdown` (from another thread, or after
    ``serve_forever`` returned), or the server as a context manager, which shuts it down on exit.
    The limits it keeps under abuse are :mod:`terrell.viewer.handler`'s
    (:data:`~terrell.viewer.handler.MAX_CONNECTIONS`, :data:`~terrell.viewer.handler.HEADER_TIMEOUT_S`,
    :data:`~terrell.viewer.handler.MAX_HEAD_BYTES`, :data:`~terrell.viewer.handler.IDLE_TIMEOUT_S`) and
    :data:`~terrell.viewer.endpoints.MAX_UPLOAD_BYTES`, read when each connection arrives.
    """

    def __init__(
        self,
        panorama: Panorama | str | os.PathLike[str],
        *,
        port: int = 0,
        static_dir: str | os.PathLike[str] | None = None,
        name: str | None = None,
        defaults: Mapping[str, str] | None = None,
        verbose: bool = False,
    ) -> None:
        # A bad port is told before any file is read, and the panorama is read before the port is bound.
        check_port(port)
        source = None
        if not isinstance(panorama, Panorama):
            source = Path(panorama)
            panorama = panorama_from_file(source)
            name = source.name if name is None else name
        ViewerStore.__init__(
            self,
            panorama,
            name="panorama" if name is None else name,
            source=source,
            static_dir=static_dir,
            defaults=defaults,
            upload=UPLOAD_URL,
        )
        LoopbackServer.__init__(self, port=port, routes=viewer_routes(self), verbose=verbose)
