"""Colour: transfer curves, colour spaces, colour matching, spectral models and their Doppler shift
(docs/design.md §4).

Never imports image code; colour-science is a build-time source and a test reference only.
"""

from terrell.colour.blackbody import planck_radiance, wien_peak_nm
from terrell.colour.cmf import cmf, cmf_table, cumulative_cmf, spectrum_to_xyz
from terrell.colour.models import SPECTRA, Spectrum, doppler_shift_rgb, doppler_shift_rgb_fast, gamut_map
from terrell.colour.spaces import (
    BRADFORD_MATRIX,
    D65_WHITE_XY,
    LINEAR_SRGB_TO_XYZ,
    REC709_PRIMARIES_XY,
    XYZ_TO_LINEAR_SRGB,
    bradford_adaptation,
    luminance,
    rgb_to_linear_srgb_matrix,
    rgb_to_xyz_matrix,
)
from terrell.colour.transfer import srgb_decode, srgb_encode

__all__ = [
    "srgb_decode",
    "srgb_encode",
    "BRADFORD_MATRIX",
    "D65_WHITE_XY",
    "LINEAR_SRGB_TO_XYZ",
    "REC709_PRIMARIES_XY",
    "XYZ_TO_LINEAR_SRGB",
    "bradford_adaptation",
    "luminance",
    "rgb_to_linear_srgb_matrix",
    "rgb_to_xyz_matrix",
    "cmf",
    "cmf_table",
    "cumulative_cmf",
    "spectrum_to_xyz",
    "SPECTRA",
    "Spectrum",
    "doppler_shift_rgb",
    "doppler_shift_rgb_fast",
    "gamut_map",
    "planck_radiance",
    "wien_peak_nm",
]
