"""Physical and colorimetric constants, each written once (docs/design.md §3–4).

SI values are exact since the 2019 redefinition of the SI (CODATA 2018). This module imports nothing
of terrell: every floor may use it (docs/design.md §8).
"""

from __future__ import annotations

__all__ = [
    "SPEED_OF_LIGHT_M_S",
    "PLANCK_CONSTANT_J_S",
    "BOLTZMANN_CONSTANT_J_K",
    "CMB_TEMPERATURE_K",
    "REC709_LUMA",
    "CMF_RANGE_NM",
]

#: Speed of light in vacuum c, m/s (exact: it defines the metre).
SPEED_OF_LIGHT_M_S = 299_792_458.0

#: Planck constant h, J·s (exact).
PLANCK_CONSTANT_J_S = 6.62607015e-34

#: Boltzmann constant k_B, J/K (exact).
BOLTZMANN_CONSTANT_J_K = 1.380649e-23

#: The cosmic microwave background's temperature in its rest frame (Fixsen 2009, ApJ 707, 916).
CMB_TEMPERATURE_K = 2.7255

#: Luminance weights of linear Rec.709/sRGB (R, G, B): the Y row of the RGB → XYZ matrix of the
#: Rec.709 primaries and D65 white, rounded as ITU-R BT.709-6 publishes them.
REC709_LUMA = (0.2126, 0.7152, 0.0722)

#: The wavelengths (nm) the CIE 1931 2° colour-matching functions are tabulated over, at 1 nm; outside
#: them the functions are zero (terrell.colour.cmf).
CMF_RANGE_NM = (360.0, 830.0)
