"""Spectral models linear in their input: primaries, Gaussians, Fourier basis, and spectral bands.

A model that writes the spectrum as a combination of fixed basis functions, L(λ) = Σ_k a_k B_k(λ),
is linear in its coefficients, and so is its Doppler-shifted colour: D⁴·rgb' = M(D)·rgb with one 3×3
matrix per D (docs/design.md §4). With λ' = Dλ and L'_λ(λ') = D⁻⁵ L_λ(λ'/D),

    ∫ L'(λ') cmf(λ') dλ' = D⁻⁴ Σ_k a_k P_k(D),   P_k(D) = ∫ B_k(λ) cmf(Dλ) dλ = (1/D) ∫ B_k(λ'/D) cmf(λ') dλ'.

The coefficients come from the colour at rest, P(1)·a = XYZ, so M(D) = A⁻¹ P(D) P(1)⁻¹ A with A the
sRGB → XYZ_E matrix of :mod:`terrell.colour.equal_energy`; M(1) is the identity. The bases:

* ``primaries`` — line spectra at the dominant wavelengths of the sRGB primaries (Glassner 1989):
  P_k(D) = cmf(D λ_k) in closed form;
* ``gaussian`` — Gaussians centred there, each with the width at which its excitation purity equals
  that of its primary ("Gaussians of adapted width", after Sun, Fracchia, Calvert & Drew 1999);
* ``fourier`` — 1, cos and sin of one period over the visible [360, 830] nm, zero outside (Glassner
  1989's Fourier basis);
* spectral bands — N samples at given wavelengths, linear in between and zero outside (the
  "completely relativistic" input of the paper's §5.1): a 3×N matrix per D.

P(D) is integrated over the observed visible window [360, 830] nm by Gauss–Legendre quadrature on
every 1 nm interval of the CMF table, split at the shifted basis's own kinks and jumps, so the
integrand is smooth on each piece and the result is exact to ~1e-12 relative.

References
----------
- A. S. Glassner, "How to derive a spectrum from an RGB triplet", IEEE CG&A 9(4), 1989.
- Y. Sun, F. D. Fracchia, T. W. Calvert, M. S. Drew, "Deriving spectra from colors and rendering
  light interference", IEEE CG&A 19(4), 1999.
- D. Weiskopf, U. Kobras, H. Ruder, IEEE Visualization 2000, §5.1 and §5.3.
"""

from __future__ import annotations

import functools
import math
from typing import Literal, get_args

import numpy as np
from numpy.typing import ArrayLike, NDArray

from terrell.colour.cmf import cmf
from terrell.colour.dominant_wavelength import decompose
from terrell.colour.equal_energy import LINEAR_SRGB_TO_XYZ_E, SPECTRUM_NORMALISATION, XYZ_E_TO_LINEAR_SRGB
from terrell.constants import CMF_RANGE_NM

__all__ = [
    "LinearModel",
    "LINEAR_MODELS",
    "FOURIER_BAND_NM",
    "primary_wavelengths_nm",
    "gaussian_widths_nm",
    "shift_matrix_exact",
    "band_matrix_exact",
]

LinearModel = Literal["primaries", "gaussian", "fourier"]
LINEAR_MODELS: tuple[str, ...] = get_args(LinearModel)

#: Support of the Fourier basis (nm): the CMF table's visible window.
FOURIER_BAND_NM = CMF_RANGE_NM

#: Gauss–Legendre nodes per piece of the integration: with pieces ≤ 1 nm and smooth integrands
#: (Gaussians ≥ 10 nm wide, one Fourier period over 470 nm, linear hats) 4 nodes (exact for degree 7)
#: leave errors far below 1e-9.
_GAUSS_NODES = 4

#: Doppler factors integrated at once (bounds the quadrature temporaries to ~30 MiB).
_DOPPLER_BLOCK = 256

#: Bisection steps for the Gaussian widths: 60 halvings of a 400 nm bracket reach float64 resolution.
_WIDTH_BISECTION_STEPS = 60


def primary_wavelengths_nm() -> NDArray[np.float64]:
    """Dominant wavelengths (nm) of the sRGB red, green and blue primaries against the flat white."""
    return _primaries()[0].copy()


def gaussian_widths_nm() -> NDArray[np.float64]:
    """Standard deviations (nm) of the ``gaussian`` basis, one per primary (see the module docstring)."""
    return _gaussian_widths().copy()


