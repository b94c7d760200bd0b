"""Multi-camera capture: rotation-only rigs stitched into equirect panoramas.

:func:`load_rig` / :func:`write_rig` read and write the TOML rig file (:mod:`terrell.stitch.rig`);
:func:`calibrate` estimates a rig from overlapping photos (:mod:`terrell.stitch.calibrate`);
:func:`stitch_equirect` blends the cameras' images into a panorama with a coverage map
(:mod:`terrell.stitch.blend`, run by the compiled loop of :mod:`terrell.stitch.loops`);
:func:`cube_faces_to_equirect` resamples a cube map, six 90° cameras (:mod:`terrell.stitch.cube`).
"""

from terrell.stitch.blend import camera_gains, read_rig_images, stitch_equirect
from terrell.stitch.calibrate import calibrate
from terrell.stitch.cube import cube_faces_to_equirect
from terrell.stitch.rig import Rig, RigCamera, StitchSettings, auto_height, load_rig, write_rig

__all__ = [
    "Rig",
    "RigCamera",
    "StitchSettings",
    "auto_height",
    "calibrate",
    "camera_gains",
    "cube_faces_to_equirect",
    "load_rig",
    "read_rig_images",
    "stitch_equirect",
    "write_rig",
]
