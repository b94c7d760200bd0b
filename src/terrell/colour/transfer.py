"""The sRGB transfer curve (IEC 61966-2-1:1999), numpy and compiled scalar forms.

8-bit JPEG/PNG images are sRGB-encoded; all filtering and physics happens on linear values, so
images are decoded on read and encoded only as the last step of a render (docs/design.md §4).
"""

from __future__ import annotations

import numba
import numpy as np
from numpy.typing import ArrayLike, NDArray

from terrell.jit import INLINE

__all__ = [
    "srgb_decode",
    "srgb_encode",
    "srgb_decode_lut",
    "srgb8_tables",
    "srgb8_encode_scalar",
    "SRGB8_TABLE_BINS",
    "SRGB_ENCODED_KNEE",
    "SRGB_LINEAR_KNEE",
    "SRGB_SLOPE",
    "SRGB_SCALE",
    "SRGB_OFFSET",
    "SRGB_EXPONENT",
]

#: The curve's constants (IEC 61966-2-1), which the viewer's shader declares too (terrell.viewer.payloads):
#: encoded e = SRGB_SLOPE · v up to the linear value SRGB_LINEAR_KNEE (the encoded SRGB_ENCODED_KNEE),
#: e = SRGB_SCALE · v^(1/SRGB_EXPONENT) − SRGB_OFFSET above it.
SRGB_ENCODED_KNEE = 0.04045
SRGB_LINEAR_KNEE = 0.0031308
SRGB_SLOPE = 12.92
SRGB_SCALE = 1.055
SRGB_OFFSET = 0.055
SRGB_EXPONENT = 2.4


def srgb_decode(encoded: ArrayLike) -> NDArray[np.float64]:
    """sRGB-encoded values in [0, 1] → linear values in [0, 1] (IEC 61966-2-1 inverse curve)."""
    v = np.asarray(encoded, dtype=np.float64)
    return np.where(v <= SRGB_ENCODED_KNEE, v / SRGB_SLOPE, ((v + SRGB_OFFSET) / SRGB_SCALE) ** SRGB_EXPONENT)


def srgb_encode(linear: ArrayLike) -> NDArray[np.float64]:
    """Linear values → sRGB-encoded values; inputs are clipped to [0, 1] first."""
    v = np.clip(np.asarray(linear, dtype=np.float64), 0.0, 1.0)
    return np.where(v <= SRGB_LINEAR_KNEE, SRGB_SLOPE * v, SRGB_SCALE * v ** (1.0 / SRGB_EXPONENT) - SRGB_OFFSET)


def srgb_decode_lut(bits: int) -> NDArray[np.float32]:
    """Lookup table code value → linear float32 for ``bits``-bit sRGB images (8 or 16)."""
    if bits not in (8, 16):
        raise ValueError(f"bits must be 8 or 16, got {bits!r}")
    levels = (1 << bits) - 1
    return srgb_decode(np.arange(levels + 1) / levels).astype(np.float32)


#: Bins of the coarse table over linear [0, 1]. A bin (1/4096 ≈ 2.4e-4) is narrower than the smallest
#: step between 8-bit sRGB thresholds (1/(255 · 12.92) ≈ 3.0e-4, on the linear segment; the curve is
#: convex so later steps are wider), so each bin holds at most one threshold and one compare finishes.
SRGB8_TABLE_BINS = 4096


def srgb8_tables() -> tuple[NDArray[np.float64], NDArray[np.int32]]:
    """Tables for exact 8-bit sRGB encoding by lookup: ``(thresholds, start_codes)``.

    ``thresholds[c]`` (c = 0…254) is the linear value at which the rounded code steps from c to c + 1,
    decode((c + ½)/255); ``thresholds[255] = +inf``. ``start_codes[k]`` is the code of linear k/N for
    N = :data:`SRGB8_TABLE_BINS`. Then the code of v in bin k is ``start_codes[k]``, plus one if v has
    passed the next threshold: ``round(255 · encode(v))`` with one table read and one compare
    instead of a power function (see :func:`srgb8_encode_scalar`).
    """
    thresholds = np.empty(256)
    thresholds[:255] = srgb_decode((np.arange(255) + 0.5) / 255.0)
    thresholds[255] = np.inf
    if np.diff(thresholds[:255]).min() <= 1.0 / SRGB8_TABLE_BINS:
        raise AssertionError("sRGB table bins must be narrower than the smallest code step")
    bin_starts = np.arange(SRGB8_TABLE_BINS + 1) / SRGB8_TABLE_BINS
    start_codes = np.searchsorted(thresholds, bin_starts, side="right").astype(np.int32)
    return thresholds, start_codes


@numba.njit(**INLINE)
def srgb8_encode_scalar(linear, thresholds, start_codes):
    """8-bit sRGB code of one linear value, clipped to [0, 1] (NaN → 0), from :func:`srgb8_tables`."""
    if not (linear > 0.0):  # also catches NaN
        return 0
    if linear >= 1.0:
        return 255
    # Multiplying by a power of two is exact, so the bin index is exactly floor(N · v).
    code = start_codes[int(linear * SRGB8_TABLE_BINS)]
    if linear >= thresholds[code]:
        code += 1
    return code
