"""Spectral models by name: the exact Doppler colour shift of linear sRGB colours, and the fast one.

The paper's "completely relativistic rendering" (Weiskopf, Kobras & Ruder 2000, §5.1, §5.3): each
colour is reconstructed as a spectrum, shifted (λ' = Dλ, L'_λ = D⁻⁵ L_λ(λ'/D)) and integrated against
the CMFs again. Models (``spectrum=``):

* ``dominant-wavelength`` (default, the paper's): spike(s) + flat part over a widened band
  (:mod:`terrell.colour.dominant_wavelength`);
* ``primaries``, ``gaussian``, ``fourier``: linear bases, a 3×3 matrix per D
  (:mod:`terrell.colour.linear_models`);
* ``sigmoid``: Jakob & Hanika's sigmoid polynomials from a table fitted offline, blended between
  the table's nodes as spectra (:mod:`terrell.colour.sigmoid`).

Two paths (docs/design.md §4): :func:`doppler_shift_rgb` is the exact one (closed form or direct
integration), for tests and for few colours; :func:`doppler_shift_rgb_fast` runs the very stage the
render loop runs (:mod:`terrell.colour.shift_stage`) on the tables a
:class:`~terrell.colour.shift_tables.ColourShift` makes, over ln D on one global grid, made only for
the range of D a view needs and cached.

Colours outside the sRGB gamut (a shifted spectral colour) are brought in by :func:`gamut_map`, which
the render loop applies to every sample: no negative output.

References
----------
- D. Weiskopf, U. Kobras, H. Ruder, IEEE Visualization 2000, §5.1 and §5.3.
"""

from __future__ import annotations

import numba
import numpy as np
from numpy.typing import ArrayLike, NDArray

from terrell.colour import dominant_wavelength, kernels, linear_models
from terrell.colour.shift_stage import shift_colour_scalar
from terrell.colour.shift_tables import ColourShift
from terrell.colour.sigmoid import sigmoid_blend_rgb_exact
from terrell.jit import LOOP, run_tiles
from terrell.options import DEFAULT_BAND_NM, SPECTRA, Spectrum
from terrell.options import spectrum as spectrum_option

__all__ = [
    "Spectrum",
    "SPECTRA",
    "doppler_shift_rgb",
    "doppler_shift_rgb_fast",
    "gamut_map",
]


def doppler_shift_rgb(
    rgb: ArrayLike,
    doppler_factor: ArrayLike,
    *,
    spectrum: Spectrum = spectrum_option.default,
    band_nm: tuple[float, float] = DEFAULT_BAND_NM,
    searchlight: bool = True,
) -> NDArray[np.float64]:
    """Exact Doppler shift of linear sRGB colours through a spectral model.

    Parameters
    ----------
    rgb : array_like, shape (..., 3)
        Linear sRGB in the object frame (relative radiance, ≥ 0; negatives are clipped).
    doppler_factor : array_like, broadcastable to rgb's leading shape
        D = λ_observed/λ_rest, finite and > 0 (docs/design.md §3).
    spectrum : str
        One of :data:`SPECTRA`.
    band_nm : (float, float)
        Flat band of the dominant-wavelength model (nm); ignored by the others.
    searchlight : bool
        Include the brightness factor D⁻⁴ (True: the full transform), or return the colour change
        alone (D⁴·rgb').

    Returns
    -------
    ndarray, shape (..., 3), float64
        Observed linear sRGB, not gamut-mapped (see :func:`gamut_map`).
    """
    values, doppler = _check_colours(spectrum, rgb, doppler_factor)
    if spectrum == "dominant-wavelength":
        out = dominant_wavelength.dominant_wavelength_rgb_exact(values, doppler, band_nm)
    elif spectrum == "sigmoid":
        out = sigmoid_blend_rgb_exact(values, doppler)
    else:
        # One matrix per distinct D (images share few D values per colour batch).
        unique, inverse = np.unique(doppler, return_inverse=True)
        matrices = linear_models.shift_matrix_exact(spectrum, unique)[inverse.reshape(doppler.shape)]
        out = np.einsum("...ij,...j->...i", matrices, values)
    if searchlight:
        out = out * doppler[..., np.newaxis] ** -4
    return out


