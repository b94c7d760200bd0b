"""Projections: camera orientation, output projections (perspective, equirect, fisheye) and panorama
formats (equirectangular, cube map). Conventions: docs/design.md §1–2."""

from terrell.projections.camera import (
    FISHEYE_MODELS,
    PROJECTIONS,
    FisheyeModel,
    Projection,
    camera_intrinsics,
    camera_rays,
    forward_vector,
    orientation_matrix,
)
from terrell.projections.cubemap import (
    CUBE_FACE_ORDER,
    CUBE_FACE_VIEWS_DEG,
    cube_face_rotations,
    reorder_cube_faces,
)
from terrell.projections.equirect import direction_to_equirect, equirect_to_direction

__all__ = [
    "CUBE_FACE_ORDER",
    "CUBE_FACE_VIEWS_DEG",
    "FISHEYE_MODELS",
    "FisheyeModel",
    "PROJECTIONS",
    "Projection",
    "camera_intrinsics",
    "camera_rays",
    "cube_face_rotations",
    "direction_to_equirect",
    "equirect_to_direction",
    "forward_vector",
    "orientation_matrix",
    "reorder_cube_faces",
]
