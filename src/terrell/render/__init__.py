"""Rendering: the public :func:`render` and the fused compiled loop behind it."""

from terrell.render.renderer import (
    EFFECTS,
    SAMPLINGS,
    TONEMAPS,
    Effects,
    Sampling,
    Tonemap,
    auto_exposure_ev,
    encode_srgb,
    observer_velocity,
    render,
)

__all__ = ["EFFECTS", "SAMPLINGS", "TONEMAPS", "Effects", "Sampling", "Tonemap", "auto_exposure_ev", "encode_srgb", "observer_velocity", "render"]
