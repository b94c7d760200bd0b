"""The numba scalar twins in :mod:`terrell.physics.kernels` agree with the numpy core in :mod:`terrell.physics.boost`.

The numpy functions are themselves checked against ERFA, closed forms and Lorentz matrices in
``test_boost.py``; here the question is only whether the compiled scalar versions compute the same
thing. Two comparisons:

* *identical inputs* — unit directions whose float64 norm is exactly 1 (so the numpy side's
  normalisation is a no-op) and γ computed as 1/√(1 − (βx² + βy² + βz²)) in the same order as the
  numpy side: the only difference left is one division versus a multiplication by a reciprocal, so
  they must agree to within 2ε absolute (components are ≤ 1). Measured: ≤ 0.5ε, D bit-identical.
* *typical inputs* — any unit directions and γ = ``lorentz_factor(|β|)``: ulp-level differences in
  the inputs are magnified by the map (by up to √((1+β)/(1−β)) < 2γ²), so the bound is 8γ²ε, the
  same rounding budget as ``test_boost.py``. Measured: ≤ 4.5γ²ε.
"""

from __future__ import annotations

import math

import numba
import numpy as np
import pytest

from terrell.physics.boost import doppler_factor, lorentz_factor, rest_direction
from terrell.physics.kernels import doppler_factor_scalar, rest_direction_differential_scalar, rest_direction_scalar
from tolerances import EPS


#: Kernel vs numpy on identical inputs: one rounding of a division vs reciprocal-multiply.
IDENTICAL_INPUT_ATOL = 2 * EPS

#: Rounding budget on typical inputs, in units of γ²ε (see module docstring).
ROUNDING_ULPS = 8.0


def exactly_normalised_directions(rng, n):
    """Random unit vectors whose float64 norm, computed numpy's way, is exactly 1.0."""
    d = rng.normal(size=(4 * n, 3))
    d /= np.sqrt(np.sum(d * d, axis=-1, keepdims=True))
    d = d[np.sqrt(np.sum(d * d, axis=-1)) == 1.0]
    assert len(d) >= n
    return d[:n]


def random_velocities(rng, n, max_speed):
    b = rng.normal(size=(n, 3))
    b /= np.linalg.norm(b, axis=-1, keepdims=True)
    return b * rng.uniform(0.0, max_speed, size=(n, 1))


def naive_gamma(bx, by, bz):
    return 1.0 / math.sqrt(1.0 - (bx * bx + by * by + bz * bz))


@pytest.mark.parametrize("max_speed", [0.5, 0.9, 0.99, 0.999])
def test_scalar_twins_match_numpy_on_identical_inputs(max_speed):
    rng = np.random.default_rng(int(max_speed * 1e4))
    n = 2000
    d = exactly_normalised_directions(rng, n)
    beta = random_velocities(rng, n, max_speed)
    ref_dir = rest_direction(d, beta)
    ref_dop = doppler_factor(d, beta)
    got_dir = np.empty_like(ref_dir)
    got_dop = np.empty_like(ref_dop)
    for i in range(n):
        bx, by, bz = (float(x) for x in beta[i])
        g = naive_gamma(bx, by, bz)
        dx, dy, dz = (float(x) for x in d[i])
        got_dir[i] = rest_direction_scalar(dx, dy, dz, bx, by, bz, g)
        got_dop[i] = doppler_factor_scalar(dx, dy, dz, bx, by, bz, g)
    np.testing.assert_allclose(got_dir, ref_dir, rtol=0, atol=IDENTICAL_INPUT_ATOL)
    np.testing.assert_allclose(got_dop, ref_dop, rtol=IDENTICAL_INPUT_ATOL, atol=0)


@pytest.mark.parametrize("max_speed", [0.9, 0.99])
def test_scalar_twins_match_numpy_with_lorentz_factor(max_speed):
    rng = np.random.default_rng(42)
    n = 2000
    d = rng.normal(size=(n, 3))
    d /= np.linalg.norm(d, axis=-1, keepdims=True)
    beta = random_velocities(rng, n, max_speed)
    speed = np.linalg.norm(beta, axis=-1)
    gammas = lorentz_factor(speed)
    ref_dir = rest_direction(d, beta)
    ref_dop = doppler_factor(d, beta)
    tol = ROUNDING_ULPS * EPS * gammas**2
    for i in range(n):
        args = (*map(float, d[i]), *map(float, beta[i]), float(gammas[i]))
        got = np.array(rest_direction_scalar(*args))
        assert np.max(np.abs(got - ref_dir[i])) <= tol[i]
        assert abs(doppler_factor_scalar(*args) / ref_dop[i] - 1.0) <= tol[i]


