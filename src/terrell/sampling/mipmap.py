"""Mip pyramids of equirectangular panoramas, stored in one flat buffer for compiled loops.

Level 0 is the panorama itself (linear light, W = 2H); level k+1 halves the height (H_{k+1} =
max(1, H_k // 2), W = 2H always) by area averaging, down to a 2×1 image. Area averaging
(OpenCV's ``INTER_AREA``) is the box filter for even sizes and the exact area-weighted filter for
odd ones. Filtering happens on linear values, never on sRGB-encoded ones.

The levels live in one contiguous float32 array so a numba kernel can address them with an offset
table: texel (i, j, c) of level k is ``data[offsets[k] + (j·W_k + i)·C + c]``.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import cv2
import numpy as np
from numpy.typing import NDArray

__all__ = ["MipPyramid"]


@dataclass(frozen=True)
class MipPyramid:
    """A mip pyramid of an equirectangular panorama.

    Attributes
    ----------
    data : ndarray, float32, 1-D
        All levels, one after the other, each row-major (H_k, W_k, C).
    offsets, widths, heights : ndarray, int64, shape (levels,)
        Start index and size of each level.
    channels : int
        Channels per texel.
    scales : ndarray, float64, shape (levels,)
        Each level's size relative to level 0 (W_k / W_0): level-0 texel coordinates times it are
        level-k coordinates. Derived, for compiled loops that would otherwise divide per sample.
    """

    data: NDArray[np.float32]
    offsets: NDArray[np.int64]
    widths: NDArray[np.int64]
    heights: NDArray[np.int64]
    channels: int
    scales: NDArray[np.float64] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "scales", self.widths / float(self.widths[0]))

    @classmethod
    def allocate(cls, height: int, width: int, channels: int) -> "MipPyramid":
        """An empty pyramid whose level 0 (see :meth:`level`) the caller fills, then :meth:`build`."""
        if width != 2 * height or height < 1:
            raise ValueError(f"an equirectangular panorama must be 2:1 (width = 2 × height), got {width}x{height}")
        heights = [height]
        while heights[-1] > 1:
            heights.append(heights[-1] // 2)
        heights_arr = np.array(heights, dtype=np.int64)
        widths_arr = 2 * heights_arr
        sizes = widths_arr * heights_arr * channels
        offsets = np.concatenate([[0], np.cumsum(sizes)[:-1]]).astype(np.int64)
        data = np.empty(int(sizes.sum()), dtype=np.float32)
        return cls(data, offsets, widths_arr, heights_arr, channels)

    @classmethod
    def from_image(cls, image: NDArray) -> "MipPyramid":
        """Build the pyramid of a linear-light (H, 2H, C) image."""
        if image.ndim != 3:
            raise ValueError(f"expected an (H, W, C) image, got shape {image.shape}")
        pyramid = cls.allocate(image.shape[0], image.shape[1], image.shape[2])
        pyramid.level(0)[...] = image
        pyramid.build()
        return pyramid

    @property
    def levels(self) -> int:
        """Number of levels, including level 0."""
        return len(self.offsets)

    def level(self, k: int) -> NDArray[np.float32]:
        """View (H_k, W_k, C) of level ``k`` (writable; shares memory with :attr:`data`)."""
        h, w = int(self.heights[k]), int(self.widths[k])
        start = int(self.offsets[k])
        return self.data[start : start + h * w * self.channels].reshape(h, w, self.channels)

    def build(self) -> None:
        """Fill levels 1… from level 0 by successive area averaging."""
        for k in range(1, self.levels):
            source = self.level(k - 1)
            target = self.level(k)
            # Straight into the level's slot of the buffer (no full-size temporary).
            resized = cv2.resize(source, (target.shape[1], target.shape[0]), dst=target, interpolation=cv2.INTER_AREA)
            if resized is not target and not np.shares_memory(resized, target):
                target[...] = resized.reshape(target.shape)
