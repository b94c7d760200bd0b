"""Cube maps → equirectangular panoramas: a cube map is a rig of six 90° cameras.

Each face (square, N×N, in :data:`terrell.projections.cubemap.CUBE_FACE_ORDER`) is the pinhole image
of a 90° camera with focal length N/2 and the principal point at its centre
(:func:`terrell.projections.cubemap.cube_face_rotations`). Every texel of the panorama is looked up in
the face that sees its direction (:func:`terrell.projections.cubemap.cube_face_scalar`) by the
stitcher's sampling (:mod:`terrell.stitch.loops`): trilinear in the face's mip pyramid
(:mod:`terrell.sampling`, clamp addressing) at the level of the texel's footprint, so a panorama coarser
than the faces is filtered rather than aliased. Faces tile the sphere, so there is no blend.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence

import numpy as np
from numpy.typing import NDArray

from terrell.jit import run_tiles
from terrell.projections.cubemap import CUBE_FACE_ORDER, cube_face_rotations
from terrell.projections.pinhole import INTRINSICS_FIELDS
from terrell.sampling.mipmap import MipPyramid
from terrell.stitch.loops import cube_band_extents, cube_band_rows, cube_rows

__all__ = ["cube_faces_to_equirect", "cube_band_to_equirect", "BAND_MARGIN", "BAND_ALIGN"]

#: Face pixels read past a band's extent in each face: the trilinear footprint and its taps reach a
#: few texels beyond the point looked up (the footprint is at most ~3 texels at a face's corner).
BAND_MARGIN = 16
#: A band's face regions start and end on multiples of this many pixels, so that their mips' texels
#: are the whole face's where a band reads them (level k of a region on a 2^k grid is the face's).
BAND_ALIGN = 32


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
    intrinsics = _face_intrinsics(size)
    out = np.empty((int(out_height), 2 * int(out_height), 3), dtype=np.float32)
    run_tiles(cube_rows, out.shape[0], cube_face_rotations(), intrinsics, pyramid.texture, out)
    return out


def cube_band_to_equirect(
    read_region: Callable[[int, int, int, int, int], NDArray], size: int, top: int, rows: int, height: int
) -> NDArray[np.float32]:
    """Rows ``top`` … ``top + rows − 1`` of :func:`cube_faces_to_equirect`'s panorama of ``height`` rows
    from faces of ``size`` pixels too large to hold: each face read only over the region the band looks
    up (:func:`~terrell.stitch.loops.cube_band_extents`, :data:`BAND_MARGIN` more, on a
    :data:`BAND_ALIGN` grid). ``read_region(face, x0, y0, x1, y1)`` returns pixels [y0, y1) × [x0, x1) of
    face ``face`` (:data:`~terrell.projections.cubemap.CUBE_FACE_ORDER`) as linear float32 (h, w, 3).
    A band equals those rows of the whole conversion up to rounding (its face cameras' principal
    points are moved to the regions' corners), and where a footprint's mip level past 5 reaches a
    region's edge (not at a conversion's own size, 2N rows, where footprints are a few texels)."""
    rotations = cube_face_rotations()
    intrinsics = _face_intrinsics(size)
    extents = np.empty((6, 4))
    cube_band_extents(top, top + rows, height, rotations, intrinsics, extents)
    fields = {name: k for k, name in enumerate(INTRINSICS_FIELDS)}
    regions = []
    for face, (u_min, v_min, u_max, v_max) in enumerate(extents):
        if u_min > u_max:
            x0 = y0 = 0
            x1 = y1 = min(size, BAND_ALIGN)  # a face the band does not see: a token region
        else:
            x0, y0 = (max(0, math.floor((c - BAND_MARGIN) / BAND_ALIGN) * BAND_ALIGN) for c in (u_min, v_min))
            x1, y1 = (min(size, math.ceil((c + BAND_MARGIN) / BAND_ALIGN) * BAND_ALIGN) for c in (u_max, v_max))
        regions.append(np.ascontiguousarray(read_region(face, x0, y0, x1, y1), dtype=np.float32))
        # The face camera seen from the region's corner: the same rays, the region's pixels.
        intrinsics[face, fields["cx"]] -= x0
        intrinsics[face, fields["cy"]] -= y0
        intrinsics[face, fields["width"]] = x1 - x0
        intrinsics[face, fields["height"]] = y1 - y0
    pyramid = MipPyramid.from_images(regions)
    band = np.empty((rows, 2 * height, 3), dtype=np.float32)
    run_tiles(cube_band_rows, rows, rotations, intrinsics, pyramid.texture, band, top, height)
    return band


def _face_intrinsics(size: int) -> NDArray[np.float64]:
    """The six face cameras' intrinsics: 90° pinholes, focal N/2, principal point at the centre, no distortion."""
    camera = {
        "focal_px": 0.5 * size,
        "cx": 0.5 * size,
        "cy": 0.5 * size,
        "k1": 0.0,
        "k2": 0.0,
        "width": size,
        "height": size,
    }
    return np.tile(np.array([camera[name] for name in INTRINSICS_FIELDS], dtype=np.float64), (6, 1))
