"""The bridge between linear sRGB and spectra: white ↔ the equal-energy (flat) spectrum.

Every spectral model in terrell reconstructs a spectrum from a linear sRGB colour and integrates the
(Doppler-shifted) spectrum back to linear sRGB (docs/design.md §4). For that round trip to be the identity
at D = 1, the models must agree on which spectrum sRGB white is. terrell's answer is the paper's: white
is the flat, equal-energy spectrum (Weiskopf, Kobras & Ruder 2000, §5.3, after Foley et al.), so that
the flat part of the dominant-wavelength model, the sigmoid model's constant spectrum and a grey
spectral band all mean "white".

The sRGB white is D65, not equal energy, so colours are chromatically adapted (Bradford) from D65 to
the white of the flat spectrum *as the CMF table integrates it*. With the 1 nm CIE 1931 table that
white, W_E = ∫cmf dλ / ∫ȳ dλ ≈ (1.00007, 1, 1.00032), is not exactly (1, 1, 1), and adapting to it
(not to the textbook E) is what makes the flat spectrum come back as exactly (1, 1, 1).

Units: a spectrum S(λ) (per nm, λ in nm) stands for the linear sRGB colour
``XYZ_E_TO_LINEAR_SRGB @ (∫ S(λ) cmf(λ) dλ / SPECTRUM_NORMALISATION)``; the flat spectrum S ≡ 1 is
rgb (1, 1, 1).

References
----------
- D. Weiskopf, U. Kobras, H. Ruder, "Real-world relativity: image-based special relativistic
  visualization", IEEE Visualization 2000, §5.3.
- docs/design.md §4 (decompose against the flat part's own white, after adapting D65 → E).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from terrell.colour.cmf import cumulative_cmf
from terrell.colour.spaces import D65_WHITE_XY, LINEAR_SRGB_TO_XYZ, bradford_adaptation

__all__ = [
    "SPECTRUM_NORMALISATION",
    "EQUAL_ENERGY_WHITE_XYZ",
    "LINEAR_SRGB_TO_XYZ_E",
    "XYZ_E_TO_LINEAR_SRGB",
    "rgb_to_xyz_e",
    "spectral_integral_to_rgb",
]


def rgb_to_xyz_e(rgb: ArrayLike) -> NDArray[np.float64]:
    """Linear sRGB (..., 3) → XYZ adapted to the flat spectrum's white (white (1,1,1) → W_E, Y = 1)."""
    return np.asarray(rgb, dtype=np.float64) @ LINEAR_SRGB_TO_XYZ_E.T


def spectral_integral_to_rgb(xyz_integral: ArrayLike) -> NDArray[np.float64]:
    """∫ S(λ) cmf(λ) dλ (..., 3), λ in nm, → the linear sRGB colour that spectrum stands for."""
    return (np.asarray(xyz_integral, dtype=np.float64) / SPECTRUM_NORMALISATION) @ XYZ_E_TO_LINEAR_SRGB.T


def _frozen(array) -> NDArray[np.float64]:
    array = np.array(array, dtype=np.float64)
    array.flags.writeable = False
    return array


_TOTAL = cumulative_cmf(1e9)

#: ∫ȳ dλ over the table (nm): the Y of the flat spectrum S ≡ 1, which stands for luminance 1.
SPECTRUM_NORMALISATION: float = float(_TOTAL[1])

#: XYZ of the flat spectrum with Y = 1, as the table integrates it (≈ (1.00007, 1, 1.00032)).
EQUAL_ENERGY_WHITE_XYZ = _frozen(_TOTAL / SPECTRUM_NORMALISATION)

#: Linear sRGB → XYZ adapted (Bradford) from D65 to :data:`EQUAL_ENERGY_WHITE_XYZ`; rgb (1,1,1) → W_E.
LINEAR_SRGB_TO_XYZ_E = _frozen(
    bradford_adaptation(D65_WHITE_XY, EQUAL_ENERGY_WHITE_XYZ[:2] / EQUAL_ENERGY_WHITE_XYZ.sum()) @ LINEAR_SRGB_TO_XYZ
)

#: The exact inverse of :data:`LINEAR_SRGB_TO_XYZ_E`.
XYZ_E_TO_LINEAR_SRGB = _frozen(np.linalg.inv(LINEAR_SRGB_TO_XYZ_E))
