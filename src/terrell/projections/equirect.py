"""Equirectangular (longitude/latitude) panoramas: pixel ↔ view direction (docs/design.md §2).

A W×H panorama (W = 2H) has pixel centres at (u + 0.5, v + 0.5); the pixel coordinate (x, y) maps to
longitude λ = 2π x/W − π and latitude φ = π/2 − π y/H, and to the view direction
d = (cos φ sin λ, sin φ, cos φ cos λ). The centre column looks along +z (yaw 0), the top row at the
zenith (+y); longitude wraps at the left/right edges.
"""

from __future__ import annotations

import math

import numba
import numpy as np
from numpy.typing import ArrayLike, NDArray

from terrell.jit import CALLABLE, INLINE

__all__ = [
    "direction_to_equirect",
    "equirect_to_direction",
    "direction_to_equirect_scalar",
    "equirect_to_direction_scalar",
    "equirect_differential_scalar",
    "atan2_scalar",
]


def equirect_to_direction(x: ArrayLike, y: ArrayLike, width: int, height: int) -> NDArray[np.float64]:
    """View directions of continuous pixel coordinates in a ``width``×``height`` equirect image.

    Parameters
    ----------
    x, y : array_like
        Pixel coordinates (the centre of pixel (u, v) is (u + 0.5, v + 0.5)); they broadcast.
    width, height : int
        Image size in pixels (positive).

    Returns
    -------
    ndarray, shape (..., 3)
        Unit view directions.
    """
    _check_size(width, height)
    longitude = 2.0 * np.pi * np.asarray(x, dtype=np.float64) / width - np.pi
    latitude = 0.5 * np.pi - np.pi * np.asarray(y, dtype=np.float64) / height
    longitude, latitude = np.broadcast_arrays(longitude, latitude)
    cos_lat = np.cos(latitude)
    return np.stack([cos_lat * np.sin(longitude), np.sin(latitude), cos_lat * np.cos(longitude)], axis=-1)


