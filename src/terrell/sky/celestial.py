"""Sky frames: celestial coordinates (ICRS, galactic) and where they lie in a panorama's world.

terrell's world (docs/design.md §1) has x right, y up and z forward; a sky panorama is the sky seen
from inside, so a celestial frame is laid on it with its pole up (+y), longitude 0 forward (+z) and
longitude increasing to the left (−x), as on a star chart held overhead: a celestial unit vector
(x_c, y_c, z_c) (x_c towards longitude 0, z_c towards the pole) is the world direction (−y_c, z_c, x_c).
For the galactic frame that puts the galactic centre in the middle of an equirect panorama with l
increasing leftwards, as all-sky maps of the Milky Way (ESO's among them) are drawn.

The galactic frame is the IAU's (1958), in the Hipparcos catalogue's ICRS realisation: north galactic
pole at α = 192.85948°, δ = 27.12825°, and the north celestial pole at l = 122.93192° (ESA 1997, Vol. 1
§1.5.3), which is also what ERFA's ``icrs2g`` uses.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

from terrell.options import SKY_FRAMES, SkyFrame
from terrell.projections.camera import orientation_matrix

__all__ = ["SkyFrame", "SKY_FRAMES", "ICRS_TO_GALACTIC", "CELESTIAL_TO_WORLD", "icrs_direction", "sky_to_world"]

#: The galactic frame's defining angles in ICRS (degrees): the north galactic pole and the galactic
#: longitude of the north celestial pole.
_NGP_RA_DEG, _NGP_DEC_DEG, _NCP_L_DEG = 192.85948, 27.12825, 122.93192


def _icrs_to_galactic() -> NDArray[np.float64]:
    """The rotation ICRS → galactic from the defining angles: rows are the galactic axes in ICRS."""
    ra, dec, l_ncp = (math.radians(a) for a in (_NGP_RA_DEG, _NGP_DEC_DEG, _NCP_L_DEG))
    pole = np.array([math.cos(dec) * math.cos(ra), math.cos(dec) * math.sin(ra), math.sin(dec)])
    # The north celestial pole (0, 0, 1) has galactic longitude l_NCP and latitude δ_NGP; the x axis
    # (l = 0) is the direction in the galactic plane at longitude −l_NCP from the NCP's projection.
    ncp = np.array([0.0, 0.0, 1.0])
    towards_ncp = ncp - pole * (pole @ ncp)
    towards_ncp /= np.linalg.norm(towards_ncp)
    side = np.cross(pole, towards_ncp)
    # In the plane: the NCP's projection is at l = l_NCP, so l = 0 lies l_NCP before it.
    x_axis = math.cos(l_ncp) * towards_ncp - math.sin(l_ncp) * side
    y_axis = np.cross(pole, x_axis)
    return np.array([x_axis, y_axis, pole])


#: ICRS unit vectors → galactic unit vectors (a rotation; its rows are the galactic axes in ICRS).
ICRS_TO_GALACTIC = _icrs_to_galactic()
ICRS_TO_GALACTIC.flags.writeable = False

#: A celestial frame's unit vectors → terrell's world (pole up, longitude 0 forward, increasing left).
CELESTIAL_TO_WORLD = np.array([[0.0, -1.0, 0.0], [0.0, 0.0, 1.0], [1.0, 0.0, 0.0]])
CELESTIAL_TO_WORLD.flags.writeable = False


def icrs_direction(ra_rad: ArrayLike, dec_rad: ArrayLike) -> NDArray[np.float64]:
    """ICRS unit vectors (…, 3) of right ascensions and declinations in radians."""
    ra = np.asarray(ra_rad, dtype=np.float64)
    dec = np.asarray(dec_rad, dtype=np.float64)
    return np.stack([np.cos(dec) * np.cos(ra), np.cos(dec) * np.sin(ra), np.sin(dec)], axis=-1)


def sky_to_world(
    frame: SkyFrame = "icrs", rotation_deg: tuple[float, float, float] | None = None
) -> NDArray[np.float64]:
    """The rotation from ICRS unit vectors to the panorama's world: the sky frame laid as the module
    says, then turned by ``rotation_deg`` = (yaw, pitch, roll) in degrees (the camera's convention,
    :func:`terrell.projections.camera.orientation_matrix`): the direction the frame's origin faces."""
    if frame not in SKY_FRAMES:
        raise ValueError(f"sky frame must be one of {', '.join(SKY_FRAMES)}, got {frame!r}")
    matrix = CELESTIAL_TO_WORLD @ (ICRS_TO_GALACTIC if frame == "galactic" else np.eye(3))
    if rotation_deg is not None:
        angles = np.asarray(rotation_deg, dtype=np.float64)
        if angles.shape != (3,) or not np.all(np.isfinite(angles)):
            raise ValueError(
                f"sky rotation must be three finite angles (yaw, pitch, roll) in degrees, got {rotation_deg!r}"
            )
        matrix = orientation_matrix(*np.radians(angles)) @ matrix
    return matrix
