"""The viewer's site: every file the page reads, as ``terrell export`` writes them and ``terrell view``
serves them.

There is one viewer. Its page (``static/index.html`` and its modules) reads everything else from files
beside it, by relative URLs, so that a folder on any static host — GitHub Pages, S3, a USB stick behind
``python -m http.server`` — is the whole viewer; ``terrell view`` serves the very same files from memory,
made as they are asked for, and adds only what a static folder cannot do (decoding an uploaded EXR).

The files (paths relative to the site's root):

``index.html``, ``static/…``
    The page, its ES modules, shaders and style (the package's ``viewer/static``), and
    ``static/options.js``: terrell's options, codes and constants (:func:`~terrell.viewer.payloads.options_script`).
``data/site.json``
    What the page needs to know (:meth:`Site.description`): the panorama, the colour tables of every
    spectral model, the sky, the initial state and each data file's encoding.
``data/panorama.jpg`` (or ``.png``)
    An 8-bit JPEG or PNG panorama as it was given: the browser decodes it and builds the mips with
    terrell's box filter (``static/mips.js``). Chromium's decoder and terrell's (both libjpeg-turbo)
    give the same codes.
``data/panorama/level-K.bin``
    Every other panorama as its mip levels in the GPU's upload format
    (:func:`~terrell.viewer.payloads.upload_format`), a file a level, so that a GPU whose textures are
    smaller than level 0 fetches only the levels it can hold.
``data/panorama/tiles/L/X_Y.bin``
    A tiled panorama (one read out of core: ``panorama.tiled``, a :class:`terrell.io.tiled.TiledSource`)
    as tiles: tile (X, Y) of level L, with a border of :data:`~terrell.viewer.payloads.TILE_BORDER`
    texels (:func:`~terrell.viewer.payloads.tiled_region_bytes`), for the levels wider than
    :data:`~terrell.viewer.payloads.BASE_MAX_WIDTH`; the level at most that wide and those coarser are
    its ``level-K.bin`` files (``K`` counted from the finest level), the base the page always holds
    and draws where a tile has not arrived. The page fetches the tiles each region of its view needs,
    the level chosen from the aberration's local scale there (``static/tiles.js``). An export writes
    every tile: a gigapixel panorama's site is as large as its pyramid.
``data/tables/MODEL.bin``, ``data/tables/MODEL/N.bin``
    The colour tables of the CPU renderer's Doppler stage (:class:`terrell.colour.shift_tables.ColourShift`):
    a model's fixed arrays, and its table over ln D (:func:`terrell.colour.shift_tables.log_table`) over the
    whole range the speed slider reaches (D in [1/1024, 1024]), in files of :data:`CHUNK_NODES` nodes
    of the global ln D grid, node-major. The page fetches the files its speed needs, so a view sees the
    very nodes the CPU interpolates between; no table depends on the speed it was fetched for.
``data/sky.bin``
    The Hipparcos 2 stars and the Planck table (:func:`~terrell.viewer.payloads.sky_payload`).

Every ``.bin`` is little-endian and is stored either ``raw`` (what the server sends) or
``shuffle-gzip`` (what an export writes: the bytes of each element regrouped by significance, then
gzip at level 6 — level 9 saves 0.5 % in three times the time — with no timestamp, so that an export
is the same bytes each time; the page inflates it with the browser's own ``DecompressionStream``). Its
entry in ``site.json`` says which, and its decoded length.
"""

from __future__ import annotations

import functools
import gzip
import json
import os
import re
import shutil
import tempfile
import threading
from collections import OrderedDict
from collections.abc import Callable, Iterator, Mapping
from pathlib import Path
from typing import Any

import numpy as np

