"""Rendering: the public :func:`render` and the fused compiled loop behind it."""

from terrell.render.renderer import (
    AUTO_EXPOSURES,
    EFFECTS,
    SAMPLINGS,
    SPECTRA,
    TONEMAPS,
    AutoExposure,
    Effects,
    Sampling,
    Spectrum,
    Tonemap,
    View,
    auto_exposure_ev,
    encode_srgb,
    observer_velocity,
    render,
    render_view,
)
from terrell.render.sky_composite import Sky

__all__ = [
    "AUTO_EXPOSURES",
    "EFFECTS",
    "SAMPLINGS",
    "SPECTRA",
    "TONEMAPS",
    "AutoExposure",
    "Effects",
    "Sampling",
    "Sky",
    "Spectrum",
    "Tonemap",
    "View",
    "auto_exposure_ev",
    "encode_srgb",
    "observer_velocity",
    "render",
    "render_view",
]
