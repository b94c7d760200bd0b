"""Special-relativistic kinematics of light (aberration, Doppler factor, boosts) and of the camera.

See ``docs/design.md`` §3 (the view-direction form of the Lorentz transformation of the plenoptic
function) and Weiskopf, Kobras & Ruder, *An Image-Based Approach to Special Relativistic Rendering*,
IEEE Visualization 2000, §3–4; §5 for the camera's motion in films (:mod:`terrell.physics.kinematics`).
"""

from terrell.physics.boost import (
    compose_velocities,
    doppler_factor,
    lorentz_factor,
    observed_direction,
    rapidity,
    rest_direction,
    speed_from_rapidity,
)
from terrell.physics.kinematics import (
    HyperbolicMotion,
    KeyframedMotion,
    Motion,
    State,
    UniformMotion,
    frame_times,
    proper_acceleration_for,
)

__all__ = [
    "HyperbolicMotion",
    "KeyframedMotion",
    "Motion",
    "State",
    "UniformMotion",
    "compose_velocities",
    "doppler_factor",
    "frame_times",
    "lorentz_factor",
    "observed_direction",
    "proper_acceleration_for",
    "rapidity",
    "rest_direction",
    "speed_from_rapidity",
]