def test_scalar_twins_at_rest_and_along_the_axis():
    # β = 0, γ = 1: identity and D = 1 exactly.
    assert rest_direction_scalar(0.6, 0.0, 0.8, 0.0, 0.0, 0.0, 1.0) == (0.6, 0.0, 0.8)
    assert doppler_factor_scalar(0.6, 0.0, 0.8, 0.0, 0.0, 0.0, 1.0) == 1.0
    # Along the motion: fixed direction, D = sqrt((1−β)/(1+β)) (independent closed form).
    b = 0.9
    g = 1.0 / math.sqrt((1.0 - b) * (1.0 + b))
    np.testing.assert_allclose(rest_direction_scalar(0.0, 0.0, 1.0, 0.0, 0.0, b, g), (0.0, 0.0, 1.0), atol=8 * EPS * g * g)
    assert doppler_factor_scalar(0.0, 0.0, 1.0, 0.0, 0.0, b, g) == pytest.approx(math.sqrt((1 - b) / (1 + b)), rel=8 * EPS * g * g)


def test_scalar_twins_inline_into_an_njit_loop():
    # The render loop calls them from compiled code (inline="always"): check that path too.
    @numba.njit
    def loop(d, beta, gamma):
        out = np.empty_like(d)
        dop = np.empty(d.shape[0])
        for i in range(d.shape[0]):
            rx, ry, rz = rest_direction_scalar(d[i, 0], d[i, 1], d[i, 2], beta[0], beta[1], beta[2], gamma)
            out[i, 0] = rx
            out[i, 1] = ry
            out[i, 2] = rz
            dop[i] = doppler_factor_scalar(d[i, 0], d[i, 1], d[i, 2], beta[0], beta[1], beta[2], gamma)
        return out, dop

    rng = np.random.default_rng(3)
    d = exactly_normalised_directions(rng, 500)
    beta = np.array([0.3, -0.5, 0.7])
    g = naive_gamma(*beta)
    out, dop = loop(d, beta, g)
    np.testing.assert_allclose(out, rest_direction(d, beta), rtol=0, atol=IDENTICAL_INPUT_ATOL)
    np.testing.assert_allclose(dop, doppler_factor(d, beta), rtol=IDENTICAL_INPUT_ATOL, atol=0)


#: Central differences with step h have truncation error ~h²·|∂³r| (≤ ~γ⁶h² here) and rounding
#: error ~ε·γ²/h; h = 1e-5 keeps both far below 1e-6 relative for β ≤ 0.99.
DIFFERENCE_STEP = 1e-5
DIFFERENTIAL_RTOL = 1e-6


@pytest.mark.parametrize("max_speed", [0.5, 0.9, 0.99])
def test_rest_direction_differential_is_the_jacobian_of_the_map(max_speed):
    """The renderer's footprint uses the closed-form Jacobian: it must equal a numerical derivative
    of the (independently tested) numpy map along tangent directions on the unit sphere."""
    rng = np.random.default_rng(int(100 * max_speed))
    n = 300
    d = rng.normal(size=(n, 3))
    d /= np.linalg.norm(d, axis=-1, keepdims=True)
    e = rng.normal(size=(n, 3))
    e -= np.sum(e * d, axis=-1, keepdims=True) * d  # tangent at d
    e /= np.linalg.norm(e, axis=-1, keepdims=True)
    beta = random_velocities(rng, n, max_speed)
    h = DIFFERENCE_STEP
    # Move along the great circle through d with tangent e, so both points are exact unit vectors.
    ahead = d * math.cos(h) + e * math.sin(h)
    behind = d * math.cos(h) - e * math.sin(h)
    numeric = (rest_direction(ahead, beta) - rest_direction(behind, beta)) / (2 * math.sin(h))
    r = rest_direction(d, beta)
    for i in range(n):
        g = float(lorentz_factor(np.linalg.norm(beta[i])))
        got = np.array(rest_direction_differential_scalar(*d[i], *r[i], *e[i], *beta[i], g))
        scale = np.linalg.norm(numeric[i])
        assert np.max(np.abs(got - numeric[i])) <= DIFFERENTIAL_RTOL * max(scale, 1.0)
        # The map is conformal and dΩ'/dΩ = D² (docs/design.md oracle 4), so it stretches every tangent vector by 1/D.
        doppler = doppler_factor(d[i], beta[i])
        assert np.linalg.norm(got) == pytest.approx(1.0 / doppler, rel=DIFFERENTIAL_RTOL)
