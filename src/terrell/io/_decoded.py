"""What every image decoder does with the pixels it decoded: grey made RGB, NaN and infinities refused,
a file's own chromaticities converted to Rec.709/D65.

Private to :mod:`terrell.io` (the OpenCV, OpenEXR and Radiance readers share it): every message names
the file and says what is wrong in one line.

References
----------
- OpenEXR's standard attributes (``chromaticities``): https://openexr.com/en/latest/
- G. Ward, "The RADIANCE Picture File Format" (header variable PRIMARIES), in *Graphics Gems II* (1991)
  and https://radsite.lbl.gov/radiance/refer/filefmts.pdf
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from terrell.colour.spaces import D65_WHITE_XY, REC709_PRIMARIES_XY, rgb_to_linear_srgb_matrix
from terrell.errors import InputError

__all__ = ["check_finite", "grey_to_rgb", "to_rec709"]

#: Chromaticities closer than this to Rec.709/D65 count as Rec.709/D65 and are not converted: files
#: store them as float32 or with 3–4 decimals (D65 as 0.3127/0.3290 or 0.31271/0.32902), and the
#: conversion for such a difference would change colours by < 1e-3 relative anyway.
_SAME_CHROMATICITY_ATOL = 1e-4

#: Largest |x| or |y| of a chromaticity (EXR ``chromaticities``, Radiance ``PRIMARIES``) converted from:
#: real ones lie within [-0.1, 1.1] (ACES AP0's blue has y = -0.077); far beyond, the conversion's
#: matrix loses every digit or overflows.
_MAX_CHROMATICITY = 10.0

#: Characters of a header value shown in a message.
_SHOWN_CHARACTERS = 80


def grey_to_rgb(image: NDArray) -> NDArray:
    """(H, W) grey → (H, W, 3) with three equal channels; (H, W, 3) unchanged."""
    if image.ndim == 2:
        return np.repeat(image[:, :, np.newaxis], 3, axis=2)
    return image


def check_finite(file: Path, image: NDArray[np.floating]) -> None:
    """Raise InputError if any value is NaN or infinite (they would poison every filter downstream)."""
    finite = np.isfinite(image)
    if not finite.all():
        count = int(finite.size - np.count_nonzero(finite))
        raise InputError(f"cannot read '{file}': {count} sample values are NaN or infinite")


def to_rec709(file: Path, image: NDArray[np.float32], chromaticities: object, what: str) -> NDArray[np.float32]:
    """Convert linear RGB with the given 8 chromaticities (rx ry gx gy bx by wx wy) to Rec.709/D65.

    Parameters
    ----------
    file : Path
        The file the pixels came from, for messages.
    image : ndarray, shape (H, W, 3) or (H, W, 1), float32
        Linear values in the file's RGB space (a single channel is luminance, returned as it is).
    chromaticities : object
        The header's value: 8 numbers, CIE 1931 xy of the red, green and blue primaries and the white.
    what : str
        The header attribute's name, for messages (``"chromaticities"``, ``"PRIMARIES"``).

    Returns
    -------
    ndarray, float32
        ``image`` itself where the chromaticities are Rec.709/D65, else a converted copy (Bradford
        adaptation, :func:`terrell.colour.rgb_to_linear_srgb_matrix`).

    Raises
    ------
    InputError
        If the chromaticities are malformed, out of range or give no finite conversion, or the
        converted values overflow float32.
    """
    try:
        values = np.asarray(chromaticities, dtype=np.float64).reshape(4, 2)
    except (TypeError, ValueError):
        raise InputError(
            f"cannot read '{file}': malformed {what} {_shown(chromaticities)} (expected 8 numbers)"
        ) from None
    primaries, white = values[:3], values[3]
    if _is_rec709(primaries, white):
        return image
    try:
        if not np.all(np.abs(values) <= _MAX_CHROMATICITY):
            raise ValueError("chromaticities out of range")
        # A header's numbers can make the matrix overflow or lose every digit (near-collinear
        # primaries, a white at y ≈ 0): computed quietly, then judged.
        with np.errstate(all="ignore"):
            matrix = rgb_to_linear_srgb_matrix(primaries, white)
        if not np.all(np.isfinite(matrix)):
            raise ValueError("no finite conversion")
    except ValueError:
        raise InputError(f"cannot read '{file}': invalid {what} {tuple(values.ravel().tolist())!r}") from None
    if image.shape[2] == 1:
        # A single Y channel has no primaries to convert; it is luminance in any RGB space.
        return image
    # Matrix product in float32, pixel by pixel (rgb_out = M @ rgb_in), keeping memory at image size.
    with np.errstate(over="ignore", invalid="ignore"):
        converted = image @ matrix.T.astype(np.float32)
    if not np.all(np.isfinite(converted)):
        raise InputError(f"cannot read '{file}': its values overflow float32 once converted from its {what}")
    return converted


def _shown(value: object) -> str:
    """A header attribute's value for a message: its repr, cut short — or its type, where the repr
    itself fails (OpenEXR's repr of an attribute of unknown type decodes its bytes as UTF-8)."""
    try:
        text = repr(value)
    except Exception:  # noqa: BLE001 - any failure of a binding's repr
        return f"(a value of type {type(value).__name__})"
    return text if len(text) <= _SHOWN_CHARACTERS else text[: _SHOWN_CHARACTERS - 1] + "…"


def _is_rec709(primaries: NDArray[np.float64], white: NDArray[np.float64]) -> bool:
    """Whether chromaticities are Rec.709/D65 to within the storage precision of file headers."""
    return bool(
        np.allclose(primaries, REC709_PRIMARIES_XY, rtol=0.0, atol=_SAME_CHROMATICITY_ATOL)
        and np.allclose(white, D65_WHITE_XY, rtol=0.0, atol=_SAME_CHROMATICITY_ATOL)
    )
