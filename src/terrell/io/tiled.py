"""Tiled panoramas: gigapixel sources read a tile at a time, through a cache of bounded size.

:func:`open_tiled` opens

- a tiled TIFF or BigTIFF (8- or 16-bit sRGB codes, or float linear; RGB, grey, alpha dropped),
  pyramidal or not: a pyramid is read as the first image's SubIFDs (libvips ``tiffsave --pyramid
  --subifd``, tifffile, terrell's own) or as the directories that follow it, each half the size of the
  one before (libvips ``tiffsave --pyramid``, GDAL's overviews). A striped TIFF is read too, a strip
  being a tile the width of the image. Compressions: none, Deflate, LZMA and PackBits with tifffile
  alone; LZW, JPEG, WebP and the others only where the ``imagecodecs`` package is installed;
- a Deep Zoom pyramid (``NAME.dzi`` + ``NAME_files/LEVEL/COL_ROW.jpg|png``, :mod:`terrell.io.deepzoom`);
- a Pannellum multires folder (``config.json`` whose ``multiRes`` names ``basePath``, ``path`` such as
  ``/%l/%s%y_%x``, ``extension``, ``tileResolution``, ``maxLevel`` and ``cubeResolution``, and the
  cube faces' tiles), a :class:`TiledCubeSource`.

An equirect source (:class:`TiledSource`) has ``levels``, (width, height) finest first, and reads
any tile or region of any level (:meth:`TiledSource.read_tile`, :meth:`TiledSource.read_region`) as
it is stored: uint8 or uint16 sRGB codes, or float32 linear values, always RGB. Decoded tiles are
kept in a :class:`TileCache` of bounded size (bytes, least recently used first out), shared by
every source opened with it.

A source without a pyramid of its own gets terrell's: :func:`with_levels` builds the coarser levels
once, streaming the source in bands of tile rows through the caller's filter (the loader passes the
box filter of the in-memory mip pyramid, so that the levels are bit for bit the in-memory mips) into
a pyramidal TIFF beside the source (or in the user's cache folder if that is not writable), written
under a temporary name and renamed. :func:`write_pyramid_tiff` is the same writer for ``terrell
tile``. Nothing here decodes more than a band of tile rows at a time except where asked for a whole
level, and that is checked against the decode budget (:mod:`terrell.io.budget`) first.

Pannellum's faces are those of terrell's cube maps (docs/design.md §2): f, b, u, d, l, r are posz,
negz, posy, negy, negx, posx, each seen from inside with its rows downwards — libpannellum draws face
f on the cube's −z side of WebGL's right-handed frame (forward), image right towards +x and down
towards −y, b with image right −x, u with image down towards the front, d with image down towards
the back, l with image right towards the front, r with image right towards the back.

References
----------
- Adobe, *TIFF Revision 6.0* (tiles: TileWidth, TileLength, TileOffsets) and *TIFF Technical Note 1*
  (SubIFDs); the BigTIFF specification (64-bit offsets).
- M. Petroff, Pannellum ``utils/multires/generate.py`` and ``src/js/libpannellum.js`` (the multires
  layout, the levels 1 … maxLevel and the faces' orientation).
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import logging
import os
import tempfile
import threading
from collections import OrderedDict
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any, Protocol

import numpy as np
import tifffile
from numpy.typing import NDArray

from terrell.errors import InputError, OutputError
from terrell.io._files import file_problem, os_reason
from terrell.io.atomic import atomic_path
from terrell.io.budget import check_decoded_size
from terrell.io.deepzoom import read_dzi
from terrell.io.images import decode_image_bytes
from terrell.io.tiff import tiff_layout

__all__ = [
    "TILE_CACHE_BYTES",
    "TILE_SIZES",
    "DEFAULT_TILE_SIZE",
    "PANNELLUM_FACES",
    "TileCache",
    "TiledSource",
    "TiledCubeSource",
    "LevelFilter",
    "open_tiled",
    "is_tiled_source",
    "array_source",
    "level_sizes",
    "with_levels",
    "write_pyramid_tiff",
    "levels_cache_path",
    "equirect_cache",
]

# tifffile reports what it skips in a damaged file through the logging module, which would print it on
# stderr past terrell's one line: its records are dropped; what matters is raised and reported.
logging.getLogger("tifffile").setLevel(logging.CRITICAL + 1)

#: Bytes of decoded tiles a :class:`TileCache` keeps by default (256 MiB: 340 tiles of 512² RGB8).
TILE_CACHE_BYTES = 256 << 20

#: Tile sides ``terrell tile`` writes, and the default.
TILE_SIZES: tuple[int, ...] = (256, 512)
DEFAULT_TILE_SIZE = 512

#: Pannellum's face letters, in terrell's cube-face order (posx, negx, posy, negy, posz, negz).
PANNELLUM_FACES: tuple[str, ...] = ("r", "l", "u", "d", "f", "b")

#: Deflate level of written pyramids: 1 compresses a photograph nearly as well as 6, several times faster.
_DEFLATE_LEVEL = 1

#: Level-0 rows handed to the filter at a time (even: 2×2 boxes never straddle two pushes).
_CHAIN_ROWS = 32

#: Version of the levels cache's layout (in its description: a cache of another version is rebuilt).
_CACHE_VERSION = 1
#: The key of a written pyramid's description that says its levels are terrell's (its value: the version).
_LEVELS_KEY = "terrell-levels"


# --- the tile cache ----------------------------------------------------------------------------------


class TileCache:
    """Decoded tiles, at most ``max_bytes`` of them, the least recently used dropped first.

    Thread-safe. ``decoded_tiles`` and ``decoded_bytes`` count every decode (a miss), ``hits`` every
    tile served from the cache; ``bytes`` is what it holds now (never more than ``max_bytes``: a tile
    larger than that is handed out and not kept).
    """

    def __init__(self, max_bytes: int = TILE_CACHE_BYTES) -> None:
        if max_bytes < 0:
            raise ValueError(f"max_bytes must be ≥ 0, got {max_bytes}")
        self.max_bytes = int(max_bytes)
        self.bytes = 0
        self.decoded_tiles = 0
        self.decoded_bytes = 0
        self.hits = 0
        self._tiles: OrderedDict[tuple, NDArray] = OrderedDict()
        self._lock = threading.Lock()

    def get(self, key: tuple, decode: Callable[[], NDArray]) -> NDArray:
        """The tile under ``key``, decoded by ``decode()`` if not held (read-only array)."""
        with self._lock:
            tile = self._tiles.get(key)
            if tile is not None:
                self._tiles.move_to_end(key)
                self.hits += 1
                return tile
        tile = decode()
        tile.flags.writeable = False
        with self._lock:
            self.decoded_tiles += 1
            self.decoded_bytes += tile.nbytes
            if tile.nbytes <= self.max_bytes and key not in self._tiles:
                self._tiles[key] = tile
                self.bytes += tile.nbytes
                while self.bytes > self.max_bytes:
                    _, dropped = self._tiles.popitem(last=False)
                    self.bytes -= dropped.nbytes
        return tile

    def __len__(self) -> int:
        return len(self._tiles)

    def clear(self) -> None:
        """Drop every tile (the counters stay)."""
        with self._lock:
            self._tiles.clear()
            self.bytes = 0


_SHARED_CACHE = TileCache()


# --- equirect sources --------------------------------------------------------------------------------


class TiledSource:
    """An equirect panorama stored in tiles, level 0 the finest (subclasses decode the tiles).

    Attributes
    ----------
    path : Path
    levels : list of (width, height)
        Every level, finest first.
    tile_sizes : list of (width, height)
        Each level's tile size (a striped TIFF's tiles are its strips).
    dtypes : list of numpy dtypes
        What each level's samples are: uint8 or uint16 sRGB codes, or float32 linear values.
    encoding : {"srgb", "linear"}
    own_pyramid : bool
        Whether the levels past 0 are the source's own (a TIFF's SubIFDs, a DZI's levels) rather
        than terrell's (:func:`with_levels`).
    terrell_levels : bool
        Whether the levels past 0 were made by terrell's filter (:func:`write_pyramid_tiff`, which
        says so in the file's description, or :func:`with_levels`), so that they are the in-memory
        mips bit for bit.
    """

    path: Path
    levels: list[tuple[int, int]]
    tile_sizes: list[tuple[int, int]]
    dtypes: list[np.dtype]
    encoding: str
    own_pyramid: bool
    terrell_levels: bool = False

    def __init__(self, cache: TileCache | None = None) -> None:
        self.cache = _SHARED_CACHE if cache is None else cache

    @property
    def tile_size(self) -> tuple[int, int]:
        """Level 0's tile (width, height)."""
        return self.tile_sizes[0]

    def grid(self, level: int) -> tuple[int, int]:
        """Tiles across and down of ``level``."""
        (width, height), (tile_width, tile_height) = self.levels[level], self.tile_sizes[level]
        return -(-width // tile_width), -(-height // tile_height)

    def read_tile(self, level: int, tx: int, ty: int) -> NDArray:
        """Tile (``tx``, ``ty``) of ``level`` (h, w, 3), cut at the level's right and bottom edges,
        through the cache (read-only)."""
        self._check_tile(level, tx, ty)
        return self.cache.get((id(self), level, tx, ty), lambda: self._decode_tile(level, tx, ty))

    def read_region(self, level: int, x0: int, y0: int, x1: int, y1: int, *, cached: bool = True) -> NDArray:
        """Pixels [y0, y1) × [x0, x1) of ``level`` as a new (y1 − y0, x1 − x0, 3) array; ``cached=False``
        decodes without the cache (a pass over the whole source must not flush it)."""
        width, height = self.levels[self._check_level(level)]
        if not (0 <= x0 < x1 <= width and 0 <= y0 < y1 <= height):
            raise ValueError(f"region [{x0}, {x1}) × [{y0}, {y1}) is not inside level {level} ({width}x{height})")
        tile_width, tile_height = self.tile_sizes[level]
        out = np.empty((y1 - y0, x1 - x0, 3), dtype=self.dtypes[level])
        for ty in range(y0 // tile_height, (y1 - 1) // tile_height + 1):
            for tx in range(x0 // tile_width, (x1 - 1) // tile_width + 1):
                tile = self.read_tile(level, tx, ty) if cached else self._decode_tile(level, tx, ty)
                left, top = tx * tile_width, ty * tile_height
                a, b = max(x0, left), min(x1, left + tile.shape[1])
                c, d = max(y0, top), min(y1, top + tile.shape[0])
                out[c - y0 : d - y0, a - x0 : b - x0] = tile[c - top : d - top, a - left : b - left]
        return out

    def read_level(self, level: int) -> NDArray:
        """The whole of ``level`` as a new C-contiguous array that owns its data (decode budget checked
        first; the tiles are decoded without the cache)."""
        width, height = self.levels[self._check_level(level)]
        check_decoded_size(self.path, width, height, 3, self.dtypes[level].itemsize)
        return self.read_region(level, 0, 0, width, height, cached=False)

    def bands(self, level: int, rows: int | None = None) -> Iterator[tuple[int, NDArray]]:
        """(first row, band) of ``level`` top to bottom, ``rows`` rows a band (default: a row of tiles),
        decoded without the cache."""
        width, height = self.levels[self._check_level(level)]
        step = rows or self.tile_sizes[level][1]
        for top in range(0, height, step):
            yield top, self.read_region(level, 0, top, width, min(height, top + step), cached=False)

    def close(self) -> None:
        """Release the files the source holds open."""

    def __enter__(self) -> TiledSource:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    # --- for subclasses

    def _decode_tile(self, level: int, tx: int, ty: int) -> NDArray:  # pragma: no cover - abstract
        raise NotImplementedError

    def _check_level(self, level: int) -> int:
        if not 0 <= level < len(self.levels):
            raise IndexError(f"'{self.path}' has levels 0 to {len(self.levels) - 1}, asked for level {level}")
        return level

    def _check_tile(self, level: int, tx: int, ty: int) -> None:
        columns, rows = self.grid(self._check_level(level))
        if not (0 <= tx < columns and 0 <= ty < rows):
            raise IndexError(f"level {level} of '{self.path}' has {columns}x{rows} tiles, asked for tile ({tx}, {ty})")

    def _expected_tile(self, level: int, tx: int, ty: int) -> tuple[int, int]:
        """(height, width) of tile (tx, ty) of ``level`` once cut at the level's edges."""
        (width, height), (tile_width, tile_height) = self.levels[level], self.tile_sizes[level]
        return min(tile_height, height - ty * tile_height), min(tile_width, width - tx * tile_width)


def _as_rgb(file: Path, samples: NDArray, channels: int) -> NDArray:
    """(h, w, channels) samples of a tile → (h, w, 3) RGB: grey repeated, alpha dropped; float as float32."""
    if samples.dtype.kind == "f" and samples.dtype != np.float32:
        samples = samples.astype(np.float32)
    if channels in (1, 2):
        return np.repeat(samples[:, :, :1], 3, axis=2)
    if channels in (3, 4):
        return np.ascontiguousarray(samples[:, :, :3])
    raise InputError(f"cannot read '{file}': unsupported number of channels ({channels})")


class _TiffSource(TiledSource):
    """A TIFF's image and its pyramid (module docstring), through tifffile."""

    def __init__(self, path: Path, cache: TileCache | None = None) -> None:
        super().__init__(cache)
        self.path = path
        try:
            self._tiff = tifffile.TiffFile(path)
        except Exception as error:  # noqa: BLE001 - tifffile raises many kinds for bad files
            raise InputError(f"cannot read '{path}': not a valid TIFF image (tifffile: {_reason(error)})") from None
        self._lock = threading.Lock()  # one file handle: seek and read together
        try:
            self._pages = self._level_pages()
            self.levels = [(int(page.imagewidth), int(page.imagelength)) for page in self._pages]
            self.tile_sizes = [self._segment_size(page) for page in self._pages]
            self.dtypes = [
                np.dtype(np.float32) if page.dtype.kind == "f" else np.dtype(page.dtype) for page in self._pages
            ]
            self.encoding = "linear" if self.dtypes[0].kind == "f" else "srgb"
            self.own_pyramid = len(self._pages) > 1
            self.terrell_levels = self.own_pyramid and _made_by_terrell(self.description)
            for level, page in enumerate(self._pages):
                self._check_page(level, page)
            self._decode_tile(0, 0, 0)  # the codec is there (LZW and JPEG need imagecodecs)
        except InputError:
            self._tiff.close()
            raise
        except Exception as error:  # noqa: BLE001 - tifffile's parsing of damaged directories
            self._tiff.close()
            raise InputError(f"cannot read '{path}': not a valid TIFF image (tifffile: {_reason(error)})") from None
        except BaseException:
            self._tiff.close()
            raise

    def close(self) -> None:
        self._tiff.close()

    def _level_pages(self) -> list:
        pages = self._tiff.pages
        first = pages.first
        levels = [first]
        if first.subifds:
            for index, offset in enumerate(first.subifds):
                self._tiff.filehandle.seek(offset)
                levels.append(tifffile.TiffPage(self._tiff, index=(0, index)))
        else:
            # Successive directories of halving size (libvips without --subifd, GDAL's overviews).
            for index in range(1, len(pages)):
                page = pages[index]
                if not isinstance(page, tifffile.TiffPage):
                    break
                previous = levels[-1]
                sides = ((page.imagewidth, previous.imagewidth), (page.imagelength, previous.imagelength))
                if not all(abs(now - (before + 1) / 2) <= 0.5 for now, before in sides):
                    break
                levels.append(page)
        return levels

    def _segment_size(self, page) -> tuple[int, int]:
        if page.is_tiled:
            return int(page.tilewidth), int(page.tilelength)
        return int(page.imagewidth), int(min(page.rowsperstrip or page.imagelength, page.imagelength))

    def _check_page(self, level: int, page) -> None:
        where = f"'{self.path}'" + (f" (level {level})" if level else "")
        if (
            page.dtype is None
            or page.dtype.kind not in "uf"
            or page.dtype.itemsize > 4
            or (page.dtype.kind == "u" and page.dtype.itemsize == 4)
        ):
            raise InputError(
                f"cannot read {where}: unsupported sample type {page.dtype} (expected 8- or 16-bit unsigned, or float)"
            )
        if (page.dtype.kind == "f") != (self.encoding == "linear"):
            raise InputError(f"cannot read {where}: its levels mix float and integer samples")
        if page.planarconfig != 1 and page.samplesperpixel > 1:
            raise InputError(
                f"cannot read {where}: separate colour planes are not supported (expected interleaved samples)"
            )
        if int(page.photometric) not in (1, 2) or page.samplesperpixel not in (1, 2, 3, 4):
            raise InputError(
                f"cannot read {where}: unsupported colour layout (photometric {int(page.photometric)}, "
                f"{page.samplesperpixel} samples; expected RGB or grey)"
            )
        orientation = page.tags.get(274)
        if orientation is not None and orientation.value != 1:
            raise InputError(
                f"cannot read {where}: unsupported orientation {orientation.value} (expected rows top to bottom)"
            )
        if page.imagedepth != 1:
            raise InputError(f"cannot read {where}: volumes are not supported")
        width, height = self.tile_sizes[level]
        # A segment is decoded whole: one that is the whole of a huge image (a single strip) cannot be
        # read in parts.
        check_decoded_size(self.path, width, height, page.samplesperpixel, page.dtype.itemsize,
                           hint="it is stored as one block; convert it with a tool that writes tiles")  # fmt: skip

    def _decode_tile(self, level: int, tx: int, ty: int) -> NDArray:
        page = self._pages[level]
        columns, _ = self.grid(level)
        index = ty * columns + tx
        try:
            offset, count = int(page.dataoffsets[index]), int(page.databytecounts[index])
        except IndexError:
            raise InputError(
                f"cannot read '{self.path}': not a valid TIFF image (tile {index} of level {level} is not listed)"
            ) from None
        if count > self._tiff.filehandle.size or offset > self._tiff.filehandle.size:
            raise InputError(
                f"cannot read '{self.path}': not a valid TIFF image "
                f"(tile {index} of level {level} lies past the end of the file)"
            )
        try:
            with self._lock:
                self._tiff.filehandle.seek(offset)
                data = self._tiff.filehandle.read(count)
            segment, _, _ = page.decode(data, index, jpegtables=page.jpegtables)
        except KeyError as error:  # a codec tifffile does not have without imagecodecs
            raise InputError(f"cannot read '{self.path}': {_reason(error)}") from None
        except Exception as error:  # noqa: BLE001 - the codecs raise many kinds for damaged data
            raise InputError(
                f"cannot read '{self.path}': not a valid TIFF image (tile {index} of level {level}: {_reason(error)})"
            ) from None
        if segment is None:
            raise InputError(
                f"cannot read '{self.path}': not a valid TIFF image (tile {index} of level {level} is empty)"
            )
        height, width = self._expected_tile(level, tx, ty)
        samples = segment.reshape(segment.shape[-3:])
        if samples.shape[0] < height or samples.shape[1] < width:
            raise InputError(
                f"cannot read '{self.path}': not a valid TIFF image (tile {index} of level {level} is short)"
            )
        rgb = _as_rgb(self.path, samples[:height, :width], page.samplesperpixel)
        if rgb.dtype == np.float32 and not np.all(np.isfinite(rgb)):
            raise InputError(f"cannot read '{self.path}': tile {index} of level {level} holds NaN or infinite values")
        return rgb

    @property
    def description(self) -> str:
        """The first directory's ImageDescription ("" if none)."""
        tag = self._pages[0].tags.get(270)
        value = tag.value if tag is not None else ""
        return value if isinstance(value, str) else value.decode("utf-8", errors="replace")


class _DeepZoomSource(TiledSource):
    """A Deep Zoom pyramid: its levels finest first, tiles without their overlap."""

    def __init__(self, path: Path, cache: TileCache | None = None) -> None:
        super().__init__(cache)
        self.path = path
        self.info = read_dzi(path)
        if _is_directory(self.info.tiles) is False:
            raise InputError(f"cannot read '{path}': its tiles folder '{self.info.tiles}' does not exist")
        top = self.info.max_level
        self._dzi_levels = list(range(top, -1, -1))
        self.levels = [self.info.level_size(level) for level in self._dzi_levels]
        self.tile_sizes = [(self.info.tile_size, self.info.tile_size)] * len(self.levels)
        self.encoding = "srgb"
        self.own_pyramid = True
        self.dtypes = [np.dtype(np.uint8)] * len(self.levels)
        # PNG tiles may be 16-bit: the coarsest level's one tile says which.
        self.dtypes = [self._decode_tile(len(self.levels) - 1, 0, 0).dtype] * len(self.levels)

    def _decode_tile(self, level: int, tx: int, ty: int) -> NDArray:
        overlap, size = self.info.overlap, self.info.tile_size
        file = self.info.tiles / str(self._dzi_levels[level]) / f"{tx}_{ty}.{self.info.format}"
        height, width = self._expected_tile(level, tx, ty)
        left, top = (overlap if tx > 0 else 0), (overlap if ty > 0 else 0)
        level_width, level_height = self.levels[level]
        # The tile as stored: its own pixels and the overlap on the sides that have a neighbour.
        stored_width = left + width + min(overlap, level_width - tx * size - width)
        stored_height = top + height + min(overlap, level_height - ty * size - height)
        rgb = _read_tile_image(self.path, file, (stored_width, stored_height))
        if rgb.shape[:2] != (stored_height, stored_width):
            raise InputError(
                f"cannot read '{file}': a Deep Zoom tile of {rgb.shape[1]}x{rgb.shape[0]} where "
                f"{stored_width}x{stored_height} belongs (level {self._dzi_levels[level]}, tile {tx}_{ty})"
            )
        return np.ascontiguousarray(rgb[top : top + height, left : left + width])


class _ArraySource(TiledSource):
    """An image already in memory, as a source of bands (``terrell tile`` of a JPEG, PNG, EXR…)."""

    def __init__(self, path: Path, image: NDArray, encoding: str) -> None:
        super().__init__(TileCache(0))
        self.path, self._image = path, image
        height, width = image.shape[:2]
        self.levels, self.tile_sizes = [(width, height)], [(width, min(height, DEFAULT_TILE_SIZE))]
        self.dtypes, self.encoding, self.own_pyramid = [image.dtype], encoding, False

    def _decode_tile(self, level: int, tx: int, ty: int) -> NDArray:
        rows = self.tile_sizes[0][1]
        return self._image[ty * rows : (ty + 1) * rows]


def array_source(path: str | os.PathLike[str], image: NDArray, encoding: str) -> TiledSource:
    """An (H, W, 3) image in memory (uint8/uint16 sRGB codes or float32 linear, ``encoding``) as a
    :class:`TiledSource` of one level, named ``path`` in messages."""
    if image.ndim != 3 or image.shape[2] != 3:
        raise ValueError(f"expected an (H, W, 3) image, got shape {image.shape}")
    return _ArraySource(Path(path), image, encoding)


# --- cube sources (Pannellum) --------------------------------------------------------------------------


class TiledCubeSource:
    """A Pannellum multires cube map: six faces per level, finest first, in tiles.

    Attributes
    ----------
    path : Path
        The folder (holding ``config.json``).
    levels : list of int
        Each level's face side in pixels, finest first (Pannellum's level ``maxLevel`` first).
    tile_size : int
    dtype : numpy dtype (uint8 or uint16 sRGB codes)
    """

    encoding = "srgb"

    def __init__(self, path: Path, cache: TileCache | None = None) -> None:
        self.cache = _SHARED_CACHE if cache is None else cache
        self.path = path
        config = path / "config.json"
        try:
            text = config.read_bytes()[: 1 << 20]
            multires = json.loads(text)["multiRes"]
            self._template = str(multires["path"])
            self._extension = str(multires["extension"]).lower().lstrip(".")
            self.tile_size = int(multires["tileResolution"])
            max_level = int(multires["maxLevel"])
            cube = int(multires["cubeResolution"])
            base = str(multires.get("basePath", "") or "")
        except OSError as error:
            raise InputError(f"cannot read '{config}': {os_reason(error)}") from None
        except (ValueError, KeyError, TypeError) as error:
            raise InputError(
                f"cannot read '{config}': not a Pannellum multires configuration ({_reason(error)})"
            ) from None
        if "://" in base or base.startswith("//"):
            raise InputError(f"cannot read '{config}': its basePath {base!r} is a URL (terrell reads tiles from files)")
        if not (0 < self.tile_size <= 1 << 16 and 0 < max_level <= 32 and 0 < cube <= 1 << 20):
            raise InputError(
                f"cannot read '{config}': tileResolution {self.tile_size}, maxLevel {max_level}, "
                f"cubeResolution {cube} are not a tile set"
            )
        if self._extension not in ("jpg", "jpeg", "png"):
            raise InputError(
                f"cannot read '{config}': tiles in {self._extension!r} are not supported (expected jpg or png)"
            )
        if (
            "%s" not in self._template
            or "%l" not in self._template
            or "%x" not in self._template
            or "%y" not in self._template
        ):
            raise InputError(f"cannot read '{config}': its path {self._template!r} must hold %l, %s, %x and %y")
        self._base = (path / base.lstrip("/")) if base else path
        self._pannellum_levels = list(range(max_level, 0, -1))
        sizes, side = [], cube
        for _ in self._pannellum_levels:  # each coarser level halves the face (generate.py: int(size / 2))
            sizes.append(max(1, side))
            side //= 2
        self.levels = sizes
        self.dtype = self._decode_tile(len(sizes) - 1, "f", 0, 0).dtype

    def grid(self, level: int) -> int:
        """Tiles along a face's side at ``level``."""
        return -(-self.levels[level] // self.tile_size)

    def read_tile(self, level: int, face: str, tx: int, ty: int) -> NDArray:
        """Tile (``tx``, ``ty``) of ``face`` (one of f, b, u, d, l, r) at ``level``, through the cache."""
        if (
            face not in PANNELLUM_FACES
            or not 0 <= level < len(self.levels)
            or not (0 <= tx < self.grid(level) and 0 <= ty < self.grid(level))
        ):
            raise IndexError(f"no tile ({tx}, {ty}) of face {face!r} at level {level} in '{self.path}'")
        return self.cache.get((id(self), level, face, tx, ty), lambda: self._decode_tile(level, face, tx, ty))

    def read_face(self, level: int, face: str) -> NDArray:
        """The whole ``face`` at ``level`` (N, N, 3) codes."""
        side = self.levels[level]
        check_decoded_size(self.path, side, side * 6, 3, np.dtype(self.dtype).itemsize)
        out = np.empty((side, side, 3), dtype=self.dtype)
        for ty in range(self.grid(level)):
            for tx in range(self.grid(level)):
                tile = self._decode_tile(level, face, tx, ty)
                out[
                    ty * self.tile_size : ty * self.tile_size + tile.shape[0],
                    tx * self.tile_size : tx * self.tile_size + tile.shape[1],
                ] = tile
        return out

    def read_faces(self, level: int) -> list[NDArray]:
        """The six faces at ``level`` in terrell's cube-face order (posx, negx, posy, negy, posz, negz)."""
        return [self.read_face(level, face) for face in PANNELLUM_FACES]

    def close(self) -> None:
        """Nothing to release (tiles are files read whole)."""

    def __enter__(self) -> TiledCubeSource:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def _decode_tile(self, level: int, face: str, tx: int, ty: int) -> NDArray:
        name = (self._template.replace("%l", str(self._pannellum_levels[level])).replace("%s", face)
                .replace("%x", str(tx)).replace("%y", str(ty)))  # fmt: skip
        file = self._base / (name.lstrip("/") + "." + self._extension)
        side = self.levels[level]
        expected = (min(self.tile_size, side - ty * self.tile_size), min(self.tile_size, side - tx * self.tile_size))
        rgb = _read_tile_image(self.path, file, (expected[1], expected[0]))
        if rgb.shape[:2] != expected:
            raise InputError(
                f"cannot read '{file}': a tile of {rgb.shape[1]}x{rgb.shape[0]} "
                f"where {expected[1]}x{expected[0]} belongs"
            )
        return rgb


# --- opening -------------------------------------------------------------------------------------------


def is_tiled_source(path: str | os.PathLike[str]) -> bool:
    """Whether ``path`` names a tiled source (:func:`open_tiled`): a ``.dzi``, a folder holding a
    Pannellum ``config.json``, or a TIFF that is tiled, BigTIFF or has SubIFDs (from its header; a
    plain striped TIFF is an ordinary image file). Never raises."""
    file = Path(path)
    try:
        if file.suffix.lower() == ".dzi":
            return True
        if file.is_dir():
            return (file / "config.json").is_file() and b"multiRes" in (file / "config.json").read_bytes()[: 1 << 20]
        if file.suffix.lower() in (".tif", ".tiff"):
            layout = tiff_layout(file)
            return layout is not None and (layout.tiled or layout.bigtiff or layout.subifds)
    except (OSError, ValueError):
        return False
    return False


def open_tiled(path: str | os.PathLike[str], cache: TileCache | None = None) -> TiledSource | TiledCubeSource:
    """Open a tiled source (module docstring): a TIFF (tiled or striped), a ``.dzi`` or a Pannellum
    folder; InputError (one line) for anything else or anything unreadable. ``cache``: the tile cache
    (default: one shared by every source, :data:`TILE_CACHE_BYTES`)."""
    file = Path(path)
    suffix = file.suffix.lower()
    if _is_directory(file):
        if not (file / "config.json").is_file():
            raise InputError(f"cannot read '{file}': a folder of tiles needs a Pannellum config.json")
        return TiledCubeSource(file, cache)
    problem = file_problem(file)
    if problem is not None:
        raise InputError(f"cannot read '{file}': {problem}")
    if suffix == ".dzi":
        return _DeepZoomSource(file, cache)
    if suffix in (".tif", ".tiff"):
        return _TiffSource(file, cache)
    raise InputError(f"cannot read '{file}': not a tiled panorama (expected a .tif, a .dzi or a Pannellum folder)")


def level_sizes(width: int, height: int) -> list[tuple[int, int]]:
    """terrell's levels of a W × H equirect panorama (as its in-memory pyramid's: each halves the
    height, W = 2H, down to 2×1)."""
    sizes = [(int(width), int(height))]
    while height > 1:
        height //= 2
        sizes.append((2 * height, height))
    return sizes


# --- terrell's levels: the filter, the chain, the writer --------------------------------------------------


class LevelFilter(Protocol):
    """How a level is made from the one before: the caller's (the loader passes the in-memory
    pyramid's box filter, :mod:`terrell.sources`)."""

    def dtype(self, level: int) -> np.dtype:
        """What level ``level``'s samples are stored as."""

    def linear(self, level: int, stored: NDArray) -> NDArray[np.float32]:
        """Stored samples of ``level`` → linear float32."""

    def reduce(self, linear: NDArray[np.float32], width: int, height: int) -> NDArray[np.float32]:
        """Linear rows of a level → the next level's linear rows (``width`` × ``height``)."""

    def store(self, level: int, linear: NDArray[np.float32]) -> NDArray:
        """Linear values of ``level`` → its stored samples."""

    def unstored(self, level: int) -> bool:
        """Whether the next level is made from ``level``'s linear values rather than its stored
        samples (a level the in-memory pyramid does not store)."""


class _Chain:
    """The levels past 0, made band by band from level 0's bands and handed to ``sink(level, top,
    stored rows)`` in order. A level of even height halves band by band (2×2 boxes never straddle
    bands of even height); one of odd height is gathered whole first (its area weights straddle
    any band), which only ever happens near the top of a pyramid or for odd sources."""

    def __init__(
        self, sizes: list[tuple[int, int]], filter: LevelFilter, sink: Callable[[int, int, NDArray], None]
    ) -> None:
        self.sizes, self.filter, self.sink = sizes, filter, sink
        self.pending: list[list[NDArray]] = [[] for _ in sizes]
        self.rows = [0] * len(sizes)  # rows received per level
        self.made = [0] * len(sizes)  # rows made per level

    def push(self, level: int, stored: NDArray, linear: NDArray | None = None) -> None:
        """Rows of ``level`` in order: stored samples (and, past level 0, the linear values they were
        stored from)."""
        if level > 0:
            self.sink(level, self.made[level], stored)
            self.made[level] += stored.shape[0]
        if level + 1 >= len(self.sizes):
            return
        values = linear if (level > 0 and self.filter.unstored(level)) else self.filter.linear(level, stored)
        self.pending[level].append(np.ascontiguousarray(values, dtype=np.float32))
        self.rows[level] += stored.shape[0]
        width, height = self.sizes[level]
        if height % 2 == 1:
            if self.rows[level] < height:
                return
            check_decoded_size(Path("level"), width, height, 3, 4, hint="its odd height needs it whole")
            block = np.concatenate(self.pending[level])
            self.pending[level] = []
            self._emit(level, block)
            return
        held = sum(part.shape[0] for part in self.pending[level])
        usable = held - held % 2
        if usable == 0:
            return
        block = np.concatenate(self.pending[level]) if len(self.pending[level]) > 1 else self.pending[level][0]
        self.pending[level] = [block[usable:]] if usable < held else []
        self._emit(level, block[:usable])

    def _emit(self, level: int, block: NDArray[np.float32]) -> None:
        next_width, _ = self.sizes[level + 1]
        rows = block.shape[0] // 2 if self.sizes[level][1] % 2 == 0 else self.sizes[level + 1][1]
        linear = self.filter.reduce(block, next_width, rows)
        self.push(level + 1, self.filter.store(level + 1, linear), linear)


class _Spool:
    """Rows of the levels past 0 in raw files (one per level) in ``folder``, read back in bands."""

    def __init__(self, folder: Path, sizes, dtypes) -> None:
        self.sizes, self.dtypes = sizes, dtypes
        self.files = {}
        for level in range(1, len(sizes)):
            descriptor, name = tempfile.mkstemp(prefix=".terrell-level-", suffix=".raw", dir=folder)
            self.files[level] = (Path(name), os.fdopen(descriptor, "w+b"))

    def __call__(self, level: int, top: int, rows: NDArray) -> None:
        self.files[level][1].write(np.ascontiguousarray(rows, dtype=self.dtypes[level]).tobytes())

    def bands(self, level: int, rows: int) -> Iterator[tuple[int, NDArray]]:
        width, height = self.sizes[level]
        stream = self.files[level][1]
        stream.flush()
        stream.seek(0)
        dtype = np.dtype(self.dtypes[level])
        for top in range(0, height, rows):
            count = min(rows, height - top)
            data = stream.read(count * width * 3 * dtype.itemsize)
            yield top, np.frombuffer(data, dtype=dtype).reshape(count, width, 3)

    def close(self) -> None:
        for name, stream in self.files.values():
            with contextlib.suppress(OSError):
                stream.close()
            with contextlib.suppress(OSError):
                name.unlink()


def _tiles(bands: Iterator[tuple[int, NDArray]], width: int, tile: int, dtype) -> Iterator[NDArray]:
    """Bands of ``tile`` rows → tiles in row-major order, padded to full tiles (as tifffile takes them)."""
    for _, band in bands:
        padded = band
        if band.shape[0] < tile or width % tile:
            padded = np.zeros((tile, -(-width // tile) * tile, 3), dtype=dtype)
            padded[: band.shape[0], :width] = band
        for left in range(0, padded.shape[1], tile):
            yield padded[:, left : left + tile]


def write_pyramid_tiff(
    target: str | os.PathLike[str],
    source: TiledSource,
    filter: LevelFilter,
    *,
    tile: int = DEFAULT_TILE_SIZE,
    include_level0: bool = True,
    description: str | None = None,
    progress: Callable[[float, str], None] | None = None,
) -> None:
    """Write ``source``'s level 0 and terrell's levels past it (:func:`level_sizes`, made by
    ``filter``) as a pyramidal tiled BigTIFF, atomically: level 0 the first image, the others its
    SubIFDs, tiles of ``tile`` pixels, Deflate. ``include_level0=False`` writes levels 1… only (the
    levels cache). The source is read once, a row of tiles at a time; the levels past 0 are spooled
    to raw files beside the target (a third of level 0's samples) until their turn comes.
    ``progress(fraction, what)`` is called as the work goes on."""
    final = Path(target)
    # The description says the levels are terrell's (a levels cache's says more: what it was made from).
    description = json.dumps({_LEVELS_KEY: _CACHE_VERSION}) if description is None else description
    if tile not in TILE_SIZES:
        raise ValueError(f"tile must be one of {', '.join(map(str, TILE_SIZES))}, got {tile}")
    width, height = source.levels[0]
    if width != 2 * height:
        raise InputError(
            f"'{source.path}' is {width}x{height}: an equirectangular panorama must be 2:1 (width = 2 × height)"
        )
    sizes = level_sizes(width, height)
    dtypes = [np.dtype(filter.dtype(level)) for level in range(len(sizes))]
    if dtypes[0] != source.dtypes[0]:
        raise ValueError(f"the filter stores level 0 as {dtypes[0]}, the source holds {source.dtypes[0]}")
    total = sum(w * h for w, h in sizes)  # level 0 read once, each level past it written once
    done = [0]

    def tell(rows: int, level: int, what: str) -> None:
        done[0] += rows * sizes[level][0]
        if progress is not None:
            progress(min(1.0, done[0] / total), what)

    with atomic_path(final) as temporary:
        spool = _Spool(temporary.parent, sizes, dtypes)
        try:
            chain = _Chain(sizes, filter, spool)

            def level0_bands() -> Iterator[tuple[int, NDArray]]:
                for top, band in source.bands(0, tile):
                    # A row of tiles of a gigapixel panorama is tens of MiB of codes: the filter's
                    # float32 temporaries are bounded by handing it a few rows at a time.
                    for row in range(0, band.shape[0], _CHAIN_ROWS):
                        chain.push(0, band[row : row + _CHAIN_ROWS])
                    tell(band.shape[0], 0, "reading level 0")
                    yield top, band

            def spooled(level: int) -> Iterator[tuple[int, NDArray]]:
                for top, band in spool.bands(level, tile):
                    tell(band.shape[0], level, f"writing level {level}")
                    yield top, band

            first = 0 if include_level0 else 1
            # TiffWriter.write's keywords, of many types.
            options: dict[str, Any] = dict(
                photometric="rgb",
                compression="zlib",
                compressionargs={"level": _DEFLATE_LEVEL},
                tile=(tile, tile),
                metadata=None,
            )
            try:
                with tifffile.TiffWriter(temporary, bigtiff=True) as writer:
                    if not include_level0:
                        for _ in level0_bands():
                            pass  # the levels past 0 are made and spooled; level 0 is not written
                    for level in range(first, len(sizes)):
                        level_width, level_height = sizes[level]
                        bands = level0_bands() if level == 0 else spooled(level)
                        extra: dict[str, Any] = (
                            {"subifds": len(sizes) - 1 - first, "description": description}
                            if level == first
                            else {"subfiletype": 1}
                        )
                        writer.write(
                            _tiles(bands, level_width, tile, dtypes[level]), shape=(level_height, level_width, 3),
                            dtype=dtypes[level], **options, **extra,
                        )  # fmt: skip
            except OSError as error:
                raise OutputError(f"cannot write '{final}': {os_reason(error)}") from None
        finally:
            spool.close()


# --- the levels cache ------------------------------------------------------------------------------------


class _LeveledSource(TiledSource):
    """A source's level 0 and terrell's levels past it, read from the levels cache."""

    def __init__(self, base: TiledSource, levels: _TiffSource) -> None:
        super().__init__(base.cache)
        self.path, self.base, self._levels = base.path, base, levels
        self.levels = base.levels[:1] + levels.levels
        self.tile_sizes = base.tile_sizes[:1] + levels.tile_sizes
        self.dtypes = base.dtypes[:1] + levels.dtypes
        self.encoding = base.encoding
        self.own_pyramid = False
        self.terrell_levels = True

    def _decode_tile(self, level: int, tx: int, ty: int) -> NDArray:
        return self.base._decode_tile(0, tx, ty) if level == 0 else self._levels._decode_tile(level - 1, tx, ty)

    def close(self) -> None:
        self._levels.close()
        self.base.close()


def levels_cache_path(source: TiledSource | TiledCubeSource, kind: str = "levels") -> Path:
    """Where :func:`with_levels` keeps ``source``'s levels (``kind`` "levels"; :func:`equirect_cache`'s
    panorama: "equirect"): ``.NAME.terrell-KIND.tif`` beside it, or in the user's cache folder
    (``$XDG_CACHE_HOME/terrell/KIND``, ``~/.cache/…``) if its folder is not writable."""
    folder = source.path.parent
    if os.access(folder if str(folder) else ".", os.W_OK):
        return folder / f".{source.path.name}.terrell-{kind}.tif"
    key = hashlib.sha256(str(source.path.resolve()).encode("utf-8", "surrogateescape")).hexdigest()[:16]
    root = Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache") / "terrell" / kind
    return root / f"{key}-{source.path.name}.tif"


def with_levels(
    source: TiledSource,
    filter: LevelFilter,
    *,
    progress: Callable[[float, str], None] | None = None,
    tile: int = DEFAULT_TILE_SIZE,
) -> TiledSource:
    """``source`` if it has a pyramid of its own, else a source of its level 0 and terrell's levels
    past it (:func:`level_sizes`, made by ``filter``), built once into the levels cache
    (:func:`levels_cache_path`) and reused while the source's size and modification time are
    unchanged."""
    if source.own_pyramid or len(level_sizes(*source.levels[0])) == 1:
        return source
    cache = levels_cache_path(source)
    status = source.path.stat()
    stamp = json.dumps({_LEVELS_KEY: _CACHE_VERSION, "source": source.path.name, "bytes": status.st_size,
                        "mtime_ns": status.st_mtime_ns, "dtype": str(source.dtypes[0])}, sort_keys=True)  # fmt: skip

    def build() -> None:
        write_pyramid_tiff(cache, source, filter, tile=tile, include_level0=False, description=stamp, progress=progress)

    return _LeveledSource(source, _built_once(cache, stamp, source.cache, build, f"the levels of '{source.path}'"))


def equirect_cache(
    cube: TiledCubeSource,
    bands: TiledSource,
    filter: LevelFilter,
    *,
    progress: Callable[[float, str], None] | None = None,
) -> TiledSource:
    """The equirect panorama of a cube map too large to hold, as a pyramidal tiled TIFF built once (from
    ``bands``, a source of its rows made from the faces, and terrell's levels by ``filter``) into the
    cache (:func:`levels_cache_path`, kind "equirect") and reused while the cube map's
    ``config.json`` is unchanged."""
    cache = levels_cache_path(cube, "equirect")
    status = (cube.path / "config.json").stat()
    stamp = json.dumps({_LEVELS_KEY: _CACHE_VERSION, "equirect-of": cube.path.name, "bytes": status.st_size,
                        "mtime_ns": status.st_mtime_ns, "dtype": str(bands.dtypes[0])}, sort_keys=True)  # fmt: skip
    build = lambda: write_pyramid_tiff(cache, bands, filter, description=stamp, progress=progress)  # noqa: E731
    return _built_once(cache, stamp, cube.cache, build, f"the equirect panorama of '{cube.path}'")


def _built_once(cache: Path, stamp: str, tiles: TileCache, build: Callable[[], None], what: str) -> _TiffSource:
    """The pyramid cached at ``cache`` if it was made from this very source (its description is
    ``stamp``), else made now by ``build`` and opened (errors name ``what``)."""
    opened = _open_cache(cache, stamp, tiles)
    if opened is None:
        try:
            cache.parent.mkdir(parents=True, exist_ok=True)
            build()
        except OSError as error:
            raise OutputError(f"cannot write {what} to '{cache}': {os_reason(error)}") from None
        opened = _open_cache(cache, stamp, tiles)
        if opened is None:
            raise OutputError(f"cannot read back {what} from '{cache}'")
    return opened


def _open_cache(cache: Path, stamp: str, tiles: TileCache) -> _TiffSource | None:
    """The levels cache if it exists and was made from this very source, else None."""
    if file_problem(cache) is not None:
        return None
    try:
        levels = _TiffSource(cache, tiles)
    except InputError:
        return None
    if levels.description != stamp:
        levels.close()
        return None
    return levels


# --- private helpers -----------------------------------------------------------------------------------


def _made_by_terrell(description: str) -> bool:
    """Whether a TIFF's first description is one :func:`write_pyramid_tiff` writes."""
    try:
        stamp = json.loads(description)
    except (ValueError, TypeError):
        return False
    return isinstance(stamp, dict) and stamp.get(_LEVELS_KEY) == _CACHE_VERSION


def _reason(error: BaseException) -> str:
    """An exception's message in one short line."""
    text = " ".join(str(error).split()) or type(error).__name__
    text = text.strip("\"'")
    return text if len(text) <= 160 else text[:159] + "…"


def _is_directory(path: Path) -> bool | None:
    try:
        return path.is_dir()
    except (OSError, ValueError):
        return None


def _read_tile_image(source: Path, file: Path, size: tuple[int, int]) -> NDArray:
    """One tile of a tile set (Deep Zoom, Pannellum) decoded from its image file, whose declared size
    the decoder checks against ``size`` (width, height) before it allocates; one-line errors naming
    the set and the tile."""
    problem = file_problem(file)
    if problem is not None:
        raise InputError(f"cannot read '{source}': tile '{file}': {problem}")
    try:
        data = file.read_bytes()
    except OSError as error:
        raise InputError(f"cannot read '{file}': {os_reason(error)}") from None
    return decode_image_bytes(file, data, file.suffix, size)
