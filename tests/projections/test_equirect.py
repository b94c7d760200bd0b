"""The compiled atan2 of the equirect lookup against libm's (its only job is to be as exact, faster)."""

from __future__ import annotations

import math

import numba
import numpy as np

from terrell.projections.equirect import atan2_scalar


@numba.njit(cache=True)
def _both(y, x, fast, libm):
    for k in range(y.size):
        fast[k] = atan2_scalar(y[k], x[k])
        libm[k] = math.atan2(y[k], x[k])


def test_atan2_is_within_two_ulp_of_libm_over_the_sphere():
    rng = np.random.default_rng(7)
    d = rng.normal(size=(200_000, 3))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    # Octant edges, where the reduction switches branch, and near-axis directions.
    t = math.tan(math.pi / 8)
    edges = np.array(
        [[t, 1.0], [1.0, t], [1.0, 1.0], [-1.0, 1.0], [1e-300, 1.0], [1.0, 1e-300], [1e-9, -1.0], [-1e-9, -1.0]]
    )
    y = np.concatenate([d[:, 0], edges[:, 0], np.nextafter(edges[:, 0], 2.0)])
    x = np.concatenate([d[:, 2], edges[:, 1], edges[:, 1]])
    fast, libm = np.empty_like(y), np.empty_like(y)
    _both(y, x, fast, libm)
    assert np.all(np.abs(fast - libm) <= 2 * np.spacing(np.abs(libm)))


def test_atan2_signs_zeros_and_the_pi_edge_follow_libm():
    y = np.array([0.0, -0.0, 0.0, -0.0, 1.0, -1.0, 0.0, -0.0, 2.0, -2.0])
    x = np.array([1.0, 1.0, -1.0, -1.0, 0.0, 0.0, 0.0, -0.0, -0.0, -3.0])
    fast, libm = np.empty_like(y), np.empty_like(y)
    _both(y, x, fast, libm)
    assert np.array_equal(fast, libm)
    assert np.array_equal(np.signbit(fast), np.signbit(libm))
