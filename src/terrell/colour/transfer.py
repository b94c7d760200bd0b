"""The sRGB transfer curve (IEC 61966-2-1:1999), numpy and compiled scalar forms.

8-bit JPEG/PNG images are sRGB-encoded; all filtering and physics happens on linear values, so
images are decoded on read and encoded only as the last step of a render (DESIGN.md §4).
"""

from __future__ import annotations

import numba
import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = ["srgb_decode", "srgb_encode", "srgb_decode_lut", "srgb_encode_scalar"]

#: Linear-segment threshold of the encoded value and the matching linear value (IEC 61966-2-1).
_ENCODED_KNEE = 0.04045
_LINEAR_KNEE = 0.0031308


def srgb_decode(encoded: ArrayLike) -> NDArray[np.float64]:
    """sRGB-encoded values in [0, 1] → linear values in [0, 1] (IEC 61966-2-1 inverse curve)."""
    v = np.asarray(encoded, dtype=np.float64)
    return np.where(v <= _ENCODED_KNEE, v / 12.92, ((v + 0.055) / 1.055) ** 2.4)


def srgb_encode(linear: ArrayLike) -> NDArray[np.float64]:
    """Linear values → sRGB-encoded values; inputs are clipped to [0, 1] first."""
    v = np.clip(np.asarray(linear, dtype=np.float64), 0.0, 1.0)
    return np.where(v <= _LINEAR_KNEE, 12.92 * v, 1.055 * v ** (1.0 / 2.4) - 0.055)


def srgb_decode_lut(bits: int) -> NDArray[np.float32]:
    """Lookup table code value → linear float32 for ``bits``-bit sRGB images (8 or 16)."""
    if bits not in (8, 16):
        raise ValueError(f"bits must be 8 or 16, got {bits!r}")
    levels = (1 << bits) - 1
    return srgb_decode(np.arange(levels + 1) / levels).astype(np.float32)


@numba.njit(cache=True)
def srgb_encode_scalar(linear):
    """One linear value → sRGB-encoded value in [0, 1] (clipped), for compiled loops."""
    if linear <= _LINEAR_KNEE:
        if linear <= 0.0:
            return 0.0
        return 12.92 * linear
    if linear >= 1.0:
        return 1.0
    return 1.055 * linear ** (1.0 / 2.4) - 0.055
