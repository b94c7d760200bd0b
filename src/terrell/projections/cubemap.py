"""Cube maps: the faces' convention, and which face sees a direction (docs/design.md §2).

The resampling of six faces into an equirect panorama is :func:`terrell.stitch.cube_faces_to_equirect`
(a cube map is a rig of six 90° cameras, sampled by :mod:`terrell.sampling`).

Face convention: the OpenGL / three.js order ``posx, negx, posy, negy, posz, negz``. Each face is
exactly what a 90° perspective camera of this package sees (x right, y up, image rows downwards):

===== ============ ============ ==================================
face  looks along  yaw, pitch   image right / image down
===== ============ ============ ==================================
posx  +x (right)   90°, 0°      −z / −y
negx  −x (left)    −90°, 0°     +z / −y
posy  +y (up)      0°, 90°      +x / +z
negy  −y (down)    0°, −90°     +x / −z
posz  +z (front)   0°, 0°       +x / −y
negz  −z (back)    180°, 0°     −x / −y
===== ============ ============ ==================================

which matches the OpenGL cube-map lookup rules (e.g. posx: s = −z, t = −y). The summit faces in
``tests/data/cube-summit`` (Pannellum's) come in the order front, right, back, left, up, down:
:func:`reorder_cube_faces` with ``order="pannellum"`` converts them.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Literal, get_args

import numba
import numpy as np
from numpy.typing import NDArray

from terrell.jit import INLINE
from terrell.projections.camera import orientation_matrix

__all__ = [
    "CUBE_FACE_ORDER",
    "CUBE_FACE_VIEWS_DEG",
    "CubeFaceOrder",
    "cube_face_rotations",
    "cube_face_scalar",
    "reorder_cube_faces",
]

CubeFaceOrder = Literal["gl", "pannellum"]
CUBE_FACE_ORDERS: tuple[str, ...] = get_args(CubeFaceOrder)

#: The canonical face order (OpenGL / three.js).
CUBE_FACE_ORDER: tuple[str, ...] = ("posx", "negx", "posy", "negy", "posz", "negz")

#: (yaw, pitch) in degrees of the 90° camera that sees each face, in :data:`CUBE_FACE_ORDER`.
CUBE_FACE_VIEWS_DEG: tuple[tuple[float, float], ...] = (
    (90.0, 0.0),
    (-90.0, 0.0),
    (0.0, 90.0),
    (0.0, -90.0),
    (0.0, 0.0),
    (180.0, 0.0),
)

#: Index into the canonical order of each face of the Pannellum order (front, right, back, left, up, down).
_PANNELLUM_TO_GL = (4, 0, 5, 1, 2, 3)


def reorder_cube_faces(faces: Sequence[NDArray], order: CubeFaceOrder) -> list[NDArray]:
    """Faces given in ``order`` → faces in :data:`CUBE_FACE_ORDER`.

    ``"gl"``: already posx, negx, posy, negy, posz, negz; ``"pannellum"``: front, right, back, left,
    up, down (the order of the faces in ``tests/data/cube-summit``).
    """
    if order not in CUBE_FACE_ORDERS:
        raise ValueError(f"order must be one of {', '.join(CUBE_FACE_ORDERS)}, got {order!r}")
    if len(faces) != 6:
        raise ValueError(f"a cube map needs 6 faces, got {len(faces)}")
    if order == "gl":
        return list(faces)
    gl: list[NDArray | None] = [None] * 6
    for source_index, gl_index in enumerate(_PANNELLUM_TO_GL):
        gl[gl_index] = faces[source_index]
    return gl  # type: ignore[return-value]


@numba.njit(**INLINE)
def cube_face_scalar(dx, dy, dz):
    """Index in :data:`CUBE_FACE_ORDER` of the face that sees the direction (dx, dy, dz): the axis of
    its largest component, in that component's sign (ties go to x, then y, as OpenGL's lookup)."""
    ax, ay, az = abs(dx), abs(dy), abs(dz)
    if ax >= ay and ax >= az:
        return 0 if dx > 0.0 else 1
    if ay >= az:
        return 2 if dy > 0.0 else 3
    return 4 if dz > 0.0 else 5


def cube_face_rotations() -> NDArray[np.float64]:
    """Camera-to-world rotations (6, 3, 3) of the 90° cameras that see the faces, in
    :data:`CUBE_FACE_ORDER`; each face is that camera's pinhole image with focal length N/2 and the
    principal point at the centre (:mod:`terrell.projections.pinhole`)."""
    return np.stack([orientation_matrix(math.radians(yaw), math.radians(pitch)) for yaw, pitch in CUBE_FACE_VIEWS_DEG])
