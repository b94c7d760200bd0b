"""Camera orientation and output projections (docs/design.md §1–2).

Camera space: x right, y up, z forward; image rows run downwards (image y = −camera y); the centre
of pixel (i, j) is at (i + 0.5, j + 0.5).

Orientation: yaw ψ about +y (positive turns right, towards +x), pitch θ (positive looks up) and roll
ρ about the viewing axis. The camera-to-world rotation is

    R(ψ, θ, ρ) = R_y(ψ) · R_x(−θ) · R_z(−ρ),

so the forward ray is R·(0, 0, 1) = (cos θ sin ψ, sin θ, cos θ cos ψ). **Roll sign**: positive roll
turns the camera clockwise about its forward axis as the photographer sees it — the camera's up
vector tilts towards its right (at ψ = θ = 0, ρ = +90° the camera's up is world +x), so the scene in
the image turns anticlockwise. This is the one place that defines it; ``tests/projections`` checks it.

Output projections, each a map pixel → camera-space ray:

* ``perspective``: pinhole, horizontal field of view ``fov``, square pixels, principal point at the
  image centre; focal length f = (W/2) / tan(fov/2) in pixels.
* ``equirect``: the full sphere (docs/design.md §2 mapping), rotated by the camera orientation; ``fov`` is
  ignored.
* ``fisheye``: ``equidistant`` r = f·α (default) or ``equisolid`` r = 2f·sin(α/2), with α the angle
  from the forward axis and f chosen so that the horizontal field of view ``fov`` spans the width
  (fov up to 360°); pixels whose α would exceed 180° see nothing (background).
"""

from __future__ import annotations

import math

import numba
import numpy as np
from numpy.typing import NDArray

from terrell.jit import INLINE
from terrell.options import FISHEYE_MODELS, PROJECTION_CODES, PROJECTIONS, FisheyeModel, Projection, check_fov
from terrell.options import fisheye_model as fisheye_model_option
from terrell.options import projection as projection_option
from terrell.projections.equirect import equirect_to_direction_scalar

__all__ = [
    "FISHEYE_MODELS",
    "PROJECTIONS",
    "FisheyeModel",
    "Projection",
    "camera_rays",
    "focal_length",
    "forward_vector",
    "orientation_matrix",
    "orientation_angles",
    "projection_code",
    "camera_ray_scalar",
    "camera_ray_differential_scalar",
    "perspective_ray_differential_scalar",
    "PERSPECTIVE_CODE",
]

#: Integer codes of the projections inside compiled loops (terrell.options.PROJECTION_CODES).
_PERSPECTIVE, _EQUIRECT, _FISHEYE_EQUIDISTANT, _FISHEYE_EQUISOLID = (
    PROJECTION_CODES[name] for name in ("perspective", "equirect", "fisheye-equidistant", "fisheye-equisolid")
)
#: The perspective code, for loops that inline its closed form and call for the others.
PERSPECTIVE_CODE = _PERSPECTIVE


def orientation_matrix(yaw: float, pitch: float, roll: float = 0.0) -> NDArray[np.float64]:
    """Camera-to-world rotation R_y(yaw)·R_x(−pitch)·R_z(−roll); angles in radians.

    Columns are the camera's right, up and forward vectors in world coordinates.
    """
    for name, value in (("yaw", yaw), ("pitch", pitch), ("roll", roll)):
        if not math.isfinite(value):
            raise ValueError(f"{name} must be a finite angle in radians, got {value!r}")
    cy, sy = math.cos(yaw), math.sin(yaw)
    # R_x(−θ): a positive pitch turns +z towards +y.
    cp, sp = math.cos(-pitch), math.sin(-pitch)
    # R_z(−ρ): a positive roll turns the camera's up vector towards its right (+x).
    cr, sr = math.cos(-roll), math.sin(-roll)
    r_y = np.array([[cy, 0.0, sy], [0.0, 1.0, 0.0], [-sy, 0.0, cy]])
    r_x = np.array([[1.0, 0.0, 0.0], [0.0, cp, -sp], [0.0, sp, cp]])
    r_z = np.array([[cr, -sr, 0.0], [sr, cr, 0.0], [0.0, 0.0, 1.0]])
    return r_y @ r_x @ r_z


