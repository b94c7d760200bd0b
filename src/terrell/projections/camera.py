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

* ``perspective``: a pinhole. Its intrinsics (:func:`camera_intrinsics`) are the focal lengths
  f_x, f_y and the principal point (p_x, p_y), in pixels; the image point (x, y) is the ray
  q = (x − p_x, (p_y − y)·f_x/f_y, f_x), normalised (the pinhole model of Hartley & Zisserman,
  *Multiple View Geometry*, 2nd ed., §6.1, with image rows downwards and z forward). The ordinary view
  has a horizontal field of view ``fov``, square pixels and the principal point at the image centre:
  f_x = f_y = (W/2) / tan(fov/2), p = (W/2, H/2). An off-axis frustum (OpenXR's ``XrFovf``: the
  angles l, r, u, d of the left, right, top and bottom edges from the forward axis) spans the image
  with the tangent-plane edges tan l … tan r and tan u … tan d: f_x = W/(tan r − tan l),
  f_y = H/(tan u − tan d), p_x = −f_x tan l, p_y = f_y tan u, so that q ∝ (tan l + (x/W)(tan r − tan l),
  tan u − (y/H)(tan u − tan d), 1) (docs/design.md §2); its pixels need not be square.
* ``equirect``: the full sphere (docs/design.md §2 mapping), rotated by the camera orientation; ``fov`` is
  ignored.
* ``fisheye``: ``equidistant`` r = f·α (default) or ``equisolid`` r = 2f·sin(α/2), with α the angle
  from the forward axis and f chosen so that the horizontal field of view ``fov`` spans the width
  (fov up to 360°); pixels whose α would exceed 180° see nothing (background). Its pixels are square
  and its centre is the principal point of :func:`camera_intrinsics` (f_x = f_y = f).

