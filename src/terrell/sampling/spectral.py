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

Files: multi-channel OpenEXR with channels named by wavelength (:mod:`terrell.io.spectral`).
:func:`blackbody_panorama` makes analytic blackbody panoramas for tests and demos.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from terrell.colour.blackbody import planck_radiance
from terrell.colour.linear_models import band_matrix_exact
from terrell.colour.models import gamut_map
from terrell.colour.spaces import LINEAR_SRGB_TO_XYZ
from terrell.errors import InputError
from terrell.sampling.panorama import Panorama

__all__ = ["SpectralPanorama", "blackbody_panorama", "DEFAULT_BLACKBODY_WAVELENGTHS_NM"]

#: Band wavelengths of :func:`blackbody_panorama` by default: 96 log-spaced from 36 to 8300 nm, so the
#: visible window stays covered for D from 0.1 to 10, with linear interpolation of Planck's law
#: accurate to ~0.1 % (ratio 1.059 between neighbours).
DEFAULT_BLACKBODY_WAVELENGTHS_NM = np.geomspace(36.0, 8300.0, 96)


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
            raise ValueError(f"wavelengths_nm must have shape ({arr.shape[2]},) to match the bands, got {wavelengths.shape}")
        if not (np.all(np.isfinite(wavelengths)) and wavelengths[0] > 0.0 and np.all(np.diff(wavelengths) > 0.0)):
            raise ValueError("wavelengths_nm must be positive, finite and strictly increasing (nm)")
        if arr.shape[1] != 2 * arr.shape[0]:
            raise InputError(f"an equirectangular panorama must be 2:1 (width = 2 × height), got {arr.shape[1]}x{arr.shape[0]}")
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


def blackbody_panorama(
    temperature_k: float | ArrayLike,
    *,
    height: int = 64,
    wavelengths_nm: ArrayLike | None = None,
    scale: float | None = None,
) -> SpectralPanorama:
    """A spectral panorama of blackbodies: one temperature everywhere, or a map of them.

    Parameters
    ----------
    temperature_k : float or array_like of shape (H, 2H)
        Temperature in kelvin (> 0) of every pixel, or one for all (then ``height`` sets the size).
    height : int
        Height in pixels when ``temperature_k`` is a number.
    wavelengths_nm : array_like, optional
        Band wavelengths (nm); default :data:`DEFAULT_BLACKBODY_WAVELENGTHS_NM`.
    scale : float, optional
        Factor on Planck's W·m⁻²·sr⁻¹·nm⁻¹. Default: the brightest pixel's luminance at rest becomes 1
        (one factor for the whole panorama, so the physics between pixels is kept).
    """
    wavelengths = DEFAULT_BLACKBODY_WAVELENGTHS_NM if wavelengths_nm is None else np.asarray(wavelengths_nm, dtype=np.float64)
    temperature = np.asarray(temperature_k, dtype=np.float64)
    if temperature.ndim == 0:
        if isinstance(height, bool) or int(height) != height or height < 1:
            raise ValueError(f"height must be a positive whole number of pixels, got {height!r}")
        temperature = np.full((int(height), 2 * int(height)), float(temperature))
    if temperature.ndim != 2:
        raise ValueError(f"temperature_k must be a number or an (H, 2H) map, got shape {temperature.shape}")
    bands = planck_radiance(wavelengths, temperature[..., np.newaxis])
    if scale is None:
        luminance_row = band_matrix_exact(wavelengths, 1.0)

        y = LINEAR_SRGB_TO_XYZ[1] @ luminance_row
        brightest = float(np.max(bands @ y))
        scale = 1.0 / brightest if brightest > 0.0 else 1.0
    elif not (np.isfinite(scale) and scale > 0.0):
        raise ValueError(f"scale must be finite and > 0, got {scale!r}")
    return SpectralPanorama((bands * scale).astype(np.float32), wavelengths)
