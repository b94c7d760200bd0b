"""terrell: what a camera moving close to the speed of light sees, from ordinary photographs.

Image-based special relativistic rendering (Weiskopf, Kobras & Ruder, IEEE Visualization 2000): a
360° panorama samples the plenoptic function at one event; a moving observer sees its Lorentz
transform — aberration (where things appear), Doppler shift (colour) and the searchlight effect
(brightness). Conventions and formulas: ``docs/design.md``.

>>> import terrell
>>> image = terrell.render(terrell.bundled_panorama_path(), beta=0.9, size=(640, 360))
"""

from importlib.metadata import version as _version

from terrell.colour.models import doppler_shift_rgb
from terrell.physics import (
    compose_velocities,
    doppler_factor,
    lorentz_factor,
    observed_direction,
    rapidity,
    rest_direction,
    speed_from_rapidity,
)
from terrell.render import View, auto_exposure_ev, encode_srgb, observer_velocity, render, render_view
from terrell.sampling import Panorama, SpectralPanorama, TemperaturePanorama, blackbody_panorama
from terrell.sky import StarField
from terrell.sources import bundled_panorama_path, load_panorama

#: The installed distribution's version (pyproject.toml is its one source).
__version__ = _version("terrell")

__all__ = [
    "Panorama",
    "SpectralPanorama",
    "StarField",
    "TemperaturePanorama",
    "View",
    "auto_exposure_ev",
    "blackbody_panorama",
    "bundled_panorama_path",
    "compose_velocities",
    "doppler_factor",
    "doppler_shift_rgb",
    "encode_srgb",
    "load_panorama",
    "lorentz_factor",
    "observed_direction",
    "observer_velocity",
    "rapidity",
    "render",
    "render_view",
    "rest_direction",
    "speed_from_rapidity",
]
