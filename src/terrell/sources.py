"""The loader: the one place that turns what a user names into a panorama.

A source is a :class:`~terrell.sampling.Panorama` or :class:`~terrell.sampling.SpectralPanorama` (used
as it is), an array (``Panorama(array)``), a ``(bands, wavelengths_nm)`` pair, a
:class:`~terrell.stitch.Rig`, or a path: an equirect image file (JPEG/PNG/TIFF are sRGB-encoded, EXR
and .hdr linear), a spectral EXR (:mod:`terrell.io.spectral_exr`), a directory of six cube faces, or a rig
file (``.toml``), or a tiled source (:mod:`terrell.io.tiled`: a tiled or pyramidal TIFF, a Deep Zoom
``.dzi``, a Pannellum multires folder). Rendering, the CLI, the viewer and films all load through
:func:`load_panorama`; the datatypes (:mod:`terrell.sampling`) know nothing of files.

A tiled equirect source whose texture (level 0 and its mips) fits the texture budget
(:func:`terrell.io.budget.texture_budget`, 1 GiB unless ``TERRELL_TEXTURE_BUDGET`` says otherwise) is
held whole; a larger one is paged (:mod:`terrell.sampling.paged`): its tiles are decoded as views read
them, within the page budget (``TERRELL_PAGE_BUDGET``, 384 MiB). A source without a pyramid of its own
gets terrell's, built once with the in-memory pyramid's box filter (:class:`BoxFilter`) into a cache
beside it, so that its levels are the in-memory mips bit for bit and a paged render is the in-memory
one's. A Pannellum cube map is held whole at its finest level that fits (a coarser one is said in one
line, :class:`CoarserLevelWarning`).

Files keep their precision (docs/design.md §2, texels): 8- and 16-bit sRGB codes are decoded straight
into level 0 of the mip pyramid, HDR files are held as half floats.
"""

from __future__ import annotations

import os
import warnings
from collections.abc import Callable, Sequence
from importlib.resources import files
from pathlib import Path
from typing import cast

import cv2
import numpy as np
from numpy.typing import DTypeLike, NDArray

from terrell.colour.transfer import srgb_decode_lut, srgb_encode
from terrell.errors import InputError
from terrell.io.budget import (
    TEXTURE_BUDGET_VARIABLE,
    check_decoded_size,
    format_bytes,
    page_budget,
    texture_budget,
    whole_decode_hint,
)
from terrell.io.images import declared_size, read_image, read_image_codes
from terrell.io.spectral_exr import is_spectral_exr, read_spectral_exr
from terrell.io.tiled import (
    DEFAULT_TILE_SIZE,
    PANNELLUM_FACES,
    TiledCubeSource,
    TiledSource,
    array_source,
    equirect_cache,
    is_tiled_source,
    level_sizes,
    open_tiled,
    with_levels,
    write_pyramid_tiff,
)
from terrell.projections.cubemap import CUBE_FACE_ORDER, CubeFaceOrder, reorder_cube_faces
from terrell.sampling.mipmap import VIRTUAL_LEVEL_BYTES, MipPyramid
from terrell.sampling.paged import PagedPyramid
from terrell.sampling.panorama import Panorama
from terrell.sampling.spectral import SpectralPanorama, TemperaturePanorama
from terrell.stitch.blend import read_rig_images, stitch_equirect
from terrell.stitch.cube import cube_band_to_equirect, cube_faces_to_equirect
from terrell.stitch.rig import Rig, load_rig

__all__ = [
    "BoxFilter",
    "CoarserLevelWarning",
    "load_panorama",
    "panorama_from_file",
    "panorama_from_tiled",
    "tile_panorama",
    "panorama_from_rig",
    "panorama_from_cube_faces",
    "spectral_panorama_from_file",
    "bundled_panorama_path",
]

#: File stems of cube faces in a directory, for each supported order.
_CUBE_FACE_STEMS: dict[str, tuple[str, ...]] = {
    "pannellum": tuple(f"face{k}" for k in range(6)),
    "gl": CUBE_FACE_ORDER,
}


