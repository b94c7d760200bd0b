"""Spectral panoramas: N bands of spectral radiance at known wavelengths, for full spectral rendering.

The paper's "completely relativistic rendering" (Weiskopf, Kobras & Ruder 2000, §5.1) needs the
spectrum of the light, not an RGB guess at it. A :class:`SpectralPanorama` holds an equirect image of
N bands (H, 2H, N) with their wavelengths in nm; between the band wavelengths the spectrum is linear
and outside them zero. Its scale: spectral radiance per nm in which 1 at every wavelength is sRGB
white (1, 1, 1) (:mod:`terrell.colour.equal_energy`); absolute W·m⁻²·sr⁻¹·nm⁻¹ work too and just
need a lower exposure.

For the render loop the bands are split into groups of three, each a mip-mapped :class:`Panorama`, and
the loop runs once per group with that group's 3×3 block of the band → colour matrix at each pixel's
D (:func:`terrell.colour.linear_models.band_matrix_exact`), adding into one linear image.

Files: multi-channel OpenEXR with channels named by wavelength (:mod:`terrell.io.spectral_exr`).

Blackbodies need no bands: a :class:`TemperaturePanorama` holds a temperature per texel, and the
render loop gives each sample the colour of the blackbody at T/D, exactly (docs/design.md §4,
"Blackbodies"). :func:`blackbody_panorama` makes band panoramas of blackbodies (for tests of the
band path, and to mix with other spectra), with bands placed so that the colour stays accurate to
1e-3 in luminance over the Doppler factors asked for.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

from terrell.colour.blackbody import (
    PLANCK_TABLE_RANGE_K,
    blackbody_band_wavelengths,
    blackbody_log_luminance,
    blackbody_rgb,
    planck_radiance,
)
from terrell.colour.linear_models import band_matrix_exact
from terrell.colour.models import gamut_map
from terrell.colour.spaces import LINEAR_SRGB_TO_XYZ
from terrell.errors import InputError
from terrell.sampling.panorama import Panorama

__all__ = ["SpectralPanorama", "TemperaturePanorama", "blackbody_panorama", "DEFAULT_BLACKBODY_DOPPLER_RANGE"]

#: The coldest hottest texel a :class:`TemperaturePanorama` is normalised to by default: twice the
#: first temperature of the Planck table, below which the loop's colour is black, so that the cut
#: lies e^-868 below the brightest texel (a map normalised at 10 K would lose real colour there).
_COLDEST_NORMALISED_K = 2.0 * PLANCK_TABLE_RANGE_K[0]

#: Doppler factors :func:`blackbody_panorama`'s bands serve by default: β up to 0.98 ahead and behind.
DEFAULT_BLACKBODY_DOPPLER_RANGE = (0.1, 10.0)


class SpectralPanorama:
    """An equirect panorama of N spectral bands.

    Parameters
    ----------
    bands : ndarray, shape (H, 2H, N)
        Spectral radiance per nm (float), finite and ≥ 0; N ≥ 2.
    wavelengths_nm : array_like, shape (N,)
        The bands' wavelengths in nm, positive and strictly increasing.
    """

    def __init__(self, bands: NDArray, wavelengths_nm: ArrayLike) -> None:
        arr = np.asarray(bands)
        wavelengths = np.asarray(wavelengths_nm, dtype=np.float64)
        if arr.ndim != 3 or arr.shape[2] < 2:
            raise ValueError(f"spectral bands must have shape (H, W, N) with N ≥ 2, got shape {arr.shape}")
        if not np.issubdtype(arr.dtype, np.floating):
            raise TypeError(f"spectral bands must be floats (spectral radiance), got dtype {arr.dtype}")
        if wavelengths.shape != (arr.shape[2],):
            raise ValueError(
                f"wavelengths_nm must have shape ({arr.shape[2]},) to match the bands, got {wavelengths.shape}"
            )
        if not (np.all(np.isfinite(wavelengths)) and wavelengths[0] > 0.0 and np.all(np.diff(wavelengths) > 0.0)):
            raise ValueError("wavelengths_nm must be positive, finite and strictly increasing (nm)")
        if arr.shape[1] != 2 * arr.shape[0]:
            raise InputError(
                f"an equirectangular panorama must be 2:1 (width = 2 × height), got {arr.shape[1]}x{arr.shape[0]}"
            )
        self.wavelengths_nm = wavelengths
        self.wavelengths_nm.flags.writeable = False
        groups = []
        for start in range(0, arr.shape[2], 3):
            block = np.zeros(arr.shape[:2] + (3,), dtype=np.float32)
            block[..., : min(3, arr.shape[2] - start)] = arr[..., start : start + 3]
            groups.append(Panorama(block, encoding="linear"))
        self.groups = groups

    @property
    def height(self) -> int:
        """Height in pixels."""
        return self.groups[0].height

    @property
    def width(self) -> int:
        """Width in pixels (2 × height)."""
        return self.groups[0].width

    @property
    def band_count(self) -> int:
        """Number of bands N."""
        return int(self.wavelengths_nm.size)

    def rgb(self) -> NDArray[np.float32]:
        """The panorama's colour at rest: linear sRGB (H, 2H, 3), gamut-mapped as the renderer does
        (spectra outside the sRGB gamut are desaturated at constant luminance)."""
        matrix = band_matrix_exact(self.wavelengths_nm, 1.0)
        out = np.zeros((self.height, self.width, 3), dtype=np.float32)
        for k, group in enumerate(self.groups):
            block = matrix[:, 3 * k : 3 * k + 3]
            out += group.image[..., : block.shape[1]] @ block.T.astype(np.float32)
        return gamut_map(out).astype(np.float32)


class TemperaturePanorama:
    """An equirect panorama of blackbodies: a temperature (K) per texel, rendered exactly.

    Every texel radiates ``scale`` × Planck's B_λ(λ, T) (W·m⁻²·sr⁻¹·nm⁻¹; on the scale of
    :class:`SpectralPanorama`, in which 1 at every wavelength is sRGB white). Seen with Doppler factor
    D it is a blackbody at T/D (docs/design.md §4, "Blackbodies"), so the render loop needs neither
    bands nor a spectral model, and is exact at any D.

    The temperatures are held as a float32 linear :class:`Panorama` with T in all three channels, so
    the footprint filters average T: where the temperature changes within a pixel's footprint, the
    pixel has the colour of the mean temperature rather than the mean colour.

    Parameters
    ----------
    temperature_k : float or array_like of shape (H, 2H)
        Temperature in kelvin (finite, ≥ 0; 0 is black) of every texel, or one for all (then
        ``height`` sets the size).
    height : int
        Height in pixels when ``temperature_k`` is a number.
    scale : float, optional
        Factor on Planck's law. Default: the hottest texel's luminance at rest becomes 1 (one factor
        for the whole panorama, so the physics between texels is kept; also for maps so cold, like the
        microwave sky at 2.7 K, that their visible radiance underflows a double).
    """

    def __init__(self, temperature_k: float | ArrayLike, *, height: int = 64, scale: float | None = None) -> None:
        temperature = _temperature_map(temperature_k, height)
        if not (np.all(np.isfinite(temperature)) and np.all(temperature >= 0.0)):
            raise ValueError("temperature_k must be finite and ≥ 0 (K) everywhere")
        hottest = float(temperature.max())
        if scale is None:
            if hottest < _COLDEST_NORMALISED_K:
                raise ValueError(
                    f"a map whose hottest texel is below {_COLDEST_NORMALISED_K:g} K (got {hottest:g} K) "
                    "is black at rest and cannot be normalised to it; give scale= (1.0 for W·m⁻²·sr⁻¹·nm⁻¹)"
                )
            # ln of the factor that makes the hottest texel's rest luminance 1, kept as a logarithm:
            # the factor itself overflows a double below ~25 K.
            self.log_scale = -float(blackbody_log_luminance(hottest))
        elif isinstance(scale, bool) or not (np.isfinite(scale) and scale > 0.0):
            raise ValueError(f"scale must be finite and > 0, got {scale!r}")
        else:
            self.log_scale = math.log(scale)
        self._temperature = temperature.astype(np.float32)
        self._temperature.flags.writeable = False
        self.temperature_range_k = (float(self._temperature.min()), float(self._temperature.max()))
        self.panorama = Panorama(
            np.repeat(self._temperature[..., np.newaxis], 3, axis=2), encoding="linear", storage="float32"
        )

    @property
    def height(self) -> int:
        """Height in pixels."""
        return self.panorama.height

    @property
    def width(self) -> int:
        """Width in pixels (2 × height)."""
        return self.panorama.width

    @property
    def temperature_k(self) -> NDArray[np.float32]:
        """The temperatures (H, 2H) in kelvin, as held (float32, read-only)."""
        return self._temperature

    def rgb(self) -> NDArray[np.float32]:
        """The panorama's colour at rest: linear sRGB (H, 2H, 3), gamut-mapped as the renderer does."""
        colour = blackbody_rgb(self._temperature.astype(np.float64), log_scale=self.log_scale)
        return gamut_map(colour).astype(np.float32)


