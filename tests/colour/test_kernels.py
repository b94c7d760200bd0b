"""The compiled colour stages' own arithmetic: the branch-free ln of the render loop's row pass.

Reference: numpy's ``log`` (the platform's libm), an independent implementation.
"""

import math

import numba
import numpy as np

from terrell.colour.kernels import log_scalar

#: fdlibm's ``__ieee754_log``, which :func:`log_scalar` follows step by step, is within 1 ulp of the
#: correctly rounded result; libm's ``log`` is within 1 ulp of it too, so the two may differ by 1 ulp
#: of the result each side (measured: at most 1).
LOG_ULPS = 1.0


@numba.njit
def _logs(values):
    out = np.empty_like(values)
    for k in range(values.shape[0]):
        out[k] = log_scalar(values[k])
    return out


def _ulps(actual, expected):
    return np.abs(actual - expected) / np.spacing(np.abs(expected))


def test_log_matches_libm_across_every_binade():
    rng = np.random.default_rng(3)
    # Every exponent of a normal double, mantissas at random, and both sides of the √2 split.
    exponents = rng.integers(-1022, 1024, 200_000)
    values = np.ldexp(rng.uniform(1.0, 2.0, exponents.size), exponents)
    split = np.array([math.sqrt(2.0), math.sqrt(0.5)])
    values = np.concatenate([values, split, np.nextafter(split, 0.0), np.nextafter(split, 3.0)])
    assert _ulps(_logs(values), np.log(values)).max() <= LOG_ULPS


def test_log_of_doppler_factors_of_a_view():
    # The range the render loop meets (D from e^−100 to e^100, MAX_RAPIDITY), densely near 1.
    values = np.exp(np.concatenate([np.linspace(-100.0, 100.0, 100_001), np.linspace(-1e-6, 1e-6, 1001)]))
    assert _ulps(_logs(values), np.log(values)).max() <= LOG_ULPS


def test_log_is_exact_at_one_and_powers_of_two():
    exponents = np.arange(-1022, 1024)
    values = np.ldexp(1.0, exponents)
    logs = _logs(values)
    assert logs[exponents == 0][0] == 0.0
    assert _ulps(logs[exponents != 0], exponents[exponents != 0] * math.log(2.0)).max() <= LOG_ULPS


def test_log_below_the_normal_range_is_the_log_of_the_smallest_normal():
    smallest = np.finfo(np.float64).tiny
    logs = _logs(np.array([0.0, 5e-324, smallest / 3.0, smallest]))
    np.testing.assert_array_equal(logs, np.full(4, _logs(np.array([smallest]))[0]))
    assert abs(logs[0] - math.log(smallest)) <= LOG_ULPS * math.ulp(math.log(smallest))