def load_panorama(
    source, *, progress: Callable[[float, str], None] | None = None
) -> Panorama | SpectralPanorama | TemperaturePanorama:
    """The panorama a source names (module docstring). ``progress(fraction, what)`` hears how the
    building of a tiled source's levels goes, where they are built.

    Raises
    ------
    InputError
        For a file or folder that cannot be read as a panorama (one line, naming it).
    TypeError
        For a source of none of the kinds above.
    """
    if isinstance(source, (Panorama, SpectralPanorama, TemperaturePanorama)):
        return source
    if isinstance(source, Rig):
        return panorama_from_rig(source)
    if isinstance(source, np.ndarray):
        return Panorama(source)
    if isinstance(source, tuple) and len(source) == 2 and isinstance(source[0], np.ndarray):
        return SpectralPanorama(*source)  # (bands (H, 2H, N), wavelengths_nm (N,))
    if isinstance(source, (str, os.PathLike)):
        if is_tiled_source(source):
            return panorama_from_tiled(source, progress=progress)
        if is_spectral_exr(source):
            return spectral_panorama_from_file(source)
        return panorama_from_file(source)
    raise TypeError(
        "panorama must be a Panorama, a SpectralPanorama, a TemperaturePanorama, a Rig, an array, "
        "a (bands, wavelengths_nm) pair or a path, "
        f"got {type(source).__name__}"
    )


def panorama_from_file(path: str | os.PathLike[str]) -> Panorama:
    """Read an equirect panorama file, a directory of six cube faces, a camera rig file or a tiled
    source (:func:`panorama_from_tiled`: held whole if it fits the texture budget, else paged).

    A directory must hold ``face0…face5`` (front, right, back, left, up, down: the Pannellum order of
    the faces in ``tests/data/cube-summit``) or ``posx, negx, posy, negy, posz, negz`` images. A
    ``.toml`` file is a rig (:mod:`terrell.stitch.rig`), stitched with its ``[stitch]`` settings
    (:func:`terrell.stitch.stitch_equirect`; a video rig gives its frame 0).
    """
    p = Path(path)
    if is_tiled_source(p):
        return panorama_from_tiled(p)
    folder = _is_directory(p)
    if p.suffix.lower() == ".toml" and not folder:
        return panorama_from_rig(p)
    if folder:
        order, faces = _find_cube_faces(p)
        return panorama_from_cube_faces([read_image(f) for f in faces], order=order)
    image, encoding = read_image_codes(p)
    return _panorama_of(p, image, encoding)


def _panorama_of(p: Path, image: NDArray, encoding: str) -> Panorama:
    """The panorama of an equirect image as a file holds it (codes, or linear floats)."""
    if image.shape[1] != 2 * image.shape[0]:
        raise InputError(
            f"'{p}' is {image.shape[1]}x{image.shape[0]}: an equirectangular panorama must be 2:1 (width = 2 × height)"
        )
    if encoding == "srgb":
        # 8- and 16-bit sRGB codes stay codes: the decoder's own buffer becomes level 0.
        return Panorama.from_pyramid(MipPyramid.adopt(image, "srgb8" if image.dtype == np.uint8 else "srgb16"))
    # HDR sources (EXR, Radiance, float TIFF) are held as half floats, times a power-of-two scale. The
    # scaled half range overflows float32 for values from 2¹²⁶ (8.5e37) on, finite as they are in the
    # file: numpy's overflow is made an error here and reported as the file's (no warning printed).
    try:
        with np.errstate(over="raise"):
            return Panorama(image, encoding="linear", storage="half")
    except FloatingPointError:
        raise InputError(
            f"'{p}': sample values up to {float(np.max(image)):.3g} are too bright to hold as a panorama "
            "(half floats with a power-of-two scale reach 8.5e37)"
        ) from None


class CoarserLevelWarning(UserWarning):
    """A tiled source is rendered from a coarser level than its finest (one line: which, and why)."""