def direction_to_equirect(
    direction: ArrayLike, width: int, height: int
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Continuous pixel coordinates (x, y) of view directions in a ``width``×``height`` equirect image.

    ``x`` lies in [0, width) (longitude wrapped), ``y`` in [0, height].
    """
    _check_size(width, height)
    d = np.asarray(direction, dtype=np.float64)
    if d.ndim == 0 or d.shape[-1] != 3:
        raise ValueError(f"direction must have shape (..., 3), got {d.shape}")
    norm = np.linalg.norm(d, axis=-1)
    longitude = np.arctan2(d[..., 0], d[..., 2])
    latitude = np.arcsin(np.clip(d[..., 1] / norm, -1.0, 1.0))
    x = np.mod((longitude + np.pi) / (2.0 * np.pi) * width, width)
    y = (0.5 * np.pi - latitude) / np.pi * height
    return x, y


@numba.njit(**CALLABLE)
def equirect_to_direction_scalar(x, y, width, height):
    """Compiled twin of :func:`equirect_to_direction` for one pixel coordinate."""
    longitude = 2.0 * math.pi * x / width - math.pi
    latitude = 0.5 * math.pi - math.pi * y / height
    cos_lat = math.cos(latitude)
    return cos_lat * math.sin(longitude), math.sin(latitude), cos_lat * math.cos(longitude)


@numba.njit(**INLINE)
def equirect_differential_scalar(x, y, width, height):
    """View direction d of the pixel coordinate (x, y), and its changes ∂d/∂x and ∂d/∂y per pixel.

    Returns nine numbers: d, then ∂d/∂x = (2π/W)·∂d/∂λ (one pixel east along the ring) and
    ∂d/∂y = −(π/H)·∂d/∂φ (one pixel south). d + ∂d/∂x and d + ∂d/∂y bound the pixel's extent on the
    sphere, for measuring its footprint in another image.
    """
    step_longitude = 2.0 * math.pi / width
    step_latitude = math.pi / height
    longitude = step_longitude * x - math.pi
    latitude = 0.5 * math.pi - step_latitude * y
    sin_lat = math.sin(latitude)
    cos_lat = math.cos(latitude)
    sin_lon = math.sin(longitude)
    cos_lon = math.cos(longitude)
    return (
        cos_lat * sin_lon, sin_lat, cos_lat * cos_lon,
        step_longitude * cos_lat * cos_lon, 0.0, -step_longitude * cos_lat * sin_lon,
        step_latitude * sin_lat * sin_lon, -step_latitude * cos_lat, step_latitude * sin_lat * cos_lon,
    )  # fmt: skip


#: Cephes' rational approximation of atan on [0, tan(π/8)] (S. L. Moshier, Cephes Math Library,
#: atan.c): atan(t) ≈ t + t·z·P(z)/Q(z) with z = t², peak relative error 1.8e-16 there.
_ATAN_P = (
    -8.750608600031904122785e-1,
    -1.615753718733365076637e1,
    -7.500855792314704667340e1,
    -1.228866684490136173410e2,
    -6.485021904942025371773e1,
)
_ATAN_Q = (
    2.485846490142306297962e1,
    1.650270098316988542046e2,
    4.328810604912902668951e2,
    4.853903996359136964868e2,
    1.945506571482613964425e2,
)
#: tan(π/8): above it the argument is moved down by π/4 (atan t = π/4 + atan((t−1)/(t+1))).
_TAN_PI_8 = 0.41421356237309504880
#: The part of π/4 that the double nearest to it misses (Cephes' MOREBITS / 2).
_PI_4_LOW = 3.061616997868382943065e-17


@numba.njit(**INLINE)
def atan2_scalar(y, x):
    """atan2(y, x) within 2 ulp of libm's, about twice as fast in the render loop.

    The render loop spends about a tenth of its time in libm's correctly rounded atan2 (one call per
    sample); a rational approximation after reducing to an octant is as exact as the loop needs
    (angles within 4.5e-16 rad: 1e-12 texels of an 8192-wide panorama). Signs, zeros and the
    ±π edge follow libm (``tests/projections`` compares them).
    """
    ay = abs(y)
    ax = abs(x)
    # Reduce to t = smaller/larger in [0, 1]: the angle to the nearer axis. Written as selects, not
    # branches, so that loops over rows of directions vectorise (the render loop's row pass).
    swapped = ay > ax
    num = min(ax, ay)
    den = max(ax, ay)
    # Above tan(π/8), one division for both steps: (t − 1)/(t + 1) = (num − den)/(num + den). Both zero
    # (den = 0): t = 0/1, and the signs below give libm's ±0 and ±π.
    big = num > _TAN_PI_8 * den
    t = (num - den if big else num) / (num + den if big else (den if den > 0.0 else 1.0))
    base = 0.25 * math.pi if big else 0.0
    low = _PI_4_LOW if big else 0.0
    z = t * t
    p = (((_ATAN_P[0] * z + _ATAN_P[1]) * z + _ATAN_P[2]) * z + _ATAN_P[3]) * z + _ATAN_P[4]
    q = ((((z + _ATAN_Q[0]) * z + _ATAN_Q[1]) * z + _ATAN_Q[2]) * z + _ATAN_Q[3]) * z + _ATAN_Q[4]
    angle = base + (t * (z * p / q) + t + low)
    # Undo the reduction: the nearer axis was y's (swapped), then x's sign mirrors (its sign bit: −0
    # mirrors too, as libm's atan2(±0, −0) = ±π), y's sign last.
    angle = 0.5 * math.pi - angle if swapped else angle
    angle = math.pi - angle if math.copysign(1.0, x) < 0.0 else angle
    return math.copysign(angle, y)


@numba.njit(**INLINE)
def direction_to_equirect_scalar(dx, dy, dz, width, height):
    """Compiled twin of :func:`direction_to_equirect` for one unit direction; x unwrapped in [0, W]."""
    longitude = atan2_scalar(dx, dz)
    s = dy
    if s > 1.0:
        s = 1.0
    elif s < -1.0:
        s = -1.0
    latitude = math.asin(s)
    x = (longitude + math.pi) * (width / (2.0 * math.pi))
    y = (0.5 * math.pi - latitude) * (height / math.pi)
    return x, y


def _check_size(width: int, height: int) -> None:
    if int(width) != width or int(height) != height or width <= 0 or height <= 0:
        raise ValueError(f"image size must be positive integers, got {width}x{height}")
