"""Special-relativistic kinematics of light: aberration, Doppler factor, boosts.

See ``shared/DESIGN.md`` §3 (the view-direction form of the Lorentz transformation of the plenoptic
function) and Weiskopf, Kobras & Ruder, *An Image-Based Approach to Special Relativistic Rendering*,
IEEE Visualization 2000, §3–4.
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

__all__ = [
    "compose_velocities",
    "doppler_factor",
    "lorentz_factor",
    "observed_direction",
    "rapidity",
    "rest_direction",
    "speed_from_rapidity",
]
