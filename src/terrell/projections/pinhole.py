"""Pinhole cameras with radial lens distortion: world direction → image point (docs/design.md §2).

The camera model of rigs (:mod:`terrell.stitch.rig`) and cube faces: a camera with rotation R
(camera-to-world; its columns are the camera's axes in world coordinates) sees the world direction d
in camera space as l = Rᵀd, and maps it with the pinhole and OpenCV's two-term radial model

    x = l_x / l_z,   y = −l_y / l_z   (image rows run downwards),   r² = x² + y²,
    u = f·x·(1 + k1 r² + k2 r⁴) + c_x,   v = f·y·(1 + k1 r² + k2 r⁴) + c_y,

in terrell's pixel convention (continuous coordinates from the image corner, pixel centres at +0.5;
OpenCV's ``projectPoints`` gives u − 0.5, v − 0.5). Directions behind the camera have no image point,
nor do those beyond the radial model's turning point (d r_d / d r ≤ 0, where two rays would share a
pixel). With k1 = k2 = 0 and the principal point at the centre this is the exact inverse of terrell's
``perspective`` output projection (:mod:`terrell.projections.camera`).
"""

from __future__ import annotations

import numba

from terrell.jit import INLINE

__all__ = ["INTRINSICS_FIELDS", "pinhole_project_scalar"]

#: The columns of an intrinsics row, in the order :func:`pinhole_project_scalar` reads them.
INTRINSICS_FIELDS = ("focal_px", "cx", "cy", "k1", "k2", "width", "height")


@numba.njit(**INLINE)
def pinhole_project_scalar(rotation, intrinsics, dx, dy, dz):
    """Image point (u, v) in pixels of the world direction (dx, dy, dz), and whether it has one.

    ``rotation`` is the (3, 3) camera-to-world matrix, ``intrinsics`` a row of
    :data:`INTRINSICS_FIELDS`. True means in front of the camera and where the radial model is
    monotonic; the point may still lie outside the image.
    """
    # Camera space: l = Rᵀ d (the columns of R are the camera's axes in world coordinates).
    lx = rotation[0, 0] * dx + rotation[1, 0] * dy + rotation[2, 0] * dz
    ly = rotation[0, 1] * dx + rotation[1, 1] * dy + rotation[2, 1] * dz
    lz = rotation[0, 2] * dx + rotation[1, 2] * dy + rotation[2, 2] * dz
    if lz <= 0.0:
        return 0.0, 0.0, False
    # Pinhole, image rows running downwards.
    x = lx / lz
    y = -ly / lz
    r2 = x * x + y * y
    k1 = intrinsics[3]
    k2 = intrinsics[4]
    # Beyond the turning point of r·(1 + k1 r² + k2 r⁴) the model maps two rays to one pixel.
    if 1.0 + r2 * (3.0 * k1 + 5.0 * k2 * r2) <= 0.0:
        return 0.0, 0.0, False
    radial = 1.0 + r2 * (k1 + k2 * r2)
    focal = intrinsics[0]
    return focal * x * radial + intrinsics[1], focal * y * radial + intrinsics[2], True