from terrell.colour.blackbody import planck_table
from terrell.colour.shift_tables import ColourShift, log_table, log_table_layout, model_code
from terrell.errors import OutputError
from terrell.options import SPECTRA
from terrell.sampling.panorama import Panorama
from terrell.sky.star_field import StarField
from terrell.viewer.payloads import (
    BASE_MAX_WIDTH,
    SITE_FORMAT,
    TILE_BORDER,
    UPLOAD_BYTES,
    options_script,
    pyramid_level_bytes,
    sky_payload,
    tile_upload_format,
    tiled_region_bytes,
    upload_format,
)

__all__ = [
    "SITE_FORMAT",
    "SITE_JSON",
    "STATIC_DIR",
    "CHUNK_NODES",
    "CONTENT_SECURITY_POLICY",
    "CONTENT_TYPES",
    "ENCODINGS",
    "BROWSER_IMAGE_EXTENSIONS",
    "Site",
    "export_site",
    "static_manifest",
    "encode_file",
]

#: Where the page finds the site's description, relative to the site's root.
SITE_JSON = "data/site.json"

#: The viewer's static files, shipped inside the package.
STATIC_DIR = Path(__file__).parent / "static"

#: The page's content-security policy: nothing loads from anywhere but the site itself. The server sends
#: it as a header and ``index.html`` declares it in a ``<meta>`` (a static host sends no headers);
#: ``tests/viewer/test_site.py`` checks that the two agree.
CONTENT_SECURITY_POLICY = "default-src 'self'; img-src 'self' blob: data:; style-src 'self' 'unsafe-inline'"

#: Nodes of the global ln D grid per table file: a sigmoid chroma node is 3·32·32 colours (36 KiB as
#: float32), so 32 nodes make files of 1.1 MiB; a matrix node is 36 bytes, so 512 make 18 KiB, and a
#: server makes the file a view asks for in a fraction of a second (the Gaussian model's whole range,
#: 8193 nodes, takes seconds).
CHUNK_NODES = {"chroma": 32, "matrices": 512}

#: How a ``.bin`` file may be stored (module docstring).
ENCODINGS = ("raw", "shuffle-gzip")

#: Extensions of panorama files the page decodes itself (8-bit JPEG and PNG).
BROWSER_IMAGE_EXTENSIONS = (".jpg", ".jpeg", ".png")

#: Content types of the site's files, by extension; static files of other types are not part of it.
CONTENT_TYPES = {
    ".html": "text/html; charset=utf-8",
    ".js": "text/javascript; charset=utf-8",
    ".mjs": "text/javascript; charset=utf-8",
    ".glsl": "text/plain; charset=utf-8",
    ".txt": "text/plain; charset=utf-8",
    ".md": "text/plain; charset=utf-8",
    ".css": "text/css; charset=utf-8",
    ".json": "application/json; charset=utf-8",
    ".svg": "image/svg+xml; charset=utf-8",
    ".png": "image/png",
    ".jpg": "image/jpeg",
    ".jpeg": "image/jpeg",
    ".webp": "image/webp",
    ".ico": "image/x-icon",
    ".bin": "application/octet-stream",
}

#: Table files a server keeps made (bytes); the sigmoid's whole range is 37 MiB.
_CACHE_BYTES = 96 << 20

#: A tile's path below its panorama's prefix, ``tiles/L/X_Y.bin``: decimal numbers without leading
#: zeros (one name a tile), at most 9 digits each.
_TILE_PATH = re.compile(r"tiles/(0|[1-9][0-9]{0,8})/(0|[1-9][0-9]{0,8})_(0|[1-9][0-9]{0,8})\.bin")


def static_manifest(static_dir: str | os.PathLike[str] = STATIC_DIR) -> dict[str, Path]:
    """Posix path relative to ``static_dir`` → file, for the regular files of the site's types under it.

    Symbolic links, hidden files and hidden directories are left out; a missing directory gives {}.
    """
    root = Path(static_dir)
    manifest: dict[str, Path] = {}
    if not root.is_dir():
        return manifest
    for folder, dirs, files in os.walk(root, followlinks=False):
        dirs[:] = sorted(d for d in dirs if not d.startswith(".") and not os.path.islink(os.path.join(folder, d)))
        for name in sorted(files):
            file = Path(folder) / name
            if (
                name.startswith(".")
                or file.is_symlink()
                or not file.is_file()
                or file.suffix.lower() not in CONTENT_TYPES
            ):
                continue
            manifest[file.relative_to(root).as_posix()] = file
    return manifest


