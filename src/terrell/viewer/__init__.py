"""The web viewer of ``terrell view``: a local server (:class:`ViewerServer`, :func:`view`) and its static page.

The page (``static/``) renders the relativistic view in the browser with WebGL from the panorama's
mip pyramid and the CPU renderer's colour tables, both sent by the server; nothing loads from the
internet.
"""

from terrell.viewer.launch import view
from terrell.viewer.server import ViewerServer

__all__ = ["ViewerServer", "view"]
