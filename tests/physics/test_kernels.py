"""The numba scalar twins in :mod:`terrell.physics.kernels` agree with the numpy core in
:mod:`terrell.physics.boost`, and stay exact where the numpy core's β-vector form cannot: at any
rapidity.

The numpy functions are themselves checked against ERFA, closed forms and Lorentz matrices in
``test_boost.py``. The twins take the motion as its unit direction n, β, 1 − β and γ (exact from a
rapidity, :class:`~terrell.physics.boost.Velocity`) and are written so that nothing cancels
(docs/design.md §3). Three comparisons:

* *against numpy* at moderate speeds: ulp-level differences of the inputs are magnified by the map (by
  up to √((1+β)/(1−β)) < 2γ²), so the bound is 8γ²ε, the rounding budget of ``test_boost.py``;
* *closed forms* along the motion at rapidities up to terrell.options.MAX_RAPIDITY: D ahead = e^{−η},
  behind = e^{η}, directions fixed, and the perpendicular D = 1/γ … to a few ulps;
* the *Jacobian* against central differences of the numpy map.
"""

from __future__ import annotations

import math

import numba
import numpy as np
import pytest
from tolerances import EPS

from terrell.options import MAX_RAPIDITY
from terrell.physics.boost import Velocity, doppler_factor, lorentz_factor, rest_direction
from terrell.physics.kernels import doppler_factor_scalar, rest_direction_differential_scalar, rest_direction_scalar

#: Rounding budget on typical inputs, in units of γ²ε (see module docstring).
ROUNDING_ULPS = 8.0
#: The closed forms along the motion: a handful of roundings (exp, cosh, two products), at any η.
CLOSED_FORM_RTOL = 8 * EPS


def random_velocities(rng, n, max_speed):
    b = rng.normal(size=(n, 3))
    b /= np.linalg.norm(b, axis=-1, keepdims=True)
    return b * rng.uniform(0.0, max_speed, size=(n, 1))


def motion_of(beta_vector) -> tuple[float, ...]:
    """(nx, ny, nz, β, 1 − β, γ) of a velocity 3-vector, as the renderer hands them to the loop."""
    v = Velocity.from_beta(beta_vector)
    return (*v.direction, v.speed, v.one_minus_speed, v.gamma)


@pytest.mark.parametrize("max_speed", [0.5, 0.9, 0.99, 0.999])
def test_scalar_twins_match_numpy(max_speed):
    rng = np.random.default_rng(int(max_speed * 1e4))
    n = 2000
    d = rng.normal(size=(n, 3))
    d /= np.linalg.norm(d, axis=-1, keepdims=True)
    beta = random_velocities(rng, n, max_speed)
    ref_dir = rest_direction(d, beta)
    ref_dop = doppler_factor(d, beta)
    tol = ROUNDING_ULPS * EPS * lorentz_factor(np.linalg.norm(beta, axis=-1)) ** 2
    for i in range(n):
        args = (*map(float, d[i]), *motion_of(beta[i]))
        got = np.array(rest_direction_scalar(*args))
        assert np.max(np.abs(got - ref_dir[i])) <= tol[i]
        assert abs(doppler_factor_scalar(*args) / ref_dop[i] - 1.0) <= tol[i]


def test_scalar_twins_at_rest():
    # β = 0, 1 − β = 1, γ = 1: identity and D = 1 exactly, whatever the (unit) direction of "motion".
    assert rest_direction_scalar(0.6, 0.0, 0.8, 0.0, 0.0, 1.0, 0.0, 1.0, 1.0) == pytest.approx(
        (0.6, 0.0, 0.8), abs=2 * EPS
    )
    assert doppler_factor_scalar(0.6, 0.0, 0.8, 0.0, 0.0, 1.0, 0.0, 1.0, 1.0) == 1.0


