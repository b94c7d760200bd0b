"""The blackbody integrals, the Planck table and the band placement (docs/design.md §4, "Blackbodies").

References: colour-science's Planck's law and CIE table integrated as the project defines the integral
(``planck_reference``), and Planck's law on a fine grid for the band placement.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from planck_reference import REFERENCE_RTOL, planck_law_nm, reference_xyz
from tolerances import FEW_ULPS

from terrell.colour.blackbody import (
    BLACKBODY_BAND_ERROR,
    PLANCK_TABLE_RANGE_K,
    blackbody_band_wavelengths,
    blackbody_log_luminance,
    blackbody_rgb,
    blackbody_xyz_log,
    planck_table,
)
from terrell.colour.equal_energy import SPECTRUM_NORMALISATION, XYZ_E_TO_LINEAR_SRGB
from terrell.constants import REC709_LUMA

#: The d/d ln T slopes against central differences of the values with step 1e-4: the difference's own
#: truncation error (step²/6 × the third derivative, ~x³ ≤ 1e5 at 300 K) and cancellation (1e-12/1e-4).
SLOPE_RTOL = 1e-6
#: Far above the visible the slope is 1 + x/2 with x = hc/λkT ≤ 4e-5 at 1e9 K: the Rayleigh–Jeans limit
#: to its first correction.
RAYLEIGH_JEANS_RTOL = 4e-5
#: Margin over the linear interpolation's peak error (1.5 times the average that BLACKBODY_BAND_ERROR
#: bounds): the curvature varies over a gap, so the peak is 1.5 times the average only nearly.
BAND_PEAK_MARGIN = 0.05


def test_blackbody_integrals_match_colour_science_from_300_k_to_1e12_k():
    temperatures = np.geomspace(300.0, 1e12, 40)
    log_xyz, _ = blackbody_xyz_log(temperatures)
    np.testing.assert_allclose(np.exp(log_xyz), reference_xyz(temperatures), rtol=REFERENCE_RTOL)
    # The colour and the luminance are the same integrals through the one matrix.
    rgb = blackbody_rgb(temperatures)
    np.testing.assert_allclose(rgb, reference_xyz(temperatures) @ (XYZ_E_TO_LINEAR_SRGB / SPECTRUM_NORMALISATION).T,
                               rtol=REFERENCE_RTOL, atol=0.0)  # fmt: skip
    np.testing.assert_allclose(
        np.exp(blackbody_log_luminance(temperatures)), rgb @ np.array(REC709_LUMA), rtol=REFERENCE_RTOL
    )


def test_the_slopes_are_the_derivatives_of_the_values_also_where_the_values_underflow():
    # 20 K: ln Y ≈ −869, far below a double's range as Y itself; the logarithms stay exact.
    temperatures = np.array([20.0, 300.0, 6500.0, 1e9])
    step = 1e-4
    values, slopes = blackbody_xyz_log(temperatures)
    assert np.all(np.isfinite(values)) and values[0, 1] < -800.0
    up, _ = blackbody_xyz_log(temperatures * math.exp(step))
    down, _ = blackbody_xyz_log(temperatures * math.exp(-step))
    np.testing.assert_allclose(slopes, (up - down) / (2 * step), rtol=SLOPE_RTOL)
    # Rayleigh–Jeans far above the visible: ∫B cmf ∝ T, slope 1 + x/2 with x = hc/λkT ≤ 4e-5 at 1e9 K.
    assert slopes[-1] == pytest.approx(np.ones(3), rel=RAYLEIGH_JEANS_RTOL)


def test_the_planck_table_spans_its_range_on_its_grid():
    table = planck_table()
    low, high = PLANCK_TABLE_RANGE_K
    assert math.exp(table.log_start) == pytest.approx(low, rel=FEW_ULPS)
    assert math.exp(table.log_start + table.log_step * (table.log_values.shape[0] - 1)) >= high
    assert table.kernel_table().shape == (table.log_values.shape[0], 2, 3)
    with pytest.raises(ValueError):
        table.log_values[0, 0] = 0.0  # read-only: shared by every render
    params = table.kernel_params(-3.0, shift=False, keep_luminance=True)
    assert params[3] == -3.0 and params[13] == 0.0 and params[14] == 1.0


@pytest.mark.parametrize("temperature_range", [(6500.0, 6500.0), (3000.0, 3000.0), (2000.0, 20000.0)])
def test_band_wavelengths_cover_the_window_and_meet_their_error_bound(temperature_range):
    wavelengths = blackbody_band_wavelengths(temperature_range, (0.1, 10.0))
    # The visible window 360–830 nm seen with D in [0.1, 10] is 36–8300 nm at rest.
    assert wavelengths[0] <= 36.0 and wavelengths[-1] >= 8300.0
    assert np.all(np.diff(np.log(wavelengths)) <= 0.03 + 1e-12)
    # Linear interpolation between the bands against Planck's law on a fine grid over the window:
    # the bound is on the average error over each gap (Δλ²f''/12), whose peak is 1.5 times that.
    fine = np.geomspace(36.0, 8300.0, 100_001)
    for temperature in temperature_range:
        exact = planck_law_nm(fine, temperature)[0]
        linear = np.interp(fine, wavelengths, planck_law_nm(wavelengths, temperature)[0])
        assert np.max(np.abs(linear / exact - 1.0)) <= 1.5 * BLACKBODY_BAND_ERROR * (1.0 + BAND_PEAK_MARGIN)


def test_band_wavelengths_are_validated():
    with pytest.raises(ValueError, match="TemperaturePanorama"):
        blackbody_band_wavelengths((300.0, 1e5), (0.01, 100.0))
    with pytest.raises(ValueError, match="temperature_range_k"):
        blackbody_band_wavelengths((0.0, 5000.0))
    with pytest.raises(ValueError, match="doppler_range"):
        blackbody_band_wavelengths((5000.0, 5000.0), (2.0, 1.0))
    with pytest.raises(ValueError, match="error"):
        blackbody_band_wavelengths((5000.0, 5000.0), error=0.0)
