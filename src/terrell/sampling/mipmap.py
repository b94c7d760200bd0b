"""Mip pyramids of panoramas and camera images, stored compactly in flat buffers for compiled loops.

One type serves every texture terrell samples (:mod:`terrell.sampling.kernels`), told apart by how a
lookup past an image's edge is addressed (:data:`ADDRESSING`):

* ``wrap``: one equirectangular panorama. Lookups wrap across the longitude seam and continue over
  the poles. Level 0 is the panorama; level k+1 halves the height (H_{k+1} = max(1, H_k // 2),
  W = 2H always), down to a 2×1 image.
* ``clamp``: a stack of images of any sizes (a rig's cameras, a cube map's six faces), each with its
  own chain of levels. Lookups past an edge repeat the edge texel, as OpenGL's ``CLAMP_TO_EDGE``.
  Level k+1 halves both sides (max(1, W_k // 2) × max(1, H_k // 2)), down to 1×1.

Mips are made by area averaging (OpenCV's ``INTER_AREA``): the box filter for even sizes and the exact
area-weighted filter for odd ones. Filtering happens on linear values, never on encoded ones.

Texels keep the precision of their source, as GPUs' texture formats do (:data:`TEXEL_FORMATS`):

* ``srgb8``: 8-bit sRGB codes (JPEG, 8-bit PNG/TIFF) in level 0, decoded to linear through a
  256-entry table before filtering, like an ``SRGB8`` texture. The mips are averaged in linear light
  and encoded again as 16-bit sRGB codes (a third more texels at 2 bytes a channel: 8-bit mips would
  add up to half a code of rounding at every level, which the Doppler shift and the searchlight's D⁻⁴
  amplify in dark texels). For panoramas taller than 4728 rows (12000×6000, 16384×8192; not 8192×4096)
  level 1 is not stored
  (:data:`VIRTUAL_LEVEL_BYTES`): each of its texels is the mean of its 2×2 level-0 texels, decoded and
  averaged when a lookup reads it (the value a stored level would hold, without the 16-bit
  rounding). It would be the largest mip by far, two thirds of all the mips' bytes (103 MiB of a
  12000×6000 panorama's 137), for lookups that read four times the texels.
* ``srgb16``: 16-bit sRGB codes (16-bit PNG/TIFF), mips likewise, through a 65536-entry table.
* ``half``: IEEE half floats (HDR and EXR sources), times one power-of-two scale per pyramid chosen so
  that the brightest texel sits in [2¹⁴, 2¹⁵) (:func:`half_scale`): a sun of 10⁹ is as exact as a sky
  of 1, with half's 11-bit significand (relative rounding ≤ 2⁻¹¹ ≈ 4.9e-4). Half floats span 2³⁰ in
  normal numbers, so texels more than about 2²⁹ below the brightest lose relative precision and
  those below 2⁻³⁹ of it become 0. The 65536-entry table holds every half value times the scale.
* ``float32``: linear float32, exact (arrays given as floats, spectral bands, stitched rigs).

The levels of all images are numbered one after the other: image m's level k is entry
``first_levels[m] + k`` of the level tables (``level_counts[m]`` levels). Every level 0 lives in
:attr:`MipPyramid.level_data` (for files, the decoder's own buffer: no copy) and the mips in
:attr:`MipPyramid.mip_data` (the same array for one-buffer formats), each level row-major
(H_k, W_k, C) from ``offsets[k]`` in its buffer: texel (i, j, c) of level entry k is
``buffer[offsets[k] + (j·W_k + i)·C + c]``. The compiled samplers read them through
:attr:`MipPyramid.texture`.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import NamedTuple, cast

import cv2
import numpy as np
from numpy.typing import NDArray

from terrell.colour.transfer import srgb_decode_lut, srgb_encode

__all__ = [
    "MipPyramid",
    "TEXEL_FORMATS",
    "ADDRESSING",
    "PAGED_ADDRESSING_CODE",
    "VIRTUAL_LEVEL_BYTES",
    "VIRTUAL_READ_CODE",
    "READ_CODES",
    "half_scale",
    "texture_tuple",
    "decode_tables",
]

#: Storage formats: the dtype of level 0 and of the mips.
TEXEL_FORMATS: dict[str, tuple[type, type]] = {
    "srgb8": (np.uint8, np.uint16),
    "srgb16": (np.uint16, np.uint16),
    "half": (np.uint16, np.uint16),  # the half floats' bit patterns, decoded by table
    "float32": (np.float32, np.float32),
}

#: Addressing modes (module docstring) and their codes inside compiled loops.
ADDRESSING: dict[str, int] = {"wrap": 0, "clamp": 1}
#: The code of a panorama whose levels are held in pages (:mod:`terrell.sampling.paged`): addressed as
#: ``wrap``, each texel found through a page table rather than at its place in a whole level.
PAGED_ADDRESSING_CODE = 2

#: How the compiled samplers read a level, by its buffer's dtype: 0 = 8-bit codes through the 256-entry
#: table, 1 = 16-bit codes through the 65536-entry table, 2 = float32 as they are; and
#: :data:`VIRTUAL_READ_CODE` for a level that is not stored (the 2×2 means of the level before it, 8-bit).
READ_CODES = {np.dtype(np.uint8): 0, np.dtype(np.uint16): 1, np.dtype(np.float32): 2}
VIRTUAL_READ_CODE = 3

#: An ``srgb8`` panorama's level 1 is not stored when its 16-bit codes would take more than this many
#: bytes (64 MiB: panoramas taller than 4728 rows; 8192×4096's level 1 takes 48 MiB); see the module docstring.
VIRTUAL_LEVEL_BYTES = 64 << 20

#: Source rows decoded, averaged and encoded at a time while the mips are built: bounds the float32
#: temporaries to a few MiB however large the panorama (even, so 2×2 boxes never straddle two bands).
_MIP_ROWS = 64

#: Stand-ins for the buffers and tables a pyramid does not use (one argument signature for all).
_EMPTY: dict[np.dtype, NDArray] = {np.dtype(t): np.zeros(1, dtype=t) for t in (np.uint8, np.uint16, np.float32)}
_EMPTY_INT = np.zeros(1, dtype=np.int64)
for _array in (*_EMPTY.values(), _EMPTY_INT):
    _array.flags.writeable = False
#: The misses of a texture that is not paged: writable (the type the samplers are compiled for), never written.
_NO_MISSES = np.zeros(1, dtype=np.uint8)


@dataclass(frozen=True)
class MipPyramid:
    """A mip pyramid of an equirectangular panorama (``wrap``) or of a stack of images (``clamp``).

    Attributes
    ----------
    level_data : ndarray, 1-D
        Every image's level 0 (dtype: the format's first, :data:`TEXEL_FORMATS`).
    mip_data : ndarray, 1-D
        The other levels (the same array as ``level_data`` when both have one dtype).
    offsets, widths, heights : ndarray, int64, shape (levels,)
        Start index (in the level's buffer) and size of each level entry.
    channels : int
        Channels per texel.
    texel_format : str
        One of :data:`TEXEL_FORMATS`.
    decode8, decode16 : ndarray, float32
        Linear value of each 8-bit (256 entries) and 16-bit (65536 entries) code the pyramid holds
        (one-element stand-ins where it holds none).
    addressing : str
        One of :data:`ADDRESSING`; ``wrap`` pyramids hold one 2:1 image.
    first_levels, level_counts : ndarray, int64, shape (images,)
        The entry of each image's level 0 and its number of levels (default: one image, every entry).
    virtual_levels : tuple of int
        Level entries that are not stored (``()`` or ``(1,)``: an ``srgb8`` panorama's level 1, see the
        module docstring); :meth:`level` has no view of them, :meth:`linear_level` computes them.
    scales, scales_v : ndarray, float64, shape (levels,)
        Each level's width and height relative to its image's level 0 (W_k / W_0, H_k / H_0): level-0
        texel coordinates times them are level-k coordinates (the full extents map onto each other,
        so odd sizes stay exact). Derived, for compiled loops that would otherwise divide per sample.
    """

    level_data: NDArray
    mip_data: NDArray
    offsets: NDArray[np.int64]
    widths: NDArray[np.int64]
    heights: NDArray[np.int64]
    channels: int
    texel_format: str = "float32"
    decode8: NDArray[np.float32] = field(default_factory=lambda: _EMPTY[np.dtype(np.float32)])
    decode16: NDArray[np.float32] = field(default_factory=lambda: _EMPTY[np.dtype(np.float32)])
    addressing: str = "wrap"
    first_levels: NDArray[np.int64] | None = None
    level_counts: NDArray[np.int64] | None = None
    virtual_levels: tuple[int, ...] = ()
    scales: NDArray[np.float64] = field(init=False, repr=False, compare=False)
    scales_v: NDArray[np.float64] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        level_type, mip_type = TEXEL_FORMATS[_check_format(self.texel_format)]
        if self.level_data.dtype != level_type or self.mip_data.dtype != mip_type:
            raise TypeError(
                f"{self.texel_format} texels must be {np.dtype(level_type)} and {np.dtype(mip_type)}, "
                f"got {self.level_data.dtype} and {self.mip_data.dtype}"
            )
        _check_addressing(self.addressing)
        if self.first_levels is None:
            object.__setattr__(self, "first_levels", np.zeros(1, dtype=np.int64))
            object.__setattr__(self, "level_counts", np.array([len(self.offsets)], dtype=np.int64))
        first_levels, level_counts = self._image_entries()
        if self.addressing == "wrap" and len(first_levels) != 1:
            raise ValueError(f"a wrap-addressed pyramid holds one panorama, got {len(first_levels)} images")
        halves = len(self.offsets) > 2 and self.heights[0] == 2 * self.heights[1]
        if self.virtual_levels not in ((), (1,)) or (
            self.virtual_levels and not (self.texel_format == "srgb8" and self.addressing == "wrap" and halves)
        ):
            raise ValueError(
                f"only an srgb8 panorama of even height can leave its level 1 unstored, got {self.virtual_levels!r}"
            )
        # Each entry's image level 0, for the scales.
        base = np.repeat(first_levels, level_counts)
        object.__setattr__(self, "scales", self.widths / self.widths[base].astype(np.float64))
        object.__setattr__(self, "scales_v", self.heights / self.heights[base].astype(np.float64))

    @classmethod
    def allocate(
        cls,
        height: int,
        width: int,
        channels: int,
        texel_format: str = "float32",
        *,
        half_scale: float = 1.0,
        virtual_level: bool | None = None,
    ) -> MipPyramid:
        """An empty pyramid of one equirect panorama whose level 0 (see :meth:`level`) the caller
        fills, then :meth:`build`. For ``half``, level 0 holds the half floats of the values divided by
        ``half_scale`` (see :func:`half_scale`). ``virtual_level``: leave an ``srgb8`` panorama's level 1
        unstored (default: when it would take more than :data:`VIRTUAL_LEVEL_BYTES`)."""
        return cls._allocate([(height, width)], channels, texel_format, "wrap", half_scale, virtual_level)

    @classmethod
    def allocate_images(
        cls, shapes: list[tuple[int, int]], channels: int, texel_format: str = "float32", *, half_scale: float = 1.0
    ) -> MipPyramid:
        """An empty clamp-addressed pyramid of images of the given (height, width) sizes; the caller
        fills each :meth:`image_level` 0, then :meth:`build`."""
        return cls._allocate(list(shapes), channels, texel_format, "clamp", half_scale)

    @classmethod
    def adopt(cls, image: NDArray, texel_format: str, *, virtual_level: bool | None = None) -> MipPyramid:
        """A built pyramid of one equirect panorama whose level 0 *is* ``image``'s memory (8- or 16-bit
        sRGB codes): no copy of the texels. ``image`` (H, 2H, C) must own its C-contiguous data and
        nothing else may refer to it (a 16-bit one is grown in place by ``realloc`` to hold the mips
        too, and is unusable afterwards). The loader uses this to decode straight into level 0.
        ``virtual_level`` as for :meth:`allocate`."""
        level_type, mip_type = TEXEL_FORMATS[_check_format(texel_format)]
        if image.ndim != 3 or not image.flags.c_contiguous or not image.flags.owndata:
            raise ValueError("adopt needs a C-contiguous (H, W, C) array that owns its data")
        if image.dtype != level_type or texel_format == "half":
            raise TypeError(f"adopt takes {texel_format} codes as {np.dtype(level_type)}, got {image.dtype}")
        channels = image.shape[2]
        virtual = _virtual_levels(image.shape[0], channels, texel_format, virtual_level)
        layout = _layout([image.shape[:2]], channels, "wrap", level_type is mip_type, virtual)
        if level_type is mip_type:
            image.resize(layout.base_size, refcheck=False)
            level_data = mip_data = image
        else:
            level_data = image.reshape(-1)
            mip_data = np.empty(layout.mip_size, dtype=mip_type)
        pyramid = cls._from_layout(layout, level_data, mip_data, channels, texel_format, "wrap", 1.0, virtual)
        pyramid.build()
        return pyramid

    @classmethod
    def from_image(cls, image: NDArray, texel_format: str = "float32") -> MipPyramid:
        """Build the pyramid of an (H, 2H, C) equirect image: sRGB codes for ``srgb8``/``srgb16``,
        linear values for ``half`` (scaled by :func:`half_scale` of its brightest value, negatives
        clipped) and ``float32``."""
        if image.ndim != 3:
            raise ValueError(f"expected an (H, W, C) image, got shape {image.shape}")
        return cls._filled([image], texel_format, "wrap")

    @classmethod
    def from_images(cls, images: list[NDArray], texel_format: str = "float32") -> MipPyramid:
        """Build the clamp-addressed pyramid of a stack of (H_m, W_m, C) images (any sizes, one channel
        count), in the encodings :meth:`from_image` takes."""
        if not images or any(np.ndim(image) != 3 for image in images):
            raise ValueError(f"expected one or more (H, W, C) images, got shapes {[np.shape(i) for i in images]}")
        if len({image.shape[2] for image in images}) != 1:
            raise ValueError(f"all images need one channel count, got shapes {[image.shape for image in images]}")
        return cls._filled(list(images), texel_format, "clamp")

    @property
    def levels(self) -> int:
        """Number of level entries, over all images (each image's level 0 included)."""
        return len(self.offsets)

    @property
    def images(self) -> int:
        """Number of images (1 for a panorama)."""
        return len(self._image_entries()[0])

    @property
    def nbytes(self) -> int:
        """Bytes the texels take (both buffers)."""
        if self.mip_data is self.level_data:
            return int(self.level_data.nbytes)
        return int(self.level_data.nbytes + self.mip_data.nbytes)

    @property
    def texture(self) -> tuple:
        """The compiled samplers' view of the pyramid (:mod:`terrell.sampling.kernels`), as
        :func:`texture_tuple` lays it out."""
        buffers = {np.dtype(t): _EMPTY[np.dtype(t)] for t in (np.uint8, np.uint16, np.float32)}
        buffers[self.mip_data.dtype] = self.mip_data
        buffers[self.level_data.dtype] = self.level_data
        reads = np.array(
            [
                VIRTUAL_READ_CODE if k in self.virtual_levels else READ_CODES[self._buffer(k).dtype]
                for k in range(self.levels)
            ],
            dtype=np.int64,
        )
        return texture_tuple(
            reads, buffers, self.decode8, self.decode16, self.offsets, self.widths, self.heights, self.scales,
            self.first_levels, self.level_counts, self.scales_v, ADDRESSING[self.addressing],
        )  # fmt: skip

    def level(self, k: int) -> NDArray:
        """View (H_k, W_k, C) of level entry ``k``'s stored texels (writable; shares memory with the
        buffer). For a panorama, entry k is level k. A level that is not stored
        (:attr:`virtual_levels`) has none: read it with :meth:`linear_level`."""
        if k in self.virtual_levels:
            raise ValueError(
                f"level {k} is not stored (its texels are the 2×2 means of level {k - 1}); use linear_level"
            )
        h, w = int(self.heights[k]), int(self.widths[k])
        start = int(self.offsets[k])
        return self._buffer(k)[start : start + h * w * self.channels].reshape(h, w, self.channels)

    def image_level(self, image: int, k: int = 0) -> NDArray:
        """View of level ``k`` of image ``image`` (see :meth:`level`)."""
        first_levels, level_counts = self._image_entries()
        if not 0 <= k < int(level_counts[image]):
            raise IndexError(f"image {image} has {int(level_counts[image])} levels, asked for level {k}")
        return self.level(int(first_levels[image]) + k)

    def linear_level(self, k: int, rows: slice = slice(None)) -> NDArray[np.float32]:
        """Rows of level entry ``k`` as linear float32 (n, W_k, C): a view of float32 texels, a decoded
        copy of codes; for a level that is not stored, the 2×2 means of the level before it."""
        if k in self.virtual_levels:
            start, stop, step = rows.indices(int(self.heights[k]))
            if step != 1:
                raise ValueError(
                    f"level {k} is not stored: linear_level takes a contiguous range of its rows, got step {step}"
                )
            stop = max(start, stop)
            width = int(self.widths[k])
            out = np.empty((stop - start, width, self.channels), dtype=np.float32)
            # Rows [r, e) are the means of rows [2r, 2e) before (each level halves), a band at a time
            # so that the level before is never decoded whole.
            for row in range(start, stop, _MIP_ROWS // 2):
                end = min(row + _MIP_ROWS // 2, stop)
                above = self.linear_level(k - 1, slice(2 * row, 2 * end))
                averaged = cv2.resize(above, (width, end - row), interpolation=cv2.INTER_AREA)
                out[row - start : end - start] = averaged.reshape(end - row, width, self.channels)
            return out
        stored = self.level(k)[rows]
        if stored.dtype == np.float32:
            return stored
        if stored.dtype == np.uint8:
            # OpenCV's table lookup (vectorised, 3× numpy's indexing on 8-bit codes); same values.
            # (OpenCV's stubs type every result as a matrix of any number type: this one is float32.)
            return cast(NDArray[np.float32], cv2.LUT(stored, self.decode8).reshape(stored.shape))
        return self.decode16[stored]

    def build(self) -> None:
        """Fill every image's levels 1… from its level 0 by successive area averaging in linear light."""
        first_levels, level_counts = self._image_entries()
        for first, count in zip(first_levels.tolist(), level_counts.tolist(), strict=True):
            for k in range(first + 1, first + count):
                if k not in self.virtual_levels:
                    self._build_level(k)

    # --- private ------------------------------------------------------------------------------------

    def _image_entries(self) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
        """``first_levels`` and ``level_counts``, never None once made (``__post_init__`` fills them)."""
        assert self.first_levels is not None and self.level_counts is not None
        return self.first_levels, self.level_counts

    @classmethod
    def _allocate(cls, shapes, channels, texel_format, addressing, half_scale, virtual_level=None) -> MipPyramid:
        level_type, mip_type = TEXEL_FORMATS[_check_format(texel_format)]
        virtual = _virtual_levels(shapes[0][0], channels, texel_format, virtual_level) if addressing == "wrap" else ()
        layout = _layout(shapes, channels, _check_addressing(addressing), level_type is mip_type, virtual)
        level_data: NDArray = np.empty(layout.base_size, dtype=level_type)
        mip_data = level_data if level_type is mip_type else np.empty(layout.mip_size, dtype=mip_type)
        return cls._from_layout(layout, level_data, mip_data, channels, texel_format, addressing, half_scale, virtual)

    @classmethod
    def _from_layout(
        cls, layout, level_data, mip_data, channels, texel_format, addressing, half_scale, virtual=()
    ) -> MipPyramid:
        return cls(
            level_data, mip_data, layout.offsets, layout.widths, layout.heights, channels, texel_format,
            *_decode_tables(texel_format, half_scale), addressing, layout.first_levels, layout.level_counts, virtual,
        )  # fmt: skip

    @classmethod
    def _filled(cls, images, texel_format, addressing) -> MipPyramid:
        """Allocate for ``images``, copy them into the level 0s (half: scaled) and build."""
        shapes = [image.shape[:2] for image in images]
        channels = images[0].shape[2]
        scale = 1.0
        if texel_format == "half":
            scale = half_scale(max(float(np.max(image, initial=0.0)) for image in images))
        pyramid = cls._allocate(shapes, channels, texel_format, addressing, scale)
        for m, image in enumerate(images):
            target = pyramid.image_level(m)
            if texel_format == "half":
                target[...] = (np.maximum(image, 0.0) / scale).astype(np.float16).view(np.uint16)
            else:
                target[...] = image
        pyramid.build()
        return pyramid

    def _buffer(self, k: int) -> NDArray:
        return self.level_data if k in self._image_entries()[0] else self.mip_data

    def _build_level(self, k: int) -> None:
        """Level entry ``k`` from entry k − 1 (the next larger level of the same image)."""
        target = self.level(k)
        source_shape = (int(self.heights[k - 1]), int(self.widths[k - 1]))
        if self.texel_format == "float32":
            source = self.level(k - 1)
            # Straight into the level's slot of the buffer (no full-size temporary).
            resized = cv2.resize(source, (target.shape[1], target.shape[0]), dst=target, interpolation=cv2.INTER_AREA)
            if resized is not target and not np.shares_memory(resized, target):
                target[...] = resized.reshape(target.shape)  # OpenCV drops the channel axis of 1-wide results
        elif source_shape[0] == 2 * target.shape[0] and source_shape[1] == 2 * target.shape[1]:
            # Even: 2×2 boxes, so a band of rows at a time is exact (and bounds the temporaries).
            for row in range(0, target.shape[0], _MIP_ROWS // 2):
                band = self.linear_level(k - 1, slice(2 * row, 2 * row + _MIP_ROWS))
                averaged = cv2.resize(band, (target.shape[1], band.shape[0] // 2), interpolation=cv2.INTER_AREA)
                averaged = cast(NDArray[np.float32], averaged)  # float32 (OpenCV's stubs: any number type)
                target[row : row + band.shape[0] // 2] = self._encode(
                    averaged.reshape(-1, target.shape[1], self.channels)
                )
        else:
            # Odd: area weights straddle any band; the whole (already small) level at once.
            averaged = cv2.resize(
                self.linear_level(k - 1), (target.shape[1], target.shape[0]), interpolation=cv2.INTER_AREA
            )
            averaged = cast(NDArray[np.float32], averaged)  # float32 (OpenCV's stubs: any number type)
            target[...] = self._encode(averaged.reshape(target.shape))

    def _encode(self, linear: NDArray[np.float32]) -> NDArray[np.uint16]:
        """Linear values → the nearest 16-bit codes of the mips' format."""
        if self.texel_format == "half":
            # Divide by the scale (a power of two: exact), round to the nearest half.
            return (linear * np.float32(1.0 / self.decode16[_HALF_ONE])).astype(np.float16).view(np.uint16)
        return np.rint(srgb_encode(np.clip(linear, 0.0, 1.0)) * 65535.0).astype(np.uint16)


def texture_tuple(
    reads, buffers, decode8, decode16, offsets, widths, heights, scales, first_levels, level_counts, scales_v,
    addressing, pages=None,
) -> tuple:  # fmt: skip
    """The compiled samplers' view of a texture: ``(read codes per level, uint8 texels, uint16 texels,
    float32 texels, 8-bit table, 16-bit table, offsets, widths, heights, scales, first_levels,
    level_counts, scales_v, addressing code, page_first, page_columns, page_table, misses, page_shift)``.

    Each level's read code (:data:`READ_CODES`; :data:`VIRTUAL_READ_CODE`: not stored, the 2×2 means
    of the 8-bit level before it) says which buffer holds it; ``buffers`` maps the three dtypes to
    their buffers, one-element stand-ins for those unused, so every format and addressing mode shares
    one argument signature. ``pages`` is ``(page_first, page_columns, page_table, misses, page_shift)``
    for a paged texture (:mod:`terrell.sampling.paged`; ``misses`` is the one writable array), else
    stand-ins that no lookup reads."""
    if pages is None:
        pages = (_EMPTY_INT, _EMPTY_INT, _EMPTY_INT, _NO_MISSES, 0)
    arrays = (
        reads, buffers[np.dtype(np.uint8)], buffers[np.dtype(np.uint16)], buffers[np.dtype(np.float32)],
        decode8, decode16, offsets, widths, heights, scales, first_levels, level_counts, scales_v,
    )  # fmt: skip
    page_first, page_columns, page_table, misses, page_shift = pages
    # All read-only but the misses (numba types a read-only array apart from a writable one).
    return (
        tuple(_readonly(array) for array in arrays)
        + (int(addressing),)
        + tuple(_readonly(array) for array in (page_first, page_columns, page_table))
        + (misses, int(page_shift))
    )


def decode_tables(texel_format: str, half_scale: float = 1.0) -> tuple[NDArray[np.float32], NDArray[np.float32]]:
    """The 8- and 16-bit decode tables of a texel format (one-element stand-ins where unused)."""
    return _decode_tables(texel_format, half_scale)


def half_scale(brightest: float) -> float:
    """The ``half`` format's scale for a panorama whose brightest value is ``brightest``: the power of
    two that puts it in [2¹⁴, 2¹⁵) (1 for a black panorama)."""
    if not brightest > 0.0:
        return 1.0
    return float(2.0 ** (np.floor(np.log2(brightest)) - 14.0))


def _readonly(array: NDArray) -> NDArray:
    """A read-only view of ``array`` (no copy)."""
    view = array.view()
    view.flags.writeable = False
    return view


def _check_format(texel_format: str) -> str:
    if texel_format not in TEXEL_FORMATS:
        raise ValueError(f"texel_format must be one of {', '.join(TEXEL_FORMATS)}, got {texel_format!r}")
    return texel_format


def _check_addressing(addressing: str) -> str:
    if addressing not in ADDRESSING:
        raise ValueError(f"addressing must be one of {', '.join(ADDRESSING)}, got {addressing!r}")
    return addressing


class _Layout(NamedTuple):
    """Where every level of every image lives (see the module docstring)."""

    offsets: NDArray[np.int64]
    widths: NDArray[np.int64]
    heights: NDArray[np.int64]
    first_levels: NDArray[np.int64]
    level_counts: NDArray[np.int64]
    base_size: int  # values in the level-0 buffer (all levels, for one-buffer formats)
    mip_size: int  # values in the mip buffer of two-buffer formats (at least 1)


def _virtual_levels(height: int, channels: int, texel_format: str, virtual_level: bool | None) -> tuple[int, ...]:
    """``(1,)`` if a panorama of ``height`` rows leaves its level 1 unstored (``virtual_level``, or by
    default when its 16-bit codes would take more than :data:`VIRTUAL_LEVEL_BYTES`), else ``()``."""
    possible = texel_format == "srgb8" and height >= 4 and height % 2 == 0
    if virtual_level is None:
        virtual_level = possible and (height // 2) * height * channels * 2 > VIRTUAL_LEVEL_BYTES
    if virtual_level and not possible:
        raise ValueError(
            "only an srgb8 panorama of even height ≥ 4 can leave its level 1 unstored, "
            f"got {texel_format} of height {height}"
        )
    return (1,) if virtual_level and possible else ()


def _layout(shapes, channels: int, addressing: str, one_buffer: bool, virtual: tuple[int, ...] = ()) -> _Layout:
    """The level tables of images of (height, width) ``shapes``: each image's levels in order, every
    level 0 in the first buffer and the mips in the second (or all in one); the ``virtual`` entries
    take no space (offset −1)."""
    sizes: list[tuple[int, int]] = []
    firsts, counts = [], []
    for height, width in shapes:
        height, width = int(height), int(width)
        if addressing == "wrap" and (width != 2 * height or height < 1):
            raise ValueError(f"an equirectangular panorama must be 2:1 (width = 2 × height), got {width}x{height}")
        if height < 1 or width < 1:
            raise ValueError(f"an image needs at least one texel, got {width}x{height}")
        firsts.append(len(sizes))
        sizes.append((height, width))
        # Halve down to the smallest level: 2×1 for a panorama (W = 2H), 1×1 for an image.
        while (height > 1) if addressing == "wrap" else (height > 1 or width > 1):
            height, width = max(1, height // 2), max(1, width // 2)
            if addressing == "wrap":
                width = 2 * height
            sizes.append((height, width))
        counts.append(len(sizes) - firsts[-1])
    bases = set(firsts)
    offsets = np.zeros(len(sizes), dtype=np.int64)
    filled = [0, 0]  # values placed so far in the level-0 buffer and the mip buffer
    for k, (height, width) in enumerate(sizes):
        if k in virtual:
            offsets[k] = -1
            continue
        buffer = 0 if one_buffer or k in bases else 1
        offsets[k] = filled[buffer]
        filled[buffer] += height * width * channels
    heights = np.array([h for h, _ in sizes], dtype=np.int64)
    widths = np.array([w for _, w in sizes], dtype=np.int64)
    return _Layout(
        offsets,
        widths,
        heights,
        np.array(firsts, dtype=np.int64),
        np.array(counts, dtype=np.int64),
        filled[0],
        max(1, filled[1]),
    )


def _decode_tables(texel_format: str, half_scale: float = 1.0) -> tuple[NDArray[np.float32], NDArray[np.float32]]:
    """The linear value of every 8-bit and 16-bit code of a format (read-only; stand-ins if unused)."""
    empty = _EMPTY[np.dtype(np.float32)]
    if texel_format == "srgb8":
        tables = (srgb_decode_lut(8), srgb_decode_lut(16))
    elif texel_format == "srgb16":
        tables = (empty, srgb_decode_lut(16))
    elif texel_format == "half":
        every_half = np.arange(65536, dtype=np.uint32).astype(np.uint16).view(np.float16).astype(np.float32)
        # The patterns of ±inf and NaN are never stored (sources are checked finite and scaled below
        # half's largest value): zero them rather than carry them.
        every_half[~np.isfinite(every_half)] = 0.0
        tables = (empty, every_half * np.float32(half_scale))
    else:
        return empty, empty
    for table in tables:
        table.flags.writeable = False
    return tables


#: The half bit pattern of 1.0 (its decoded value is the pyramid's scale).
_HALF_ONE = int(np.float16(1.0).view(np.uint16))