def shift_matrix_exact(model: LinearModel, doppler_factor: ArrayLike) -> NDArray[np.float64]:
    """M(D) with D⁴·rgb' = M(D)·rgb for a linear model, computed directly (no table).

    Parameters
    ----------
    model : {"primaries", "gaussian", "fourier"}
    doppler_factor : array_like, shape (...)
        D = λ_observed/λ_rest, finite and > 0.

    Returns
    -------
    ndarray, shape (..., 3, 3)
        The colour change without the searchlight factor D⁻⁴; the identity at D = 1.
    """
    if model not in LINEAR_MODELS:
        raise ValueError(f"model must be one of {', '.join(LINEAR_MODELS)}, got {model!r}")
    doppler = _check_doppler(doppler_factor)
    rest = _basis_integrals(model, np.ones(1))[0]
    shifted = _basis_integrals(model, doppler.ravel())
    # M = A⁻¹ P(D) P(1)⁻¹ A; the spectral-unit factor K cancels between P(D) and P(1)⁻¹.
    matrices = XYZ_E_TO_LINEAR_SRGB @ shifted @ np.linalg.inv(rest) @ LINEAR_SRGB_TO_XYZ_E
    return matrices.reshape(doppler.shape + (3, 3))


def band_matrix_exact(wavelengths_nm: ArrayLike, doppler_factor: ArrayLike) -> NDArray[np.float64]:
    """3×N matrices taking N spectral band values to D⁴·rgb' (linear sRGB) at Doppler factor D.

    The bands are samples of spectral radiance (per nm; 1 everywhere = sRGB white) at
    ``wavelengths_nm`` (strictly increasing), linear in between and zero outside.

    Returns
    -------
    ndarray, shape (..., 3, N)
    """
    wavelengths = np.asarray(wavelengths_nm, dtype=np.float64)
    if wavelengths.ndim != 1 or wavelengths.size < 2 or not np.all(np.isfinite(wavelengths)):
        raise ValueError(f"wavelengths_nm must be a 1-D array of at least 2 finite values, got {wavelengths_nm!r}")
    if not np.all(np.diff(wavelengths) > 0.0) or wavelengths[0] <= 0.0:
        raise ValueError("wavelengths_nm must be positive and strictly increasing")
    doppler = _check_doppler(doppler_factor)
    flat = doppler.ravel()
    result = np.zeros((flat.size, wavelengths.size, 3))
    for start in range(0, flat.size, _DOPPLER_BLOCK):
        _add_band_integrals(wavelengths, flat[start : start + _DOPPLER_BLOCK], result[start : start + _DOPPLER_BLOCK])
    matrices = (XYZ_E_TO_LINEAR_SRGB / SPECTRUM_NORMALISATION) @ np.swapaxes(result, 1, 2)
    return matrices.reshape(doppler.shape + (3, wavelengths.size))


# --- private helpers --------------------------------------------------------------------------------


def _add_band_integrals(wavelengths, flat, result) -> None:
    """result[d, k, :] += ∫ hat_k(λ'/D) cmf(λ') dλ' / D for one block of D values."""
    points, weights = _quadrature(flat, wavelengths)
    rest = points / flat[:, np.newaxis]
    # Hat-function weights of each rest wavelength on its two neighbouring bands.
    index = np.clip(np.searchsorted(wavelengths, rest, side="right") - 1, 0, wavelengths.size - 2)
    left = wavelengths[index]
    t = (rest - left) / (wavelengths[index + 1] - left)
    inside = (rest >= wavelengths[0]) & (rest <= wavelengths[-1])
    colour = cmf(points) * (weights * inside / flat[:, np.newaxis])[..., np.newaxis]
    # Scatter-add onto (D, band) by bincount over the flattened index (np.add.at is ~10× slower).
    rows = np.repeat(np.arange(flat.size), points.shape[1]).reshape(points.shape)
    target = (rows * wavelengths.size + index).ravel()
    size = result.shape[0] * result.shape[1]
    for c in range(3):
        left_part = ((1.0 - t) * colour[..., c]).ravel()
        right_part = (t * colour[..., c]).ravel()
        result[..., c] += (
            np.bincount(target, left_part, minlength=size) + np.bincount(target + 1, right_part, minlength=size)
        ).reshape(result.shape[:2])


def _check_doppler(doppler_factor: ArrayLike) -> NDArray[np.float64]:
    doppler = np.asarray(doppler_factor, dtype=np.float64)
    if not np.all(np.isfinite(doppler) & (doppler > 0.0)):
        raise ValueError("doppler_factor must be finite and > 0")
    return doppler