def orientation_angles(rotation: NDArray[np.float64]) -> tuple[float, float, float]:
    """(yaw, pitch, roll) in radians of a camera-to-world rotation: the inverse of
    :func:`orientation_matrix` (yaw in (−π, π], pitch in [−π/2, π/2], roll in (−π, π]; looking
    straight up or down, where yaw and roll turn about the same axis, yaw is taken as 0)."""
    rotation = np.asarray(rotation, dtype=np.float64)
    if rotation.shape != (3, 3) or not np.all(np.isfinite(rotation)):
        raise ValueError(f"rotation must be a finite (3, 3) matrix, got shape {rotation.shape}")
    forward = rotation[:, 2]
    # Straight up or down the yaw is undefined; atan2(0, 0) = 0 picks yaw 0.
    yaw = math.atan2(forward[0], forward[2]) if math.hypot(forward[0], forward[2]) > 1e-15 else 0.0
    pitch = math.asin(max(-1.0, min(1.0, forward[1])))
    # Undo yaw and pitch; what is left is the roll about the forward axis.
    rest = orientation_matrix(yaw, pitch, 0.0).T @ rotation
    roll = math.atan2(rest[0, 1], rest[0, 0])
    return yaw, pitch, roll


def forward_vector(yaw: float, pitch: float) -> NDArray[np.float64]:
    """Unit view direction (cos θ sin ψ, sin θ, cos θ cos ψ) of yaw ψ and pitch θ (radians)."""
    return np.array([math.cos(pitch) * math.sin(yaw), math.sin(pitch), math.cos(pitch) * math.cos(yaw)])


def focal_length(projection: Projection, width: int, fov: float, fisheye_model: FisheyeModel = "equidistant") -> float:
    """Focal length in pixels for a horizontal field of view ``fov`` (radians) over ``width`` pixels."""
    if projection == "perspective":
        check_fov(projection, math.degrees(fov))
        return 0.5 * width / math.tan(0.5 * fov)
    if projection == "fisheye":
        check_fov(projection, math.degrees(fov))
        if fisheye_model == "equidistant":
            return 0.5 * width / (0.5 * fov)
        return 0.5 * width / (2.0 * math.sin(0.25 * fov))
    return 1.0  # equirect: unused


def projection_code(projection: Projection, fisheye_model: FisheyeModel = "equidistant") -> int:
    """Integer code of a projection for the compiled loop; validates the names."""
    projection_option.check(projection)
    fisheye_model_option.check(fisheye_model)
    return PROJECTION_CODES[f"fisheye-{fisheye_model}" if projection == "fisheye" else projection]


def camera_rays(
    projection: Projection,
    width: int,
    height: int,
    fov: float,
    fisheye_model: FisheyeModel = "equidistant",
) -> tuple[NDArray[np.float64], NDArray[np.bool_]]:
    """Camera-space unit rays of every pixel centre, and which pixels see anything.

    A reference implementation in numpy (the renderer evaluates the same map per pixel, compiled).

    Returns
    -------
    rays : ndarray, shape (height, width, 3)
    valid : ndarray of bool, shape (height, width)
    """
    code = projection_code(projection, fisheye_model)
    f = focal_length(projection, width, fov, fisheye_model)
    rays = np.empty((height, width, 3))
    valid = np.empty((height, width), dtype=bool)
    _camera_rays_loop(code, width, height, f, rays, valid)
    return rays, valid


@numba.njit(cache=True, error_model="numpy")
def camera_ray_scalar(code, x, y, width, height, focal):
    """Camera-space unit ray through image point (x, y); returns (rx, ry, rz, valid)."""
    if code == _EQUIRECT:
        rx, ry, rz = equirect_to_direction_scalar(x, y, width, height)
        return rx, ry, rz, True
    cx = x - 0.5 * width
    cy = 0.5 * height - y  # image rows run downwards
    if code == _PERSPECTIVE:
        inv = 1.0 / math.sqrt(cx * cx + cy * cy + focal * focal)
        return cx * inv, cy * inv, focal * inv, True
    r = math.sqrt(cx * cx + cy * cy)
    if code == _FISHEYE_EQUIDISTANT:
        alpha = r / focal
    else:
        s = r / (2.0 * focal)
        if s > 1.0:
            return 0.0, 0.0, 1.0, False
        alpha = 2.0 * math.asin(s)
    if alpha > math.pi:
        return 0.0, 0.0, 1.0, False
    if r == 0.0:
        return 0.0, 0.0, 1.0, True
    s_alpha = math.sin(alpha) / r
    return cx * s_alpha, cy * s_alpha, math.cos(alpha), True


