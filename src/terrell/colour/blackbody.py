"""Planck's law: the spectral radiance of a blackbody, for spectral panoramas and the Planck oracle.

B_λ(λ, T) = 2hc² / λ⁵ · 1 / (exp(hc / (λ k_B T)) − 1), returned per nanometre of wavelength. It is the
test case the Lorentz transformation leaves in its family (docs/design.md §6, oracle 5): D⁻⁵ B_λ(λ'/D, T) =
B_λ(λ', T/D), so a blackbody seen with Doppler factor D is a blackbody at T/D; and its Wien peak
λ_max = b/T moves by the factor D.

References
----------
- M. Planck, "Über das Gesetz der Energieverteilung im Normalspectrum", Ann. Phys. 309 (1901).
- CODATA 2018 / SI 2019 exact values of h, c and k_B; Wien's displacement constant b.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from terrell.constants import BOLTZMANN_CONSTANT_J_K, PLANCK_CONSTANT_J_S, SPEED_OF_LIGHT_M_S

__all__ = ["WIEN_CONSTANT_NM_K", "planck_radiance", "wien_peak_nm"]

#: Wien's displacement constant b = hc / (k_B x), x the root of x = 5(1 − e⁻ˣ), in nm·K (2.897771955e6).
WIEN_CONSTANT_NM_K = 2.897771955e6


def planck_radiance(wavelength_nm: ArrayLike, temperature_k: ArrayLike) -> NDArray[np.float64]:
    """Spectral radiance of a blackbody, W·m⁻²·sr⁻¹·nm⁻¹.

    Parameters
    ----------
    wavelength_nm : array_like
        Wavelengths in nm, > 0.
    temperature_k : array_like, broadcastable with ``wavelength_nm``
        Temperatures in kelvin, > 0.
    """
    wavelength = np.asarray(wavelength_nm, dtype=np.float64)
    temperature = np.asarray(temperature_k, dtype=np.float64)
    if not (np.all(np.isfinite(wavelength)) and np.all(wavelength > 0.0)):
        raise ValueError("wavelength_nm must be finite and > 0 (nm)")
    if not (np.all(np.isfinite(temperature)) and np.all(temperature > 0.0)):
        raise ValueError("temperature_k must be finite and > 0 (K)")
    metres = wavelength * 1e-9
    exponent = PLANCK_CONSTANT_J_S * SPEED_OF_LIGHT_M_S / (metres * BOLTZMANN_CONSTANT_J_K * temperature)
    # expm1 keeps the Rayleigh–Jeans end accurate; past ~700 the exponential overflows to inf → 0.
    with np.errstate(over="ignore"):
        radiance = 2.0 * PLANCK_CONSTANT_J_S * SPEED_OF_LIGHT_M_S**2 / metres**5 / np.expm1(exponent)
    return radiance * 1e-9


def wien_peak_nm(temperature_k: ArrayLike) -> NDArray[np.float64]:
    """Wavelength (nm) at which B_λ(·, T) peaks: b / T."""
    temperature = np.asarray(temperature_k, dtype=np.float64)
    if not (np.all(np.isfinite(temperature)) and np.all(temperature > 0.0)):
        raise ValueError("temperature_k must be finite and > 0 (K)")
    return WIEN_CONSTANT_NM_K / temperature