class BoxFilter:
    """The in-memory mip pyramid's filter (:mod:`terrell.sampling.mipmap`) as the tiled writer's
    :class:`terrell.io.tiled.LevelFilter`: area averages (OpenCV's ``INTER_AREA``) in linear light of
    level 0 decoded by table, the mips stored as the pyramid stores them (16-bit sRGB codes for 8- and
    16-bit sources, linear float32 for float ones, as ``Panorama(image, storage="float32")`` holds
    them; negatives clipped), and an 8-bit panorama's level 2 made from level 1's unrounded means
    where the in-memory pyramid leaves level 1 unstored. So every level is bit for bit the
    in-memory pyramid's."""

    def __init__(self, dtype: DTypeLike, height: int) -> None:
        self._dtype = np.dtype(dtype)
        self._unstored = (
            self._dtype == np.uint8
            and height >= 4
            and height % 2 == 0
            and (height // 2) * height * 3 * 2 > VIRTUAL_LEVEL_BYTES
        )
        self._decode8, self._decode16 = srgb_decode_lut(8), srgb_decode_lut(16)

    def dtype(self, level: int) -> np.dtype:
        if self._dtype.kind == "f":
            return np.dtype(np.float32)
        return self._dtype if level == 0 else np.dtype(np.uint16)

    def linear(self, level: int, stored: NDArray) -> NDArray[np.float32]:
        if stored.dtype == np.uint8:
            # (OpenCV's stubs type every result as a matrix of any number type: this one is float32.)
            return cast(NDArray[np.float32], cv2.LUT(np.ascontiguousarray(stored), self._decode8).reshape(stored.shape))
        if stored.dtype == np.uint16:
            return self._decode16[stored]
        return np.maximum(stored, np.float32(0.0)) if level == 0 else stored

    def reduce(self, linear: NDArray[np.float32], width: int, height: int) -> NDArray[np.float32]:
        reduced = cv2.resize(linear, (width, height), interpolation=cv2.INTER_AREA)
        return cast(NDArray[np.float32], reduced).reshape(height, width, linear.shape[2])  # float32, as linear

    def store(self, level: int, linear: NDArray[np.float32]) -> NDArray:
        if self._dtype.kind == "f":
            return linear
        return np.rint(srgb_encode(np.clip(linear, 0.0, 1.0)) * 65535.0).astype(np.uint16)

    def unstored(self, level: int) -> bool:
        return self._unstored and level == 1


def panorama_from_tiled(
    path: str | os.PathLike[str], *, budget: int | None = None, paged: bool | None = None,
    progress: Callable[[float, str], None] | None = None,
) -> Panorama:  # fmt: skip
    """The panorama of a tiled source (:func:`terrell.io.tiled.open_tiled`): held whole if its
    texture fits ``budget`` bytes (default :func:`terrell.io.budget.texture_budget`), else paged
    (:mod:`terrell.sampling.paged`; ``paged=True`` pages it whatever its size, ``False`` never: it is
    then held at its finest level that fits, said in one line, :class:`CoarserLevelWarning`). A source
    without a pyramid of its own gets terrell's levels (built once, ``progress`` told how it goes)
    where it is paged or a coarser level is needed. Level 0 of an 8- or 16-bit source held whole
    becomes the very pyramid the file's codes would (:func:`panorama_from_file`), so a render from it
    is the in-memory panorama's bit for bit; so is a paged one's, through terrell's levels."""
    p = Path(path)
    limit = texture_budget() if budget is None else budget
    source = open_tiled(p)
    keep_open = False
    try:
        if isinstance(source, TiledCubeSource):
            panorama = _panorama_of_cube(p, source, limit, paged, progress)
            keep_open = panorama.paged
            return panorama
        width, height = source.levels[0]
        if width != 2 * height:
            raise InputError(f"'{p}' is {width}x{height}: an equirectangular panorama must be 2:1 (width = 2 × height)")
        own = source.own_pyramid
        sizes = source.levels if own else level_sizes(width, height)
        dtypes = source.dtypes if own else [BoxFilter(source.dtypes[0], height).dtype(k) for k in range(len(sizes))]
        usable = [k for k, (w, h) in enumerate(sizes) if w == 2 * h]
        fits = [k for k in usable if _texture_bytes(*sizes[k], dtypes[k]) <= limit]
        if paged or (paged is None and (not fits or fits[0] > 0)):
            if not own:
                source = with_levels(source, BoxFilter(source.dtypes[0], height), progress=progress)
            panorama = _paged_panorama(p, source)
            keep_open = True
            return panorama
        if not fits:
            w, h = sizes[usable[-1]]
            raise InputError(
                f"'{p}': not even its level {usable[-1]} ({w}x{h}) fits the {format_bytes(limit)} texture budget "
                f"({TEXTURE_BUDGET_VARIABLE})"
            )
        level = fits[0]
        if level > 0 and not own:
            source = with_levels(source, BoxFilter(source.dtypes[0], height), progress=progress)
        image = source.read_level(level)
    finally:
        if not keep_open:
            source.close()
    if level > 0:
        w, h = sizes[level]
        warnings.warn(
            f"'{p}' ({width}x{height}) is rendered from its level {level}, {w}x{h}: the finest whose texture "
            f"({format_bytes(_texture_bytes(w, h, dtypes[level]))}) fits the {format_bytes(limit)} budget "
            f"({TEXTURE_BUDGET_VARIABLE})",
            CoarserLevelWarning,
            stacklevel=2,
        )
    return _panorama_of(p, image, "linear" if image.dtype.kind == "f" else "srgb")


class _TiledPages:
    """A tiled source as a paged pyramid's :class:`~terrell.sampling.paged.PageSource`: its levels while
    they halve as a panorama's do (2:1), pages of its tile side where every level has the same square
    tiles of a power-of-two side (a page is a tile, decoded past the tile cache), else of
    :data:`~terrell.io.tiled.DEFAULT_TILE_SIZE` read through the cache (strips, Deep Zoom tiles)."""

    def __init__(self, source: TiledSource) -> None:
        levels: list[tuple[int, int]] = []
        for width, height in source.levels:
            if width != 2 * height or (levels and height != max(1, levels[-1][1] // 2)):
                break
            levels.append((width, height))
        self.source = source
        self.levels = levels
        self.dtypes = [np.dtype(d) for d in source.dtypes[: len(levels)]]
        self.encoding = source.encoding
        self.terrell_levels = source.terrell_levels or not source.own_pyramid
        sides = {source.tile_sizes[k] for k in range(len(levels))}
        side = next(iter(sides))[0] if len(sides) == 1 else 0
        self.aligned = len(sides) == 1 and next(iter(sides)) == (side, side) and side >= 2 and not side & (side - 1)
        self.page_side = side if self.aligned else DEFAULT_TILE_SIZE

    def read_page(self, level: int, column: int, row: int) -> NDArray:
        side = self.page_side
        width, height = self.levels[level]
        x0, y0 = column * side, row * side
        return self.source.read_region(
            level, x0, y0, min(width, x0 + side), min(height, y0 + side), cached=not self.aligned
        )


def _paged_panorama(p: Path, source: TiledSource) -> Panorama:
    """The paged panorama of an equirect tiled source (with its levels)."""
    try:
        pyramid = PagedPyramid(_TiledPages(source), budget_bytes=page_budget())
    except ValueError as error:
        raise InputError(f"'{p}': {error}") from None
    return Panorama.from_pyramid(pyramid, tiled=source)


def _panorama_of_cube(
    p: Path, source: TiledCubeSource, limit: int, paged: bool | None, progress: Callable[[float, str], None] | None
) -> Panorama:
    """The equirect panorama (2N × 4N) of a Pannellum cube map: held whole if its finest level's fits
    ``limit``, else paged from its equirect panorama built once (:class:`_CubeBands`), unless
    ``paged`` is False (then the finest level that fits, said in one line)."""
    # The six faces as linear float32, and the float32 panorama made of them with its mips.
    need = lambda side: 6 * side * side * 3 * 4 + (8 * side * side * 3 * 4 * 4) // 3  # noqa: E731
    fits = [k for k, side in enumerate(source.levels) if need(side) <= limit]
    if paged or (paged is None and (not fits or fits[0] > 0)):
        bands = _CubeBands(source)
        equirect = equirect_cache(source, bands, BoxFilter(bands.dtypes[0], bands.levels[0][1]), progress=progress)
        return _paged_panorama(p, equirect)
    if not fits:
        raise InputError(
            f"'{p}': not even its coarsest faces fit the {format_bytes(limit)} texture budget "
            f"({TEXTURE_BUDGET_VARIABLE})"
        )
    level = fits[0]
    table = srgb_decode_lut(8 if np.dtype(source.dtype) == np.uint8 else 16)
    faces = [table[face] for face in source.read_faces(level)]
    if level > 0:
        side = source.levels[level]
        warnings.warn(
            f"'{p}' (faces of {source.levels[0]} px) is rendered from its level {level}, faces of {side} px: "
            f"the finest whose panorama fits the {format_bytes(limit)} budget ({TEXTURE_BUDGET_VARIABLE})",
            CoarserLevelWarning,
            stacklevel=3,
        )
    return panorama_from_cube_faces(faces, order="gl")


class _CubeBands(TiledSource):
    """The equirect panorama (2N × 4N, as :func:`panorama_from_cube_faces` makes it) of a Pannellum cube
    map's finest faces, a band of rows at a time (:func:`terrell.stitch.cube.cube_band_to_equirect`:
    each face read over the tiles the band looks up, through the tile cache), as 16-bit sRGB codes:
    what :func:`terrell.io.tiled.equirect_cache` writes, once, for a cube map too large to hold."""

    def __init__(self, cube: TiledCubeSource) -> None:
        super().__init__(cube.cache)
        self.path, self._cube = cube.path, cube
        self._size = cube.levels[0]
        height = 2 * self._size
        self.levels, self.tile_sizes = [(2 * height, height)], [(2 * height, min(height, DEFAULT_TILE_SIZE))]
        self.dtypes, self.encoding, self.own_pyramid = [np.dtype(np.uint16)], "srgb", False
        self._decode = srgb_decode_lut(8 if np.dtype(cube.dtype) == np.uint8 else 16)

    def _decode_tile(self, level: int, tx: int, ty: int) -> NDArray:
        (_, height), rows = self.levels[0], self.tile_sizes[0][1]
        top = ty * rows
        band = cube_band_to_equirect(self._face_region, self._size, top, min(rows, height - top), height)
        return np.rint(srgb_encode(np.clip(band, 0.0, 1.0)) * 65535.0).astype(np.uint16)

    def _face_region(self, face: int, x0: int, y0: int, x1: int, y1: int) -> NDArray[np.float32]:
        """Pixels [y0, y1) × [x0, x1) of face ``face`` (terrell's order) at the finest level, linear."""
        letter, side = PANNELLUM_FACES[face], self._cube.tile_size
        out = np.empty((y1 - y0, x1 - x0, 3), dtype=np.float32)
        for ty in range(y0 // side, (y1 - 1) // side + 1):
            for tx in range(x0 // side, (x1 - 1) // side + 1):
                tile = self._cube.read_tile(0, letter, tx, ty)
                left, top = tx * side, ty * side
                a, b = max(x0, left), min(x1, left + tile.shape[1])
                c, d = max(y0, top), min(y1, top + tile.shape[0])
                out[c - y0 : d - y0, a - x0 : b - x0] = self._decode[tile[c - top : d - top, a - left : b - left]]
        return out


def _texture_bytes(width: int, height: int, dtype: np.dtype) -> int:
    """Bytes of a panorama of a W × H level held as the loader holds it (:func:`_panorama_of`) with its
    mips: 8-bit codes and 16-bit mips (level 1 left out where the pyramid leaves it unstored), 16-bit
    codes throughout, or half floats throughout."""
    sizes = level_sizes(width, height)
    samples = [w * h * 3 for w, h in sizes]
    if np.dtype(dtype) == np.uint8:
        unstored = BoxFilter(np.uint8, height).unstored(1)
        return samples[0] + 2 * sum(count for k, count in enumerate(samples) if k > 0 and not (k == 1 and unstored))
    return 2 * sum(samples)


def tile_panorama(
    path: str | os.PathLike[str],
    target: str | os.PathLike[str],
    *,
    tile: int = DEFAULT_TILE_SIZE,
    progress: Callable[[float, str], None] | None = None,
) -> tuple[int, int]:
    """Convert any panorama terrell reads into a pyramidal tiled BigTIFF (``terrell tile``): its
    level 0 as stored (8- or 16-bit codes, or float32 linear) and terrell's levels past it, made with
    the in-memory pyramid's box filter (:class:`BoxFilter`). TIFFs and tiled sources stream, a row of
    tiles at a time; JPEG, PNG, OpenEXR and Radiance files are decoded whole first (OpenCV and OpenEXR
    decode no band of rows alone), within the decode budget; cube faces, Pannellum folders and rigs
    become their equirect panorama (float32) first. Returns level 0's (width, height)."""
    p = Path(path)
    folder = _is_directory(p)
    source: TiledSource
    if not folder and p.suffix.lower() in (".tif", ".tiff", ".dzi"):
        source = open_tiled(p)  # type: ignore[assignment] # any TIFF streams: a strip is a tile
    elif folder or p.suffix.lower() == ".toml":
        panorama = load_panorama(p)
        if not isinstance(panorama, Panorama):
            raise InputError(f"'{p}': a spectral panorama cannot be tiled")
        source = array_source(p, np.ascontiguousarray(panorama.image), "linear")
    else:
        if is_spectral_exr(p):
            raise InputError(f"'{p}': a spectral panorama cannot be tiled")
        declared = declared_size(p)
        if declared is not None:
            check_decoded_size(p, *declared, hint=whole_decode_hint(p))
        image, encoding = read_image_codes(p)
        source = array_source(p, image, encoding)
    try:
        write_pyramid_tiff(
            target, source, BoxFilter(source.dtypes[0], source.levels[0][1]), tile=tile, progress=progress
        )
        return source.levels[0]
    finally:
        source.close()


def panorama_from_rig(rig: Rig | str | os.PathLike[str], *, frame: int = 0) -> Panorama:
    """Stitch a rotation-only camera rig (a :class:`terrell.stitch.Rig` or its TOML file) with its
    ``[stitch]`` settings; ``frame`` picks the instant of a video rig. Uncovered directions hold the
    rig's background colour, and the panorama knows them (:meth:`Panorama.with_coverage`): automatic
    exposure leaves them out."""
    loaded = rig if isinstance(rig, Rig) else load_rig(rig)
    panorama, coverage = stitch_equirect(loaded, images=read_rig_images(loaded, frame))
    return Panorama(panorama, encoding="linear").with_coverage(coverage)


def panorama_from_cube_faces(
    faces: Sequence[NDArray], *, order: CubeFaceOrder = "gl", height: int | None = None
) -> Panorama:
    """A panorama of six linear cube faces given in ``order`` (:mod:`terrell.projections.cubemap`),
    resampled as a rig of six 90° cameras (:func:`terrell.stitch.cube_faces_to_equirect`); ``height``
    defaults to twice the faces' side."""
    faces_gl = reorder_cube_faces(faces, order)
    try:
        equirect = cube_faces_to_equirect(faces_gl, height=height)
    except ValueError as exc:
        raise InputError(str(exc)) from exc
    return Panorama(equirect, encoding="linear")


def spectral_panorama_from_file(path: str | os.PathLike[str]) -> SpectralPanorama:
    """Read a spectral OpenEXR (:func:`terrell.io.spectral_exr.read_spectral_exr`)."""
    bands, wavelengths = read_spectral_exr(path)
    return SpectralPanorama(bands, wavelengths)


def bundled_panorama_path() -> Path:
    """Path of the bundled summit panorama (4096×2048 JPEG, CC BY-SA 3.0; see ``data/NOTICE.md``)."""
    return Path(str(files("terrell") / "data" / "summit-4096x2048.jpg"))


def _is_directory(path: Path) -> bool:
    """Whether ``path`` is a directory; False (the readers then say what is wrong) where the OS
    cannot tell — pathlib's is_dir raises for a name too long or one holding a NUL character."""
    try:
        return path.is_dir()
    except (OSError, ValueError):
        return False


def _find_cube_faces(directory: Path) -> tuple[CubeFaceOrder, list[Path]]:
    entries = {f.stem.lower(): f for f in sorted(directory.iterdir()) if f.is_file()}
    for order, stems in _CUBE_FACE_STEMS.items():
        if all(stem in entries for stem in stems):
            return order, [entries[stem] for stem in stems]  # type: ignore[return-value]
    names = ", ".join(_CUBE_FACE_STEMS["pannellum"]) + " or " + ", ".join(_CUBE_FACE_STEMS["gl"])
    raise InputError(f"'{directory}' is a directory but does not hold six cube faces named {names}")
