"""The panorama: the plenoptic function at one event, as a filtered equirectangular texture.

A :class:`Panorama` holds linear Rec.709 radiance in an equirectangular mip pyramid
(:mod:`terrell.sampling.mipmap`), made once and sampled by every render, at the precision of its
source: 8- and 16-bit sRGB codes stay codes (decoded by table in the samplers), HDR files are held as
half floats, float arrays as float32. It is made from an array or from a built pyramid; files, cube
faces and rigs become panoramas through the loader (:mod:`terrell.sources`), as a datatype knows
nothing of files. A panorama too large to hold is paged (:mod:`terrell.sampling.paged`): its
:attr:`Panorama.pyramid` a :class:`~terrell.sampling.paged.PagedPyramid`, read a page at a time.
"""

from __future__ import annotations

from typing import Literal, get_args

import numpy as np
from numpy.typing import NDArray

from terrell.colour.transfer import srgb_decode_lut
from terrell.errors import InputError
from terrell.sampling.mipmap import MipPyramid, half_scale
from terrell.sampling.paged import PagedPyramid

__all__ = ["Panorama", "ArrayEncoding", "Storage", "STORAGES"]

ArrayEncoding = Literal["auto", "linear", "srgb"]
Storage = Literal["auto", "half", "float32"]
STORAGES: tuple[str, ...] = get_args(Storage)


#: Most rows of a panorama's coverage (:meth:`Panorama.with_coverage`): the exposure preview is 256
#: pixels across, so a 512-row map resolves its coverage finer than it looks.
COVERAGE_HEIGHT = 512


