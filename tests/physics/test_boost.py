"""Physics of :mod:`terrell.physics.boost` against independent references (docs/design.md §6, oracles 1–4).

Every expected value here comes from somewhere other than the code under test:

* ERFA's ``eraAb`` (stellar aberration, rigorous special-relativistic form; its solar-gravity term
  vanishes for ``s = 1e30`` au);
* closed forms: axial and transverse Doppler, cos θ' = (cos θ + β)/(1 + β cos θ), the collinear
  velocity-addition law, additivity of rapidity, the sphere integrals of D⁻² and D⁻⁴;
* 4×4 Lorentz matrices built here with numpy, acting on the photon 4-momentum k = (1, −d) (light
  propagates opposite to the view direction d) and on 4-velocities;
* finite differences of the map itself for the Jacobian (dΩ'/dΩ = D², conformality);
* a 50-digit :mod:`decimal` evaluation for γ.

Tolerances
----------
The aberration map is ill-conditioned in the speed: with tan(θ'/2) = e^{−η} tan(θ/2) and
dη/dβ = γ², ∂θ'/∂β = −γ² sin θ'. Computing 1 − |β|² from a float64 vector leaves a relative error
of ~β²γ²ε in it, i.e. a backward error of ~ε in β, so *any* float64 implementation (this one and
ERFA alike) is off by O(γ²ε) in the direction. Measured against an 80-bit long-double reference
(20 000 random directions per speed, 0.5 ≤ β ≤ 0.9999): terrell ≤ 4.3 γ²ε, ERFA ≤ 1.5 γ²ε, their
difference ≤ 4.4 γ²ε. :func:`rounding_tol` allows 8 γ²ε: float64 rounding, no more.
"""

from __future__ import annotations

import math
from decimal import Decimal, getcontext

import erfa
import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st
from tolerances import EPS, ROUNDOFF

from terrell.physics.boost import (
    compose_velocities,
    doppler_factor,
    lorentz_factor,
    observed_direction,
    rapidity,
    rest_direction,
    speed_from_rapidity,
)

#: Rounding budget, in units of γ²ε (see the module docstring for why errors scale with γ²).
ROUNDING_ULPS = 8.0

#: ERFA's solar distance in au: makes its gravitational light-deflection term (∝ 1/s) ~1e-38,
#: far below float64 resolution, leaving pure special-relativistic aberration.
ERFA_FAR_FROM_SUN_AU = 1e30

#: An angle in degrees from the map against the inverse cos θ' law at β = 0.99: the map's float64
#: rounding (8 γ²ε ≈ 1e-13 rad) and acos's, far below it; 1e-9° is a loose bound on both.
ANGLE_DEG_ATOL = 1e-9

#: Two routes through three boosts of speed ≤ 0.95 (the map, composed, against 4×4 matrices): each boost
#: rounds by ~γ²ε with γ² ≤ 10, compounded over the matrix route.
MATRIX_ROUTE_ATOL = 1e-11

#: Non-collinear boosts chained naively without the Wigner rotation: the directions differ by more than
#: this (an effect of order 1 at β = 0.9, not a rounding).
NON_COLLINEAR_MISMATCH = 0.1

SPEEDS = (0.0, 0.1, 0.5, 0.9, 0.99)


def gamma_sq(speed):
    """γ² = 1/((1−β)(1+β)), accurate near β = 1."""
    speed = np.asarray(speed, dtype=np.float64)
    return 1.0 / ((1.0 - speed) * (1.0 + speed))


def rounding_tol(speed):
    """Float64 rounding bound for a direction computed at this speed: ROUNDING_ULPS·γ²·ε."""
    return ROUNDING_ULPS * EPS * gamma_sq(speed)


def random_unit(rng, n):
    v = rng.normal(size=(n, 3))
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


def random_velocities(rng, n, max_speed):
    """n velocities with random directions and magnitudes uniform in [0, max_speed]."""
    return random_unit(rng, n) * rng.uniform(0.0, max_speed, size=(n, 1))


