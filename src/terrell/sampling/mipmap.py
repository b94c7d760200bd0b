"""Mip pyramids of equirectangular panoramas, stored compactly in flat buffers for compiled loops.

Level 0 is the panorama itself; level k+1 halves the height (H_{k+1} = max(1, H_k // 2), W = 2H always)
by area averaging, down to a 2×1 image. Area averaging (OpenCV's ``INTER_AREA``) is the box filter
for even sizes and the exact area-weighted filter for odd ones. Filtering happens on linear values,
never on encoded ones.

Texels keep the precision of their source, as GPUs' texture formats do (:data:`TEXEL_FORMATS`):

* ``srgb8``: 8-bit sRGB codes (JPEG, 8-bit PNG/TIFF) in level 0, decoded to linear through a
  256-entry table before filtering, like an ``SRGB8`` texture. The mips are averaged in linear light
  and encoded again as 16-bit sRGB codes (a third more texels at 2 bytes a channel: 8-bit mips would
  add up to half a code of rounding at every level, which the Doppler shift and the searchlight's D⁻⁴
  amplify in dark texels).
* ``srgb16``: 16-bit sRGB codes (16-bit PNG/TIFF), mips likewise, through a 65536-entry table.
* ``half``: IEEE half floats (HDR and EXR sources), times one power-of-two scale per pyramid chosen so
  that the brightest texel sits in [2¹⁴, 2¹⁵) (:func:`half_scale`): a sun of 10⁹ is as exact as a sky
  of 1, with half's 11-bit significand (relative rounding ≤ 2⁻¹¹ ≈ 4.9e-4). Half floats span 2³⁰ in
  normal numbers, so texels more than about 2²⁹ below the brightest lose relative precision and
  those below 2⁻³⁹ of it become 0. The 65536-entry table holds every half value times the scale.
* ``float32``: linear float32, exact (arrays given as floats, spectral bands, stitched rigs).

Level 0 lives in :attr:`MipPyramid.level_data` (for files, the decoder's own buffer: no copy) and the
mips in :attr:`MipPyramid.mip_data` (the same array for one-buffer formats), each level row-major
(H_k, W_k, C) from ``offsets[k]`` in its buffer: texel (i, j, c) of level k is
``buffer[offsets[k] + (j·W_k + i)·C + c]``. The compiled samplers read them through
:attr:`MipPyramid.texture`.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import cv2
import numpy as np
from numpy.typing import NDArray

from terrell.colour.transfer import srgb_decode_lut, srgb_encode

__all__ = ["MipPyramid", "TEXEL_FORMATS", "half_scale"]

#: Storage formats: the dtype of level 0 and of the mips.
TEXEL_FORMATS: dict[str, tuple[type, type]] = {
    "srgb8": (np.uint8, np.uint16),
    "srgb16": (np.uint16, np.uint16),
    "half": (np.uint16, np.uint16),  # the half floats' bit patterns, decoded by table
    "float32": (np.float32, np.float32),
}

#: How the compiled samplers read a level, by its buffer's dtype: 0 = 8-bit codes through the 256-entry
#: table, 1 = 16-bit codes through the 65536-entry table, 2 = float32 as they are.
_READ_CODES = {np.dtype(np.uint8): 0, np.dtype(np.uint16): 1, np.dtype(np.float32): 2}

#: Source rows decoded, averaged and encoded at a time while the mips are built: bounds the float32
#: temporaries to a few MiB however large the panorama (even, so 2×2 boxes never straddle two bands).
_MIP_ROWS = 64

#: Stand-ins for the buffers and tables a pyramid does not use (one argument signature for all).
_EMPTY = {np.dtype(t): np.zeros(1, dtype=t) for t in (np.uint8, np.uint16, np.float32)}
for _array in _EMPTY.values():
    _array.flags.writeable = False


@dataclass(frozen=True)
class MipPyramid:
    """A mip pyramid of an equirectangular panorama.

    Attributes
    ----------
    level_data : ndarray, 1-D
        Level 0's texels (dtype: the format's first, :data:`TEXEL_FORMATS`).
    mip_data : ndarray, 1-D
        Levels 1… one after the other (the same array as ``level_data`` when both have one dtype).
    offsets, widths, heights : ndarray, int64, shape (levels,)
        Start index (in the level's buffer) and size of each level.
    channels : int
        Channels per texel.
    texel_format : str
        One of :data:`TEXEL_FORMATS`.
    decode8, decode16 : ndarray, float32
        Linear value of each 8-bit (256 entries) and 16-bit (65536 entries) code the pyramid holds
        (one-element stand-ins where it holds none).
    scales : ndarray, float64, shape (levels,)
        Each level's size relative to level 0 (W_k / W_0): level-0 texel coordinates times it are
        level-k coordinates. Derived, for compiled loops that would otherwise divide per sample.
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
    scales: NDArray[np.float64] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        level_type, mip_type = TEXEL_FORMATS[_check_format(self.texel_format)]
        if self.level_data.dtype != level_type or self.mip_data.dtype != mip_type:
            raise TypeError(
                f"{self.texel_format} texels must be {np.dtype(level_type)} and {np.dtype(mip_type)}, "
                f"got {self.level_data.dtype} and {self.mip_data.dtype}"
            )
        object.__setattr__(self, "scales", self.widths / float(self.widths[0]))

    @classmethod
    def allocate(cls, height: int, width: int, channels: int, texel_format: str = "float32", *, half_scale: float = 1.0) -> "MipPyramid":
        """An empty pyramid whose level 0 (see :meth:`level`) the caller fills, then :meth:`build`.
        For ``half``, level 0 holds the half floats of the values divided by ``half_scale`` (see
        :func:`half_scale`)."""
        level_type, mip_type = TEXEL_FORMATS[_check_format(texel_format)]
        offsets, widths, heights, total = _layout(height, width, channels)
        if level_type is mip_type:
            level_data = mip_data = np.empty(total, dtype=level_type)
        else:
            level_data = np.empty(int(offsets[1]) if len(offsets) > 1 else total, dtype=level_type)
            mip_data = np.empty(max(1, total - level_data.size), dtype=mip_type)
            offsets = np.where(np.arange(len(offsets)) == 0, 0, offsets - level_data.size)
        return cls(level_data, mip_data, offsets, widths, heights, channels, texel_format, *_decode_tables(texel_format, half_scale))

    @classmethod
    def adopt(cls, image: NDArray, texel_format: str) -> "MipPyramid":
        """A built pyramid whose level 0 *is* ``image``'s memory (8- or 16-bit sRGB codes): no copy of
        the texels. ``image`` (H, 2H, C) must own its C-contiguous data and nothing else may refer to it
        (a 16-bit one is grown in place by ``realloc`` to hold the mips too, and is unusable afterwards).
        The loader uses this to decode straight into level 0."""
        level_type, mip_type = TEXEL_FORMATS[_check_format(texel_format)]
        if image.ndim != 3 or not image.flags.c_contiguous or not image.flags.owndata:
            raise ValueError("adopt needs a C-contiguous (H, W, C) array that owns its data")
        if image.dtype != level_type or texel_format == "half":
            raise TypeError(f"adopt takes {texel_format} codes as {np.dtype(level_type)}, got {image.dtype}")
        channels = image.shape[2]
        offsets, widths, heights, total = _layout(image.shape[0], image.shape[1], channels)
        level0 = int(image.size)
        if level_type is mip_type:
            image.resize(total, refcheck=False)
            level_data = mip_data = image
        else:
            level_data = image.reshape(-1)
            mip_data = np.empty(max(1, total - level0), dtype=mip_type)
            offsets = np.where(np.arange(len(offsets)) == 0, 0, offsets - level0)
        pyramid = cls(level_data, mip_data, offsets, widths, heights, channels, texel_format, *_decode_tables(texel_format))
        pyramid.build()
        return pyramid

    @classmethod
    def from_image(cls, image: NDArray, texel_format: str = "float32") -> "MipPyramid":
        """Build the pyramid of an (H, 2H, C) image: sRGB codes for ``srgb8``/``srgb16``, linear values
        for ``half`` (scaled by :func:`half_scale` of its brightest value, negatives clipped) and
        ``float32``."""
        if image.ndim != 3:
            raise ValueError(f"expected an (H, W, C) image, got shape {image.shape}")
        if texel_format == "half":
            scale = half_scale(float(np.max(image, initial=0.0)))
            pyramid = cls.allocate(image.shape[0], image.shape[1], image.shape[2], "half", half_scale=scale)
            pyramid.level(0)[...] = (np.maximum(image, 0.0) / scale).astype(np.float16).view(np.uint16)
        else:
            pyramid = cls.allocate(image.shape[0], image.shape[1], image.shape[2], texel_format)
            pyramid.level(0)[...] = image
        pyramid.build()
        return pyramid

    @property
    def levels(self) -> int:
        """Number of levels, including level 0."""
        return len(self.offsets)

    @property
    def nbytes(self) -> int:
        """Bytes the texels take (both buffers)."""
        if self.mip_data is self.level_data:
            return int(self.level_data.nbytes)
        return int(self.level_data.nbytes + self.mip_data.nbytes)

    @property
    def texture(self) -> tuple:
        """The compiled samplers' view of the pyramid (:mod:`terrell.sampling.kernels`):
        ``(read codes per level, uint8 texels, uint16 texels, float32 texels, 8-bit table, 16-bit
        table, offsets, widths, heights, scales)``. Each level's read code (0: 8-bit codes, 1: 16-bit
        codes, 2: float32) says which buffer holds it; the buffers of dtypes the pyramid does not use are
        one-element stand-ins, so every format shares one argument signature."""
        buffers = {np.dtype(t): _EMPTY[np.dtype(t)] for t in (np.uint8, np.uint16, np.float32)}
        buffers[self.mip_data.dtype] = self.mip_data
        buffers[self.level_data.dtype] = self.level_data
        reads = np.array([_READ_CODES[self._buffer(k).dtype] for k in range(self.levels)], dtype=np.int64)
        arrays = (
            reads,
            buffers[np.dtype(np.uint8)],
            buffers[np.dtype(np.uint16)],
            buffers[np.dtype(np.float32)],
            self.decode8,
            self.decode16,
            self.offsets,
            self.widths,
            self.heights,
            self.scales,
        )
        # All read-only (numba types a read-only array apart from a writable one).
        return tuple(_readonly(array) for array in arrays)

    def level(self, k: int) -> NDArray:
        """View (H_k, W_k, C) of level ``k``'s stored texels (writable; shares memory with the buffer)."""
        h, w = int(self.heights[k]), int(self.widths[k])
        start = int(self.offsets[k])
        return self._buffer(k)[start : start + h * w * self.channels].reshape(h, w, self.channels)

    def linear_level(self, k: int, rows: slice = slice(None)) -> NDArray[np.float32]:
        """Rows of level ``k`` as linear float32 (n, W_k, C): a view of float32 texels, a decoded copy
        of codes."""
        stored = self.level(k)[rows]
        if stored.dtype == np.float32:
            return stored
        if stored.dtype == np.uint8:
            # OpenCV's table lookup (vectorised, 3× numpy's indexing on 8-bit codes); same values.
            return cv2.LUT(stored, self.decode8).reshape(stored.shape)
        return self.decode16[stored]

    def build(self) -> None:
        """Fill levels 1… from level 0 by successive area averaging in linear light."""
        for k in range(1, self.levels):
            source = self.level(k - 1)
            target = self.level(k)
            if self.texel_format == "float32":
                # Straight into the level's slot of the buffer (no full-size temporary).
                resized = cv2.resize(source, (target.shape[1], target.shape[0]), dst=target, interpolation=cv2.INTER_AREA)
                if resized is not target and not np.shares_memory(resized, target):
                    target[...] = resized.reshape(target.shape)
            elif source.shape[0] % 2 == 0:
                # Even: 2×2 boxes, so a band of rows at a time is exact (and bounds the temporaries).
                for row in range(0, target.shape[0], _MIP_ROWS // 2):
                    band = self.linear_level(k - 1, slice(2 * row, 2 * row + _MIP_ROWS))
                    averaged = cv2.resize(band, (target.shape[1], band.shape[0] // 2), interpolation=cv2.INTER_AREA)
                    target[row : row + band.shape[0] // 2] = self._encode(averaged.reshape(-1, target.shape[1], self.channels))
            else:
                # Odd: area weights straddle any band; the whole (already small) level at once.
                averaged = cv2.resize(self.linear_level(k - 1), (target.shape[1], target.shape[0]), interpolation=cv2.INTER_AREA)
                target[...] = self._encode(averaged.reshape(target.shape))

    # --- private ------------------------------------------------------------------------------------

    def _buffer(self, k: int) -> NDArray:
        return self.level_data if k == 0 else self.mip_data

    def _encode(self, linear: NDArray[np.float32]) -> NDArray[np.uint16]:
        """Linear values → the nearest 16-bit codes of the mips' format."""
        if self.texel_format == "half":
            # Divide by the scale (a power of two: exact), round to the nearest half.
            return (linear * np.float32(1.0 / self.decode16[_HALF_ONE])).astype(np.float16).view(np.uint16)
        return np.rint(srgb_encode(np.clip(linear, 0.0, 1.0)) * 65535.0).astype(np.uint16)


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


def _layout(height: int, width: int, channels: int) -> tuple[NDArray[np.int64], NDArray[np.int64], NDArray[np.int64], int]:
    """Offsets, widths and heights of every level, and the buffer's total length."""
    if width != 2 * height or height < 1:
        raise ValueError(f"an equirectangular panorama must be 2:1 (width = 2 × height), got {width}x{height}")
    heights = [height]
    while heights[-1] > 1:
        heights.append(heights[-1] // 2)
    heights_arr = np.array(heights, dtype=np.int64)
    widths_arr = 2 * heights_arr
    sizes = widths_arr * heights_arr * channels
    offsets = np.concatenate([[0], np.cumsum(sizes)[:-1]]).astype(np.int64)
    return offsets, widths_arr, heights_arr, int(sizes.sum())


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
