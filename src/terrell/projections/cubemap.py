"""Cube maps: six square faces → equirectangular panorama (docs/design.md §2).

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
from typing import Literal, Sequence, get_args

import numba
import numpy as np
from numpy.typing import NDArray

from terrell.projections.camera import orientation_matrix

__all__ = [
    "CUBE_FACE_ORDER",
    "CUBE_FACE_VIEWS_DEG",
    "CubeFaceOrder",
    "cube_faces_to_equirect",
    "reorder_cube_faces",
]

CubeFaceOrder = Literal["gl", "pannellum"]
CUBE_FACE_ORDERS: tuple[str, ...] = get_args(CubeFaceOrder)

#: The canonical face order (OpenGL / three.js).
CUBE_FACE_ORDER: tuple[str, ...] = ("posx", "negx", "posy", "negy", "posz", "negz")

#: (yaw, pitch) in degrees of the 90° camera that sees each face, in :data:`CUBE_FACE_ORDER`.
CUBE_FACE_VIEWS_DEG: tuple[tuple[float, float], ...] = ((90.0, 0.0), (-90.0, 0.0), (0.0, 90.0), (0.0, -90.0), (0.0, 0.0), (180.0, 0.0))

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


def cube_faces_to_equirect(faces: Sequence[NDArray], height: int | None = None) -> NDArray[np.float32]:
    """Resample six cube faces (canonical order) into an equirectangular panorama.

    Parameters
    ----------
    faces : sequence of 6 arrays, each (N, N, C)
        Linear-light faces in :data:`CUBE_FACE_ORDER`, all the same size.
    height : int, optional
        Output height in pixels (width = 2·height); default 2N, which keeps the faces' resolution
        at the equator.

    Returns
    -------
    ndarray, float32, shape (height, 2·height, C)
    """
    if len(faces) != 6:
        raise ValueError(f"a cube map needs 6 faces, got {len(faces)}")
    first = np.asarray(faces[0])
    if first.ndim != 3 or first.shape[0] != first.shape[1]:
        raise ValueError(f"cube faces must be square (N, N, C) images, got shape {first.shape}")
    for k, face in enumerate(faces):
        if np.shape(face) != first.shape:
            raise ValueError(
                f"all cube faces must have the same size; face {CUBE_FACE_ORDER[k]} is {np.shape(face)}, "
                f"face {CUBE_FACE_ORDER[0]} is {first.shape}"
            )
    stack = np.ascontiguousarray(np.stack([np.asarray(f, dtype=np.float32) for f in faces]))
    size = first.shape[0]
    out_height = 2 * size if height is None else int(height)
    if out_height <= 0:
        raise ValueError(f"height must be positive, got {height}")
    # World → face-camera rotations (transposes of each face camera's orientation).
    world_to_face = np.stack([orientation_matrix(math.radians(y), math.radians(p)).T for y, p in CUBE_FACE_VIEWS_DEG])
    out = np.empty((out_height, 2 * out_height, stack.shape[3]), dtype=np.float32)
    _cube_to_equirect_loop(stack, world_to_face, out)
    return out


@numba.njit(parallel=True, cache=True)
def _cube_to_equirect_loop(faces, world_to_face, out):
    height, width, channels = out.shape
    size = faces.shape[1]
    half = 0.5 * size
    for j in numba.prange(height):
        latitude = 0.5 * math.pi - math.pi * (j + 0.5) / height
        for i in range(width):
            longitude = 2.0 * math.pi * (i + 0.5) / width - math.pi
            dx = math.cos(latitude) * math.sin(longitude)
            dy = math.sin(latitude)
            dz = math.cos(latitude) * math.cos(longitude)
            # The face is the axis with the largest component, in its sign.
            ax, ay, az = abs(dx), abs(dy), abs(dz)
            if ax >= ay and ax >= az:
                face = 0 if dx > 0 else 1
            elif ay >= az:
                face = 2 if dy > 0 else 3
            else:
                face = 4 if dz > 0 else 5
            m = world_to_face[face]
            cx = m[0, 0] * dx + m[0, 1] * dy + m[0, 2] * dz
            cy = m[1, 0] * dx + m[1, 1] * dy + m[1, 2] * dz
            cz = m[2, 0] * dx + m[2, 1] * dy + m[2, 2] * dz
            # Perspective projection onto the face (focal length N/2 for a 90° face).
            x = half + half * cx / cz - 0.5
            y = half - half * cy / cz - 0.5
            # Bilinear within the face, clamped at its edges (the neighbour face continues there).
            x = min(max(x, 0.0), size - 1.0)
            y = min(max(y, 0.0), size - 1.0)
            x0 = min(int(x), size - 2)
            y0 = min(int(y), size - 2)
            fx = x - x0
            fy = y - y0
            for c in range(channels):
                top = faces[face, y0, x0, c] * (1.0 - fx) + faces[face, y0, x0 + 1, c] * fx
                bottom = faces[face, y0 + 1, x0, c] * (1.0 - fx) + faces[face, y0 + 1, x0 + 1, c] * fx
                out[j, i, c] = top * (1.0 - fy) + bottom * fy
