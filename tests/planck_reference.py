"""The blackbody reference the tests share: colour-science's Planck's law and CIE 1931 2° table,
integrated as the project defines the integral (docs/design.md §4: the 1 nm table, linear in between).

Import as ``from planck_reference import reference_xyz`` (``tests`` is on pytest's ``pythonpath``).

The table is aligned to 0.1 nm with linear interpolation and the product integrated by the trapezoidal
rule: that is the project's integral to ≤ 1.1e-5 at 300 K and ≤ 1e-7 above 5000 K (measured against
an 8-point Gauss–Legendre rule per nanometre). colour-science's own ``sd_to_XYZ`` sums the 1 nm
samples instead, which differs from that integral by 1.6e-4 at 650 K and 3e-3 at 300 K, where the
spectrum is steep over a nanometre, so it is not the reference here. Below ~300 K colour-science's
``planck_law`` overflows (e^{hc/λkT} past e^709), so the reference starts there.
"""

from __future__ import annotations

import functools
import math
import warnings

import numpy as np

with warnings.catch_warnings():
    warnings.simplefilter("ignore")  # colour-science notes that Matplotlib is absent
    import colour
    from colour.algebra import LinearInterpolator

__all__ = ["EXACT_C1", "EXACT_C2", "REFERENCE_RTOL", "reference_xyz", "planck_law_nm"]

#: The radiation constants from the exact 2019 SI h, c and k_B: colour-science's defaults are older
#: roundings (c2 = 1.4388e-2 m K, off by 2e-5 relative, which the Wien tail's e^{c2/λT} with
#: c2/λT ~ 40 turns into 1e-3).
_H, _C, _K = 6.62607015e-34, 299792458.0, 1.380649e-23
EXACT_C1 = 2 * math.pi * _H * _C**2
EXACT_C2 = _H * _C / _K

#: How far the reference is from the integral it stands for, at 300 K and above (see the docstring).
REFERENCE_RTOL = 1.2e-5


def planck_law_nm(wavelength_nm, temperature_k) -> np.ndarray:
    """Colour-science's B_λ (W·m⁻²·sr⁻¹ per nm) at wavelengths (nm) × temperatures: shape (T, λ)."""
    wavelengths = np.ravel(np.asarray(wavelength_nm, dtype=np.float64))
    temperatures = np.ravel(np.asarray(temperature_k, dtype=np.float64))
    # planck_law(λ in m, T) is per m of wavelength, its result (λ, T).
    radiance = colour.colorimetry.planck_law(wavelengths * 1e-9, temperatures, c1=EXACT_C1, c2=EXACT_C2)
    return np.reshape(radiance, (wavelengths.size, temperatures.size)).T * 1e-9


def reference_xyz(temperature_k, log_scale: float = 0.0) -> np.ndarray:
    """e^log_scale ∫ B_λ(λ, T) cmf(λ) dλ over 360–830 nm (λ in nm, B per nm), shape (…, 3)."""
    wavelengths, cmfs, weights = _fine_table()
    flat = np.ravel(np.asarray(temperature_k, dtype=np.float64))
    out = np.empty((flat.size, 3))
    for start in range(0, flat.size, 256):
        block = flat[start : start + 256]
        out[start : start + 256] = (planck_law_nm(wavelengths, block) * (math.exp(log_scale) * weights)) @ cmfs
    return out.reshape(np.shape(temperature_k) + (3,))


@functools.cache
def _fine_table() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Wavelengths every 0.1 nm, the CIE 1931 2° table linear between its 1 nm values, and the
    trapezoidal weights."""
    shape = colour.SpectralShape(360, 830, 0.1)
    with warnings.catch_warnings():
        # 0.1 nm steps are not exact in binary, which colour-science notes; the grid is the intended one.
        warnings.simplefilter("ignore")
        cmfs = (
            colour.MSDS_CMFS["CIE 1931 2 Degree Standard Observer"].copy().align(shape, interpolator=LinearInterpolator)
        )
    weights = np.full(cmfs.wavelengths.size, 0.1)
    weights[[0, -1]] = 0.05
    return cmfs.wavelengths, cmfs.values, weights