#: Step (pixels) of the central difference that differentiates the fisheye rays, which have no
#: simple closed-form derivative: small against a pixel, large against rounding (error ~ε/step).
_FISHEYE_DIFFERENCE_STEP = 1e-3


@numba.njit(**INLINE)
def perspective_ray_differential_scalar(x, y, width, height, focal):
    """:func:`camera_ray_differential_scalar` of the perspective projection, for inlining.

    The render loop inlines this closed form and calls the general function for the others: a call
    returns its ten values through memory and makes the compiler save the loop's live registers,
    while inlining every projection would make the loop body too large to keep in registers.
    """
    cx = x - 0.5 * width
    cy = 0.5 * height - y
    inv = 1.0 / math.sqrt(cx * cx + cy * cy + focal * focal)
    rx, ry, rz = cx * inv, cy * inv, focal * inv
    # r = q/|q| with q = (cx, cy, f): ∂r = (∂q − r (r·∂q))/|q|, ∂q/∂x = (1, 0, 0), ∂q/∂y = (0, −1, 0).
    return (rx, ry, rz, True,
            (1.0 - rx * rx) * inv, -ry * rx * inv, -rz * rx * inv,
            rx * ry * inv, (ry * ry - 1.0) * inv, rz * ry * inv)


@numba.njit(cache=True, error_model="numpy")
def camera_ray_differential_scalar(code, x, y, width, height, focal):
    """Camera-space unit ray through (x, y) and its derivatives along the image axes, per pixel.

    Returns ``(rx, ry, rz, valid, ax, ay, az, bx, by, bz)`` with a = ∂r/∂x and b = ∂r/∂y (x right,
    y down, in pixels): the renderer's pixel footprint before the orientation and the aberration.
    Closed forms for perspective and equirect; a central difference for the fisheyes.
    """
    if code == _PERSPECTIVE:
        return perspective_ray_differential_scalar(x, y, width, height, focal)
    if code == _EQUIRECT:
        longitude = 2.0 * math.pi * x / width - math.pi
        latitude = 0.5 * math.pi - math.pi * y / height
        cos_lat, sin_lat = math.cos(latitude), math.sin(latitude)
        cos_lon, sin_lon = math.cos(longitude), math.sin(longitude)
        # ∂λ/∂x = 2π/W and ∂φ/∂y = −π/H on r = (cos φ sin λ, sin φ, cos φ cos λ).
        s_lon = 2.0 * math.pi / width
        s_lat = -math.pi / height
        return (cos_lat * sin_lon, sin_lat, cos_lat * cos_lon, True,
                s_lon * cos_lat * cos_lon, 0.0, -s_lon * cos_lat * sin_lon,
                -s_lat * sin_lat * sin_lon, s_lat * cos_lat, -s_lat * sin_lat * cos_lon)
    rx, ry, rz, ok = camera_ray_scalar(code, x, y, width, height, focal)
    h = _FISHEYE_DIFFERENCE_STEP
    ax, ay, az = _one_axis_difference(code, x, y, width, height, focal, h, 0.0, rx, ry, rz)
    bx, by, bz = _one_axis_difference(code, x, y, width, height, focal, 0.0, h, rx, ry, rz)
    return rx, ry, rz, ok, ax, ay, az, bx, by, bz


@numba.njit(cache=True, error_model="numpy")
def _camera_rays_loop(code, width, height, focal, rays, valid):
    for j in range(height):
        for i in range(width):
            rx, ry, rz, ok = camera_ray_scalar(code, i + 0.5, j + 0.5, width, height, focal)
            rays[j, i, 0] = rx
            rays[j, i, 1] = ry
            rays[j, i, 2] = rz
            valid[j, i] = ok


@numba.njit(cache=True, error_model="numpy")
def _one_axis_difference(code, x, y, width, height, focal, hx, hy, rx, ry, rz):
    # Central difference; one-sided where a neighbour falls outside the image circle.
    fx, fy, fz, f_ok = camera_ray_scalar(code, x + hx, y + hy, width, height, focal)
    gx, gy, gz, g_ok = camera_ray_scalar(code, x - hx, y - hy, width, height, focal)
    span = 2.0 * (hx + hy)
    if not f_ok:
        fx, fy, fz = rx, ry, rz
        span -= hx + hy
    if not g_ok:
        gx, gy, gz = rx, ry, rz
        span -= hx + hy
    if span <= 0.0:
        return 0.0, 0.0, 0.0
    return (fx - gx) / span, (fy - gy) / span, (fz - gz) / span