def _quadrature(doppler: NDArray[np.float64], breaks_rest_nm: ArrayLike) -> tuple[NDArray, NDArray]:
    """Gauss–Legendre points and weights over [360, 830] nm (observed), per D, split at the 1 nm CMF
    nodes and at the shifted rest-frame break points D·λ_b. Shapes (n_D, P)."""
    nodes, gauss_weights = np.polynomial.legendre.leggauss(_GAUSS_NODES)
    breaks = np.asarray(breaks_rest_nm, dtype=np.float64)
    grid = np.arange(CMF_RANGE_NM[0], CMF_RANGE_NM[1] + 1.0)
    edges = np.concatenate(
        [np.broadcast_to(grid, (doppler.size, grid.size)), np.clip(doppler[:, np.newaxis] * breaks, *CMF_RANGE_NM)],
        axis=1,
    )
    edges.sort(axis=1)
    low = edges[:, :-1, np.newaxis]
    half = 0.5 * (edges[:, 1:, np.newaxis] - low)
    points = (low + half * (nodes + 1.0)).reshape(doppler.size, -1)
    weights = (half * gauss_weights).reshape(doppler.size, -1)
    return points, weights


def _basis_values(model: str, wavelengths: NDArray[np.float64]) -> NDArray[np.float64]:
    """B_k(λ) for the smooth bases, shape (..., 3)."""
    if model == "gaussian":
        centres, _ = _primaries()
        widths = _gaussian_widths()
        return np.exp(-0.5 * ((wavelengths[..., np.newaxis] - centres) / widths) ** 2)
    low, high = FOURIER_BAND_NM
    phase = 2.0 * math.pi * (wavelengths - low) / (high - low)
    inside = (wavelengths >= low) & (wavelengths <= high)
    return np.stack([np.ones_like(phase), np.cos(phase), np.sin(phase)], axis=-1) * inside[..., np.newaxis]


def _basis_integrals(model: str, doppler: NDArray[np.float64]) -> NDArray[np.float64]:
    """P(D), shape (n_D, 3 [XYZ], 3 [basis]), in spectral units (∫ B_k(λ) cmf(Dλ) dλ)."""
    if model == "primaries":
        centres, _ = _primaries()
        return np.swapaxes(cmf(doppler[:, np.newaxis] * centres), 1, 2)
    breaks = FOURIER_BAND_NM if model == "fourier" else ()
    result = np.empty((doppler.size, 3, 3))
    # A block of D values at a time: the quadrature points are ~2000 per D.
    for start in range(0, doppler.size, _DOPPLER_BLOCK):
        block = doppler[start : start + _DOPPLER_BLOCK]
        points, weights = _quadrature(block, breaks)
        basis = _basis_values(model, points / block[:, np.newaxis])
        colour = cmf(points) * (weights / block[:, np.newaxis])[..., np.newaxis]
        result[start : start + _DOPPLER_BLOCK] = np.einsum("dpx,dpk->dxk", colour, basis)
    return result


@functools.cache
def _primaries() -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Dominant wavelengths of the sRGB primaries and their excitation purities (xy distance ratio)."""
    parts = decompose(np.eye(3))
    return parts.wavelength_nm, _purity(np.eye(3), parts.wavelength_nm)


def _purity(rgb: NDArray[np.float64], wavelengths: NDArray[np.float64]) -> NDArray[np.float64]:
    """Excitation purity: distance from the white to the colour over that to the locus, in xy."""
    xyz = rgb @ LINEAR_SRGB_TO_XYZ_E.T
    white = LINEAR_SRGB_TO_XYZ_E.sum(axis=1)
    locus = cmf(wavelengths)

    def xy(v):
        return v[..., :2] / v.sum(axis=-1, keepdims=True)

    w = xy(white)
    return np.linalg.norm(xy(xyz) - w, axis=-1) / np.linalg.norm(xy(locus) - w, axis=-1)


@functools.cache
def _gaussian_widths() -> NDArray[np.float64]:
    """σ_k such that the Gaussian at λ_k has the excitation purity of primary k (bisection)."""
    centres, purities = _primaries()
    widths = np.empty(3)
    # The CMFs' range on a 0.25 nm grid, both ends included.
    grid = np.arange(CMF_RANGE_NM[0], CMF_RANGE_NM[1] + 0.25, 0.25)
    to_rgb = XYZ_E_TO_LINEAR_SRGB / SPECTRUM_NORMALISATION
    colours = cmf(grid) * 0.25
    for k in range(3):
        low, high = 0.5, 400.0
        for _ in range(_WIDTH_BISECTION_STEPS):
            sigma = 0.5 * (low + high)
            spectrum = np.exp(-0.5 * ((grid - centres[k]) / sigma) ** 2)
            rgb = to_rgb @ (spectrum @ colours)
            # Purity falls as the Gaussian widens.
            if _purity(rgb, centres[k : k + 1])[0] > purities[k]:
                low = sigma
            else:
                high = sigma
        widths[k] = 0.5 * (low + high)
    return widths