class Panorama:
    """An equirectangular panorama in linear light, ready to be sampled.

    Parameters
    ----------
    image : ndarray, shape (H, 2H, 3)
        The panorama. Float arrays are linear radiance (any non-negative scale, HDR allowed);
        uint8/uint16 arrays are sRGB-encoded and are decoded (unless ``encoding="linear"``).
    encoding : {"auto", "linear", "srgb"}
        How to read the values: ``"auto"`` = float → linear, integer → sRGB.
    storage : {"auto", "half", "float32"}
        How the texels are held (:mod:`terrell.sampling.mipmap`): ``"auto"`` keeps the source's
        precision (sRGB uint8 → 8-bit codes, sRGB uint16 → 16-bit codes, float16 → half floats, other
        floats and linear integers → float32); ``"half"`` holds floats as half floats (HDR files are
        loaded so); ``"float32"`` decodes everything to linear float32 (4 bytes a channel: exact, and
        the most memory).

    Attributes
    ----------
    pyramid : MipPyramid or PagedPyramid
        The texture the samplers read: whole, or paged (:attr:`paged`; the loader pages a tiled
        source too large for the texture budget, :mod:`terrell.sources`).
    tiled : TiledSource or None
        The tiled source a paged panorama's pages come from (:mod:`terrell.io.tiled`), which the viewer
        streams; None for a panorama held whole.
    coverage : Panorama or None
        Which directions a stitched rig's cameras saw (:meth:`with_coverage`).
    """

    def __init__(self, image: NDArray, *, encoding: ArrayEncoding = "auto", storage: Storage = "auto") -> None:
        arr = np.asarray(image)
        if arr.ndim != 3 or arr.shape[2] != 3:
            raise ValueError(f"a panorama must be an (H, W, 3) RGB array, got shape {arr.shape}")
        if arr.shape[1] != 2 * arr.shape[0]:
            raise InputError(
                f"an equirectangular panorama must be 2:1 (width = 2 × height), got {arr.shape[1]}x{arr.shape[0]}"
            )
        if encoding not in get_args(ArrayEncoding):
            raise ValueError(f"encoding must be 'auto', 'linear' or 'srgb', got {encoding!r}")
        if storage not in STORAGES:
            raise ValueError(f"storage must be one of {', '.join(STORAGES)}, got {storage!r}")
        is_integer = np.issubdtype(arr.dtype, np.integer)
        srgb_decoded = encoding == "srgb" or (encoding == "auto" and is_integer)
        if srgb_decoded and arr.dtype not in (np.uint8, np.uint16):
            raise TypeError(f"sRGB-encoded panoramas must be uint8 or uint16, got {arr.dtype}")
        if not (np.issubdtype(arr.dtype, np.floating) or is_integer):
            raise TypeError(f"a panorama must be a numeric array, got dtype {arr.dtype}")
        texel_format = _texel_format(arr.dtype, srgb_decoded, storage)
        if texel_format == "float32":
            pyramid = MipPyramid.allocate(arr.shape[0], arr.shape[1], 3)
            level0 = pyramid.level(0)
            if srgb_decoded:
                _decode_rows(srgb_decode_lut(8 if arr.dtype == np.uint8 else 16), arr, level0)
            else:
                level0[...] = arr
                _check_radiance(level0)
        elif texel_format == "half":
            scale = half_scale(_brightest(arr))
            pyramid = MipPyramid.allocate(arr.shape[0], arr.shape[1], 3, "half", half_scale=scale)
            _store_half(arr, pyramid.level(0), scale)
        else:
            # Integer codes are held as they are: level 0 is a copy of the array's codes.
            pyramid = MipPyramid.allocate(arr.shape[0], arr.shape[1], 3, texel_format)
            pyramid.level(0)[...] = arr
        pyramid.build()
        self.pyramid: MipPyramid | PagedPyramid = pyramid
        self.coverage: Panorama | None = None
        self.tiled: object = None

    @classmethod
    def from_pyramid(cls, pyramid: MipPyramid | PagedPyramid, tiled: object = None) -> Panorama:
        """A panorama of a built RGB pyramid (as the loader makes, decoding straight into level 0), or
        of a paged one (:mod:`terrell.sampling.paged`) with ``tiled``, the tiled source its pages come
        from (kept as :attr:`tiled`, for the viewer's tile streaming)."""
        if pyramid.channels != 3:
            raise ValueError(f"a panorama's pyramid must have 3 channels, got {pyramid.channels}")
        panorama = cls.__new__(cls)
        panorama.pyramid = pyramid
        panorama.coverage = None
        panorama.tiled = tiled
        return panorama

    @property
    def paged(self) -> bool:
        """Whether the panorama is held in pages (:mod:`terrell.sampling.paged`), not whole."""
        return isinstance(self.pyramid, PagedPyramid)

    def with_coverage(self, coverage: NDArray) -> Panorama:
        """This panorama, told which directions its cameras saw: ``coverage`` (H', 2H') in [0, 1]
        (1: seen, 0: no camera, as :func:`terrell.stitch.stitch_equirect` makes it; any 2:1 size).

        Automatic exposure then leaves out what no camera saw (a stitched rig's uncovered background
        is black, not dark). Held as :attr:`coverage`, a grey :class:`Panorama` of at most
        :data:`COVERAGE_HEIGHT` rows: exposure measures a small preview, so coarse is enough.
        """
        mask = np.asarray(coverage, dtype=np.float32)
        if mask.ndim != 2 or mask.shape[1] != 2 * mask.shape[0]:
            raise ValueError(f"coverage must be a 2:1 (H, 2H) array, got shape {mask.shape}")
        if not np.all(np.isfinite(mask)) or mask.min() < 0.0 or mask.max() > 1.0:
            raise ValueError("coverage must be finite values in [0, 1]")
        # Area-average whole blocks down to at most the stored height, keeping 2:1 whatever the height
        # (a stitch of 1181 rows: blocks of 3, 393 rows and 786 columns; the last rows are dropped).
        factor = -(-mask.shape[0] // COVERAGE_HEIGHT)
        rows = mask.shape[0] // factor
        cols = 2 * rows
        small = mask[: rows * factor, : cols * factor].reshape(rows, factor, cols, factor).mean(axis=(1, 3))
        self.coverage = Panorama(np.repeat(small[:, :, np.newaxis], 3, axis=2), encoding="linear", storage="float32")
        return self

    @property
    def height(self) -> int:
        """Height in pixels."""
        return int(self.pyramid.heights[0])

    @property
    def width(self) -> int:
        """Width in pixels (2 × height)."""
        return int(self.pyramid.widths[0])

    @property
    def image(self) -> NDArray[np.float32]:
        """The full-resolution linear image, float32 (H, 2H, 3): a view of float32 texels (do not
        modify), a decoded copy of compact ones. A paged panorama has none (it is not held whole)."""
        if isinstance(self.pyramid, PagedPyramid):  # (self.paged, spelled so that mypy narrows the type)
            raise InputError(
                f"a {self.width}x{self.height} panorama held in pages is not held whole: it has no whole image"
            )
        return self.pyramid.linear_level(0)

    @property
    def texel_format(self) -> str:
        """How the texels are stored (one of :data:`~terrell.sampling.mipmap.TEXEL_FORMATS`)."""
        return self.pyramid.texel_format


#: Rows decoded or checked per step: bounds the temporaries (np.take widens indices to int64, and the
#: checks make boolean arrays) to a few MiB instead of several times the panorama.
_ROWS_PER_STEP = 64


def _decode_rows(lut: NDArray[np.float32], codes: NDArray, out: NDArray[np.float32]) -> None:
    """out = lut[codes], a block of rows at a time."""
    for start in range(0, codes.shape[0], _ROWS_PER_STEP):
        rows = slice(start, start + _ROWS_PER_STEP)
        np.take(lut, codes[rows], out=out[rows])


def _check_radiance(image: NDArray[np.float32]) -> None:
    """Linear input must be finite; negative values are clipped to 0 in place.

    Real HDR captures hold slightly negative texels (sensor noise after black subtraction, colours
    outside the file's gamut after conversion: the Poly Haven courtyard has 1818, down to −0.003);
    no light is negative, and the spectral models need non-negative colours.
    """
    for start in range(0, image.shape[0], _ROWS_PER_STEP):
        block = image[start : start + _ROWS_PER_STEP]
        if not np.all(np.isfinite(block)):
            raise InputError("the panorama contains NaN or infinite values")
        np.maximum(block, 0.0, out=block)


def _texel_format(dtype: np.dtype, srgb_decoded: bool, storage: str) -> str:
    """The pyramid's texel format for an array of ``dtype`` (see :class:`Panorama`'s ``storage``)."""
    if storage == "float32":
        return "float32"
    if srgb_decoded:
        return "srgb8" if dtype == np.uint8 else "srgb16"
    if storage == "half" or dtype == np.float16:
        return "half"
    # Linear floats, and integers that are linear values already (rare), as float32.
    return "float32"


def _brightest(image: NDArray) -> float:
    """The largest value of a linear image (checked finite), a block of rows at a time."""
    brightest = 0.0
    for start in range(0, image.shape[0], _ROWS_PER_STEP):
        block = image[start : start + _ROWS_PER_STEP]
        if not np.all(np.isfinite(block)):
            raise InputError("the panorama contains NaN or infinite values")
        brightest = max(brightest, float(block.max(initial=0.0)))
    return brightest


def _store_half(image: NDArray, out: NDArray[np.uint16], scale: float) -> None:
    """out = half(max(image, 0) / scale) as bit patterns, a block of rows at a time (negatives are
    clipped as :func:`_check_radiance` does; dividing by a power of two is exact)."""
    inverse = 1.0 / scale
    for start in range(0, image.shape[0], _ROWS_PER_STEP):
        rows = slice(start, start + _ROWS_PER_STEP)
        block = np.maximum(image[rows], 0.0) * inverse
        out[rows] = block.astype(np.float16).view(np.uint16)