def doppler_shift_rgb_fast(
    rgb: ArrayLike,
    doppler_factor: ArrayLike,
    *,
    spectrum: Spectrum = spectrum_option.default,
    band_nm: tuple[float, float] = DEFAULT_BAND_NM,
    searchlight: bool = True,
    gamut: bool = False,
) -> NDArray[np.float64]:
    """The same shift through the render loop's compiled stages and tables (the fast path).

    Parameters as :func:`doppler_shift_rgb`; ``gamut=True`` also applies :func:`gamut_map` as the
    renderer does.
    """
    values, doppler = _check_colours(spectrum, rgb, doppler_factor)
    values = np.ascontiguousarray(values)
    flat_doppler = np.ascontiguousarray(doppler).ravel()
    shift = ColourShift(spectrum, band_nm, float(flat_doppler.min(initial=1.0)), float(flat_doppler.max(initial=1.0)))
    out = np.empty((flat_doppler.size, 3))
    run_tiles(
        _shift_many,
        flat_doppler.size,
        values.reshape(-1, 3),
        flat_doppler,
        -4.0 if searchlight else 0.0,
        gamut,
        *shift.arguments(),
        out,
    )
    return out.reshape(values.shape)


def gamut_map(rgb: ArrayLike) -> NDArray[np.float64]:
    """Bring linear colours into the sRGB gamut at constant luminance (as the render loop does).

    A colour with a negative component is mixed with the grey of its own luminance until its
    smallest component is 0; hue and luminance stay. No positive luminance → black.
    """
    values = np.asarray(rgb, dtype=np.float64)
    if values.ndim == 0 or values.shape[-1] != 3:
        raise ValueError(f"rgb must have shape (..., 3), got shape {values.shape}")
    flat = np.ascontiguousarray(values.reshape(-1, 3))
    out = np.empty_like(flat)
    run_tiles(_gamut_many, flat.shape[0], flat, out)
    return out.reshape(values.shape)


# --- private helpers --------------------------------------------------------------------------------


def _check_colours(spectrum, rgb, doppler_factor) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Validated colours (..., 3), negatives clipped to 0, and Doppler factors broadcast to them."""
    spectrum_option.check(spectrum)
    values = np.clip(np.asarray(rgb, dtype=np.float64), 0.0, None)
    if values.ndim == 0 or values.shape[-1] != 3:
        raise ValueError(f"rgb must have shape (..., 3), got shape {values.shape}")
    doppler = np.broadcast_to(np.asarray(doppler_factor, dtype=np.float64), values.shape[:-1])
    if not np.all(np.isfinite(doppler) & (doppler > 0.0)):
        raise ValueError("doppler_factor must be finite and > 0")
    return values, doppler


@numba.njit(**LOOP)
def _shift_many(first, last, rgb, doppler, power, gamut, code, dominant, matrices, chroma, table_params, out):
    for n in range(first, last):
        r, g, b = shift_colour_scalar(
            rgb[n, 0],
            rgb[n, 1],
            rgb[n, 2],
            doppler[n],
            kernels.log_scalar(doppler[n]),
            code,
            dominant,
            matrices,
            chroma,
            table_params,
        )
        factor = doppler[n] ** power
        r *= factor
        g *= factor
        b *= factor
        if gamut:
            r, g, b = kernels.gamut_map_scalar(r, g, b)
        out[n, 0] = r
        out[n, 1] = g
        out[n, 2] = b


@numba.njit(**LOOP)
def _gamut_many(first, last, rgb, out):
    for n in range(first, last):
        out[n, 0], out[n, 1], out[n, 2] = kernels.gamut_map_scalar(rgb[n, 0], rgb[n, 1], rgb[n, 2])