The compiled functions take the intrinsics as one tuple ``camera`` = (f_x, f_y, p_x, p_y) (equirect
ignores it). For the ordinary view every floating-point operation is the one of the symmetric form
(x − W/2, H/2 − y, f): f_x/f_y is exactly 1, p exactly (W/2, H/2).
"""

from __future__ import annotations

import math

import numba
import numpy as np
from numpy.typing import NDArray

from terrell.jit import CALLABLE, INLINE
from terrell.options import (
    FISHEYE_MODELS,
    PROJECTION_CODES,
    PROJECTIONS,
    FisheyeModel,
    Projection,
    check_fov,
    check_frustum,
)
from terrell.options import fisheye_model as fisheye_model_option
from terrell.options import projection as projection_option
from terrell.projections.equirect import equirect_to_direction_scalar

__all__ = [
    "FISHEYE_MODELS",
    "PROJECTIONS",
    "FisheyeModel",
    "Projection",
    "Intrinsics",
    "camera_intrinsics",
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

#: A camera's intrinsics (f_x, f_y, p_x, p_y) in pixels: the focal lengths along the image's x and y
#: and the principal point, from the image's top-left corner (:func:`camera_intrinsics`).
Intrinsics = tuple[float, float, float, float]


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


def camera_intrinsics(
    projection: Projection,
    width: int,
    height: int,
    fov: float,
    fisheye_model: FisheyeModel = "equidistant",
    frustum: tuple[float, float, float, float] | None = None,
) -> Intrinsics:
    """The output camera's intrinsics (f_x, f_y, p_x, p_y) in pixels, as the compiled loops read them.

    Parameters
    ----------
    projection, fisheye_model
        The projection (:data:`PROJECTIONS`) and the fisheye's lens model.
    width, height : int
        The image's size in pixels.
    fov : float
        Horizontal field of view, radians (:func:`focal_length`); not used with a frustum or for equirect.
    frustum : (left, right, up, down), optional
        An off-axis perspective frustum, radians (:func:`terrell.options.check_frustum`, which takes
        them in degrees): the angles of the image's edges from the forward axis.

    Returns
    -------
    (f_x, f_y, p_x, p_y)
        Without a frustum: (f, f, W/2, H/2) with f = :func:`focal_length` (equirect: f = 1, unused).
        With one: f_x = W/(tan r − tan l), f_y = H/(tan u − tan d), p_x = −f_x tan l, p_y = f_y tan u.
    """
    if frustum is not None:
        check_frustum(projection, tuple(math.degrees(a) for a in frustum))
        tan_left, tan_right, tan_up, tan_down = (math.tan(a) for a in frustum)
        # The tangent plane z = 1 from tan l to tan r over the width, tan u down to tan d over the height.
        focal_x = width / (tan_right - tan_left)
        focal_y = height / (tan_up - tan_down)
        return focal_x, focal_y, -focal_x * tan_left, focal_y * tan_up
    focal = float(focal_length(projection, width, fov, fisheye_model))
    # The centre as the symmetric form computes it (0.5·W, 0.5·H): the same doubles, the same rays.
    return focal, focal, 0.5 * width, 0.5 * height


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
    frustum: tuple[float, float, float, float] | None = None,
) -> tuple[NDArray[np.float64], NDArray[np.bool_]]:
    """Camera-space unit rays of every pixel centre, and which pixels see anything.

    The map the renderer evaluates per pixel, compiled, over the whole image (``fov`` and ``frustum``,
    radians, as for :func:`camera_intrinsics`).

    Returns
    -------
    rays : ndarray, shape (height, width, 3)
    valid : ndarray of bool, shape (height, width)
    """
    code = projection_code(projection, fisheye_model)
    camera = camera_intrinsics(projection, width, height, fov, fisheye_model, frustum)
    rays = np.empty((height, width, 3))
    valid = np.empty((height, width), dtype=bool)
    _camera_rays_loop(code, width, height, camera, rays, valid)
    return rays, valid


@numba.njit(**CALLABLE)
def camera_ray_scalar(code, x, y, width, height, camera):
    """Camera-space unit ray through image point (x, y) of a ``width`` × ``height`` image with the
    intrinsics ``camera`` = (f_x, f_y, p_x, p_y) (:func:`camera_intrinsics`); returns (rx, ry, rz, valid)."""
    if code == _EQUIRECT:
        rx, ry, rz = equirect_to_direction_scalar(x, y, width, height)
        return rx, ry, rz, True
    focal, focal_y, centre_x, centre_y = camera
    # From the principal point; image rows run downwards.
    cx = x - centre_x
    cy = centre_y - y
    if code == _PERSPECTIVE:
        # q = (cx, cy·f_x/f_y, f_x): the tangent-plane point (cx/f_x, cy/f_y) times f_x.
        cy *= focal / focal_y
        inv = 1.0 / math.sqrt(cx * cx + cy * cy + focal * focal)
        return cx * inv, cy * inv, focal * inv, True
    # The fisheyes: square pixels (f_x = f_y = f), the radius from the centre.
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
def perspective_ray_differential_scalar(x, y, focal_x, y_scale, centre_x, centre_y):
    """:func:`camera_ray_differential_scalar` of the perspective projection, for inlining: the camera
    (f_x, f_y, p_x, p_y) given as f_x, ``y_scale`` = f_x/f_y (1 for square pixels), p_x and p_y, so
    that a loop divides once per image rather than once per sample.

    The render loop inlines this closed form and calls the general function for the others: a call
    returns its ten values through memory and makes the compiler save the loop's live registers,
    while inlining every projection would make the loop body too large to keep in registers.
    """
    cx = x - centre_x
    cy = (centre_y - y) * y_scale
    inv = 1.0 / math.sqrt(cx * cx + cy * cy + focal_x * focal_x)
    rx, ry, rz = cx * inv, cy * inv, focal_x * inv
    # r = q/|q| with q = (cx, cy, f_x): ∂r = (∂q − r (r·∂q))/|q|, ∂q/∂x = (1, 0, 0) and
    # ∂q/∂y = (0, −f_x/f_y, 0) (a row down is f_x/f_y of a column across, in q).
    inv_y = y_scale * inv
    return (
        rx,
        ry,
        rz,
        True,
        (1.0 - rx * rx) * inv,
        -ry * rx * inv,
        -rz * rx * inv,
        rx * ry * inv_y,
        (ry * ry - 1.0) * inv_y,
        rz * ry * inv_y,
    )


@numba.njit(**CALLABLE)
def camera_ray_differential_scalar(code, x, y, width, height, camera):
    """Camera-space unit ray through (x, y) and its derivatives along the image axes, per pixel.

    Returns ``(rx, ry, rz, valid, ax, ay, az, bx, by, bz)`` with a = ∂r/∂x and b = ∂r/∂y (x right,
    y down, in pixels): the renderer's pixel footprint before the orientation and the aberration.
    ``camera`` = (f_x, f_y, p_x, p_y) as for :func:`camera_ray_scalar`. Closed forms for perspective
    and equirect; a central difference for the fisheyes.
    """
    if code == _PERSPECTIVE:
        return perspective_ray_differential_scalar(x, y, camera[0], camera[0] / camera[1], camera[2], camera[3])
    if code == _EQUIRECT:
        longitude = 2.0 * math.pi * x / width - math.pi
        latitude = 0.5 * math.pi - math.pi * y / height
        cos_lat, sin_lat = math.cos(latitude), math.sin(latitude)
        cos_lon, sin_lon = math.cos(longitude), math.sin(longitude)
        # ∂λ/∂x = 2π/W and ∂φ/∂y = −π/H on r = (cos φ sin λ, sin φ, cos φ cos λ).
        s_lon = 2.0 * math.pi / width
        s_lat = -math.pi / height
        return (
            cos_lat * sin_lon,
            sin_lat,
            cos_lat * cos_lon,
            True,
            s_lon * cos_lat * cos_lon,
            0.0,
            -s_lon * cos_lat * sin_lon,
            -s_lat * sin_lat * sin_lon,
            s_lat * cos_lat,
            -s_lat * sin_lat * cos_lon,
        )
    rx, ry, rz, ok = camera_ray_scalar(code, x, y, width, height, camera)
    h = _FISHEYE_DIFFERENCE_STEP
    ax, ay, az = _one_axis_difference(code, x, y, width, height, camera, h, 0.0, rx, ry, rz)
    bx, by, bz = _one_axis_difference(code, x, y, width, height, camera, 0.0, h, rx, ry, rz)
    return rx, ry, rz, ok, ax, ay, az, bx, by, bz


@numba.njit(**CALLABLE)
def _camera_rays_loop(code, width, height, camera, rays, valid):
    for j in range(height):
        for i in range(width):
            rx, ry, rz, ok = camera_ray_scalar(code, i + 0.5, j + 0.5, width, height, camera)
            rays[j, i, 0] = rx
            rays[j, i, 1] = ry
            rays[j, i, 2] = rz
            valid[j, i] = ok


@numba.njit(**CALLABLE)
def _one_axis_difference(code, x, y, width, height, camera, hx, hy, rx, ry, rz):
    # Central difference; one-sided where a neighbour falls outside the image circle.
    fx, fy, fz, f_ok = camera_ray_scalar(code, x + hx, y + hy, width, height, camera)
    gx, gy, gz, g_ok = camera_ray_scalar(code, x - hx, y - hy, width, height, camera)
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
