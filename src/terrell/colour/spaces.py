"""RGB colour spaces: RGB ↔ CIE XYZ matrices, Bradford white adaptation, luminance (docs/design.md §4).

The working space of terrell is linear Rec.709/sRGB (primaries and D65 white of IEC 61966-2-1 and
ITU-R BT.709). The matrices between it and CIE 1931 XYZ are derived once here, at import, from the
primaries' chromaticities and the white point (the standard "normalised primary matrix" derivation of
SMPTE RP 177), and every module uses these same two float64 matrices, so XYZ → RGB is one fixed
matrix everywhere.

Images in other RGB spaces (an EXR ``chromaticities`` attribute, a Radiance ``PRIMARIES=`` line) are
brought to linear sRGB with :func:`rgb_to_linear_srgb_matrix`, which chromatically adapts their white
to D65 with the Bradford transform when the whites differ.

References
----------
- IEC 61966-2-1:1999, *Default RGB colour space — sRGB* (primaries, D65 white, the 4-decimal matrices).
- ITU-R BT.709-6, *Parameter values for the HDTV standards* (same primaries and white).
- SMPTE RP 177-1993, *Derivation of Basic Television Color Equations* (the normalised primary matrix).
- K. M. Lam, *Metamerism and Colour Constancy*, PhD thesis, University of Bradford (1985), and
  G. D. Finlayson & S. Süsstrunk, "Spectral sharpening and the Bradford transform", Proc. CIS 2000
  (the Bradford cone-response matrix).
- B. Lindbloom, "Chromatic Adaptation", http://www.brucelindbloom.com/Eqn_ChromAdapt.html (the
  von Kries-type construction M⁻¹ · diag(ρ_d/ρ_s) · M used here).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

__all__ = [
    "D65_WHITE_XY",
    "REC709_PRIMARIES_XY",
    "LINEAR_SRGB_TO_XYZ",
    "XYZ_TO_LINEAR_SRGB",
    "BRADFORD_MATRIX",
    "rgb_to_xyz_matrix",
    "bradford_adaptation",
    "rgb_to_linear_srgb_matrix",
    "luminance",
]


def rgb_to_xyz_matrix(primaries_xy: ArrayLike, white_xy: ArrayLike) -> NDArray[np.float64]:
    """Normalised primary matrix: linear RGB → CIE XYZ for given primaries and white point.

    The matrix maps RGB = (1, 1, 1) to the white point's XYZ with luminance Y = 1 (SMPTE RP 177).

    Parameters
    ----------
    primaries_xy : array_like, shape (3, 2)
        CIE 1931 xy chromaticities of the red, green and blue primaries, one row each (dimensionless).
        Primaries outside the spectral locus (such as ACES AP0's blue, y < 0) are allowed.
    white_xy : array_like, shape (2,)
        CIE 1931 xy chromaticity of the white point; y must be > 0.

    Returns
    -------
    ndarray, shape (3, 3), float64
        M with XYZ = M @ rgb for column vectors (XYZ relative, white Y = 1).

    Raises
    ------
    ValueError
        If a shape is wrong, a value is not finite, the white's y is not positive or the primaries
        are collinear in xy (no RGB space spans them).
    """
    primaries = _as_xy(primaries_xy, (3, 2), "primaries_xy")
    white = _as_xy(white_xy, (2,), "white_xy")
    if white[1] <= 0.0:
        raise ValueError(f"white_xy must have y > 0, got {tuple(white.tolist())!r}")
    # Columns are the primaries' (x, y, z = 1 − x − y); scaling a column by any factor keeps its
    # chromaticity, so no division by a primary's y is needed (AP0's blue has y < 0).
    columns = np.vstack([primaries[:, 0], primaries[:, 1], 1.0 - primaries[:, 0] - primaries[:, 1]])
    if abs(np.linalg.det(columns)) < 1e-12:
        raise ValueError(f"primaries_xy must not be collinear in xy, got {primaries.tolist()!r}")
    # The white's XYZ with Y = 1; the per-primary scales S solve columns @ S = white_XYZ, so that
    # RGB (1, 1, 1) lands exactly on the white.
    white_xyz = _xy_to_xyz(white)
    scales = np.linalg.solve(columns, white_xyz)
    return columns * scales[np.newaxis, :]


def bradford_adaptation(src_white_xy: ArrayLike, dst_white_xy: ArrayLike) -> NDArray[np.float64]:
    """Bradford chromatic adaptation matrix in XYZ, from one white point to another.

    Parameters
    ----------
    src_white_xy, dst_white_xy : array_like, shape (2,)
        CIE 1931 xy chromaticities of the source and destination whites (y > 0).

    Returns
    -------
    ndarray, shape (3, 3), float64
        A with XYZ_dst = A @ XYZ_src; it maps the source white (Y = 1) to the destination white (Y = 1)
        and is the identity when the whites are equal.

    Raises
    ------
    ValueError
        If a white is not a finite (x, y) pair with y > 0.
    """
    src = _as_xy(src_white_xy, (2,), "src_white_xy")
    dst = _as_xy(dst_white_xy, (2,), "dst_white_xy")
    for name, white in (("src_white_xy", src), ("dst_white_xy", dst)):
        if white[1] <= 0.0:
            raise ValueError(f"{name} must have y > 0, got {tuple(white.tolist())!r}")
    # von Kries scaling in the Bradford "sharpened cone" space: scale each response by the ratio of
    # the whites' responses, then go back to XYZ.
    src_lms = BRADFORD_MATRIX @ _xy_to_xyz(src)
    dst_lms = BRADFORD_MATRIX @ _xy_to_xyz(dst)
    return _BRADFORD_INVERSE @ np.diag(dst_lms / src_lms) @ BRADFORD_MATRIX


def rgb_to_linear_srgb_matrix(primaries_xy: ArrayLike, white_xy: ArrayLike) -> NDArray[np.float64]:
    """Matrix taking linear RGB with given chromaticities to linear sRGB (Rec.709, D65).

    RGB → XYZ with the space's own white, Bradford adaptation to D65 if the white differs, then the
    fixed :data:`XYZ_TO_LINEAR_SRGB`. So the source white (1, 1, 1) becomes sRGB white (1, 1, 1).

    Parameters
    ----------
    primaries_xy : array_like, shape (3, 2)
        CIE 1931 xy chromaticities of the source red, green and blue primaries (e.g. from an EXR
        ``chromaticities`` attribute).
    white_xy : array_like, shape (2,)
        CIE 1931 xy chromaticity of the source white point.

    Returns
    -------
    ndarray, shape (3, 3), float64
        M with rgb_srgb = M @ rgb_source for column vectors (apply to an image as ``image @ M.T``).

    Raises
    ------
    ValueError
        As :func:`rgb_to_xyz_matrix`.
    """
    to_xyz = rgb_to_xyz_matrix(primaries_xy, white_xy)
    white = _as_xy(white_xy, (2,), "white_xy")
    # Skip the adaptation for a D65 source: it would be the identity up to rounding anyway.
    if not np.allclose(white, D65_WHITE_XY, rtol=0.0, atol=_SAME_WHITE_ATOL):
        to_xyz = bradford_adaptation(white, D65_WHITE_XY) @ to_xyz
    return XYZ_TO_LINEAR_SRGB @ to_xyz


def luminance(rgb: ArrayLike) -> NDArray[np.floating]:
    """Relative luminance Y of linear sRGB values (the Y row of :data:`LINEAR_SRGB_TO_XYZ`).

    Parameters
    ----------
    rgb : array_like, shape (..., 3)
        Linear Rec.709/sRGB values (relative radiance, white = 1); not sRGB-encoded.

    Returns
    -------
    ndarray, shape (...)
        Y with the same units as the input (white (1, 1, 1) → 1). float32 input stays float32 (to keep
        image-sized temporaries small); any other input is computed in float64.

    Raises
    ------
    ValueError
        If the last axis does not have length 3.
    TypeError
        If the values are not real numbers.
    """
    values = np.asarray(rgb)
    if values.ndim == 0 or values.shape[-1] != 3:
        raise ValueError(f"rgb must have shape (..., 3), got shape {values.shape}")
    if values.dtype.kind not in "biuf":
        raise TypeError(f"rgb must hold real numbers, got dtype {values.dtype}")
    dtype = np.float32 if values.dtype == np.float32 else np.float64
    return values.astype(dtype, copy=False) @ LINEAR_SRGB_TO_XYZ[1].astype(dtype)


# --- private helpers and the fixed constants -------------------------------------------------------

#: Whites closer than this in x and y count as the same (EXR stores chromaticities as float32,
#: so 0.3127 arrives as 0.31270000338…; real whites differ by 1e-3 or more).
_SAME_WHITE_ATOL = 1e-6


def _as_xy(values: ArrayLike, shape: tuple[int, ...], name: str) -> NDArray[np.float64]:
    """Chromaticities as a finite float64 array of the given shape, or a ValueError naming them."""
    try:
        array = np.asarray(values, dtype=np.float64)
    except (TypeError, ValueError) as error:
        raise ValueError(f"{name} must be numbers of shape {shape}, got {values!r}") from error
    if array.shape != shape:
        raise ValueError(f"{name} must have shape {shape}, got shape {array.shape}")
    if not np.all(np.isfinite(array)):
        raise ValueError(f"{name} must be finite, got {array.tolist()!r}")
    return array


def _xy_to_xyz(white: NDArray[np.float64]) -> NDArray[np.float64]:
    """xy chromaticity → XYZ with Y = 1."""
    x, y = white
    return np.array([x / y, 1.0, (1.0 - x - y) / y])


def _frozen(values: ArrayLike) -> NDArray[np.float64]:
    """A read-only float64 copy, so that a module-level constant cannot be changed by accident."""
    array = np.array(values, dtype=np.float64)
    array.flags.writeable = False
    return array


#: CIE 1931 xy of the Rec.709/sRGB primaries, rows red, green, blue (IEC 61966-2-1, ITU-R BT.709).
REC709_PRIMARIES_XY = _frozen([[0.64, 0.33], [0.30, 0.60], [0.15, 0.06]])

#: CIE 1931 xy of the D65 white as IEC 61966-2-1 specifies it (4 decimals).
D65_WHITE_XY = _frozen([0.3127, 0.3290])

#: Bradford cone-response matrix (Lam 1985), XYZ → sharpened "LMS".
BRADFORD_MATRIX = _frozen(
    [
        [0.8951, 0.2664, -0.1614],
        [-0.7502, 1.7135, 0.0367],
        [0.0389, -0.0685, 1.0296],
    ]
)
_BRADFORD_INVERSE = _frozen(np.linalg.inv(BRADFORD_MATRIX))

#: Linear sRGB → CIE XYZ (D65, white Y = 1), derived from the primaries and white above. Rounded to 4
#: decimals it is the matrix printed in IEC 61966-2-1 (first row 0.4124 0.3576 0.1805).
LINEAR_SRGB_TO_XYZ = _frozen(rgb_to_xyz_matrix(REC709_PRIMARIES_XY, D65_WHITE_XY))

#: CIE XYZ (D65) → linear sRGB: the exact inverse of :data:`LINEAR_SRGB_TO_XYZ` (IEC 61966-2-1 prints
#: the inverse of its rounded matrix, 3.2406 −1.5372 −0.4986…, which differs in the 4th decimal).
XYZ_TO_LINEAR_SRGB = _frozen(np.linalg.inv(LINEAR_SRGB_TO_XYZ))
