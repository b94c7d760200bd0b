"""The mip pyramid's level scales, which the compiled samplers use instead of dividing per sample."""

from __future__ import annotations

import numpy as np
import pytest
from tolerances import FEW_ULPS

from terrell.sampling.mipmap import MipPyramid


@pytest.mark.parametrize("height", [64, 48, 6, 1])
def test_scales_map_level_zero_coordinates_to_each_level(height):
    pyramid = MipPyramid.allocate(height, 2 * height, 3)
    assert pyramid.scales.dtype == np.float64
    assert pyramid.scales.shape == (pyramid.levels,)
    # Same fraction of a turn on every level: U_k / W_k = U_0 / W_0 (odd sizes included, e.g. 6 → 3 → 1).
    for k in range(pyramid.levels):
        assert pyramid.scales[k] == pyramid.widths[k] / pyramid.widths[0]
        u0 = 0.37 * pyramid.widths[0]
        assert u0 * pyramid.scales[k] / pyramid.widths[k] == pytest.approx(0.37, rel=FEW_ULPS)
    assert pyramid.scales[0] == 1.0
    assert pyramid.scales[-1] == 2.0 / pyramid.widths[0]