@pytest.mark.parametrize("eta", [0.5, 3.0, 7.25, 14.0, 19.1, 30.0, 50.0, 100.0, MAX_RAPIDITY])
def test_closed_forms_along_the_motion_at_any_rapidity(eta):
    # Along n the map fixes the direction and D = e^{∓η}; perpendicular to n in the observer frame
    # D = γ(1 − 0) = cosh η (docs/design.md §6 oracle 2). A float β = tanh η is 1.0 from η ≈ 19.1 on:
    # the twins never see it alone.
    v = Velocity.from_rapidity(eta, (0.0, 0.6, 0.8))
    n = v.direction
    motion = (*n, v.speed, v.one_minus_speed, v.gamma)
    behind = tuple(-c for c in n)
    assert doppler_factor_scalar(*n, *motion) == pytest.approx(math.exp(-eta), rel=CLOSED_FORM_RTOL, abs=0.0)
    assert doppler_factor_scalar(*behind, *motion) == pytest.approx(math.exp(eta), rel=CLOSED_FORM_RTOL, abs=0.0)
    np.testing.assert_allclose(rest_direction_scalar(*n, *motion), n, rtol=0, atol=4 * EPS)
    np.testing.assert_allclose(rest_direction_scalar(*behind, *motion), behind, rtol=0, atol=4 * EPS)
    side = (1.0, 0.0, 0.0)
    assert doppler_factor_scalar(*side, *motion) == pytest.approx(math.cosh(eta), rel=CLOSED_FORM_RTOL, abs=0.0)
    # Seen sideways in the observer frame, the object lies behind, at cos θ = −β: aberration crowds
    # what is seen towards the motion.
    r = rest_direction_scalar(*side, *motion)
    assert float(np.dot(r, n)) == pytest.approx(-math.tanh(eta), rel=CLOSED_FORM_RTOL, abs=0.0)
    assert float(np.dot(r, side)) == pytest.approx(1.0 / math.cosh(eta), rel=CLOSED_FORM_RTOL, abs=0.0)


def test_scalar_twins_inline_into_an_njit_loop():
    # The render loop calls them from compiled code (inline="always"): check that path too.
    @numba.njit
    def loop(d, motion):
        out = np.empty_like(d)
        dop = np.empty(d.shape[0])
        nx, ny, nz, beta, one_minus_beta, gamma = motion
        for i in range(d.shape[0]):
            rx, ry, rz = rest_direction_scalar(d[i, 0], d[i, 1], d[i, 2], nx, ny, nz, beta, one_minus_beta, gamma)
            out[i, 0] = rx
            out[i, 1] = ry
            out[i, 2] = rz
            dop[i] = doppler_factor_scalar(d[i, 0], d[i, 1], d[i, 2], nx, ny, nz, beta, one_minus_beta, gamma)
        return out, dop

    rng = np.random.default_rng(3)
    d = rng.normal(size=(500, 3))
    d /= np.linalg.norm(d, axis=-1, keepdims=True)
    beta = np.array([0.3, -0.5, 0.7])
    out, dop = loop(d, motion_of(beta))
    tol = ROUNDING_ULPS * EPS * float(lorentz_factor(np.linalg.norm(beta))) ** 2
    np.testing.assert_allclose(out, rest_direction(d, beta), rtol=0, atol=tol)
    np.testing.assert_allclose(dop, doppler_factor(d, beta), rtol=tol, atol=0)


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
        got = np.array(rest_direction_differential_scalar(*d[i], *r[i], *e[i], *motion_of(beta[i])))
        scale = np.linalg.norm(numeric[i])
        assert np.max(np.abs(got - numeric[i])) <= DIFFERENTIAL_RTOL * max(scale, 1.0)
        # The map is conformal and dΩ'/dΩ = D² (docs/design.md oracle 4), so it stretches every tangent vector by 1/D.
        doppler = doppler_factor(d[i], beta[i])
        assert np.linalg.norm(got) == pytest.approx(1.0 / doppler, rel=DIFFERENTIAL_RTOL)


@pytest.mark.parametrize("eta", [10.0, 30.0, 100.0])
def test_the_jacobian_stretches_by_1_over_d_at_any_rapidity(eta):
    # Conformal with scale 1/D (oracle 4) in every direction, including along the motion ahead and
    # behind where the β-vector form cancelled: the split form stays exact.
    v = Velocity.from_rapidity(eta)
    motion = (*v.direction, v.speed, v.one_minus_speed, v.gamma)
    for d, e in [
        ((0.0, 0.0, 1.0), (1.0, 0.0, 0.0)),
        ((0.0, 0.0, -1.0), (0.0, 1.0, 0.0)),
        ((1.0, 0.0, 0.0), (0.0, 0.0, 1.0)),
    ]:
        r = rest_direction_scalar(*d, *motion)
        got = rest_direction_differential_scalar(*d, *r, *e, *motion)
        assert float(np.linalg.norm(got)) == pytest.approx(
            1.0 / doppler_factor_scalar(*d, *motion), rel=CLOSED_FORM_RTOL, abs=0.0
        )
