"""The sky a view composites with its panorama: catalogue stars and the cosmic microwave background.

Everything is added in linear light, in absolute units (W·m⁻²·sr⁻¹·nm⁻¹, where a flat spectrum of 1 is
white 1): the stars (:mod:`terrell.render.stars`, point sources: F′_λ = D²·Ω·B_λ(λ, T/D)), the CMB (an
isotropic 2.7255 K blackbody, an exact temperature panorama: black at rest, visible ahead from γ ≈ 100)
and the photographic panorama, whose pixel values are declared radiances: a value of 1 is
``panorama_radiance`` W·m⁻²·sr⁻¹·nm⁻¹ (docs/design.md §4, "Stars").

The default, :data:`DEFAULT_PANORAMA_RADIANCE`, suits a photograph of the night sky: the Milky Way's
bright band, about 20.5 V mag per square arcsecond (~1e-8 W·m⁻²·sr⁻¹·nm⁻¹), is pixel values around 0.4
in ESO's panorama. A daylight photograph is ~10⁶ times brighter (give its own value).
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from terrell.constants import CMB_TEMPERATURE_K
from terrell.options import DEFAULT_PANORAMA_RADIANCE
from terrell.sampling.spectral import TemperaturePanorama
from terrell.sky.celestial import SkyFrame, sky_to_world
from terrell.sky.star_field import StarField

__all__ = ["Sky", "DEFAULT_PANORAMA_RADIANCE"]


@dataclass(frozen=True)
class Sky:
    """What is added to a view besides its panorama.

    Parameters
    ----------
    stars : StarField, optional
        Stars as blackbody point sources.
    cmb : bool
        Add the cosmic microwave background.
    frame : {"icrs", "galactic"}
        The celestial frame laid on the panorama's world (:func:`terrell.sky.celestial.sky_to_world`).
    rotation_deg : (yaw, pitch, roll), optional
        A further turn of the sky against the panorama (degrees).
    magnitude_limit : float, optional
        The faintest V magnitude drawn, as the moving camera sees it (default: every star).
    panorama_radiance : float
        W·m⁻²·sr⁻¹·nm⁻¹ of a panorama value of 1 (> 0).
    """

    stars: StarField | None = None
    cmb: bool = False
    frame: SkyFrame = "icrs"
    rotation_deg: tuple[float, float, float] | None = None
    magnitude_limit: float | None = None
    panorama_radiance: float = DEFAULT_PANORAMA_RADIANCE

    def __post_init__(self) -> None:
        if self.stars is not None and not isinstance(self.stars, StarField):
            raise TypeError(f"stars must be a terrell.StarField, got {type(self.stars).__name__}")
        if not isinstance(self.cmb, bool):
            raise TypeError(f"cmb must be True or False, got {self.cmb!r}")
        sky_to_world(self.frame, self.rotation_deg)  # validates both
        if self.magnitude_limit is not None and not np.isfinite(self.magnitude_limit):
            raise ValueError(f"magnitude_limit must be a finite magnitude, got {self.magnitude_limit!r}")
        if not (np.isfinite(self.panorama_radiance) and self.panorama_radiance > 0.0):
            raise ValueError(f"panorama_radiance must be finite and > 0, got {self.panorama_radiance!r}")

    @property
    def empty(self) -> bool:
        """Whether there is nothing to add."""
        return self.stars is None and not self.cmb

    def star_directions(self) -> NDArray[np.float64]:
        """The stars' directions in the panorama's world (N, 3)."""
        assert self.stars is not None
        return np.ascontiguousarray(self.stars.directions @ sky_to_world(self.frame, self.rotation_deg).T)


@functools.cache
def cmb_panorama() -> TemperaturePanorama:
    """The CMB as a temperature panorama in absolute units (uniform: a few texels are exact)."""
    return TemperaturePanorama(CMB_TEMPERATURE_K, height=4, scale=1.0)