def perpendicular_frame(axis):
    """Two unit vectors e1, e2 with (e1, e2, axis) a right-handed orthonormal frame."""
    axis = np.asarray(axis, dtype=np.float64)
    axis = axis / np.linalg.norm(axis)
    helper = np.array([1.0, 0.0, 0.0]) if abs(axis[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    e1 = np.cross(helper, axis)
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(axis, e1)
    return e1, e2


def boost_matrix(beta):
    """4×4 Lorentz boost (passive) from S to a frame moving with velocity ``beta`` (axes parallel).

    x'^0 = γ(x^0 − β·x),  x'_∥ = γ(x_∥ − β x^0),  x'_⊥ = x_⊥  — written out component-wise.
    """
    beta = np.asarray(beta, dtype=np.float64)
    b2 = float(beta @ beta)
    g = 1.0 / math.sqrt(1.0 - b2)
    m = np.eye(4)
    m[0, 0] = g
    m[0, 1:] = -g * beta
    m[1:, 0] = -g * beta
    if b2 > 0.0:
        m[1:, 1:] += (g - 1.0) * np.outer(beta, beta) / b2
    return m


def photon_through(matrix, rest_dir):
    """View direction and wavelength ratio after a Lorentz matrix acts on light seen along rest_dir.

    The photon travels along −d, so its 4-momentum (per unit frequency) is k = (1, −d); the new view
    direction is −k'/k'^0 and λ'/λ = ν/ν' = k^0/k'^0.
    """
    d = np.asarray(rest_dir, dtype=np.float64)
    k = np.concatenate([np.ones(d.shape[:-1] + (1,)), -d], axis=-1)
    k_new = k @ matrix.T
    return -k_new[..., 1:] / k_new[..., :1], 1.0 / k_new[..., 0]


def angle_between(a, b):
    """Angle between vectors, accurate also for small angles (atan2 of |a×b| and a·b)."""
    return np.arctan2(np.linalg.norm(np.cross(a, b), axis=-1), np.sum(a * b, axis=-1))


# --------------------------------------------------------------------------------------------------
# Oracle 1: ERFA
# --------------------------------------------------------------------------------------------------


def erfa_observed(rest_dirs, beta):
    rest_dirs, beta = np.broadcast_arrays(np.asarray(rest_dirs, float), np.asarray(beta, float))
    bm1 = np.sqrt(1.0 - np.sum(beta * beta, axis=-1))  # sqrt(1 − |v|²) = 1/γ, as eraAb asks
    s = np.full(bm1.shape, ERFA_FAR_FROM_SUN_AU)
    return erfa.ab(np.ascontiguousarray(rest_dirs), np.ascontiguousarray(beta), s, bm1)


def test_erfa_far_from_sun_is_pure_aberration():
    # With v = 0 eraAb must return its input: the solar term is negligible at s = 1e30 au.
    rng = np.random.default_rng(11)
    d = random_unit(rng, 100)
    np.testing.assert_allclose(erfa_observed(d, np.zeros(3)), d, rtol=0, atol=2 * EPS)


def test_observed_direction_matches_erfa_random():
    rng = np.random.default_rng(20240601)
    n = 5000
    d = random_unit(rng, n)
    beta = random_velocities(rng, n, 0.9)
    ours = observed_direction(d, beta)
    ref = erfa_observed(d, beta)
    err = np.linalg.norm(ours - ref, axis=-1)
    tol = rounding_tol(np.linalg.norm(beta, axis=-1))
    assert np.all(err <= tol), f"worst error {err.max():.3g} (in units of γ²ε: {np.max(err / tol) * ROUNDING_ULPS:.3g})"


@pytest.mark.parametrize("speed", [0.5, 0.99, 0.999])
def test_observed_direction_matches_erfa_fixed_speed(speed):
    rng = np.random.default_rng(int(speed * 1000))
    n = 2000
    d = random_unit(rng, n)
    beta = random_unit(rng, n) * speed
    err = np.linalg.norm(observed_direction(d, beta) - erfa_observed(d, beta), axis=-1)
    assert err.max() <= rounding_tol(speed)


@pytest.mark.parametrize("speed", [0.3, 0.9, 0.99])
def test_rest_direction_inverts_erfa(speed):
    rng = np.random.default_rng(7 + int(speed * 100))
    d = random_unit(rng, 1000)
    beta = random_unit(rng, 1000) * speed
    back = rest_direction(erfa_observed(d, beta), beta)
    # The observer → object map magnifies by up to 1/D(ahead) = sqrt((1+β)/(1−β)) ≤ 2γ² the rounding
    # of ERFA's output; 2·ROUNDING_ULPS·γ²ε covers ERFA's error plus ours.
    assert np.linalg.norm(back - d, axis=-1).max() <= 2 * rounding_tol(speed)


# --------------------------------------------------------------------------------------------------
# Oracle 2: axial and transverse Doppler, and the 4-momentum construction
# --------------------------------------------------------------------------------------------------


@pytest.mark.parametrize("speed", [0.01, 0.1, 0.5, 0.9, 0.99, 0.999])
def test_axial_and_transverse_doppler(speed):
    rng = np.random.default_rng(3)
    axis = random_unit(rng, 1)[0]
    e1, e2 = perpendicular_frame(axis)
    beta = speed * axis
    g = 1.0 / math.sqrt((1.0 - speed) * (1.0 + speed))
    rtol = 4 * EPS * g * g  # D = γ(1 − β·d'): γ carries the γ²ε rounding of 1 − β² (see module doc)

    ahead = math.sqrt((1.0 - speed) / (1.0 + speed))
    behind = math.sqrt((1.0 + speed) / (1.0 - speed))
    np.testing.assert_allclose(doppler_factor(axis, beta), ahead, rtol=rtol)
    np.testing.assert_allclose(doppler_factor(-axis, beta), behind, rtol=rtol)
    assert doppler_factor(axis, beta) <= 1.0 <= doppler_factor(-axis, beta)  # blueshift ahead

    # Looking perpendicular to the motion in the observer frame S': D = γ (transverse redshift).
    perp = np.stack([e1, e2, (e1 - e2) / math.sqrt(2.0)])
    np.testing.assert_allclose(doppler_factor(perp, beta), g, rtol=rtol)

    # Light from a rest-frame (S) direction perpendicular to the motion: D = 1/γ (transverse blueshift).
    d_obs = observed_direction(perp, beta)
    np.testing.assert_allclose(doppler_factor(d_obs, beta), 1.0 / g, rtol=rtol)

    # The axis itself is a fixed point of the aberration.
    np.testing.assert_allclose(observed_direction(axis, beta), axis, atol=rounding_tol(speed))
    np.testing.assert_allclose(rest_direction(-axis, beta), -axis, atol=rounding_tol(speed))


@pytest.mark.parametrize("speed", SPEEDS + (0.999,))
def test_direction_and_doppler_match_lorentz_matrix(speed):
    rng = np.random.default_rng(17)
    d = random_unit(rng, 500)
    beta = random_unit(rng, 1)[0] * speed
    d_ref, doppler_ref = photon_through(boost_matrix(beta), d)
    d_obs = observed_direction(d, beta)
    # The matrix route has its own O(γ²ε) rounding; allow the sum of two budgets.
    assert np.linalg.norm(d_obs - d_ref, axis=-1).max() <= 2 * rounding_tol(speed)
    np.testing.assert_allclose(doppler_factor(d_obs, beta), doppler_ref, rtol=2 * rounding_tol(speed))
    # D from the two formulas of docs/design.md §3: γ(1 − β·d') = 1/(γ(1 + β·d)).
    g = math.sqrt(gamma_sq(speed))
    np.testing.assert_allclose(doppler_factor(d_obs, beta), 1.0 / (g * (1.0 + d @ beta)), rtol=2 * rounding_tol(speed))


def test_forward_view_spans_160_degrees_at_099():
    # docs/design.md §3: at β = 0.99 a 90° forward view (45° half-angle) spans about 160° from the axis.
    beta = np.array([0.0, 0.0, 0.99])
    edge = np.array([math.sin(math.radians(45.0)), 0.0, math.cos(math.radians(45.0))])
    theta_rest = math.degrees(angle_between(rest_direction(edge, beta), np.array([0.0, 0.0, 1.0])))
    c = math.cos(math.radians(45.0))
    expected = math.degrees(math.acos((c - 0.99) / (1.0 - 0.99 * c)))  # inverse of the cos θ' law
    assert theta_rest == pytest.approx(expected, abs=ANGLE_DEG_ATOL)
    assert 159.0 < theta_rest < 162.0


# --------------------------------------------------------------------------------------------------
# Oracle 3: round trips and composition
# --------------------------------------------------------------------------------------------------


@pytest.mark.parametrize("speed", SPEEDS + (0.999,))
def test_round_trips(speed):
    rng = np.random.default_rng(5)
    d = random_unit(rng, 2000)
    beta = random_unit(rng, 2000) * speed
    # Each leg magnifies the other's rounding by at most sqrt((1+β)/(1−β)) < 2γ²; two legs.
    tol = 2 * rounding_tol(speed)
    assert np.linalg.norm(rest_direction(observed_direction(d, beta), beta) - d, axis=-1).max() <= tol
    assert np.linalg.norm(observed_direction(rest_direction(d, beta), beta) - d, axis=-1).max() <= tol


def test_zero_velocity_is_identity():
    rng = np.random.default_rng(6)
    d = random_unit(rng, 100)
    np.testing.assert_allclose(rest_direction(d, np.zeros(3)), d, rtol=0, atol=2 * EPS)
    np.testing.assert_allclose(observed_direction(d, np.zeros(3)), d, rtol=0, atol=2 * EPS)
    np.testing.assert_allclose(doppler_factor(d, np.zeros(3)), 1.0, rtol=0, atol=2 * EPS)


def test_lorentz_factor_and_rapidity_known_values():
    # β = 3/5 → γ = 5/4, η = artanh(3/5) = ½ ln 4 = ln 2; β = 4/5 → γ = 5/3, η = ln 3.
    np.testing.assert_allclose(lorentz_factor([0.0, 0.6, -0.6, 0.8]), [1.0, 1.25, 1.25, 5.0 / 3.0], rtol=2 * EPS)
    np.testing.assert_allclose(
        rapidity([0.0, 0.6, -0.6, 0.8]), [0.0, math.log(2.0), -math.log(2.0), math.log(3.0)], rtol=4 * EPS
    )
    np.testing.assert_allclose(speed_from_rapidity([math.log(2.0), math.log(3.0)]), [0.6, 0.8], rtol=2 * EPS)
    assert np.shape(lorentz_factor(np.zeros((2, 3)))) == (2, 3)


@pytest.mark.parametrize("one_minus_beta", [1e-3, 1e-6, 1e-9, 1e-12])
def test_lorentz_factor_precise_near_light_speed(one_minus_beta):
    beta = 1.0 - one_minus_beta  # a float64; its exact value is used for the reference
    getcontext().prec = 50
    b = Decimal(beta)
    ref = float(1 / (1 - b * b).sqrt())
    # Relative conditioning of γ in β is γ²β; the input is exact, so only a few roundings remain.
    assert lorentz_factor(beta) == pytest.approx(ref, rel=4 * EPS)


def test_rapidity_round_trip():
    speeds = np.linspace(-0.999, 0.999, 201)
    np.testing.assert_allclose(speed_from_rapidity(rapidity(speeds)), speeds, rtol=0, atol=2 * EPS)
    etas = np.linspace(-5.0, 5.0, 101)
    # artanh near |β| → 1 amplifies the rounding of tanh by γ² = cosh² η.
    cosh_sq = np.cosh(etas) ** 2
    assert np.all(np.abs(rapidity(speed_from_rapidity(etas)) - etas) <= 4 * EPS * cosh_sq)
    # γ = cosh η (relative conditioning of γ in β is γ²β).
    assert np.all(np.abs(lorentz_factor(speed_from_rapidity(etas)) / np.cosh(etas) - 1.0) <= 4 * EPS * cosh_sq)


COLLINEAR_PAIRS = [
    (0.5, 0.5),
    (0.9, 0.9),
    (0.99, 0.5),
    (0.6, -0.8),
    (-0.3, -0.4),
    (0.99, -0.99),
    (0.999, 0.9),
    (0.0, 0.7),
]


@pytest.mark.parametrize(("b1", "b2"), COLLINEAR_PAIRS)
def test_collinear_composition(b1, b2):
    rng = np.random.default_rng(8)
    axis = random_unit(rng, 1)[0]
    beta1, beta2 = b1 * axis, b2 * axis
    composed = compose_velocities(beta1, beta2)
    u = (b1 + b2) / (1.0 + b1 * b2)
    np.testing.assert_allclose(composed, u * axis, rtol=0, atol=8 * EPS)
    assert np.linalg.norm(composed) < 1.0

    # Rapidities add (signed speed along the axis); artanh amplifies u's rounding by γ_u².
    u_signed = float(composed @ axis)
    assert rapidity(u_signed) == pytest.approx(rapidity(b1) + rapidity(b2), abs=16 * EPS * gamma_sq(u))

    # Aberration: S1 moves with beta1 in S; S2 moves with beta2 *measured in S1*. Seeing through
    # S → S1 → S2 must equal seeing straight through S → S2, whose velocity in S is `composed`.
    # (Collinear boosts commute and have no Wigner rotation.)
    d = random_unit(rng, 500)
    d1 = observed_direction(d, beta1)
    d2 = observed_direction(d1, beta2)
    direct = observed_direction(d, composed)
    tol = rounding_tol(b1) + rounding_tol(b2) + rounding_tol(u)
    assert np.linalg.norm(d2 - direct, axis=-1).max() <= tol
    # And backwards: S2 → S1 → S undoes it in the reverse order.
    assert np.linalg.norm(rest_direction(rest_direction(d2, beta2), beta1) - d, axis=-1).max() <= 2 * tol

    # Doppler factors multiply: λ2/λ = (λ2/λ1)(λ1/λ).
    dop1 = doppler_factor(d1, beta1)
    dop2 = doppler_factor(d2, beta2)
    np.testing.assert_allclose(doppler_factor(direct, composed), dop1 * dop2, rtol=2 * tol)


def test_compose_velocities_matches_lorentz_matrices():
    # Non-collinear: build the 4-velocity of the body in S1, carry it to S with the inverse boost
    # Λ(β1)⁻¹ = Λ(−β1), and read off the 3-velocity.
    rng = np.random.default_rng(9)
    n = 300
    v = random_velocities(rng, n, 0.99)
    u_in = random_velocities(rng, n, 0.99)
    got = compose_velocities(v, u_in)
    for vi, ui, gi in zip(v, u_in, got, strict=True):
        four_u = np.concatenate([[1.0], ui]) / math.sqrt(1.0 - ui @ ui)
        four = boost_matrix(-vi) @ four_u
        expected = four[1:] / four[0]
        # Both routes: O(ε) per operation, γ factors up to 7 cancelling in u' /γ terms.
        np.testing.assert_allclose(gi, expected, rtol=0, atol=64 * EPS)
        assert gi @ gi < 1.0

        # The textbook form, split into parts parallel and perpendicular to v:
        # u = [u'_∥ + v + u'_⊥/γ_v] / (1 + v·u').
        vhat = vi / np.linalg.norm(vi)
        u_par = (ui @ vhat) * vhat
        u_perp = ui - u_par
        gv = 1.0 / math.sqrt(1.0 - vi @ vi)
        textbook = (u_par + vi + u_perp / gv) / (1.0 + vi @ ui)
        np.testing.assert_allclose(gi, textbook, rtol=0, atol=64 * EPS)

    # Broadcasting: one frame velocity against many.
    assert compose_velocities(v[0], u_in).shape == (n, 3)
    np.testing.assert_allclose(compose_velocities(v[0], u_in)[5], compose_velocities(v[0], u_in[5]), rtol=0, atol=0)


def test_compose_velocities_is_not_commutative():
    # Non-collinear addition is not commutative; the magnitudes agree, the directions differ.
    a = np.array([0.8, 0.0, 0.0])
    b = np.array([0.0, 0.8, 0.0])
    ab = compose_velocities(a, b)
    ba = compose_velocities(b, a)
    assert np.linalg.norm(ab) == pytest.approx(np.linalg.norm(ba), rel=4 * EPS)
    # |u|: γ_u = γ_a γ_b (1 + a·b) = (5/3)², so |u|² = 1 − (3/5)⁴.
    assert np.linalg.norm(ab) == pytest.approx(math.sqrt(1.0 - 0.6**4), rel=4 * EPS)
    # a then b: u = (a + b/γ_a) since a·b = 0, γ_a = 5/3.
    np.testing.assert_allclose(ab, [0.8, 0.48, 0.0], rtol=0, atol=4 * EPS)
    np.testing.assert_allclose(ba, [0.48, 0.8, 0.0], rtol=0, atol=4 * EPS)


def test_non_collinear_boosts_compose_up_to_wigner_rotation():
    # Λ(β2)Λ(β1) = R·Λ(u) with u = compose_velocities(β1, β2) and R a spatial rotation (the
    # Thomas–Wigner rotation). So two successive aberrations equal one by u followed by R, and the
    # Doppler factors multiply.
    rng = np.random.default_rng(10)
    d = random_unit(rng, 400)
    for _ in range(20):
        beta1, beta2 = random_velocities(rng, 2, 0.95)
        u = compose_velocities(beta1, beta2)
        m = boost_matrix(beta2) @ boost_matrix(beta1) @ boost_matrix(-u)
        np.testing.assert_allclose(m[0], [1.0, 0.0, 0.0, 0.0], atol=ROUNDOFF)
        np.testing.assert_allclose(m[:, 0], [1.0, 0.0, 0.0, 0.0], atol=ROUNDOFF)
        rot = m[1:, 1:]
        np.testing.assert_allclose(rot @ rot.T, np.eye(3), atol=ROUNDOFF)
        assert np.linalg.det(rot) == pytest.approx(1.0, abs=ROUNDOFF)

        d1 = observed_direction(d, beta1)
        d2 = observed_direction(d1, beta2)
        d_direct = observed_direction(d, u)
        np.testing.assert_allclose(d2, d_direct @ rot.T, rtol=0, atol=MATRIX_ROUTE_ATOL)
        np.testing.assert_allclose(
            doppler_factor(d1, beta1) * doppler_factor(d2, beta2), doppler_factor(d_direct, u), rtol=ROUNDOFF
        )
        # The two-step route also matches the matrix product directly.
        d_mat, dop_mat = photon_through(boost_matrix(beta2) @ boost_matrix(beta1), d)
        np.testing.assert_allclose(d2, d_mat, rtol=0, atol=MATRIX_ROUTE_ATOL)
        np.testing.assert_allclose(doppler_factor(d1, beta1) * doppler_factor(d2, beta2), dop_mat, rtol=ROUNDOFF)

    # Non-collinear, the naive chain with u is *not* the same without R (the test can tell).
    beta1 = np.array([0.9, 0.0, 0.0])
    beta2 = np.array([0.0, 0.9, 0.0])
    u = compose_velocities(beta1, beta2)
    chained = observed_direction(observed_direction(d, beta1), beta2)
    assert np.max(np.linalg.norm(chained - observed_direction(d, u), axis=-1)) > NON_COLLINEAR_MISMATCH


# --------------------------------------------------------------------------------------------------
# Oracle 4: Jacobian and sphere integrals
# --------------------------------------------------------------------------------------------------


def tangent_jacobian(func, d, h=1e-4):
    """2×2 Jacobian of a sphere map at the unit vector d, in right-handed tangent frames.

    Fourth-order central differences along great circles through d (truncation O(h⁴) ~ 1e-16,
    rounding ~ε/h ~ 1e-12). Returns (J, image of d).
    """
    d = np.asarray(d, dtype=np.float64)
    e1, e2 = perpendicular_frame(d)
    image = func(d)
    f1, f2 = perpendicular_frame(image)
    cols = []
    for e in (e1, e2):

        def curve(t, e=e):
            return func(math.cos(t) * d + math.sin(t) * e)

        deriv = (8.0 * (curve(h) - curve(-h)) - (curve(2 * h) - curve(-2 * h))) / (12.0 * h)
        cols.append([deriv @ f1, deriv @ f2])
    return np.array(cols).T, image


#: Finite-difference tolerance relative to the Jacobian's scale: rounding ε/h ≈ 2e-12 times the
#: map's magnification (≤ 1/D ≤ 15 at β = 0.99) and its curvature; measured ≤ 3.1e-11 at β = 0.99.
JACOBIAN_RTOL = 2e-10


@pytest.mark.parametrize("speed", [0.3, 0.9, 0.99])
def test_solid_angle_ratio_is_doppler_squared_and_map_is_conformal(speed):
    rng = np.random.default_rng(12)
    beta = random_unit(rng, 1)[0] * speed
    dirs = list(random_unit(rng, 40)) + [beta / speed, -beta / speed]
    for d in dirs:
        jac, d_obs = tangent_jacobian(lambda x: observed_direction(x, beta), d)
        dop = float(doppler_factor(d_obs, beta))
        # dΩ'/dΩ = D², D at the observed direction; orientation preserved (det > 0).
        assert np.linalg.det(jac) == pytest.approx(dop**2, rel=JACOBIAN_RTOL)
        # Conformal: J = D·R with R a rotation, i.e. JᵀJ = D² I.
        np.testing.assert_allclose(jac.T @ jac, dop**2 * np.eye(2), rtol=0, atol=JACOBIAN_RTOL * dop**2)

        # The inverse map, evaluated at the observed direction, has ratio D⁻².
        jac_inv, d_back = tangent_jacobian(lambda x: rest_direction(x, beta), d_obs)
        np.testing.assert_allclose(d_back, d, atol=2 * rounding_tol(speed))
        assert np.linalg.det(jac_inv) == pytest.approx(dop**-2, rel=JACOBIAN_RTOL)


def graded_gauss_legendre(order=20, levels=20):
    """Composite Gauss–Legendre rule on [−1, 1], panels halving towards +1.

    Break points −1, 0, 1/2, 3/4, …, 1 − 2⁻¹⁹, 1. The D⁻ⁿ integrands have their pole at
    cos θ' = 1/β, a distance (1 − β)/β beyond +1; every panel is shorter than its distance to that
    pole, so each converges geometrically (checked: ≤ 1e-15 relative at β = 0.99 with exact D).
    A single high-order rule is not enough: numpy's 400-point rule errs by 3e-12 there.
    """
    x, w = np.polynomial.legendre.leggauss(order)
    breaks = np.concatenate([[-1.0], 1.0 - 2.0 ** -np.arange(levels, dtype=float), [1.0]])
    lo, hi = breaks[:-1, None], breaks[1:, None]
    return ((lo + hi) / 2 + (hi - lo) / 2 * x).ravel(), ((hi - lo) / 2 * w).ravel()


def sphere_quadrature(axis, n_phi=64):
    """Directions and weights (summing to 4π): graded Gauss–Legendre in cos θ × trapezoid in φ about axis."""
    mu, w_mu = graded_gauss_legendre()
    phi = 2.0 * np.pi * np.arange(n_phi) / n_phi
    e1, e2 = perpendicular_frame(axis)
    axis = np.asarray(axis, float) / np.linalg.norm(axis)
    s = np.sqrt(1.0 - mu * mu)[:, None, None]
    dirs = mu[:, None, None] * axis + s * (np.cos(phi)[None, :, None] * e1 + np.sin(phi)[None, :, None] * e2)
    weights = w_mu[:, None] * np.full(n_phi, 2.0 * np.pi / n_phi)[None, :]
    return dirs, weights


def integral_tol(speed):
    """D⁻⁴ carries four times D's O(γ²ε) relative rounding; the quadrature adds ~1e-15."""
    return 4 * rounding_tol(speed) + 1e-14


@pytest.mark.parametrize("speed", [0.0, 0.3, 0.6, 0.9, 0.99, 0.999])
def test_sphere_integrals_of_doppler_factor(speed):
    # The D⁻² integral is the total rest-frame solid angle (dΩ = D⁻² dΩ'); the D⁻⁴ one is the
    # brightness an observer sees in isotropic radiance, γ²(1 + β²/3).
    rng = np.random.default_rng(13)
    axis = random_unit(rng, 1)[0]
    beta = speed * axis
    dirs, w = sphere_quadrature(axis)
    dop = doppler_factor(dirs, beta)
    g2 = float(gamma_sq(speed))
    assert np.sum(w * dop**-2) / (4 * np.pi) == pytest.approx(1.0, rel=integral_tol(speed))
    assert np.sum(w * dop**-4) / (4 * np.pi) == pytest.approx(g2 * (1.0 + speed * speed / 3.0), rel=integral_tol(speed))


@pytest.mark.parametrize("speed", [0.3, 0.6])
def test_sphere_integrals_with_a_grid_not_aligned_to_beta(speed):
    # The same integrals on a grid whose pole is unrelated to β, so D varies with both angles
    # (the pole of the integrand is then ≥ 1/β − 1 away in the complex plane: 200 φ nodes suffice).
    rng = np.random.default_rng(14)
    beta = random_unit(rng, 1)[0] * speed
    dirs, w = sphere_quadrature(random_unit(rng, 1)[0], n_phi=200)
    dop = doppler_factor(dirs, beta)
    g2 = float(gamma_sq(speed))
    assert np.sum(w * dop**-2) / (4 * np.pi) == pytest.approx(1.0, rel=integral_tol(speed))
    assert np.sum(w * dop**-4) / (4 * np.pi) == pytest.approx(g2 * (1.0 + speed * speed / 3.0), rel=integral_tol(speed))
    # And with the map instead of D: the rest directions of an observed grid, weighted by D⁻²
    # (their solid angle), average to zero (the rest sphere is covered once, uniformly).
    d_rest = rest_direction(dirs, beta)
    mean = np.sum((w * dop**-2)[..., None] * d_rest, axis=(0, 1)) / (4 * np.pi)
    np.testing.assert_allclose(mean, 0.0, atol=integral_tol(speed))


# --------------------------------------------------------------------------------------------------
# Hypothesis properties (item 5)
# --------------------------------------------------------------------------------------------------

components = st.floats(min_value=-1.0, max_value=1.0, allow_nan=False, allow_infinity=False)


@st.composite
def unit_vectors(draw):
    v = np.array([draw(components), draw(components), draw(components)])
    n = float(np.linalg.norm(v))
    assume(n > 1e-3)
    return v / n


@st.composite
def velocities(draw, max_speed=0.99, min_speed=0.0):
    speed = draw(st.floats(min_value=min_speed, max_value=max_speed, exclude_max=True))
    return draw(unit_vectors()) * speed


PROPERTY_SETTINGS = settings(max_examples=300, deadline=None)


@PROPERTY_SETTINGS
@given(d=unit_vectors(), beta=velocities())
def test_property_unit_vectors_out(d, beta):
    for out in (observed_direction(d, beta), rest_direction(d, beta)):
        assert abs(np.linalg.norm(out) - 1.0) <= rounding_tol(np.linalg.norm(beta))
    assert doppler_factor(d, beta) > 0.0


@PROPERTY_SETTINGS
@given(d=unit_vectors(), beta=velocities())
def test_property_cos_theta_law_and_crowding(d, beta):
    speed = float(np.linalg.norm(beta))
    assume(speed > 0.0)
    bhat = beta / speed
    d_obs = observed_direction(d, beta)
    cos_rest = float(d @ bhat)
    cos_obs = float(d_obs @ bhat)
    tol = rounding_tol(speed)
    assert cos_obs == pytest.approx((cos_rest + speed) / (1.0 + speed * cos_rest), abs=tol)
    # Objects crowd towards the direction of motion: the angle to β̂ shrinks, by
    # cos θ' − cos θ = β sin²θ / (1 + β cos θ) ≥ 0, strictly unless d is along ±β̂.
    gain = speed * (1.0 - cos_rest * cos_rest) / (1.0 + speed * cos_rest)
    assert cos_obs - cos_rest >= -tol
    if gain > 10 * tol:
        assert angle_between(d_obs, bhat) < angle_between(d, bhat)
    # The inverse map moves directions away from β̂.
    d_back = rest_direction(d, beta)
    if gain > 10 * tol:
        assert angle_between(d_back, bhat) > angle_between(d, bhat)


@PROPERTY_SETTINGS
@given(d=unit_vectors(), beta=velocities(min_speed=1e-3))
def test_property_azimuth_about_beta_preserved(d, beta):
    speed = float(np.linalg.norm(beta))
    bhat = beta / speed
    perp_rest = d - (d @ bhat) * bhat
    assume(np.linalg.norm(perp_rest) > 1e-3)
    for out in (observed_direction(d, beta), rest_direction(d, beta)):
        perp_out = out - (out @ bhat) * bhat
        n_out = np.linalg.norm(perp_out)
        # An absolute error tol in `out` turns into tol/|perp_out| in the normalised azimuth vector.
        np.testing.assert_allclose(
            perp_out / n_out, perp_rest / np.linalg.norm(perp_rest), rtol=0, atol=4 * rounding_tol(speed) / n_out
        )


@PROPERTY_SETTINGS
@given(d=unit_vectors(), beta=velocities())
def test_property_round_trip_and_doppler_consistency(d, beta):
    speed = float(np.linalg.norm(beta))
    tol = 2 * rounding_tol(speed)
    d_obs = observed_direction(d, beta)
    assert np.linalg.norm(rest_direction(d_obs, beta) - d) <= tol
    assert np.linalg.norm(observed_direction(rest_direction(d, beta), beta) - d) <= tol
    g = math.sqrt(gamma_sq(speed))
    # The two forms of D in docs/design.md §3, one in each frame.
    assert float(doppler_factor(d_obs, beta)) == pytest.approx(1.0 / (g * (1.0 + d @ beta)), rel=tol)


@PROPERTY_SETTINGS
@given(d=unit_vectors(), scale=st.floats(min_value=1e-6, max_value=1e6), beta=velocities())
def test_property_direction_length_is_irrelevant(d, scale, beta):
    # Rescaling changes the normalised input by ~ε; each map magnifies that by at most
    # sqrt((1+β)/(1−β)) < 2γ², within the rounding budget.
    tol = rounding_tol(np.linalg.norm(beta))
    np.testing.assert_allclose(observed_direction(scale * d, beta), observed_direction(d, beta), rtol=0, atol=tol)
    np.testing.assert_allclose(rest_direction(scale * d, beta), rest_direction(d, beta), rtol=0, atol=tol)
    assert doppler_factor(scale * d, beta) == pytest.approx(float(doppler_factor(d, beta)), rel=8 * EPS)


@pytest.mark.parametrize("beta_shape", [(5, 3), (3,), (4, 5, 3), (1, 5, 3), (4, 1, 3)])
def test_broadcasting_shapes(beta_shape):
    rng = np.random.default_rng(15)
    d = random_unit(rng, 20).reshape(4, 5, 3)
    beta = (random_unit(rng, int(np.prod(beta_shape[:-1], dtype=int))) * 0.7).reshape(beta_shape)
    obs = observed_direction(d, beta)
    rest = rest_direction(d, beta)
    dop = doppler_factor(d, beta)
    assert obs.shape == (4, 5, 3)
    assert rest.shape == (4, 5, 3)
    assert dop.shape == (4, 5)
    beta_full = np.broadcast_to(beta, (4, 5, 3))
    for i in range(4):
        for j in range(5):
            np.testing.assert_array_equal(obs[i, j], observed_direction(d[i, j], beta_full[i, j]))
            np.testing.assert_array_equal(rest[i, j], rest_direction(d[i, j], beta_full[i, j]))
            assert dop[i, j] == doppler_factor(d[i, j], beta_full[i, j])
    # A single direction against many velocities.
    assert observed_direction(d[0, 0], beta_full).shape == (4, 5, 3)
    assert doppler_factor(d[0, 0], beta_full).shape == (4, 5)
    assert np.shape(doppler_factor(d[0, 0], beta_full[0, 0])) == ()