def encode_file(data: bytes | np.ndarray, encoding: str, element_bytes: int) -> bytes:
    """A data file's bytes as stored with ``encoding`` (one of :data:`ENCODINGS`): as they are, or
    each element's bytes regrouped by significance (``element_bytes`` a value) and gzipped."""
    raw = np.ascontiguousarray(data).data.cast("B") if isinstance(data, np.ndarray) else memoryview(data)
    if encoding == "raw":
        return bytes(raw)
    if encoding != "shuffle-gzip":
        raise ValueError(f"encoding must be one of {', '.join(ENCODINGS)}, got {encoding!r}")
    if len(raw) % element_bytes:
        raise ValueError(f"{len(raw)} bytes are not a whole number of {element_bytes}-byte elements")
    # Byte k of every element together: the exponents and high bytes of neighbouring values repeat,
    # which gzip finds (a sigmoid table 26 → 19 MB, half-float levels 3.5 → 2.6 MB).
    planes = np.frombuffer(raw, dtype=np.uint8).reshape(-1, element_bytes).T
    return gzip.compress(np.ascontiguousarray(planes).tobytes(), compresslevel=6, mtime=0)


class Site:
    """The data files of one viewer site (module docstring), made when first asked for.

    Parameters
    ----------
    panorama : Panorama
        What the page shows.
    name : str
        Its name on the page.
    source : path-like, optional
        The file it was read from: an 8-bit JPEG or PNG is given to the page as it is (the browser
        decodes it); anything else, or no file, as the mip levels.
    defaults : mapping of str to str, optional
        The page's initial state, as its URL's query would give it (``{"beta": "0.9", "stars": "6"}``;
        the names are the page's, ``static/state.js``); a URL's own query overrides them.
    encoding : str
        How the ``.bin`` files are stored (:data:`ENCODINGS`): ``raw`` for a server, ``shuffle-gzip``
        for an export.
    upload : str, optional
        The URL (relative to the page) that takes a file the browser cannot decode, or None (a static
        site: the page opens JPEG and PNG files itself and says that others need ``terrell view``).
    """

    def __init__(
        self,
        panorama: Panorama,
        *,
        name: str,
        source: str | os.PathLike[str] | None = None,
        defaults: Mapping[str, str] | None = None,
        encoding: str = "raw",
        upload: str | None = None,
    ) -> None:
        if encoding not in ENCODINGS:
            raise ValueError(f"encoding must be one of {', '.join(ENCODINGS)}, got {encoding!r}")
        self.encoding = encoding
        self.upload = upload
        self.defaults = {str(k): str(v) for k, v in (defaults or {}).items()}
        #: Data file path → (function making its decoded bytes, element bytes, whether it may be
        #: compressed: the page's JSON and the user's own image file are sent as they are).
        self._makers: dict[str, tuple[Callable[[], bytes | np.ndarray], int, bool]] = {}
        self._lock = threading.Lock()
        self._cache: OrderedDict[str, bytes] = OrderedDict()
        self._cached_bytes = 0
        #: Tiled panoramas by prefix: (their source, the tiled levels' (width, height, tile width, tile
        #: height, columns, rows)); their tiles are data files named by pattern, not each made in advance.
        self._tile_sets: dict[str, tuple[Any, list[tuple[int, ...]]]] = {}
        self._sky: tuple[dict, bytes] | None = None
        self._panorama = self.panorama_entry(panorama, name, "data/panorama", source)
        self._tables = {spectrum: self._table_entry(spectrum) for spectrum in SPECTRA}
        # The sky's arrays are described in a file of their own, fetched with them: reading the
        # catalogue takes about a second, which the page's first request should not wait for.
        self._makers["data/sky.json"] = (
            lambda: json.dumps(self._sky_payload()[0], sort_keys=True).encode("utf-8"),
            1,
            False,
        )
        self._sky_entry = {
            "description": "data/sky.json",
            "file": self._entry("data/sky.bin", lambda: self._sky_payload()[1], 4),
        }

    # --- the description ---------------------------------------------------------------------------

    def description(self) -> dict[str, Any]:
        """``data/site.json``: the panorama, the tables, the sky (its arrays are described in
        ``data/sky.json``, made when the catalogue is read), the defaults, and where uploads go."""
        return {
            "format": SITE_FORMAT,
            "panorama": self._panorama,
            "tables": self._tables,
            "sky": self._sky_entry,
            "defaults": self.defaults,
            "upload": self.upload,
        }

    def description_bytes(self) -> bytes:
        """:meth:`description` as the JSON the page reads (sorted keys: the same bytes each time)."""
        return json.dumps(self.description(), sort_keys=True, separators=(",", ":"), allow_nan=False).encode("utf-8")

    def panorama_entry(
        self, panorama: Panorama, name: str, prefix: str, source: str | os.PathLike[str] | None = None
    ) -> dict[str, Any]:
        """The description of a panorama whose files go under ``prefix`` (``data/panorama``): its
        source file if the browser decodes it, else its levels, one file each; the files are added to
        the site."""
        tiled = getattr(panorama, "tiled", None)
        if tiled is not None:
            return self._tiled_entry(tiled, name, prefix)
        pyramid = panorama.pyramid
        width, height = int(pyramid.widths[0]), int(pyramid.heights[0])
        entry: dict[str, Any] = {"name": str(name), "width": width, "height": height}
        path = Path(source) if source is not None else None
        if path is not None and _browser_decodes(path, pyramid):
            url = prefix + path.suffix.lower()
            # The user's file, read when asked for: the server serves only what it was given.
            self._makers[url] = (path.read_bytes, 1, False)
            entry["image"] = {"url": url, "encoding": "raw", "element_bytes": 1, "length": path.stat().st_size}
            return entry
        texel_format = upload_format(pyramid)
        element = 1 if texel_format == "srgb8" else 2
        levels = []
        for k in range(pyramid.levels):
            url = f"{prefix}/level-{k}.bin"
            level: dict[str, Any] = {
                "width": int(pyramid.widths[k]),
                "height": int(pyramid.heights[k]),
                "format": texel_format,
            }
            level.update(self._entry(url, functools.partial(pyramid_level_bytes, pyramid, k), element))
            level["length"] = level["width"] * level["height"] * 3 * element
            levels.append(level)
        entry["levels"] = levels
        return entry

    # --- the files ---------------------------------------------------------------------------------

    def data_paths(self) -> list[str]:
        """Every data file of the site but ``data/site.json``, in a stable order (a tiled panorama's
        tiles level by level, row by row, after the other files)."""
        tiles = [
            f"{prefix}/tiles/{level}/{x}_{y}.bin"
            for prefix, (_, levels) in sorted(self._tile_sets.items())
            for level, (*_, columns, rows) in enumerate(levels)
            for y in range(rows)
            for x in range(columns)
        ]
        return sorted(self._makers) + tiles

    def data_file(self, path: str) -> bytes | None:
        """The stored bytes of data file ``path`` (as :meth:`data_paths` names it), made now if not
        kept from before; None for a path that is not one of the site's."""
        if path == SITE_JSON:
            return self.description_bytes()
        maker = self._makers.get(path) or self._tile_maker(path)
        if maker is None:
            return None
        with self._lock:
            cached = self._cache.get(path)
            if cached is not None:
                self._cache.move_to_end(path)
                return cached
        make, element_bytes, compressible = maker
        data = encode_file(make(), self.encoding if compressible else "raw", element_bytes)
        with self._lock:
            if path not in self._cache:
                self._cache[path] = data
                self._cached_bytes += len(data)
            # The user's panorama file is read again if dropped; tables are made again.
            while self._cached_bytes > _CACHE_BYTES and len(self._cache) > 1:
                _, dropped = self._cache.popitem(last=False)
                self._cached_bytes -= len(dropped)
        return data

    def forget(self, prefix: str) -> None:
        """Drop the data files under ``prefix`` (an uploaded panorama the page no longer shows)."""
        with self._lock:
            for path in [p for p in self._makers if p.startswith(prefix)]:
                del self._makers[path]
            for key in [p for p in self._tile_sets if (p + "/").startswith(prefix)]:
                del self._tile_sets[key]
            for path in [p for p in self._cache if p.startswith(prefix)]:
                self._cached_bytes -= len(self._cache.pop(path))

    # --- private -----------------------------------------------------------------------------------

    def _entry(self, url: str, make: Callable[[], bytes | np.ndarray], element_bytes: int) -> dict[str, Any]:
        """Add data file ``url`` (its decoded bytes from ``make``) and return its description."""
        self._makers[url] = (make, element_bytes, True)
        return {"url": url, "encoding": self.encoding, "element_bytes": element_bytes}

    def _tiled_entry(self, source, name: str, prefix: str) -> dict[str, Any]:
        """The description of a tiled panorama (module docstring): its equirect levels finer than the
        base as tiles, the base (the finest at most :data:`BASE_MAX_WIDTH` wide, or the coarsest
        there is) and the levels past it as whole files, all in one upload format."""
        texel_format = tile_upload_format(source)
        element = UPLOAD_BYTES[texel_format]
        # Equirect levels only (a Deep Zoom pyramid's last levels are not 2:1).
        usable = [k for k, (w, h) in enumerate(source.levels) if w == 2 * h]
        if not usable:
            raise ValueError(f"'{source.path}' has no equirectangular (2:1) level")
        base = next((k for k in usable if source.levels[k][0] <= BASE_MAX_WIDTH), usable[-1])
        width, height = source.levels[usable[0]]
        tiled_levels: list[tuple[int, ...]] = []
        for k in [k for k in usable if k < base]:
            w, h = source.levels[k]
            tw, th = source.tile_sizes[k]
            tiled_levels.append((k, w, h, tw, th, -(-w // tw), -(-h // th)))
        whole = []
        for count, k in enumerate(k for k in usable if k >= base):
            w, h = source.levels[k]
            url = f"{prefix}/level-{len(tiled_levels) + count}.bin"
            level: dict[str, Any] = {"width": w, "height": h, "format": texel_format}
            level.update(self._entry(url, functools.partial(tiled_region_bytes, source, k, 0, 0, w, h), element))
            level["length"] = w * h * 3 * element
            whole.append(level)
        entry = {"name": str(name), "width": width, "height": height, "levels": whole}
        if not tiled_levels:
            return entry  # small enough to be its own base: an ordinary panorama's levels
        self._tile_sets[prefix] = (source, tiled_levels)
        tiles = {
            "url": f"{prefix}/tiles/{{level}}/{{x}}_{{y}}.bin",
            "encoding": self.encoding,
            "element_bytes": element,
            "format": texel_format,
            "border": TILE_BORDER,
            "levels": [
                {
                    "width": w,
                    "height": h,
                    "tile_width": tw,
                    "tile_height": th,
                    "columns": cols,
                    "rows": rows,
                    "format": texel_format,
                }
                for _, w, h, tw, th, cols, rows in tiled_levels
            ],
        }
        return {**entry, "tiles": tiles}

    def _tile_maker(self, path: str) -> tuple[Callable[[], np.ndarray], int, bool] | None:
        """The maker of tile file ``path`` of a tiled panorama (``PREFIX/tiles/L/X_Y.bin``), or None
        if it names no tile the site has."""
        prefix, _, rest = path.partition("/tiles/")
        entry = self._tile_sets.get(prefix)
        match = _TILE_PATH.fullmatch("tiles/" + rest)
        if entry is None or match is None:
            return None
        source, levels = entry
        level, x, y = (int(g) for g in match.groups())
        if level >= len(levels):
            return None
        k, w, h, tw, th, columns, rows = levels[level]
        if x >= columns or y >= rows:
            return None
        x0, y0 = x * tw, y * th
        make = lambda: tiled_region_bytes(source, k, x0, y0, min(w, x0 + tw), min(h, y0 + th), TILE_BORDER)  # noqa: E731
        return make, UPLOAD_BYTES[tile_upload_format(source)], True

    def _table_entry(self, spectrum: str) -> dict[str, Any]:
        """The description of a spectral model's tables: its fixed arrays in one file and its table
        over ln D in files of :data:`CHUNK_NODES` nodes (module docstring)."""
        layout = log_table_layout(spectrum)
        entry: dict[str, Any] = {"code": model_code(spectrum), "arrays": [], "log_table": None}
        if layout is None:
            # The fixed arrays of a model whose tables do not depend on D (dominant-wavelength's).
            shift = ColourShift(spectrum)
            arrays = {
                name: array
                for name, array in shift.tables().items()
                if name not in ("matrices", "chroma", "table_params")
            }
            described, make = _packed(arrays)
            entry["arrays"] = described
            entry["file"] = self._entry(f"data/tables/{spectrum}.bin", make, 4)
        if layout is not None:
            nodes = CHUNK_NODES[layout.name]
            first, last = -layout.limit, layout.limit
            chunks = []
            for k, start in enumerate(range(first, last + 1, nodes)):
                stop = min(start + nodes - 1, last)
                chunk = self._entry(
                    f"data/tables/{spectrum}/{k}.bin", functools.partial(_node_major, spectrum, start, stop), 4
                )
                chunks.append({**chunk, "first": start, "count": stop - start + 1})
            node_shape = list(layout.node_shape)
            entry["log_table"] = {
                "name": layout.name,
                "step": layout.step,
                "first": first,
                "last": last,
                "node_shape": node_shape,
                "chunks": chunks,
            }
        return entry

    def _sky_payload(self) -> tuple[dict, bytes]:
        # Read when first asked for: the catalogue takes about a second.
        if self._sky is None:
            with self._lock:
                if self._sky is None:
                    self._sky = sky_payload(StarField.hipparcos(), planck_table())
        return self._sky


def export_site(
    site: Site,
    directory: str | os.PathLike[str],
    *,
    static_dir: str | os.PathLike[str] = STATIC_DIR,
    progress: Callable[[str], None] | None = None,
) -> dict[str, int]:
    """Write ``site`` as a folder any static file host serves, and return each file's size in bytes.

    The folder is written beside ``directory`` under a temporary name and renamed into place when
    whole, so a failed export leaves nothing half-written. ``directory`` may be missing, empty, or a
    site written before (it is then replaced); a folder holding anything else is refused, since
    replacing it would lose data.

    Raises
    ------
    OutputError
        If ``directory`` holds other files, or cannot be written.
    """
    target = Path(directory)
    _check_export_target(target)
    parent = target.parent if str(target.parent) else Path(".")
    try:
        temporary = Path(tempfile.mkdtemp(prefix=f".{target.name}-", dir=parent))
    except OSError as exc:
        raise OutputError(f"cannot write '{target}': {exc.strerror or exc}") from None
    sizes: dict[str, int] = {}
    try:
        files = dict(_site_files(site, static_dir))
        for count, (path, make) in enumerate(files.items()):
            if progress is not None:
                progress(f"writing {path} ({count + 1} of {len(files)})")
            data = make()
            out = temporary / path
            out.parent.mkdir(parents=True, exist_ok=True)
            out.write_bytes(data)
            sizes[path] = len(data)
        os.chmod(temporary, 0o755)
        _replace(temporary, target)
    except BaseException:
        shutil.rmtree(temporary, ignore_errors=True)
        raise
    return sizes


def _site_files(site: Site, static_dir: str | os.PathLike[str]) -> Iterator[tuple[str, Callable[[], bytes]]]:
    """(path in the site, function making its bytes) of every file of an exported site."""
    manifest = static_manifest(static_dir)
    if "index.html" not in manifest:
        raise OutputError(
            f"cannot export the viewer: its page is missing ({Path(static_dir) / 'index.html'}); reinstall terrell"
        )
    yield "index.html", manifest["index.html"].read_bytes
    for rel, file in manifest.items():
        if rel != "index.html" and rel != "options.js":
            yield f"static/{rel}", file.read_bytes
    yield "static/options.js", options_script
    for path in site.data_paths():
        yield path, functools.partial(_data_file, site, path)
    yield SITE_JSON, site.description_bytes


def _data_file(site: Site, path: str) -> bytes:
    """The bytes of one of the data files the site lists (:meth:`Site.data_paths`)."""
    data = site.data_file(path)
    if data is None:
        raise ValueError(f"expected one of the site's data files, got {path!r}")
    return data


def _check_export_target(target: Path) -> None:
    if target.exists() or target.is_symlink():
        if not target.is_dir() or target.is_symlink():
            raise OutputError(f"cannot export to '{target}': it exists and is not a directory")
        entries = list(target.iterdir())
        if entries and not (target / SITE_JSON).is_file():
            raise OutputError(
                f"cannot export to '{target}': it is a directory holding other files (choose a new or empty one)"
            )
    parent = target.parent if str(target.parent) else Path(".")
    if not parent.is_dir():
        raise OutputError(f"cannot export to '{target}': directory '{parent}' does not exist")
    if not os.access(parent, os.W_OK):
        raise OutputError(f"cannot export to '{target}': directory '{parent}' is not writable")


def _replace(temporary: Path, target: Path) -> None:
    """Move the whole new folder into place; an earlier site there is removed only once it is."""
    if not target.exists():
        temporary.rename(target)
        return
    old = target.with_name(f".{target.name}-old-{os.getpid()}")
    target.rename(old)
    try:
        temporary.rename(target)
    except BaseException:
        old.rename(target)
        raise
    shutil.rmtree(old, ignore_errors=True)


def _browser_decodes(path: Path, pyramid) -> bool:
    """Whether the page can decode the panorama file itself, to the codes terrell decoded: an 8-bit
    JPEG or PNG (16-bit PNGs and TIFFs are sent as levels)."""
    return path.suffix.lower() in BROWSER_IMAGE_EXTENSIONS and pyramid.texel_format == "srgb8" and path.is_file()


def _node_major(spectrum: str, first: int, last: int) -> np.ndarray:
    """Nodes ``first … last`` of a model's ln D table as little-endian float32, node-major."""
    # log_table spans two nodes at least: a file of one node takes the last of two.
    start = min(first, last - 1)
    table = log_table(spectrum, start, last)
    if table.ndim == 5:
        table = np.moveaxis(table, 3, 0)  # (3, R, R, n, 3) → (n, 3, R, R, 3)
    return np.ascontiguousarray(table[first - start :], dtype="<f4")


def _packed(arrays: Mapping[str, np.ndarray]) -> tuple[list[dict], Callable[[], bytes]]:
    """Arrays packed one after the other as little-endian 4-byte values (int32 for integers, float32
    otherwise), their descriptions (name, dtype, shape, offset, length), and the maker of the bytes."""
    described = []
    offset = 0
    for name, array in arrays.items():
        kind = "i32" if np.issubdtype(array.dtype, np.integer) else "f32"
        length = int(array.size) * 4
        described.append({"name": name, "dtype": kind, "shape": list(array.shape), "offset": offset, "length": length})
        offset += length

    def make() -> bytes:
        return b"".join(
            np.ascontiguousarray(array, dtype="<i4" if np.issubdtype(array.dtype, np.integer) else "<f4").tobytes()
            for array in arrays.values()
        )

    return described, make
