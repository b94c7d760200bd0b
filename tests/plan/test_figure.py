"""The sphere map's picture (terrell.plan.figure): its size, the unseen grey, the outlines of the
regions a source falls short on, and the legend's colour scale."""

from __future__ import annotations

import numpy as np

from terrell.plan.figure import map_picture


def _map() -> np.ndarray:
    """A 60×120 map: unseen on the left half, rising from 1 to 100 px/deg over the right half."""
    density = np.zeros((60, 120))
    density[:, 60:] = np.logspace(0.0, 2.0, 60)[None, :]
    return density


def test_picture_size_and_unseen_grey():
    picture = map_picture(_map())
    assert picture.dtype == np.uint8 and picture.shape[1] == 120 and picture.shape[0] >= 60 + 48
    np.testing.assert_array_equal(picture[:60, 5:55], 48)
    # Seen cells run along viridis from dark purple (low) to yellow (high).
    low, high = picture[30, 61].astype(int), picture[30, 118].astype(int)
    assert low[2] > low[1] and high[0] > 200 and high[1] > 200 and high[2] < 100


def test_outlines_where_the_source_falls_short():
    picture = map_picture(_map(), source_deg=10.0)
    # 10 px/deg is reached at column 90, 20 px/deg at column 99 (log spacing): white, then magenta edges.
    row = picture[30, :120]
    white = np.flatnonzero(np.all(row == 255, axis=-1))
    magenta = np.flatnonzero(np.all(row == (255, 0, 255), axis=-1))
    assert white.size and magenta.size
    assert abs(white.min() - 90) <= 1 and abs(magenta.min() - 99) <= 1
