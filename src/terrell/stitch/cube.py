"""Cube maps → equirectangular panoramas: a cube map is a rig of six 90° cameras.

Each face (square, N×N, in :data:`terrell.projections.cubemap.CUBE_FACE_ORDER`) is the pinhole image
of a 90° camera with focal length N/2 and the principal point at its centre
(:func:`terrell.projections.cubemap.cube_face_rotations`). Every texel of the panorama is looked up in
the face that sees its direction (:func:`terrell.projections.cubemap.cube_face_scalar`) by the
stitcher's sampling (:mod:`terrell.stitch.kernel`): trilinear in the face's mip pyramid
(:mod:`terrell.sampling`, clamp addressing) at the level of the texel's footprint, so a panorama coarser
than the faces is filtered rather than aliased. Faces tile the sphere, so there is no blend.
"""

from __future__ import annotations

from typing import Sequence

import numpy as np
from numpy.typing import NDArray

from terrell.jit import run_tiles
from terrell.projections.cubemap import CUBE_FACE_ORDER, cube_face_rotations
from terrell.projections.pinhole import INTRINSICS_FIELDS
from terrell.sampling.mipmap import MipPyramid
from terrell.stitch.kernel import cube_rows

__all__ = ["cube_faces_to_equirect"]


def cube_faces_to_equirect(faces: Sequence[NDArray], height: int | None = None) -> NDArray[np.float32]:
    """Resample six cube faces (canonical order) into an equirectangular panorama.

    Parameters
    ----------
    faces : sequence of 6 arrays, each (N, N, 3)
        Linear-light RGB faces in :data:`~terrell.projections.cubemap.CUBE_FACE_ORDER`, all one size.
    height : int, optional
        Output height in pixels (width = 2·height); default 2N, which keeps the faces' resolution
        at the equator.

    Returns
    -------
    ndarray, float32, shape (height, 2·height, 3)

    Raises
    ------
    ValueError
        For a wrong number of faces, faces that are not square RGB or differ in size, or a bad height.
    """
    if len(faces) != 6:
        raise ValueError(f"a cube map needs 6 faces, got {len(faces)}")
    first = np.shape(faces[0])
    if len(first) != 3 or first[0] != first[1] or first[2] != 3:
        raise ValueError(f"cube faces must be square (N, N, 3) RGB images, got shape {first}")
    for k, face in enumerate(faces):
        if np.shape(face) != first:
            raise ValueError(
                f"all cube faces must have the same size; face {CUBE_FACE_ORDER[k]} is {np.shape(face)}, "
                f"face {CUBE_FACE_ORDER[0]} is {first}"
            )
    size = first[0]
    out_height = 2 * size if height is None else height
    if isinstance(out_height, bool) or not isinstance(out_height, (int, np.integer)) or out_height <= 0:
        raise ValueError(f"height must be a positive integer, got {height!r}")
    pyramid = MipPyramid.from_images([np.ascontiguousarray(face, dtype=np.float32) for face in faces])
    # The face cameras: 90° pinholes, focal N/2, principal point at the centre, no distortion.
    camera = {"focal_px": 0.5 * size, "cx": 0.5 * size, "cy": 0.5 * size, "k1": 0.0, "k2": 0.0, "width": size, "height": size}
    intrinsics = np.tile(np.array([camera[name] for name in INTRINSICS_FIELDS], dtype=np.float64), (6, 1))
    out = np.empty((int(out_height), 2 * int(out_height), 3), dtype=np.float32)
    run_tiles(cube_rows, out.shape[0], cube_face_rotations(), intrinsics, pyramid.texture, out)
    return out