def blackbody_panorama(
    temperature_k: float | ArrayLike,
    *,
    height: int = 64,
    wavelengths_nm: ArrayLike | None = None,
    doppler_range: tuple[float, float] = DEFAULT_BLACKBODY_DOPPLER_RANGE,
    scale: float | None = None,
) -> SpectralPanorama:
    """A spectral panorama of blackbodies: one temperature everywhere, or a map of them, as bands.

    For the exact colour at any D render a :class:`TemperaturePanorama` instead; this is the band
    path (for a spectral pipeline, or to mix blackbodies with other spectra).

    Parameters
    ----------
    temperature_k : float or array_like of shape (H, 2H)
        Temperature in kelvin (> 0) of every pixel, or one for all (then ``height`` sets the size).
    height : int
        Height in pixels when ``temperature_k`` is a number.
    wavelengths_nm : array_like, optional
        Band wavelengths (nm). Default: :func:`~terrell.colour.blackbody.blackbody_band_wavelengths`
        for the map's temperatures and ``doppler_range``, so that the colour seen with any D in the
        range is within 1e-3 of the exact one in luminance (and ΔE2000 ≤ 0.1).
    doppler_range : (float, float)
        The Doppler factors the default bands serve (ignored with ``wavelengths_nm``); a view of speed
        β sees D from √((1−β)/(1+β)) to √((1+β)/(1−β)).
    scale : float, optional
        Factor on Planck's W·m⁻²·sr⁻¹·nm⁻¹. Default: the brightest pixel's luminance at rest becomes 1
        (one factor for the whole panorama, so the physics between pixels is kept).
    """
    temperature = _temperature_map(temperature_k, height)
    if not (np.all(np.isfinite(temperature)) and np.all(temperature > 0.0)):
        raise ValueError("temperature_k must be finite and > 0 (K) everywhere")
    if wavelengths_nm is None:
        wavelengths = blackbody_band_wavelengths((float(temperature.min()), float(temperature.max())), doppler_range)
    else:
        wavelengths = np.asarray(wavelengths_nm, dtype=np.float64)
    bands = planck_radiance(wavelengths, temperature[..., np.newaxis])
    if scale is None:
        luminance_row = band_matrix_exact(wavelengths, 1.0)
        y = LINEAR_SRGB_TO_XYZ[1] @ luminance_row
        brightest = float(np.max(bands @ y))
        scale = 1.0 / brightest if brightest > 0.0 else 1.0
    elif not (np.isfinite(scale) and scale > 0.0):
        raise ValueError(f"scale must be finite and > 0, got {scale!r}")
    return SpectralPanorama((bands * scale).astype(np.float32), wavelengths)


# --- private helpers --------------------------------------------------------------------------------


def _temperature_map(temperature_k: float | ArrayLike, height: int) -> NDArray[np.float64]:
    """An (H, 2H) float64 map of temperatures from a map or one temperature and a height."""
    temperature = np.asarray(temperature_k, dtype=np.float64)
    if temperature.ndim == 0:
        if isinstance(height, bool) or int(height) != height or height < 1:
            raise ValueError(f"height must be a positive whole number of pixels, got {height!r}")
        temperature = np.full((int(height), 2 * int(height)), float(temperature))
    if temperature.ndim != 2:
        raise ValueError(f"temperature_k must be a number or an (H, 2H) map, got shape {temperature.shape}")
    if temperature.shape[1] != 2 * temperature.shape[0]:
        raise InputError(
            "an equirectangular panorama must be 2:1 (width = 2 × height), "
            f"got {temperature.shape[1]}x{temperature.shape[0]}"
        )
    return temperature
